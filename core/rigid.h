#pragma once
// Rotations and rigid transforms. A rigid transform applies as x_in_b = R * x_in_a + t and is
// named target_from_source (cam_from_rig, head_from_rig). Files store rotations as axis-angle.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

namespace sinew {

// Axis-angle (radians, vector of length = angle) to a rotation matrix. Templated so Ceres jets
// pass through; smooth at zero (Taylor expansion below 1e-8 rad... squared norm).
template <typename T>
Eigen::Matrix<T, 3, 3> AxisAngleToRotation(const Eigen::Matrix<T, 3, 1>& aa) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  const T theta2 = aa.squaredNorm();
  Eigen::Matrix<T, 3, 3> K;
  K << T(0), -aa.z(), aa.y(), aa.z(), T(0), -aa.x(), -aa.y(), aa.x(), T(0);
  Eigen::Matrix<T, 3, 3> R = Eigen::Matrix<T, 3, 3>::Identity();
  if (theta2 > T(1e-16)) {
    const T theta = sqrt(theta2);
    R += (sin(theta) / theta) * K + ((T(1) - cos(theta)) / theta2) * (K * K);
  } else {
    R += K + T(0.5) * (K * K);
  }
  return R;
}

// Rotation matrix to axis-angle (angle in [0, pi]).
Eigen::Vector3d RotationToAxisAngle(const Eigen::Matrix3d& R);

// Rotation about +Y by `yaw` then about +X by `pitch` (eye convention: yaw > 0 looks towards +X,
// pitch > 0 looks up, +Y). Templated for autodiff.
template <typename T>
Eigen::Matrix<T, 3, 3> YawPitchToRotation(const T& yaw, const T& pitch) {
  using std::cos;
  using std::sin;
  Eigen::Matrix<T, 3, 3> Ry, Rx;
  Ry << cos(yaw), T(0), sin(yaw), T(0), T(1), T(0), -sin(yaw), T(0), cos(yaw);
  // Positive pitch turns +Z towards +Y: rotation about X by -pitch.
  Rx << T(1), T(0), T(0), T(0), cos(pitch), sin(pitch), T(0), -sin(pitch), cos(pitch);
  return Ry * Rx;
}

struct Rigid3d {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3d() = default;
  Rigid3d(const Eigen::Matrix3d& r, const Eigen::Vector3d& t) : rotation(r), translation(t) {}
  static Rigid3d FromAxisAngle(const Eigen::Vector3d& aa, const Eigen::Vector3d& t) {
    return Rigid3d(AxisAngleToRotation<double>(aa), t);
  }
  // [axis-angle(3), translation(3)].
  static Rigid3d FromVector6(const double* v);
  void ToVector6(double* v) const;

  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const { return rotation * x + translation; }
  Rigid3d operator*(const Rigid3d& o) const {
    return Rigid3d(rotation * o.rotation, rotation * o.translation + translation);
  }
  Rigid3d Inverse() const {
    return Rigid3d(rotation.transpose(), -(rotation.transpose() * translation));
  }
  // Applies to every row of a #V x 3 matrix.
  Eigen::MatrixX3d Apply(const Eigen::MatrixX3d& points) const;
  Eigen::Matrix<double, 3, 4> Matrix3x4() const;
};

// Rotation angle between two rotations, radians.
double RotationAngleBetween(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b);

}  // namespace sinew
