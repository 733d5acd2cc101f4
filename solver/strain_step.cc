#include "solver/strain_step.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "solver/solve.h"

namespace sinew {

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
      *hessian = 2.0 * (w.data * (A.transpose() * gram * A) + w.autoencoder * (AmI.transpose() * AmI));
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
