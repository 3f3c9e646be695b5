// What `motionsearch query` was asked, parsed from its flags once, for
// either backend: the embedded index (--index) or a cluster (--server).
// Plain values.
#ifndef MOTIONSEARCH_CLI_QUERY_PLAN_H_
#define MOTIONSEARCH_CLI_QUERY_PLAN_H_

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "cli/match_flags.h"
#include "common/body/hierarchy.h"
#include "common/search/query.h"
#include "common/search/searcher.h"

namespace motionsearch::cli {

// Where a query, or one part of a hybrid, comes from.
struct QuerySource {
  bool stored = false;  // a take already in the index, by id, rather than a file
  std::string name;     // the motion id, or the file's path
  std::optional<FrameRange> range;
};

// SOURCE of --part: FILE or motion:ID, either with an optional @A:B.
absl::StatusOr<QuerySource> ParseQuerySource(std::string text);

struct QueryPlan {
  std::optional<QuerySource> single;                      // --bvh or --motion, with --frames
  std::vector<std::pair<BodyNode, QuerySource>> parts;    // --part, in order
  SearchOptions options;                                  // --top, --preset, --weights
  MatchOverrides match;                                   // over the index's defaults
  bool include_self = false;
  std::vector<std::string> rig_map_paths;
  std::optional<bool> mirror;  // --mirror / --no-mirror; unset: the index's default
};

}  // namespace motionsearch::cli

#endif  // MOTIONSEARCH_CLI_QUERY_PLAN_H_
