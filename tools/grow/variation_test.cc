#include "tools/grow/variation.h"
#include "common/util/random.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <numbers>
#include <optional>
#include <random>
#include <set>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "common/import/bvh_reader.h"
#include "common/import/bvh_writer.h"
#include "common/import/import.h"
#include "common/util/files.h"
#include "common/motion/rotation.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"
#include "tools/grow/grow_set.h"

namespace motionsearch::grow {
namespace {

namespace fs = std::filesystem;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

constexpr double kDegToRad = std::numbers::pi / 180;

// --- Building takes by hand ---

struct JointSpec {
  std::string name;
  std::string parent;  // "" for the root
  Eigen::Vector3d offset;
  std::optional<Eigen::Vector3d> end_site;
};

const std::vector<Channel> kRootChannels = {Channel::kXposition, Channel::kYposition, Channel::kZposition,
                                            Channel::kZrotation, Channel::kYrotation, Channel::kXrotation};
const std::vector<Channel> kRotationChannels = {Channel::kZrotation, Channel::kYrotation, Channel::kXrotation};

Skeleton BuildSkeleton(const std::vector<JointSpec>& specs) {
  std::vector<Joint> joints;
  for (const JointSpec& s : specs) {
    Joint j;
    j.name = s.name;
    for (int p = 0; p < static_cast<int>(joints.size()); ++p) {
      if (joints[p].name == s.parent) j.parent = p;
    }
    j.offset = s.offset;
    j.channels = s.parent.empty() ? kRootChannels : kRotationChannels;
    j.end_site = s.end_site;
    joints.push_back(std::move(j));
  }
  absl::StatusOr<Skeleton> skeleton = Skeleton::Create(std::move(joints));
  EXPECT_TRUE(skeleton.ok()) << skeleton.status();
  return skeleton.ok() ? *std::move(skeleton) : Skeleton();
}

// Left/right symmetric across X = 0 exactly, with CMU-style (LHipJoint,
// LeftUpLeg, LThumb) and ASF-style (lclavicle) side names.
std::vector<JointSpec> SymmetricSpecs() {
  return {
      {"Hips", "", {0, 0, 0}, std::nullopt},
      {"LHipJoint", "Hips", {1, -0.5, 0.2}, std::nullopt},
      {"LeftUpLeg", "LHipJoint", {0.5, -4, 0.1}, Eigen::Vector3d(0.2, -4, 0.3)},
      {"RHipJoint", "Hips", {-1, -0.5, 0.2}, std::nullopt},
      {"RightUpLeg", "RHipJoint", {-0.5, -4, 0.1}, Eigen::Vector3d(-0.2, -4, 0.3)},
      {"LowerBack", "Hips", {0, 1, -0.1}, std::nullopt},
      {"Head", "LowerBack", {0, 3, 0.3}, Eigen::Vector3d(0, 1, 0)},
      {"lclavicle", "LowerBack", {1.5, 2.5, 0}, std::nullopt},
      {"LeftArm", "lclavicle", {2, 0.5, 0.2}, std::nullopt},
      {"LThumb", "LeftArm", {0.3, -1, 0.4}, Eigen::Vector3d(0.1, -0.5, 0)},
      {"rclavicle", "LowerBack", {-1.5, 2.5, 0}, std::nullopt},
      {"RightArm", "rclavicle", {-2, 0.5, 0.2}, std::nullopt},
      {"RThumb", "RightArm", {-0.3, -1, 0.4}, Eigen::Vector3d(-0.1, -0.5, 0)},
  };
}

Skeleton SymmetricSkeleton() { return BuildSkeleton(SymmetricSpecs()); }

Eigen::Quaterniond RandomRotation(std::mt19937_64& rng, double max_angle) {
  const Eigen::Vector3d axis =
      Eigen::Vector3d(UniformFromBits(rng()) - 0.5, UniformFromBits(rng()) - 0.5, UniformFromBits(rng()) - 0.5)
          .normalized();
  return Eigen::Quaterniond(Eigen::AngleAxisd(max_angle * UniformFromBits(rng()), axis));
}

// Random rotations everywhere and a random root path.
Motion RandomMotion(Skeleton skeleton, int frames, double fps, uint64_t seed) {
  Motion m = MakeRestMotion(std::move(skeleton), frames, fps);
  m.id = "random";
  std::mt19937_64 rng(seed);
  const int nj = m.skeleton.num_joints();
  for (int f = 0; f < frames; ++f) {
    for (int j = 0; j < nj; ++j) m.rotations[static_cast<size_t>(f) * nj + j] = RandomRotation(rng, 3.0);
    m.translations[static_cast<size_t>(f) * nj] =
        Eigen::Vector3d(10 * UniformFromBits(rng()) - 5, 17 + UniformFromBits(rng()), 10 * UniformFromBits(rng()));
  }
  return m;
}

// --- Mirror ---

TEST(MirrorTest, PartnersFollowSideNames) {
  const Skeleton s = SymmetricSkeleton();
  const std::vector<int> partner = MirrorPartners(s);
  auto partner_of = [&](const std::string& name) { return s.joint(partner[s.FindJoint(name)]).name; };
  EXPECT_EQ(partner_of("LHipJoint"), "RHipJoint");
  EXPECT_EQ(partner_of("RHipJoint"), "LHipJoint");
  EXPECT_EQ(partner_of("LeftUpLeg"), "RightUpLeg");
  EXPECT_EQ(partner_of("RightArm"), "LeftArm");
  EXPECT_EQ(partner_of("LThumb"), "RThumb");
  EXPECT_EQ(partner_of("lclavicle"), "rclavicle");
  EXPECT_EQ(partner_of("Hips"), "Hips");
  EXPECT_EQ(partner_of("LowerBack"), "LowerBack");  // "RowerBack" does not exist
  EXPECT_EQ(partner_of("Head"), "Head");
}

TEST(MirrorTest, PartnersOfSeparatedSideLettersAndLoneJoints) {
  const Skeleton s = BuildSkeleton({{"CC_Base_Hip", "", {0, 0, 0}, std::nullopt},
                                    {"CC_Base_L_Thigh", "CC_Base_Hip", {1, 0, 0}, std::nullopt},
                                    {"CC_Base_R_Thigh", "CC_Base_Hip", {-1, 0, 0}, std::nullopt},
                                    {"LeftTail", "CC_Base_Hip", {0, 0, -1}, std::nullopt},
                                    {"lowerback", "CC_Base_Hip", {0, 1, 0}, std::nullopt}});
  const std::vector<int> partner = MirrorPartners(s);
  EXPECT_THAT(partner, ElementsAre(0, 2, 1, 3, 4));
}

TEST(MirrorTest, OnlyMutualPartnersCount) {
  // "R_Right" would take "L_Right", but "L_Right" pairs with "L_Left" (the
  // word comes first), so "R_Right" keeps its own data.
  const Skeleton s = BuildSkeleton({{"Root", "", {0, 0, 0}, std::nullopt},
                                    {"L_Right", "Root", {-1, 0, 0}, std::nullopt},
                                    {"R_Right", "Root", {-1, 1, 0}, std::nullopt},
                                    {"L_Left", "Root", {1, 0, 0}, std::nullopt}});
  EXPECT_THAT(MirrorPartners(s), ElementsAre(0, 3, 2, 1));
}

TEST(MirrorTest, MirrorTwiceIsIdentity) {
  // Also on a skeleton that is not symmetric: the identity holds regardless.
  std::vector<JointSpec> lopsided = SymmetricSpecs();
  lopsided[4].offset = {-3, -2, 1};
  for (const Skeleton& skeleton : {SymmetricSkeleton(), BuildSkeleton(lopsided)}) {
    const Motion m = RandomMotion(skeleton, 50, 120, 7);
    const Motion twice = Mirror(Mirror(m));
    ASSERT_EQ(twice.num_frames, m.num_frames);
    for (size_t i = 0; i < m.rotations.size(); ++i) {
      EXPECT_EQ(twice.rotations[i].coeffs(), m.rotations[i].coeffs()) << i;
      EXPECT_EQ(twice.translations[i], m.translations[i]) << i;
    }
  }
}

TEST(MirrorTest, WorldPositionsAreReflectedWithSidesSwapped) {
  const Motion m = RandomMotion(SymmetricSkeleton(), 20, 120, 11);
  const Motion mirrored = Mirror(m);
  const std::vector<int> partner = MirrorPartners(m.skeleton);
  std::vector<Eigen::Vector3d> pos, mirrored_pos;
  std::vector<Eigen::Quaterniond> rot, mirrored_rot;
  for (int f = 0; f < m.num_frames; ++f) {
    ForwardKinematics(m, f, &pos, &rot);
    ForwardKinematics(mirrored, f, &mirrored_pos, &mirrored_rot);
    for (int j = 0; j < m.skeleton.num_joints(); ++j) {
      const Eigen::Vector3d& p = pos[partner[j]];
      EXPECT_LT((mirrored_pos[j] - Eigen::Vector3d(-p.x(), p.y(), p.z())).norm(), 1e-12)
          << "frame " << f << " joint " << m.skeleton.joint(j).name;
    }
  }
}

TEST(MirrorTest, JointsWithoutPositionChannelsKeepTheirOffsets) {
  const Motion m = RandomMotion(SymmetricSkeleton(), 5, 120, 3);
  const Motion mirrored = Mirror(m);
  for (int f = 0; f < m.num_frames; ++f) {
    EXPECT_EQ(mirrored.translation(f, 0).x(), -m.translation(f, 0).x());
    EXPECT_EQ(mirrored.translation(f, 0).y(), m.translation(f, 0).y());
    for (int j = 1; j < m.skeleton.num_joints(); ++j) {
      EXPECT_EQ(mirrored.translation(f, j), m.skeleton.joint(j).offset) << m.skeleton.joint(j).name;
    }
  }
  // The same skeleton, as written.
  const std::string original = WriteBvh(m), reflected = WriteBvh(mirrored);
  EXPECT_EQ(reflected.substr(0, reflected.find("MOTION")), original.substr(0, original.find("MOTION")));
}

TEST(MirrorTest, SymmetryCheckAcceptsSymmetricSkeletons) {
  EXPECT_TRUE(CheckMirrorSymmetric(SymmetricSkeleton()).ok()) << CheckMirrorSymmetric(SymmetricSkeleton());
  // Small left/right differences, like the CMU subjects' own, are fine.
  std::vector<JointSpec> specs = SymmetricSpecs();
  specs[8].offset = {2.1, 0.45, 0.25};
  EXPECT_TRUE(CheckMirrorSymmetric(BuildSkeleton(specs)).ok());
}

TEST(MirrorTest, SymmetryCheckRejectsAsymmetricSkeletons) {
  std::vector<JointSpec> long_arm = SymmetricSpecs();
  long_arm[8].offset = {4, 0.5, 0.2};  // LeftArm twice as long as RightArm
  EXPECT_THAT(CheckMirrorSymmetric(BuildSkeleton(long_arm)).message(), HasSubstr("'LeftArm'"));

  // A middle joint off the sagittal plane, as where a rig's local frames turn
  // the lateral axis away from X.
  std::vector<JointSpec> turned = SymmetricSpecs();
  turned[6].offset = {3, 0.3, 0};
  const absl::Status s = CheckMirrorSymmetric(BuildSkeleton(turned));
  EXPECT_TRUE(absl::IsFailedPrecondition(s)) << s;
  EXPECT_THAT(s.message(), HasSubstr("'Head'"));

  std::vector<JointSpec> end_site = SymmetricSpecs();
  end_site[9].end_site.reset();
  EXPECT_THAT(CheckMirrorSymmetric(BuildSkeleton(end_site)).message(), HasSubstr("End Site"));
}

TEST(MirrorTest, SymmetryCheckRejectsPartnersWithDifferentChannels) {
  std::vector<Joint> joints = SymmetricSkeleton().joints();
  joints[4].channels = {Channel::kXrotation};
  absl::StatusOr<Skeleton> s = Skeleton::Create(joints);
  ASSERT_TRUE(s.ok());
  EXPECT_THAT(CheckMirrorSymmetric(*s).message(), HasSubstr("channels differ"));
}

// On real takes the mirror is as true as the subject's own left/right
// symmetry: joints land within 3% of the body's size of the reflected
// positions (about 2% on the most lopsided CMU subjects, 35 and 127).
TEST(MirrorTest, RealTakesMirrorWithinTheirOwnAsymmetry) {
  MS_CMU_DATA_OR_SKIP(dir);
  for (const std::string name : {"35_07.bvh", "127_37.bvh", "01_01.bvh"}) {
    absl::StatusOr<Motion> m = ReadBvhFile(dir + "/" + name);
    ASSERT_TRUE(m.ok()) << m.status();
    ASSERT_TRUE(CheckMirrorSymmetric(m->skeleton).ok());
    const Motion mirrored = Mirror(*m);
    const std::vector<int> partner = MirrorPartners(m->skeleton);
    std::vector<Eigen::Vector3d> pos, mirrored_pos;
    std::vector<Eigen::Quaterniond> rot;
    double worst = 0;
    for (int f = 0; f < m->num_frames; f += 10) {
      ForwardKinematics(*m, f, &pos, &rot);
      ForwardKinematics(mirrored, f, &mirrored_pos, &rot);
      for (int j = 0; j < m->skeleton.num_joints(); ++j) {
        const Eigen::Vector3d& p = pos[partner[j]];
        worst = std::max(worst, (mirrored_pos[j] - Eigen::Vector3d(-p.x(), p.y(), p.z())).norm());
      }
    }
    // Rest-pose size: the bounding box diagonal of the joints.
    ForwardKinematics(MakeRestMotion(m->skeleton, 1, m->fps), 0, &pos, &rot);
    Eigen::Vector3d lo = pos[0], hi = pos[0];
    for (const Eigen::Vector3d& p : pos) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    EXPECT_LT(worst, 0.03 * (hi - lo).norm()) << name;
  }
}

// --- Time warp ---

// Root X translation = frame index, and joint 1 turning steadily.
Motion RampMotion(int frames, double fps) {
  Motion m = MakeRestMotion(SymmetricSkeleton(), frames, fps);
  m.id = "ramp";
  const int nj = m.skeleton.num_joints();
  for (int f = 0; f < frames; ++f) {
    m.translations[static_cast<size_t>(f) * nj] = Eigen::Vector3d(f, 17, 0);
    m.rotations[static_cast<size_t>(f) * nj + 1] = AxisRotation(1, 0.01 * f);
  }
  return m;
}

TEST(TimeWarpTest, SpeedOneWithoutWaveReproducesTheSource) {
  const Motion m = RandomMotion(SymmetricSkeleton(), 97, 120, 5);
  WarpParams warp;
  warp.phase = 1.3;  // irrelevant without amplitude
  absl::StatusOr<Motion> w = TimeWarp(m, warp);
  ASSERT_TRUE(w.ok()) << w.status();
  ASSERT_EQ(w->num_frames, m.num_frames);
  EXPECT_EQ(w->fps, m.fps);
  for (size_t i = 0; i < m.rotations.size(); ++i) {
    EXPECT_LT((w->rotations[i].coeffs() - m.rotations[i].coeffs()).norm(), 1e-12) << i;
    EXPECT_EQ(w->translations[i], m.translations[i]) << i;
  }
}

TEST(TimeWarpTest, FrameCountScalesWithOneOverSpeed) {
  const Motion m = RampMotion(1201, 120);
  for (const double speed : {0.8, 1.0, 1.1, 1.25}) {
    WarpParams warp;
    warp.speed = speed;
    absl::StatusOr<Motion> w = TimeWarp(m, warp);
    ASSERT_TRUE(w.ok());
    EXPECT_EQ(w->num_frames, static_cast<int>(std::floor(1200 / speed + 1e-9)) + 1) << speed;
    EXPECT_EQ(w->num_frames, WarpedFrameCount(warp, 120, 1201));
    // The last frame is within one frame of the source's end.
    EXPECT_GT(w->translation(w->num_frames - 1, 0).x(), 1200 - speed - 1e-9);
  }
}

TEST(TimeWarpTest, WarpIsMonotoneAndFollowsTheFormula) {
  const Motion m = RampMotion(1201, 120);
  WarpParams warp;
  warp.speed = 1.1;
  warp.period_s = 1.5;
  warp.amplitude_s = 0.45 * warp.period_s / (2 * std::numbers::pi);  // slope 0.45
  warp.phase = 1;
  absl::StatusOr<Motion> w = TimeWarp(m, warp);
  ASSERT_TRUE(w.ok()) << w.status();
  for (int k = 0; k < w->num_frames; ++k) {
    const double tau = k / 120.0;
    const double expected =
        120 * warp.speed *
        (tau + warp.amplitude_s * (std::sin(2 * std::numbers::pi * tau / warp.period_s + 1) - std::sin(1.0)));
    EXPECT_NEAR(w->translation(k, 0).x(), expected, 1e-9) << k;
    if (k > 0) {
      EXPECT_GT(w->translation(k, 0).x(), w->translation(k - 1, 0).x()) << k;
    }
  }
  // The wave moves the end by at most 2 * amplitude frames.
  const double wave_frames = 2 * warp.amplitude_s * 120;
  EXPECT_NEAR(w->num_frames, 1200 / warp.speed + 1, wave_frames + 1);
  EXPECT_LE(w->translation(w->num_frames - 1, 0).x(), 1200 + 1e-9);
}

TEST(TimeWarpTest, RotationsAreSlerped) {
  // 160 degrees about a diagonal axis in one frame. Lerping Euler angles
  // would leave that axis, and normalised lerp would not turn at a constant
  // rate; slerp turns by the same angle every output frame.
  Motion m = MakeRestMotion(SymmetricSkeleton(), 2, 120);
  const Eigen::Vector3d axis = Eigen::Vector3d(1, 1, 0).normalized();
  m.rotations[m.skeleton.num_joints() + 1] = Eigen::Quaterniond(Eigen::AngleAxisd(160 * kDegToRad, axis));
  WarpParams warp;
  warp.speed = 0.25;
  absl::StatusOr<Motion> w = TimeWarp(m, warp);
  ASSERT_TRUE(w.ok());
  ASSERT_EQ(w->num_frames, 5);
  for (int k = 0; k < 5; ++k) {
    const Eigen::Quaterniond expected(Eigen::AngleAxisd(40 * k * kDegToRad, axis));
    EXPECT_LT(AngleBetween(w->rotation(k, 1), expected), 1e-12) << k;
  }
}

TEST(TimeWarpTest, RejectsBadWarps) {
  const Motion m = RampMotion(10, 120);
  WarpParams steep;
  steep.period_s = 1;
  steep.amplitude_s = 1.01 / (2 * std::numbers::pi);  // slope above 1: runs backwards
  EXPECT_THAT(TimeWarp(m, steep).status().message(), HasSubstr("not monotone"));
  WarpParams still;
  still.speed = 0;
  EXPECT_FALSE(TimeWarp(m, still).ok());
  EXPECT_FALSE(TimeWarp(MakeRestMotion(SymmetricSkeleton(), 0, 120), WarpParams()).ok());
}

// --- Perturbation ---

TEST(PerturbTest, RotationChangeIsBoundedByTheAmplitude) {
  const Motion m = RandomMotion(SymmetricSkeleton(), 600, 120, 9);
  NoiseParams noise;
  noise.amplitude_deg = 1.5;
  noise.height_scale = 1.01;
  noise.seed = 42;
  const Motion p = Perturb(m, noise);
  const double bound = 1.5 * kDegToRad;
  double largest = 0;
  for (int f = 0; f < m.num_frames; ++f) {
    for (int j = 0; j < m.skeleton.num_joints(); ++j) {
      const double angle = AngleBetween(m.rotation(f, j), p.rotation(f, j));
      EXPECT_LE(angle, bound + 1e-12) << "frame " << f << " joint " << j;
      largest = std::max(largest, angle);
    }
  }
  EXPECT_GT(largest, 0.5 * bound);  // the noise is really there
}

TEST(PerturbTest, NoiseIsSlow) {
  // On a still take the change per frame is bounded by the fastest term:
  // |d noise / dt| <= amplitude * 2 pi * 0.7 Hz.
  const Motion m = MakeRestMotion(SymmetricSkeleton(), 240, 120);
  NoiseParams noise;
  noise.amplitude_deg = 2;
  noise.seed = 5;
  const Motion p = Perturb(m, noise);
  const double per_frame = 2 * kDegToRad * 2 * std::numbers::pi * 0.7 / 120;
  for (int f = 1; f < m.num_frames; ++f) {
    for (int j = 0; j < m.skeleton.num_joints(); ++j) {
      EXPECT_LE(AngleBetween(p.rotation(f - 1, j), p.rotation(f, j)), per_frame + 1e-12);
    }
  }
}

TEST(PerturbTest, ScalesRootHeightOnlyAndSkipsJointsWithoutThreeRotationAxes) {
  std::vector<Joint> joints = SymmetricSkeleton().joints();
  const int hinge = 6;  // Head
  joints[hinge].channels = {Channel::kXrotation};
  absl::StatusOr<Skeleton> skeleton = Skeleton::Create(joints);
  ASSERT_TRUE(skeleton.ok());
  const Motion m = RandomMotion(*skeleton, 30, 120, 13);
  NoiseParams noise;
  noise.amplitude_deg = 1;
  noise.height_scale = 0.985;
  noise.seed = 1;
  const Motion p = Perturb(m, noise);
  for (int f = 0; f < m.num_frames; ++f) {
    EXPECT_EQ(p.translation(f, 0).y(), 0.985 * m.translation(f, 0).y());
    EXPECT_EQ(p.translation(f, 0).x(), m.translation(f, 0).x());
    EXPECT_EQ(p.translation(f, 0).z(), m.translation(f, 0).z());
    EXPECT_EQ(p.rotation(f, hinge).coeffs(), m.rotation(f, hinge).coeffs());
    for (int j = 1; j < m.skeleton.num_joints(); ++j) EXPECT_EQ(p.translation(f, j), m.translation(f, j));
  }
}

// --- Variants ---

TEST(VariantTest, DrawnParametersStayInTheirRanges) {
  for (uint64_t seed = 0; seed < 2000; ++seed) {
    const VariantSpec spec = DrawVariantSpec(VariantSeed(1, "take", static_cast<int>(seed)), false);
    EXPECT_GE(spec.warp.speed, 0.8 - 1e-12);
    EXPECT_LE(spec.warp.speed, 1.25 + 1e-12);
    EXPECT_LT(WarpSlope(spec.warp), 0.5);
    EXPECT_GE(spec.noise.amplitude_deg, 1);
    EXPECT_LE(spec.noise.amplitude_deg, 2);
    EXPECT_GE(spec.noise.height_scale, 0.98);
    EXPECT_LE(spec.noise.height_scale, 1.02);
  }
}

TEST(VariantTest, SeedsDependOnEveryPart) {
  const uint64_t base = VariantSeed(1, "01_01", 0);
  EXPECT_EQ(base, VariantSeed(1, "01_01", 0));
  EXPECT_NE(base, VariantSeed(2, "01_01", 0));
  EXPECT_NE(base, VariantSeed(1, "01_02", 0));
  EXPECT_NE(base, VariantSeed(1, "01_01", 1));
}

TEST(VariantTest, SameSeedSameBytesOtherSeedOtherBytes) {
  const Motion source = RandomMotion(SymmetricSkeleton(), 300, 120, 21);
  auto bytes = [&](uint64_t seed, bool mirror) {
    absl::StatusOr<Motion> v = MakeVariant(source, DrawVariantSpec(seed, mirror));
    EXPECT_TRUE(v.ok()) << v.status();
    return v.ok() ? WriteBvh(*v) : "";
  };
  EXPECT_EQ(bytes(77, true), bytes(77, true));
  EXPECT_NE(bytes(77, true), bytes(78, true));
  EXPECT_NE(bytes(77, true), bytes(77, false));
}

// --- Growing a set ---

// A folder of takes: a.bvh (symmetric), sub/b.bvh (symmetric, 60 fps),
// sub/lopsided.bvh (not symmetric), and a manifest naming the first two.
class GrowSetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    inputs_ = temp_.File("in");
    fs::create_directories(inputs_ + "/sub");
    std::vector<JointSpec> lopsided = SymmetricSpecs();
    lopsided[8].offset = {5, 0, 0};
    WriteTake(RandomMotion(SymmetricSkeleton(), 240, 120, 1), "a.bvh");
    WriteTake(RandomMotion(SymmetricSkeleton(), 121, 60, 2), "sub/b.bvh");
    WriteTake(RandomMotion(BuildSkeleton(lopsided), 90, 120, 3), "sub/lopsided.bvh");
    testing::WriteFileOrDie(inputs_ + "/manifest.tsv",
                            "file\tsubject\tcategory\r\na.bvh\t1\twalk\r\nsub/b.bvh\t2\trun\r\n");
    testing::WriteFileOrDie(inputs_ + "/notes.txt", "not a take");
  }

