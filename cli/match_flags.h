// The query-time constants of Algorithm 2 and propagation as flags, shared
// by the verbs that search (query, eval).
#ifndef MOTIONSEARCH_CLI_MATCH_FLAGS_H_
#define MOTIONSEARCH_CLI_MATCH_FLAGS_H_

#include <vector>

#include "absl/status/status.h"
#include "cli/args.h"
#include "common/search/scoring.h"

namespace motionsearch::cli {

// `spec` with --max-tolerance, --min-con-num and --alpha added.
VerbSpec WithMatchFlags(VerbSpec spec);
// Overrides the fields of `match` that the flags give; InvalidArgument on a bad value.
absl::Status ParseMatchFlags(const Args& args, MatchParams* match);

}  // namespace motionsearch::cli

#endif  // MOTIONSEARCH_CLI_MATCH_FLAGS_H_
