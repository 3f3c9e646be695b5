#include "common/eval/experiment.h"

#include <cmath>
#include <filesystem>

#include "common/import/import.h"
#include "common/index/index_builder.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch {
namespace {

using ::testing::ElementsAre;

EvalTake Labeled(const std::string& id, const std::string& category) {
  EvalTake t;
  t.id = id;
  t.category = category;
  t.subject = SubjectOf(id);
  return t;
}

// Subject 1 has three walks, subject 2 two walks and a run, subject 3 a run.
EvalSet SmallSet() {
  EvalSet set;
  set.takes = {Labeled("1_a", "walk"), Labeled("1_b", "walk"), Labeled("1_c", "walk"), Labeled("2_a", "walk"),
               Labeled("2_b", "walk"), Labeled("2_c", "run"),  Labeled("3_a", "run")};
  for (const EvalTake& t : set.takes) ++set.category_size[t.category];
  set.queries = {0, 3, 5};
  return set;
}

TEST(ScoreCategoryQueryTest, TopNAndCrossSubject) {
  const EvalSet set = SmallSet();
  // Query 1_a: its ranking 1_b (walk, own subject), 2_c (run), 2_a, 3_a, 1_c, 2_b.
  const CategoryOutcome q = ScoreCategoryQuery(set, 0, {1, 5, 3, 6, 2, 4}, 20);
  EXPECT_EQ(q.n, 4);                      // the other 4 walks
  EXPECT_DOUBLE_EQ(q.tp, 2.0 / 4);        // 1_b and 2_a in the top 4
  EXPECT_DOUBLE_EQ(q.ap, (1.0 / 1 + 2.0 / 3 + 3.0 / 5 + 4.0 / 6) / 4);
  // Without subject 1: 2_c, 2_a, 3_a, 2_b; N' = 2 walks of other subjects.
  EXPECT_EQ(q.cross_n, 2);
  EXPECT_DOUBLE_EQ(q.cross_tp, 1.0 / 2);
  EXPECT_THAT(q.top, ElementsAre(1, 5, 3, 6));
  // --top caps both N and N'.
  const CategoryOutcome capped = ScoreCategoryQuery(set, 0, {1, 5, 3, 6, 2, 4}, 1);
  EXPECT_EQ(capped.n, 1);
  EXPECT_EQ(capped.cross_n, 1);
  EXPECT_DOUBLE_EQ(capped.cross_tp, 0);  // 2_c is first once subject 1 is gone
}

TEST(ScoreCategoryQueryTest, NoOtherSubjectSkipsCrossSubject) {
  EvalSet set = SmallSet();
  set.takes[6].category = "jump";  // 3_a: now 2_c is the only run
  set.category_size = {};
  for (const EvalTake& t : set.takes) ++set.category_size[t.category];
  const CategoryOutcome q = ScoreCategoryQuery(set, 5, {6, 0, 1, 2, 3, 4}, 20);
  EXPECT_EQ(q.n, 0);
  EXPECT_EQ(q.cross_n, 0);
  EXPECT_TRUE(std::isnan(q.cross_tp));
}

TEST(SummarizeCategoriesTest, MeanOfCategoriesWeighsEachCategoryOnce) {
  const EvalSet set = SmallSet();
  MethodRun run;
  // Two walk queries with TP 1 and 0.5, one run query with TP 0.
  run.categories = {ScoreCategoryQuery(set, 0, {1, 2, 3, 4, 5, 6}, 20),
                    ScoreCategoryQuery(set, 3, {5, 6, 0, 1, 2, 4}, 2),
                    ScoreCategoryQuery(set, 5, {0, 6, 1, 2, 3, 4}, 1)};
  run.categories[0].seconds = 0.001;
  const CategoryReport r = SummarizeCategories(set, run, 20);
  ASSERT_GE(r.categories.size(), 5u);  // the paper's five, even without queries
  EXPECT_EQ(r.categories[0].category, "walk");
  EXPECT_EQ(r.categories[0].queries, 2);
  EXPECT_DOUBLE_EQ(r.categories[0].tp, (1.0 + 0.0) / 2);
  EXPECT_EQ(r.categories[1].category, "run");
  EXPECT_DOUBLE_EQ(r.categories[1].tp, 0);
  EXPECT_TRUE(std::isnan(r.categories[2].tp));  // jump: no query
  EXPECT_EQ(r.mean_of_categories.queries, 2);
  EXPECT_DOUBLE_EQ(r.mean_of_categories.tp, (0.5 + 0.0) / 2);
  EXPECT_DOUBLE_EQ(r.mean_of_queries.tp, (1.0 + 0.0 + 0.0) / 3);
  EXPECT_DOUBLE_EQ(r.p99_ms, 1 * 0.98);  // interpolated between 0 ms and 1 ms
}

TEST(ExcerptScoringTest, RankAndIouOfTheSource) {
  const Excerpt e{4, {100, 200}};
  Ranking r;
  r.hits = {{2, {0, 50}}, {4, {150, 250}}, {1, {100, 200}}};
  const ExcerptOutcome o = ScoreExcerptQuery(e, r);
  EXPECT_EQ(o.rank, 2);
  EXPECT_DOUBLE_EQ(o.iou, 50.0 / 150);
  EXPECT_EQ(o.found, (FrameRange{150, 250}));
  EXPECT_EQ(ScoreExcerptQuery({7, {0, 10}}, r).rank, 0);
}

TEST(ExcerptScoringTest, Shares) {
  const std::vector<ExcerptOutcome> outcomes = {
      {1, 0.9, 0.001, {}}, {1, 0.2, 0.002, {}}, {3, 0.7, 0.003, {}}, {0, 0, 0.004, {}}};
  const ExcerptFigures f = SummarizeExcerpts(outcomes);
  EXPECT_EQ(f.queries, 4);
  EXPECT_DOUBLE_EQ(f.rank1, 0.5);
  EXPECT_DOUBLE_EQ(f.localized, 0.25);
  EXPECT_DOUBLE_EQ(f.top3, 0.75);
  EXPECT_DOUBLE_EQ(f.top3_localized, 0.5);
  EXPECT_NEAR(f.mean_iou, (0.9 + 0.2 + 0.7) / 3, 1e-12);
  EXPECT_NEAR(f.median_ms, 2.5, 1e-9);
  EXPECT_TRUE(std::isnan(SummarizeExcerpts({}).rank1));
}

TEST(ExcerptWayTest, NamesAndTempos) {
  EXPECT_EQ(ExcerptWayName(ExcerptWay::kByRange), "id+range");
  EXPECT_EQ(ExcerptWayTempo(ExcerptWay::kSlower), 0.75);
  EXPECT_EQ(ExcerptWayTempo(ExcerptWay::kFaster), 1.33);
  EXPECT_FALSE(IsTempoWay(ExcerptWay::kByFile));
  EXPECT_TRUE(IsTempoWay(ExcerptWay::kFaster));
}

TEST(PaperMatchParamsTest, IsAlgorithm2AsPrinted) {
  const MatchParams p = PaperMatchParams();
  EXPECT_EQ(p.mode, MatchMode::kWhole);
  EXPECT_FLOAT_EQ(p.max_tolerance, 0.02f);
  EXPECT_EQ(p.min_con_num, 5);
  EXPECT_FLOAT_EQ(p.alpha, 0.5f);
}

// The experiment end to end on a small synthetic set: an index of it, the
// methods, excerpt queries in every way.
class ExperimentTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    synth::SetOptions options;
    options.out_dir = dir_->File("takes");
    options.per_class = 2;
    options.seed = 5;
    options.fps = 60;
    options.classes = {"walk", "run", "jump"};
    ASSERT_TRUE(synth::WriteSyntheticSet(options).ok());
    IndexBuildOptions build;
    build.num_shards = 2;
    build.threads = 2;
    ASSERT_TRUE(BuildIndex(*FindMotionFiles({options.out_dir}), dir_->File("index"), build).ok());
    absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::Load(dir_->File("index"));
    ASSERT_TRUE(index.ok()) << index.status();
    index_ = index->release();
    set_ = new EvalSet();
    for (const auto& shard : index_->shards()) {
      for (const EncodedMotion& m : shard->shard().motions) {
        EvalTake t;
        t.id = m.info.id;
        t.path = m.info.source_path;
        t.category = t.id.substr(0, t.id.find('_'));
        t.subject = t.id.back() == '1' ? "a" : "b";
        t.cmu31 = true;
        t.fps = m.info.fps;
        t.num_frames = m.info.num_frames;
        set_->takes.push_back(t);
      }
    }
    std::sort(set_->takes.begin(), set_->takes.end(), [](const EvalTake& a, const EvalTake& b) { return a.id < b.id; });
    for (int t = 0; t < static_cast<int>(set_->takes.size()); ++t) {
      ++set_->category_size[set_->takes[t].category];
      set_->queries.push_back(t);
      // Frames 0.5 s to 2 s of every take.
      excerpts_.push_back({t, {30, 120}});
    }
  }
  static void TearDownTestSuite() {
    delete set_;
    delete index_;
    delete dir_;
  }

  static testing::TempDir* dir_;
  static EmbeddedIndex* index_;
  static EvalSet* set_;
  static std::vector<Excerpt> excerpts_;
};
testing::TempDir* ExperimentTest::dir_ = nullptr;
EmbeddedIndex* ExperimentTest::index_ = nullptr;
EvalSet* ExperimentTest::set_ = nullptr;
std::vector<Excerpt> ExperimentTest::excerpts_;

