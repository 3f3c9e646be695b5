// The living index end to end on synthetic takes (docs/repository.md): adds,
// replacements and deletes through IndexWriter, their refusals, merging, the
// one-writer lock, a reader refreshing, a torn newest commit, and the
// equality of a grown index with one built in one go.
#include <sys/mount.h>
#include <unistd.h>

#include <filesystem>
#include <mutex>
#include <set>

#include "common/import/import.h"
#include "common/index/generations.h"
#include "common/index/index_builder.h"
#include "common/index/index_writer.h"
#include "common/index/manifest.h"
#include "common/search/live_index.h"
#include "common/search/query.h"
#include "common/search/searcher.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

class RepositoryTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    absl::StatusOr<std::vector<std::string>> files =
        synth::WriteSyntheticFiles({.out_dir = dir_->File("takes"), .per_class = 3, .seed = 5, .fps = 30});
    ASSERT_TRUE(files.ok()) << files.status();
    files_ = new std::vector<std::string>(*std::move(files));
  }
  static void TearDownTestSuite() {
    delete files_;
    delete dir_;
  }

  // A fresh index of every synthetic take in `shards` shards.
  std::string Build(const std::string& name, int shards = 2) {
    const std::string out = tmp_.File(name);
    IndexBuildOptions options;
    options.num_shards = shards;
    absl::StatusOr<IndexBuildReport> report = BuildIndex(*files_, out, options);
    EXPECT_TRUE(report.ok()) << report.status();
    return out;
  }

  static NewTake TakeOf(const std::string& file, const std::string& id) {
    return {id, fs::path(file).filename().string(), testing::ReadFileForTest(file), "", {}};
  }
  static std::string IdOf(const std::string& file) { return fs::path(file).stem().string(); }

  static std::set<std::string> LiveIds(const std::string& dir) {
    absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::Load(dir);
    EXPECT_TRUE(index.ok()) << index.status();
    std::set<std::string> ids;
    if (!index.ok()) return ids;
    for (const auto& shard : (*index)->shards()) {
      for (const EncodedMotion& m : shard->shard().motions) ids.insert(m.info.id);
    }
    return ids;
  }

  static testing::TempDir* dir_;
  static std::vector<std::string>* files_;
  testing::TempDir tmp_;
};
testing::TempDir* RepositoryTest::dir_ = nullptr;
std::vector<std::string>* RepositoryTest::files_ = nullptr;

// Every take of `a` as a query ranks the same takes with the same scores and
// ranges in `b` (source paths aside: an added take's file lives in the index).
void ExpectSameAnswers(const EmbeddedIndex& a, const EmbeddedIndex& b) {
  ASSERT_EQ(a.num_motions(), b.num_motions());
  ASSERT_EQ(a.library().id(), b.library().id());
  int compared = 0;
  for (const auto& shard : a.shards()) {
    for (const EncodedMotion& m : shard->shard().motions) {
      const EncodedMotion* other = b.FindMotion(m.info.id);
      ASSERT_NE(other, nullptr) << m.info.id;
      EXPECT_EQ(m.lists, other->lists) << m.info.id;
      EXPECT_EQ(m.features, other->features) << m.info.id;
      SearchOptions options;
      options.top_n = 8;
      const EncodedQuery query = *QueryFromEncoded(m, std::nullopt);
      const std::vector<SearchHit> ha = a.Search(query, options), hb = b.Search(query, options);
      ASSERT_EQ(ha.size(), hb.size());
      for (size_t i = 0; i < ha.size(); ++i) {
        EXPECT_EQ(ha[i].motion_id, hb[i].motion_id) << m.info.id << " rank " << i;
        EXPECT_EQ(ha[i].score, hb[i].score) << m.info.id << " rank " << i;
        EXPECT_EQ(ha[i].frames.begin, hb[i].frames.begin);
        EXPECT_EQ(ha[i].frames.end, hb[i].frames.end);
        EXPECT_EQ(ha[i].node_scores, hb[i].node_scores);
        EXPECT_EQ(ha[i].shard, hb[i].shard);
      }
      ++compared;
    }
  }
  EXPECT_GT(compared, 10);
}

