#include "character/rbf_warp.h"

#include <Eigen/LU>
#include <algorithm>
#include <limits>

#include "core/error.h"

namespace sinew {

RbfWarp::RbfWarp(const Eigen::MatrixX3d& source, const Eigen::MatrixX3d& target, double regularisation)
    : centres_(source) {
  const int k = int(source.rows());
  if (k < 4 || target.rows() != k) {
    SINEW_THROW_INPUT() << "RBF warp: expected at least 4 source points and as many targets, got " << k << " and "
                        << target.rows();
  }
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(k + 4, k + 4);
  for (int i = 0; i < k; ++i) {
    for (int j = 0; j < k; ++j) M(i, j) = (source.row(i) - source.row(j)).norm();
    M(i, i) += regularisation;
    M(i, k) = 1.0;
    M.block<1, 3>(i, k + 1) = source.row(i);
    M(k, i) = 1.0;
    M.block<3, 1>(k + 1, i) = source.row(i).transpose();
  }
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(k + 4, 3);
  rhs.topRows(k) = target;
  const Eigen::PartialPivLU<Eigen::MatrixXd> lu(M);
  const Eigen::MatrixXd x = lu.solve(rhs);
  if (!x.allFinite() || (M * x - rhs).norm() > 1e-6 * (1.0 + rhs.norm())) {
    SINEW_THROW_INPUT() << "RBF warp: singular system (repeated or coplanar correspondence points?)";
  }
  weights_ = x.topRows(k);
  offset_ = x.row(k).transpose();
  linear_ = x.bottomRows(3).transpose();
}

Eigen::Vector3d RbfWarp::Apply(const Eigen::Vector3d& x) const {
  Eigen::Vector3d y = linear_ * x + offset_;
  for (int i = 0; i < centres_.rows(); ++i) {
    y += (x - centres_.row(i).transpose()).norm() * weights_.row(i).transpose();
  }
  return y;
}

Eigen::Matrix3d RbfWarp::Jacobian(const Eigen::Vector3d& x) const {
  Eigen::Matrix3d J = linear_;
  for (int i = 0; i < centres_.rows(); ++i) {
    const Eigen::Vector3d d = x - centres_.row(i).transpose();
    const double r = d.norm();
    if (r > 1e-12) J += weights_.row(i).transpose() * (d / r).transpose();
  }
  return J;
}

std::vector<int> FarthestPointSample(const Eigen::MatrixX3d& V, const std::vector<int>& candidates, int count,
                                     const std::vector<int>& seeds) {
  std::vector<int> pool = candidates;
  if (pool.empty()) {
    pool.resize(V.rows());
    for (int i = 0; i < V.rows(); ++i) pool[i] = i;
  }
  std::vector<int> out = seeds;
  if (pool.empty()) return out;
  std::vector<double> d(pool.size(), std::numeric_limits<double>::infinity());
  auto update = [&](int id) {
    for (size_t i = 0; i < pool.size(); ++i) d[i] = std::min(d[i], (V.row(pool[i]) - V.row(id)).squaredNorm());
  };
  for (int s : out) update(s);
  if (out.empty()) {
    out.push_back(pool[0]);
    update(pool[0]);
  }
  while (int(out.size()) < count + int(seeds.size()) && int(out.size()) < int(pool.size() + seeds.size())) {
    const size_t best = size_t(std::max_element(d.begin(), d.end()) - d.begin());
    if (!(d[best] > 0)) break;
    out.push_back(pool[best]);
    update(pool[best]);
  }
  return out;
}

}  // namespace sinew
