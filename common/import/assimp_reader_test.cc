#include "common/import/assimp_reader.h"

#include <assimp/scene.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "common/import/assimp_writer.h"
#include "common/import/bvh_reader.h"
#include "common/import/import.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;

// The round trip's tolerances, in the take's own length unit (CMU's is about
// 5.6 cm, iClone's the centimetre): FBX and glTF keep numbers as 32-bit
// floats (2e-4 on the iClone hips' 105), FBX rotations as Euler degrees, and
// assimp's exporters leave out a transform within 0.01 of identity (the
// iClone twist joints' offsets of 1e-4). Measured worst case over the takes
// below: offsets 2.3e-4, world positions 1.1e-3 (docs/import.md).
constexpr double kWorldTolerance = 2e-3;
constexpr double kOffsetTolerance = 1e-3;

struct RoundTripError {
  double offset = 0;
  double world = 0;
};

// Expects `got` to be `want` as read back: the same joints, frames, fps and
// world joint positions; returns the largest differences.
RoundTripError ExpectSameMotion(const Motion& want, const Motion& got) {
  RoundTripError err;
  EXPECT_EQ(got.skeleton.num_joints(), want.skeleton.num_joints());
  EXPECT_EQ(got.num_frames, want.num_frames);
  EXPECT_NEAR(got.fps, want.fps, 1e-6 * want.fps);
  if (got.skeleton.num_joints() != want.skeleton.num_joints() || got.num_frames != want.num_frames) return err;
  for (int j = 0; j < want.skeleton.num_joints(); ++j) {
    const Joint& a = want.skeleton.joint(j);
    const Joint& b = got.skeleton.joint(j);
    EXPECT_EQ(b.name, a.name);
    EXPECT_EQ(b.parent, a.parent) << a.name;
    err.offset = std::max(err.offset, (a.offset - b.offset).norm());
    EXPECT_LE((a.offset - b.offset).norm(), kOffsetTolerance)
        << a.name << ": " << a.offset.transpose() << " read back as " << b.offset.transpose();
    EXPECT_EQ(b.end_site.has_value(), a.end_site.has_value()) << a.name;
    if (a.end_site && b.end_site) err.offset = std::max(err.offset, (*a.end_site - *b.end_site).norm());
  }
  std::vector<Eigen::Vector3d> pa, pb;
  std::vector<Eigen::Quaterniond> oa, ob;
  for (int f = 0; f < want.num_frames; ++f) {
    ForwardKinematics(want, f, &pa, &oa);
    ForwardKinematics(got, f, &pb, &ob);
    for (size_t j = 0; j < pa.size(); ++j) err.world = std::max(err.world, (pa[j] - pb[j]).norm());
  }
  EXPECT_LE(err.offset, kOffsetTolerance);
  EXPECT_LE(err.world, kWorldTolerance);
  return err;
}

const char* Extension(AssimpExportFormat format) {
  switch (format) {
    case AssimpExportFormat::kFbxAscii:
    case AssimpExportFormat::kFbxBinary:
      return ".fbx";
    case AssimpExportFormat::kGlb:
      return ".glb";
    case AssimpExportFormat::kGltf:
      return ".gltf";
  }
  return "";
}

// The motion with every length x `s` (glTF's metres read as centimetres).
Motion ScaleLengths(const Motion& m, double s) {
  std::vector<Joint> joints = m.skeleton.joints();
  for (Joint& j : joints) {
    j.offset *= s;
    if (j.end_site) *j.end_site *= s;
  }
  Motion out = m;
  out.skeleton = *Skeleton::Create(joints);
  for (Eigen::Vector3d& t : out.translations) t *= s;
  return out;
}

bool IsGltf(AssimpExportFormat f) { return f == AssimpExportFormat::kGlb || f == AssimpExportFormat::kGltf; }

class CmuRoundTripTest : public ::testing::TestWithParam<AssimpExportFormat> {};

