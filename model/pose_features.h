#pragma once
// Pose features R(θ) and pose-corrective blendshapes B_P (§5.2, DESIGN §5.2).
//
// R(θ) has 9K + 3 = 30 entries (K = 3 rotating joints):
//   [0, 9)   R_eye_left,  row-major 3x3
//   [9, 18)  R_eye_right, row-major 3x3
//   [18, 30) [R_jaw | t_jaw], row-major 3x4 (t in mm)
// with every transform joint_from_rest in head space (identity at rest), so R(θ*) is
// [I, I, I | 0] unless a rest pose says otherwise. Translations enter in mm, rotation entries are
// unitless: a ridge on P (§6) sees them at those scales.
//
//   B_P(θ) = P (R(θ) − R(θ*)),   P: 3N x 30, rows stacked x0 y0 z0 x1 … (§5.2)

#include <Eigen/Core>
#include <type_traits>
#include <vector>

#include "core/error.h"
#include "core/rigid.h"

namespace sinew {

constexpr int kNumPoseFeatures = 30;
constexpr int kPoseFeatureEyeLeft = 0;
constexpr int kPoseFeatureEyeRight = 9;
constexpr int kPoseFeatureJaw = 18;

using PoseFeatureVector = Eigen::Matrix<double, kNumPoseFeatures, 1>;

// R(θ) from the three transforms; features: 30 values.
template <typename T>
void PoseFeatures(const Eigen::Matrix<T, 3, 3>& eye_left,
                  const Eigen::Matrix<T, 3, 3>& eye_right,
                  const Eigen::Matrix<T, 3, 3>& jaw_rotation,
                  const Eigen::Matrix<T, 3, 1>& jaw_translation_mm,
                  T* features) {
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      features[kPoseFeatureEyeLeft + 3 * r + c] = eye_left(r, c);
      features[kPoseFeatureEyeRight + 3 * r + c] = eye_right(r, c);
      features[kPoseFeatureJaw + 4 * r + c] = jaw_rotation(r, c);
    }
    features[kPoseFeatureJaw + 4 * r + 3] = jaw_translation_mm(r);
  }
}

// R(θ) from pose parameters: eyes as [yaw, pitch] (rad, YawPitchToRotation) and the jaw as the
// 6-vector χ(c) = [axis-angle (rad), translation (mm)] (§5.5).
template <typename T>
void PoseFeaturesFromPose(const T* eye_left_yaw_pitch,
                          const T* eye_right_yaw_pitch,
                          const T* jaw6,
                          T* features) {
  const Eigen::Matrix<T, 3, 1> aa(jaw6[0], jaw6[1], jaw6[2]);
  const Eigen::Matrix<T, 3, 1> t(jaw6[3], jaw6[4], jaw6[5]);
  PoseFeatures<T>(YawPitchToRotation(eye_left_yaw_pitch[0], eye_left_yaw_pitch[1]),
                  YawPitchToRotation(eye_right_yaw_pitch[0], eye_right_yaw_pitch[1]),
                  AxisAngleToRotation<T>(aa), t, features);
}

inline PoseFeatureVector PoseFeaturesFromRigid(const Rigid3d& eye_left,
                                               const Rigid3d& eye_right,
                                               const Rigid3d& jaw) {
  PoseFeatureVector f;
  PoseFeatures<double>(eye_left.rotation, eye_right.rotation, jaw.rotation, jaw.translation,
                       f.data());
  return f;
}

// R(θ*) for the identity rest pose.
inline PoseFeatureVector IdentityPoseFeatures() {
  return PoseFeaturesFromRigid(Rigid3d(), Rigid3d(), Rigid3d());
}

// B_P for the vertices `vertex_ids` (all N when empty): P is 3N x 30; returns 3|ids| (or 3N),
// stacked x y z per vertex. Any scalar type for the features; for T = double it is one
// matrix-vector product, so B_P(θ*) = P · 0 = 0 exactly.
template <typename T>
Eigen::Matrix<T, Eigen::Dynamic, 1> PoseBlendshapeOffsets(const Eigen::MatrixXd& P,
                                                          const T* features,
                                                          const PoseFeatureVector& rest_features,
                                                          const std::vector<int>& vertex_ids = {}) {
  if (P.cols() != kNumPoseFeatures || P.rows() % 3 != 0) {
    SINEW_THROW_INPUT() << "pose correctives: expected P as 3N x " << kNumPoseFeatures << ", got "
                        << P.rows() << " x " << P.cols();
  }
  Eigen::Matrix<T, kNumPoseFeatures, 1> delta;
  for (int k = 0; k < kNumPoseFeatures; ++k) delta[k] = features[k] - T(rest_features[k]);
  const int num_vertices = static_cast<int>(P.rows() / 3);
  const bool all = vertex_ids.empty();
  const int count = all ? num_vertices : static_cast<int>(vertex_ids.size());
  Eigen::Matrix<T, Eigen::Dynamic, 1> out(3 * count);
  if constexpr (std::is_same_v<T, double>) {
    if (all) return P * delta;
  }
  for (int i = 0; i < count; ++i) {
    const int v = all ? i : vertex_ids[i];
    if (v < 0 || v >= num_vertices) {
      SINEW_THROW_INPUT() << "pose correctives: vertex id " << v << " out of range";
    }
    for (int a = 0; a < 3; ++a) {
      T sum = T(0.0);
      for (int k = 0; k < kNumPoseFeatures; ++k) sum += P(3 * v + a, k) * delta[k];
      out[3 * i + a] = sum;
    }
  }
  return out;
}

}  // namespace sinew
