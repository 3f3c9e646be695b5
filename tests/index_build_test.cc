// The index builder end to end on synthetic takes: partition, determinism,
// the library/shard contract, and loading damaged files.
#include <filesystem>
#include <fstream>
#include <functional>
#include <set>

#include "common/import/bvh_reader.h"
#include "common/import/import.h"
#include "common/index/encoded_motion.h"
#include "common/index/generations.h"
#include "common/index/index_builder.h"
#include "common/storage/record_file.h"
#include "common/index/shard_index.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;


class IndexBuildTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    absl::StatusOr<std::vector<std::string>> files =
        synth::WriteSyntheticFiles({.out_dir = dir_->File("takes"), .per_class = 3, .seed = 11, .fps = 60});
    ASSERT_TRUE(files.ok()) << files.status();
    files_ = new std::vector<std::string>(*std::move(files));
  }
  static void TearDownTestSuite() {
    delete files_;
    delete dir_;
  }

  static IndexBuildReport Build(const std::string& out, int shards, int threads) {
    IndexBuildOptions options;
    options.num_shards = shards;
    options.threads = threads;
    absl::StatusOr<IndexBuildReport> report = BuildIndex(*files_, out, options);
    EXPECT_TRUE(report.ok()) << report.status();
    return report.ok() ? *report : IndexBuildReport{};
  }

  static testing::TempDir* dir_;
  static std::vector<std::string>* files_;
};
testing::TempDir* IndexBuildTest::dir_ = nullptr;
std::vector<std::string>* IndexBuildTest::files_ = nullptr;

TEST_F(IndexBuildTest, ShardsHoldEveryMotionExactlyOnce) {
  const std::string out = dir_->File("four");
  const IndexBuildReport report = Build(out, 4, 2);
  ASSERT_EQ(report.motions, static_cast<int>(files_->size()));
  std::multiset<std::string> ids;
  for (int s = 0; s < 4; ++s) {
    absl::StatusOr<ShardIndex> shard = LoadShard(out + "/" + SegmentFileName(1, s), report.library_id);
    ASSERT_TRUE(shard.ok()) << shard.status();
    EXPECT_EQ(shard->shard, s);
    EXPECT_EQ(static_cast<int>(shard->motions.size()), report.shard_motions[s]);
    for (const EncodedMotion& m : shard->motions) {
      ids.insert(m.info.id);
      EXPECT_EQ(ShardOf(m.info.id, 4), s);
      for (const auto& list : m.lists) EXPECT_FALSE(list.empty()) << m.info.id;
    }
  }
  std::multiset<std::string> expected;
  for (const std::string& f : *files_) expected.insert(fs::path(f).stem().string());
  EXPECT_EQ(ids, expected);
  EXPECT_TRUE(fs::exists(out + "/" + GenerationFileName(1)));
}

TEST_F(IndexBuildTest, SameInputGivesByteIdenticalIndexWhateverTheThreads) {
  const std::string a = dir_->File("a"), b = dir_->File("b");
  const IndexBuildReport ra = Build(a, 2, 1);
  const IndexBuildReport rb = Build(b, 2, 2);
  EXPECT_EQ(ra.library_id, rb.library_id);
  for (const std::string& name : {std::string(kLibraryFileName), SegmentFileName(1, 0), SegmentFileName(1, 1),
                                 GenerationFileName(1)}) {
    EXPECT_EQ(testing::ReadFileForTest(a + "/" + name), testing::ReadFileForTest(b + "/" + name)) << name;
  }
  // The library does not depend on the sharding.
  EXPECT_EQ(Build(dir_->File("one"), 1, 2).library_id, ra.library_id);
}

// The library is built from the takes in id order, so a reindex (which
// lists takes by id) of the same takes gives the same library.
TEST_F(IndexBuildTest, TheFilesOrderDoesNotChangeTheLibrary) {
  testing::TempDir tmp;
  const IndexBuildReport forward = Build(tmp.File("forward"), 2, 2);
  std::vector<std::string> reversed(files_->rbegin(), files_->rend());
  IndexBuildOptions options;
  options.num_shards = 2;
  absl::StatusOr<IndexBuildReport> backward = BuildIndex(reversed, tmp.File("backward"), options);
  ASSERT_TRUE(backward.ok()) << backward.status();
  EXPECT_EQ(backward->library_id, forward.library_id);
}

