// Metadata end to end on an index: the sidecar applied at index time and
// stored in the shards, and the filters' one promise — a filtered search
// is exact among matching takes — checked as a property on random
// synthetic takes, random metadata and random filters.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <random>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/index/index_builder.h"
#include "common/search/filter.h"
#include "common/search/searcher.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;

constexpr int kShards = 2;

class MetadataFilterTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    synth::SetOptions set;
    set.out_dir = dir_->File("takes");
    set.per_class = 3;
    set.fps = 30;
    set.seed = 13;
    absl::StatusOr<std::vector<synth::WrittenTake>> takes = synth::WriteSyntheticSet(set);
    ASSERT_TRUE(takes.ok()) << takes.status();
    // Random metadata for every take, as a TSV sidecar naming takes by file,
    // and one row naming no take.
    std::mt19937 rng(2026);
    const std::vector<std::string> categories = {"kick", "walk", "jump", ""};
    std::string tsv = "file\tcategory\tsubject\ttags\tsession\tstudio\tdescription\n";
    for (const synth::WrittenTake& t : *takes) {
      files_.push_back(set.out_dir + "/" + t.file);
      std::vector<std::string> tags;
      for (const char* tag : {"a", "b", "c"}) {
        if (rng() % 2) tags.push_back(tag);
      }
      absl::StrAppend(&tsv, t.file, "\t", categories[rng() % categories.size()], "\t", 1 + rng() % 5, "\t",
                      absl::StrJoin(tags, ","), "\t", 1 + rng() % 4, "\t", rng() % 2 ? "North" : "south", "\t",
                      t.params.class_name, " take ", rng() % 100, "\n");
    }
    absl::StrAppend(&tsv, "nowhere.bvh\tkick\t1\t\t1\tNorth\tlost\n");
    testing::WriteFileOrDie(dir_->File("meta.tsv"), tsv);

    IndexBuildOptions options;
    options.num_shards = kShards;
    absl::StatusOr<MetadataTable> table = ReadMetadataSidecar(dir_->File("meta.tsv"));
    ASSERT_TRUE(table.ok()) << table.status();
    options.metadata = *std::move(table);
    absl::StatusOr<IndexBuildReport> report = BuildIndex(files_, dir_->File("index"), options);
    ASSERT_TRUE(report.ok()) << report.status();
    report_ = new IndexBuildReport(*std::move(report));
    absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::Load(dir_->File("index"));
    ASSERT_TRUE(index.ok()) << index.status();
    index_ = index->release();
  }
  static void TearDownTestSuite() {
    delete index_;
    delete report_;
    delete dir_;
  }

  // Every take of the index.
  static std::vector<const EncodedMotion*> AllMotions() {
    std::vector<const EncodedMotion*> all;
    for (const auto& shard : index_->shards()) {
      for (const EncodedMotion& m : shard->shard().motions) all.push_back(&m);
    }
    return all;
  }

  static testing::TempDir* dir_;
  static std::vector<std::string> files_;
  static IndexBuildReport* report_;
  static EmbeddedIndex* index_;
};

testing::TempDir* MetadataFilterTest::dir_ = nullptr;
std::vector<std::string> MetadataFilterTest::files_;
IndexBuildReport* MetadataFilterTest::report_ = nullptr;
EmbeddedIndex* MetadataFilterTest::index_ = nullptr;

TEST_F(MetadataFilterTest, SidecarRowsReachTheShards) {
  EXPECT_EQ(report_->with_metadata, static_cast<int>(files_.size()));
  ASSERT_EQ(report_->metadata_warnings.size(), 1u);
  EXPECT_THAT(report_->metadata_warnings[0], HasSubstr("meta.tsv:"));
  EXPECT_THAT(report_->metadata_warnings[0], HasSubstr("names no take of this index (file nowhere.bvh)"));
  int described = 0;
  for (const EncodedMotion* m : AllMotions()) {
    const MotionMetadata& md = m->info.metadata;
    EXPECT_FALSE(md.performer.empty()) << m->info.id;  // `subject` is the performer
    EXPECT_EQ(md.attributes.count("session"), 1u) << m->info.id;
    EXPECT_THAT(md.description, HasSubstr(" take ")) << m->info.id;
    described += md.description.empty() ? 0 : 1;
  }
  EXPECT_EQ(described, static_cast<int>(files_.size()));
}

