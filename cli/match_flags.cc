#include "cli/match_flags.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/numbers.h"
#include "common/search/match_defaults.h"

namespace motionsearch::cli {

MatchParams MatchOverrides::Over(MatchParams defaults) const {
  if (mode) defaults.mode = *mode;
  if (max_tolerance) defaults.max_tolerance = *max_tolerance;
  if (min_con_num) defaults.min_con_num = *min_con_num;
  if (alpha) defaults.alpha = *alpha;
  if (salience) defaults.salience = *salience;
  DropSalienceOutsideSubsequence(salience.has_value(), &defaults);
  return defaults;
}

flags::VerbSpec WithMatchFlags(flags::VerbSpec spec) {
  spec.flags.insert(spec.flags.end(),
                    {{"match", "MODE", "subsequence (rank takes by their best-matching region) or whole (the paper's "
                                       "whole-take scoring); default: the index's (docs/scoring.md)"},
                     {"max-tolerance", "X", "the paper's MaxTolerance: a quasi-match's largest dissimilarity"},
                     {"min-con-num", "N", "the paper's MinConNum: consecutive quasi-matches before they score"},
                     {"alpha", "A", "the parent's own share in score propagation"},
                     {"salience", "on|off", "subsequence mode: weigh each match by how rare its pattern is in the "
                                            "repository (docs/scoring.md); default: the index's"},
                     {"paper", "", "the paper's reproduction: --match whole --max-tolerance 0.02 --min-con-num 5 "
                                   "--alpha 0.5 --salience off, under any of those flags"}});
  return spec;
}

namespace {

absl::Status ParseUnit(const flags::Args& args, const char* flag, std::optional<float>* out) {
  std::optional<std::string> v = args.Get(flag);
  if (!v) return absl::OkStatus();
  float x;
  if (!absl::SimpleAtof(*v, &x) || !(x >= 0) || x > 1) {
    return absl::InvalidArgumentError(absl::StrCat("--", flag, " takes a number from 0 to 1"));
  }
  *out = x;
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<MatchOverrides> ParseMatchFlags(const flags::Args& args) {
  MatchOverrides out;
  if (args.Has("paper")) {
    const MatchParams paper = PaperMatchParams();
    out = {paper.mode, paper.max_tolerance, paper.min_con_num, paper.alpha, paper.salience};
  }
  if (std::optional<std::string> v = args.Get("match")) {
    out.mode = MatchModeFromName(*v);
    if (!out.mode) return absl::InvalidArgumentError("--match takes subsequence or whole");
  }
  if (absl::Status st = ParseUnit(args, "max-tolerance", &out.max_tolerance); !st.ok()) return st;
  if (std::optional<std::string> v = args.Get("min-con-num")) {
    int n;
    if (!absl::SimpleAtoi(*v, &n) || n < 1) {
      return absl::InvalidArgumentError("--min-con-num takes a whole number of at least 1");
    }
    out.min_con_num = n;
  }
  if (absl::Status st = ParseUnit(args, "alpha", &out.alpha); !st.ok()) return st;
  if (std::optional<std::string> v = args.Get("salience")) {
    if (*v != "on" && *v != "off") return absl::InvalidArgumentError("--salience takes on or off");
    out.salience = *v == "on";
  }
  if (out.salience.value_or(false) && out.mode == MatchMode::kWhole) {
    return absl::InvalidArgumentError("--salience on applies to --match subsequence only");
  }
  return out;
}

}  // namespace motionsearch::cli