  void WriteTake(const Motion& m, const std::string& name) {
    ASSERT_TRUE(WriteBvhFile(m, inputs_ + "/" + name).ok());
  }

  GrowOptions Options(const std::string& out, int64_t frames = 2000) {
    GrowOptions o;
    o.inputs = {inputs_};
    o.out_dir = temp_.File(out);
    o.target_frames = frames;
    o.seed = 9;
    return o;
  }

  static std::vector<std::vector<std::string>> ReadTsv(const std::string& path) {
    absl::StatusOr<std::string> text = ReadFileToString(path, 1 << 20);
    EXPECT_TRUE(text.ok()) << text.status();
    std::vector<std::vector<std::string>> rows;
    for (absl::string_view line : absl::StrSplit(text.value_or(""), '\n', absl::SkipEmpty())) {
      rows.push_back(absl::StrSplit(line, '\t'));
    }
    return rows;
  }

  static std::map<std::string, std::string> FolderContents(const std::string& dir) {
    std::map<std::string, std::string> files;
    for (const fs::directory_entry& e : fs::directory_iterator(dir)) {
      files[e.path().filename().string()] = ReadFileToString(e.path().string(), 1 << 26).value_or("?");
    }
    return files;
  }

  testing::TempDir temp_;
  std::string inputs_;
};

