// motionsearch-synth: writes a folder of labeled synthetic BVH takes.
// Exit status: 0 on success, 1 when writing fails, 2 for bad usage.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/util/flags.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch::synth {
namespace {

constexpr int kUsageError = 2;

flags::VerbSpec Spec() {
  return {"motionsearch-synth",
          "--out DIR [--per-class N] [--seed S] [--fps F] [--classes A,B,...]",
          "Writes N synthetic takes of each class on the CMU 31-joint skeleton as DIR/<class>_<NN>.bvh,\n"
          "and DIR/labels.tsv with each take's class, seed and parameters. The same seed gives the same\n"
          "files, byte for byte.",
          {{"out", "DIR", "folder to write (created if missing)"},
           {"per-class", "N", "takes per class, 1-9999 (default 5)"},
           {"seed", "S", "64-bit unsigned seed of the whole set (default 1)"},
           {"fps", "F", "frames per second, 1-1000 (default 120)"},
           {"classes", "A,B,...", absl::StrCat("classes to write (default all: ", absl::StrJoin(SyntheticClassNames(), ","), ")")}}};
}

absl::Status UsageError(absl::string_view message) { return absl::InvalidArgumentError(message); }

absl::StatusOr<SetOptions> ParseOptions(const flags::Args& args) {
  for (const char* flag : {"out", "per-class", "seed", "fps", "classes"}) {
    if (args.GetAll(flag).size() > 1) return UsageError(absl::StrCat("--", flag, " given twice"));
  }
  SetOptions o;
  const std::optional<std::string> out = args.Get("out");
  if (!out || out->empty()) return UsageError("--out DIR is required");
  o.out_dir = *out;
  if (auto v = args.Get("per-class"); v && !absl::SimpleAtoi(*v, &o.per_class)) {
    return UsageError(absl::StrCat("--per-class wants a whole number, got '", *v, "'"));
  }
  if (auto v = args.Get("seed"); v && !absl::SimpleAtoi(*v, &o.seed)) {
    return UsageError(absl::StrCat("--seed wants an unsigned 64-bit number, got '", *v, "'"));
  }
  if (auto v = args.Get("fps"); v && (!absl::SimpleAtod(*v, &o.fps) || !std::isfinite(o.fps))) {
    return UsageError(absl::StrCat("--fps wants a number, got '", *v, "'"));
  }
  if (auto v = args.Get("classes")) o.classes = absl::StrSplit(*v, ',');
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

int Run(const std::vector<std::string>& argv) {
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(Spec(), argv, &exit_code);
  if (!args) return exit_code;
  absl::StatusOr<SetOptions> options = ParseOptions(*args);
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

int main(int argc, char** argv) {
  return motionsearch::synth::Run(std::vector<std::string>(argv + 1, argv + argc));
}
