#include "common/index/library_sample.h"

#include <algorithm>
#include <numeric>
#include <tuple>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/ascii.h"

namespace motionsearch {

absl::string_view VariantSource(absl::string_view id) {
  const size_t mark = id.rfind("__v");
  if (mark == absl::string_view::npos || mark == 0 || mark + 3 == id.size()) return id;
  for (size_t i = mark + 3; i < id.size(); ++i) {
    if (!absl::ascii_isdigit(static_cast<unsigned char>(id[i]))) return id;
  }
  return id.substr(0, mark);
}

uint64_t StableHash(absl::string_view text, uint64_t seed) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (char c : text) {
    h ^= static_cast<unsigned char>(c);
    h *= 0x100000001b3ull;
  }
  uint64_t z = h ^ (seed + 0x9e3779b97f4a7c15ull);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

std::vector<int64_t> LibrarySampleOrder(const std::vector<std::string>& ids, uint64_t seed) {
  const int64_t n = static_cast<int64_t>(ids.size());
  std::vector<uint64_t> take_hash(n), source_hash(n);
  absl::flat_hash_map<absl::string_view, std::vector<int64_t>> by_source;
  for (int64_t i = 0; i < n; ++i) {
    take_hash[i] = StableHash(ids[i], seed);
    const absl::string_view source = VariantSource(ids[i]);
    source_hash[i] = StableHash(source, seed ^ 0x5851f42d4c957f2dull);
    by_source[source].push_back(i);
  }
  // Ties of a 64-bit hash are all but impossible; the id breaks them anyway.
  std::vector<int64_t> rank(n);
  for (auto& [source, takes] : by_source) {
    std::sort(takes.begin(), takes.end(), [&](int64_t a, int64_t b) {
      return std::tie(take_hash[a], ids[a]) < std::tie(take_hash[b], ids[b]);
    });
    for (size_t r = 0; r < takes.size(); ++r) rank[takes[r]] = static_cast<int64_t>(r);
  }
  std::vector<int64_t> order(n);
  std::iota(order.begin(), order.end(), int64_t{0});
  std::sort(order.begin(), order.end(), [&](int64_t a, int64_t b) {
    return std::tie(rank[a], source_hash[a], ids[a]) < std::tie(rank[b], source_hash[b], ids[b]);
  });
  return order;
}

}  // namespace motionsearch
