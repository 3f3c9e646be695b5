// motionsearch-grow: grows a benchmark set of variant takes out of real BVH takes.
// Exit status: 0 on success, 1 when writing fails, 2 for bad usage or inputs.
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "tools/grow/grow_set.h"

namespace motionsearch::grow {
namespace {

constexpr int kUsageError = 2;

std::string Usage() {
  return absl::StrCat(
      "usage: motionsearch-grow --out DIR --frames N [--seed S] [--threads T] [--force] INPUT...\n"
      "\n"
      "Writes variants of the BVH takes in INPUT (files, or folders searched recursively) until\n"
      "they hold N frames in all: DIR/<source id>__v<NNN>.bvh, and DIR/variants.tsv listing each\n"
      "variant's source, category (from a manifest.tsv beside the inputs), mirror, speed, warp,\n"
      "noise, frames and seed. A variant is the take time-warped (speed 0.8-1.25 and a smooth\n"
      "monotone wave), mirrored left/right every other time, and perturbed by 1-2 degrees of\n"
      "smooth noise per joint with a +-2% root height change. The originals are not copied.\n"
      "The same arguments give the same files, byte for byte, whatever the thread count.\n"
      "\n"
      "  --out DIR      folder to write (created if missing; must be empty unless --force)\n"
      "  --frames N     total frames to reach, 1-",
      kMaxTargetFrames,
      "\n"
      "  --seed S       64-bit unsigned seed of the whole set (default 1)\n"
      "  --threads T    worker threads, 1-",
      kMaxThreads,
      " (default 2)\n"
      "  --force        write into a non-empty DIR, replacing files of the same names\n"
      "  --help         show this text\n");
}

absl::Status UsageError(absl::string_view message) { return absl::InvalidArgumentError(message); }

// Reads "--name value" or "--name=value" at argv[*i], advancing *i past it.
absl::StatusOr<std::string> FlagValue(const std::string& name, std::optional<std::string> inline_value, int argc,
                                      char** argv, int* i) {
  if (inline_value) return *inline_value;
  if (*i + 1 >= argc) return UsageError(absl::StrCat("--", name, " needs a value"));
  return std::string(argv[++*i]);
}

absl::Status ParseNumberFlag(const std::string& name, const std::string& value, auto* out) {
  if (!absl::SimpleAtoi(value, out)) {
    return UsageError(absl::StrCat("--", name, " wants a whole number in range, got '", value, "'"));
  }
  return absl::OkStatus();
}

absl::Status ApplyFlag(const std::string& name, const std::string& value, GrowOptions* o) {
  if (name == "out") {
    o->out_dir = value;
    return absl::OkStatus();
  }
  if (name == "frames") return ParseNumberFlag(name, value, &o->target_frames);
  if (name == "seed") return ParseNumberFlag(name, value, &o->seed);
  if (name == "threads") return ParseNumberFlag(name, value, &o->threads);
  return UsageError(absl::StrCat("unknown flag '--", name, "'"));
}

// nullopt for --help.
absl::StatusOr<std::optional<GrowOptions>> ParseArgs(int argc, char** argv) {
  GrowOptions o;
  std::vector<std::string> seen;
  bool frames_given = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") return std::optional<GrowOptions>();
    if (arg == "--") {
      o.inputs.insert(o.inputs.end(), argv + i + 1, argv + argc);
      break;
    }
    if (arg.rfind("--", 0) != 0) {
      o.inputs.push_back(arg);
      continue;
    }
    std::string name = arg.substr(2);
    std::optional<std::string> inline_value;
    if (const size_t eq = name.find('='); eq != std::string::npos) {
      inline_value = name.substr(eq + 1);
      name.resize(eq);
    }
    if (std::find(seen.begin(), seen.end(), name) != seen.end()) {
      return UsageError(absl::StrCat("--", name, " given twice"));
    }
    seen.push_back(name);
    if (name == "force") {
      if (inline_value) return UsageError("--force takes no value");
      o.force = true;
      continue;
    }
    absl::StatusOr<std::string> value = FlagValue(name, inline_value, argc, argv, &i);
    if (!value.ok()) return value.status();
    if (absl::Status s = ApplyFlag(name, *value, &o); !s.ok()) return s;
    frames_given |= name == "frames";
  }
  if (o.out_dir.empty()) return UsageError("--out DIR is required");
  if (!frames_given) return UsageError("--frames N is required");
  if (o.inputs.empty()) return UsageError("no INPUT given: name BVH files or folders");
  return std::optional<GrowOptions>(std::move(o));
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

int Run(int argc, char** argv) {
  absl::StatusOr<std::optional<GrowOptions>> options = ParseArgs(argc, argv);
  if (!options.ok()) {
    std::fprintf(stderr, "motionsearch-grow: error: %s\nTry 'motionsearch-grow --help'.\n",
                 std::string(options.status().message()).c_str());
    return kUsageError;
  }
  if (!options->has_value()) {
    std::fputs(Usage().c_str(), stdout);
    return 0;
  }
  const GrowOptions& o = **options;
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

int main(int argc, char** argv) { return motionsearch::grow::Run(argc, argv); }
