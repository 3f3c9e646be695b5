#include "tools/synth/synthetic_takes.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <set>
#include <sstream>

#include "absl/strings/str_split.h"
#include "common/import/bvh_reader.h"
#include "common/import/bvh_writer.h"
#include "common/motion/rotation.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace motionsearch::synth {
namespace {

using ::testing::ElementsAreArray;
using ::testing::HasSubstr;

constexpr double kRadToDeg = 180 / std::numbers::pi;

const std::vector<std::string> kCmu31Names = {
    "Hips",           "LHipJoint",      "LeftUpLeg",    "LeftLeg",     "LeftFoot",     "LeftToeBase",
    "RHipJoint",      "RightUpLeg",     "RightLeg",     "RightFoot",   "RightToeBase", "LowerBack",
    "Spine",          "Spine1",         "Neck",         "Neck1",       "Head",         "LeftShoulder",
    "LeftArm",        "LeftForeArm",    "LeftHand",     "LeftFingerBase", "LeftHandIndex1", "LThumb",
    "RightShoulder",  "RightArm",       "RightForeArm", "RightHand",   "RightFingerBase", "RightHandIndex1",
    "RThumb"};

std::vector<std::string> Names(const Skeleton& s) {
  std::vector<std::string> names;
  for (const Joint& j : s.joints()) names.push_back(j.name);
  return names;
}

std::string ParentName(const Skeleton& s, int j) {
  return s.joint(j).parent < 0 ? "" : s.joint(s.joint(j).parent).name;
}

TakeParams Params(const std::string& name, uint64_t seed, double fps = 120) {
  absl::StatusOr<TakeParams> p = SampleTakeParams(name, seed, fps);
  EXPECT_TRUE(p.ok()) << p.status();
  return p.ok() ? *p : TakeParams();
}

Motion Take(const std::string& name, uint64_t seed, double fps = 120) {
  absl::StatusOr<Motion> m = GenerateTake(Params(name, seed, fps));
  EXPECT_TRUE(m.ok()) << m.status();
  return m.ok() ? *std::move(m) : Motion();
}

// A take as a reader sees it: written, then parsed back.
Motion RoundTrip(const Motion& m) {
  absl::StatusOr<Motion> back = ParseBvh(WriteBvh(m, 4), m.id + ".bvh");
  EXPECT_TRUE(back.ok()) << back.status();
  return back.ok() ? *std::move(back) : Motion();
}

// ---------------------------------------------------------------------------
// The skeleton.

TEST(Cmu31SkeletonTest, HasTheCmuJointsChannelsAndEndSites) {
  const Skeleton s = Cmu31Skeleton();
  EXPECT_THAT(Names(s), ElementsAreArray(kCmu31Names));
  EXPECT_EQ(ParentName(s, s.FindJoint("LeftUpLeg")), "LHipJoint");
  EXPECT_EQ(ParentName(s, s.FindJoint("Neck")), "Spine1");
  EXPECT_EQ(ParentName(s, s.FindJoint("RightShoulder")), "Spine1");
  EXPECT_EQ(ParentName(s, s.FindJoint("RThumb")), "RightHand");
  EXPECT_EQ(s.num_channels(), 96);
  std::set<std::string> end_sites;
  for (const Joint& j : s.joints()) {
    if (j.end_site) end_sites.insert(j.name);
  }
  EXPECT_EQ(end_sites, (std::set<std::string>{"LeftToeBase", "RightToeBase", "Head", "LeftHandIndex1", "LThumb",
                                              "RightHandIndex1", "RThumb"}));
}

TEST(Cmu31SkeletonTest, RestIsATPoseWithHipsAbout17UnitsUp) {
  const Skeleton s = Cmu31Skeleton();
  std::vector<Eigen::Vector3d> p;
  std::vector<Eigen::Quaterniond> q;
  ForwardKinematics(MakeRestMotion(s, 1, 120), 0, &p, &q);
  double lowest = 0;
  for (const Eigen::Vector3d& v : p) lowest = std::min(lowest, v.y());
  EXPECT_NEAR(-lowest, 17, 1);
  // Arms straight out to the sides at shoulder height, left at +X.
  for (const char* side : {"Left", "Right"}) {
    const Eigen::Vector3d arm = p[s.FindJoint(std::string(side) + "Arm")];
    const Eigen::Vector3d wrist = p[s.FindJoint(std::string(side) + "Hand")];
    EXPECT_NEAR(wrist.y(), arm.y(), 1e-9) << side;
    EXPECT_GT(std::abs(wrist.x()), std::abs(arm.x()) + 8) << side;
  }
  EXPECT_GT(p[s.FindJoint("LeftHand")].x(), 0);
  EXPECT_GT(p[s.FindJoint("Head")].y() - lowest, 25);
}

// Same names, parents, channels and End Sites as a real CMU31 file.
TEST(Cmu31SkeletonTest, MatchesTheTopologyOfTheCmuFiles) {
  MS_CMU_DATA_OR_SKIP(dir);
  absl::StatusOr<Motion> cmu = ReadBvhFile(dir + "/01_01.bvh");
  ASSERT_TRUE(cmu.ok()) << cmu.status();
  const Skeleton ours = Cmu31Skeleton();
  ASSERT_EQ(Names(cmu->skeleton), Names(ours));
  for (int j = 0; j < ours.num_joints(); ++j) {
    EXPECT_EQ(ParentName(cmu->skeleton, j), ParentName(ours, j)) << ours.joint(j).name;
    EXPECT_EQ(cmu->skeleton.joint(j).channels, ours.joint(j).channels) << ours.joint(j).name;
    EXPECT_EQ(cmu->skeleton.joint(j).end_site.has_value(), ours.joint(j).end_site.has_value()) << ours.joint(j).name;
  }
}

// ---------------------------------------------------------------------------
// Determinism and parameters.

TEST(SyntheticTakesTest, SameSeedGivesIdenticalBytesAndOtherSeedsDiffer) {
  for (const std::string& name : SyntheticClassNames()) {
    const std::string a = WriteBvh(Take(name, 42), 4);
    EXPECT_EQ(a, WriteBvh(Take(name, 42), 4)) << name;
    EXPECT_NE(a, WriteBvh(Take(name, 43), 4)) << name;
  }
}

TEST(SyntheticTakesTest, TakeSeedsAreDistinctPerClassAndIndex) {
  std::set<uint64_t> seeds;
  for (const std::string& name : SyntheticClassNames()) {
    for (int i = 1; i <= 20; ++i) seeds.insert(TakeSeed(1, name, i));
  }
  EXPECT_EQ(seeds.size(), 20 * SyntheticClassNames().size());
  EXPECT_NE(TakeSeed(1, "walk", 1), TakeSeed(2, "walk", 1));
}

TEST(SyntheticTakesTest, ParametersVaryAcrossTakesOfAClass) {
  for (const std::string& name : SyntheticClassNames()) {
    std::set<double> frequency, size, phase, start, heading, duration;
    std::set<bool> lead;
    constexpr int kTakes = 12;
    for (int i = 1; i <= kTakes; ++i) {
      const TakeParams p = Params(name, TakeSeed(7, name, i));
      frequency.insert(p.frequency_hz);
      size.insert(p.size);
      phase.insert(p.phase);
      start.insert(p.start_s);
      heading.insert(p.heading_deg);
      duration.insert(p.duration_s());
      lead.insert(p.lead_right);
      EXPECT_GE(p.duration_s(), 3) << name;
      EXPECT_LE(p.duration_s(), 10.01) << name;
      EXPECT_GE(p.warp_depth, 0) << name;
      EXPECT_LT(p.warp_depth, 0.2) << name;
    }
    for (const auto* values : {&frequency, &size, &phase, &start, &heading}) {
      EXPECT_EQ(values->size(), kTakes) << name;
    }
    // Durations are whole frames, so two takes may share one; they still spread.
    EXPECT_GT(*duration.rbegin() - *duration.begin(), 1) << name;
    EXPECT_EQ(lead.size(), 2) << name;
  }
}

TEST(SyntheticTakesTest, BadInputsAreErrors) {
  EXPECT_EQ(SampleTakeParams("moonwalk", 1, 120).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(SampleTakeParams("moonwalk", 1, 120).status().message(), HasSubstr("walk, run, jump"));
  EXPECT_FALSE(SampleTakeParams("walk", 1, 0).ok());
  EXPECT_FALSE(SampleTakeParams("walk", 1, 5000).ok());
  TakeParams p = Params("walk", 1);
  p.warp_depth = 1;  // the clock would stop
  EXPECT_FALSE(GenerateTake(p).ok());
}

// ---------------------------------------------------------------------------
// What a reader sees.

TEST(SyntheticTakesTest, EveryClassWritesABvhTheReaderParses) {
  for (double fps : {120.0, 30.0}) {
    for (const std::string& name : SyntheticClassNames()) {
      const TakeParams p = Params(name, 5, fps);
      const Motion back = RoundTrip(Take(name, 5, fps));
      EXPECT_THAT(Names(back.skeleton), ElementsAreArray(kCmu31Names)) << name;
      EXPECT_EQ(back.skeleton.num_channels(), 96) << name;
      EXPECT_EQ(back.num_frames, p.num_frames) << name;
      EXPECT_EQ(back.fps, fps) << name;
    }
  }
}

// As in the CMU files, whose ASF hip-joint bones have no degrees of freedom.
TEST(SyntheticTakesTest, HipJointsNeverRotate) {
  for (const std::string& name : SyntheticClassNames()) {
    const Motion m = Take(name, 13, 30);
    for (const char* joint : {"LHipJoint", "RHipJoint"}) {
      const int j = m.skeleton.FindJoint(joint);
      for (int f = 0; f < m.num_frames; ++f) {
        ASSERT_EQ(m.rotation(f, j).coeffs(), Eigen::Quaterniond::Identity().coeffs()) << name << " " << joint;
      }
    }
  }
}

// The largest change between consecutive frames: of any joint's rotation
// (degrees) and of the root's position (units).
std::pair<double, double> LargestFrameChange(const Motion& m) {
  double turn = 0, step = 0;
  for (int f = 1; f < m.num_frames; ++f) {
    for (int j = 0; j < m.skeleton.num_joints(); ++j) {
      turn = std::max(turn, AngleBetween(m.rotation(f, j), m.rotation(f - 1, j)) * kRadToDeg);
    }
    step = std::max(step, (m.translation(f, 0) - m.translation(f - 1, 0)).norm());
  }
  return {turn, step};
}

// For smooth motion, halving the frame time halves the largest change
// between frames; a jump anywhere (a curve, the time warp, a fade, the
// noise, the grounding) would stay the same size. And nothing moves faster
// than a person can: 25° a frame at 120 fps is 3000°/s, a fast punch's elbow.
TEST(SyntheticTakesTest, MotionIsSmooth) {
  for (const std::string& name : SyntheticClassNames()) {
    const auto [turn120, step120] = LargestFrameChange(Take(name, 11, 120));
    const auto [turn500, step500] = LargestFrameChange(Take(name, 11, 500));
    const auto [turn1000, step1000] = LargestFrameChange(Take(name, 11, 1000));
    EXPECT_LT(turn1000, 0.6 * turn500) << name;
    EXPECT_LT(step1000, 0.6 * step500) << name;
    EXPECT_LT(turn120, 25) << name;
    EXPECT_LT(step120, 1) << name;  // 120 units/s, ~7 m/s
  }
}

// ---------------------------------------------------------------------------
// The labels mean something: simple measurements tell the classes apart.

struct Measures {
  double mean_knee_flexion_deg = 0;  // both knees, all frames
  double root_rise = 0;              // highest root above its rest height
  double root_drop = 0;              // lowest root below its rest height
  double path_length = 0;            // root travel on the floor
  double speed = 0;                  // path length over duration
  double highest_ankle = 0;
  double foot_reach = 0;             // furthest an ankle gets ahead of the hips, along the facing direction
  double hand_over_head = 0;         // fraction of frames with a wrist above the top of the head
  double reach = 0;                  // furthest a wrist gets ahead of the chest, along the facing direction
  double elbow_range_deg = 0;        // largest range of flexion of either elbow while fully active
};

Measures Measure(const Motion& m, const TakeParams& params) {
  const Skeleton& s = m.skeleton;
  const int knees[2] = {s.FindJoint("LeftLeg"), s.FindJoint("RightLeg")};
  const int ankles[2] = {s.FindJoint("LeftFoot"), s.FindJoint("RightFoot")};
  const int wrists[2] = {s.FindJoint("LeftHand"), s.FindJoint("RightHand")};
  const int elbows[2] = {s.FindJoint("LeftForeArm"), s.FindJoint("RightForeArm")};
  const int head = s.FindJoint("Head"), chest = s.FindJoint("Spine1");
  double elbow_min[2] = {1e9, 1e9}, elbow_max[2] = {-1e9, -1e9};
  std::vector<Eigen::Vector3d> p;
  std::vector<Eigen::Quaterniond> q;
  ForwardKinematics(MakeRestMotion(s, 1, m.fps), 0, &p, &q);
  double rest_root = 0;
  for (const Eigen::Vector3d& v : p) rest_root = std::max(rest_root, -v.y());

  Measures out;
  out.root_drop = -1e9;
  out.root_rise = -1e9;
  out.reach = -1e9;
  out.foot_reach = -1e9;
  for (int f = 0; f < m.num_frames; ++f) {
    ForwardKinematics(m, f, &p, &q);
    for (int k : knees) out.mean_knee_flexion_deg += AngleBetween(m.rotation(f, k), Eigen::Quaterniond::Identity());
    out.root_rise = std::max(out.root_rise, p[0].y() - rest_root);
    out.root_drop = std::max(out.root_drop, rest_root - p[0].y());
    if (f > 0) {
      const Eigen::Vector3d step = m.translation(f, 0) - m.translation(f - 1, 0);
      out.path_length += std::hypot(step.x(), step.z());
    }
    Eigen::Vector3d facing = q[0] * Eigen::Vector3d::UnitZ();
    facing.y() = 0;
    facing.normalize();
    const double head_top = (p[head] + q[head] * *s.joint(head).end_site).y();
    bool over = false;
    // Well inside the fades from and to standing.
    const double t = f / m.fps;
    const bool active = t > params.start_s + 1 && t < params.duration_s() - params.tail_s - 1;
    for (int i = 0; i < 2; ++i) {
      out.highest_ankle = std::max(out.highest_ankle, p[ankles[i]].y());
      out.foot_reach = std::max(out.foot_reach, (p[ankles[i]] - p[0]).dot(facing));
      over = over || p[wrists[i]].y() > head_top;
      out.reach = std::max(out.reach, (p[wrists[i]] - p[chest]).dot(facing));
      if (active) {
        const double elbow = AngleBetween(m.rotation(f, elbows[i]), Eigen::Quaterniond::Identity()) * kRadToDeg;
        elbow_min[i] = std::min(elbow_min[i], elbow);
        elbow_max[i] = std::max(elbow_max[i], elbow);
      }
    }
    out.hand_over_head += over;
  }
  out.mean_knee_flexion_deg *= kRadToDeg / (2 * m.num_frames);
  out.hand_over_head /= m.num_frames;
  out.speed = out.path_length / m.duration_seconds();
  out.elbow_range_deg = std::max(elbow_max[0] - elbow_min[0], elbow_max[1] - elbow_min[1]);
  return out;
}

// Measures of a few takes of each class, through the writer and reader.
class ClassMeasuresTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    for (const std::string& name : SyntheticClassNames()) {
      for (int i = 1; i <= 3; ++i) {
        const uint64_t seed = TakeSeed(3, name, i);
        (*measures_)[name].push_back(Measure(RoundTrip(Take(name, seed, 60)), Params(name, seed, 60)));
      }
    }
  }
  // Every take of `a` exceeds every take of `b` in `field`.
  static void ExpectAbove(const std::string& a, const std::string& b, double Measures::*field, double margin) {
    for (const Measures& x : (*measures_)[a]) {
      for (const Measures& y : (*measures_)[b]) EXPECT_GT(x.*field, y.*field + margin) << a << " vs " << b;
    }
  }
  static std::map<std::string, std::vector<Measures>>* measures_;
};
std::map<std::string, std::vector<Measures>>* ClassMeasuresTest::measures_ = new std::map<std::string, std::vector<Measures>>;

