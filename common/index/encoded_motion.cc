#include "common/index/encoded_motion.h"

#include "absl/strings/str_cat.h"
#include "common/library/segment_vectors.h"

namespace motionsearch {

absl::StatusOr<EncodedMotion> EncodeMotion(const Motion& motion, const ResolvedRig& rig, const PatternLibrary& library,
                                           const StopToken* stop) {
  if (stop != nullptr && stop->CheckNow()) return stop->StopStatus("encoding the query");
  return EncodeFeatures(CanonicalFeatures(motion, rig, library.params()), MotionInfo::Of(motion), library, nullptr,
                        stop);
}

absl::StatusOr<EncodedMotion> EncodeFeatures(const FeatureMatrix& features, const MotionInfo& info,
                                             const PatternLibrary& library, const MotionCuts* given_cuts,
                                             const StopToken* stop, DriftStats* fit) {
  const IndexParams& params = library.params();
  if (features.cols() != FeatureColumns(params.features)) {
    return absl::InvalidArgumentError(absl::StrCat("motion '", info.id, "': ", features.cols(),
                                                   " feature columns, but the library holds ",
                                                   FeatureKindName(params.features), " (",
                                                   FeatureColumns(params.features), " columns)"));
  }
  if (features.rows() < 2) {
    return absl::InvalidArgumentError(absl::StrCat("motion '", info.id, "' is too short to encode: ",
                                                   info.num_frames, " frames at ", info.fps, " fps"));
  }
  EncodedMotion out;
  out.info = info;
  const FeatureLayout layout = FeatureLayoutOf(library);
  out.features = EmptyFeatures(layout, static_cast<int>(features.rows()), params.canonical_fps);
  for (int i = 0; i < kNumBodyNodes; ++i) {
    if (stop != nullptr && stop->CheckNow()) return stop->StopStatus("encoding the query");
    const BodyNode node = NodeAt(i);
    const NodeModel& model = library.node(node);
    const Eigen::MatrixXf projected = model.frame_pca.Project(NodeFrames(features, node, params.features));
    // The frame projections are at hand here, for the segmenter: the
    // refinement features are their leading dimensions.
    for (int g = 0; g < kFeatureGroups; ++g) {
      if (kFeatureGroupNodes[g] == node) QuantizeGroup(projected, g, layout, &out.features);
    }
    const std::vector<int> cuts =
        given_cuts != nullptr ? (*given_cuts)[i] : SegmentNode(projected, node, params);
    const int length = model.reference_length;
    Eigen::RowVectorXf flat(length * projected.cols());
    std::vector<PatternEntry>& list = out.lists[i];
    list.reserve(cuts.size());
    for (size_t s = 0; s + 1 < cuts.size(); ++s) {
      NormalizedSegment(projected, cuts[s], cuts[s + 1], length, flat.data());
      const Eigen::RowVectorXf vec = model.segment_pca.Project(flat);
      PatternEntry e;
      e.pattern = library.NearestPattern(node, vec.data());
      if (fit != nullptr) {
        const double ratio = (vec - model.patterns.row(e.pattern)).norm() / library.ClusterRadius(node);
        ++fit->segments;
        fit->sum_fit += ratio;
        fit->outliers += ratio > 1 ? 1 : 0;
      }
      e.begin = SourceFrame(cuts[s], params.canonical_fps, info.fps, info.num_frames);
      e.end = SourceFrame(cuts[s + 1], params.canonical_fps, info.fps, info.num_frames);
      list.push_back(e);
    }
  }
  return out;
}

absl::Status CheckMotionPatterns(const EncodedMotion& motion, const PatternLibrary& library) {
  for (int n = 0; n < kNumBodyNodes; ++n) {
    const int patterns = library.num_patterns(NodeAt(n));
    for (const PatternEntry& e : motion.lists[n]) {
      if (e.pattern < 0 || e.pattern >= patterns) {
        return absl::DataLossError(absl::StrCat("motion ", motion.info.id, " names pattern ", e.pattern, " of ",
                                                NodeName(NodeAt(n)), ", which has ", patterns));
      }
    }
  }
  const int rows =
      CanonicalFrameCount(motion.info.num_frames, motion.info.fps, library.params().canonical_fps);
  if (absl::Status st = CheckFeatureShape(motion.features, FeatureLayoutOf(library), library.params().canonical_fps, rows,
                                        /*allow_empty=*/false);
      !st.ok()) {
    return absl::DataLossError(absl::StrCat("motion ", motion.info.id, " (", motion.info.num_frames, " frames at ",
                                            motion.info.fps, " fps): ", st.message()));
  }
  return absl::OkStatus();
}

}  // namespace motionsearch