TEST_F(ExperimentTest, ExcerptQueriesInEveryWay) {
  absl::StatusOr<BaselineSpace> space = BaselineSpace::Build(*set_, {}, index_->library().params(), {}, 2);
  ASSERT_TRUE(space.ok()) << space.status();
  absl::StatusOr<std::vector<ExcerptQueries>> queries =
      PrepareExcerptQueries(*set_, excerpts_, *index_, {}, &*space, 2);
  ASSERT_TRUE(queries.ok()) << queries.status();
  ASSERT_EQ(queries->size(), excerpts_.size());
  const ExcerptQueries& q = (*queries)[0];
  // 90 frames at 60 fps: 1.5 s, 15 rows at 10 fps; the tempo changes scale the file's frames.
  EXPECT_EQ(q.ways[static_cast<int>(ExcerptWay::kByRange)].frames.rows(), 15);
  const int file_rows = static_cast<int>(q.ways[static_cast<int>(ExcerptWay::kByFile)].frames.rows());
  EXPECT_NEAR(file_rows, 15, 1);
  EXPECT_GT(q.ways[static_cast<int>(ExcerptWay::kSlower)].frames.rows(), file_rows);
  EXPECT_LT(q.ways[static_cast<int>(ExcerptWay::kFaster)].frames.rows(), file_rows);
  for (const MethodQuery& way : q.ways) EXPECT_FALSE(way.encoded.lists[0].empty());
}

