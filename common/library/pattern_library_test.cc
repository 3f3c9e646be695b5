#include "common/library/pattern_library.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/body/features.h"
#include "common/storage/record_file.h"
#include "common/library/salience.h"
#include "tests/support/test_support.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;

Pca IdentityPca(int in, int out) {
  Pca p;
  p.mean = Eigen::VectorXf::Zero(in);
  p.components = Eigen::MatrixXf::Identity(in, out);
  p.variances = Eigen::VectorXf::Ones(out);
  p.total_variance = in;
  return p;
}

// Node n has 3 patterns on a line, held by 1, n + 2 and 10 * (n + 1) segments.
std::array<NodeModel, kNumBodyNodes> SmallModels(FeatureKind kind = IndexParams().features) {
  std::array<NodeModel, kNumBodyNodes> nodes;
  for (int n = 0; n < kNumBodyNodes; ++n) {
    NodeModel& m = nodes[n];
    m.frame_pca = IdentityPca(NodeColumns(NodeAt(n), kind).count, 1);
    m.reference_length = 2;
    m.segment_pca = IdentityPca(2, 1);
    m.patterns.resize(3, 1);
    for (int p = 0; p < 3; ++p) m.patterns(p, 0) = static_cast<float>(p);
    m.pattern_counts = {1, static_cast<uint32_t>(n + 2), static_cast<uint32_t>(10 * (n + 1))};
  }
  return nodes;
}

TEST(PatternLibraryTest, PatternCountsSurviveSaveAndLoadAndGiveTheSalience) {
  absl::StatusOr<PatternLibrary> built = PatternLibrary::Create(IndexParams(), SmallModels());
  ASSERT_TRUE(built.ok()) << built.status();
  testing::TempDir dir;
  ASSERT_TRUE(built->Save(dir.File("lib.msl")).ok());
  absl::StatusOr<PatternLibrary> loaded = PatternLibrary::Load(dir.File("lib.msl"));
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ(loaded->id(), built->id());
  for (int n = 0; n < kNumBodyNodes; ++n) {
    const BodyNode node = NodeAt(n);
    EXPECT_EQ(loaded->node(node).pattern_counts, built->node(node).pattern_counts);
    EXPECT_EQ(loaded->Salience(node), PatternSalience(built->node(node).pattern_counts));
    EXPECT_GT(loaded->Salience(node)[0], loaded->Salience(node)[2]);  // the rare pattern weighs more
  }
}

