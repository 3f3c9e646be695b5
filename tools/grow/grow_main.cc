// motionsearch-grow: grows a benchmark set of variant takes out of real BVH takes.
// Exit status: 0 on success, 1 when writing fails, 2 for bad usage or inputs.
#include <unistd.h>

#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "common/util/flags.h"
#include "tools/grow/grow_set.h"

namespace motionsearch::grow {
namespace {

constexpr int kUsageError = 2;

flags::VerbSpec Spec() {
  return {"motionsearch-grow",
          "--out DIR --frames N [--seed S] [--threads T] [--force] INPUT...",
          "Writes variants of the BVH takes in INPUT (files, or folders searched recursively) until\n"
          "they hold N frames in all: DIR/<source id>__v<NNN>.bvh, and DIR/variants.tsv listing each\n"
          "variant's source, category (from a manifest.tsv beside the inputs), mirror, speed, warp,\n"
          "noise, frames and seed. A variant is the take time-warped (speed 0.8-1.25 and a smooth\n"
          "monotone wave), mirrored left/right every other time, and perturbed by 1-2 degrees of\n"
          "smooth noise per joint with a +-2% root height change. The originals are not copied.\n"
          "The same arguments give the same files, byte for byte, whatever the thread count.",
          {{"out", "DIR", "folder to write (created if missing; must be empty unless --force)"},
           {"frames", "N", absl::StrCat("total frames to reach, 1-", kMaxTargetFrames)},
           {"seed", "S", "64-bit unsigned seed of the whole set (default 1)"},
           {"threads", "T", absl::StrCat("worker threads, 1-", kMaxThreads, " (default 2)")},
           {"force", "", "write into a non-empty DIR, replacing files of the same names"}}};
}

absl::Status UsageError(absl::string_view message) { return absl::InvalidArgumentError(message); }

absl::Status ParseNumberFlag(const flags::Args& args, const std::string& name, auto* out) {
  const std::optional<std::string> value = args.Get(name);
  if (value && !absl::SimpleAtoi(*value, out)) {
    return UsageError(absl::StrCat("--", name, " wants a whole number in range, got '", *value, "'"));
  }
  return absl::OkStatus();
}

absl::StatusOr<GrowOptions> ParseOptions(const flags::Args& args) {
  for (const char* flag : {"out", "frames", "seed", "threads", "force"}) {
    if (args.GetAll(flag).size() > 1) return UsageError(absl::StrCat("--", flag, " given twice"));
  }
  GrowOptions o;
  o.out_dir = args.Get("out").value_or("");
  o.force = args.Has("force");
  o.inputs = args.positional();
  if (absl::Status s = ParseNumberFlag(args, "frames", &o.target_frames); !s.ok()) return s;
  if (absl::Status s = ParseNumberFlag(args, "seed", &o.seed); !s.ok()) return s;
  if (absl::Status s = ParseNumberFlag(args, "threads", &o.threads); !s.ok()) return s;
  if (o.out_dir.empty()) return UsageError("--out DIR is required");
  if (!args.Has("frames")) return UsageError("--frames N is required");
  if (o.inputs.empty()) return UsageError("no INPUT given: name BVH files or folders");
  return o;
}

// One line on stderr: rewritten in place on a terminal, else a new line
// every tenth of the way, so that logs stay short.
class ProgressLine {
 public:
  ProgressLine() : terminal_(::isatty(STDERR_FILENO) == 1) {}
  void Update(const GrowProgress& p) {
    const int percent = p.frames_total > 0 ? static_cast<int>(100 * p.frames_done / p.frames_total) : 100;
    if (!terminal_ && percent / 10 == last_tenth_) return;
    last_tenth_ = percent / 10;
    std::fprintf(stderr, "%smotionsearch-grow: %d/%d files, %lld/%lld frames (%d%%)%s", terminal_ ? "\r" : "",
                 p.files_done, p.files_total, static_cast<long long>(p.frames_done),
                 static_cast<long long>(p.frames_total), percent, terminal_ ? "" : "\n");
  }
  void Finish() {
    if (terminal_) std::fputc('\n', stderr);
  }

 private:
  const bool terminal_;
  int last_tenth_ = -1;
};

int Run(const std::vector<std::string>& argv) {
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(Spec(), argv, &exit_code, /*allow_positional=*/true);
  if (!args) return exit_code;
  absl::StatusOr<GrowOptions> options = ParseOptions(*args);
  if (!options.ok()) {
    std::fprintf(stderr, "motionsearch-grow: error: %s\nTry 'motionsearch-grow --help'.\n",
                 std::string(options.status().message()).c_str());
    return kUsageError;
  }
  const GrowOptions& o = *options;
  std::fprintf(stderr, "motionsearch-grow: reading the takes\n");
  ProgressLine line;
  absl::StatusOr<GrowSummary> summary = GrowSet(o, [&line](const GrowProgress& p) { line.Update(p); });
  line.Finish();
  if (!summary.ok()) {
    std::fprintf(stderr, "motionsearch-grow: error: %s\n", std::string(summary.status().message()).c_str());
    return absl::IsInvalidArgument(summary.status()) ? kUsageError : 1;
  }
  for (const std::string& note : summary->notes) std::fprintf(stderr, "motionsearch-grow: note: %s\n", note.c_str());
  std::printf("motionsearch-grow: wrote %d variants of %d takes to %s: %lld frames, %lld bytes (seed %llu)\n",
              summary->files, summary->sources, o.out_dir.c_str(), static_cast<long long>(summary->frames),
              static_cast<long long>(summary->bytes), static_cast<unsigned long long>(o.seed));
  std::printf("  list: %s/variants.tsv\n", o.out_dir.c_str());
  return 0;
}

}  // namespace
}  // namespace motionsearch::grow

int main(int argc, char** argv) {
  return motionsearch::grow::Run(std::vector<std::string>(argv + 1, argv + argc));
}
