#include "solver/strain_step.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "core/parallel.h"
#include "solver/solve.h"

namespace sinew {

namespace {

// X(rows, cols) in Scalar.
template <typename Scalar = double>
Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> Gather(const Eigen::MatrixXd& X,
                                                             const std::vector<int>& rows,
                                                             const std::vector<int>& cols) {
  Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> out(rows.size(), cols.size());
  for (size_t j = 0; j < cols.size(); ++j)
    for (size_t i = 0; i < rows.size(); ++i) out(i, j) = Scalar(X(rows[i], cols[j]));
  return out;
}

// H(ids, ids).
Eigen::MatrixXd Gather(const Eigen::MatrixXd& H, const std::vector<int>& ids) {
  return Gather(H, ids, ids);
}

// 2 B written into H at (ids, ids), symmetric by construction: B's lower triangle is mirrored.
template <typename Mat>
void PutDiagonalBlock(const Mat& B, const std::vector<int>& ids, Eigen::MatrixXd* H) {
  const int m = int(ids.size());
  for (int j = 0; j < m; ++j)
    for (int i = j; i < m; ++i) (*H)(ids[i], ids[j]) = (*H)(ids[j], ids[i]) = 2.0 * double(B(i, j));
}

// 2 B written into H at (rows, cols) and its transpose at (cols, rows).
template <typename Mat>
void PutCrossBlock(const Mat& B,
                   const std::vector<int>& rows,
                   const std::vector<int>& cols,
                   Eigen::MatrixXd* H) {
  for (size_t j = 0; j < cols.size(); ++j)
    for (size_t i = 0; i < rows.size(); ++i)
      (*H)(rows[i], cols[j]) = (*H)(cols[j], rows[i]) = 2.0 * double(B(i, j));
}

// 2(w_d AᵀGA + w_a (A − I)ᵀ(A − I)) with A = ∂AE'/∂γ block diagonal over the two partitions
// (separate autoencoders: A(l, u) = 0 between lower and upper muscles), by partition blocks:
// about 2.7× fewer multiply-adds than the dense products at two equal partitions, in Scalar
// (float: twice the SIMD width). Dense when the partitions do not cover every muscle.
template <typename Scalar>
void BlockHessianIn(const Puppet& puppet,
                    const Eigen::MatrixXd& G,
                    const Eigen::MatrixXd& A,
                    const Eigen::MatrixXd& AmI,
                    const StrainWeights& w,
                    Eigen::MatrixXd* H) {
  using Mat = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  const int S = int(A.rows());
  const std::vector<int> lo = puppet.PartitionIndices(MuscleRegion::kLower);
  const std::vector<int> up = puppet.PartitionIndices(MuscleRegion::kUpper);
  if (int(lo.size() + up.size()) != S || lo.empty() || up.empty()) {
    *H = 2.0 * (w.data * (A.transpose() * G * A) + w.autoencoder * (AmI.transpose() * AmI));
    return;
  }
  const Mat Al = Gather<Scalar>(A, lo, lo), Au = Gather<Scalar>(A, up, up);
  const Mat Bl = Gather<Scalar>(AmI, lo, lo), Bu = Gather<Scalar>(AmI, up, up);
  const Mat Gll = Gather<Scalar>(G, lo, lo), Glu = Gather<Scalar>(G, lo, up),
            Guu = Gather<Scalar>(G, up, up);
  const Scalar wd = Scalar(w.data), wa = Scalar(w.autoencoder);
  Mat Hll = wd * (Al.transpose() * (Gll * Al));
  Hll.noalias() += wa * (Bl.transpose() * Bl);
  Mat Huu = wd * (Au.transpose() * (Guu * Au));
  Huu.noalias() += wa * (Bu.transpose() * Bu);
  const Mat Hlu = wd * (Al.transpose() * (Glu * Au));
  H->resize(S, S);
  PutDiagonalBlock(Hll, lo, H);
  PutDiagonalBlock(Huu, up, H);
  PutCrossBlock(Hlu, lo, up, H);
}

void BlockHessian(const Puppet& puppet,
                  const Eigen::MatrixXd& G,
                  const Eigen::MatrixXd& A,
                  const Eigen::MatrixXd& AmI,
                  const StrainWeights& w,
                  bool single_precision,
                  Eigen::MatrixXd* H) {
  if (single_precision) {
    BlockHessianIn<float>(puppet, G, A, AmI, w, H);
  } else {
    BlockHessianIn<double>(puppet, G, A, AmI, w, H);
  }
}

// The same matrix in float through the autoencoders' latent layers, A_p = L_p R_p on partition p
// (Puppet::ProjectStrainsJacobianFactors), with G_w = w_d G + w_a I:
//   H_pp = 2(R_pᵀ (L_pᵀ G_w,pp L_p) R_p − w_a (A_p + A_pᵀ) + w_a I),   H_lu = 2 w_d R_lᵀ (L_lᵀ G_lu
//   L_u) R_u,
// about 0.7× the multiply-adds of BlockHessianIn and no S × S Jacobian to form.
void LatentHessian(const Eigen::MatrixXd& G,
                   const Puppet::StrainJacobianFactors& f,
                   const StrainWeights& w,
                   Eigen::MatrixXd* H) {
  using Mat = Eigen::MatrixXf;
  const float wd = float(w.data), wa = float(w.autoencoder);
  const int S = int(f.ids[0].size() + f.ids[1].size());
  H->resize(S, S);
  for (int p = 0; p < 2; ++p) {
    const std::vector<int>& ids = f.ids[p];
    const Mat& L = f.left[p];
    const Mat& R = f.right[p];
    Mat GL = wd * (Gather<float>(G, ids, ids) * L);
    GL += wa * L;
    const Mat K = L.transpose() * GL;
    Mat Hpp = R.transpose() * (K * R);
    const Mat A = L * R;
    Hpp -= wa * (A + A.transpose());
    Hpp.diagonal().array() += wa;
    PutDiagonalBlock(Hpp, ids, H);
  }
  const Mat M = wd * (f.left[0].transpose() * (Gather<float>(G, f.ids[0], f.ids[1]) * f.left[1]));
  PutCrossBlock(Mat(f.right[0].transpose() * (M * f.right[1])), f.ids[0], f.ids[1], H);
}

// A frame's damped Gauss–Newton matrix and its Cholesky factor on the free strains
// (FreeStrains), kept for the sweeps that reuse it.
struct NewtonSystem {
  Eigen::MatrixXd damped;
  std::vector<int> free;  // the strains `factor` is of
  bool factored = false;
  Eigen::LLT<Eigen::MatrixXd> factor;

