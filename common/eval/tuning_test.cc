#include "common/eval/tuning.h"

#include <filesystem>
#include <set>

#include "absl/strings/str_cat.h"
#include "common/import/import.h"
#include "common/index/index_builder.h"
#include "common/search/match_defaults.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;

// An index of synthetic takes of four classes, three takes each.
class TuneTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    synth::SetOptions options;
    options.out_dir = dir_->File("takes");
    options.per_class = 3;
    options.seed = 3;
    options.fps = 60;
    options.classes = {"walk", "run", "jump", "kick"};
    ASSERT_TRUE(synth::WriteSyntheticSet(options).ok());
    IndexBuildOptions build;
    build.num_shards = 2;
    build.threads = 2;
    ASSERT_TRUE(BuildIndex(*FindMotionFiles({options.out_dir}), dir_->File("index"), build).ok());
    index_ = EmbeddedIndex::Load(dir_->File("index")).value().release();
  }
  static void TearDownTestSuite() {
    delete index_;
    delete dir_;
  }
  // Every take labelled with its class (the id's prefix); subjects by the
  // take's number, so each subject has one take of every class.
  static std::string Labels() {
    std::string text = "motion_id\tcategory\tsubject\n";
    for (const auto& shard : index_->shards()) {
      for (const EncodedMotion& m : shard->shard().motions) {
        const std::string& id = m.info.id;
        text += absl::StrCat(id, "\t", id.substr(0, id.find('_')), "\tperformer", std::string(1, id.back()), "\n");
      }
    }
    return text;
  }

  static testing::TempDir* dir_;
  static EmbeddedIndex* index_;
};
testing::TempDir* TuneTest::dir_ = nullptr;
EmbeddedIndex* TuneTest::index_ = nullptr;

TEST_F(TuneTest, ScoresEveryPointAndHoldsOutEverySubjectOnce) {
  testing::WriteFileOrDie(dir_->File("labels.tsv"), Labels());
  absl::StatusOr<std::vector<LabelledTake>> labels = ReadLabels(dir_->File("labels.tsv"), *index_);
  ASSERT_TRUE(labels.ok()) << labels.status();
  ASSERT_EQ(labels->size(), 12u);
  EXPECT_EQ((*labels)[0].subject.rfind("performer", 0), 0u);
  TuneGrid grid{MatchMode::kSubsequence, {0.02f, 0.1f}, {1, 3}, {0.5f}};
  TuneOptions options;
  options.threads = 2;
  absl::StatusOr<TuneResult> r = Tune(*index_, *labels, grid, options);
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->points.size(), 4u);
  ASSERT_EQ(r->scores.size(), 4u);
  EXPECT_EQ(r->queries, 12);
  EXPECT_EQ(r->categories, 4);
  for (double s : r->scores) {
    EXPECT_GE(s, 0);
    EXPECT_LE(s, 1);
    EXPECT_LE(s, r->scores[r->best]);
  }
  // Synthetic classes are easy: the best point ranks most same-class takes first.
  EXPECT_GT(r->scores[r->best], 0.5);
  ASSERT_EQ(r->folds.size(), 3u);
  std::multiset<std::string> held_out;
  int fold_queries = 0;
  for (const FoldResult& f : r->folds) {
    held_out.insert(f.subjects.begin(), f.subjects.end());
    fold_queries += f.queries;
    EXPECT_EQ(f.queries, 4) << "one subject of 4 takes each";
    EXPECT_GE(f.chosen, 0);
  }
  EXPECT_EQ(held_out, (std::multiset<std::string>{"performer1", "performer2", "performer3"}));
  EXPECT_EQ(fold_queries, 12);

  // The chosen point, written as the index's defaults, is what loading the index gives.
  ASSERT_TRUE(WriteMatchDefaults(dir_->File("index"), r->points[r->best], "test").ok());
  std::unique_ptr<EmbeddedIndex> reloaded = EmbeddedIndex::Load(dir_->File("index")).value();
  const MatchParams& d = reloaded->match_defaults();
  EXPECT_EQ(d.max_tolerance, r->points[r->best].max_tolerance);
  EXPECT_EQ(d.min_con_num, r->points[r->best].min_con_num);
  EXPECT_EQ(d.alpha, r->points[r->best].alpha);
  EXPECT_EQ(d.mode, MatchMode::kSubsequence);
  std::filesystem::remove(MatchDefaultsPath(dir_->File("index")));
}

TEST_F(TuneTest, BadLabelsAreRefusedNamingTheLine) {
  const auto error = [&](const std::string& text) {
    testing::WriteFileOrDie(dir_->File("bad.tsv"), text);
    return std::string(ReadLabels(dir_->File("bad.tsv"), *index_).status().message());
  };
  EXPECT_THAT(error("motion_id\tcategory\nwalk_01\twalk\nno_such\twalk\n"),
              HasSubstr("bad.tsv:3: no motion 'no_such' in the index"));
  EXPECT_THAT(error("motion_id\tcategory\nwalk_01\twalk\nwalk_01\trun\n"), HasSubstr("bad.tsv:3: motion 'walk_01' is labelled twice"));
  EXPECT_THAT(error("motion_id\tcategory\nwalk_01\t\n"), HasSubstr("bad.tsv:2: expected a category"));
  EXPECT_THAT(error("id\tcategory\nwalk_01\twalk\n"), HasSubstr("motion_id"));
}

TEST_F(TuneTest, OneSubjectCannotBeCrossValidated) {
  std::vector<LabelledTake> labels = {{"walk_01", "walk", "s"}, {"walk_02", "walk", "s"}};
  EXPECT_THAT(Tune(*index_, labels, DefaultTuneGrid(MatchMode::kSubsequence), TuneOptions()).status().message(),
              HasSubstr("at least 2 subjects"));
}

TEST(MatchDefaultsTest, MissingFileGivesTheBuiltInDefaultsAndBadFilesAreRefused) {
  testing::TempDir dir;
  absl::StatusOr<MatchParams> none = ReadMatchDefaults(dir.path());
  ASSERT_TRUE(none.ok());
  EXPECT_EQ(none->mode, BuiltInMatchDefaults().mode);
  EXPECT_EQ(none->max_tolerance, BuiltInMatchDefaults().max_tolerance);

  MatchParams p = PaperMatchParams();
  p.alpha = 0.25f;
  ASSERT_TRUE(WriteMatchDefaults(dir.path(), p, "why").ok());
  absl::StatusOr<MatchParams> back = ReadMatchDefaults(dir.path());
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->mode, MatchMode::kWhole);
  EXPECT_EQ(back->alpha, 0.25f);
  EXPECT_EQ(back->min_con_num, 5);

  for (const auto& [text, what] : std::vector<std::pair<std::string, std::string>>{
           {"[1]", "expected a JSON object"},
           {"{\"mode\": \"fuzzy\"}", "\"mode\" must be"},
           {"{\"alpha\": 2}", "alpha must be from 0 to 1"},
           {"{\"min_con_num\": 0.5}", "\"min_con_num\" must be an integer"},
           {"{\"speed\": 1}", "unknown key \"speed\""},
           {"{not json", "expected a JSON object"}}) {
    EXPECT_THAT(ParseMatchDefaults(text, "d.json").status().message(), HasSubstr(what)) << text;
    EXPECT_THAT(ParseMatchDefaults(text, "d.json").status().message(), HasSubstr("d.json: ")) << text;
  }
  EXPECT_FALSE(WriteMatchDefaults(dir.path(), MatchParams{0.5f, 0, 0.5f, MatchMode::kWhole}, "").ok());
}

}  // namespace
}  // namespace motionsearch
