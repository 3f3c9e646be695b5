// Rotation helpers shared by the readers, the writers and the features.
// Angles in degrees where a name says so, radians otherwise. Pure functions.
#ifndef MOTIONSEARCH_COMMON_MOTION_ROTATION_H_
#define MOTIONSEARCH_COMMON_MOTION_ROTATION_H_

#include <array>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace motionsearch {

// Axis 0, 1, 2 = X, Y, Z. Rotation of `radians` about that axis.
Eigen::Quaterniond AxisRotation(int axis, double radians);

// Composes per-axis rotations in the order given, as BVH and ASF both mean
// it: angles listed left to right multiply left to right, R = R[0]·R[1]·R[2]
// (so with column vectors the last-listed axis is applied first).
Eigen::Quaterniond EulerToQuaternion(const std::array<int, 3>& axes, const Eigen::Vector3d& degrees);

// The inverse of EulerToQuaternion for a proper (all-distinct) axis order.
// Returns degrees in the same order; at gimbal lock the last angle is 0.
Eigen::Vector3d QuaternionToEuler(const std::array<int, 3>& axes, const Eigen::Quaterniond& q);

// Splits q = yaw · tilt, where yaw turns about the world up axis (+Y) and
// tilt about a horizontal axis, and returns tilt. Undefined heading (the body
// upside down, w and the y component both ~0) keeps q whole.
Eigen::Quaterniond RemoveHeading(const Eigen::Quaterniond& q);

// Shortest-arc geodesic angle between two rotations, in radians [0, pi].
double AngleBetween(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_MOTION_ROTATION_H_
