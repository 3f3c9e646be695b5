#include "common/index/motion_metadata.h"

#include "common/index/shard_index.h"
#include "common/storage/record_file.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;

EncodedMotion SmallMotion(const std::string& id) {
  EncodedMotion m;
  m.info.id = id;
  m.info.source_path = id + ".bvh";
  m.info.fps = 30;
  m.info.num_frames = 4;
  for (auto& list : m.lists) list = {{0, 0, 4}};
  m.features.fps = 30;
  m.features.dims = 2;
  m.features.codes.assign(4 * 2, 3);
  return m;
}

ShardIndex TwoMotionShard() {
  ShardIndex shard;
  shard.library_id = "lib";
  EncodedMotion a = SmallMotion("a"), b = SmallMotion("b");
  a.info.metadata.description = "forward jumps, turn around";
  a.info.metadata.category = "jump";
  a.info.metadata.performer = "01";
  a.info.metadata.tags = {"playground", "outdoor"};
  a.info.metadata.attributes = {{"trial", "1"}, {"source_repo", "cmu@2bed"}, {"z.last", ""}};
  shard.motions = {a, b};  // b has no metadata
  return shard;
}

TEST(ShardMetadataTest, RoundTripsThroughTheShardFile) {
  const ShardIndex shard = TwoMotionShard();
  absl::StatusOr<ShardIndex> back = ParseShard(SerializeShard(shard), "s.mss", "lib");
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->motions.size(), 2u);
  EXPECT_EQ(back->motions[0], shard.motions[0]);
  EXPECT_EQ(back->motions[1], shard.motions[1]);
  EXPECT_TRUE(back->motions[1].info.metadata.empty());
  EXPECT_EQ(back->motions[0].info.duration_seconds(), 4.0 / 30);
  // The same shard, the same bytes.
  EXPECT_EQ(SerializeShard(*back), SerializeShard(shard));
}

// The motions section of a one-motion version-3 shard (not deflated) with its
// metadata bytes cut out and the file marked version 2: what a version-2
// writer wrote.
std::string AsVersionTwo(const ShardIndex& shard) {
  absl::StatusOr<RecordFile> record = ParseRecordFile(SerializeShardAsVersion(shard, 3), "s.mss", "shard");
  EXPECT_TRUE(record.ok());
  const EncodedMotion& m = shard.motions.at(0);
  EXPECT_TRUE(m.info.metadata.empty());
  // id, source path (1-byte lengths), fps (8), frame count (4), then the
  // empty metadata: three empty strings and two zero counts.
  const size_t at = 1 + m.info.id.size() + 1 + m.info.source_path.size() + 8 + 4;
  for (RecordSection& s : record->sections) {
    if (s.name != "motions") continue;
    EXPECT_EQ(s.bytes.substr(at, 5), std::string(5, '\0'));
    s.bytes.erase(at, 5);
  }
  record->version = 2;
  return SerializeRecordFile(*record);
}

TEST(ShardMetadataTest, AVersionTwoShardStillLoadsWithEmptyMetadata) {
  ShardIndex shard;
  shard.library_id = "lib";
  shard.motions = {SmallMotion("walk_01")};
  absl::StatusOr<ShardIndex> back = ParseShard(AsVersionTwo(shard), "old.mss", "lib");
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->motions.size(), 1u);
  EXPECT_EQ(back->motions[0], shard.motions[0]);
  // Read as version 3, those bytes are not a shard.
  absl::StatusOr<RecordFile> record = ParseRecordFile(AsVersionTwo(shard), "old.mss", "shard");
  ASSERT_TRUE(record.ok());
  record->version = 3;
  EXPECT_EQ(ParseShard(SerializeRecordFile(*record), "old.mss", "lib").status().code(), absl::StatusCode::kDataLoss);
}

