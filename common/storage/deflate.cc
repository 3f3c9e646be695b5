#include "common/storage/deflate.h"

#include <zlib.h>

#include <algorithm>
#include <limits>

#include "absl/strings/str_cat.h"

namespace motionsearch {
namespace {

// Deflate expands at most 1032 to 1 (RFC 1951: a 258-byte match in as few as
// 2 bits); a zlib stream adds a few bytes of header and checksum.
constexpr uint64_t kMaxDeflateRatio = 1032;
constexpr int kLevel = 6;
// zlib counts input and output in 32-bit uInt: one call takes at most this.
constexpr uint64_t kMaxCall = std::numeric_limits<uInt>::max();

Bytef* In(const char* p) { return reinterpret_cast<Bytef*>(const_cast<char*>(p)); }

}  // namespace

std::string DeflateBytes(absl::string_view bytes) {
  z_stream z{};
  deflateInit(&z, kLevel);
  std::string out;
  out.resize(deflateBound(&z, static_cast<uLong>(bytes.size())));
  size_t in_pos = 0;
  int rc = Z_OK;
  while (rc != Z_STREAM_END) {
    const size_t in_now = std::min<uint64_t>(bytes.size() - in_pos, kMaxCall);
    z.next_in = In(bytes.data() + in_pos);
    z.avail_in = static_cast<uInt>(in_now);
    const bool last = in_pos + in_now == bytes.size();
    if (out.size() - z.total_out < 64) out.resize(out.size() * 2 + 64);
    z.next_out = reinterpret_cast<Bytef*>(out.data() + z.total_out);
    z.avail_out = static_cast<uInt>(std::min<uint64_t>(out.size() - z.total_out, kMaxCall));
    rc = deflate(&z, last ? Z_FINISH : Z_NO_FLUSH);
    in_pos += in_now - z.avail_in;
  }
  out.resize(z.total_out);
  deflateEnd(&z);
  return out;
}

absl::StatusOr<std::string> InflateBytes(absl::string_view stream, uint64_t size, absl::string_view where) {
  if (size > kMaxDeflateRatio * static_cast<uint64_t>(stream.size()) + 64) {
    return absl::DataLossError(
        absl::StrCat(where, ": ", size, " bytes cannot come from ", stream.size(), " compressed bytes"));
  }
  if (size >= kMaxCall || stream.size() > kMaxCall) {
    return absl::DataLossError(absl::StrCat(where, ": ", size, " bytes compressed to ", stream.size(),
                                            ", beyond the 4 GB a section may hold"));
  }
  // One byte to spare: a stream that holds more than `size` fills it.
  std::string out(size + 1, '\0');
  z_stream z{};
  if (inflateInit(&z) != Z_OK) return absl::ResourceExhaustedError(absl::StrCat(where, ": zlib could not start"));
  z.next_in = In(stream.data());
  z.avail_in = static_cast<uInt>(stream.size());
  z.next_out = reinterpret_cast<Bytef*>(out.data());
  z.avail_out = static_cast<uInt>(out.size());
  const int rc = inflate(&z, Z_FINISH);
  const std::string zlib_message = z.msg != nullptr ? z.msg : zError(rc);
  const uint64_t produced = z.total_out;
  const uInt unread = z.avail_in;
  inflateEnd(&z);
  if (produced > size) {
    return absl::DataLossError(absl::StrCat(where, ": the compressed data holds more than ", size, " bytes"));
  }
  if (rc != Z_STREAM_END) {
    return absl::DataLossError(absl::StrCat(where, ": the compressed data is damaged or cut short (zlib: ",
                                            zlib_message, ")"));
  }
  if (produced != size) {
    return absl::DataLossError(absl::StrCat(where, ": the compressed data holds ", produced, " bytes, not ", size));
  }
  if (unread != 0) return absl::DataLossError(absl::StrCat(where, ": ", unread, " bytes after the compressed data"));
  out.resize(size);
  return out;
}

}  // namespace motionsearch
