// Cross-rig retrieval on the real data (docs/rerig.md): every CMU31 take,
// written onto another skeleton, finds its original at rank 1 among an index
// of the originals built with the default IndexParams, in >= 97% of takes.
// Skips when the CMU data is absent.
#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/eval/eval_set.h"
#include "common/eval/rerig_eval.h"
#include "common/index/index_builder.h"
#include "common/search/searcher.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace motionsearch {
namespace {

namespace fs = std::filesystem;

// Every variant is held to the 97% floor with the default, rig-independent
// bone-direction features (docs/features.md). With the paper's joint angles
// (rotations relative to each rig's rest pose) a changed rest pose shifts
// every joint it turns: a_pose and all measured 0.966 on this index,
// bones_along_y 0.103.
const std::vector<std::string> kHeldVariants = {"names", "bone_lengths", "twist", "a_pose", "bones_along_y", "all"};
constexpr double kFloor = 0.97;

std::vector<std::string> TopLevelBvhFiles(const std::string& dir) {
  std::vector<std::string> files;
  for (const fs::directory_entry& e : fs::directory_iterator(dir)) {
    if (e.is_regular_file() && e.path().extension() == ".bvh") files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  return files;
}

TEST(CrossRigTest, RerigedCmu31TakesFindTheirOriginalsAtRankOne) {
  MS_CMU_DATA_OR_SKIP(data);
  testing::TempDir dir;
  IndexBuildOptions options;  // the default IndexParams
  options.threads = 2;
  options.skip_bad_files = true;
  absl::StatusOr<IndexBuildReport> report = BuildIndex(TopLevelBvhFiles(data), dir.File("index"), options);
  ASSERT_TRUE(report.ok()) << report.status();
  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::Load(dir.File("index"));
  ASSERT_TRUE(index.ok()) << index.status();
  std::vector<MotionInfo> indexed;
  for (const auto& shard : (*index)->shards()) {
    for (const EncodedMotion& m : shard->shard().motions) indexed.push_back(m.info);
  }
  absl::StatusOr<EvalSet> set = MakeEvalSet(indexed, data);
  ASSERT_TRUE(set.ok()) << set.status();
  const std::vector<int> takes = Cmu31Takes(*set);
  ASSERT_GT(takes.size(), 200u) << "the CMU data holds fewer CMU31 takes than expected";

  absl::StatusOr<std::vector<RerigVariantRun>> runs =
      RunRerigEval(*set, takes, **index, {}, RerigEvalVariants(), (*index)->match_defaults(), 2);
  ASSERT_TRUE(runs.ok()) << runs.status();
  for (const RerigVariantRun& run : *runs) {
    std::vector<std::string> misses;
    for (const RerigOutcome& o : run.outcomes) {
      if (o.rank != 1) misses.push_back(absl::StrCat(set->takes[o.take].id, "->", o.first));
    }
    const bool held = std::find(kHeldVariants.begin(), kHeldVariants.end(), run.name) != kHeldVariants.end();
    std::printf("%-14s rank-1 %.3f of %d takes%s; misses (take->first): %s\n", run.name.c_str(), run.rank1(),
                run.queries(), held ? "" : " (not held to the floor)", absl::StrJoin(misses, " ").c_str());
    ::testing::Test::RecordProperty(absl::StrCat("rank1_", run.name), absl::StrCat(run.rank1()));
    if (held) {
      EXPECT_GE(run.rank1(), kFloor) << run.name << " (" << run.description << "): misses "
                                     << absl::StrJoin(misses, " ");
    }
  }
}

}  // namespace
}  // namespace motionsearch
