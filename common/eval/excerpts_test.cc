#include "common/eval/excerpts.h"

#include <cmath>
#include <set>

#include "common/motion/rotation.h"
#include "gtest/gtest.h"

namespace motionsearch {
namespace {

EvalTake Take(const std::string& id, double fps, int frames, bool cmu31 = true) {
  EvalTake t;
  t.id = id;
  t.fps = fps;
  t.num_frames = frames;
  t.cmu31 = cmu31;
  return t;
}

std::vector<EvalTake> Takes() {
  return {Take("01_01", 120, 1201),         // 10 s: long enough
          Take("01_02", 120, 1200),         // just under 10 s
          Take("02_01", 60, 3000),          // 50 s
          Take("03_01", 120, 5000, false),  // not CMU31
          Take("04_01", 120, 2400)};
}

TEST(DrawExcerptsTest, TwoToFiveSecondsInsideEveryLongCmu31Take) {
  ExcerptPlan plan;
  plan.per_take = 3;
  const std::vector<EvalTake> takes = Takes();
  const std::vector<Excerpt> excerpts = DrawExcerpts(takes, plan);
  ASSERT_EQ(excerpts.size(), 9u);
  std::multiset<int> sources;
  for (const Excerpt& e : excerpts) {
    sources.insert(e.take);
    const EvalTake& t = takes[e.take];
    EXPECT_GE(e.frames.begin, 0);
    EXPECT_LE(e.frames.end, t.num_frames);
    const double seconds = (e.frames.end - e.frames.begin - 1) / t.fps;
    EXPECT_GE(seconds, 2 - 0.5 / t.fps);
    EXPECT_LE(seconds, 5 + 0.5 / t.fps);
  }
  EXPECT_EQ(sources, (std::multiset<int>{0, 0, 0, 2, 2, 2, 4, 4, 4}));
}

TEST(DrawExcerptsTest, ReproducibleAndOwnedByEachTake) {
  const ExcerptPlan plan;
  const std::vector<EvalTake> takes = Takes();
  const std::vector<Excerpt> a = DrawExcerpts(takes, plan);
  const std::vector<Excerpt> b = DrawExcerpts(takes, plan);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i].frames, b[i].frames);
  // Without the first take, the others' excerpts stay where they were.
  const std::vector<EvalTake> fewer(takes.begin() + 1, takes.end());
  const std::vector<Excerpt> c = DrawExcerpts(fewer, plan);
  ASSERT_EQ(c.size() + 2, a.size());
  for (size_t i = 0; i < c.size(); ++i) {
    EXPECT_EQ(c[i].take + 1, a[i + 2].take);
    EXPECT_EQ(c[i].frames, a[i + 2].frames);
  }
  // Another seed, other excerpts.
  ExcerptPlan other = plan;
  other.seed = 2;
  const std::vector<Excerpt> d = DrawExcerpts(takes, other);
  int same = 0;
  for (size_t i = 0; i < a.size(); ++i) same += a[i].frames == d[i].frames;
  EXPECT_LT(same, static_cast<int>(a.size()));
}

TEST(DrawExcerptsTest, NoneWhenAskedForNone) {
  ExcerptPlan plan;
  plan.per_take = 0;
  EXPECT_TRUE(DrawExcerpts(Takes(), plan).empty());
}

TEST(FrameIouTest, OverlapOverUnion) {
  EXPECT_DOUBLE_EQ(FrameIou({0, 10}, {0, 10}), 1);
  EXPECT_DOUBLE_EQ(FrameIou({0, 10}, {5, 15}), 5.0 / 15);
  EXPECT_DOUBLE_EQ(FrameIou({0, 10}, {2, 4}), 0.2);
  EXPECT_DOUBLE_EQ(FrameIou({0, 10}, {10, 20}), 0);
  EXPECT_DOUBLE_EQ(FrameIou({0, 0}, {0, 0}), 0);
}

// One root joint turning about Y at `degrees_per_frame` and moving along X.
Motion Turner(int frames, double fps, double degrees_per_frame) {
  Joint root;
  root.name = "root";
  Motion m = MakeRestMotion(*Skeleton::Create({root}), frames, fps);
  for (int f = 0; f < frames; ++f) {
    m.rotations[f] = AxisRotation(1, f * degrees_per_frame * M_PI / 180);
    m.translations[f] = Eigen::Vector3d(f, 0, 0);
  }
  return m;
}

TEST(SliceFramesTest, KeepsTheFramesOfTheRange) {
  const Motion m = Turner(20, 30, 3);
  const Motion s = SliceFrames(m, 5, 12);
  EXPECT_EQ(s.num_frames, 7);
  EXPECT_EQ(s.fps, 30);
  EXPECT_EQ(s.rotations.size(), 7u);
  for (int f = 0; f < 7; ++f) {
    EXPECT_TRUE(s.rotation(f, 0).isApprox(m.rotation(f + 5, 0)));
    EXPECT_EQ(s.translation(f, 0).x(), f + 5);
  }
}

TEST(ChangeTempoTest, SlowerHasMoreFramesOnTheSameCurve) {
  const Motion m = Turner(31, 30, 4);  // 1 s, 120 degrees
  const Motion slow = ChangeTempo(m, 0.5);
  EXPECT_EQ(slow.fps, 30);
  EXPECT_EQ(slow.num_frames, 61);  // 2 s
  for (int k = 0; k < slow.num_frames; ++k) {
    EXPECT_NEAR(slow.translation(k, 0).x(), k / 2.0, 1e-9);
    EXPECT_TRUE(slow.rotation(k, 0).isApprox(AxisRotation(1, k * 2 * M_PI / 180), 1e-9)) << k;
  }
  const Motion fast = ChangeTempo(m, 2);
  EXPECT_EQ(fast.num_frames, 16);
  EXPECT_NEAR(fast.translation(15, 0).x(), 30, 1e-9);
  EXPECT_EQ(ChangeTempo(m, 0.75).num_frames, 41);  // 1 / 0.75 s at 30 fps
}

}  // namespace
}  // namespace motionsearch