TEST_P(CmuRoundTripTest, ExportedTakesReadBackAsTheBvh) {
  MS_CMU_DATA_OR_SKIP(data);
  testing::TempDir dir;
  // A walk, a run with turns, a golf swing, and the iClone rig (100 joints).
  for (const char* take_name : {"16_15", "02_03", "64_01", "iclone_cc/06_01"}) {
    const std::string take = take_name;
    absl::StatusOr<Motion> bvh = ReadBvhFile(absl::StrCat(data, "/", take, ".bvh"));
    if (!bvh.ok() && take.find('/') != std::string::npos) continue;  // the iClone takes are optional
    ASSERT_TRUE(bvh.ok()) << bvh.status();
    const std::string stem = take.substr(take.rfind('/') + 1);
    const std::string path = dir.File(stem + Extension(GetParam()));
    ASSERT_TRUE(WriteAssimpFile(*bvh, path, GetParam()).ok());
    absl::StatusOr<std::vector<Motion>> read = ReadAssimpFile(path);
    ASSERT_TRUE(read.ok()) << read.status();
    ASSERT_EQ(read->size(), 1u);
    const Motion& got = (*read)[0];
    EXPECT_EQ(got.id, stem);
    EXPECT_EQ(got.source_path, path);
    // glTF's lengths are metres, read as centimetres: compared at the
    // BVH's unit.
    const double scale = IsGltf(GetParam()) ? 100.0 : 1.0;
    const RoundTripError err = ExpectSameMotion(*bvh, ScaleLengths(got, 1.0 / scale));
    std::printf("round trip %s%s: %d joints, %d frames, offsets within %.2g, world positions within %.2g\n",
                take.c_str(), Extension(GetParam()), got.skeleton.num_joints(), got.num_frames, err.offset, err.world);
    // LoadMotions dispatches by extension to the same reader.
    absl::StatusOr<std::vector<Motion>> loaded = LoadMotions(path);
    ASSERT_TRUE(loaded.ok()) << loaded.status();
    EXPECT_EQ(loaded->size(), 1u);
  }
}

INSTANTIATE_TEST_SUITE_P(Formats, CmuRoundTripTest,
                         ::testing::Values(AssimpExportFormat::kFbxAscii, AssimpExportFormat::kGlb,
                                           AssimpExportFormat::kGltf),
                         [](const auto& info) {
                           switch (info.param) {
                             case AssimpExportFormat::kFbxAscii:
                               return "FbxAscii";
                             case AssimpExportFormat::kGlb:
                               return "Glb";
                             case AssimpExportFormat::kGltf:
                               return "Gltf";
                             default:
                               return "Other";
                           }
                         });

// ---- small takes made here --------------------------------------------------

// A three-joint chain, Hips -> Spine -> Head, with an end site above the head,
// over `frames` frames at 30 fps: the hips walk along X, the spine bends.
Motion SmallTake(int frames = 10) {
  std::vector<Joint> joints(3);
  joints[0].name = "Hips";
  joints[0].offset = {0, 90, 0};
  joints[1].name = "Spine";
  joints[1].parent = 0;
  joints[1].offset = {0, 20, 0};
  joints[2].name = "Head";
  joints[2].parent = 1;
  joints[2].offset = {0, 30, 5};
  joints[2].end_site = Eigen::Vector3d(0, 10, 0);
  absl::StatusOr<Skeleton> sk = Skeleton::Create(joints);
  Motion m = MakeRestMotion(*sk, frames, 30);
  m.id = "small";
  for (int f = 0; f < frames; ++f) {
    m.translations[f * 3 + 0] = Eigen::Vector3d(f * 2.0, 90, 0);
    m.rotations[f * 3 + 1] = Eigen::Quaterniond(Eigen::AngleAxisd(0.05 * f, Eigen::Vector3d::UnitX()));
    m.rotations[f * 3 + 2] = Eigen::Quaterniond(Eigen::AngleAxisd(-0.03 * f, Eigen::Vector3d::UnitZ()));
  }
  return m;
}

std::string ExportToString(const Motion& m, AssimpExportFormat format, const testing::TempDir& dir,
                           const std::string& name) {
  const std::string path = dir.File(name);
  EXPECT_TRUE(WriteAssimpFile(m, path, format).ok());
  return testing::ReadFileForTest(path);
}

