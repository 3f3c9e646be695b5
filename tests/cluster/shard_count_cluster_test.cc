// The cluster's refined answer does not depend on the shard count
// (docs/refinement.md, "Across shards"): the same synthetic takes indexed
// into 1 and into 4 shards (one library), each served by real shard and
// coordinator processes on loopback, answer as the 1-shard embedded engine
// does, bit for bit, pattern scores included.
#include <bit>
#include <chrono>
#include <memory>

#include <grpcpp/client_context.h>

#include "absl/strings/str_cat.h"
#include "common/import/import.h"
#include "common/index/frame_features.h"
#include "common/index/index_builder.h"
#include "common/search/filter.h"
#include "common/search/match_defaults.h"
#include "common/search/searcher.h"
#include "gtest/gtest.h"
#include "motionsearch/v1/motionsearch.grpc.pb.h"
#include "proto/wire.h"
#include "rpc/serve.h"
#include "tests/support/test_support.h"
#include "tools/cluster/local_cluster.h"
#include "tools/synth/synthetic_takes.h"

namespace motionsearch {
namespace {

bool SameBits(float a, float b) { return std::bit_cast<uint32_t>(a) == std::bit_cast<uint32_t>(b); }

// Everything but `shard`, which names where the take is.
void ExpectSameHits(const google::protobuf::RepeatedPtrField<v1::SearchHit>& got, const std::vector<SearchHit>& want) {
  ASSERT_EQ(got.size(), static_cast<int>(want.size()));
  for (size_t i = 0; i < want.size(); ++i) {
    const v1::SearchHit& g = got[static_cast<int>(i)];
    const SearchHit& w = want[i];
    SCOPED_TRACE(absl::StrCat("rank ", i + 1, ": ", w.motion_id));
    ASSERT_EQ(g.motion_id(), w.motion_id);
    EXPECT_EQ(g.source_path(), w.source_path);
    EXPECT_TRUE(SameBits(g.score(), w.score)) << g.score() << " vs " << w.score;
    EXPECT_EQ(g.frames().begin(), w.frames.begin);
    EXPECT_EQ(g.frames().end(), w.frames.end);
    EXPECT_EQ(g.query_frames().begin(), w.query_frames.begin);
    EXPECT_EQ(g.query_frames().end(), w.query_frames.end);
    EXPECT_EQ(g.mirrored(), w.mirrored);
    ASSERT_EQ(g.node_scores_size(), kNumBodyNodes);
    for (int n = 0; n < kNumBodyNodes; ++n) EXPECT_TRUE(SameBits(g.node_scores(n), w.node_scores[n])) << n;
    ASSERT_EQ(g.has_frame_similarity(), w.frame_similarity.has_value());
    if (w.frame_similarity) EXPECT_TRUE(SameBits(g.frame_similarity(), *w.frame_similarity));
    ASSERT_EQ(g.has_pattern_score(), w.pattern_score.has_value());
    if (w.pattern_score) EXPECT_TRUE(SameBits(g.pattern_score(), *w.pattern_score));
  }
}

v1::MotionSource StoredSource(const std::string& id, std::optional<FrameRange> range) {
  v1::MotionSource s;
  s.set_motion_id(id);
  wire::FramesToWire(range, &s);
  return s;
}

v1::MotionSource FileSource(const std::string& path, std::optional<FrameRange> range) {
  v1::MotionSource s;
  s.mutable_file()->set_name(path);
  s.mutable_file()->set_content(testing::ReadFileForTest(path));
  wire::FramesToWire(range, &s);
  return s;
}

class ShardCountClusterTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir();
    absl::StatusOr<std::vector<std::string>> files =
        synth::WriteSyntheticFiles({.out_dir = dir_->File("takes"), .per_class = 5, .seed = 29, .fps = 60});
    ASSERT_TRUE(files.ok()) << files.status();
    for (const int n : {1, 4}) {
      IndexBuildOptions options;
      options.num_shards = n;
      absl::StatusOr<IndexBuildReport> report = BuildIndex(*files, IndexDir(n), options);
      ASSERT_TRUE(report.ok()) << report.status();
    }
    absl::StatusOr<std::unique_ptr<EmbeddedIndex>> one = EmbeddedIndex::Load(IndexDir(1));
    ASSERT_TRUE(one.ok()) << one.status();
    one_ = one->release();
  }
  static void TearDownTestSuite() {
    delete one_;
    delete dir_;
  }
  static std::string IndexDir(int shards) { return dir_->File(absl::StrCat("index-", shards)); }
  static std::string Take(const std::string& id) { return dir_->File("takes/" + id + ".bvh"); }

