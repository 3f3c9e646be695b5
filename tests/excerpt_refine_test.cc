// Refinement end to end on synthetic takes: an excerpt of an indexed take,
// cut out and encoded afresh as an uploaded file would be (so its segment
// boundaries are its own, not the take's), and its 0.75x and 1.33x tempo
// versions, must find their source take, with a frame range that overlaps
// the excerpt's true place by IoU >= 0.5.
#include <algorithm>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "common/eval/excerpts.h"
#include "common/import/bvh_reader.h"
#include "common/import/import.h"
#include "common/index/index_builder.h"
#include "common/search/searcher.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch {
namespace {

// Frames [begin, end) of `motion` as a take of their own, played at `tempo`
// times its speed: the same frames at tempo x the rate.
Motion Excerpt(const Motion& motion, FrameRange frames, double tempo) {
  Motion out = SliceFrames(motion, frames.begin, frames.end);
  out.id = motion.id + "_excerpt";
  out.fps = motion.fps * tempo;  // the same frames played faster or slower
  return out;
}

class ExcerptRefineTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    absl::StatusOr<std::vector<std::string>> files = synth::WriteAndIndexSyntheticSet(
        {.out_dir = dir_->File("takes"), .per_class = 4, .seed = 5, .fps = 60}, dir_->File("index"), 2);
    ASSERT_TRUE(files.ok()) << files.status();
    absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::Load(dir_->File("index"));
    ASSERT_TRUE(index.ok()) << index.status();
    index_ = index->release();
  }
  static void TearDownTestSuite() {
    delete index_;
    delete dir_;
  }

  // The source's rank (0 = first, -1 = absent) and the hit's IoU with `truth`.
  struct Found {
    int rank = -1;
    double iou = 0;
  };
  static Found Find(const Motion& excerpt, const std::string& source, FrameRange truth, bool refine) {
    absl::StatusOr<ResolvedRig> rig = ResolveRigFor(excerpt.skeleton, {});
    EXPECT_TRUE(rig.ok());
    absl::StatusOr<EncodedQuery> query = QueryFromMotion(excerpt, *rig, index_->library(), std::nullopt);
    EXPECT_TRUE(query.ok()) << query.status();
    SearchOptions options;
    options.top_n = 5;
    options.refine = refine;
    const std::vector<SearchHit> hits = index_->Search(*query, options);
    for (size_t i = 0; i < hits.size(); ++i) {
      if (hits[i].motion_id != source) continue;
      EXPECT_EQ(hits[i].frame_similarity.has_value(), refine);
      return {static_cast<int>(i), FrameIou(hits[i].frames, truth)};
    }
    return {};
  }

  static testing::TempDir* dir_;
  static EmbeddedIndex* index_;
};
testing::TempDir* ExcerptRefineTest::dir_ = nullptr;
EmbeddedIndex* ExcerptRefineTest::index_ = nullptr;

TEST_F(ExcerptRefineTest, ExcerptsAndTheirTempoVersionsFindTheirSourceWhereItIs) {
  int tried = 0, found_first = 0, found_first_unrefined = 0;
  for (const std::string id : {"walk_02", "run_03", "kick_01", "punch_04", "wave_02", "squat_03", "jump_01"}) {
    absl::StatusOr<Motion> take = ReadBvhFile(dir_->File("takes/" + id + ".bvh"));
    ASSERT_TRUE(take.ok()) << take.status();
    // 40% of the take, starting and ending inside its source's segments.
    // It begins early, where the activity fades in: the synthetic cycles
    // repeat almost exactly, so an excerpt of the middle matches one cycle
    // later as well as where it was cut (an IoU near 0.45 for a real match).
    const FrameRange truth{take->num_frames * 15 / 100, take->num_frames * 55 / 100};
    for (const double tempo : {1.0, 0.75, 4.0 / 3.0}) {
      SCOPED_TRACE(absl::StrCat(id, " frames ", truth.begin, ":", truth.end, " at ", tempo, "x"));
      const Motion excerpt = Excerpt(*take, truth, tempo);
      const Found refined = Find(excerpt, id, truth, /*refine=*/true);
      const Found coarse = Find(excerpt, id, truth, /*refine=*/false);
      ++tried;
      found_first += refined.rank == 0;
      found_first_unrefined += coarse.rank == 0;
      EXPECT_EQ(refined.rank, 0) << "pattern stage alone: rank " << coarse.rank;
      EXPECT_GE(refined.iou, 0.5) << "pattern stage alone: IoU " << coarse.iou;
      std::printf("%-9s %.2fx  refined: rank %d IoU %.3f   pattern stage: rank %d IoU %.3f\n", id.c_str(), tempo,
                  refined.rank, refined.iou, coarse.rank, coarse.iou);
    }
  }
  std::printf("source first: %d of %d refined, %d of %d by the pattern stage alone\n", found_first, tried,
              found_first_unrefined, tried);
}

}  // namespace
}  // namespace motionsearch
