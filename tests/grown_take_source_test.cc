// GrownTakeSource gives the takes motionsearch-grow writes: an index built
// from the stream equals, byte for byte, the index built from the written
// files, once each variant takes the files' BVH round trip.
#include "tools/grow/grown_take_source.h"

#include <filesystem>

#include "common/import/import.h"
#include "common/index/generations.h"
#include "common/index/index_builder.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"
#include "tools/grow/grow_set.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch::grow {
namespace {

namespace fs = std::filesystem;

class GrownTakeSourceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    synth::SetOptions set;
    set.out_dir = dir_.File("real");
    set.per_class = 1;
    set.seed = 5;
    set.fps = 60;
    ASSERT_TRUE(synth::WriteSyntheticSet(set).ok());
    grow_.inputs = {set.out_dir};
    grow_.out_dir = dir_.File("grown");
    grow_.target_frames = 30000;
    grow_.seed = 3;
  }

  static std::vector<std::string> IndexFiles() {
    return {std::string(kLibraryFileName), SegmentFileName(1, 0), SegmentFileName(1, 1), GenerationFileName(1)};
  }

  testing::TempDir dir_;
  GrowOptions grow_;
};

TEST_F(GrownTakeSourceTest, TheStreamIsTheSetGrowWrites) {
  absl::StatusOr<GrowSummary> written = GrowSet(grow_);
  ASSERT_TRUE(written.ok()) << written.status();
  absl::StatusOr<std::vector<std::string>> files = FindMotionFiles({grow_.out_dir});
  ASSERT_TRUE(files.ok()) << files.status();
  ASSERT_EQ(static_cast<int>(files->size()), written->files);

  absl::StatusOr<GrowPlan> plan = PlanGrowSet(grow_.inputs, grow_.target_frames, grow_.seed, 2);
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_EQ(plan->frames, written->frames);
  GrownSourceOptions options;
  options.virtual_dir = grow_.out_dir;
  options.bvh_round_trip = true;
  const GrownTakeSource stream(*plan, options);
  ASSERT_EQ(stream.size(), static_cast<int64_t>(files->size()));
  for (int64_t i = 0; i < stream.size(); ++i) EXPECT_EQ(stream.id(i), fs::path((*files)[i]).stem().string());

  // A sampled library (a third of the set), so both passes are compared.
  IndexBuildOptions build;
  build.num_shards = 2;
  build.params.library_sample_frames = 30000 / 4 / 3;
  absl::StatusOr<IndexBuildReport> from_files = BuildIndex(*files, dir_.File("from-files"), build);
  ASSERT_TRUE(from_files.ok()) << from_files.status();
  absl::StatusOr<IndexBuildReport> from_stream = BuildIndex(stream, dir_.File("from-stream"), build);
  ASSERT_TRUE(from_stream.ok()) << from_stream.status();
  EXPECT_LT(from_files->sample_takes, from_files->motions);
  EXPECT_EQ(from_stream->library_id, from_files->library_id);
  EXPECT_EQ(from_stream->source_frames, from_files->source_frames);
  for (const std::string& name : IndexFiles()) {
    EXPECT_EQ(testing::ReadFileForTest(dir_.File("from-stream/" + name)),
              testing::ReadFileForTest(dir_.File("from-files/" + name)))
        << name;
  }
}

// Without the round trip a variant keeps the precision the file would round
// away: the same takes and frames, the features within the files' rounding.
TEST_F(GrownTakeSourceTest, WithoutTheRoundTripTheTakesDifferOnlyByRounding) {
  absl::StatusOr<GrowPlan> plan = PlanGrowSet(grow_.inputs, 8000, grow_.seed, 2);
  ASSERT_TRUE(plan.ok()) << plan.status();
  GrownSourceOptions exact, rounded;
  exact.virtual_dir = rounded.virtual_dir = grow_.out_dir;
  rounded.bvh_round_trip = true;
  const GrownTakeSource a(*plan, exact), b(*plan, rounded);
  ASSERT_EQ(a.size(), b.size());
  for (int64_t i = 0; i < a.size(); ++i) {
    const ImportedTake x = a.Import(i, IndexParams{}), y = b.Import(i, IndexParams{});
    ASSERT_TRUE(x.status.ok()) << x.status;
    ASSERT_TRUE(y.status.ok()) << y.status;
    EXPECT_EQ(x.info, y.info);
    ASSERT_EQ(x.features.rows(), y.features.rows());
    EXPECT_LT((x.features - y.features).cwiseAbs().maxCoeff(), 1e-3) << x.info.id;
  }
}

TEST_F(GrownTakeSourceTest, AMissingSourceIsTheTakesError) {
  absl::StatusOr<GrowPlan> plan = PlanGrowSet(grow_.inputs, 2000, grow_.seed, 1);
  ASSERT_TRUE(plan.ok()) << plan.status();
  const std::string gone = plan->takes[plan->variants.front().source].path;
  fs::remove(gone);
  const GrownTakeSource stream(*plan, GrownSourceOptions{grow_.out_dir, {}, false});
  int failed = 0;
  for (int64_t i = 0; i < stream.size(); ++i) {
    const ImportedTake t = stream.Import(i, IndexParams{});
    if (!t.status.ok()) {
      ++failed;
      EXPECT_NE(t.status.message().find(fs::path(gone).filename().string()), std::string::npos) << t.status;
    }
  }
  EXPECT_GT(failed, 0);
}

}  // namespace
}  // namespace motionsearch::grow
