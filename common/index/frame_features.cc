#include "common/index/frame_features.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"

namespace motionsearch {

FeatureLayout FeatureLayoutOf(const PatternLibrary& library) {
  FeatureLayout layout;
  for (int g = 0; g < kFeatureGroups; ++g) {
    const Pca& pca = library.node(kFeatureGroupNodes[g]).frame_pca;
    layout.offset[g] = layout.total_dims;
    layout.dims[g] = std::min(kFeatureDimsPerGroup, pca.output_dims());
    layout.total_dims += layout.dims[g];
    for (int d = 0; d < layout.dims[g]; ++d) {
      const float variance = pca.variances[d];
      // A dimension with no spread (or a damaged variance) still gets a
      // usable step; its codes are all about 0 anyway.
      const bool usable = std::isfinite(variance) && variance > 0;
      layout.variance.push_back(usable ? variance : 0.0f);
      layout.step.push_back(usable ? kQuantizationSigmas * std::sqrt(variance) / 127.0f : 1.0f);
    }
  }
  return layout;
}

FrameFeatures EmptyFeatures(const FeatureLayout& layout, int num_frames, double fps) {
  FrameFeatures f;
  f.fps = fps;
  f.dims = layout.total_dims;
  f.codes.assign(static_cast<size_t>(std::max(0, num_frames)) * f.dims, 0);
  return f;
}

void QuantizeGroup(const Eigen::MatrixXf& projected, int group, const FeatureLayout& layout, FrameFeatures* out) {
  const int frames = std::min<int>(out->num_frames(), static_cast<int>(projected.rows()));
  const int first = layout.offset[group];
  for (int f = 0; f < frames; ++f) {
    int8_t* row = out->codes.data() + static_cast<size_t>(f) * out->dims + first;
    for (int d = 0; d < layout.dims[group]; ++d) {
      const float code = std::nearbyint(projected(f, d) / layout.step[first + d]);
      // NaN (never from finite joint angles) would be undefined to cast: it becomes 0.
      row[d] = static_cast<int8_t>(std::isnan(code) ? 0.0f : std::clamp(code, -127.0f, 127.0f));
    }
  }
}

FrameFeatures SliceFeatures(const FrameFeatures& features, int begin, int end) {
  FrameFeatures out;
  out.fps = features.fps;
  out.dims = features.dims;
  begin = std::clamp(begin, 0, features.num_frames());
  end = std::clamp(end, begin, features.num_frames());
  out.codes.assign(features.codes.begin() + static_cast<size_t>(begin) * features.dims,
                   features.codes.begin() + static_cast<size_t>(end) * features.dims);
  return out;
}

int CanonicalFrameCount(int source_frames, double source_fps, double canonical_fps) {
  if (source_frames <= 0) return 0;
  // As CanonicalFeatures decides whether to resample, and as Resample counts.
  if (std::abs(source_fps - canonical_fps) < 1e-9) return source_frames;
  // A rate no reader accepts (0 in a damaged file) has no rows, so the check fails cleanly.
  if (!(source_fps > 0) || !std::isfinite(source_fps)) return 0;
  const double rows = std::floor((source_frames - 1) / source_fps * canonical_fps + 1e-9) + 1;
  return rows >= std::numeric_limits<int>::max() ? std::numeric_limits<int>::max() : static_cast<int>(rows);
}

int CanonicalFrameAt(int source_frame, double source_fps, double canonical_fps) {
  if (std::abs(source_fps - canonical_fps) < 1e-9) return source_frame;
  const double at = std::ceil(source_frame * canonical_fps / source_fps - 1e-9);
  // Clamped before the cast, which a rate of 0 from a damaged peer would overflow.
  if (!(at > 0)) return 0;
  return at >= std::numeric_limits<int>::max() ? std::numeric_limits<int>::max() : static_cast<int>(at);
}

absl::Status CheckFeatureShape(const FrameFeatures& features, const FeatureLayout& layout, double canonical_fps,
                               int num_frames, bool allow_empty) {
  if (allow_empty && features.dims == 0 && features.codes.empty()) return absl::OkStatus();
  if (features.fps != canonical_fps) {
    return absl::InvalidArgumentError(absl::StrCat("frame features are at ", features.fps,
                                                   " fps, but the library's canonical rate is ", canonical_fps));
  }
  if (features.dims != layout.total_dims) {
    return absl::InvalidArgumentError(absl::StrCat("frame features have ", features.dims,
                                                   " values per frame, but the library's layout has ",
                                                   layout.total_dims));
  }
  if (features.codes.size() != static_cast<size_t>(num_frames) * features.dims) {
    return absl::InvalidArgumentError(absl::StrCat("frame features hold ", features.codes.size(), " values, expected ",
                                                   num_frames, " frames x ", features.dims));
  }
  return absl::OkStatus();
}

}  // namespace motionsearch