  // The step minimising the quadratic model with the bound-held strains fixed. With `refactor`
  // false the factor of an earlier free set is reused: strains released from a bound since then
  // stay held for this step, and strains newly held are fixed through the factor (a small Schur
  // system, one solve per strain) while there are at most kMaxNewlyHeld of them.
  Eigen::VectorXd Step(const Eigen::VectorXd& g0,
                       const Eigen::VectorXd& grad,
                       const Eigen::VectorXd& lower,
                       const Eigen::VectorXd& upper,
                       bool refactor) {
    constexpr int kMaxNewlyHeld = 8;
    const int S = int(g0.size());
    std::vector<int> now = FreeStrains(g0, grad, lower, upper);
    std::vector<int> held;  // positions in `free` of strains the factor has but that are held now
    if (factored && !refactor) {
      std::vector<char> is_free(S, 0);
      for (int i : now) is_free[i] = 1;
      for (size_t i = 0; i < free.size(); ++i)
        if (!is_free[free[i]]) held.push_back(int(i));
    }
    if (!factored || refactor || int(held.size()) > kMaxNewlyHeld) {
      free = std::move(now);
      factor.compute(Gather(damped, free));
      factored = true;
      held.clear();
    }
    const int m = int(free.size());
    Eigen::VectorXd rhs(m);
    for (int i = 0; i < m; ++i) rhs[i] = -grad[free[i]];
    Eigen::VectorXd x = factor.solve(rhs);
    if (!held.empty()) {
      // x − Z λ with Z = H⁻¹ E (E the held columns) and (Eᵀ Z) λ = Eᵀ x, so the held entries are 0.
      const int h = int(held.size());
      Eigen::MatrixXd E = Eigen::MatrixXd::Zero(m, h);
      for (int k = 0; k < h; ++k) E(held[k], k) = 1.0;
      const Eigen::MatrixXd Z = factor.solve(E);
      Eigen::MatrixXd ZE(h, h);
      Eigen::VectorXd xe(h);
      for (int k = 0; k < h; ++k) {
        xe[k] = x[held[k]];
        for (int l = 0; l < h; ++l) ZE(k, l) = Z(held[k], l);
      }
      x -= Z * ZE.ldlt().solve(xe);
      for (int k = 0; k < h; ++k) x[held[k]] = 0.0;
    }
    Eigen::VectorXd step = Eigen::VectorXd::Zero(S);
    for (int i = 0; i < m; ++i) step[free[i]] = x[i];
    return step;
  }
};

}  // namespace

std::vector<int> FreeStrains(const Eigen::VectorXd& gamma,
                             const Eigen::VectorXd& gradient,
                             const Eigen::VectorXd& lower,
                             const Eigen::VectorXd& upper) {
  std::vector<int> free;
  free.reserve(gamma.size());
  for (int i = 0; i < int(gamma.size()); ++i)
    if (!((gamma[i] <= lower[i] && gradient[i] > 0) || (gamma[i] >= upper[i] && gradient[i] < 0)))
      free.push_back(i);
  return free;
}

Eigen::VectorXd BoundedNewtonStep(const Eigen::MatrixXd& H,
                                  const Eigen::VectorXd& gradient,
                                  const Eigen::VectorXd& gamma,
                                  const Eigen::VectorXd& lower,
                                  const Eigen::VectorXd& upper) {
  const std::vector<int> free = FreeStrains(gamma, gradient, lower, upper);
  const int m = int(free.size());
  Eigen::VectorXd rhs(m);
  for (int i = 0; i < m; ++i) rhs[i] = -gradient[free[i]];
  const Eigen::VectorXd x = Gather(H, free).llt().solve(rhs);
  Eigen::VectorXd step = Eigen::VectorXd::Zero(gamma.size());
  for (int i = 0; i < m; ++i) step[free[i]] = x[i];
  return step;
}

double StrainFrameCost(const Puppet& puppet,
                       const Eigen::MatrixXd& shared_gram,
                       const StrainFrameData& frame,
                       const StrainWeights& w,
                       const Eigen::VectorXd& gamma,
                       Eigen::VectorXd* gradient,
                       Eigen::MatrixXd* hessian,
                       Eigen::VectorXd* projected,
                       bool single_precision_hessian) {
  const Eigen::MatrixXd& gram = frame.gram.size() > 0 ? frame.gram : shared_gram;
  // In single precision the Hessian goes through the latent layers (LatentHessian) and the
  // gradient through one backward pass, both without the S × S Jacobian.
  Puppet::StrainJacobianFactors factors;
  const bool latent = hessian != nullptr && single_precision_hessian &&
                      puppet.ProjectStrainsJacobianFactors(gamma, frame.theta, &factors);
  Eigen::MatrixXd A;
  const Eigen::VectorXd g =
      puppet.ProjectStrains(gamma, frame.theta, hessian && !latent ? &A : nullptr);
  const Eigen::VectorXd Gg = gram * g;
  const Eigen::VectorXd dev = g - gamma;
  double cost = w.data * (g.dot(Gg) - 2.0 * g.dot(frame.b) + frame.yy) + w.autoencoder * dev.squaredNorm() +
                w.ridge * gamma.squaredNorm();
  Eigen::VectorXd prior_gradient;  // ∂/∂γ of the prior term, 2 w_p P (γ − μ)
  if (w.has_prior()) {
    const Eigen::VectorXd d = gamma - *w.prior_mean;
    const Eigen::VectorXd Pd = *w.prior_precision * d;
    cost += w.prior * d.dot(Pd);
    prior_gradient = 2.0 * w.prior * Pd;
  }
  if (latent) {
    if (gradient) *gradient = StrainFrameGradient(puppet, gram, frame, w, gamma, g);
    LatentHessian(gram, factors, w, hessian);
    hessian->diagonal().array() += 2.0 * w.ridge;
    if (w.has_prior()) *hessian += 2.0 * w.prior * *w.prior_precision;
  } else if (hessian) {
    Eigen::MatrixXd AmI = A;
    AmI.diagonal().array() -= 1.0;
    if (gradient) {
      *gradient = 2.0 * (w.data * (A.transpose() * (Gg - frame.b)) + w.autoencoder * (AmI.transpose() * dev) +
                         w.ridge * gamma);
      if (w.has_prior()) *gradient += prior_gradient;
    }
    BlockHessian(puppet, gram, A, AmI, w, single_precision_hessian, hessian);
    hessian->diagonal().array() += 2.0 * w.ridge;
    if (w.has_prior()) *hessian += 2.0 * w.prior * *w.prior_precision;
  } else if (gradient) {
    *gradient = StrainFrameGradient(puppet, gram, frame, w, gamma, g);
  }
  if (projected) *projected = g;
  return cost;
}

Eigen::VectorXd StrainFrameGradient(const Puppet& puppet,
                                    const Eigen::MatrixXd& shared_gram,
                                    const StrainFrameData& frame,
                                    const StrainWeights& w,
                                    const Eigen::VectorXd& gamma,
                                    const Eigen::VectorXd& projected) {
  const Eigen::MatrixXd& gram = frame.gram.size() > 0 ? frame.gram : shared_gram;
  const Eigen::VectorXd dev = projected - gamma;
  const Eigen::VectorXd v = w.data * (gram * projected - frame.b) + w.autoencoder * dev;
  Eigen::VectorXd gradient =
      2.0 * (puppet.ProjectStrainsVjp(gamma, frame.theta, v) - w.autoencoder * dev + w.ridge * gamma);
  if (w.has_prior()) gradient += 2.0 * w.prior * (*w.prior_precision * (gamma - *w.prior_mean));
  return gradient;
}

namespace {
// C + floor × mean(diag C) I.
Eigen::MatrixXd FlooredCovariance(const Eigen::MatrixXd& C, double floor) {
  Eigen::MatrixXd out = C;
  out.diagonal().array() += floor * std::max(C.diagonal().mean(), 1e-12);
  return out;
}
Eigen::MatrixXd SymmetricInverse(const Eigen::MatrixXd& A) {
  Eigen::MatrixXd inv = A.llt().solve(Eigen::MatrixXd::Identity(A.rows(), A.cols()));
  return 0.5 * (inv + inv.transpose());
}
}  // namespace

StrainPriorTerm MakeStrainPriorTerm(const StrainPrior& prior, double weight, double floor) {
  StrainPriorTerm term;
  if (weight <= 0 || prior.empty()) return term;
  term.precision = SymmetricInverse(FlooredCovariance(prior.covariance, floor));
  term.mean = prior.mean;
  term.weight = weight;
  return term;
}

StrainPrior FitWindowStrainPrior(const Eigen::MatrixXd& b, const Eigen::MatrixXd& gram,
                                 const std::vector<Eigen::MatrixXd>& missing, double noise_mm,
                                 const StrainPrior& start, double floor, int iterations) {
  const int n = int(b.rows()), S = int(b.cols());
  SINEW_CHECK(noise_mm > 0 && gram.rows() == S && gram.cols() == S && start.mean.size() == S);
  SINEW_CHECK(missing.empty() || int(missing.size()) == n);
  StrainPrior prior{start.mean, FlooredCovariance(start.covariance, floor)};
  if (n < 1) return prior;
  const double w = 1.0 / (noise_mm * noise_mm);
  Eigen::MatrixXd g = Eigen::MatrixXd::Zero(n, S);  // the frames' posterior means
  for (int it = 0; it < iterations; ++it) {
    // E-step: each frame's missing markers at A g_t of its last posterior mean, so its
    // data is b_t + M_t g_t; then g_t = V (w (b_t + M_t g_t) + P μ), V = (w G + P)⁻¹.
    Eigen::MatrixXd data = b;
    if (!missing.empty())
      for (int t = 0; t < n; ++t)
        if (missing[t].size() > 0) data.row(t) += (missing[t] * g.row(t).transpose()).transpose();
    const Eigen::MatrixXd P = SymmetricInverse(prior.covariance);
    const Eigen::MatrixXd V = SymmetricInverse(w * gram + P);
    const Eigen::VectorXd Pmu = P * prior.mean;
    g = ((w * data).rowwise() + Pmu.transpose()) * V;  // V is symmetric: the rows' V (w b_t + P μ)
    // M-step: μ the posterior means' mean, Σ their scatter plus the posterior covariance.
    prior.mean = g.colwise().mean().transpose();
    const Eigen::MatrixXd d = g.rowwise() - prior.mean.transpose();
    prior.covariance.noalias() = d.transpose() * d / double(n);
    prior.covariance += V;
  }
  return prior;
}

void StrainPriorTerm::Apply(double scale, StrainWeights* w) const {
  w->prior = scale * weight;
  w->prior_precision = w->prior > 0 ? &precision : nullptr;
  w->prior_mean = w->prior > 0 ? &mean : nullptr;
}

StrainWindowResult SolveStrainWindow(const Puppet& puppet,
                                     const Eigen::MatrixXd& gram,
                                     const std::vector<StrainFrameData>& frames,
                                     const StrainWeights& w,
                                     const Eigen::VectorXd& lower,
                                     const Eigen::VectorXd& upper,
                                     const StrainStepOptions& options,
                                     const Eigen::MatrixXd* initial,
                                     int threads) {
  const int n = int(frames.size());
  const int S = puppet.num_strains();
  StrainWindowResult result;
  result.gamma = Eigen::MatrixXd::Zero(n, S);
  if (initial != nullptr) {
    SINEW_CHECK(initial->rows() == n && initial->cols() == S);
    result.gamma = initial->cwiseMax(lower.transpose().replicate(n, 1)).cwiseMin(upper.transpose().replicate(n, 1));
  } else if (n > 0 && S > 0) {
    Eigen::MatrixXd H = w.data * gram;
    Eigen::VectorXd prior_rhs = Eigen::VectorXd::Zero(S);
    if (w.has_prior()) {
      H += w.prior * *w.prior_precision;
      prior_rhs = w.prior * (*w.prior_precision * *w.prior_mean);
    }
    H.diagonal().array() += w.ridge + 1e-12 * (1.0 + H.diagonal().cwiseAbs().maxCoeff());
    const Eigen::LLT<Eigen::MatrixXd> llt(H);
    for (int t = 0; t < n; ++t) {
      const Eigen::VectorXd g = llt.solve(w.data * frames[t].b + prior_rhs);
      result.gamma.row(t) = g.cwiseMax(lower).cwiseMin(upper).transpose();
    }
  }
  std::vector<double> damping(n, 1e-3);
  std::vector<double> local(n);
  std::vector<Eigen::VectorXd> projected(n);  // AE'(γ_t, θ_t) at the current iterate
  for (int t = 0; t < n; ++t)
    local[t] = StrainFrameCost(puppet, gram, frames[t], w, result.gamma.row(t).transpose(), nullptr,
                               nullptr, &projected[t]);
  // Each frame's last damped Gauss–Newton matrix and its factor on the free strains, reused by
  // the sweeps between Hessian refreshes (options.hessian_interval).
  std::vector<NewtonSystem> systems(n);
  auto smooth_cost = [&](int t, const Eigen::VectorXd& g) {
    double c = 0;
    if (t > 0) c += w.smoothness * (g - result.gamma.row(t - 1).transpose()).squaredNorm();
    if (t + 1 < n) c += w.smoothness * (g - result.gamma.row(t + 1).transpose()).squaredNorm();
    return c;
  };
  auto smooth_gradient = [&](int t, const Eigen::VectorXd& g, Eigen::VectorXd* grad) {
    int neighbours = 0;
    if (t > 0) {
      *grad += 2.0 * w.smoothness * (g - result.gamma.row(t - 1).transpose());
      ++neighbours;
    }
    if (t + 1 < n) {
      *grad += 2.0 * w.smoothness * (g - result.gamma.row(t + 1).transpose());
      ++neighbours;
    }
    return neighbours;
  };
  auto total = [&] {
    double c = 0;
    for (int t = 0; t < n; ++t) c += local[t];
    for (int t = 1; t < n; ++t) c += w.smoothness * (result.gamma.row(t) - result.gamma.row(t - 1)).squaredNorm();
    return c;
  };
  // Tries γ = clamp(g0 + step); keeps it when the frame's cost (with its neighbours') falls.
  auto try_step = [&](int t, const Eigen::VectorXd& g0, const Eigen::VectorXd& step,
                      double before) {
    const Eigen::VectorXd g1 = (g0 + step).cwiseMax(lower).cwiseMin(upper);
    if (!g1.allFinite()) return false;
    Eigen::VectorXd p1;
    const double l1 = StrainFrameCost(puppet, gram, frames[t], w, g1, nullptr, nullptr, &p1);
    if (!(l1 + smooth_cost(t, g1) < before)) return false;
    result.gamma.row(t) = g1.transpose();
    local[t] = l1;
    projected[t] = std::move(p1);
    return true;
  };
  const int interval = std::max(1, options.hessian_interval);
  // Reuse is tried in windows started from earlier strains, and for a frame only until it first
  // fails to descend: from the linear start the first sweeps move far along the autoencoders'
  // curvature and a reused matrix almost never descends (demo shot: 16 of 480 tries).
  std::vector<char> reuse(n, initial != nullptr ? 1 : 0);
  double cost = total();
  for (int it = 0; it < options.max_iterations; ++it) {
    for (int parity = 0; parity < 2; ++parity) {
      // Frames of one colour read only their neighbours, of the other colour.
      ParallelFor(0, (n - parity + 1) / 2, threads, [&](int i) {
        const int t = parity + 2 * i;
        const Eigen::VectorXd g0 = result.gamma.row(t).transpose();
        const double before = local[t] + smooth_cost(t, g0);
        NewtonSystem& sys = systems[t];
        if (it % interval != 0 && reuse[t] && sys.damped.size() > 0) {
          // The exact gradient (one backward pass through the autoencoders) against the frame's
          // last Gauss–Newton matrix; a fresh one below when that step does not descend.
          Eigen::VectorXd grad = StrainFrameGradient(puppet, gram, frames[t], w, g0, projected[t]);
          smooth_gradient(t, g0, &grad);
          if (try_step(t, g0, sys.Step(g0, grad, lower, upper, false), before)) return;
          reuse[t] = 0;
        }
        Eigen::VectorXd grad;
        Eigen::MatrixXd H;
        StrainFrameCost(puppet, gram, frames[t], w, g0, &grad, &H, nullptr,
                        options.single_precision_hessian);
        const int neighbours = smooth_gradient(t, g0, &grad);
        H.diagonal().array() += 2.0 * w.smoothness * neighbours;
        for (int tries = 0; tries < 6; ++tries) {
          sys.damped = H;
          sys.damped.diagonal() += damping[t] * (H.diagonal().array().abs() + 1e-9).matrix();
          if (try_step(t, g0, sys.Step(g0, grad, lower, upper, true), before)) {
            damping[t] = std::max(1e-6, damping[t] / 3.0);
            break;
          }
          damping[t] *= 10.0;
        }
      });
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
