#include "coordinator/request_cost.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/import/asf_amc_reader.h"
#include "common/import/assimp_reader.h"
#include "common/import/import.h"
#include "common/import/import_cost.h"
#include "common/search/refine.h"
#include "common/util/quote.h"

namespace motionsearch::coordinator {
namespace {

// 1600000 -> "1,600,000".
std::string Grouped(int64_t n) {
  std::string digits = absl::StrCat(n < 0 ? -n : n);
  std::string out;
  for (size_t i = 0; i < digits.size(); ++i) {
    if (i > 0 && (digits.size() - i) % 3 == 0) out += ',';
    out += digits[i];
  }
  return n < 0 ? "-" + out : out;
}

// Frames of `frames` source frames at `fps` once resampled to `canonical_fps`
// (Resample: floor(duration x rate) + 1).
int64_t CanonicalFrames(int64_t frames, double fps, double canonical_fps) {
  if (frames <= 0 || fps <= 0) return 0;
  const double duration = static_cast<double>(frames - 1) / fps;
  return static_cast<int64_t>(std::floor(duration * canonical_fps + 1e-9)) + 1;
}

std::string LowerExtension(const std::string& name) {
  return absl::AsciiStrToLower(std::filesystem::path(name).extension().string());
}

struct SourceCost {
  int64_t bytes = 0;
  int64_t canonical_frames = 0;
};

absl::StatusOr<SourceCost> FileCost(const v1::MotionFile& file, const v1::MotionSource& source, const std::string& field,
                                    double canonical_fps, const RequestLimits& limits) {
  const std::string quoted = QuoteForError(file.name());
  if (file.name().empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ".file.name is empty: its extension (.bvh, .amc, .fbx, .glb, .gltf) gives the format"));
  }
  const std::string ext = LowerExtension(file.name());
  // The stem names the query take (its id): " .bvh" has none to speak of.
  if (absl::StripAsciiWhitespace(std::filesystem::path(file.name()).stem().string()).empty() && !ext.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ".file.name '", quoted, "': expected a name before the extension"));
  }
  absl::StatusOr<ImportCost> cost;
  if (ext == ".bvh") {
    cost = EstimateBvhCost(file.content(), quoted);
  } else if (ext == ".amc") {
    if (file.asf_content().empty()) {
      return absl::InvalidArgumentError(absl::StrCat(quoted, ": an .amc file needs its .asf skeleton in asf_content"));
    }
    cost = EstimateAsfAmcCost(file.asf_content(), absl::StrCat(quoted, " (asf_content)"), file.content(), quoted,
                              kCmuAmcFps);
  } else if (IsAssimpExtension(ext)) {
    cost = EstimateAssimpCost(file.content(), file.name());
  } else {
    return absl::InvalidArgumentError(absl::StrCat(quoted, ": expected a ", kMotionFileExtensions, " file (", field,
                                                   ".file.name's extension gives the format)"));
  }
  if (!cost.ok()) return cost.status();

  // The frames the query uses: its range (clipped to the take), else all.
  int64_t used = cost->frames;
  if (source.has_frames()) {
    const int64_t begin = std::max<int64_t>(0, source.frames().begin());
    const int64_t end = source.frames().end() == 0 ? cost->frames : std::min<int64_t>(cost->frames, source.frames().end());
    used = std::max<int64_t>(0, end - begin);
  }
  SourceCost out;
  out.canonical_frames = CanonicalFrames(used, cost->fps, canonical_fps);
  const int64_t per_frame = cost->joints * kMotionBytesPerJointFrame;
  out.bytes = cost->text_bytes + cost->motion_bytes() + (used < cost->frames ? used * per_frame : 0) +
              out.canonical_frames * (per_frame + kEncodeBytesPerCanonicalFrame);
  if (out.bytes > limits.max_request_bytes) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "query file %s: %s frames x %d joints would need ~%s; this server allows %s per request (--max-request-mb)",
        quoted, Grouped(cost->frames), cost->joints, HumanBytes(out.bytes), HumanBytes(limits.max_request_bytes)));
  }
  if (out.canonical_frames > limits.max_query_frames) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "query file %s: %s frames at %.4g fps are %s frames at the library's %.4g fps; this server allows %s per "
        "query (--max-query-frames); send a shorter range (frames)",
        quoted, Grouped(used), cost->fps, Grouped(out.canonical_frames), canonical_fps, Grouped(limits.max_query_frames)));
  }
  return out;
}

absl::StatusOr<SourceCost> SourceCostOf(const v1::MotionSource& source, const std::string& field, double canonical_fps,
                                        const RequestLimits& limits) {
  if (source.has_file()) return FileCost(source.file(), source, field, canonical_fps, limits);
  return SourceCost{kStoredSourceBytes, 0};  // a stored take, or nothing (EncodeSource says what is missing)
}

}  // namespace

std::string HumanBytes(int64_t bytes) {
  // Binary units, as the --max-*-mb flags count them.
  const double b = static_cast<double>(bytes);
  if (b >= (1 << 30)) return absl::StrFormat("%.1f GB", b / (1 << 30));
  if (b >= (1 << 20)) return absl::StrFormat("%.0f MB", b / (1 << 20));
  return absl::StrFormat("%.0f KB", b / (1 << 10));
}

absl::StatusOr<RequestCost> EstimateRequestCost(const v1::SearchRequest& request, double canonical_fps,
                                                int num_shards, const RequestLimits& limits, bool mirror) {
  RequestCost cost;
  auto add = [&](const v1::MotionSource& source, const std::string& field) -> absl::Status {
    absl::StatusOr<SourceCost> c = SourceCostOf(source, field, canonical_fps, limits);
    if (!c.ok()) return c.status();
    cost.bytes += c->bytes;
    // The mirror is a second encoding of the same frames; a stored take's
    // comes from its file, read on top of the fetched lists.
    if (mirror) cost.bytes += source.has_file() ? c->canonical_frames * kEncodeBytesPerCanonicalFrame : kStoredSourceBytes;
    cost.longest_query_frames = std::max(cost.longest_query_frames, c->canonical_frames);
    return absl::OkStatus();
  };
  if (request.has_query()) {
    if (absl::Status st = add(request.query(), "query"); !st.ok()) return st;
  }
  for (int i = 0; i < request.parts_size(); ++i) {
    if (absl::Status st = add(request.parts(i).source(), absl::StrCat("parts[", i, "].source")); !st.ok()) return st;
  }
  const int64_t top_n = request.top_n() > 0 ? request.top_n() : 10;
  // Refined, a shard answers with all its RefineCandidateCount candidates
  // (docs/refinement.md, "Across shards"), the mirror's besides.
  const int64_t hits_per_shard = std::max<int64_t>(top_n, kRefineCandidates) * (mirror ? 2 : 1);
  cost.bytes += hits_per_shard * std::max(1, num_shards) * kHitBytes;
  if (cost.bytes > limits.max_request_bytes) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "this request (%d part(s), top_n %d, %d shards) would need ~%s; this server allows %s per request "
        "(--max-request-mb)",
        std::max(1, request.parts_size()), top_n, num_shards, HumanBytes(cost.bytes),
        HumanBytes(limits.max_request_bytes)));
  }
  return cost;
}

}  // namespace motionsearch::coordinator