TEST_F(IndexBuildTest, EncodingANewMotionMatchesItsIndexedLists) {
  const std::string out = dir_->File("enc");
  const IndexBuildReport report = Build(out, 1, 2);
  absl::StatusOr<PatternLibrary> library = PatternLibrary::Load(out + "/" + kLibraryFileName);
  ASSERT_TRUE(library.ok()) << library.status();
  EXPECT_EQ(library->id(), report.library_id);
  absl::StatusOr<ShardIndex> shard = LoadShard(out + "/" + SegmentFileName(1, 0), library->id());
  ASSERT_TRUE(shard.ok());
  absl::StatusOr<Motion> motion = ReadBvhFile(files_->front());
  ASSERT_TRUE(motion.ok());
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, {});
  ASSERT_TRUE(rig.ok());
  absl::StatusOr<EncodedMotion> encoded = EncodeMotion(*motion, *rig, *library);
  ASSERT_TRUE(encoded.ok()) << encoded.status();
  const auto it = std::find_if(shard->motions.begin(), shard->motions.end(),
                               [&](const EncodedMotion& m) { return m.info.id == motion->id; });
  ASSERT_NE(it, shard->motions.end());
  EXPECT_EQ(*encoded, *it);
  // Frame ranges tile the take.
  for (const auto& list : encoded->lists) {
    EXPECT_EQ(list.front().begin, 0);
    EXPECT_EQ(list.back().end, motion->num_frames);
    for (size_t i = 1; i < list.size(); ++i) EXPECT_EQ(list[i].begin, list[i - 1].end);
  }
}

// The library's pattern counts are the repository's frequencies: with every
// segment clustered (a small repository), each pattern's count is how many
// indexed segments of the node carry it, over all shards.
TEST_F(IndexBuildTest, PatternCountsAreTheIndexedSegmentsOfEachPattern) {
  const std::string out = dir_->File("counts");
  Build(out, 3, 2);
  absl::StatusOr<PatternLibrary> library = PatternLibrary::Load(out + "/" + kLibraryFileName);
  ASSERT_TRUE(library.ok()) << library.status();
  std::array<std::vector<uint32_t>, kNumBodyNodes> indexed;
  for (int n = 0; n < kNumBodyNodes; ++n) indexed[n].assign(library->num_patterns(NodeAt(n)), 0);
  for (int s = 0; s < 3; ++s) {
    absl::StatusOr<ShardIndex> shard = LoadShard(out + "/" + SegmentFileName(1, s), library->id());
    ASSERT_TRUE(shard.ok()) << shard.status();
    for (const EncodedMotion& m : shard->motions) {
      for (int n = 0; n < kNumBodyNodes; ++n) {
        for (const PatternEntry& e : m.lists[n]) ++indexed[n][e.pattern];
      }
    }
  }
  for (int n = 0; n < kNumBodyNodes; ++n) {
    EXPECT_EQ(library->node(NodeAt(n)).pattern_counts, indexed[n]) << NodeName(NodeAt(n));
  }
}

TEST_F(IndexBuildTest, StoredFeaturesAreOneRowPerCanonicalFrame) {
  const std::string out = dir_->File("features");
  const IndexBuildReport report = Build(out, 1, 2);
  absl::StatusOr<PatternLibrary> library = PatternLibrary::Load(out + "/" + kLibraryFileName);
  ASSERT_TRUE(library.ok());
  absl::StatusOr<ShardIndex> shard = LoadShard(out + "/" + SegmentFileName(1, 0), report.library_id);
  ASSERT_TRUE(shard.ok()) << shard.status();
  const FeatureLayout layout = FeatureLayoutOf(*library);
  EXPECT_EQ(layout.total_dims, kFeatureGroups * kFeatureDimsPerGroup);
  for (const EncodedMotion& m : shard->motions) {
    EXPECT_EQ(m.features.dims, layout.total_dims);
    EXPECT_EQ(m.features.fps, library->params().canonical_fps);
    EXPECT_EQ(m.features.num_frames(), CanonicalFrameCount(m.info.num_frames, m.info.fps, 30)) << m.info.id;
    // The codes use the quantizer's range, not just a corner of it.
    const auto [lo, hi] = std::minmax_element(m.features.codes.begin(), m.features.codes.end());
    EXPECT_LT(*lo, -20) << m.info.id;
    EXPECT_GT(*hi, 20) << m.info.id;
  }
}