TEST_F(ExperimentTest, DtwFindsAnExcerptOfTheStoredFramesWhereItIs) {
  absl::StatusOr<BaselineSpace> space = BaselineSpace::Build(*set_, {}, index_->library().params(), {}, 2);
  ASSERT_TRUE(space.ok()) << space.status();
  absl::StatusOr<std::vector<ExcerptQueries>> queries =
      PrepareExcerptQueries(*set_, excerpts_, *index_, {}, &*space, 2);
  ASSERT_TRUE(queries.ok()) << queries.status();
  const std::unique_ptr<EvalMethod> dtw = MakeDtwMethod(*space);
  absl::StatusOr<MethodRun> run = RunMethod(*dtw, *set_, set_->queries, 20, *queries, 2);
  ASSERT_TRUE(run.ok()) << run.status();
  for (const ExcerptOutcome& o : run->excerpts[static_cast<int>(ExcerptWay::kByRange)]) {
    EXPECT_EQ(o.rank, 1);
    EXPECT_GE(o.iou, 0.85) << o.found.begin << ":" << o.found.end;
  }
  // Category queries: every other take ranked once.
  ASSERT_EQ(run->categories.size(), set_->takes.size());
  EXPECT_EQ(run->categories[0].n, 1);
}

TEST_F(ExperimentTest, ResultsDoNotDependOnTheThreadCount) {
  const std::unique_ptr<EvalMethod> ours = MakeOursMethod("ours", *index_, *set_, SearchOptions().match);
  absl::StatusOr<std::vector<ExcerptQueries>> queries = PrepareExcerptQueries(*set_, excerpts_, *index_, {}, nullptr, 2);
  ASSERT_TRUE(queries.ok()) << queries.status();
  absl::StatusOr<MethodRun> one = RunMethod(*ours, *set_, set_->queries, 20, *queries, 1);
  absl::StatusOr<MethodRun> three = RunMethod(*ours, *set_, set_->queries, 20, *queries, 3);
  ASSERT_TRUE(one.ok() && three.ok());
  ASSERT_EQ(one->categories.size(), three->categories.size());
  for (size_t i = 0; i < one->categories.size(); ++i) {
    EXPECT_EQ(one->categories[i].top, three->categories[i].top);
    EXPECT_EQ(one->categories[i].ap, three->categories[i].ap);
  }
  for (int w = 0; w < kNumExcerptWays; ++w) {
    for (size_t e = 0; e < excerpts_.size(); ++e) {
      EXPECT_EQ(one->excerpts[w][e].rank, three->excerpts[w][e].rank);
      EXPECT_EQ(one->excerpts[w][e].found, three->excerpts[w][e].found);
    }
  }
  // Asked for by its own id and range, an excerpt is found in its own take.
  for (const ExcerptOutcome& o : one->excerpts[static_cast<int>(ExcerptWay::kByRange)]) EXPECT_GE(o.rank, 1);
}

TEST_F(ExperimentTest, AnExcerptOutsideItsTakeIsAnError) {
  const std::vector<Excerpt> bad = {{0, {0, set_->takes[0].num_frames + 10}}};
  absl::StatusOr<std::vector<ExcerptQueries>> queries = PrepareExcerptQueries(*set_, bad, *index_, {}, nullptr, 1);
  ASSERT_FALSE(queries.ok());
  EXPECT_THAT(queries.status().message(), ::testing::HasSubstr("does not fit"));
}

}  // namespace
}  // namespace motionsearch
