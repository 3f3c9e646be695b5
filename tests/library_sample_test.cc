// The build's library sample (docs/scale.md): which takes it draws, that a
// repository within the budget gives the library of every take, and that a
// sampled build streams every other take through the same encoding and
// writes the same bytes whatever the thread count.
#include <algorithm>
#include <filesystem>
#include <set>

#include "common/import/import.h"
#include "common/index/generations.h"
#include "common/index/index_builder.h"
#include "common/index/library_sample.h"
#include "common/index/shard_index.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

TEST(VariantSourceTest, StripsOnlyAGrownVariantsSuffix) {
  EXPECT_EQ(VariantSource("07_12__v003"), "07_12");
  EXPECT_EQ(VariantSource("iclone-06_01__v120"), "iclone-06_01");
  EXPECT_EQ(VariantSource("07_12"), "07_12");
  EXPECT_EQ(VariantSource("07_12__v"), "07_12__v");
  EXPECT_EQ(VariantSource("07_12__vx1"), "07_12__vx1");
  EXPECT_EQ(VariantSource("__v001"), "__v001");
}

TEST(LibrarySampleOrderTest, DependsOnTheIdsNotTheirOrder) {
  std::vector<std::string> ids;
  for (int s = 0; s < 20; ++s) {
    for (int v = 0; v < 4; ++v) ids.push_back(absl::StrCat("take", s, "__v00", v));
  }
  std::vector<std::string> reversed(ids.rbegin(), ids.rend());
  auto ids_in = [](const std::vector<std::string>& of, const std::vector<int64_t>& order) {
    std::vector<std::string> out;
    for (int64_t i : order) out.push_back(of[i]);
    return out;
  };
  const std::vector<std::string> forward = ids_in(ids, LibrarySampleOrder(ids, 1));
  EXPECT_EQ(ids_in(reversed, LibrarySampleOrder(reversed, 1)), forward);
  EXPECT_EQ(std::set<std::string>(forward.begin(), forward.end()).size(), ids.size());
  EXPECT_NE(ids_in(ids, LibrarySampleOrder(ids, 2)), forward);  // the seed draws another sample
}

TEST(LibrarySampleOrderTest, EverySourceOnceBeforeAnyTwice) {
  std::vector<std::string> ids;
  const std::vector<int> variants = {7, 1, 3, 5, 2};
  for (size_t s = 0; s < variants.size(); ++s) {
    for (int v = 0; v < variants[s]; ++v) ids.push_back(absl::StrCat("src", s, "__v00", v));
  }
  const std::vector<int64_t> order = LibrarySampleOrder(ids, 1);
  // Round r holds one take of every source with more than r variants.
  size_t at = 0;
  for (int round = 0; round < 7; ++round) {
    std::set<std::string> sources;
    const size_t size = std::count_if(variants.begin(), variants.end(), [&](int v) { return v > round; });
    for (size_t k = 0; k < size; ++k, ++at) sources.insert(std::string(VariantSource(ids[order[at]])));
    EXPECT_EQ(sources.size(), size) << "round " << round;
  }
  EXPECT_EQ(at, ids.size());
}

TEST(LibrarySampleOrderTest, ATakeKeepsItsPlaceAsOthersAreAdded) {
  std::vector<std::string> ids;
  for (int s = 0; s < 30; ++s) ids.push_back(absl::StrCat("subject", s));
  auto ordered = [](const std::vector<std::string>& of) {
    std::vector<std::string> out;
    for (int64_t i : LibrarySampleOrder(of, 1)) out.push_back(of[i]);
    return out;
  };
  const std::vector<std::string> before = ordered(ids);
  ids.push_back("subject_new");
  std::vector<std::string> after = ordered(ids);
  after.erase(std::find(after.begin(), after.end(), "subject_new"));
  EXPECT_EQ(after, before);
}

