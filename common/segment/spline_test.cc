#include "common/segment/spline.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "gtest/gtest.h"

namespace motionsearch {
namespace {

// Frame i of the result of resampling n frames to `length` is at this input time.
double SampleTime(int i, int n, int length) { return (n - 1) * static_cast<double>(i) / (length - 1); }

TEST(ResampleCubicTest, ReproducesLinearAndConstantColumns) {
  const int n = 9;
  Eigen::MatrixXf in(n, 3);
  for (int i = 0; i < n; ++i) in.row(i) << 2.5f, 1.0f + 0.5f * i, -3.0f * i;
  for (int length : {2, 5, 9, 17, 40}) {
    const Eigen::MatrixXf out = ResampleCubic(in, length);
    ASSERT_EQ(out.rows(), length);
    ASSERT_EQ(out.cols(), 3);
    for (int i = 0; i < length; ++i) {
      const double t = SampleTime(i, n, length);
      EXPECT_NEAR(out(i, 0), 2.5, 1e-6) << length << " " << i;
      EXPECT_NEAR(out(i, 1), 1.0 + 0.5 * t, 1e-5) << length << " " << i;
      EXPECT_NEAR(out(i, 2), -3.0 * t, 1e-5) << length << " " << i;
    }
  }
}

TEST(ResampleCubicTest, SameLengthReturnsTheSamples) {
  const int n = 12;
  Eigen::MatrixXf in(n, 2);
  for (int i = 0; i < n; ++i) in.row(i) << std::sin(0.9f * i) * 3.0f, static_cast<float>((i * 7) % 5);
  const Eigen::MatrixXf out = ResampleCubic(in, n);
  for (int i = 0; i < n; ++i) {
    EXPECT_NEAR(out(i, 0), in(i, 0), 1e-5);
    EXPECT_NEAR(out(i, 1), in(i, 1), 1e-5);
  }
}

TEST(ResampleCubicTest, UpsamplingFollowsASmoothFunction) {
  // sin over one period sampled at 21 points; natural end conditions hold for
  // sin at 0 and 2 pi (its second derivative is 0 there).
  const int n = 21;
  const double dt = 2 * std::numbers::pi / (n - 1);
  Eigen::MatrixXf in(n, 1);
  for (int i = 0; i < n; ++i) in(i, 0) = static_cast<float>(std::sin(i * dt));
  const int length = 201;
  const Eigen::MatrixXf out = ResampleCubic(in, length);
  double worst = 0;
  for (int i = 0; i < length; ++i) {
    worst = std::max(worst, std::abs(out(i, 0) - std::sin(SampleTime(i, n, length) * dt)));
  }
  EXPECT_LT(worst, 2e-4);  // linear interpolation would err by up to dt^2 / 8 ~ 1.2e-2
}

TEST(ResampleCubicTest, SecondDerivativeVanishesAtTheEnds) {
  // A parabola (second derivative 2): the natural spline must still be straight at the ends.
  const int n = 8;
  Eigen::MatrixXf in(n, 1);
  for (int i = 0; i < n; ++i) in(i, 0) = static_cast<float>(i * i);
  const int per_frame = 20;
  const double h = 1.0 / per_frame;
  const int length = (n - 1) * per_frame + 1;
  const Eigen::MatrixXf out = ResampleCubic(in, length);
  // The central second difference is exact for a cubic, and the spline's
  // second derivative is linear within an interval: extrapolate it to the end.
  const auto second = [&](int i) { return (out(i + 1, 0) - 2.0 * out(i, 0) + out(i - 1, 0)) / (h * h); };
  EXPECT_NEAR(2 * second(1) - second(2), 0.0, 0.05);
  EXPECT_NEAR(2 * second(length - 2) - second(length - 3), 0.0, 0.05);
  // Away from the ends it follows the parabola's curvature.
  EXPECT_NEAR(second(length / 2), 2.0, 0.15);
}

TEST(ResampleCubicTest, OneFrameIsRepeated) {
  Eigen::MatrixXf in(1, 3);
  in << 1.0f, -2.0f, 0.5f;
  const Eigen::MatrixXf out = ResampleCubic(in, 5);
  ASSERT_EQ(out.rows(), 5);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(out.row(i), in.row(0));
  EXPECT_EQ(ResampleCubic(in, 1), in);
}

TEST(ResampleCubicTest, TwoFramesAreInterpolatedLinearly) {
  Eigen::MatrixXf in(2, 2);
  in << 0.0f, 4.0f, 3.0f, -2.0f;
  const Eigen::MatrixXf out = ResampleCubic(in, 4);
  for (int i = 0; i < 4; ++i) {
    const double t = i / 3.0;
    EXPECT_NEAR(out(i, 0), 3.0 * t, 1e-6);
    EXPECT_NEAR(out(i, 1), 4.0 - 6.0 * t, 1e-6);
  }
}

TEST(ResampleCubicTest, LengthOneGivesTheMiddle) {
  Eigen::MatrixXf odd(5, 1);
  odd << 0.0f, 1.0f, 7.0f, 2.0f, 3.0f;
  EXPECT_NEAR(ResampleCubic(odd, 1)(0, 0), 7.0, 1e-6);  // the middle is a sample
  Eigen::MatrixXf two(2, 1);
  two << 2.0f, 6.0f;
  EXPECT_NEAR(ResampleCubic(two, 1)(0, 0), 4.0, 1e-6);
}

TEST(ResampleCubicTest, ColumnsAreIndependent) {
  const int n = 10;
  Eigen::MatrixXf in(n, 2);
  for (int i = 0; i < n; ++i) in.row(i) << std::cos(0.7f * i), static_cast<float>(i % 3);
  const Eigen::MatrixXf both = ResampleCubic(in, 23);
  EXPECT_TRUE(both.col(0).isApprox(ResampleCubic(in.col(0), 23)));
  EXPECT_TRUE(both.col(1).isApprox(ResampleCubic(in.col(1), 23)));
}

}  // namespace
}  // namespace motionsearch