TEST(ShardMetadataTest, DamagedMetadataIsDataLoss) {
  const ShardIndex shard = TwoMotionShard();
  const auto with_motions = [&](const std::function<void(std::string*)>& damage) {
    // Version 3, whose motions are not deflated; version 4 inflates to the same bytes.
    absl::StatusOr<RecordFile> record = ParseRecordFile(SerializeShardAsVersion(shard, 3), "s.mss", "shard");
    EXPECT_TRUE(record.ok());
    for (RecordSection& s : record->sections) {
      if (s.name == "motions") damage(&s.bytes);
    }
    return ParseShard(SerializeRecordFile(*record), "s.mss", "lib").status();
  };
  const EncodedMotion& a = shard.motions[0];
  const MotionMetadata& md = a.info.metadata;
  const size_t metadata_at = 1 + a.info.id.size() + 1 + a.info.source_path.size() + 12;
  const size_t tags_at = metadata_at + 3 + md.description.size() + md.category.size() + md.performer.size();
  absl::Status st = with_motions([&](std::string* b) { (*b)[tags_at] = 65; });
  EXPECT_EQ(st.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(st.message(), HasSubstr("65 tags, above the limit of 64"));
  size_t attributes_at = tags_at + 1;
  for (const std::string& t : md.tags) attributes_at += 1 + t.size();
  st = with_motions([&](std::string* b) { (*b)[attributes_at] = 0x81, b->insert(attributes_at + 1, 1, '\x02'); });
  EXPECT_THAT(st.message(), HasSubstr("257 attributes, above the limit of 256"));
  // Keys are written sorted: "source_repo" < "trial" < "z.last". Swap the first two keys' first letters.
  st = with_motions([&](std::string* b) { (*b)[attributes_at + 2] = 'u'; });
  EXPECT_THAT(st.message(), HasSubstr("out of order or repeated"));
  st = with_motions([&](std::string* b) { (*b)[attributes_at + 2] = ' '; });
  EXPECT_THAT(st.message(), HasSubstr("expected 1 to 64 characters"));
}

// ---- sidecars

absl::StatusOr<MetadataTable> Parse(const std::string& text) { return ParseMetadataSidecar(text, "meta.tsv"); }

TEST(SidecarTest, TsvColumnsMapToFields) {
  absl::StatusOr<MetadataTable> t = Parse(
      "file\tsubject\ttrial\tdescription\tcategory\tframes\tfps\tsource_repo\ttags\n"
      "01_01.bvh\t1\t1\tplayground - forward jumps\tjump\t2751\t120\tcmu@2bed\tplayground, outdoor\n"
      "\n"
      "# a comment\n"
      "01_02.bvh\t1\t2\tclimb\tclimb\t\t\t\t\r\n");
  ASSERT_TRUE(t.ok()) << t.status();
  ASSERT_EQ(t->rows.size(), 2u);
  const MetadataTable::Row& r = t->rows[0];
  EXPECT_EQ(r.file, "01_01.bvh");
  EXPECT_EQ(r.line, 2);
  EXPECT_EQ(r.metadata.performer, "1");
  EXPECT_EQ(r.metadata.description, "playground - forward jumps");
  EXPECT_EQ(r.metadata.category, "jump");
  EXPECT_EQ(r.metadata.tags, (std::vector<std::string>{"playground", "outdoor"}));
  EXPECT_EQ(r.metadata.attributes,
            (std::map<std::string, std::string>{{"trial", "1"}, {"source_repo", "cmu@2bed"}}));
  EXPECT_EQ(r.frames, 2751);
  EXPECT_EQ(r.fps, 120);
  const MetadataTable::Row& r2 = t->rows[1];
  EXPECT_EQ(r2.line, 5);
  EXPECT_FALSE(r2.frames.has_value());
  EXPECT_TRUE(r2.metadata.tags.empty());
  EXPECT_EQ(r2.metadata.attributes, (std::map<std::string, std::string>{{"trial", "2"}}));
  // Found by the source file's name.
  EXPECT_EQ(t->Find("01_01", "/data/cmu/01_01.bvh"), &t->rows[0]);
  EXPECT_EQ(t->Find("x", "/data/01_02.bvh"), &t->rows[1]);
  EXPECT_EQ(t->Find("01_03", "/data/cmu/01_03.bvh"), nullptr);
}

TEST(SidecarTest, IdColumnWinsOverFile) {
  absl::StatusOr<MetadataTable> t = Parse("id\tcategory\nwalk_01\twalk\nrun_01\trun\n");
  ASSERT_TRUE(t.ok()) << t.status();
  const MetadataTable::Row* row = t->Find("run_01", "/elsewhere/whatever.bvh");
  ASSERT_NE(row, nullptr);
  EXPECT_EQ(row->metadata.category, "run");
}

TEST(SidecarTest, TsvErrorsNameFileAndLine) {
  EXPECT_THAT(Parse("").status().message(), HasSubstr("meta.tsv: empty: expected a header row"));
  EXPECT_THAT(Parse("category\tdescription\nkick\tx\n").status().message(),
              HasSubstr("meta.tsv:1: the header has no 'id' or 'file' column"));
  EXPECT_THAT(Parse("file\tcategory\n01.bvh\tkick\textra\n").status().message(),
              HasSubstr("meta.tsv:2: expected 2 tab-separated cells as the header on line 1 has, found 3"));
  EXPECT_THAT(Parse("file\tcategory\n\tkick\n").status().message(),
              HasSubstr("meta.tsv:2: the row names no take: expected an 'id' or 'file' value"));
  EXPECT_THAT(Parse("file\tcategory\na.bvh\tkick\nb.bvh\twalk\na.bvh\trun\n").status().message(),
              HasSubstr("meta.tsv:4: a second row for file a.bvh"));
  EXPECT_THAT(Parse("file\tframes\na.bvh\tmany\n").status().message(),
              HasSubstr("meta.tsv:2: column 'frames': expected a whole number, found 'many'"));
  EXPECT_THAT(Parse("file\tfps\na.bvh\t-3\n").status().message(),
              HasSubstr("meta.tsv:2: column 'fps': expected a positive rate, found '-3'"));
  EXPECT_THAT(Parse("file\tbad key\n").status().message(), HasSubstr("meta.tsv:1: header column 'bad key'"));
  EXPECT_THAT(Parse("file\tx\tx\n").status().message(), HasSubstr("column 'x' appears twice"));
  EXPECT_THAT(Parse("file\tdescription\na.bvh\t" + std::string(5000, 'd') + "\n").status().message(),
              HasSubstr("meta.tsv:2: description is 5000 bytes"));
}

TEST(SidecarTest, JsonArrayAndObjectForms) {
  absl::StatusOr<MetadataTable> t = ParseMetadataSidecar(
      R"([{"file": "01_01.bvh", "subject": 1, "category": "jump", "tags": ["a", "b"], "trial": 1, "ok": true},
          {"id": "walk_01", "performer": "p", "tags": "x, y", "note": null}])",
      "meta.json");
  ASSERT_TRUE(t.ok()) << t.status();
  ASSERT_EQ(t->rows.size(), 2u);
  EXPECT_EQ(t->rows[0].metadata.performer, "1");
  EXPECT_EQ(t->rows[0].metadata.tags, (std::vector<std::string>{"a", "b"}));
  EXPECT_EQ(t->rows[0].metadata.attributes, (std::map<std::string, std::string>{{"ok", "true"}, {"trial", "1"}}));
  EXPECT_EQ(t->rows[1].id, "walk_01");
  EXPECT_EQ(t->rows[1].metadata.tags, (std::vector<std::string>{"x", "y"}));
  EXPECT_TRUE(t->rows[1].metadata.attributes.empty());

  t = ParseMetadataSidecar(R"({"walk_01": {"category": "walk"}, "run_01": {"category": "run"}})", "meta.json");
  ASSERT_TRUE(t.ok()) << t.status();
  ASSERT_NE(t->Find("run_01", ""), nullptr);
  EXPECT_EQ(t->Find("run_01", "")->metadata.category, "run");
}

