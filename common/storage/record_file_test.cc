#include "common/storage/record_file.h"

#include <unistd.h>
#include <xxhash.h>

#include <bit>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

constexpr absl::string_view kName = "lib.msl";

// Payload sizes chosen so that there is padding after the header and between
// sections, an empty section, and binary bytes including zeros.
RecordFile Sample() {
  RecordFile file;
  file.kind = "library";
  file.sections.push_back({"meta", "hello"});
  file.sections.push_back({"empty", ""});
  file.sections.push_back({"patterns", std::string("\x01\x00\x02\xff\x00pattern-data", 17)});
  file.sections.push_back({"tail", "xyz"});
  return file;
}

// The header's size by the layout in docs/index-format.md, for names and a
// kind under 128 bytes (one-byte varint lengths).
size_t HeaderSize(const RecordFile& file) {
  size_t size = 8 + 4 + 1 + file.kind.size() + 4;
  for (const RecordSection& section : file.sections) size += 1 + section.name.size() + 3 * 8;
  return size + 8;
}

absl::Status ParseStatus(absl::string_view bytes, absl::string_view kind = "library") {
  return ParseRecordFile(bytes, kName, kind).status();
}

std::string U64Bytes(uint64_t v) {
  ByteWriter w;
  w.U64(v);
  return w.Take();
}

// A header of one section with the given table values and a valid header
// checksum, so that only the table's consistency with the file is wrong.
std::string OneSectionHeader(uint64_t offset, uint64_t size, uint64_t checksum) {
  ByteWriter w;
  w.U32(kIndexFormatVersion);
  w.String("library");
  w.U32(1);
  w.String("a");
  w.U64(offset);
  w.U64(size);
  w.U64(checksum);
  const std::string header = absl::StrCat(absl::string_view("MSEARCH\0", 8), w.bytes());
  return header + U64Bytes(XXH3_64bits(header.data(), header.size()));
}

// ---------------------------------------------------------------- layout

TEST(RecordFileTest, LayoutMatchesTheDocument) {
  RecordFile file;
  file.kind = "k";
  file.sections.push_back({"s", "abc"});
  const std::string payload_checksum = U64Bytes(XXH3_64bits("abc", 3));
  // 8 + 4 + 2 + 4 + (2 + 24) = 44 bytes, then the 8-byte checksum, then
  // padding to 56, where the payload starts.
  // Version 4: shard motions in deflated streams (docs/index-format.md).
  std::string expected = absl::StrCat(absl::string_view("MSEARCH\0", 8), absl::string_view("\x04\0\0\0", 4), "\x01k",
                                      absl::string_view("\x01\0\0\0", 4), "\x01s", U64Bytes(56), U64Bytes(3),
                                      payload_checksum);
  ASSERT_EQ(expected.size(), 44u);
  expected += U64Bytes(XXH3_64bits(expected.data(), expected.size()));
  expected += std::string(4, '\0');
  expected += "abc";
  EXPECT_EQ(SerializeRecordFile(file), expected);
}

TEST(RecordFileTest, PayloadsAreAlignedAndTheFileEndsAtTheLastOne) {
  const RecordFile file = Sample();
  const std::string bytes = SerializeRecordFile(file);
  for (const RecordSection& section : file.sections) {
    if (section.bytes.empty()) continue;
    const size_t at = bytes.find(section.bytes, HeaderSize(file));
    ASSERT_NE(at, std::string::npos) << section.name;
    EXPECT_EQ(at % 8, 0u) << section.name;
  }
  EXPECT_TRUE(absl::EndsWith(bytes, "xyz"));
}

TEST(RecordFileTest, RoundTripsAMultiSectionFile) {
  const RecordFile file = Sample();
  const absl::StatusOr<RecordFile> parsed = ParseRecordFile(SerializeRecordFile(file), kName, "library");
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(parsed->kind, "library");
  EXPECT_EQ(parsed->version, kIndexFormatVersion);
  ASSERT_EQ(parsed->sections.size(), file.sections.size());
  for (size_t i = 0; i < file.sections.size(); ++i) {
    EXPECT_EQ(parsed->sections[i].name, file.sections[i].name);
    EXPECT_EQ(parsed->sections[i].bytes, file.sections[i].bytes);
  }
  ASSERT_NE(parsed->Find("patterns"), nullptr);
  EXPECT_EQ(parsed->Find("patterns")->bytes, file.sections[2].bytes);
  EXPECT_EQ(parsed->Find("missing"), nullptr);
}

