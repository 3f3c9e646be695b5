#include "coordinator/topology.h"

#include <map>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/util/files.h"

namespace motionsearch::coordinator {
namespace {

// A topology file is a few lines per shard; anything bigger is a mistake.
constexpr int64_t kMaxTopologyFileBytes = int64_t{1} << 20;

// Addresses are passed to gRPC as they are ("host:port", "dns:///host:port",
// "unix:/path", "ipv6:[::1]:7000"); all need a colon inside. A comma is the
// flags' separator, so in a file it is a slip ("a:1,b:2" for "a:1 b:2").
bool LooksLikeAddress(absl::string_view address) {
  return address.find(':') != absl::string_view::npos && address.back() != ':' && address.front() != ':' &&
         address.find(',') == absl::string_view::npos;
}

absl::Status CheckAddress(absl::string_view address, absl::string_view where) {
  if (LooksLikeAddress(address)) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat(where, ": expected an address HOST:PORT, found '", address, "'"));
}

// Shards 0..N-1 each present, no address used twice.
absl::Status CheckComplete(const std::map<int, std::vector<std::string>>& by_shard, absl::string_view where) {
  if (by_shard.empty()) return absl::InvalidArgumentError(absl::StrCat(where, ": no shards (expected lines 'S ADDR...')"));
  int expected = 0;
  for (const auto& [shard, replicas] : by_shard) {
    if (shard != expected) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": shard ", expected, " is missing (shards must be 0 to ",
                                                     by_shard.rbegin()->first, ", each listed once)"));
    }
    ++expected;
  }
  return absl::OkStatus();
}

Topology FromMap(std::map<int, std::vector<std::string>> by_shard) {
  Topology t;
  for (auto& [shard, replicas] : by_shard) t.shards.push_back(std::move(replicas));
  return t;
}

}  // namespace

absl::StatusOr<Topology> ParseTopology(absl::string_view text, absl::string_view file) {
  std::map<int, std::vector<std::string>> by_shard;
  std::map<int, int> shard_line;
  std::map<std::string, int> address_line;
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_number;
    const std::string where = absl::StrCat(file, ":", line_number);
    line = line.substr(0, line.find('#'));
    const std::vector<absl::string_view> fields = absl::StrSplit(line, absl::ByAnyChar(" \t\r"), absl::SkipEmpty());
    if (fields.empty()) continue;
    int shard = -1;
    if (!absl::SimpleAtoi(fields[0], &shard) || shard < 0 || shard >= kMaxTopologyShards) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": expected a shard number from 0 to ",
                                                     kMaxTopologyShards - 1, ", found '", fields[0], "'"));
    }
    if (auto it = shard_line.find(shard); it != shard_line.end()) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": shard ", shard, " is listed twice (first at line ", it->second, ")"));
    }
    if (fields.size() < 2) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": expected 'S ADDR [ADDR ...]', shard ", shard,
                                                     " has no replica address"));
    }
    std::vector<std::string>& replicas = by_shard[shard];
    for (size_t i = 1; i < fields.size(); ++i) {
      if (absl::Status st = CheckAddress(fields[i], where); !st.ok()) return st;
      const std::string address(fields[i]);
      if (auto it = address_line.find(address); it != address_line.end()) {
        return absl::InvalidArgumentError(
            absl::StrCat(where, ": address ", address, " is listed twice (first at line ", it->second, ")"));
      }
      address_line[address] = line_number;
      replicas.push_back(address);
    }
    shard_line[shard] = line_number;
  }
  if (absl::Status st = CheckComplete(by_shard, file); !st.ok()) return st;
  return FromMap(std::move(by_shard));
}

absl::StatusOr<Topology> ReadTopologyFile(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileToString(path, kMaxTopologyFileBytes, "topology file");
  if (!text.ok()) return text.status();
  return ParseTopology(*text, path);
}

absl::StatusOr<Topology> TopologyFromFlags(const std::vector<std::string>& shard_flags) {
  if (shard_flags.empty()) return absl::InvalidArgumentError("--shard: no shards given");
  if (shard_flags.size() > kMaxTopologyShards) {
    return absl::InvalidArgumentError(absl::StrCat("--shard: at most ", kMaxTopologyShards, " shards"));
  }
  Topology t;
  std::map<std::string, int> address_shard;
  for (size_t s = 0; s < shard_flags.size(); ++s) {
    const std::string where = absl::StrCat("--shard #", s + 1, " (shard ", s, ")");
    std::vector<std::string> replicas;
    for (absl::string_view a : absl::StrSplit(shard_flags[s], ',')) {
      const std::string address(absl::StripAsciiWhitespace(a));
      if (absl::Status st = CheckAddress(address, where); !st.ok()) return st;
      if (auto it = address_shard.find(address); it != address_shard.end()) {
        return absl::InvalidArgumentError(
            absl::StrCat(where, ": address ", address, " is listed twice (also for shard ", it->second, ")"));
      }
      address_shard[address] = static_cast<int>(s);
      replicas.push_back(address);
    }
    t.shards.push_back(std::move(replicas));
  }
  return t;
}

std::string DescribeTopology(const Topology& topology) {
  std::vector<std::string> parts;
  for (int s = 0; s < topology.num_shards(); ++s) {
    parts.push_back(absl::StrCat(s, ": ", absl::StrJoin(topology.shards[s], ", ")));
  }
  return absl::StrJoin(parts, "; ");
}

}  // namespace motionsearch::coordinator