TEST_F(ClassMeasuresTest, SquatBendsTheKneesMostAndLowersTheHips) {
  for (const char* other : {"walk", "wave", "punch", "kick"}) {
    ExpectAbove("squat", other, &Measures::mean_knee_flexion_deg, 15);
    ExpectAbove("squat", other, &Measures::root_drop, 3);
  }
}

TEST_F(ClassMeasuresTest, WalkAndRunTravelAndRunIsFaster) {
  for (const char* still : {"squat", "wave", "punch", "kick"}) {
    ExpectAbove("walk", still, &Measures::path_length, 20);
    ExpectAbove("run", still, &Measures::path_length, 20);
  }
  ExpectAbove("run", "walk", &Measures::speed, 10);
}

TEST_F(ClassMeasuresTest, JumpAndRunLeaveTheGround) {
  for (const char* grounded : {"walk", "squat", "wave", "punch"}) {
    ExpectAbove("jump", grounded, &Measures::root_rise, 2);
    ExpectAbove("run", grounded, &Measures::root_rise, 0.3);
  }
}

TEST_F(ClassMeasuresTest, KickRaisesAFootHighInFront) {
  for (const char* other : {"walk", "run", "jump", "squat", "wave", "punch"}) {
    ExpectAbove("kick", other, &Measures::foot_reach, 4);
  }
  for (const char* other : {"walk", "squat", "wave", "punch"}) {
    ExpectAbove("kick", other, &Measures::highest_ankle, 1);
  }
}