TEST(LibrarySampleParamsTest, KeyIsReadValidatedAndWrittenOnlyWhenNotTheDefault) {
  IndexParams p;
  EXPECT_THAT(IndexParamsToJson(p), ::testing::Not(HasSubstr("library_sample_frames")));
  p.library_sample_frames = 5000;
  absl::StatusOr<IndexParams> round = ParseIndexParamsJson(IndexParamsToJson(p), "p.json");
  ASSERT_TRUE(round.ok()) << round.status();
  EXPECT_EQ(round->library_sample_frames, 5000);
  absl::StatusOr<IndexParams> bad = ParseIndexParamsJson(R"({"library_sample_frames": 5})", "p.json");
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(bad.status().message(), HasSubstr("library_sample_frames"));
}

class LibrarySampleBuildTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    absl::StatusOr<std::vector<std::string>> files =
        synth::WriteSyntheticFiles({.out_dir = dir_->File("takes"), .per_class = 3, .seed = 23, .fps = 60});
    ASSERT_TRUE(files.ok()) << files.status();
    files_ = new std::vector<std::string>(*std::move(files));
  }
  static void TearDownTestSuite() {
    delete files_;
    delete dir_;
  }

  static IndexBuildReport Build(const std::string& out, int64_t sample_frames, int threads) {
    IndexBuildOptions options;
    options.num_shards = 2;
    options.threads = threads;
    if (sample_frames > 0) options.params.library_sample_frames = sample_frames;
    absl::StatusOr<IndexBuildReport> report = BuildIndex(*files_, out, options);
    EXPECT_TRUE(report.ok()) << report.status();
    return report.ok() ? *report : IndexBuildReport{};
  }

  // Every take imported and encoded in memory, the library fitted on all.
  static absl::StatusOr<EncodedTakes> EncodeAll(std::vector<ImportedTake>* imported) {
    const std::vector<std::string> ids = MotionIds(*files_);
    std::vector<const ImportedTake*> takes;
    for (size_t i = 0; i < files_->size(); ++i) {
      imported->push_back(ImportTake((*files_)[i], ids[i], IndexParams{}, {}, {}));
    }
    for (const ImportedTake& t : *imported) takes.push_back(&t);
    return BuildAndEncode(takes, IndexParams{}, 2, nullptr);
  }

  static testing::TempDir* dir_;
  static std::vector<std::string>* files_;
};
testing::TempDir* LibrarySampleBuildTest::dir_ = nullptr;
std::vector<std::string>* LibrarySampleBuildTest::files_ = nullptr;

// EncodeFeatures's contract, which the streamed pass relies on: segmenting
// again with the finished library gives exactly the cuts the builder found.
TEST_F(LibrarySampleBuildTest, EncodingWithoutTheBuildersCutsGivesTheSameMotions) {
  std::vector<ImportedTake> imported;
  absl::StatusOr<EncodedTakes> built = EncodeAll(&imported);
  ASSERT_TRUE(built.ok()) << built.status();
  for (size_t i = 0; i < imported.size(); ++i) {
    absl::StatusOr<EncodedMotion> again = EncodeFeatures(imported[i].features, imported[i].info, built->library);
    ASSERT_TRUE(again.ok()) << again.status();
    EXPECT_EQ(*again, built->motions[i]) << imported[i].info.id;
  }
}

TEST_F(LibrarySampleBuildTest, ARepositoryWithinTheBudgetIsSampledWhole) {
  std::vector<ImportedTake> imported;
  absl::StatusOr<EncodedTakes> all = EncodeAll(&imported);
  ASSERT_TRUE(all.ok()) << all.status();
  const IndexBuildReport report = Build(dir_->File("whole"), 0, 2);
  EXPECT_EQ(report.library_id, all->library.id());
  EXPECT_EQ(report.sample_takes, static_cast<int>(files_->size()));
  EXPECT_EQ(report.sample_frames, report.canonical_frames);
  EXPECT_EQ(report.library_fit, all->fit);
  // A budget of exactly the repository's frames samples it whole too.
  EXPECT_EQ(Build(dir_->File("exact"), report.canonical_frames, 2).library_id, all->library.id());
}

