#include "common/motion/rotation.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace motionsearch {
namespace {
constexpr double kDegToRad = std::numbers::pi / 180.0;
constexpr double kRadToDeg = 180.0 / std::numbers::pi;
}  // namespace

Eigen::Quaterniond AxisRotation(int axis, double radians) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(radians, Eigen::Vector3d::Unit(axis)));
}

Eigen::Quaterniond EulerToQuaternion(const std::array<int, 3>& axes, const Eigen::Vector3d& degrees) {
  return AxisRotation(axes[0], degrees[0] * kDegToRad) * AxisRotation(axes[1], degrees[1] * kDegToRad) *
         AxisRotation(axes[2], degrees[2] * kDegToRad);
}

Eigen::Vector3d QuaternionToEuler(const std::array<int, 3>& axes, const Eigen::Quaterniond& q) {
  // R = Ra(x)·Rb(y)·Rc(z) for axes (a, b, c). With sign s of the permutation,
  // R(a,c) = s·sin(y); the other two angles follow from the first row / last column.
  const Eigen::Matrix3d m = q.normalized().toRotationMatrix();
  const int a = axes[0], b = axes[1], c = axes[2];
  const double s = ((b - a + 3) % 3 == 1) ? 1.0 : -1.0;  // even permutation of XYZ
  const double sy = std::clamp(s * m(a, c), -1.0, 1.0);
  double x, y, z;
  y = std::asin(sy);
  if (std::abs(sy) < 1.0 - 1e-12) {
    x = std::atan2(-s * m(b, c), m(c, c));
    z = std::atan2(-s * m(a, b), m(a, a));
  } else {
    // Gimbal lock: only x ± z is defined; put it all in x.
    z = 0;
    x = std::atan2(s * m(c, b), m(b, b));
  }
  return Eigen::Vector3d(x, y, z) * kRadToDeg;
}

Eigen::Quaterniond RemoveHeading(const Eigen::Quaterniond& q) {
  const double norm = std::hypot(q.w(), q.y());
  if (norm < 1e-9) return q;
  const Eigen::Quaterniond yaw(q.w() / norm, 0, q.y() / norm, 0);
  return (yaw.conjugate() * q).normalized();
}

double AngleBetween(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  // atan2 of the relative rotation's parts stays accurate for tiny angles,
  // where acos of the dot product loses half the digits.
  const Eigen::Quaterniond r = a.normalized().conjugate() * b.normalized();
  return 2.0 * std::atan2(r.vec().norm(), std::abs(r.w()));
}

}  // namespace motionsearch
