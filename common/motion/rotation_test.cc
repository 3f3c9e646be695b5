#include "common/motion/rotation.h"

#include <cmath>
#include <numbers>
#include <random>

#include "gtest/gtest.h"

namespace motionsearch {
namespace {

constexpr double kPi = std::numbers::pi;

TEST(RotationTest, EulerComposesLeftToRight) {
  // ZYX: R = Rz * Ry * Rx, so a vector is turned about X first.
  const Eigen::Quaterniond q = EulerToQuaternion({2, 1, 0}, Eigen::Vector3d(90, 0, 90));
  // Rx(90) takes +Y to +Z; Rz(90) leaves +Z alone.
  EXPECT_TRUE((q * Eigen::Vector3d::UnitY()).isApprox(Eigen::Vector3d::UnitZ(), 1e-12));
  // Rx(90) leaves +X; Rz(90) takes it to +Y.
  EXPECT_TRUE((q * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d::UnitY(), 1e-12));
}

TEST(RotationTest, EulerRoundTripsForEveryOrder) {
  const std::array<std::array<int, 3>, 6> orders = {{{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}}};
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> angle(-179, 179), middle(-89, 89);
  for (const auto& order : orders) {
    for (int i = 0; i < 200; ++i) {
      const Eigen::Vector3d e(angle(rng), middle(rng), angle(rng));
      const Eigen::Quaterniond q = EulerToQuaternion(order, e);
      const Eigen::Vector3d back = QuaternionToEuler(order, q);
      EXPECT_LT(AngleBetween(q, EulerToQuaternion(order, back)), 1e-9);
      EXPECT_TRUE(back.isApprox(e, 1e-7)) << back.transpose() << " vs " << e.transpose();
    }
  }
}

TEST(RotationTest, EulerAtGimbalLockStillRoundTripsTheRotation) {
  const Eigen::Quaterniond q = EulerToQuaternion({2, 1, 0}, Eigen::Vector3d(30, 90, 20));
  EXPECT_LT(AngleBetween(q, EulerToQuaternion({2, 1, 0}, QuaternionToEuler({2, 1, 0}, q))), 1e-6);
}

TEST(RotationTest, RemoveHeadingDropsYawKeepsTilt) {
  const Eigen::Quaterniond tilt = AxisRotation(0, 0.3) * AxisRotation(2, -0.2);
  for (double yaw : {0.0, 1.0, -2.5, 3.1}) {
    const Eigen::Quaterniond q = AxisRotation(1, yaw) * tilt;
    const Eigen::Quaterniond r = RemoveHeading(q);
    // The same for every heading...
    EXPECT_LT(AngleBetween(r, RemoveHeading(tilt)), 1e-9) << yaw;
    // ...and with no yaw left: the result turns nothing about +Y.
    EXPECT_NEAR(r.y(), 0.0, 1e-12);
  }
}

TEST(RotationTest, RemoveHeadingOfUpsideDownKeepsRotation) {
  const Eigen::Quaterniond flip = AxisRotation(0, kPi);
  EXPECT_LT(AngleBetween(RemoveHeading(flip), flip), 1e-9);
}

TEST(RotationTest, AngleBetweenIgnoresQuaternionSign) {
  const Eigen::Quaterniond a = AxisRotation(1, 0.5);
  Eigen::Quaterniond b = a;
  b.coeffs() *= -1;
  EXPECT_NEAR(AngleBetween(a, b), 0, 1e-7);
  EXPECT_NEAR(AngleBetween(a, Eigen::Quaterniond::Identity()), 0.5, 1e-12);
}

}  // namespace
}  // namespace motionsearch