TEST_F(GrowSetTest, ListsEveryVariantUntilTheBudget) {
  const GrowOptions o = Options("out");
  absl::StatusOr<GrowSummary> summary = GrowSet(o);
  ASSERT_TRUE(summary.ok()) << summary.status();
  const std::vector<std::vector<std::string>> rows = ReadTsv(o.out_dir + "/variants.tsv");
  ASSERT_GE(rows.size(), 2u);
  EXPECT_THAT(rows[0], ElementsAre("file", "source_id", "source_category", "mirror", "speed_factor",
                                   "warp_amplitude_s", "noise_amplitude_deg", "frames", "seed", "warp_period_s",
                                   "height_scale"));
  const std::map<std::string, std::string> categories = {{"a", "walk"}, {"sub-b", "run"}, {"sub-lopsided", ""}};
  const std::map<std::string, std::string> sources = {
      {"a", "a.bvh"}, {"sub-b", "sub/b.bvh"}, {"sub-lopsided", "sub/lopsided.bvh"}};
  int64_t total = 0;
  int last_round = -1, last_frames = 0;
  std::set<std::string> files;
  for (size_t r = 1; r < rows.size(); ++r) {
    const std::vector<std::string>& row = rows[r];
    ASSERT_EQ(row.size(), 11u);
    const std::string& id = row[1];
    const int number = std::stoi(row[0].substr(row[0].find("__v") + 3));
    EXPECT_EQ(row[0], absl::StrFormat("%s__v%03d.bvh", id, number));
    ASSERT_TRUE(categories.count(id)) << id;
    EXPECT_EQ(row[2], categories.at(id));
    const bool mirrored = id != "sub-lopsided" && number % 2 == 1;
    EXPECT_EQ(row[3], mirrored ? "yes" : "no") << row[0];
    uint64_t seed = 0;
    ASSERT_TRUE(absl::SimpleAtoi(row[8], &seed));
    EXPECT_EQ(seed, VariantSeed(9, id, number));
    const int frames = std::stoi(row[7]);
    total += frames;
    // Round-robin over the takes in id order: the variant that met the
    // budget is of the highest round, and of the last take in that round.
    // Rows come grouped by take in id order, so it is the last row of that round.
    if (number >= last_round) {
      last_round = number;
      last_frames = frames;
    }

    // The file holds what the row says, and its seed remakes it exactly.
    const std::string path = o.out_dir + "/" + row[0];
    absl::StatusOr<Motion> written = ReadBvhFile(path);
    ASSERT_TRUE(written.ok()) << written.status();
    EXPECT_EQ(written->num_frames, frames);
    absl::StatusOr<Motion> source = ReadBvhFile(inputs_ + "/" + sources.at(id));
    ASSERT_TRUE(source.ok());
    EXPECT_EQ(written->fps, source->fps);
    absl::StatusOr<Motion> remade = MakeVariant(*source, DrawVariantSpec(seed, mirrored));
    ASSERT_TRUE(remade.ok());
    EXPECT_EQ(WriteBvh(*remade), ReadFileToString(path, 1 << 26).value_or("")) << row[0];
    files.insert(row[0]);
  }
  EXPECT_GE(total, o.target_frames);
  EXPECT_LT(total - last_frames, o.target_frames);
  EXPECT_EQ(summary->frames, total);
  EXPECT_EQ(summary->files, static_cast<int>(rows.size()) - 1);
  EXPECT_EQ(summary->sources, 3);
  // Only the variants and the list: no originals, no temporary files.
  files.insert("variants.tsv");
  std::set<std::string> present;
  int64_t bytes = 0;
  for (const auto& [name, content] : FolderContents(o.out_dir)) {
    present.insert(name);
    bytes += static_cast<int64_t>(content.size());
  }
  EXPECT_EQ(present, files);
  EXPECT_EQ(summary->bytes, bytes);
  // The lopsided take is noted, and the text file was skipped quietly (not a motion file).
  EXPECT_THAT(summary->notes, ElementsAre(HasSubstr("never mirrored (1 take(s): sub-lopsided): ")));
}

