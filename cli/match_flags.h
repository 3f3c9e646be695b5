// The query-time constants of Algorithm 2 and propagation as flags, shared
// by the verbs that search (query, eval, tune). Flags override the index's
// defaults (common/search/match_defaults.h) field by field, so a query that
// names none uses what the index says, wherever it runs.
#ifndef MOTIONSEARCH_CLI_MATCH_FLAGS_H_
#define MOTIONSEARCH_CLI_MATCH_FLAGS_H_

#include <optional>

#include "absl/status/statusor.h"
#include "common/util/flags.h"
#include "common/search/scoring.h"

namespace motionsearch::cli {

// What the flags set; unset fields keep the defaults they are laid over.
struct MatchOverrides {
  std::optional<MatchMode> mode;
  std::optional<float> max_tolerance;
  std::optional<int> min_con_num;
  std::optional<float> alpha;
  std::optional<bool> salience;

  // Salience is dropped when the mode comes out whole and --salience was not given.
  MatchParams Over(MatchParams defaults) const;
};

// `spec` with --match, --max-tolerance, --min-con-num, --alpha, --salience and --paper added.
flags::VerbSpec WithMatchFlags(flags::VerbSpec spec);
// InvalidArgument on a bad value. --paper sets all five to the paper's
// reproduction (salience off), then the other flags override it.
absl::StatusOr<MatchOverrides> ParseMatchFlags(const flags::Args& args);

}  // namespace motionsearch::cli

#endif  // MOTIONSEARCH_CLI_MATCH_FLAGS_H_
