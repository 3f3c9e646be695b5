#include "common/storage/deflate.h"

#include <cstdint>
#include <random>
#include <string>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

std::string RandomBytes(size_t n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::string s(n, '\0');
  for (char& c : s) c = static_cast<char>(rng() & 0xff);
  return s;
}

TEST(DeflateTest, RoundTripsWhatItCompresses) {
  for (const std::string& bytes : {std::string(), std::string("a"), std::string(100000, 'x'), RandomBytes(70000, 1)}) {
    const std::string stream = DeflateBytes(bytes);
    absl::StatusOr<std::string> back = InflateBytes(stream, bytes.size(), "s.mss");
    ASSERT_TRUE(back.ok()) << back.status();
    EXPECT_EQ(*back, bytes);
    EXPECT_EQ(DeflateBytes(bytes), stream);  // the same bytes, the same stream
  }
  EXPECT_LT(DeflateBytes(std::string(100000, 'x')).size(), 1000u);
}

TEST(DeflateTest, AWrongSizeIsDataLoss) {
  const std::string bytes = RandomBytes(5000, 2);
  const std::string stream = DeflateBytes(bytes);
  absl::Status st = InflateBytes(stream, bytes.size() + 1, "s.mss").status();
  EXPECT_EQ(st.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(std::string(st.message()), StartsWith("s.mss: the compressed data holds 5000 bytes, not 5001"));
  st = InflateBytes(stream, bytes.size() - 1, "s.mss").status();
  EXPECT_EQ(st.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(std::string(st.message()), HasSubstr("holds more than 4999 bytes"));
}

TEST(DeflateTest, DamagedCutOrPaddedStreamsAreDataLoss) {
  const std::string bytes = RandomBytes(5000, 3);
  const std::string stream = DeflateBytes(bytes);
  std::string damaged = stream;
  damaged[stream.size() / 2] ^= 0x5a;
  EXPECT_EQ(InflateBytes(damaged, bytes.size(), "s.mss").status().code(), absl::StatusCode::kDataLoss);
  const absl::Status cut = InflateBytes(stream.substr(0, stream.size() - 10), bytes.size(), "s.mss").status();
  EXPECT_EQ(cut.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(std::string(cut.message()), HasSubstr("damaged or cut short"));
  const absl::Status padded = InflateBytes(stream + "zz", bytes.size(), "s.mss").status();
  EXPECT_EQ(padded.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(std::string(padded.message()), HasSubstr("2 bytes after the compressed data"));
  EXPECT_EQ(InflateBytes("", 10, "s.mss").status().code(), absl::StatusCode::kDataLoss);
}

TEST(DeflateTest, ASizeNoStreamCanReachIsRefusedBeforeAllocating) {
  const absl::Status st = InflateBytes(DeflateBytes("abc"), uint64_t{1} << 60, "s.mss").status();
  EXPECT_EQ(st.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(std::string(st.message()), HasSubstr("cannot come from"));
}

}  // namespace
}  // namespace motionsearch
