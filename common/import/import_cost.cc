#include "common/import/import_cost.h"

#include <cstring>

#include "absl/status/status.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/util/quote.h"
#include "common/import/assimp_reader.h"
#include "common/import/bvh_reader.h"
#include "common/import/import.h"

namespace motionsearch {
namespace {

// Calls `f` with every line of `text`, blanks at both ends stripped.
template <typename F>
void ForEachLine(absl::string_view text, F f) {
  const char* p = text.data();
  const char* end = p + text.size();
  while (p < end) {
    const char* nl = static_cast<const char*>(std::memchr(p, '\n', end - p));
    const char* line_end = nl == nullptr ? end : nl;
    f(absl::StripAsciiWhitespace(absl::string_view(p, line_end - p)));
    p = line_end + 1;
  }
}

bool IsWholeNumber(absl::string_view s) {
  if (s.empty()) return false;
  for (char c : s) {
    if (!absl::ascii_isdigit(static_cast<unsigned char>(c))) return false;
  }
  return true;
}

absl::Status CheckFileSize(absl::string_view file, size_t bytes, const ImportLimits& limits) {
  if (static_cast<int64_t>(bytes) <= limits.max_file_bytes) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat(file, ": expected at most ", limits.max_file_bytes,
                                                 " bytes (ImportLimits::max_file_bytes), found ", bytes));
}

}  // namespace

absl::StatusOr<ImportCost> EstimateBvhCost(absl::string_view text, absl::string_view file,
                                           const ImportLimits& limits) {
  absl::StatusOr<BvhHeader> header = ParseBvhHeader(text, file, limits);
  if (!header.ok()) return header.status();
  ImportCost cost;
  cost.text_bytes = static_cast<int64_t>(text.size());
  cost.joints = header->joints;
  cost.channels = header->channels;
  cost.frames = header->frames;
  cost.fps = 1.0 / header->frame_time;
  return cost;
}

absl::StatusOr<ImportCost> EstimateAsfAmcCost(absl::string_view asf_text, absl::string_view asf_file,
                                              absl::string_view amc_text, absl::string_view amc_file, double fps,
                                              const ImportLimits& limits) {
  if (absl::Status s = CheckFileSize(asf_file, asf_text.size(), limits); !s.ok()) return s;
  if (absl::Status s = CheckFileSize(amc_file, amc_text.size(), limits); !s.ok()) return s;
  ImportCost cost;
  cost.text_bytes = static_cast<int64_t>(asf_text.size() + amc_text.size());
  cost.fps = fps;
  int bones = 0;
  bool in_bonedata = false;
  ForEachLine(asf_text, [&](absl::string_view line) {
    if (!line.empty() && line[0] == ':') in_bonedata = absl::StartsWith(line, ":bonedata");
    if (in_bonedata && line == "begin") ++bones;
  });
  cost.joints = bones + 1;  // and the root
  if (cost.joints > limits.max_joints) {
    return absl::InvalidArgumentError(absl::StrCat(asf_file, ": expected at most ", limits.max_joints,
                                                   " bones (ImportLimits::max_joints), found ", bones));
  }
  ForEachLine(amc_text, [&](absl::string_view line) {
    if (IsWholeNumber(line)) ++cost.frames;
  });
  if (cost.frames > limits.max_frames) {
    return absl::InvalidArgumentError(absl::StrCat(amc_file, ": expected at most ", limits.max_frames,
                                                   " frames (ImportLimits::max_frames), found ", cost.frames));
  }
  return cost;
}

absl::StatusOr<ImportCost> EstimateAssimpCost(absl::string_view bytes, absl::string_view file,
                                              const ImportLimits& limits) {
  absl::StatusOr<Motion> motion = OnlyTake(ParseAssimp(bytes, file, limits), QuoteForError(file));
  if (!motion.ok()) return motion.status();
  ImportCost cost;
  cost.text_bytes = static_cast<int64_t>(bytes.size());
  cost.joints = motion->skeleton.num_joints();
  cost.channels = motion->skeleton.num_channels();
  cost.frames = motion->num_frames;
  cost.fps = motion->fps;
  return cost;
}

}  // namespace motionsearch