TEST(RecordFileTest, RoundTripsAFileWithoutSections) {
  RecordFile file;
  file.kind = "shard";
  const absl::StatusOr<RecordFile> parsed = ParseRecordFile(SerializeRecordFile(file), kName, "shard");
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_TRUE(parsed->sections.empty());
}

TEST(RecordFileTest, SerializationIsDeterministic) {
  const std::string first = SerializeRecordFile(Sample());
  EXPECT_EQ(SerializeRecordFile(Sample()), first);
  // Parsing and writing again gives the same bytes: the layout is canonical.
  const absl::StatusOr<RecordFile> parsed = ParseRecordFile(first, kName, "library");
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(SerializeRecordFile(*parsed), first);

  RecordFile changed = Sample();
  changed.sections[0].bytes = "hellp";
  EXPECT_NE(SerializeRecordFile(changed), first);
}

// ---------------------------------------------------------------- corruption

TEST(RecordFileTest, EmptyFile) {
  const absl::Status status = ParseStatus("");
  EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(std::string(status.message()), StartsWith("lib.msl: the file is empty"));
}

TEST(RecordFileTest, WrongMagic) {
  for (const std::string& bytes : {std::string("hello, world, this is text"), std::string("MSEARCX\0more", 12),
                                  std::string("x")}) {
    const absl::Status status = ParseStatus(bytes);
    EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss) << bytes;
    EXPECT_THAT(std::string(status.message()), StartsWith("lib.msl: not a motion-search index file (expected the magic bytes"));
  }
}

TEST(RecordFileTest, TruncatedHeader) {
  const std::string bytes = SerializeRecordFile(Sample());
  for (const size_t size : {size_t{3}, size_t{10}, size_t{20}, HeaderSize(Sample()) - 1}) {
    const absl::Status status = ParseStatus(bytes.substr(0, size));
    EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss) << size;
    EXPECT_THAT(std::string(status.message()), StartsWith("lib.msl: header: expected ")) << size;
    EXPECT_THAT(std::string(status.message()), HasSubstr("but the data ends")) << size;
  }
}

TEST(RecordFileTest, TruncatedSection) {
  const std::string bytes = SerializeRecordFile(Sample());
  const absl::Status status = ParseStatus(bytes.substr(0, bytes.size() - 1));
  EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(std::string(status.message()), StartsWith("lib.msl: section 'tail': size says 3 bytes at offset "));
  EXPECT_THAT(std::string(status.message()), HasSubstr("but the file has 2 bytes from there"));
}

TEST(RecordFileTest, TrailingBytes) {
  const std::string bytes = SerializeRecordFile(Sample());
  const absl::Status status = ParseStatus(bytes + std::string(1, '\0'));
  EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(std::string(status.message()), StartsWith(absl::StrCat("lib.msl: expected the file to end at offset ", bytes.size(),
                                                        " after the last section, found 1 more bytes")));
}

TEST(RecordFileTest, EveryTruncationIsAnError) {
  const std::string bytes = SerializeRecordFile(Sample());
  for (size_t size = 0; size < bytes.size(); ++size) {
    const absl::Status status = ParseStatus(bytes.substr(0, size));
    EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss) << size;
    EXPECT_THAT(std::string(status.message()), StartsWith("lib.msl: ")) << size;
  }
}

struct Flip {
  const char* region;
  size_t offset;
  const char* message;
};