TEST(SidecarTest, JsonErrors) {
  const auto error = [](const std::string& text) {
    return std::string(ParseMetadataSidecar(text, "meta.json").status().message());
  };
  EXPECT_THAT(error("[\n{\"id\": \"a\",\n \"category\": }]"), HasSubstr("meta.json:3: not valid JSON"));
  EXPECT_THAT(error("[1]"), HasSubstr("meta.json: entry 1: expected an object, found number"));
  EXPECT_THAT(error(R"([{"id": "a", "category": {"x": 1}}])"),
              HasSubstr("entry 1: 'category': expected a string or a number, found object"));
  EXPECT_THAT(error(R"([{"id": "a", "tags": [1]}])"), HasSubstr("'tags': expected an array of strings"));
  EXPECT_THAT(error(R"([{"id": "a", "tags": ["x,y"]}])"), HasSubstr("tag 'x,y': expected text without commas"));
  EXPECT_THAT(error(R"([{"category": "kick"}])"), HasSubstr("entry 1: the row names no take"));
  EXPECT_THAT(error(R"([{"id": "a"}, {"id": "a"}])"), HasSubstr("entry 2: a second row for id a"));
  EXPECT_THAT(error(R"({"a": {"bad key": 1}})"), HasSubstr("entry 'a': key 'bad key'"));
}

}  // namespace
}  // namespace motionsearch