TEST_F(MetadataFilterTest, FramesAndFpsColumnsAreCheckedAgainstTheTake) {
  const EncodedMotion* m = AllMotions().front();
  const std::string file = std::filesystem::path(m->info.source_path).filename().string();
  testing::WriteFileOrDie(dir_->File("frames.tsv"), absl::StrCat("file\tframes\tfps\n", file, "\t",
                                                                 m->info.num_frames + 1, "\t", m->info.fps * 4, "\n"));
  IndexBuildOptions options;
  absl::StatusOr<MetadataTable> table = ReadMetadataSidecar(dir_->File("frames.tsv"));
  ASSERT_TRUE(table.ok()) << table.status();
  options.metadata = *std::move(table);
  absl::StatusOr<IndexBuildReport> report = BuildIndex({m->info.source_path, files_.back()}, dir_->File("i2"), options);
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_EQ(report->metadata_warnings.size(), 2u);
  EXPECT_THAT(report->metadata_warnings[0],
              HasSubstr(absl::StrCat("frames.tsv:2: frames ", m->info.num_frames + 1, ", but take '", m->info.id,
                                     "' has ", m->info.num_frames, " (the take's count is kept)")));
  EXPECT_THAT(report->metadata_warnings[1], HasSubstr("(the take's rate is kept)"));

  // A rate the sidecar rounds (as CMU's manifest gives 120 for 120.0005 fps) is no disagreement.
  testing::WriteFileOrDie(dir_->File("rounded.tsv"), absl::StrCat("file\tframes\tfps\n", file, "\t",
                                                                  m->info.num_frames, "\t", m->info.fps * 1.00001, "\n"));
  table = ReadMetadataSidecar(dir_->File("rounded.tsv"));
  ASSERT_TRUE(table.ok()) << table.status();
  options.metadata = *std::move(table);
  report = BuildIndex({m->info.source_path, files_.back()}, dir_->File("i3"), options);
  ASSERT_TRUE(report.ok()) << report.status();
  EXPECT_TRUE(report->metadata_warnings.empty()) << report->metadata_warnings.front();
}

// A random filter over the values the sidecar used: one to three expressions.
std::vector<std::string> RandomFilter(std::mt19937& rng) {
  const std::vector<std::string> pool = {
      "category=kick",       "category!=walk",     "category=jump,kick", "category=", "performer<3",
      "performer>=4",        "performer=1,2,5",    "tag=a",              "tag!=b",    "tag=b,c",
      "session<=2",          "session>1",          "studio~NORTH",       "studio=south", "duration<4",
      "duration>=3",         "frames>100",         "fps=30",             "description~take 1", "id~_0",
      "source~takes/",       "missing!=1"};
  std::vector<std::string> where;
  const int n = 1 + static_cast<int>(rng() % 3);
  for (int i = 0; i < n; ++i) where.push_back(pool[rng() % pool.size()]);
  return where;
}

void ExpectSameHits(const std::vector<SearchHit>& got, const std::vector<SearchHit>& want, const std::string& what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  for (size_t i = 0; i < got.size(); ++i) {
    EXPECT_EQ(got[i].motion_id, want[i].motion_id) << what << " rank " << i + 1;
    EXPECT_EQ(got[i].score, want[i].score) << what << " rank " << i + 1;
    EXPECT_EQ(got[i].frames, want[i].frames) << what << " rank " << i + 1;
    EXPECT_EQ(got[i].query_frames, want[i].query_frames) << what << " rank " << i + 1;
    EXPECT_EQ(got[i].node_scores, want[i].node_scores) << what << " rank " << i + 1;
    EXPECT_EQ(got[i].frame_similarity, want[i].frame_similarity) << what << " rank " << i + 1;
  }
}

// The property of the "Filters" check: a search with a filter is
// the full ranking (every take, no filter) filtered afterwards and cut to
// N — scores, ranges and order — in both match modes. Refinement re-ranks
// a candidate set, so it is compared below against an index holding only
// the matching takes; here the pattern stage is the ranking.
TEST_F(MetadataFilterTest, FilteredSearchIsTheFullRankingFilteredAndCut) {
  std::mt19937 rng(7);
  const std::vector<const EncodedMotion*> all = AllMotions();
  int nonempty = 0, checked = 0;
  for (int round = 0; round < 60; ++round) {
    const EncodedMotion* query_take = all[rng() % all.size()];
    absl::StatusOr<EncodedQuery> query = QueryFromEncoded(*query_take, std::nullopt);
    ASSERT_TRUE(query.ok()) << query.status();
    const std::vector<std::string> where = RandomFilter(rng);
    absl::StatusOr<MotionFilter> filter = ParseFilter(where);
    ASSERT_TRUE(filter.ok()) << filter.status();
    SearchOptions options;
    options.refine = false;
    options.match.mode = round % 3 == 0 ? MatchMode::kWhole : MatchMode::kSubsequence;
    if (round % 4 == 1) options.exclude_ids = {all[rng() % all.size()]->info.id};
    options.top_n = static_cast<int>(all.size());
    std::vector<SearchHit> want;
    for (const SearchHit& h : index_->Search(*query, options)) {
      if (filter->Matches(index_->FindMotion(h.motion_id)->info)) want.push_back(h);
    }
    options.top_n = 1 + static_cast<int>(rng() % 6);
    if (want.size() > static_cast<size_t>(options.top_n)) want.resize(options.top_n);
    options.filter = *filter;
    const std::vector<SearchHit> got = index_->Search(*query, options);
    ExpectSameHits(got, want, absl::StrCat("query ", query_take->info.id, " where ", absl::StrJoin(where, " ")));
    nonempty += want.empty() ? 0 : 1;
    ++checked;
  }
  EXPECT_EQ(checked, 60);
  // The filters are neither all-pass nor all-fail: most rounds rank something.
  EXPECT_GT(nonempty, 30);
}

