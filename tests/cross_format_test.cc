// The same CMU takes read from their original ASF/AMC and from the BVH that
// data/cmu derived from them (docs/import.md, "ASF/AMC", the CMU data)
// must give the same motion: skeleton, local rotations, root
// path and world joint positions. This pins the ASF/AMC reader's conventions
// (L = C·M·C⁻¹, application order, offsets) to an independent conversion.
#include <algorithm>
#include <cmath>
#include <iostream>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

#include "common/import/asf_amc_reader.h"
#include "common/import/bvh_reader.h"
#include "common/motion/motion.h"
#include "common/motion/rotation.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace motionsearch {
namespace {

// BVH joint name -> ASF bone name (docs/import.md, "ASF/AMC").
const std::vector<std::pair<std::string, std::string>>& JointMap() {
  static const auto* map = new std::vector<std::pair<std::string, std::string>>{
      {"Hips", "root"},          {"LHipJoint", "lhipjoint"},    {"LeftUpLeg", "lfemur"},
      {"LeftLeg", "ltibia"},     {"LeftFoot", "lfoot"},         {"LeftToeBase", "ltoes"},
      {"RHipJoint", "rhipjoint"}, {"RightUpLeg", "rfemur"},     {"RightLeg", "rtibia"},
      {"RightFoot", "rfoot"},    {"RightToeBase", "rtoes"},     {"LowerBack", "lowerback"},
      {"Spine", "upperback"},    {"Spine1", "thorax"},          {"Neck", "lowerneck"},
      {"Neck1", "upperneck"},    {"Head", "head"},              {"LeftShoulder", "lclavicle"},
      {"LeftArm", "lhumerus"},   {"LeftForeArm", "lradius"},    {"LeftHand", "lwrist"},
      {"LeftFingerBase", "lhand"}, {"LeftHandIndex1", "lfingers"}, {"LThumb", "lthumb"},
      {"RightShoulder", "rclavicle"}, {"RightArm", "rhumerus"}, {"RightForeArm", "rradius"},
      {"RightHand", "rwrist"},   {"RightFingerBase", "rhand"},  {"RightHandIndex1", "rfingers"},
      {"RThumb", "rthumb"},
  };
  return *map;
}

// Tolerances. The BVH stores numbers rounded to 4 decimals:
// - each Euler angle is off by <= 5e-5 deg, so the composed rotation by at
//   most 3 × 5e-5 = 1.5e-4 deg; 2e-3 deg leaves a 10x margin and still catches
//   any convention error (those are degrees, not thousandths);
// - root translations are off by <= 5e-5 per coordinate, so < 1e-4;
// - header offsets likewise, < 1e-4 per coordinate;
// - world positions accumulate the rotation error over a chain of ~10 bones
//   of a few units (1.5e-4 deg ≈ 2.6e-6 rad × ~30 units ≈ 1e-4) plus the
//   offset rounding: 1e-3 is safe.
constexpr double kRotationToleranceDeg = 2e-3;
constexpr double kTranslationTolerance = 1e-4;
constexpr double kOffsetTolerance = 1e-4;
constexpr double kPositionTolerance = 1e-3;
constexpr double kRadToDeg = 180.0 / std::numbers::pi;

struct JointPair {
  std::string bvh_name;
  int bvh = -1;
  int asf = -1;
};

std::vector<JointPair> MapJoints(const Motion& bvh, const Motion& asf) {
  std::vector<JointPair> pairs;
  for (const auto& [bvh_name, asf_name] : JointMap()) {
    pairs.push_back({bvh_name, bvh.skeleton.FindJoint(bvh_name), asf.skeleton.FindJoint(asf_name)});
  }
  return pairs;
}

struct Differences {
  double rotation_deg = 0;
  double root_translation = 0;
  double position = 0;
};

void ExpectSameSkeleton(const Motion& bvh, const Motion& asf, const std::vector<JointPair>& pairs) {
  ASSERT_EQ(bvh.skeleton.num_joints(), asf.skeleton.num_joints());
  for (const JointPair& p : pairs) {
    ASSERT_GE(p.bvh, 0) << p.bvh_name;
    ASSERT_GE(p.asf, 0) << p.bvh_name;
    const Joint& b = bvh.skeleton.joint(p.bvh);
    const Joint& a = asf.skeleton.joint(p.asf);
    // Same topology: the parents map onto each other.
    if (b.parent < 0) {
      EXPECT_EQ(a.parent, -1) << p.bvh_name;
    } else {
      const auto parent =
          std::find_if(pairs.begin(), pairs.end(), [&](const JointPair& q) { return q.bvh == b.parent; });
      ASSERT_NE(parent, pairs.end()) << p.bvh_name;
      EXPECT_EQ(a.parent, parent->asf) << p.bvh_name;
    }
    // Children of multi-child bones get the true parent vector in this BVH
    // (docs/import.md), so every offset must match, not only single-child ones.
    EXPECT_LT((b.offset - a.offset).cwiseAbs().maxCoeff(), kOffsetTolerance)
        << p.bvh_name << ": bvh " << b.offset.transpose() << " asf " << a.offset.transpose();
    ASSERT_EQ(b.end_site.has_value(), a.end_site.has_value()) << p.bvh_name;
    if (b.end_site) {
      EXPECT_LT((*b.end_site - *a.end_site).cwiseAbs().maxCoeff(), kOffsetTolerance) << p.bvh_name;
    }
  }
}

// Compares one frame; returns its largest differences.
Differences CompareFrame(const Motion& bvh, const Motion& asf, const std::vector<JointPair>& pairs, int f) {
  Differences d;
  std::vector<Eigen::Vector3d> bvh_positions, asf_positions;
  std::vector<Eigen::Quaterniond> bvh_orientations, asf_orientations;
  ForwardKinematics(bvh, f, &bvh_positions, &bvh_orientations);
  ForwardKinematics(asf, f, &asf_positions, &asf_orientations);
  for (const JointPair& p : pairs) {
    const double angle = AngleBetween(bvh.rotation(f, p.bvh), asf.rotation(f, p.asf)) * kRadToDeg;
    EXPECT_LE(angle, kRotationToleranceDeg) << p.bvh_name << " frame " << f;
    const double position = (bvh_positions[p.bvh] - asf_positions[p.asf]).norm();
    EXPECT_LE(position, kPositionTolerance) << p.bvh_name << " frame " << f;
    d.rotation_deg = std::max(d.rotation_deg, angle);
    d.position = std::max(d.position, position);
  }
  const int root = pairs[0].bvh;
  d.root_translation = (bvh.translation(f, root) - asf.translation(f, 0)).cwiseAbs().maxCoeff();
  EXPECT_LE(d.root_translation, kTranslationTolerance) << "root frame " << f;
  return d;
}

void CompareTake(const std::string& data, const std::string& subject, const std::string& take) {
  const std::string samples = data + "/asfamc_samples/";
  absl::StatusOr<Motion> asf = ReadAsfAmcFiles(samples + subject + ".asf", samples + take + ".amc");
  ASSERT_TRUE(asf.ok()) << asf.status();
  absl::StatusOr<Motion> bvh = ReadBvhFile(data + "/" + take + ".bvh");
  ASSERT_TRUE(bvh.ok()) << bvh.status();
  EXPECT_EQ(asf->id, take);
  EXPECT_EQ(asf->format, "asf/amc");
  ASSERT_EQ(asf->num_frames, bvh->num_frames);
  EXPECT_NEAR(asf->fps, bvh->fps, 0.01);  // "Frame Time: 0.0083333"

  const std::vector<JointPair> pairs = MapJoints(*bvh, *asf);
  ExpectSameSkeleton(*bvh, *asf, pairs);
  if (::testing::Test::HasFatalFailure()) return;
  Differences max;
  for (int f = 0; f < asf->num_frames; ++f) {
    const Differences d = CompareFrame(*bvh, *asf, pairs, f);
    max.rotation_deg = std::max(max.rotation_deg, d.rotation_deg);
    max.root_translation = std::max(max.root_translation, d.root_translation);
    max.position = std::max(max.position, d.position);
    if (::testing::Test::HasFailure()) return;  // one frame's failures say enough
  }
  std::cout << take << ": " << asf->num_frames << " frames; max rotation difference " << max.rotation_deg
            << " deg, root translation " << max.root_translation << ", world position " << max.position << "\n";
}

TEST(CrossFormatTest, Take16_15AsfAmcMatchesBvh) {
  MS_CMU_DATA_OR_SKIP(data);
  CompareTake(data, "16", "16_15");
}

TEST(CrossFormatTest, Take35_01AsfAmcMatchesBvh) {
  MS_CMU_DATA_OR_SKIP(data);
  CompareTake(data, "35", "35_01");
}

}  // namespace
}  // namespace motionsearch
