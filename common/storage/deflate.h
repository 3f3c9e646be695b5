// zlib's deflate for the index sections whose bytes compress well: a shard's
// motions (docs/index-format.md, version 4), whose per-frame feature codes
// are written as differences from the frame before, so that most of them are
// small. zlib (Debian's zlib1g) rather than our own entropy coder: on those
// bytes it comes within 10% of their order-0 entropy, and it is everywhere.
// Thread-safe: values, no shared state.
#ifndef MOTIONSEARCH_COMMON_STORAGE_DEFLATE_H_
#define MOTIONSEARCH_COMMON_STORAGE_DEFLATE_H_

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace motionsearch {

// A zlib stream of `bytes` (level 6): the same bytes give the same stream
// with the same zlib.
std::string DeflateBytes(absl::string_view bytes);

// The `size` bytes a zlib stream holds. DataLoss starting with `where` when
// the stream is damaged, ends early, holds more, or is followed by anything;
// `size` is checked against what deflate can reach from the stream's length
// before anything is allocated, so a damaged size cannot ask for gigabytes.
absl::StatusOr<std::string> InflateBytes(absl::string_view stream, uint64_t size, absl::string_view where);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_STORAGE_DEFLATE_H_
