// Which shard servers the coordinator calls: for every shard 0..N-1, the
// addresses of its replicas. From a file (format in docs/cluster.md) or from
// repeated --shard ADDR[,ADDR...] flags in shard order. Plain values;
// thread-safe.
#ifndef MOTIONSEARCH_COORDINATOR_TOPOLOGY_H_
#define MOTIONSEARCH_COORDINATOR_TOPOLOGY_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace motionsearch::coordinator {

struct Topology {
  // shards[s]: the replica addresses of shard s, in the order given; never empty.
  std::vector<std::vector<std::string>> shards;
  int num_shards() const { return static_cast<int>(shards.size()); }
};

// The largest shard count accepted, to catch a typo such as "1000000 host:1".
inline constexpr int kMaxTopologyShards = 4096;

// One shard per line that is neither empty nor a '#' comment (a '#' also
// ends a line early): "S ADDR [ADDR ...]". Every shard 0..N-1 exactly once,
// in any order; no address twice. InvalidArgument "FILE:LINE: expected ...,
// found ..." for a bad line, "FILE: ..." for a shard that is missing.
absl::StatusOr<Topology> ParseTopology(absl::string_view text, absl::string_view file);
absl::StatusOr<Topology> ReadTopologyFile(const std::string& path);

// The values of repeated --shard flags, shard 0 first: each is a
// comma-separated list of one shard's replicas.
absl::StatusOr<Topology> TopologyFromFlags(const std::vector<std::string>& shard_flags);

// "0: a:1, b:2; 1: c:3", for logs.
std::string DescribeTopology(const Topology& topology);

}  // namespace motionsearch::coordinator

#endif  // MOTIONSEARCH_COORDINATOR_TOPOLOGY_H_
