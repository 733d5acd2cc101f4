#include "character/deformation_transfer.h"

#include <Eigen/LU>
#include <Eigen/SparseCore>
#include <cmath>

#include "core/error.h"

namespace sinew {
namespace {

// [e1, e2, e3] with e3 the scaled normal (Sumner & Popović's fourth vertex); area on request.
Eigen::Matrix3d Frame(const Eigen::MatrixX3d& V, const Eigen::Vector3i& f, double* area = nullptr) {
  const Eigen::Vector3d a = V.row(f[0]).transpose(), b = V.row(f[1]).transpose(), c = V.row(f[2]).transpose();
  const Eigen::Vector3d e1 = b - a, e2 = c - a, n = e1.cross(e2);
  const double len = n.norm();
  if (area) *area = 0.5 * len;
  Eigen::Matrix3d F;
  F.col(0) = e1;
  F.col(1) = e2;
  F.col(2) = len > 0 ? Eigen::Vector3d(n / std::sqrt(len)) : Eigen::Vector3d::Zero();
  return F;
}

}  // namespace

struct DeformationTransfer::Solver {
  Eigen::SparseMatrix<double> A;  // rows: 3 per triangle (+ anchors); cols: N + #triangles
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt;
  std::vector<double> row_weight;  // sqrt(area) per triangle
};

void DeformationTransferOptions::Check() const {
  if (!(anchor_weight > 0)) SINEW_THROW_INPUT() << "deformation transfer: anchor_weight must be > 0, got " << anchor_weight;
}

DeformationTransfer::DeformationTransfer(const Eigen::MatrixX3d& actor_rest,
                                         const Eigen::MatrixX3d& character_rest,
                                         const FaceMatrix& faces,
                                         const DeformationTransferOptions& options)
    : actor_rest_(actor_rest), character_rest_(character_rest), faces_(faces), solver_(new Solver) {
  options.Check();
  const int n = int(actor_rest.rows());
  if (character_rest.rows() != n) {
    SINEW_THROW_INPUT() << "deformation transfer: the character has " << character_rest.rows()
                        << " vertices, the actor " << n << " (the same topology is needed)";
  }
  if (n == 0 || faces.rows() == 0) SINEW_THROW_INPUT() << "deformation transfer: empty mesh";
  double area_sum = 0;
  std::vector<Eigen::Matrix3d> character_inverse;
  std::vector<double> areas;
  for (int t = 0; t < faces.rows(); ++t) {
    const Eigen::Vector3i f = faces.row(t).transpose();
    double aa = 0, ac = 0;
    const Eigen::Matrix3d Va = Frame(actor_rest, f, &aa), Vc = Frame(character_rest, f, &ac);
    if (!(aa > 1e-12 && ac > 1e-12)) continue;
    triangles_.push_back(t);
    actor_inverse_.push_back(Va.inverse());
    character_inverse.push_back(Vc.inverse());
    areas.push_back(ac);
    area_sum += ac;
  }
  const int m = int(triangles_.size());
  if (m == 0) SINEW_THROW_INPUT() << "deformation transfer: every triangle is degenerate";
  anchors_ = options.anchors;
  if (anchors_.empty()) {
    int top = 0;
    for (int v = 1; v < n; ++v) {
      if (character_rest(v, 1) > character_rest(top, 1)) top = v;
    }
    anchors_ = {top};
  }
  for (int a : anchors_) {
    if (a < 0 || a >= n) SINEW_THROW_INPUT() << "deformation transfer: anchor vertex " << a << " out of [0, " << n << ")";
  }
  anchor_sqrt_weight_ = std::sqrt(options.anchor_weight * area_sum / m);
  // A: row (3t + c) is column c of X̃ W⁻¹ for triangle t, X̃ = [x_j − x_i, x_k − x_i, x_4 − x_i].
  std::vector<Eigen::Triplet<double>> trip;
  trip.reserve(size_t(m) * 12 + anchors_.size());
  solver_->row_weight.resize(m);
  for (int q = 0; q < m; ++q) {
    const Eigen::Vector3i f = faces.row(triangles_[q]).transpose();
    const Eigen::Matrix3d& M = character_inverse[q];
    const double w = std::sqrt(areas[q]);
    solver_->row_weight[q] = w;
    for (int c = 0; c < 3; ++c) {
      const int row = 3 * q + c;
      trip.emplace_back(row, f[1], w * M(0, c));
      trip.emplace_back(row, f[2], w * M(1, c));
      trip.emplace_back(row, n + q, w * M(2, c));
      trip.emplace_back(row, f[0], -w * (M(0, c) + M(1, c) + M(2, c)));
    }
  }
  for (size_t k = 0; k < anchors_.size(); ++k) trip.emplace_back(3 * m + int(k), anchors_[k], anchor_sqrt_weight_);
  solver_->A.resize(3 * m + int(anchors_.size()), n + m);
  solver_->A.setFromTriplets(trip.begin(), trip.end());
  const Eigen::SparseMatrix<double> AtA = Eigen::SparseMatrix<double>(solver_->A.transpose()) * solver_->A;
  solver_->ldlt.compute(AtA);
  if (solver_->ldlt.info() != Eigen::Success) {
    SINEW_THROW_INPUT() << "deformation transfer: the normal equations are singular (a vertex in no usable triangle?)";
  }
}

DeformationTransfer::~DeformationTransfer() = default;

Eigen::MatrixX3d DeformationTransfer::Transfer(const Eigen::MatrixX3d& actor_deformed) const {
  const int n = num_vertices(), m = int(triangles_.size());
  if (actor_deformed.rows() != n || !actor_deformed.allFinite()) {
    SINEW_THROW_INPUT() << "deformation transfer: the actor's mesh has " << actor_deformed.rows()
                        << " vertices (expected " << n << ", finite)";
  }
  // b: row 3t + c, column (coordinate) r = S_t(r, c).
  Eigen::MatrixXd b(3 * m + int(anchors_.size()), 3);
  for (int q = 0; q < m; ++q) {
    const Eigen::Vector3i f = faces_.row(triangles_[q]).transpose();
    const Eigen::Matrix3d S = Frame(actor_deformed, f) * actor_inverse_[q];
    b.middleRows<3>(3 * q) = solver_->row_weight[q] * S.transpose();
  }
  for (size_t k = 0; k < anchors_.size(); ++k) {
    const int a = anchors_[k];
    b.row(3 * m + int(k)) =
        anchor_sqrt_weight_ * (character_rest_.row(a) + actor_deformed.row(a) - actor_rest_.row(a));
  }
  const Eigen::MatrixXd rhs = solver_->A.transpose() * b;
  const Eigen::MatrixXd x = solver_->ldlt.solve(rhs);
  return x.topRows(n);
}

}  // namespace sinew
