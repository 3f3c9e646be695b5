// Client input inside error messages, bounded: an error that quotes what a
// caller sent must not grow with what the caller sent (a 100 KB file name
// would otherwise come back as a 100 KB message, which gRPC turns into a
// misleading RESOURCE_EXHAUSTED "metadata size exceeds limit").
// Pure functions; thread-safe. docs/limits.md.
#ifndef MOTIONSEARCH_COMMON_UTIL_QUOTE_H_
#define MOTIONSEARCH_COMMON_UTIL_QUOTE_H_

#include <cstddef>
#include <string>

#include "absl/strings/string_view.h"

namespace motionsearch {

// The most bytes of client input an error message quotes.
inline constexpr size_t kMaxQuotedBytes = 200;
// The most bytes of a whole error message sent to a caller.
inline constexpr size_t kMaxErrorMessageBytes = 1024;

// `text` for an error message, without quotes around it: control characters
// and bytes that are not valid UTF-8 escaped (\n, \x01, ...), and cut after
// `max_bytes` bytes of input with "…(N more bytes)".
std::string QuoteForError(absl::string_view text, size_t max_bytes = kMaxQuotedBytes);

// A whole message cut to at most `max_bytes` bytes (at a UTF-8 character
// boundary), ending in "…(N more bytes)" when cut. Unchanged when short.
std::string CapErrorMessage(absl::string_view message, size_t max_bytes = kMaxErrorMessageBytes);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_UTIL_QUOTE_H_
