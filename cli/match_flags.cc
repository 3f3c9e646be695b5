#include "cli/match_flags.h"

#include "absl/strings/numbers.h"

namespace motionsearch::cli {

VerbSpec WithMatchFlags(VerbSpec spec) {
  spec.flags.insert(spec.flags.end(), {{"max-tolerance", "X", "the paper's MaxTolerance: a quasi-match's largest dissimilarity (default 0.02)"},
          {"min-con-num", "N", "the paper's MinConNum: consecutive quasi-matches before they score (default 5)"},
          {"alpha", "A", "the parent's own share in score propagation (default 0.5)"}});
  return spec;
}

absl::Status ParseMatchFlags(const Args& args, MatchParams* match) {
  if (std::optional<std::string> v = args.Get("max-tolerance");
      v && (!absl::SimpleAtof(*v, &match->max_tolerance) || !(match->max_tolerance >= 0) || match->max_tolerance > 1)) {
    return absl::InvalidArgumentError("--max-tolerance takes a number from 0 to 1");
  }
  if (std::optional<std::string> v = args.Get("min-con-num");
      v && (!absl::SimpleAtoi(*v, &match->min_con_num) || match->min_con_num < 1)) {
    return absl::InvalidArgumentError("--min-con-num takes a whole number of at least 1");
  }
  if (std::optional<std::string> v = args.Get("alpha");
      v && (!absl::SimpleAtof(*v, &match->alpha) || !(match->alpha >= 0) || match->alpha > 1)) {
    return absl::InvalidArgumentError("--alpha takes a number from 0 to 1");
  }
  return absl::OkStatus();
}

}  // namespace motionsearch::cli