TEST(RecordFileTest, OneFlippedByteInEachRegionIsNamed) {
  const RecordFile file = Sample();
  const std::string bytes = SerializeRecordFile(file);
  const size_t header_size = HeaderSize(file);
  ASSERT_NE(header_size % 8, 0u) << "the sample should have padding after the header";
  const size_t meta = bytes.find("hello", header_size);
  const size_t patterns = bytes.find("pattern-data", header_size);
  const std::vector<Flip> flips = {
      {"magic", 0, "lib.msl: not a motion-search index file"},
      {"kind", 13, "lib.msl: header checksum mismatch"},
      {"table name", 8 + 4 + 8 + 4 + 1, "lib.msl: header checksum mismatch"},
      {"table offset", 8 + 4 + 8 + 4 + 5, "lib.msl: header checksum mismatch"},
      {"table checksum", header_size - 9, "lib.msl: header checksum mismatch"},
      {"header checksum", header_size - 1, "lib.msl: header checksum mismatch"},
      {"padding after the header", header_size, "lib.msl: expected zero padding before section 'meta'"},
      {"padding between sections", meta + 5, "lib.msl: expected zero padding before section 'empty'"},
      {"payload", meta + 1, "lib.msl: section 'meta': checksum mismatch"},
      {"payload", patterns + 3, "lib.msl: section 'patterns': checksum mismatch"},
      {"last payload", bytes.size() - 1, "lib.msl: section 'tail': checksum mismatch"},
  };
  for (const Flip& flip : flips) {
    std::string corrupted = bytes;
    corrupted[flip.offset] ^= 0x01;
    const absl::Status status = ParseStatus(corrupted);
    EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss) << flip.region;
    EXPECT_THAT(std::string(status.message()), StartsWith(flip.message)) << flip.region;
  }
}

TEST(RecordFileTest, EveryFlippedByteIsAnError) {
  const std::string bytes = SerializeRecordFile(Sample());
  for (size_t i = 0; i < bytes.size(); ++i) {
    for (const uint8_t mask : {0x01, 0x80, 0xff}) {
      std::string corrupted = bytes;
      corrupted[i] ^= static_cast<char>(mask);
      const absl::Status status = ParseStatus(corrupted);
      EXPECT_FALSE(status.ok()) << "byte " << i << " mask " << int{mask};
      EXPECT_THAT(std::string(status.message()), StartsWith("lib.msl: ")) << i;
    }
  }
}

TEST(RecordFileTest, WrongKind) {
  const absl::Status status = ParseStatus(SerializeRecordFile(Sample()), "shard");
  EXPECT_EQ(status.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(status.message(), "lib.msl: expected a 'shard' file, found a 'library' file");
}

TEST(RecordFileTest, FutureVersion) {
  RecordFile file = Sample();
  file.version = kIndexFormatVersion + 1;
  const absl::Status status = ParseStatus(SerializeRecordFile(file));
  EXPECT_EQ(status.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(status.message()), StartsWith(absl::StrCat("lib.msl: expected format version 1 to ", kIndexFormatVersion,
                                                        ", found version ", kIndexFormatVersion + 1)));
  EXPECT_THAT(std::string(status.message()), HasSubstr("newer motion-search"));
}

TEST(RecordFileTest, VersionZero) {
  RecordFile file = Sample();
  file.version = 0;
  const absl::Status status = ParseStatus(SerializeRecordFile(file));
  EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(std::string(status.message()), StartsWith("lib.msl: header: expected a format version from 1, found 0"));
}

TEST(RecordFileTest, TooManySections) {
  RecordFile file;
  file.kind = "library";
  for (uint32_t i = 0; i <= kMaxRecordSections; ++i) file.sections.push_back({absl::StrCat("s", i), ""});
  const absl::Status status = ParseStatus(SerializeRecordFile(file));
  EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(status.message(), "lib.msl: header: expected at most 1000 sections, found a count of 1001");
}

TEST(RecordFileTest, HugeSectionCountIsRejectedBeforeAllocating) {
  std::string bytes = SerializeRecordFile(Sample());
  // The count's last byte: 0x04 -> 0xff000004 sections.
  bytes[8 + 4 + 8 + 3] = static_cast<char>(0xff);
  const absl::Status status = ParseStatus(bytes);
  EXPECT_EQ(status.message(), "lib.msl: header: expected at most 1000 sections, found a count of 4278190084");
}

TEST(RecordFileTest, OverlongNames) {
  RecordFile file = Sample();
  file.sections[1].name = std::string(kMaxRecordNameBytes + 1, 'n');
  absl::Status status = ParseStatus(SerializeRecordFile(file));
  EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(status.message(), "lib.msl: header: expected the name of section 1 of at most 256 bytes, found a length of 257");

  file = Sample();
  file.kind = std::string(kMaxRecordNameBytes + 1, 'k');
  status = ParseStatus(SerializeRecordFile(file));
  EXPECT_EQ(status.message(), "lib.msl: header: expected the kind of at most 256 bytes, found a length of 257");
}

TEST(RecordFileTest, EmptySectionName) {
  RecordFile file = Sample();
  file.sections[2].name = "";
  const absl::Status status = ParseStatus(SerializeRecordFile(file));
  EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(status.message(), "lib.msl: header: expected a name for section 2, found none");
}

TEST(RecordFileTest, DuplicateSectionNames) {
  RecordFile file = Sample();
  file.sections[3].name = "meta";
  const absl::Status status = ParseStatus(SerializeRecordFile(file));
  EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(status.message(), "lib.msl: header: expected unique section names, found 'meta' twice");
}

TEST(RecordFileTest, SectionSizeBeyondTheFile) {
  // The header is 8 + 4 + 8 + 4 + 2 + 24 + 8 = 58 bytes; the payload starts at 64.
  std::string bytes = OneSectionHeader(64, uint64_t{1} << 63, 0) + std::string(6, '\0') + "abc";
  absl::Status status = ParseStatus(bytes);
  EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(status.message(),
            "lib.msl: section 'a': size says 9223372036854775808 bytes at offset 64, but the file has 3 bytes "
            "from there: the file is truncated");

  bytes = OneSectionHeader(uint64_t{1} << 62, 3, 0) + std::string(6, '\0') + "abc";
  status = ParseStatus(bytes);
  EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(std::string(status.message()), StartsWith("lib.msl: section 'a': expected offset 64 "));
  EXPECT_THAT(std::string(status.message()), HasSubstr("found 4611686018427387904"));
}

TEST(RecordFileTest, ConsistentHandWrittenHeaderParses) {
  const std::string bytes = OneSectionHeader(64, 3, XXH3_64bits("abc", 3)) + std::string(6, '\0') + "abc";
  const absl::StatusOr<RecordFile> parsed = ParseRecordFile(bytes, kName, "library");
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  ASSERT_EQ(parsed->sections.size(), 1u);
  EXPECT_EQ(parsed->sections[0].bytes, "abc");
}

// ---------------------------------------------------------------- files

TEST(RecordFileTest, WriteAndReadBack) {
  testing::TempDir dir;
  const std::string path = dir.File("lib.msl");
  ASSERT_TRUE(WriteRecordFile(path, Sample()).ok());
  EXPECT_EQ(testing::ReadFileForTest(path), SerializeRecordFile(Sample()));
  const absl::StatusOr<RecordFile> read = ReadRecordFile(path, "library");
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->sections.size(), Sample().sections.size());

  const absl::Status wrong_kind = ReadRecordFile(path, "shard").status();
  EXPECT_EQ(wrong_kind.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(wrong_kind.message()), StartsWith(path + ": expected a 'shard' file"));
}

