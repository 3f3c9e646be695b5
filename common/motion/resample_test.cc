#include "common/motion/resample.h"

#include <cmath>

#include "common/motion/rotation.h"
#include "gtest/gtest.h"

namespace motionsearch {
namespace {

// One root joint spinning about Y at a constant rate, past 180 degrees.
Motion Spinner(int frames, double fps, double degrees_per_second) {
  Joint root;
  root.name = "root";
  Motion m = MakeRestMotion(*Skeleton::Create({root}), frames, fps);
  for (int f = 0; f < frames; ++f) {
    const double t = f / fps;
    m.rotations[f] = AxisRotation(1, t * degrees_per_second * M_PI / 180);
    m.translations[f] = Eigen::Vector3d(t, 0, 0);
  }
  return m;
}

TEST(ResampleTest, FrameCountCoversTheDuration) {
  const Motion m = Spinner(121, 120, 90);  // 1 s
  EXPECT_EQ(Resample(m, 30).num_frames, 31);
  EXPECT_EQ(Resample(m, 60).num_frames, 61);
  EXPECT_EQ(Resample(m, 120).num_frames, 121);
  EXPECT_EQ(Resample(Spinner(122, 120, 90), 30).num_frames, 31);  // a partial last interval is dropped
}

TEST(ResampleTest, SlerpFollowsTheRotationThroughWrapAround) {
  // 300 deg/s sampled at 10 fps is 30 degrees a frame; upsampled to 40 fps every
  // frame must sit exactly on the constant-rate curve, including past 180 degrees,
  // where per-Euler-angle interpolation would jump.
  const Motion coarse = Spinner(11, 10, 300);
  const Motion fine = Resample(coarse, 40);
  ASSERT_EQ(fine.num_frames, 41);
  for (int k = 0; k < fine.num_frames; ++k) {
    const double t = k / 40.0;
    EXPECT_LT(AngleBetween(fine.rotation(k, 0), AxisRotation(1, t * 300 * M_PI / 180)), 1e-9) << k;
    EXPECT_NEAR(fine.translation(k, 0).x(), t, 1e-12);
  }
}

TEST(ResampleTest, DownsamplingKeepsTheSourceFrames) {
  const Motion m = Spinner(241, 120, 45);
  const Motion down = Resample(m, 30);
  for (int k = 0; k < down.num_frames; ++k) {
    EXPECT_LT(AngleBetween(down.rotation(k, 0), m.rotation(4 * k, 0)), 1e-9);
  }
  EXPECT_EQ(down.fps, 30);
}

}  // namespace
}  // namespace motionsearch