TEST_F(IndexBuildTest, ShardFeaturesAreCheckedOnLoading) {
  ShardIndex shard;
  shard.library_id = "lib";
  EncodedMotion m;
  m.info = {"walk_01", "walk_01.bvh", 30, 4};
  for (auto& list : m.lists) list = {{0, 0, 4}};
  m.features.fps = 30;
  m.features.dims = 20;
  m.features.codes.assign(4 * 20, 7);
  shard.motions = {m};
  ASSERT_TRUE(ParseShard(SerializeShard(shard), "s.mss", "lib").ok());

  // A record whose 'motions' section is damaged consistently (checksums
  // redone), in version 3, whose motions are not deflated: version 4 inflates
  // to the same bytes and reads them with the same code.
  const auto with_motions = [&](const std::function<void(std::string*)>& damage) {
    absl::StatusOr<RecordFile> record = ParseRecordFile(SerializeShardAsVersion(shard, 3), "s.mss", "shard");
    EXPECT_TRUE(record.ok());
    for (RecordSection& s : record->sections) {
      if (s.name == "motions") damage(&s.bytes);
    }
    return ParseShard(SerializeRecordFile(*record), "s.mss", "lib").status();
  };
  absl::Status st = with_motions([](std::string* b) { b->pop_back(); });
  EXPECT_EQ(st.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(st.message(), HasSubstr("features of 4 frames x 20 values beyond the data"));
  st = with_motions([](std::string* b) { b->push_back(0); });
  EXPECT_THAT(st.message(), HasSubstr("bytes after the last motion"));
  // The dims varint sits 82 bytes from the end: 20 -> 65, beyond the limit.
  st = with_motions([](std::string* b) { (*b)[b->size() - 82] = 65; });
  EXPECT_THAT(st.message(), HasSubstr("feature dims 65 above the limit of 64"));
  st = with_motions([](std::string* b) { (*b)[b->size() - 82] = 0; });
  EXPECT_THAT(st.message(), HasSubstr("features of 4 frames with 0 values each"));

  // Version 4's deflated motions, damaged with their checksums redone.
  absl::StatusOr<RecordFile> deflated = ParseRecordFile(SerializeShard(shard), "s.mss", "shard");
  ASSERT_TRUE(deflated.ok());
  EXPECT_EQ(deflated->version, 4u);
  for (RecordSection& s : deflated->sections) {
    if (s.name == "motions") s.bytes[s.bytes.size() / 2] ^= 0x5a, s.bytes.pop_back();
  }
  st = ParseShard(SerializeRecordFile(*deflated), "s.mss", "lib").status();
  EXPECT_EQ(st.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(st.message(), HasSubstr("s.mss section 'motions': the compressed data"));
  // Without one of its four streams.
  deflated = ParseRecordFile(SerializeShard(shard), "s.mss", "shard");
  ASSERT_TRUE(deflated.ok());
  std::erase_if(deflated->sections, [](const RecordSection& s) { return s.name == "codes"; });
  st = ParseShard(SerializeRecordFile(*deflated), "s.mss", "lib").status();
  EXPECT_EQ(st.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(st.message(), HasSubstr("s.mss: missing section 'codes'"));

  // A version 1 shard has no features: refused, saying what to do.
  absl::StatusOr<RecordFile> record = ParseRecordFile(SerializeShard(shard), "s.mss", "shard");
  ASSERT_TRUE(record.ok());
  record->version = 1;
  st = ParseShard(SerializeRecordFile(*record), "old.mss", "lib").status();
  EXPECT_EQ(st.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(st.message(), HasSubstr("old.mss: format version 1 has no per-frame features"));
  EXPECT_THAT(st.message(), HasSubstr("rebuild the index"));
}

TEST_F(IndexBuildTest, ShardsOfEveryVersionSinceFeaturesReadAlike) {
  const std::string out = dir_->File("versions");
  const IndexBuildReport report = Build(out, 1, 2);
  absl::StatusOr<ShardIndex> shard = LoadShard(out + "/" + SegmentFileName(1, 0), report.library_id);
  ASSERT_TRUE(shard.ok()) << shard.status();
  const std::string v4 = SerializeShard(*shard), v3 = SerializeShardAsVersion(*shard, 3);
  for (const std::string* bytes : {&v4, &v3}) {
    absl::StatusOr<ShardIndex> back = ParseShard(*bytes, "s.mss", report.library_id);
    ASSERT_TRUE(back.ok()) << back.status();
    EXPECT_EQ(back->motions, shard->motions);
  }
  // Deflated, the codes as differences, the file is a good deal smaller
  // (about half on the CMU data; docs/index-format.md).
  EXPECT_LT(v4.size() * 4, v3.size() * 3) << v4.size() << " vs " << v3.size();
}

TEST_F(IndexBuildTest, DamagedOrForeignFilesFailClearly) {
  const std::string out = dir_->File("damage");
  const IndexBuildReport report = Build(out, 1, 2);
  const std::string lib_path = out + "/" + kLibraryFileName, shard_path = out + "/" + SegmentFileName(1, 0);
  const std::string lib_bytes = testing::ReadFileForTest(lib_path), shard_bytes = testing::ReadFileForTest(shard_path);

  // Another library's shard.
  absl::StatusOr<ShardIndex> foreign = LoadShard(shard_path, std::string(32, '0'));
  ASSERT_FALSE(foreign.ok());
  EXPECT_EQ(foreign.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(foreign.status().message(), HasSubstr(report.library_id));

  // One flipped byte in the middle of each file.
  for (const auto& [path, bytes] : {std::pair{lib_path, lib_bytes}, std::pair{shard_path, shard_bytes}}) {
    std::string corrupt = bytes;
    corrupt[corrupt.size() / 2] ^= 0x40;
    testing::WriteFileOrDie(path, corrupt);
  }
  EXPECT_EQ(PatternLibrary::Load(lib_path).status().code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(LoadShard(shard_path, "").status().code(), absl::StatusCode::kDataLoss);

  // Truncated files.
  testing::WriteFileOrDie(lib_path, lib_bytes.substr(0, lib_bytes.size() - 100));
  testing::WriteFileOrDie(shard_path, shard_bytes.substr(0, shard_bytes.size() / 3));
  EXPECT_FALSE(PatternLibrary::Load(lib_path).ok());
  absl::StatusOr<ShardIndex> truncated = LoadShard(shard_path, "");
  ASSERT_FALSE(truncated.ok());
  EXPECT_THAT(truncated.status().message(), HasSubstr(shard_path));

  // A shard where a library is expected.
  testing::WriteFileOrDie(out + "/shard-as-library.msl", shard_bytes);
  EXPECT_EQ(PatternLibrary::Load(out + "/shard-as-library.msl").status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST_F(IndexBuildTest, BadFilesFailTheBuildOrAreSkippedAndListed) {
  const std::string bad = dir_->File("bad/broken.bvh");
  testing::WriteFileOrDie(bad, "HIERARCHY\nROOT Hips\n{\n");
  std::vector<std::string> files = *files_;
  files.push_back(bad);
  IndexBuildOptions options;
  absl::StatusOr<IndexBuildReport> failed = BuildIndex(files, dir_->File("bad-out"), options);
  ASSERT_FALSE(failed.ok());
  EXPECT_THAT(failed.status().message(), HasSubstr("broken.bvh"));
  EXPECT_FALSE(fs::exists(dir_->File("bad-out")));
  options.skip_bad_files = true;
  absl::StatusOr<IndexBuildReport> skipped = BuildIndex(files, dir_->File("bad-out"), options);
  ASSERT_TRUE(skipped.ok()) << skipped.status();
  ASSERT_EQ(skipped->skipped.size(), 1u);
  EXPECT_THAT(skipped->skipped[0], HasSubstr("broken.bvh"));
  EXPECT_EQ(skipped->motions, static_cast<int>(files_->size()));
}

TEST(MotionIdsTest, StemsUnlessTheyCollide) {
  EXPECT_EQ(MotionIds({"/d/a/16_15.bvh", "/d/b/16_15.amc", "/d/a/01_01.bvh"}),
            (std::vector<std::string>{"a/16_15", "b/16_15", "01_01"}));
}

}  // namespace
}  // namespace motionsearch