TEST_F(RepositoryTest, GrownIndexAnswersAsTheOneBuiltInOneGo) {
  const std::string built = Build("built"), grown = Build("grown");
  absl::StatusOr<std::unique_ptr<IndexWriter>> writer = IndexWriter::Open(grown);
  ASSERT_TRUE(writer.ok()) << writer.status();
  // Half the takes out, then back in three batches: four segments per shard at most.
  std::vector<std::string> half;
  for (size_t i = 0; i < files_->size(); i += 2) half.push_back(IdOf((*files_)[i]));
  ASSERT_TRUE((*writer)->Remove(half).ok());
  EXPECT_EQ(LiveIds(grown).size(), files_->size() - half.size());
  for (size_t batch = 0; batch < 3; ++batch) {
    std::vector<NewTake> takes;
    for (size_t i = batch * 2; i < files_->size(); i += 6) takes.push_back(TakeOf((*files_)[i], IdOf((*files_)[i])));
    absl::StatusOr<CommitResult> added = (*writer)->Add(takes);
    ASSERT_TRUE(added.ok()) << added.status();
    for (const TakeAdded& t : added->added) EXPECT_FALSE(t.replaced) << t.id;
  }
  EXPECT_EQ((*writer)->current().number, 5);
  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> a = EmbeddedIndex::Load(built), b = EmbeddedIndex::Load(grown);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ((*b)->generation(), 5);
  ExpectSameAnswers(**a, **b);
}

TEST_F(RepositoryTest, ReplacingKeepsOneTakeAndRemovingTakesItAway) {
  const std::string index = Build("replace");
  absl::StatusOr<std::unique_ptr<IndexWriter>> writer = IndexWriter::Open(index);
  ASSERT_TRUE(writer.ok()) << writer.status();
  const std::string id = IdOf((*files_)[0]);
  // The take of another file under the first one's id.
  absl::StatusOr<CommitResult> replaced = (*writer)->Add({TakeOf((*files_)[5], id)});
  ASSERT_TRUE(replaced.ok()) << replaced.status();
  ASSERT_EQ(replaced->added.size(), 1u);
  EXPECT_TRUE(replaced->added[0].replaced);
  EXPECT_GT(replaced->added[0].fit.segments, 0);
  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> loaded = EmbeddedIndex::Load(index);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ((*loaded)->num_motions(), static_cast<int>(files_->size()));
  const EncodedMotion* now = (*loaded)->FindMotion(id);
  ASSERT_NE(now, nullptr);
  EXPECT_THAT(now->info.source_path, HasSubstr("/sources/"));
  EXPECT_EQ(testing::ReadFileForTest(now->info.source_path), testing::ReadFileForTest((*files_)[5]));

  absl::StatusOr<CommitResult> removed = (*writer)->Remove({id});
  ASSERT_TRUE(removed.ok()) << removed.status();
  EXPECT_EQ(removed->removed, std::vector<std::string>{id});
  EXPECT_FALSE(LiveIds(index).count(id));
  EXPECT_EQ(LiveIds(index).size(), files_->size() - 1);
  // The removed take's copy goes once no kept generation needs it: here the
  // last three generations are kept, so three more commits let it go.
  const std::string source = now->info.source_path;
  for (int i = 1; i <= 3; ++i) ASSERT_TRUE((*writer)->Add({TakeOf((*files_)[i], absl::StrCat("extra", i))}).ok());
  WriterOptions keep_none;
  keep_none.keep_seconds = 0;
  writer->reset();
  absl::StatusOr<std::unique_ptr<IndexWriter>> reopened = IndexWriter::Open(index, keep_none);
  ASSERT_TRUE(reopened.ok()) << reopened.status();
  EXPECT_FALSE(fs::exists(source)) << source;
}

TEST_F(RepositoryTest, ABatchWithABadTakeIsRefusedWhole) {
  const std::string index = Build("atomic");
  absl::StatusOr<std::unique_ptr<IndexWriter>> writer = IndexWriter::Open(index);
  ASSERT_TRUE(writer.ok()) << writer.status();
  const Generation before = (*writer)->current();
  NewTake broken{"broken", "broken.bvh", "HIERARCHY\nROOT Hips\n{\n", ""};
  absl::StatusOr<CommitResult> result = (*writer)->Add({TakeOf((*files_)[0], "good_one"), broken});
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(result.status().message(), HasSubstr("nothing of it added"));
  EXPECT_THAT(result.status().message(), HasSubstr("broken.bvh"));
  EXPECT_EQ((*writer)->current(), before);
  EXPECT_FALSE(LiveIds(index).count("good_one"));
}