TEST_F(GrowSetTest, OutputDoesNotDependOnThreadsButOnSeed) {
  GrowOptions one = Options("one");
  one.threads = 1;
  GrowOptions three = Options("three");
  three.threads = 3;
  GrowOptions other_seed = Options("other");
  other_seed.seed = 10;
  ASSERT_TRUE(GrowSet(one).ok());
  ASSERT_TRUE(GrowSet(three).ok());
  ASSERT_TRUE(GrowSet(other_seed).ok());
  EXPECT_EQ(FolderContents(one.out_dir), FolderContents(three.out_dir));
  EXPECT_NE(FolderContents(one.out_dir).at("a__v000.bvh"), FolderContents(other_seed.out_dir).at("a__v000.bvh"));
}

TEST_F(GrowSetTest, RefusesANonEmptyFolderUnlessForced) {
  GrowOptions o = Options("out", 100);
  testing::WriteFileOrDie(o.out_dir + "/old.txt", "x");
  const absl::StatusOr<GrowSummary> refused = GrowSet(o);
  EXPECT_TRUE(absl::IsFailedPrecondition(refused.status())) << refused.status();
  EXPECT_THAT(refused.status().message(), HasSubstr("--force"));
  o.force = true;
  EXPECT_TRUE(GrowSet(o).ok());
}

