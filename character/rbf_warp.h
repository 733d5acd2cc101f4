#pragma once
// A radial-basis space warp (Orvalho et al. 2008's cage correspondence, issue 25): the smooth
// map f: R³ → R³ through source points p_k onto target points q_k,
//   f(x) = A x + b + Σ_k w_k |x − p_k|            (biharmonic kernel φ(r) = r, affine part)
// with Σ_k w_k = 0 and Σ_k w_k p_kᵀ = 0, so f is exact on the points (up to `regularisation`,
// mm, added to the kernel's diagonal) and an affine map is reproduced exactly.

#include <Eigen/Core>
#include <vector>

namespace sinew {

class RbfWarp {
 public:
  RbfWarp() = default;
  // source, target: K x 3 (K ≥ 4, not coplanar). Throws InputError on sizes or a singular system.
  RbfWarp(const Eigen::MatrixX3d& source, const Eigen::MatrixX3d& target, double regularisation = 0.0);
  Eigen::Vector3d Apply(const Eigen::Vector3d& x) const;
  // ∂f/∂x at x (analytic).
  Eigen::Matrix3d Jacobian(const Eigen::Vector3d& x) const;
  int size() const { return int(centres_.rows()); }

 private:
  Eigen::MatrixX3d centres_;
  Eigen::MatrixX3d weights_;   // K x 3
  Eigen::Matrix3d linear_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d offset_ = Eigen::Vector3d::Zero();
};

// Farthest-point sample of `count` rows of V among `candidates` (all rows when empty), starting
// from `seeds` (kept first): ids into V.
std::vector<int> FarthestPointSample(const Eigen::MatrixX3d& V, const std::vector<int>& candidates, int count,
                                     const std::vector<int>& seeds = {});

}  // namespace sinew