TEST(AssimpReaderTest, UploadOfGlbAndAsciiFbxReadsLikeTheFile) {
  testing::TempDir dir;
  const Motion m = SmallTake();
  for (auto [format, name] : {std::pair{AssimpExportFormat::kGlb, "up.glb"}, {AssimpExportFormat::kFbxAscii, "up.fbx"}}) {
    const std::string bytes = ExportToString(m, format, dir, name);
    absl::StatusOr<std::vector<Motion>> read = ParseAssimp(bytes, name);
    ASSERT_TRUE(read.ok()) << read.status();
    ASSERT_EQ(read->size(), 1u);
    EXPECT_EQ((*read)[0].id, "up");
    ExpectSameMotion(ScaleLengths(m, IsGltf(format) ? 100 : 1), (*read)[0]);
  }
}

TEST(AssimpReaderTest, GltfWithExternalBufferReadsFromDiskButIsRefusedAsUpload) {
  testing::TempDir dir;
  const std::string bytes = ExportToString(SmallTake(), AssimpExportFormat::kGltf, dir, "ext.gltf");
  ASSERT_THAT(bytes, HasSubstr("ext.bin"));
  absl::StatusOr<std::vector<Motion>> from_disk = ReadAssimpFile(dir.File("ext.gltf"));
  ASSERT_TRUE(from_disk.ok()) << from_disk.status();
  absl::StatusOr<std::vector<Motion>> upload = ParseAssimp(bytes, "ext.gltf");
  ASSERT_FALSE(upload.ok());
  EXPECT_EQ(upload.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(upload.status().message(), HasSubstr("ext.gltf: expected a self-contained file"));
  EXPECT_THAT(upload.status().message(), HasSubstr("ext.bin"));
}

TEST(AssimpReaderTest, BinaryFbxOfAssimpsOwnExporterIsEitherReadOrAClearError) {
  // assimp 5.2 writes binary FBX that its own reader refuses ("block offset
  // is out of range"); the reader must say so, naming the file, not crash.
  testing::TempDir dir;
  const Motion m = SmallTake();
  const std::string bytes = ExportToString(m, AssimpExportFormat::kFbxBinary, dir, "bin.fbx");
  absl::StatusOr<std::vector<Motion>> read = ParseAssimp(bytes, "bin.fbx");
  if (read.ok()) {
    ExpectSameMotion(m, (*read)[0]);
  } else {
    EXPECT_EQ(read.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(read.status().message(), HasSubstr("bin.fbx: expected a readable FBX file, assimp says '"));
  }
}

TEST(AssimpReaderTest, FbxAxesAndUnitAreConverted) {
  // The same take declared Z-up (3ds Max's axes: up Z, front -Y, right X) in
  // inches: every world position becomes 2.54 x (x, z, -y) of the file's.
  testing::TempDir dir;
  const Motion m = SmallTake();
  std::string text = ExportToString(m, AssimpExportFormat::kFbxAscii, dir, "z.fbx");
  const std::string before = text;
  text = absl::StrReplaceAll(text, {{"P: \"UpAxis\", \"int\", \"Integer\", \"\", 1", "P: \"UpAxis\", \"int\", \"Integer\", \"\", 2"},
                                    {"P: \"FrontAxis\", \"int\", \"Integer\", \"\", 2", "P: \"FrontAxis\", \"int\", \"Integer\", \"\", 1"},
                                    {"P: \"FrontAxisSign\", \"int\", \"Integer\", \"\", 1", "P: \"FrontAxisSign\", \"int\", \"Integer\", \"\", -1"},
                                    {"P: \"UnitScaleFactor\", \"double\", \"Number\", \"\", 1", "P: \"UnitScaleFactor\", \"double\", \"Number\", \"\", 2.54"}});
  ASSERT_NE(text, before);
  absl::StatusOr<std::vector<Motion>> read = ParseAssimp(text, "z.fbx");
  ASSERT_TRUE(read.ok()) << read.status();
  const Motion& got = (*read)[0];
  ASSERT_EQ(got.num_frames, m.num_frames);
  std::vector<Eigen::Vector3d> pa, pb;
  std::vector<Eigen::Quaterniond> oa, ob;
  for (int f = 0; f < m.num_frames; ++f) {
    ForwardKinematics(m, f, &pa, &oa);
    ForwardKinematics(got, f, &pb, &ob);
    for (size_t j = 0; j < pa.size(); ++j) {
      const Eigen::Vector3d want = 2.54 * Eigen::Vector3d(pa[j].x(), pa[j].z(), -pa[j].y());
      EXPECT_LE((want - pb[j]).norm(), 1e-3) << "frame " << f << " joint " << j;
    }
  }
}

// ---- hand-built scenes ------------------------------------------------------

// A scene of nodes "Root" -> "A" -> "B" (and others), each placed 1 up.
struct SceneBuilder {
  std::unique_ptr<aiScene> scene = std::make_unique<aiScene>();

  SceneBuilder() { scene->mRootNode = new aiNode("Root"); }

  static aiNode* Add(aiNode* parent, const std::string& name, aiVector3D at = aiVector3D(0, 1, 0)) {
    auto* node = new aiNode(name);
    aiMatrix4x4::Translation(at, node->mTransformation);
    node->mParent = parent;
    auto** children = new aiNode*[parent->mNumChildren + 1];
    for (unsigned i = 0; i < parent->mNumChildren; ++i) children[i] = parent->mChildren[i];
    children[parent->mNumChildren++] = node;
    delete[] parent->mChildren;
    parent->mChildren = children;
    return node;
  }

  // An animation whose channels drive `nodes`, each with rotation keys at `times` (ticks at 30 per second).
  aiAnimation* AddAnimation(const std::string& name, const std::vector<std::string>& nodes,
                            const std::vector<double>& times) {
    auto* anim = new aiAnimation();
    anim->mName = aiString(name);
    anim->mTicksPerSecond = 30;
    anim->mNumChannels = static_cast<unsigned>(nodes.size());
    anim->mChannels = new aiNodeAnim*[nodes.size()];
    for (size_t c = 0; c < nodes.size(); ++c) {
      auto* ch = new aiNodeAnim();
      ch->mNodeName = aiString(nodes[c]);
      ch->mNumRotationKeys = static_cast<unsigned>(times.size());
      ch->mRotationKeys = new aiQuatKey[times.size()];
      for (size_t k = 0; k < times.size(); ++k) ch->mRotationKeys[k] = aiQuatKey(times[k], aiQuaternion());
      anim->mChannels[c] = ch;
    }
    auto** list = new aiAnimation*[scene->mNumAnimations + 1];
    for (unsigned i = 0; i < scene->mNumAnimations; ++i) list[i] = scene->mAnimations[i];
    list[scene->mNumAnimations++] = anim;
    delete[] scene->mAnimations;
    scene->mAnimations = list;
    return anim;
  }

  absl::StatusOr<std::vector<Motion>> Read(const ImportLimits& limits = {}) const {
    return MotionsFromScene(*scene, SceneConvention::kGltf, "dir/hand.glb", limits);
  }
};

void ExpectError(const absl::StatusOr<std::vector<Motion>>& got, const std::string& text) {
  ASSERT_FALSE(got.ok()) << "expected an error containing: " << text;
  EXPECT_EQ(got.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(got.status().message(), HasSubstr(text));
  EXPECT_THAT(got.status().message(), HasSubstr("dir/hand.glb: "));
}

TEST(AssimpSceneTest, SkeletonIsTheAnimatedHierarchyWithItsInBetweenNodes) {
  SceneBuilder b;
  aiNode* armature = SceneBuilder::Add(b.scene->mRootNode, "Armature", aiVector3D(5, 0, 0));
  aiNode* hips = SceneBuilder::Add(armature, "Hips");
  aiNode* spine = SceneBuilder::Add(hips, "Spine");  // not animated, but leads to the head
  SceneBuilder::Add(SceneBuilder::Add(spine, "Head"), "HeadTop");
  SceneBuilder::Add(b.scene->mRootNode, "Camera");
  aiNode* mesh = SceneBuilder::Add(hips, "BodyMesh");
  mesh->mNumMeshes = 1;
  mesh->mMeshes = new unsigned[1]{0};
  b.AddAnimation("walk", {"Hips", "Head"}, {0, 1, 2});
  absl::StatusOr<std::vector<Motion>> got = b.Read();
  ASSERT_TRUE(got.ok()) << got.status();
  ASSERT_EQ(got->size(), 1u);
  const Motion& m = (*got)[0];
  EXPECT_EQ(m.id, "hand");
  EXPECT_EQ(m.format, "gltf");
  ASSERT_EQ(m.skeleton.num_joints(), 3);
  EXPECT_EQ(m.skeleton.joint(0).name, "Hips");
  EXPECT_EQ(m.skeleton.joint(1).name, "Spine");
  EXPECT_EQ(m.skeleton.joint(2).name, "Head");
  // glTF metres to centimetres; the armature's offset folded into the root.
  EXPECT_TRUE(m.skeleton.joint(0).offset.isApprox(Eigen::Vector3d(500, 100, 0))) << m.skeleton.joint(0).offset;
  ASSERT_TRUE(m.skeleton.joint(2).end_site.has_value());
  EXPECT_TRUE(m.skeleton.joint(2).end_site->isApprox(Eigen::Vector3d(0, 100, 0)));
  EXPECT_FALSE(m.skeleton.joint(0).end_site.has_value());  // the mesh node is no end site
  EXPECT_EQ(m.num_frames, 3);
  EXPECT_DOUBLE_EQ(m.fps, 30);
}

TEST(AssimpSceneTest, ChannelsWithKeysAtDifferentTimesAreInterpolated) {
  SceneBuilder b;
  aiNode* hips = SceneBuilder::Add(b.scene->mRootNode, "Hips");
  SceneBuilder::Add(hips, "Spine");
  aiAnimation* anim = b.AddAnimation("a", {"Hips", "Spine"}, {0, 2});
  // Hips: position keys at ticks 0, 1, 2 (30 ticks/s: 30 fps), rotation keys at 0 and 2.
  aiNodeAnim* hips_ch = anim->mChannels[0];
  hips_ch->mNumPositionKeys = 3;
  hips_ch->mPositionKeys = new aiVectorKey[3]{{0, aiVector3D(0, 0, 0)}, {1, aiVector3D(1, 0, 0)}, {2, aiVector3D(4, 0, 0)}};
  // Spine: a quarter turn about Y from tick 0 to tick 2.
  aiNodeAnim* spine_ch = anim->mChannels[1];
  spine_ch->mRotationKeys[1].mValue = aiQuaternion(aiVector3D(0, 1, 0), static_cast<ai_real>(M_PI / 2));
  absl::StatusOr<std::vector<Motion>> got = b.Read();
  ASSERT_TRUE(got.ok()) << got.status();
  const Motion& m = (*got)[0];
  ASSERT_EQ(m.num_frames, 3);
  EXPECT_DOUBLE_EQ(m.fps, 30);
  EXPECT_TRUE(m.translation(1, 0).isApprox(Eigen::Vector3d(100, 0, 0)));
  EXPECT_TRUE(m.translation(2, 0).isApprox(Eigen::Vector3d(400, 0, 0)));
  const Eigen::Quaterniond half(Eigen::AngleAxisd(M_PI / 4, Eigen::Vector3d::UnitY()));
  EXPECT_LT(m.rotation(1, 1).angularDistance(half), 1e-6);
}

TEST(AssimpSceneTest, SeveralAnimationsAreSeveralTakes) {
  SceneBuilder b;
  SceneBuilder::Add(SceneBuilder::Add(b.scene->mRootNode, "Hips"), "Spine");
  b.AddAnimation("walk", {"Hips", "Spine"}, {0, 1});
  b.AddAnimation("run", {"Hips"}, {0, 1, 2});
  b.AddAnimation("", {"Hips"}, {0, 1});
  absl::StatusOr<std::vector<Motion>> got = b.Read();
  ASSERT_TRUE(got.ok()) << got.status();
  ASSERT_EQ(got->size(), 3u);
  EXPECT_EQ((*got)[0].id, "hand#walk");
  EXPECT_EQ((*got)[1].id, "hand#run");
  EXPECT_EQ((*got)[2].id, "hand#3");
  EXPECT_EQ((*got)[0].skeleton.num_joints(), 2);
  EXPECT_EQ((*got)[1].skeleton.num_joints(), 1);
  EXPECT_EQ((*got)[1].num_frames, 3);
}

TEST(AssimpSceneTest, NoAnimationIsAnError) {
  SceneBuilder b;
  SceneBuilder::Add(b.scene->mRootNode, "Hips");
  ExpectError(b.Read(), "expected an animation (a take), found none");
}

TEST(AssimpSceneTest, TwoSkeletonRootsAreAnError) {
  SceneBuilder b;
  SceneBuilder::Add(SceneBuilder::Add(b.scene->mRootNode, "Hips"), "Spine");
  SceneBuilder::Add(b.scene->mRootNode, "IkTarget");
  b.AddAnimation("a", {"Spine", "IkTarget"}, {0, 1});
  ExpectError(b.Read(), "expected one skeleton root (one animated hierarchy), found 2: 'Spine', 'IkTarget'");
}

TEST(AssimpSceneTest, NonFiniteKeysAreAnError) {
  SceneBuilder b;
  SceneBuilder::Add(b.scene->mRootNode, "Hips");
  aiAnimation* anim = b.AddAnimation("a", {"Hips"}, {0, 1, 2});
  anim->mChannels[0]->mRotationKeys[1].mValue.x = std::numeric_limits<float>::quiet_NaN();
  ExpectError(b.Read(), "channel of 'Hips': expected finite numbers in rotation key 2 of 3, found NaN or infinity");
  anim->mChannels[0]->mRotationKeys[1].mValue.x = 0;
  anim->mChannels[0]->mRotationKeys[2].mTime = std::numeric_limits<double>::infinity();
  ExpectError(b.Read(), "found NaN or infinity");
}

TEST(AssimpSceneTest, ZeroOrOneKeyIsAnError) {
  SceneBuilder b;
  SceneBuilder::Add(b.scene->mRootNode, "Hips");
  b.AddAnimation("a", {"Hips"}, {0});
  ExpectError(b.Read(), "expected a channel with two or more keys (a motion over time), found only single keys");
  SceneBuilder none;
  SceneBuilder::Add(none.scene->mRootNode, "Hips");
  none.AddAnimation("a", {"Hips"}, {});
  ExpectError(none.Read(), "channel of 'Hips': expected keys, found none");
}

TEST(AssimpSceneTest, KeysOutOfOrderOrForAMissingNodeAreErrors) {
  SceneBuilder b;
  SceneBuilder::Add(b.scene->mRootNode, "Hips");
  b.AddAnimation("a", {"Hips"}, {0, 2, 1});
  ExpectError(b.Read(), "expected rotation key times in increasing order, found key 3 at 1 after 2");
  SceneBuilder missing;
  SceneBuilder::Add(missing.scene->mRootNode, "Hips");
  missing.AddAnimation("a", {"Ghost"}, {0, 1});
  ExpectError(missing.Read(), "expected channel 1 to drive a node of the scene, found 'Ghost'");
}

TEST(AssimpSceneTest, AbsurdSizesAreErrors) {
  SceneBuilder b;
  SceneBuilder::Add(b.scene->mRootNode, "Hips");
  b.AddAnimation("a", {"Hips"}, {0, 1, 2, 3, 3e9});  // 30 fps for three years
  ExpectError(b.Read(), "frames (ImportLimits::max_frames)");
  SceneBuilder fast;
  SceneBuilder::Add(fast.scene->mRootNode, "Hips");
  fast.AddAnimation("a", {"Hips"}, {0, 1e-6});
  ExpectError(fast.Read(), "s between the densest track's keys (median)");
  SceneBuilder wide;
  aiNode* hips = SceneBuilder::Add(wide.scene->mRootNode, "Hips");
  std::vector<std::string> names = {"Hips"};
  for (int i = 0; i < 20; ++i) names.push_back(SceneBuilder::Add(hips, absl::StrCat("b", i))->mName.C_Str());
  wide.AddAnimation("a", names, {0, 1});
  ImportLimits limits;
  limits.max_joints = 10;
  ExpectError(wide.Read(limits), "joints (ImportLimits::max_joints)");
  limits = {};
  limits.max_joint_frames = 20;
  ExpectError(wide.Read(limits), "joint-frames (ImportLimits::max_joint_frames)");
}

TEST(AssimpSceneTest, ScaledJointsAreAnError) {
  SceneBuilder b;
  aiNode* hips = SceneBuilder::Add(b.scene->mRootNode, "Hips");
  hips->mTransformation.a1 = 2;
  b.AddAnimation("a", {"Hips"}, {0, 1});
  ExpectError(b.Read(), "expected unit scale on joint 'Hips'");
}

TEST(AssimpReaderTest, FolderScanFindsFbxAndGltfBesideBvh) {
  testing::TempDir dir;
  for (const char* name : {"a.bvh", "b.FBX", "sub/c.glb", "sub/d.gltf", "sub/d.bin", "e.obj"}) {
    testing::WriteFileOrDie(dir.File(name), "x");
  }
  absl::StatusOr<std::vector<std::string>> files = FindMotionFiles({dir.path()});
  ASSERT_TRUE(files.ok()) << files.status();
  EXPECT_THAT(*files, ::testing::ElementsAre(dir.File("a.bvh"), dir.File("b.FBX"), dir.File("sub/c.glb"),
                                             dir.File("sub/d.gltf")));
  absl::StatusOr<std::vector<std::string>> named = FindMotionFiles({dir.File("b.FBX")});
  ASSERT_TRUE(named.ok());
  EXPECT_EQ(named->size(), 1u);
}

TEST(AssimpReaderTest, LoadMotionRefusesAFileOfSeveralTakes) {
  SceneBuilder b;
  SceneBuilder::Add(b.scene->mRootNode, "Hips");
  b.AddAnimation("walk", {"Hips"}, {0, 1});
  b.AddAnimation("run", {"Hips"}, {0, 1});
  absl::StatusOr<Motion> one = OnlyTake(b.Read(), "dir/hand.glb");
  ASSERT_FALSE(one.ok());
  EXPECT_THAT(one.status().message(),
              HasSubstr("dir/hand.glb: expected one animation (take), found 2: 'hand#walk', 'hand#run'"));
}

// ---- bad files --------------------------------------------------------------

TEST(AssimpReaderTest, CorruptFilesAreClearErrors) {
  testing::TempDir dir;
  const std::string glb = ExportToString(SmallTake(), AssimpExportFormat::kGlb, dir, "ok.glb");
  const std::string fbx = ExportToString(SmallTake(), AssimpExportFormat::kFbxAscii, dir, "ok.fbx");
  struct Case {
    std::string name, bytes, error;
  };
  const std::vector<Case> cases = {
      {"a.fbx", std::string("\0\1\2garbage", 10), "a.fbx: expected an FBX file (binary 'Kaydara FBX Binary' or ASCII), found"},
      {"a.glb", "BVH HIERARCHY", "a.glb: expected a binary glTF (starting 'glTF'), found 'BVH HIERARCHY'"},
      {"a.gltf", "HIERARCHY", "a.gltf: expected glTF JSON (a '{'), found 'HIERARCHY'"},
      {"half.glb", glb.substr(0, glb.size() / 2), "half.glb: expected the binary glTF's declared length to be the file's size"},
      {"half.fbx", fbx.substr(0, fbx.size() / 3), "half.fbx: expected a readable FBX file, assimp says '"},
      {"empty.fbx", "", "empty.fbx: expected an FBX file"},
      {"a.obj", "o x", "a.obj: expected a .fbx, .glb or .gltf file"},
  };
  for (const Case& c : cases) {
    absl::StatusOr<std::vector<Motion>> got = ParseAssimp(c.bytes, c.name);
    ASSERT_FALSE(got.ok()) << c.name;
    EXPECT_EQ(got.status().code(), absl::StatusCode::kInvalidArgument) << c.name;
    EXPECT_THAT(got.status().message(), HasSubstr(c.error)) << c.name;
    EXPECT_LE(got.status().message().size(), 600u) << c.name;
  }
  std::string v1 = glb;
  v1[4] = 1;
  ExpectError(ParseAssimp(v1, "dir/hand.glb"), "expected glTF version 2, found version 1");
  // A mesh-only glTF (no animation) read through assimp: the no-animation error.
  ImportLimits small;
  small.max_file_bytes = 100;
  ExpectError(ParseAssimp(glb, "dir/hand.glb", small), "bytes (ImportLimits::max_file_bytes)");
}

}  // namespace
}  // namespace motionsearch