TEST_F(GrowSetTest, ClearErrorsForBadInputs) {
  GrowOptions missing = Options("out");
  missing.inputs = {temp_.File("nowhere")};
  EXPECT_THAT(GrowSet(missing).status().message(), HasSubstr("nowhere"));

  GrowOptions not_bvh = Options("out");
  not_bvh.inputs = {inputs_ + "/notes.txt"};
  EXPECT_FALSE(GrowSet(not_bvh).ok());

  GrowOptions twice = Options("out");
  twice.inputs = {inputs_, inputs_ + "/a.bvh"};
  EXPECT_THAT(GrowSet(twice).status().message(), HasSubstr("source id 'a'"));

  testing::WriteFileOrDie(temp_.File("broken/x.bvh"), "HIERARCHY\nROOT\n");
  GrowOptions broken = Options("out");
  broken.inputs = {temp_.File("broken")};
  EXPECT_THAT(GrowSet(broken).status().message(), HasSubstr("x.bvh"));

  GrowOptions no_frames = Options("out", 0);
  EXPECT_TRUE(absl::IsInvalidArgument(GrowSet(no_frames).status()));
  EXPECT_FALSE(fs::exists(temp_.File("out")));  // nothing written on error
}

}  // namespace
}  // namespace motionsearch::grow