TEST_F(RepositoryTest, IdsThatCouldNameAPathAreRefused) {
  for (const std::string id : std::vector<std::string>{"", "../escape", "/absolute", "a//b", "a/./b", "back\\slash", "new\nline",
                               "sp ace", std::string(201, 'x')}) {
    EXPECT_EQ(ValidateTakeId(id).code(), absl::StatusCode::kInvalidArgument) << id;
  }
  for (const std::string id : std::vector<std::string>{"01_01", "asfamc_samples/16_15", "walk-3.take_2", std::string(200, 'x')}) {
    EXPECT_TRUE(ValidateTakeId(id).ok()) << id;
  }
  const std::string index = Build("ids", 1);
  absl::StatusOr<std::unique_ptr<IndexWriter>> writer = IndexWriter::Open(index);
  ASSERT_TRUE(writer.ok()) << writer.status();
  absl::StatusOr<CommitResult> twice = (*writer)->Add({TakeOf((*files_)[0], "same"), TakeOf((*files_)[1], "same")});
  EXPECT_EQ(twice.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(twice.status().message(), HasSubstr("given twice"));
  absl::StatusOr<CommitResult> unknown = (*writer)->Remove({IdOf((*files_)[0]), "no_such_take"});
  EXPECT_EQ(unknown.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(unknown.status().message(), HasSubstr("no_such_take"));
  EXPECT_TRUE(LiveIds(index).count(IdOf((*files_)[0])));  // nothing was removed
}

TEST_F(RepositoryTest, OneWriterAtATime) {
  const std::string index = Build("lock", 1);
  absl::StatusOr<std::unique_ptr<IndexWriter>> first = IndexWriter::Open(index);
  ASSERT_TRUE(first.ok()) << first.status();
  absl::StatusOr<std::unique_ptr<IndexWriter>> second = IndexWriter::Open(index);
  EXPECT_EQ(second.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(second.status().message(), HasSubstr("held by another writer"));
  // A build into the folder is a writer too.
  IndexBuildOptions options;
  EXPECT_EQ(BuildIndex(*files_, index, options).status().code(), absl::StatusCode::kFailedPrecondition);
  first->reset();
  EXPECT_TRUE(IndexWriter::Open(index).ok());
}

TEST_F(RepositoryTest, SmallSegmentsAreMergedWithoutChangingAnswers) {
  const std::string index = Build("merge", 1), reference = Build("merge-ref", 1);
  WriterOptions options;
  options.max_segments_per_shard = 4;
  absl::StatusOr<std::unique_ptr<IndexWriter>> writer = IndexWriter::Open(index, options);
  ASSERT_TRUE(writer.ok()) << writer.status();
  // Each take out and back in on its own: one segment per add.
  for (size_t i = 0; i < 6; ++i) {
    ASSERT_TRUE((*writer)->Remove({IdOf((*files_)[i])}).ok());
    ASSERT_TRUE((*writer)->Add({TakeOf((*files_)[i], IdOf((*files_)[i]))}).ok());
  }
  EXPECT_EQ((*writer)->current().shards[0].size(), 7u);
  absl::StatusOr<int> merges = (*writer)->MergeIfNeeded();
  ASSERT_TRUE(merges.ok()) << merges.status();
  EXPECT_EQ(*merges, 1);
  EXPECT_LE((*writer)->current().shards[0].size(), 4u);
  const Generation merged = (*writer)->current();
  for (const SegmentRef& s : merged.shards[0]) {
    if (s.file != SegmentFileName(1, 0)) EXPECT_TRUE(s.deleted.empty()) << s.file;  // a merge drops tombstones
  }
  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> a = EmbeddedIndex::Load(reference), b = EmbeddedIndex::Load(index);
  ASSERT_TRUE(a.ok() && b.ok());
  ExpectSameAnswers(**a, **b);
}

TEST_F(RepositoryTest, AReaderRefreshesToNewGenerationsAndKeepsItsSnapshot) {
  const std::string index = Build("refresh");
  absl::StatusOr<std::unique_ptr<LiveIndex>> live = LiveIndex::Open(index);
  ASSERT_TRUE(live.ok()) << live.status();
  const std::shared_ptr<const EmbeddedIndex> before = (*live)->current();
  EXPECT_EQ(before->generation(), 1);
  EXPECT_EQ(*(*live)->Refresh(), false);  // nothing newer
  absl::StatusOr<std::unique_ptr<IndexWriter>> writer = IndexWriter::Open(index);
  ASSERT_TRUE(writer.ok()) << writer.status();
  ASSERT_TRUE((*writer)->Add({TakeOf((*files_)[0], "fresh")}).ok());
  absl::StatusOr<bool> refreshed = (*live)->Refresh();
  ASSERT_TRUE(refreshed.ok()) << refreshed.status();
  EXPECT_TRUE(*refreshed);
  EXPECT_EQ((*live)->current()->generation(), 2);
  EXPECT_NE((*live)->current()->FindMotion("fresh"), nullptr);
  EXPECT_EQ(before->FindMotion("fresh"), nullptr);  // the old snapshot is unchanged
  EXPECT_EQ((*live)->ForLibrary(before->library().id()), (*live)->current());
}

TEST_F(RepositoryTest, ATornNewestCommitFallsBackToTheOneBefore) {
  const std::string index = Build("torn", 2);
  {
    absl::StatusOr<std::unique_ptr<IndexWriter>> writer = IndexWriter::Open(index);
    ASSERT_TRUE(writer.ok()) << writer.status();
    ASSERT_TRUE((*writer)->Add({TakeOf((*files_)[0], "kept")}).ok());
    ASSERT_TRUE((*writer)->Add({TakeOf((*files_)[1], "torn_away")}).ok());
  }
  const std::string newest = index + "/" + GenerationFileName(3);
  fs::resize_file(newest, fs::file_size(newest) / 2);
  std::set<std::string> ids = LiveIds(index);
  EXPECT_TRUE(ids.count("kept"));
  EXPECT_FALSE(ids.count("torn_away"));
  absl::StatusOr<LoadedGeneration> loaded = LoadNewestGeneration(index, {});
  ASSERT_TRUE(loaded.ok());
  ASSERT_EQ(loaded->passed_over.size(), 1u);
  EXPECT_THAT(loaded->passed_over[0], HasSubstr("generation 3"));
  // The writer goes on past the torn number, so no reader takes it for news.
  absl::StatusOr<std::unique_ptr<IndexWriter>> writer = IndexWriter::Open(index);
  ASSERT_TRUE(writer.ok()) << writer.status();
  absl::StatusOr<CommitResult> next = (*writer)->Add({TakeOf((*files_)[1], "after")});
  ASSERT_TRUE(next.ok()) << next.status();
  EXPECT_EQ(next->generation, 4);
  EXPECT_TRUE(LiveIds(index).count("after"));

  // A torn segment of the newest generation: the same fallback.
  const Generation g = (*writer)->current();
  const std::string segment = index + "/" + g.shards[ShardOf("after", 2)].back().file;
  fs::resize_file(segment, fs::file_size(segment) - 1);
  ids = LiveIds(index);
  EXPECT_FALSE(ids.count("after"));
  EXPECT_TRUE(ids.count("kept"));
}

TEST_F(RepositoryTest, AFullDiskIsAClearErrorAndTheIndexStillLoads) {
  if (::geteuid() != 0) GTEST_SKIP() << "mounting a small tmpfs needs root; skipping";
  const std::string mount_point = tmp_.File("small");
  fs::create_directories(mount_point);
  if (::mount("tmpfs", mount_point.c_str(), "tmpfs", 0, "size=2m") != 0) {
    GTEST_SKIP() << "cannot mount a tmpfs here (" << std::strerror(errno) << "); skipping";
  }
  struct Unmount {
    std::string path;
    ~Unmount() { ::umount2(path.c_str(), MNT_DETACH); }
  } unmount{mount_point};
  const std::string index = mount_point + "/index";
  IndexBuildOptions options;
  ASSERT_TRUE(BuildIndex(*files_, index, options).ok());
  const std::set<std::string> before = LiveIds(index);
  absl::StatusOr<std::unique_ptr<IndexWriter>> writer = IndexWriter::Open(index);
  ASSERT_TRUE(writer.ok()) << writer.status();
  // Adds until the 2 MB are gone: each stores its file and a segment.
  absl::Status failure;
  for (int i = 0; i < 400 && failure.ok(); ++i) {
    failure = (*writer)->Add({TakeOf((*files_)[i % files_->size()], absl::StrCat("fill", i))}).status();
  }
  ASSERT_FALSE(failure.ok()) << "2 MB did not fill up";
  EXPECT_EQ(failure.code(), absl::StatusCode::kResourceExhausted) << failure;
  EXPECT_THAT(failure.message(), HasSubstr("No space left on device"));
  const std::set<std::string> after = LiveIds(index);
  for (const std::string& id : before) EXPECT_TRUE(after.count(id)) << id;
}

// The live takes' files, in the order BuildIndex gives ids (the paths
// sorted): what a reindex of the index must equal when built in one go.
std::vector<std::string> FilesOf(const std::vector<std::string>& files, const std::set<std::string>& ids) {
  std::vector<std::string> out;
  for (const std::string& f : files) {
    if (ids.count(fs::path(f).stem().string())) out.push_back(f);
  }
  return out;
}

TEST_F(RepositoryTest, AReindexAnswersAsTheIndexBuiltInOneGoFromTheLiveTakes) {
  // Built from every other take; the rest added later (encoded against a
  // library that never saw them), two taken away again.
  std::vector<std::string> first, later;
  for (size_t i = 0; i < files_->size(); ++i) (i % 2 == 0 ? first : later).push_back((*files_)[i]);
  const std::string index = tmp_.File("drifted");
  IndexBuildOptions options;
  options.num_shards = 2;
  ASSERT_TRUE(BuildIndex(first, index, options).ok());
  absl::StatusOr<std::unique_ptr<IndexWriter>> writer = IndexWriter::Open(index);
  ASSERT_TRUE(writer.ok()) << writer.status();
  std::vector<NewTake> takes;
  for (const std::string& f : later) takes.push_back(TakeOf(f, IdOf(f)));
  ASSERT_TRUE((*writer)->Add(std::move(takes)).ok());
  ASSERT_TRUE((*writer)->Remove({IdOf(first[0]), IdOf(later[0])}).ok());
  const Generation before = (*writer)->current();
  EXPECT_EQ(before.drift.takes, static_cast<int64_t>(later.size()));
  EXPECT_EQ(before.library_fit.takes, static_cast<int64_t>(first.size()));
  const std::set<std::string> live = LiveIds(index);

  absl::StatusOr<ReindexResult> reindex = (*writer)->Reindex();
  ASSERT_TRUE(reindex.ok()) << reindex.status();
  EXPECT_EQ(reindex->generation, before.number + 1);
  EXPECT_EQ(reindex->old_library_id, before.library_id);
  EXPECT_NE(reindex->library_id, before.library_id);
  EXPECT_EQ(reindex->takes, static_cast<int64_t>(live.size()));
  EXPECT_EQ(reindex->caught_up, 0);
  EXPECT_EQ(reindex->fit.takes, reindex->takes);
  EXPECT_EQ((*writer)->library()->id(), reindex->library_id);
  const Generation after = (*writer)->current();
  EXPECT_EQ(after.library_fit.takes, reindex->takes);
  EXPECT_EQ(after.drift.takes, 0);
  for (const std::vector<SegmentRef>& shard : after.shards) EXPECT_LE(shard.size(), 1u);
  EXPECT_EQ(LiveIds(index), live);

  const std::string built = tmp_.File("built");
  ASSERT_TRUE(BuildIndex(FilesOf(*files_, live), built, options).ok());
  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> a = EmbeddedIndex::Load(built), b = EmbeddedIndex::Load(index);
  ASSERT_TRUE(a.ok() && b.ok());
  ExpectSameAnswers(**a, **b);

  // Adds after it are encoded against the new library and count as drift again.
  absl::StatusOr<CommitResult> added = (*writer)->Add({TakeOf(first[0], IdOf(first[0]))});
  ASSERT_TRUE(added.ok()) << added.status();
  EXPECT_EQ((*writer)->current().drift.takes, 1);
  EXPECT_EQ((*writer)->current().library_id, reindex->library_id);
}

TEST_F(RepositoryTest, AReindexPastTheSampleBudgetFitsTheSampleABuildFits) {
  // A budget of about a third of the takes' canonical frames: the library is
  // fitted on some of them, the others streamed past it (docs/scale.md).
  IndexBuildOptions options;
  int64_t canonical = 0;
  {
    const std::string probe = tmp_.File("probe");
    absl::StatusOr<IndexBuildReport> all = BuildIndex(*files_, probe, {});
    ASSERT_TRUE(all.ok()) << all.status();
    canonical = all->canonical_frames;
  }
  options.params.library_sample_frames = canonical / 3;
  std::vector<std::string> first, later;
  for (size_t i = 0; i < files_->size(); ++i) (i % 2 == 0 ? first : later).push_back((*files_)[i]);
  const std::string index = tmp_.File("sampled");
  ASSERT_TRUE(BuildIndex(first, index, options).ok());
  absl::StatusOr<std::unique_ptr<IndexWriter>> writer = IndexWriter::Open(index);
  ASSERT_TRUE(writer.ok()) << writer.status();
  std::vector<NewTake> takes;
  for (const std::string& f : later) takes.push_back(TakeOf(f, IdOf(f)));
  ASSERT_TRUE((*writer)->Add(std::move(takes)).ok());
  absl::StatusOr<ReindexResult> reindex = (*writer)->Reindex();
  ASSERT_TRUE(reindex.ok()) << reindex.status();
  EXPECT_EQ(reindex->takes, static_cast<int64_t>(files_->size()));
  EXPECT_EQ(reindex->fit.takes, reindex->takes);  // the sample's and the streamed ones
  EXPECT_EQ((*writer)->current().library_fit.takes, reindex->takes);

  const std::string built = tmp_.File("sampled_built");
  absl::StatusOr<IndexBuildReport> report = BuildIndex(*files_, built, options);
  ASSERT_TRUE(report.ok()) << report.status();
  ASSERT_GT(report->sample_takes, 0);
  ASSERT_LT(report->sample_takes, static_cast<int>(files_->size()));  // the budget samples: not every take
  EXPECT_EQ(reindex->library_id, report->library_id);
  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> a = EmbeddedIndex::Load(built), b = EmbeddedIndex::Load(index);
  ASSERT_TRUE(a.ok() && b.ok());
  ExpectSameAnswers(**a, **b);
}

TEST_F(RepositoryTest, AReindexCatchesUpTheAddsAndRemovesMadeWhileItBuilds) {
  const std::string index = Build("catch_up");
  absl::StatusOr<std::unique_ptr<IndexWriter>> writer = IndexWriter::Open(index);
  ASSERT_TRUE(writer.ok()) << writer.status();
  const std::string gone = IdOf((*files_)[1]), replaced = IdOf((*files_)[2]);
  // The progress callback runs while the library is built, outside the
  // commit lock (maybe on several threads: the first call does it).
  std::once_flag once;
  absl::Status during;
  absl::StatusOr<ReindexResult> reindex = (*writer)->Reindex([&](absl::string_view, int64_t, int64_t) {
    std::call_once(once, [&] {
      during = (*writer)->Add({TakeOf((*files_)[0], "added_meanwhile"), TakeOf((*files_)[3], replaced)}).status();
      if (during.ok()) during = (*writer)->Remove({gone}).status();
    });
  });
  ASSERT_TRUE(during.ok()) << during;
  ASSERT_TRUE(reindex.ok()) << reindex.status();
  EXPECT_EQ(reindex->caught_up, 2);  // the added take and the replaced one
  EXPECT_EQ(reindex->takes, static_cast<int64_t>(files_->size()));
  EXPECT_EQ(reindex->fit.takes, reindex->takes);  // the live ones: not the removed take, nor the replaced one twice
  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index_now = EmbeddedIndex::Load(index);
  ASSERT_TRUE(index_now.ok()) << index_now.status();
  EXPECT_EQ((*index_now)->library().id(), reindex->library_id);
  EXPECT_EQ((*index_now)->FindMotion(gone), nullptr);
  const EncodedMotion* fresh = (*index_now)->FindMotion("added_meanwhile");
  ASSERT_NE(fresh, nullptr);
  // The replacement's frames, not the original's, and searchable: it finds itself first.
  const EncodedMotion* replacement = (*index_now)->FindMotion(replaced);
  ASSERT_NE(replacement, nullptr);
  absl::StatusOr<Motion> source = LoadMotion((*files_)[3]);
  ASSERT_TRUE(source.ok());
  EXPECT_EQ(replacement->info.num_frames, source->num_frames);
  SearchOptions search;
  search.top_n = 1;
  const std::vector<SearchHit> hits = (*index_now)->Search(*QueryFromEncoded(*fresh, std::nullopt), search);
  ASSERT_EQ(hits.size(), 1u);
  EXPECT_TRUE(hits[0].motion_id == "added_meanwhile" || hits[0].motion_id == IdOf((*files_)[0]));
  EXPECT_EQ((*writer)->current().drift.takes, 2);
}

TEST_F(RepositoryTest, AReindexWithoutASourceFileNamesItAndChangesNothing) {
  // An index of copies, one of which then goes away.
  const std::string copies = tmp_.File("copies");
  fs::create_directories(copies);
  std::vector<std::string> files;
  for (size_t i = 0; i < 4; ++i) {
    files.push_back(copies + "/" + fs::path((*files_)[i]).filename().string());
    fs::copy_file((*files_)[i], files.back());
  }
  const std::string index = tmp_.File("missing_source");
  ASSERT_TRUE(BuildIndex(files, index, {}).ok());
  fs::remove(files[2]);
  absl::StatusOr<std::unique_ptr<IndexWriter>> writer = IndexWriter::Open(index);
  ASSERT_TRUE(writer.ok()) << writer.status();
  const Generation before = (*writer)->current();
  absl::StatusOr<ReindexResult> reindex = (*writer)->Reindex();
  ASSERT_FALSE(reindex.ok());
  EXPECT_EQ(reindex.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(reindex.status().message(), HasSubstr("1 could not be read, so nothing changed"));
  EXPECT_THAT(reindex.status().message(), HasSubstr(files[2]));
  EXPECT_EQ((*writer)->current(), before);
  absl::StatusOr<std::vector<int64_t>> numbers = ListGenerations(index);
  ASSERT_TRUE(numbers.ok());
  EXPECT_EQ(numbers->front(), before.number);
}

TEST_F(RepositoryTest, AReaderKeepsTheOldLibrarysSnapshotAfterTheSwitch) {
  const std::string index = Build("switch");
  absl::StatusOr<std::unique_ptr<LiveIndex>> live = LiveIndex::Open(index);
  ASSERT_TRUE(live.ok()) << live.status();
  const std::string old_library = (*live)->current()->library().id();
  absl::StatusOr<std::unique_ptr<IndexWriter>> writer = IndexWriter::Open(index);
  ASSERT_TRUE(writer.ok()) << writer.status();
  ASSERT_TRUE((*writer)->Add({TakeOf((*files_)[0], "before_switch")}).ok());
  ASSERT_TRUE(*(*live)->Refresh());
  absl::StatusOr<ReindexResult> reindex = (*writer)->Reindex();
  ASSERT_TRUE(reindex.ok()) << reindex.status();
  ASSERT_TRUE(*(*live)->Refresh());
  EXPECT_EQ((*live)->current()->library().id(), reindex->library_id);
  const std::shared_ptr<const EmbeddedIndex> old = (*live)->ForLibrary(old_library);
  ASSERT_NE(old, nullptr);
  EXPECT_EQ(old->library().id(), old_library);
  EXPECT_NE(old->FindMotion("before_switch"), nullptr);
  // The old library's file stays while a kept generation names it.
  EXPECT_TRUE(fs::exists(fs::path(index) / kLibraryFileName));
  EXPECT_TRUE(fs::exists(fs::path(index) / (*writer)->current().library_file));
}

TEST_F(RepositoryTest, ARelativeIndexFolderKeepsTheSourcesOfItsTakes) {
  const std::string index = Build("relative");
  const fs::path cwd = fs::current_path();
  fs::current_path(tmp_.path());
  struct Restore {
    fs::path to;
    ~Restore() { fs::current_path(to); }
  } restore{cwd};
  absl::StatusOr<std::unique_ptr<IndexWriter>> writer = IndexWriter::Open("relative");
  ASSERT_TRUE(writer.ok()) << writer.status();
  ASSERT_TRUE((*writer)->Add({TakeOf((*files_)[0], "one")}).ok());
  ASSERT_TRUE((*writer)->Add({TakeOf((*files_)[1], "two")}).ok());
  // Each commit deletes the sources no live take names: both are named.
  int sources = 0;
  for (const fs::directory_entry& e : fs::directory_iterator(fs::path(index) / kSourcesFolder)) {
    sources += e.is_directory() ? 1 : 0;
  }
  EXPECT_EQ(sources, 2);
  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> loaded = EmbeddedIndex::Load(index);
  ASSERT_TRUE(loaded.ok());
  for (const std::string id : {"one", "two"}) {
    const EncodedMotion* m = (*loaded)->FindMotion(id);
    ASSERT_NE(m, nullptr);
    EXPECT_TRUE(fs::path(m->info.source_path).is_absolute()) << m->info.source_path;
    EXPECT_TRUE(fs::exists(m->info.source_path)) << m->info.source_path;
  }
}

}  // namespace
}  // namespace motionsearch
