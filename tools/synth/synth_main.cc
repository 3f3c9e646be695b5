// motionsearch-synth: writes a folder of labeled synthetic BVH takes.
// Exit status: 0 on success, 1 when writing fails, 2 for bad usage.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch::synth {
namespace {

constexpr int kUsageError = 2;

std::string Usage() {
  return absl::StrCat(
      "usage: motionsearch-synth --out DIR [--per-class N] [--seed S] [--fps F] [--classes A,B,...]\n"
      "\n"
      "Writes N synthetic takes of each class on the CMU 31-joint skeleton as DIR/<class>_<NN>.bvh,\n"
      "and DIR/labels.tsv with each take's class, seed and parameters. The same seed gives the same\n"
      "files, byte for byte.\n"
      "\n"
      "  --out DIR          folder to write (created if missing)\n"
      "  --per-class N      takes per class, 1-9999 (default 5)\n"
      "  --seed S           64-bit unsigned seed of the whole set (default 1)\n"
      "  --fps F            frames per second, 1-1000 (default 120)\n"
      "  --classes A,B,...  classes to write (default all: ",
      absl::StrJoin(SyntheticClassNames(), ","),
      ")\n"
      "  --help             show this text\n");
}

absl::Status UsageError(absl::string_view message) { return absl::InvalidArgumentError(message); }

// "--name value" and "--name=value" for the flags below; anything else is an error.
absl::StatusOr<std::map<std::string, std::string>> SplitFlags(int argc, char** argv) {
  static const std::vector<std::string> kFlags = {"out", "per-class", "seed", "fps", "classes"};
  std::map<std::string, std::string> flags;
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") return std::map<std::string, std::string>{{"help", ""}};
    if (arg.rfind("--", 0) != 0) return UsageError(absl::StrCat("unexpected argument '", arg, "'"));
    std::string name = arg.substr(2);
    std::optional<std::string> value;
    if (const size_t eq = name.find('='); eq != std::string::npos) {
      value = name.substr(eq + 1);
      name.resize(eq);
    }
    if (std::find(kFlags.begin(), kFlags.end(), name) == kFlags.end()) {
      return UsageError(absl::StrCat("unknown flag '--", name, "'"));
    }
    if (!value) {
      if (i + 1 >= argc) return UsageError(absl::StrCat("--", name, " needs a value"));
      value = argv[++i];
    }
    if (!flags.emplace(name, *value).second) return UsageError(absl::StrCat("--", name, " given twice"));
  }
  return flags;
}

absl::StatusOr<SetOptions> ParseOptions(const std::map<std::string, std::string>& flags) {
  SetOptions o;
  const auto it = flags.find("out");
  if (it == flags.end() || it->second.empty()) return UsageError("--out DIR is required");
  o.out_dir = it->second;
  if (auto f = flags.find("per-class"); f != flags.end() && !absl::SimpleAtoi(f->second, &o.per_class)) {
    return UsageError(absl::StrCat("--per-class wants a whole number, got '", f->second, "'"));
  }
  if (auto f = flags.find("seed"); f != flags.end() && !absl::SimpleAtoi(f->second, &o.seed)) {
    return UsageError(absl::StrCat("--seed wants an unsigned 64-bit number, got '", f->second, "'"));
  }
  if (auto f = flags.find("fps"); f != flags.end() && (!absl::SimpleAtod(f->second, &o.fps) || !std::isfinite(o.fps))) {
    return UsageError(absl::StrCat("--fps wants a number, got '", f->second, "'"));
  }
  if (auto f = flags.find("classes"); f != flags.end()) {
    o.classes = absl::StrSplit(f->second, ',');
  }
  return o;
}

// Per class: takes, total and range of durations.
void PrintSummary(const SetOptions& o, const std::vector<WrittenTake>& takes) {
  std::printf("motionsearch-synth: wrote %zu takes to %s (seed %llu, %g fps)\n", takes.size(), o.out_dir.c_str(),
              static_cast<unsigned long long>(o.seed), o.fps);
  for (size_t i = 0; i < takes.size();) {
    const std::string& name = takes[i].params.class_name;
    int count = 0;
    double total = 0, shortest = 1e300, longest = 0;
    for (; i < takes.size() && takes[i].params.class_name == name; ++i, ++count) {
      const double d = takes[i].params.duration_s();
      total += d;
      shortest = std::min(shortest, d);
      longest = std::max(longest, d);
    }
    std::printf("  %-6s %4d takes  %7.1f s  (%.1f-%.1f s each)\n", name.c_str(), count, total, shortest, longest);
  }
  std::printf("  labels: %s/labels.tsv\n", o.out_dir.c_str());
}

int Run(int argc, char** argv) {
  absl::StatusOr<std::map<std::string, std::string>> flags = SplitFlags(argc, argv);
  if (flags.ok() && flags->count("help")) {
    std::fputs(Usage().c_str(), stdout);
    return 0;
  }
  absl::StatusOr<SetOptions> options = flags.ok() ? ParseOptions(*flags) : flags.status();
  absl::StatusOr<std::vector<WrittenTake>> takes =
      options.ok() ? WriteSyntheticSet(*options) : absl::StatusOr<std::vector<WrittenTake>>(options.status());
  if (!takes.ok()) {
    std::fprintf(stderr, "motionsearch-synth: error: %s\n", std::string(takes.status().message()).c_str());
    const bool usage = !options.ok() || absl::IsInvalidArgument(takes.status());
    if (usage) std::fputs("Try 'motionsearch-synth --help'.\n", stderr);
    return usage ? kUsageError : 1;
  }
  PrintSummary(*options, *takes);
  return 0;
}

}  // namespace
}  // namespace motionsearch::synth

int main(int argc, char** argv) { return motionsearch::synth::Run(argc, argv); }