// With refinement (and in every mode) a filtered search answers exactly as
// the same shards holding only the matching takes, with the same library:
// the takes a filter leaves out take no part in the answer.
TEST_F(MetadataFilterTest, FilteredSearchEqualsAnIndexOfOnlyTheMatchingTakes) {
  std::mt19937 rng(11);
  const std::vector<const EncodedMotion*> all = AllMotions();
  for (int round = 0; round < 40; ++round) {
    const EncodedMotion* query_take = all[rng() % all.size()];
    absl::StatusOr<EncodedQuery> query = QueryFromEncoded(*query_take, std::nullopt);
    ASSERT_TRUE(query.ok()) << query.status();
    const std::vector<std::string> where = RandomFilter(rng);
    absl::StatusOr<MotionFilter> filter = ParseFilter(where);
    ASSERT_TRUE(filter.ok()) << filter.status();
    SearchOptions options;
    options.top_n = 1 + static_cast<int>(rng() % 5);
    options.match.mode = round % 4 == 0 ? MatchMode::kWhole : MatchMode::kSubsequence;
    options.exclude_regions = {OwnRegion(query_take->info.id, std::nullopt)};
    std::vector<ShardAnswer> want_parts;
    int matching = 0;
    for (const auto& shard : index_->shards()) {
      ShardIndex only = shard->shard();
      std::erase_if(only.motions, [&](const EncodedMotion& m) { return !filter->Matches(m.info); });
      matching += static_cast<int>(only.motions.size());
      const ShardSearcher subset(&index_->library(), std::move(only));
      want_parts.push_back(subset.SearchPart(*query, options));
      EXPECT_EQ(shard->num_matching(*filter), subset.num_motions());
    }
    const std::vector<SearchHit> want = MergeShardAnswers(std::move(want_parts), options.top_n);
    options.filter = *filter;
    ExpectSameHits(index_->Search(*query, options), want,
                   absl::StrCat("query ", query_take->info.id, " where ", absl::StrJoin(where, " ")));
    EXPECT_LE(matching, static_cast<int>(all.size()));
  }
}

// CMU's manifest.tsv as the sidecar: every one of its rows parses, names a
// file, and maps subject to performer; frames and fps are kept for checking.
TEST(CmuManifestTest, ParsesAsASidecar) {
  const std::optional<std::string> cmu = testing::CmuDataDir();
  if (!cmu) GTEST_SKIP() << "no CMU data (set MS_CMU_DATA)";
  absl::StatusOr<MetadataTable> table = ReadMetadataSidecar(*cmu + "/manifest.tsv");
  ASSERT_TRUE(table.ok()) << table.status();
  EXPECT_GT(table->rows.size(), 300u);
  const MetadataTable::Row* row = table->Find("01_01", *cmu + "/01_01.bvh");
  ASSERT_NE(row, nullptr);
  EXPECT_EQ(row->metadata.performer, "1");
  EXPECT_EQ(row->metadata.category, "jump");
  EXPECT_THAT(row->metadata.description, HasSubstr("forward jumps"));
  EXPECT_EQ(row->metadata.attributes.at("trial"), "1");
  EXPECT_EQ(row->metadata.attributes.count("source_repo"), 1u);
  EXPECT_EQ(row->metadata.attributes.count("frames"), 0u);
  EXPECT_EQ(row->frames, 2751);
  EXPECT_EQ(row->fps, 120);
  for (const MetadataTable::Row& r : table->rows) {
    EXPECT_FALSE(r.file.empty()) << "line " << r.line;
    EXPECT_FALSE(r.metadata.category.empty()) << r.file;
  }
}

}  // namespace
}  // namespace motionsearch
