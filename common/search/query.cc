#include "common/search/query.h"

#include <algorithm>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "common/body/mirror.h"
#include "common/library/segment_vectors.h"

namespace motionsearch {
namespace {

// Whether `node` is `ancestor` or lies below it.
bool IsUnder(BodyNode node, BodyNode ancestor) {
  for (std::optional<BodyNode> n = node; n; n = NodeParent(*n)) {
    if (*n == ancestor) return true;
  }
  return false;
}


// The part that gives `node` its lists in a hybrid: the deepest one above it.
const QueryPart* PartFor(BodyNode node, const std::vector<QueryPart>& parts) {
  const QueryPart* best = nullptr;
  for (const QueryPart& p : parts) {
    if (IsUnder(node, p.node) && (best == nullptr || NodeLevel(p.node) > NodeLevel(best->node))) best = &p;
  }
  return best;
}

// HybridQuery's features (query.h): each group's columns from the part that
// gives its node, or none when those parts differ in shape.
FrameFeatures HybridFeatures(const std::vector<QueryPart>& parts, const FeatureLayout& layout, FrameRange* frames) {
  std::array<const FrameFeatures*, kFeatureGroups> source{};
  const FrameFeatures* shape = nullptr;
  for (int g = 0; g < kFeatureGroups; ++g) {
    const QueryPart* part = PartFor(kFeatureGroupNodes[g], parts);
    if (part == nullptr) continue;
    const FrameFeatures& f = part->query.features;
    if (f.empty() || f.dims != layout.total_dims) {
      *frames = {};
      return {};
    }
    if (shape == nullptr) {
      shape = &f;
      *frames = part->query.feature_frames;
    } else if (f.fps != shape->fps || f.num_frames() != shape->num_frames()) {
      *frames = {};
      return {};
    }
    source[g] = &f;
  }
  if (shape == nullptr) return {};
  FrameFeatures out = *shape;
  std::fill(out.codes.begin(), out.codes.end(), 0);
  for (int g = 0; g < kFeatureGroups; ++g) {
    if (source[g] == nullptr) continue;
    for (int f = 0; f < out.num_frames(); ++f) {
      const size_t at = static_cast<size_t>(f) * out.dims + layout.offset[g];
      std::copy_n(source[g]->codes.begin() + at, layout.dims[g], out.codes.begin() + at);
    }
  }
  return out;
}

}  // namespace

absl::StatusOr<FrameRange> ParseFrameRange(const std::string& text) {
  const size_t colon = text.find(':');
  FrameRange r{0, -1};
  const std::string a = text.substr(0, colon), b = colon == std::string::npos ? "" : text.substr(colon + 1);
  if (colon == std::string::npos || (!a.empty() && !absl::SimpleAtoi(a, &r.begin)) ||
      (!b.empty() && !absl::SimpleAtoi(b, &r.end)) || r.begin < 0 || (!b.empty() && r.end <= r.begin)) {
    return absl::InvalidArgumentError(
        absl::StrCat("expected a frame range A:B with 0 <= A < B (end exclusive), found '", text, "'"));
  }
  return r;
}

absl::StatusOr<FrameRange> ResolveFrameRange(const std::optional<FrameRange>& range, int num_frames,
                                             const std::string& what) {
  if (!range) return FrameRange{0, num_frames};
  FrameRange r = *range;
  if (r.end < 0) r.end = num_frames;
  if (r.begin < 0 || r.begin >= num_frames || r.end > num_frames || r.end <= r.begin) {
    return absl::OutOfRangeError(absl::StrCat("frames ", r.begin, ":", r.end, " are outside ", what, ", which has ",
                                              num_frames, " frames (0:", num_frames, ")"));
  }
  return r;
}

namespace {

// QueryFromMotion and its mirror: the same steps, the features mirrored or not.
absl::StatusOr<EncodedQuery> EncodeQuery(const Motion& motion, const ResolvedRig& rig, const PatternLibrary& library,
                                         const std::optional<FrameRange>& range, const StopToken* stop,
                                         bool mirror) {
  absl::StatusOr<FrameRange> r = ResolveFrameRange(range, motion.num_frames, motion.source_path);
  if (!r.ok()) return r.status();
  const bool whole = r->begin == 0 && r->end == motion.num_frames;
  const Motion sliced = whole ? Motion() : SliceFrames(motion, r->begin, r->end);
  const Motion& m = whole ? motion : sliced;
  absl::StatusOr<EncodedMotion> encoded;
  if (!mirror) {
    encoded = EncodeMotion(m, rig, library, stop);
  } else {
    if (stop != nullptr && stop->CheckNow()) return stop->StopStatus("encoding the query");
    const FeatureMatrix features =
        MirrorFeatures(CanonicalFeatures(m, rig, library.params()), library.params().features);
    encoded = EncodeFeatures(features, MotionInfo::Of(m), library, nullptr, stop);
  }
  if (!encoded.ok()) return encoded.status();
  absl::StatusOr<EncodedQuery> query = QueryFromEncoded(*encoded, std::nullopt);
  if (!query.ok()) return query.status();
  // Segment frames count from the slice's start; report them in the file's.
  for (std::vector<FrameRange>& frames : query->frames) {
    for (FrameRange& f : frames) f = {f.begin + r->begin, f.end + r->begin};
  }
  query->feature_frames = *r;  // the slice's rows, in the file's frames
  return query;
}

}  // namespace

absl::StatusOr<EncodedQuery> QueryFromMotion(const Motion& motion, const ResolvedRig& rig,
                                             const PatternLibrary& library, const std::optional<FrameRange>& range,
                                             const StopToken* stop) {
  return EncodeQuery(motion, rig, library, range, stop, /*mirror=*/false);
}

absl::StatusOr<EncodedQuery> MirroredQueryFromMotion(const Motion& motion, const ResolvedRig& rig,
                                                     const PatternLibrary& library,
                                                     const std::optional<FrameRange>& range,
                                                     const StopToken* stop) {
  return EncodeQuery(motion, rig, library, range, stop, /*mirror=*/true);
}

absl::StatusOr<EncodedQuery> QueryFromEncoded(const EncodedMotion& motion, const std::optional<FrameRange>& range) {
  absl::StatusOr<FrameRange> r = ResolveFrameRange(range, motion.info.num_frames, absl::StrCat("motion ", motion.info.id));
  if (!r.ok()) return r.status();
  EncodedQuery q;
  for (int n = 0; n < kNumBodyNodes; ++n) {
    for (const PatternEntry& e : motion.lists[n]) {
      if (e.end > r->begin && e.begin < r->end) {
        q.lists[n].push_back(e.pattern);
        q.frames[n].push_back({e.begin, e.end});
      }
    }
  }
  // The rows whose times fall in the range: exactly the range, unlike the
  // lists, which keep every segment that overlaps it.
  const double fps = motion.features.fps;
  if (!motion.features.empty() && fps > 0) {
    q.features = SliceFeatures(motion.features, CanonicalFrameAt(r->begin, motion.info.fps, fps),
                               CanonicalFrameAt(r->end, motion.info.fps, fps));
    q.feature_frames = *r;
  }
  return q;
}

EncodedQuery HybridQuery(const std::vector<QueryPart>& parts) {
  EncodedQuery q;
  for (int n = 0; n < kNumBodyNodes; ++n) {
    if (const QueryPart* best = PartFor(NodeAt(n), parts)) {
      q.lists[n] = best->query.lists[n];
      q.frames[n] = best->query.frames[n];
    }
  }
  return q;
}

EncodedQuery HybridQuery(const std::vector<QueryPart>& parts, const FeatureLayout& layout) {
  EncodedQuery q = HybridQuery(parts);
  q.features = HybridFeatures(parts, layout, &q.feature_frames);
  return q;
}

std::vector<QueryPart> MirrorParts(const std::vector<QueryPart>& parts, std::vector<EncodedQuery> mirrored) {
  std::vector<QueryPart> out;
  out.reserve(parts.size());
  for (size_t i = 0; i < parts.size() && i < mirrored.size(); ++i) {
    out.push_back({MirrorNode(parts[i].node), std::move(mirrored[i])});
  }
  return out;
}

absl::Status CheckHybridNodes(const std::vector<BodyNode>& nodes, const std::string& field) {
  if (nodes.empty()) return absl::InvalidArgumentError(absl::StrCat(field, ": a hybrid query needs at least one part"));
  for (size_t i = 0; i < nodes.size(); ++i) {
    for (size_t j = 0; j < i; ++j) {
      const std::string both = absl::StrCat(field, "[", j, "] (", NodeName(nodes[j]), ") and ", field, "[", i, "] (",
                                            NodeName(nodes[i]), ")");
      if (nodes[i] == nodes[j]) {
        return absl::InvalidArgumentError(absl::StrCat(both, " name the same node: give each node at most once"));
      }
      const bool i_under_j = IsUnder(nodes[i], nodes[j]);
      if (i_under_j || IsUnder(nodes[j], nodes[i])) {
        const BodyNode lower = i_under_j ? nodes[i] : nodes[j], upper = i_under_j ? nodes[j] : nodes[i];
        return absl::InvalidArgumentError(absl::StrCat(both, " overlap: ", NodeName(lower), " lies under ",
                                                       NodeName(upper), "; hybrid parts must name disjoint parts of "
                                                       "the body (docs/scoring.md)"));
      }
    }
  }
  return absl::OkStatus();
}

}  // namespace motionsearch
