// Checks pattern lists that come from outside the process (a query over the
// wire, a shard file) before they are scored: the scorer indexes the dissimilarity maps by
// pattern id and builds a table of K x |query| floats per node, so an id out
// of range would read out of bounds and a huge query would exhaust memory.
// Pure function; thread-safe.
#ifndef MOTIONSEARCH_COMMON_SEARCH_QUERY_CHECK_H_
#define MOTIONSEARCH_COMMON_SEARCH_QUERY_CHECK_H_

#include <cstdint>

#include "absl/status/status.h"
#include "common/index/encoded_motion.h"  // CheckMotionPatterns, for the callers that check both
#include "common/library/pattern_library.h"
#include "common/search/query.h"

namespace motionsearch {

// The most dissimilarity-table entries (patterns x query segments, summed
// over nodes) one query may need: 256 MB of floats. A 10-minute query on a
// library of a few thousand patterns per node stays far below it.
inline constexpr int64_t kMaxQueryTableEntries = int64_t{1} << 26;

// InvalidArgument naming the node and position of a pattern id outside
// [0, library.num_patterns(node)), or saying how far over the bound the query is.
// Also checks the query's per-frame features: none, or the library's
// layout (InvalidArgument naming the features otherwise).
absl::Status CheckEncodedQuery(const EncodedQuery& query, const PatternLibrary& library);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_SEARCH_QUERY_CHECK_H_