TEST(RecordFileTest, WriteRecordFileRefusesWhatReadingWouldReject) {
  testing::TempDir dir;
  const std::string path = dir.File("bad.msl");
  RecordFile duplicate = Sample();
  duplicate.sections[1].name = "meta";
  RecordFile unnamed = Sample();
  unnamed.sections[0].name = "";
  RecordFile long_kind = Sample();
  long_kind.kind = std::string(kMaxRecordNameBytes + 1, 'k');
  for (const RecordFile& file : {duplicate, unnamed, long_kind}) {
    const absl::Status status = WriteRecordFile(path, file);
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(std::string(status.message()), StartsWith(path + ": cannot write: "));
  }
  EXPECT_TRUE(testing::FolderEntries(dir.path()).empty());
}

TEST(RecordFileTest, ReadErrorsNameThePath) {
  testing::TempDir dir;
  const std::string missing = dir.File("missing.msl");
  absl::Status status = ReadRecordFile(missing, "library").status();
  EXPECT_EQ(status.code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(status.message()), StartsWith(missing + ": cannot open: No such file or directory"));

  status = ReadRecordFile(dir.path(), "library").status();
  EXPECT_EQ(status.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(status.message(), dir.path() + ": not a regular file");

  const std::string empty = dir.File("empty.msl");
  testing::WriteFileOrDie(empty, "");
  status = ReadRecordFile(empty, "library").status();
  EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(std::string(status.message()), StartsWith(empty + ": the file is empty"));
}

TEST(RecordFileTest, ReadRefusesFilesOver4GiB) {
  testing::TempDir dir;
  const std::string path = dir.File("huge.msl");
  testing::WriteFileOrDie(path, "");
  // Sparse: costs no disk space where the file system supports it.
  if (::truncate(path.c_str(), static_cast<off_t>(kMaxRecordFileBytes + 1)) != 0) {
    GTEST_SKIP() << "cannot make a sparse file of 4 GiB here";
  }
  const absl::Status status = ReadRecordFile(path, "library").status();
  EXPECT_EQ(status.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(status.message(), path + ": expected an index file of at most 4294967296 bytes, found 4294967297 bytes");
}

// ---------------------------------------------------------------- ByteWriter / ByteReader

TEST(ByteCodingTest, RoundTripsEveryType) {
  const float floats[] = {1.5f, -0.0f, std::numeric_limits<float>::infinity(), 3e-38f};
  ByteWriter w;
  w.U8(0xab);
  w.U32(0xdeadbeef);
  w.U64(0x0123456789abcdefULL);
  w.I32(-42);
  w.F32(-2.25f);
  w.F64(1.0 / 3.0);
  w.Varint(300);
  w.String(std::string("a\0b", 3));
  w.Floats(floats, 4);
  EXPECT_EQ(w.bytes().substr(1, 4), "\xef\xbe\xad\xde");  // little-endian

  ByteReader r(w.bytes(), "test");
  uint8_t u8 = 0;
  uint32_t u32 = 0;
  uint64_t u64 = 0, varint = 0;
  int32_t i32 = 0;
  float f32 = 0;
  double f64 = 0;
  std::string s;
  float back[4] = {};
  ASSERT_TRUE(r.U8(&u8, "u8") && r.U32(&u32, "u32") && r.U64(&u64, "u64") && r.I32(&i32, "i32") &&
              r.F32(&f32, "f32") && r.F64(&f64, "f64") && r.Varint(&varint, "varint") && r.String(&s, "s", 3) &&
              r.Floats(back, 4, "floats"))
      << r.status();
  EXPECT_TRUE(r.AtEnd());
  EXPECT_TRUE(r.status().ok());
  EXPECT_EQ(u8, 0xab);
  EXPECT_EQ(u32, 0xdeadbeef);
  EXPECT_EQ(u64, 0x0123456789abcdefULL);
  EXPECT_EQ(i32, -42);
  EXPECT_EQ(f32, -2.25f);
  EXPECT_EQ(f64, 1.0 / 3.0);
  EXPECT_EQ(varint, 300u);
  EXPECT_EQ(s, std::string("a\0b", 3));
  for (int i = 0; i < 4; ++i) EXPECT_EQ(std::bit_cast<uint32_t>(back[i]), std::bit_cast<uint32_t>(floats[i])) << i;
}

TEST(ByteCodingTest, OverrunFailsAndKeepsTheFirstError) {
  ByteReader r(absl::string_view("\x01\x02\x03", 3), "lib.msl section 'patterns'");
  uint32_t v = 7;
  EXPECT_FALSE(r.U32(&v, "the pattern count"));
  EXPECT_EQ(v, 7u);  // untouched
  EXPECT_EQ(r.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(r.status().message(),
            "lib.msl section 'patterns': expected the pattern count, but the data ends (3 bytes left)");
  // Later reads fail too, even ones that would fit, and the first error stays.
  uint8_t b = 0;
  EXPECT_FALSE(r.U8(&b, "a byte"));
  EXPECT_FALSE(r.Fail("something else"));
  EXPECT_THAT(std::string(r.status().message()), HasSubstr("the pattern count"));
  EXPECT_EQ(r.remaining(), 3u);
}

TEST(ByteCodingTest, FailRecordsASemanticError) {
  ByteReader r("", "lib.msl section 'meta'");
  EXPECT_FALSE(r.Fail("expected at most 10 leaves, found 12"));
  EXPECT_EQ(r.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(r.status().message(), "lib.msl section 'meta': expected at most 10 leaves, found 12");
}

TEST(ByteCodingTest, VarintEdgeCases) {
  const struct {
    uint64_t value;
    std::string bytes;
  } cases[] = {
      {0, std::string(1, '\0')},
      {127, "\x7f"},
      {128, "\x80\x01"},
      {16383, "\xff\x7f"},
      {16384, "\x80\x80\x01"},
      {std::numeric_limits<uint64_t>::max(), std::string(9, '\xff') + "\x01"},
  };
  for (const auto& c : cases) {
    ByteWriter w;
    w.Varint(c.value);
    EXPECT_EQ(w.bytes(), c.bytes) << c.value;
    ByteReader r(c.bytes, "test");
    uint64_t v = 0;
    ASSERT_TRUE(r.Varint(&v, "v")) << r.status();
    EXPECT_EQ(v, c.value);
    EXPECT_TRUE(r.AtEnd());
  }
}

TEST(ByteCodingTest, VarintRejectsMalformedEncodings) {
  const struct {
    const char* label;
    std::string bytes;
    const char* message;
  } cases[] = {
      {"eleven bytes", std::string(10, '\xff') + "\x01", "test: expected v as a varint of at most 64 bits"},
      {"beyond 64 bits", std::string(9, '\xff') + "\x02", "test: expected v as a varint of at most 64 bits"},
      {"padded zero", std::string("\x80\x00", 2), "test: expected v as a varint in shortest form"},
      {"padded 1", std::string("\x81\x80\x00", 3), "test: expected v as a varint in shortest form"},
      {"truncated", "\x80", "test: expected v, but the data ends (1 bytes left)"},
      {"empty", "", "test: expected v, but the data ends (0 bytes left)"},
  };
  for (const auto& c : cases) {
    ByteReader r(c.bytes, "test");
    uint64_t v = 99;
    EXPECT_FALSE(r.Varint(&v, "v")) << c.label;
    EXPECT_EQ(v, 99u) << c.label;
    EXPECT_EQ(r.status().code(), absl::StatusCode::kDataLoss) << c.label;
    EXPECT_THAT(std::string(r.status().message()), StartsWith(c.message)) << c.label;
  }
}

TEST(ByteCodingTest, StringLimits) {
  ByteWriter w;
  w.String("abcdef");
  ByteReader too_long(w.bytes(), "test");
  std::string s;
  EXPECT_FALSE(too_long.String(&s, "the name", 5));
  EXPECT_EQ(too_long.status().message(), "test: expected the name of at most 5 bytes, found a length of 6");

  // A length that passes the limit but not the data.
  const std::string cut = w.bytes().substr(0, 4);
  ByteReader truncated(cut, "test");
  EXPECT_FALSE(truncated.String(&s, "the name", 100));
  EXPECT_EQ(truncated.status().message(), "test: expected the name, but the data ends (3 bytes left)");

  // A huge length is rejected by the limit, not by trying to allocate it.
  ByteWriter huge;
  huge.Varint(uint64_t{1} << 62);
  ByteReader r(huge.bytes(), "test");
  EXPECT_FALSE(r.String(&s, "the name", std::numeric_limits<size_t>::max()));
  EXPECT_THAT(std::string(r.status().message()), StartsWith("test: expected the name, but the data ends"));
}

TEST(ByteCodingTest, FloatsWithAHugeCountFailWithoutWriting) {
  float out[2] = {1, 2};
  const std::string data(8, '\0');
  ByteReader r(data, "test");
  EXPECT_FALSE(r.Floats(out, std::numeric_limits<size_t>::max() / 2, "the weights"));
  EXPECT_EQ(r.status().message(), "test: expected the weights, but the data ends (8 bytes left)");
  EXPECT_EQ(out[0], 1);
  EXPECT_EQ(out[1], 2);
}

// ---------------------------------------------------------------- ContentHash

TEST(ContentHashTest, IsStable) {
  // Computed once with XXH3-128; a change means files hashed before no longer match.
  EXPECT_EQ(ContentHash("motion-search"), "6c8c5a7daa4970c618da1d15562e6a30");
  // The published XXH3-128 of no input, as xxh128sum prints it: guards the
  // order of the two halves.
  EXPECT_EQ(ContentHash(""), "99aa06d3014798d86001c324468d497f");
}

TEST(ContentHashTest, DiffersForDifferentInput) {
  EXPECT_NE(ContentHash("motion-search"), ContentHash("motion-searcH"));
  EXPECT_NE(ContentHash("a"), ContentHash(std::string("a\0", 2)));
  const std::string hash = ContentHash(SerializeRecordFile(Sample()));
  EXPECT_EQ(hash.size(), 32u);
  EXPECT_EQ(hash.find_first_not_of("0123456789abcdef"), std::string::npos);
}

}  // namespace
}  // namespace motionsearch