TEST_F(ClassMeasuresTest, WaveHoldsAHandOverTheHead) {
  for (const char* other : {"walk", "run", "squat", "kick", "punch"}) {
    ExpectAbove("wave", other, &Measures::hand_over_head, 0.4);
  }
}

// Runs, jumps and squats also bring the hands forward; punches alone
// straighten and bend the elbows again and again.
TEST_F(ClassMeasuresTest, PunchReachesForwardWithTheElbowsSwinging) {
  for (const char* other : {"walk", "wave", "kick"}) {
    ExpectAbove("punch", other, &Measures::reach, 2);
  }
  for (const char* other : {"walk", "run", "jump", "kick", "wave", "squat"}) {
    ExpectAbove("punch", other, &Measures::elbow_range_deg, 30);
  }
}

// ---------------------------------------------------------------------------
// The set on disk.

TEST(WriteSyntheticSetTest, WritesTakesAndLabels) {
  testing::TempDir dir;
  SetOptions o;
  o.out_dir = dir.File("set");
  o.per_class = 2;
  o.seed = 9;
  o.fps = 30;
  o.classes = {"jump", "wave"};
  absl::StatusOr<std::vector<WrittenTake>> takes = WriteSyntheticSet(o);
  ASSERT_TRUE(takes.ok()) << takes.status();
  ASSERT_EQ(takes->size(), 4);
  EXPECT_EQ((*takes)[0].file, "jump_01.bvh");
  EXPECT_EQ((*takes)[3].file, "wave_02.bvh");

  const std::vector<std::string> lines = absl::StrSplit(testing::ReadFileForTest(o.out_dir + "/labels.tsv"), '\n', absl::SkipEmpty());
  ASSERT_EQ(lines.size(), 5);
  EXPECT_THAT(lines[0], HasSubstr("file\tclass\tseed\tframes\tfps\tduration_s\tfrequency_hz"));
  for (int i = 0; i < 4; ++i) {
    const WrittenTake& w = (*takes)[i];
    const std::vector<std::string> fields = absl::StrSplit(lines[i + 1], '\t');
    ASSERT_GE(fields.size(), 4);
    EXPECT_EQ(fields[0], w.file);
    EXPECT_EQ(fields[1], w.params.class_name);
    EXPECT_EQ(fields[2], std::to_string(w.params.seed));
    EXPECT_EQ(fields[2], std::to_string(TakeSeed(9, w.params.class_name, i % 2 + 1)));
    absl::StatusOr<Motion> m = ReadBvhFile(o.out_dir + "/" + w.file);
    ASSERT_TRUE(m.ok()) << m.status();
    EXPECT_EQ(m->num_frames, w.params.num_frames);
    EXPECT_EQ(m->fps, 30);
  }
}

