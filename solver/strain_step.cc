#include "solver/strain_step.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "solver/solve.h"

namespace sinew {

namespace {

// 2(w_d AᵀGA + w_a (A − I)ᵀ(A − I)) with A = ∂AE'/∂γ block diagonal over the two partitions
// (separate autoencoders: A(l, u) = 0 between lower and upper muscles), by partition blocks:
// about 2.7× fewer multiply-adds than the dense products at two equal partitions. Dense when the
// partitions do not cover every muscle.
void BlockHessian(const Puppet& puppet, const Eigen::MatrixXd& G, const Eigen::MatrixXd& A, const Eigen::MatrixXd& AmI,
                  const StrainWeights& w, Eigen::MatrixXd* H) {
  const int S = int(A.rows());
  const std::vector<int> lo = puppet.PartitionIndices(MuscleRegion::kLower);
  const std::vector<int> up = puppet.PartitionIndices(MuscleRegion::kUpper);
  if (int(lo.size() + up.size()) != S || lo.empty() || up.empty()) {
    *H = 2.0 * (w.data * (A.transpose() * G * A) + w.autoencoder * (AmI.transpose() * AmI));
    return;
  }
  const int nl = int(lo.size()), nu = int(up.size());
  auto gather = [](const Eigen::MatrixXd& X, const std::vector<int>& r, const std::vector<int>& c) {
    Eigen::MatrixXd out(r.size(), c.size());
    for (size_t j = 0; j < c.size(); ++j)
      for (size_t i = 0; i < r.size(); ++i) out(i, j) = X(r[i], c[j]);
    return out;
  };
  const Eigen::MatrixXd Al = gather(A, lo, lo), Au = gather(A, up, up);
  const Eigen::MatrixXd Bl = gather(AmI, lo, lo), Bu = gather(AmI, up, up);
  const Eigen::MatrixXd Gll = gather(G, lo, lo), Glu = gather(G, lo, up), Guu = gather(G, up, up);
  Eigen::MatrixXd Hll = w.data * (Al.transpose() * (Gll * Al));
  Hll.noalias() += w.autoencoder * (Bl.transpose() * Bl);
  Eigen::MatrixXd Huu = w.data * (Au.transpose() * (Guu * Au));
  Huu.noalias() += w.autoencoder * (Bu.transpose() * Bu);
  const Eigen::MatrixXd Hlu = w.data * (Al.transpose() * (Glu * Au));
  H->resize(S, S);
  for (int j = 0; j < nl; ++j) {
    for (int i = 0; i < nl; ++i) (*H)(lo[i], lo[j]) = 2.0 * Hll(i, j);
    for (int i = 0; i < nu; ++i) (*H)(up[i], lo[j]) = 2.0 * Hlu(j, i);
  }
  for (int j = 0; j < nu; ++j) {
    for (int i = 0; i < nu; ++i) (*H)(up[i], up[j]) = 2.0 * Huu(i, j);
    for (int i = 0; i < nl; ++i) (*H)(lo[i], up[j]) = 2.0 * Hlu(i, j);
  }
}

}  // namespace

double StrainFrameCost(const Puppet& puppet, const Eigen::MatrixXd& shared_gram, const StrainFrameData& frame,
                       const StrainWeights& w, const Eigen::VectorXd& gamma,
                       Eigen::VectorXd* gradient, Eigen::MatrixXd* hessian) {
  const Eigen::MatrixXd& gram = frame.gram.size() > 0 ? frame.gram : shared_gram;
  const int S = int(gamma.size());
  Eigen::MatrixXd A;
  const bool derivatives = gradient || hessian;
  const Eigen::VectorXd g = puppet.ProjectStrains(gamma, frame.theta, derivatives ? &A : nullptr);
  const Eigen::VectorXd Gg = gram * g;
  const Eigen::VectorXd dev = g - gamma;
  const double cost = w.data * (g.dot(Gg) - 2.0 * g.dot(frame.b) + frame.yy) + w.autoencoder * dev.squaredNorm() +
                      w.ridge * gamma.squaredNorm();
  if (derivatives) {
    Eigen::MatrixXd AmI = A;
    AmI.diagonal().array() -= 1.0;
    if (gradient) {
      *gradient = 2.0 * (w.data * (A.transpose() * (Gg - frame.b)) + w.autoencoder * (AmI.transpose() * dev) +
                         w.ridge * gamma);
    }
    if (hessian) {
      BlockHessian(puppet, gram, A, AmI, w, hessian);
      hessian->diagonal().array() += 2.0 * w.ridge;
    }
  }
  (void)S;
  return cost;
}

StrainWindowResult SolveStrainWindow(const Puppet& puppet, const Eigen::MatrixXd& gram,
                                     const std::vector<StrainFrameData>& frames, const StrainWeights& w,
                                     const Eigen::VectorXd& lower, const Eigen::VectorXd& upper,
                                     const StrainStepOptions& options, const Eigen::MatrixXd* initial) {
  const int n = int(frames.size());
  const int S = puppet.num_strains();
  StrainWindowResult result;
  result.gamma = Eigen::MatrixXd::Zero(n, S);
  if (initial != nullptr) {
    SINEW_CHECK(initial->rows() == n && initial->cols() == S);
    result.gamma = initial->cwiseMax(lower.transpose().replicate(n, 1)).cwiseMin(upper.transpose().replicate(n, 1));
  } else if (n > 0 && S > 0) {
    Eigen::MatrixXd H = w.data * gram;
    H.diagonal().array() += w.ridge + 1e-12 * (1.0 + H.diagonal().cwiseAbs().maxCoeff());
    const Eigen::LLT<Eigen::MatrixXd> llt(H);
    for (int t = 0; t < n; ++t) {
      Eigen::VectorXd g;
      if (frames[t].gram.size() > 0) {
        Eigen::MatrixXd Ht = w.data * frames[t].gram;
        Ht.diagonal().array() += w.ridge + 1e-12 * (1.0 + Ht.diagonal().cwiseAbs().maxCoeff());
        g = Ht.llt().solve(w.data * frames[t].b);
      } else {
        g = llt.solve(w.data * frames[t].b);
      }
      result.gamma.row(t) = g.cwiseMax(lower).cwiseMin(upper).transpose();
    }
  }
  std::vector<double> damping(n, 1e-3);
  std::vector<double> local(n);
  for (int t = 0; t < n; ++t) local[t] = StrainFrameCost(puppet, gram, frames[t], w, result.gamma.row(t).transpose());
  auto smooth_cost = [&](int t, const Eigen::VectorXd& g) {
    double c = 0;
    if (t > 0) c += w.smoothness * (g - result.gamma.row(t - 1).transpose()).squaredNorm();
    if (t + 1 < n) c += w.smoothness * (g - result.gamma.row(t + 1).transpose()).squaredNorm();
    return c;
  };
  auto total = [&] {
    double c = 0;
    for (int t = 0; t < n; ++t) c += local[t];
    for (int t = 1; t < n; ++t) c += w.smoothness * (result.gamma.row(t) - result.gamma.row(t - 1)).squaredNorm();
    return c;
  };
  double cost = total();
  for (int it = 0; it < options.max_iterations; ++it) {
    for (int parity = 0; parity < 2; ++parity) {
      for (int t = parity; t < n; t += 2) {
        const Eigen::VectorXd g0 = result.gamma.row(t).transpose();
        Eigen::VectorXd grad;
        Eigen::MatrixXd H;
        StrainFrameCost(puppet, gram, frames[t], w, g0, &grad, &H);
        int neighbours = 0;
        if (t > 0) { grad += 2.0 * w.smoothness * (g0 - result.gamma.row(t - 1).transpose()); ++neighbours; }
        if (t + 1 < n) { grad += 2.0 * w.smoothness * (g0 - result.gamma.row(t + 1).transpose()); ++neighbours; }
        H.diagonal().array() += 2.0 * w.smoothness * neighbours;
        const double before = local[t] + smooth_cost(t, g0);
        for (int tries = 0; tries < 6; ++tries) {
          Eigen::MatrixXd Hd = H;
          Hd.diagonal() += damping[t] * (H.diagonal().array().abs() + 1e-9).matrix();
          const Eigen::VectorXd step = Hd.llt().solve(-grad);
          Eigen::VectorXd g1 = (g0 + step).cwiseMax(lower).cwiseMin(upper);
          if (!g1.allFinite()) { damping[t] *= 10; continue; }
          const double l1 = StrainFrameCost(puppet, gram, frames[t], w, g1);
          const double after = l1 + smooth_cost(t, g1);
          if (after < before) {
            result.gamma.row(t) = g1.transpose();
            local[t] = l1;
            damping[t] = std::max(1e-6, damping[t] / 3.0);
            break;
          }
          damping[t] *= 10.0;
        }
      }
    }
    const double next = total();
    result.iterations = it + 1;
    const double decrease = cost - next;
    cost = next;
    if (decrease <= options.function_tolerance * std::max(1e-12, std::abs(cost))) break;
  }
  result.cost = cost;
  return result;
}

}  // namespace sinew