  static EncodedQuery Stored(const std::string& id, FrameRange range) {
    absl::StatusOr<EncodedQuery> q = QueryFromEncoded(*one_->FindMotion(id), range);
    EXPECT_TRUE(q.ok()) << q.status();
    return q.ok() ? *q : EncodedQuery{};
  }
  static EncodedQuery Uploaded(const std::string& id, FrameRange range, bool mirrored = false) {
    absl::StatusOr<Motion> motion = LoadMotion(Take(id));
    EXPECT_TRUE(motion.ok()) << motion.status();
    if (!motion.ok()) return {};
    absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, {});
    EXPECT_TRUE(rig.ok()) << rig.status();
    absl::StatusOr<EncodedQuery> q = mirrored ? MirroredQueryFromMotion(*motion, *rig, one_->library(), range)
                                              : QueryFromMotion(*motion, *rig, one_->library(), range);
    EXPECT_TRUE(q.ok()) << q.status();
    return q.ok() ? *q : EncodedQuery{};
  }

  struct Case {
    std::string name;
    v1::SearchRequest request;
    EncodedQuery query;
    SearchOptions options;
  };
  static Case NewCase(const std::string& name, int top_n) {
    Case c;
    c.name = name;
    c.request.set_top_n(top_n);
    c.options.match = BuiltInMatchDefaults();
    c.options.top_n = top_n;
    return c;
  }
  static std::vector<Case> Cases() {
    std::vector<Case> cases;
    {
      Case c = NewCase("range by id, its own frames left out", 7);
      *c.request.mutable_query() = StoredSource("run_03", FrameRange{60, 180});
      c.query = Stored("run_03", {60, 180});
      c.options.exclude_regions = {OwnRegion("run_03", FrameRange{60, 180})};
      cases.push_back(c);
    }
    {
      Case c = NewCase("upload of a range, mirror on", 13);
      *c.request.mutable_query() = FileSource(Take("punch_02"), FrameRange{30, 150});
      c.request.set_mirror(true);
      c.query = Uploaded("punch_02", {30, 150});
      c.options.match.mirror = true;
      c.options.mirrored_query = std::make_shared<const EncodedQuery>(Uploaded("punch_02", {30, 150}, true));
      cases.push_back(c);
    }
    {
      Case c = NewCase("upload with a filter and an excluded take", 3);
      *c.request.mutable_query() = FileSource(Take("kick_04"), FrameRange{0, 120});
      c.request.add_where("frames>400");
      c.request.add_exclude_ids("kick_04");
      c.query = Uploaded("kick_04", {0, 120});
      c.options.filter = *ParseFilter({"frames>400"});
      c.options.exclude_ids = {"kick_04"};
      cases.push_back(c);
    }
    {
      Case c = NewCase("hybrid of two ranges of one length", 20);
      v1::QueryPart* upper = c.request.add_parts();
      upper->set_node("upper_body");
      *upper->mutable_source() = StoredSource("wave_01", FrameRange{0, 120});
      v1::QueryPart* lower = c.request.add_parts();
      lower->set_node("lower_body");
      *lower->mutable_source() = FileSource(Take("walk_02"), FrameRange{40, 160});
      c.query = HybridQuery({{BodyNode::kUpperBody, Stored("wave_01", {0, 120})},
                             {BodyNode::kLowerBody, Uploaded("walk_02", {40, 160})}},
                            FeatureLayoutOf(one_->library()));
      cases.push_back(c);
    }
    {
      Case c = NewCase("whole take by id, top 1", 1);
      *c.request.mutable_query() = StoredSource("squat_02", std::nullopt);
      absl::StatusOr<EncodedQuery> q = QueryFromEncoded(*one_->FindMotion("squat_02"), std::nullopt);
      EXPECT_TRUE(q.ok()) << q.status();
      if (q.ok()) c.query = *q;
      c.options.exclude_ids = {"squat_02"};
      cases.push_back(c);
    }
    return cases;
  }

  static testing::TempDir* dir_;
  static EmbeddedIndex* one_;
};
testing::TempDir* ShardCountClusterTest::dir_ = nullptr;
EmbeddedIndex* ShardCountClusterTest::one_ = nullptr;

TEST_F(ShardCountClusterTest, OneAndFourShardClustersAnswerAsOneEmbeddedShardBitForBit) {
  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> four = EmbeddedIndex::Load(IndexDir(4));
  ASSERT_TRUE(four.ok()) << four.status();
  ASSERT_EQ((*four)->library().id(), one_->library().id()) << "the two folders must share their library";
  const std::vector<Case> cases = Cases();
  for (const int shards : {1, 4}) {
    SCOPED_TRACE(absl::StrCat(shards, " shards"));
    testing::TempDir work;
    cluster::ClusterLayout layout;
    layout.shard_binary = MS_SHARD_BINARY;
    layout.coordinator_binary = MS_COORDINATOR_BINARY;
    layout.index_dir = IndexDir(shards);
    layout.work_dir = work.File("servers");
    absl::StatusOr<std::unique_ptr<cluster::LocalCluster>> running = cluster::LocalCluster::Start(layout);
    ASSERT_TRUE(running.ok()) << running.status();
    {
      auto stub = v1::MotionSearch::NewStub(rpc::MakeChannel((*running)->coordinator_address()));
      for (const Case& c : cases) {
        SCOPED_TRACE(c.name);
        const std::vector<SearchHit> want = one_->Search(c.query, c.options);
        ASSERT_FALSE(want.empty());
        EXPECT_TRUE(want.front().frame_similarity.has_value()) << "every case is refined";
        grpc::ClientContext context;
        context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
        v1::SearchResponse response;
        const grpc::Status status = stub->Search(&context, c.request, &response);
        ASSERT_TRUE(status.ok()) << status.error_message();
        EXPECT_EQ(response.shards_answered(), shards);
        ExpectSameHits(response.hits(), want);
      }
    }  // the client hangs up before the servers stop (their graceful shutdown waits for it)
  }
}

}  // namespace
}  // namespace motionsearch
