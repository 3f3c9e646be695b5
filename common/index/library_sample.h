// Which takes the pattern library is fitted on when a repository is larger
// than IndexParams::library_sample_frames (docs/scale.md): whole takes, in an
// order fixed by the take ids and the seed alone, stratified over the source
// takes a grown set's variants come from.
#ifndef MOTIONSEARCH_COMMON_INDEX_LIBRARY_SAMPLE_H_
#define MOTIONSEARCH_COMMON_INDEX_LIBRARY_SAMPLE_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/strings/string_view.h"

namespace motionsearch {

// The take a grown variant comes from: "07_12__v003" -> "07_12" (the ids
// motionsearch-grow writes, `<source>__v<digits>`); any other id is its own.
absl::string_view VariantSource(absl::string_view id);

// A stable 64-bit hash of `text` and `seed` (FNV-1a, then a splitmix64 step):
// the same on every platform and run.
uint64_t StableHash(absl::string_view text, uint64_t seed);

// The order in which takes enter the library's sample: indices into `ids`.
// Per source (VariantSource), its takes are ranked by StableHash of their id;
// takes come rank by rank (one take of every source before a second of any),
// within a rank by StableHash of the source. So a sample of any size is
// spread evenly over the sources, which are spread at random over the
// repository, and the order depends on neither the order of `ids` nor the
// thread count. Ids must be unique.
std::vector<int64_t> LibrarySampleOrder(const std::vector<std::string>& ids, uint64_t seed);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_INDEX_LIBRARY_SAMPLE_H_