TEST(PatternLibraryTest, CountsMustFitThePatterns) {
  std::array<NodeModel, kNumBodyNodes> short_counts = SmallModels();
  short_counts[4].pattern_counts.pop_back();
  absl::StatusOr<PatternLibrary> lib = PatternLibrary::Create(IndexParams(), std::move(short_counts));
  EXPECT_EQ(lib.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(lib.status().message(), HasSubstr("2 pattern counts for 3 patterns"));

  std::array<NodeModel, kNumBodyNodes> zero = SmallModels();
  zero[0].pattern_counts[1] = 0;
  EXPECT_EQ(PatternLibrary::Create(IndexParams(), std::move(zero)).status().code(), absl::StatusCode::kInvalidArgument);
}

// The library's file with node section `name` replaced by `payload`
// (checksums recomputed, so only the section's own checks can object).
std::string WithNodeSection(const PatternLibrary& lib, const std::string& name, const std::string& payload) {
  absl::StatusOr<RecordFile> file = ParseRecordFile(lib.bytes(), "lib", "library");
  EXPECT_TRUE(file.ok()) << file.status();
  for (RecordSection& s : file->sections) {
    if (s.name == name) s.bytes = payload;
  }
  return SerializeRecordFile(*file);
}

TEST(PatternLibraryTest, LoadingChecksTheCounts) {
  absl::StatusOr<PatternLibrary> lib = PatternLibrary::Create(IndexParams(), SmallModels());
  ASSERT_TRUE(lib.ok()) << lib.status();
  absl::StatusOr<RecordFile> file = ParseRecordFile(lib->bytes(), "lib", "library");
  ASSERT_TRUE(file.ok());
  const std::string node = file->Find("node/left_hand")->bytes;
  testing::TempDir dir;
  const auto load = [&](const std::string& bytes) {
    testing::WriteFileOrDie(dir.File("lib.msl"), bytes);
    return PatternLibrary::Load(dir.File("lib.msl")).status();
  };
  ASSERT_TRUE(load(WithNodeSection(*lib, "node/left_hand", node)).ok());

  // One count missing: the section ends early.
  absl::Status missing = load(WithNodeSection(*lib, "node/left_hand", node.substr(0, node.size() - 4)));
  EXPECT_EQ(missing.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(missing.message(), HasSubstr("expected 3 pattern counts (12 bytes) after the patterns, found 8 bytes"));
  EXPECT_THAT(missing.message(), HasSubstr("node/left_hand"));
  // One count too many.
  EXPECT_EQ(load(WithNodeSection(*lib, "node/left_hand", node + std::string(4, '\1'))).code(),
            absl::StatusCode::kDataLoss);
  // A zero count: every pattern holds at least the segment it was made from.
  std::string zero = node;
  zero.replace(zero.size() - 4, 4, std::string(4, '\0'));
  absl::Status zero_status = load(WithNodeSection(*lib, "node/left_hand", zero));
  EXPECT_EQ(zero_status.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(zero_status.message(), HasSubstr("pattern 2 has count 0"));
}

TEST(PatternLibraryTest, AVersionOneLibraryIsRefusedWithAHint) {
  absl::StatusOr<PatternLibrary> lib = PatternLibrary::Create(IndexParams(), SmallModels());
  ASSERT_TRUE(lib.ok());
  absl::StatusOr<RecordFile> file = ParseRecordFile(lib->bytes(), "lib", "library");
  ASSERT_TRUE(file.ok());
  file->version = 1;
  testing::TempDir dir;
  testing::WriteFileOrDie(dir.File("old.msl"), SerializeRecordFile(*file));
  absl::Status st = PatternLibrary::Load(dir.File("old.msl")).status();
  EXPECT_EQ(st.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(st.message(), HasSubstr("format version 1 has no pattern counts"));
  EXPECT_THAT(st.message(), HasSubstr("rebuild the index"));
}

TEST(PatternLibraryTest, TheFeatureKindIsStoredAndOldLibrariesMeanJointAngles) {
  testing::TempDir dir;
  for (FeatureKind kind : {FeatureKind::kJointAngles, FeatureKind::kBoneDirections}) {
    IndexParams params;
    params.features = kind;
    absl::StatusOr<PatternLibrary> lib = PatternLibrary::Create(params, SmallModels(kind));
    ASSERT_TRUE(lib.ok()) << lib.status();
    ASSERT_TRUE(lib->Save(dir.File("lib.msl")).ok());
    absl::StatusOr<PatternLibrary> loaded = PatternLibrary::Load(dir.File("lib.msl"));
    ASSERT_TRUE(loaded.ok()) << loaded.status();
    EXPECT_EQ(loaded->params().features, kind);
    // The stored kind must fit the models' dimensions.
    IndexParams other = params;
    other.features = kind == FeatureKind::kJointAngles ? FeatureKind::kBoneDirections : FeatureKind::kJointAngles;
    EXPECT_THAT(PatternLibrary::Create(other, SmallModels(kind)).status().message(),
                HasSubstr("inconsistent model dimensions"));
  }
  // A library written before the key existed: its params have no "features".
  IndexParams params;
  params.features = FeatureKind::kJointAngles;
  absl::StatusOr<PatternLibrary> lib = PatternLibrary::Create(params, SmallModels(FeatureKind::kJointAngles));
  ASSERT_TRUE(lib.ok()) << lib.status();
  absl::StatusOr<RecordFile> file = ParseRecordFile(lib->bytes(), "lib", "library");
  ASSERT_TRUE(file.ok());
  for (RecordSection& section : file->sections) {
    if (section.name != "params") continue;
    const size_t at = section.bytes.find("\"features\"");
    ASSERT_NE(at, std::string::npos);
    section.bytes.erase(at, section.bytes.find('\n', at) + 1 - at);
    ASSERT_EQ(section.bytes.find("features"), std::string::npos) << section.bytes;
  }
  testing::WriteFileOrDie(dir.File("old.msl"), SerializeRecordFile(*file));
  absl::StatusOr<PatternLibrary> old = PatternLibrary::Load(dir.File("old.msl"));
  ASSERT_TRUE(old.ok()) << old.status();
  EXPECT_EQ(old->params().features, FeatureKind::kJointAngles);
}

TEST(IndexParamsTest, FeaturesKey) {
  absl::StatusOr<IndexParams> bone = ParseIndexParamsJson(R"({"features": "bone_directions"})", "p.json");
  ASSERT_TRUE(bone.ok()) << bone.status();
  EXPECT_EQ(bone->features, FeatureKind::kBoneDirections);
  absl::StatusOr<IndexParams> round = ParseIndexParamsJson(IndexParamsToJson(*bone), "p.json");
  ASSERT_TRUE(round.ok());
  EXPECT_EQ(round->features, FeatureKind::kBoneDirections);
  // A params file without the key takes the default; a library's stored params, joint angles.
  EXPECT_EQ(ParseIndexParamsJson("{}", "p.json")->features, IndexParams().features);
  EXPECT_EQ(ParseLibraryParamsJson("{}", "lib params")->features, FeatureKind::kJointAngles);
  EXPECT_EQ(ParseLibraryParamsJson(R"({"features": "bone_directions"})", "lib")->features,
            FeatureKind::kBoneDirections);
  absl::Status bad = ParseIndexParamsJson(R"({"features": "quaternions"})", "p.json").status();
  EXPECT_THAT(bad.message(), HasSubstr("p.json: 'features' must be \"joint_angles\" or \"bone_directions\""));
  EXPECT_THAT(bad.message(), HasSubstr("quaternions"));
  EXPECT_FALSE(ParseIndexParamsJson(R"({"features": 3})", "p.json").ok());
}

}  // namespace
}  // namespace motionsearch