TEST_F(LibrarySampleBuildTest, ASampledBuildEncodesEveryTakeAgainstTheSampleLibrary) {
  const IndexBuildReport whole = Build(dir_->File("whole2"), 0, 2);
  const int64_t third = whole.canonical_frames / 3;
  const std::string out = dir_->File("third");
  const IndexBuildReport report = Build(out, third, 2);
  EXPECT_EQ(report.motions, static_cast<int>(files_->size()));
  EXPECT_LT(report.sample_takes, report.motions);
  EXPECT_GE(report.sample_frames, third);
  EXPECT_LT(report.sample_frames, whole.canonical_frames);
  EXPECT_EQ(report.canonical_frames, whole.canonical_frames);
  EXPECT_NE(report.library_id, whole.library_id);
  EXPECT_EQ(report.library_fit.takes, report.motions);

  absl::StatusOr<PatternLibrary> library = PatternLibrary::Load(out + "/" + kLibraryFileName);
  ASSERT_TRUE(library.ok()) << library.status();
  EXPECT_EQ(library->params().library_sample_frames, third);
  const std::vector<std::string> ids = MotionIds(*files_);
  std::set<std::string> seen;
  for (int s = 0; s < 2; ++s) {
    absl::StatusOr<ShardIndex> shard = LoadShard(out + "/" + SegmentFileName(1, s), library->id());
    ASSERT_TRUE(shard.ok()) << shard.status();
    for (const EncodedMotion& m : shard->motions) {
      const size_t i = std::find(ids.begin(), ids.end(), m.info.id) - ids.begin();
      ASSERT_LT(i, ids.size());
      ImportedTake take = ImportTake((*files_)[i], ids[i], library->params(), {}, {});
      absl::StatusOr<EncodedMotion> expected = EncodeFeatures(take.features, take.info, *library);
      ASSERT_TRUE(expected.ok()) << expected.status();
      EXPECT_EQ(m, *expected) << m.info.id;
      seen.insert(m.info.id);
    }
  }
  EXPECT_EQ(seen.size(), files_->size());
}

TEST_F(LibrarySampleBuildTest, ASampledBuildIsTheSameBytesWhateverTheThreads) {
  const int64_t budget = Build(dir_->File("whole3"), 0, 1).canonical_frames / 3;
  const std::string a = dir_->File("t1"), b = dir_->File("t3");
  const IndexBuildReport ra = Build(a, budget, 1);
  const IndexBuildReport rb = Build(b, budget, 3);
  EXPECT_EQ(ra.library_id, rb.library_id);
  for (const std::string& name : {std::string(kLibraryFileName), SegmentFileName(1, 0), SegmentFileName(1, 1),
                                 GenerationFileName(1)}) {
    EXPECT_EQ(testing::ReadFileForTest(a + "/" + name), testing::ReadFileForTest(b + "/" + name)) << name;
  }
}

TEST_F(LibrarySampleBuildTest, BadTakesPastTheSampleAreReportedTogether) {
  std::vector<std::string> files = *files_;
  for (const char* name : {"bad/zz_broken1.bvh", "bad/zz_broken2.bvh"}) {
    testing::WriteFileOrDie(dir_->File(name), "HIERARCHY\nROOT Hips\n{\n");
    files.push_back(dir_->File(name));
  }
  IndexBuildOptions options;
  options.params.library_sample_frames = 1000;
  absl::StatusOr<IndexBuildReport> failed = BuildIndex(files, dir_->File("bad-out"), options);
  ASSERT_FALSE(failed.ok());
  EXPECT_THAT(failed.status().message(), HasSubstr("zz_broken1.bvh"));
  EXPECT_THAT(failed.status().message(), HasSubstr("zz_broken2.bvh"));
  EXPECT_FALSE(fs::exists(dir_->File("bad-out")));
  options.skip_bad_files = true;
  absl::StatusOr<IndexBuildReport> skipped = BuildIndex(files, dir_->File("bad-out"), options);
  ASSERT_TRUE(skipped.ok()) << skipped.status();
  EXPECT_EQ(skipped->skipped.size(), 2u);
  EXPECT_EQ(skipped->motions, static_cast<int>(files_->size()));
}

}  // namespace
}  // namespace motionsearch