TEST(WriteSyntheticSetTest, SameOptionsGiveIdenticalFolders) {
  testing::TempDir dir;
  SetOptions o;
  o.per_class = 1;
  o.classes = {"walk", "punch"};
  o.out_dir = dir.File("a");
  ASSERT_TRUE(WriteSyntheticSet(o).ok());
  o.out_dir = dir.File("b");
  ASSERT_TRUE(WriteSyntheticSet(o).ok());
  o.out_dir = dir.File("c");
  o.seed = 2;
  ASSERT_TRUE(WriteSyntheticSet(o).ok());
  for (const char* file : {"walk_01.bvh", "punch_01.bvh", "labels.tsv"}) {
    EXPECT_EQ(testing::ReadFileForTest(dir.File("a/") + file), testing::ReadFileForTest(dir.File("b/") + file)) << file;
    EXPECT_NE(testing::ReadFileForTest(dir.File("a/") + file), testing::ReadFileForTest(dir.File("c/") + file)) << file;
  }
}

TEST(WriteSyntheticSetTest, BadOptionsAreErrorsBeforeAnythingIsWritten) {
  testing::TempDir dir;
  SetOptions o;
  o.out_dir = dir.File("set");
  o.classes = {"walk", "tango"};
  EXPECT_THAT(WriteSyntheticSet(o).status().message(), HasSubstr("unknown class 'tango'"));
  o.classes = {"walk", "walk"};
  EXPECT_THAT(WriteSyntheticSet(o).status().message(), HasSubstr("twice"));
  o.classes = {};
  o.per_class = 0;
  EXPECT_FALSE(WriteSyntheticSet(o).ok());
  EXPECT_FALSE(std::filesystem::exists(o.out_dir));
}

}  // namespace
}  // namespace motionsearch::synth
