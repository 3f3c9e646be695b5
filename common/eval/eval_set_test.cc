#include "common/eval/eval_set.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace motionsearch {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

// A data folder of three tables: takes of two subjects in two categories,
// one iClone take, and a subset that lists a take the index lacks.
class EvalSetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    testing::WriteFileOrDie(dir_.File("manifest.tsv"),
                            "file\tsubject\tcategory\tframes\n"
                            "01_01.bvh\t1\twalk\t100\n"
                            "01_02.bvh\t1\twalk\t100\n"
                            "02_01.bvh\t2\twalk\t100\n"
                            "02_02.bvh\t2\tkick\t100\n"
                            "iclone_cc/03_01.bvh\t3\twalk\t100\n"
                            "09_09.bvh\t9\trun\t100\n");
    testing::WriteFileOrDie(dir_.File("manifest_details.tsv"),
                            "file\tskeleton\n01_01.bvh\tCMU31\n01_02.bvh\tCMU31\n02_01.bvh\tCMU31\n"
                            "02_02.bvh\tCMU31\niclone_cc/03_01.bvh\tCC\n09_09.bvh\tCMU31\n");
    testing::WriteFileOrDie(dir_.File("subset_5class.tsv"),
                            "file\tcategory\tskeleton\n01_01.bvh\twalk\tCMU31\n02_01.bvh\twalk\tCMU31\n"
                            "02_02.bvh\tkick\tCMU31\n09_09.bvh\trun\tCMU31\niclone_cc/03_01.bvh\twalk\tCC\n");
  }
  std::vector<MotionInfo> Indexed() const {
    // Out of id order, with the files where an index built elsewhere saw them.
    return {{"02_01", "/elsewhere/02_01.bvh", 120, 1201},
            {"01_01", "/elsewhere/01_01.bvh", 120, 100},
            {"03_01", "/elsewhere/iclone_cc/03_01.bvh", 60, 100},
            {"01_02", "/elsewhere/01_02.bvh", 120, 100},
            {"02_02", "/elsewhere/02_02.bvh", 120, 100},
            {"77_01", "/elsewhere/77_01.bvh", 120, 100}};
  }
  testing::TempDir dir_;
};

TEST_F(EvalSetTest, LabelsEveryIndexedTake) {
  absl::StatusOr<EvalSet> set = MakeEvalSet(Indexed(), dir_.path());
  ASSERT_TRUE(set.ok()) << set.status();
  ASSERT_EQ(set->takes.size(), 6u);
  std::vector<std::string> ids;
  for (const EvalTake& t : set->takes) ids.push_back(t.id);
  EXPECT_THAT(ids, ElementsAre("01_01", "01_02", "02_01", "02_02", "03_01", "77_01"));
  const EvalTake& t = set->takes[2];
  EXPECT_EQ(t.category, "walk");
  EXPECT_EQ(t.subject, "02");
  EXPECT_TRUE(t.cmu31);
  EXPECT_EQ(t.path, dir_.File("02_01.bvh"));  // from the data folder, not where the index saw it
  EXPECT_DOUBLE_EQ(t.duration_seconds(), 10);
  EXPECT_FALSE(set->takes[4].cmu31);  // the iClone take
  EXPECT_EQ(set->takes[4].path, dir_.File("iclone_cc/03_01.bvh"));
  EXPECT_EQ(set->takes[5].category, "");  // not in the manifest
  EXPECT_EQ(set->category_size.at("walk"), 4);
  EXPECT_EQ(set->category_size.at("kick"), 1);
}

TEST_F(EvalSetTest, QueriesAreTheCmu31SubsetTakesWithAnotherOfTheirCategory) {
  absl::StatusOr<EvalSet> set = MakeEvalSet(Indexed(), dir_.path());
  ASSERT_TRUE(set.ok()) << set.status();
  // 02_02 is the only kick, 09_09 is not indexed, 03_01 is not CMU31.
  EXPECT_THAT(set->queries, ElementsAre(0, 2));
  std::string warnings;
  for (const std::string& w : set->warnings) warnings += w + "\n";
  EXPECT_THAT(warnings, HasSubstr("77_01.bvh is not in manifest.tsv"));
  EXPECT_THAT(warnings, HasSubstr("09_09.bvh of subset_5class.tsv is not in the index"));
  EXPECT_THAT(warnings, HasSubstr("02_02.bvh: no other take of its category"));
}

TEST_F(EvalSetTest, MissingTableOrColumnIsAnError) {
  testing::WriteFileOrDie(dir_.File("manifest_details.tsv"), "file\tnot_skeleton\n01_01.bvh\tCMU31\n");
  absl::StatusOr<EvalSet> set = MakeEvalSet(Indexed(), dir_.path());
  ASSERT_FALSE(set.ok());
  EXPECT_THAT(set.status().message(), HasSubstr("no column 'skeleton'"));
  EXPECT_FALSE(MakeEvalSet(Indexed(), dir_.File("nowhere")).ok());
}

TEST_F(EvalSetTest, NoQueryIsNotFound) {
  std::vector<MotionInfo> only_kick = {{"02_02", "/x/02_02.bvh", 120, 100}};
  absl::StatusOr<EvalSet> set = MakeEvalSet(only_kick, dir_.path());
  ASSERT_FALSE(set.ok());
  EXPECT_EQ(set.status().code(), absl::StatusCode::kNotFound);
}

TEST(ReadTsvTest, RejectsRaggedRows) {
  testing::TempDir dir;
  testing::WriteFileOrDie(dir.File("t.tsv"), "a\tb\r\n1\t2\r\n3\n");
  absl::StatusOr<std::vector<TsvRow>> rows = ReadTsv(dir.File("t.tsv"), {"a"});
  ASSERT_FALSE(rows.ok());
  EXPECT_THAT(rows.status().message(), HasSubstr(":3: 1 columns"));
  testing::WriteFileOrDie(dir.File("t.tsv"), "a\tb\r\n1\t2\r\n");
  rows = ReadTsv(dir.File("t.tsv"), {"a", "b"});
  ASSERT_TRUE(rows.ok()) << rows.status();
  EXPECT_EQ((*rows)[0].at("b"), "2");  // the CR of a CRLF file is not part of the cell
}

TEST(SubjectTest, IsTheIdBeforeTheFirstUnderscore) {
  EXPECT_EQ(SubjectOf("118_07"), "118");
  EXPECT_EQ(SubjectOf("06_01__v004"), "06");
  EXPECT_EQ(SubjectOf("take"), "take");
}

TEST(EveryNthQueryTest, KeepsEveryCategory) {
  EvalSet set;
  for (const char* c : {"walk", "walk", "walk", "walk", "walk", "kick", "run", "run"}) {
    set.queries.push_back(static_cast<int>(set.takes.size()));
    EvalTake t;
    t.category = c;
    set.takes.push_back(t);
  }
  EXPECT_THAT(EveryNthQueryPerCategory(set, 4), ElementsAre(0, 4, 5, 6));
  EXPECT_EQ(EveryNthQueryPerCategory(set, 1), set.queries);
}

}  // namespace
}  // namespace motionsearch
