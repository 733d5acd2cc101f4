#include "core/rigid.h"

namespace sinew {

Eigen::Vector3d RotationToAxisAngle(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  Eigen::Vector3d v = aa.axis() * aa.angle();
  if (!v.allFinite()) v.setZero();
  return v;
}

Rigid3d Rigid3d::FromVector6(const double* v) {
  return FromAxisAngle(Eigen::Vector3d(v[0], v[1], v[2]), Eigen::Vector3d(v[3], v[4], v[5]));
}

void Rigid3d::ToVector6(double* v) const {
  const Eigen::Vector3d aa = RotationToAxisAngle(rotation);
  for (int i = 0; i < 3; ++i) {
    v[i] = aa[i];
    v[3 + i] = translation[i];
  }
}

Eigen::MatrixX3d Rigid3d::Apply(const Eigen::MatrixX3d& points) const {
  Eigen::MatrixX3d out = points * rotation.transpose();
  out.rowwise() += translation.transpose();
  return out;
}

Eigen::Matrix<double, 3, 4> Rigid3d::Matrix3x4() const {
  Eigen::Matrix<double, 3, 4> m;
  m.leftCols<3>() = rotation;
  m.col(3) = translation;
  return m;
}

double RotationAngleBetween(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle();
}

}  // namespace sinew
