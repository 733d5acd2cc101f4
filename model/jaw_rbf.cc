#include "model/jaw_rbf.h"

#include <ceres/ceres.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <limits>

#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "core/npy.h"
#include "core/random.h"

namespace sinew {

void JawRbfOptions::Check() const {
  if (num_neurons < 1)
    SINEW_THROW_INPUT() << "jaw RBF: num_neurons must be >= 1, got " << num_neurons;
  if (kmeans_iterations < 0) SINEW_THROW_INPUT() << "jaw RBF: kmeans_iterations must be >= 0";
  if (!(width_factor > 0.0) || !std::isfinite(width_factor)) {
    SINEW_THROW_INPUT() << "jaw RBF: width_factor must be > 0, got " << width_factor;
  }
  if (!(ridge >= 0.0) || !std::isfinite(ridge))
    SINEW_THROW_INPUT() << "jaw RBF: ridge must be >= 0";
  if (!(rotation_weight_mm_per_rad > 0.0) || !std::isfinite(rotation_weight_mm_per_rad)) {
    SINEW_THROW_INPUT() << "jaw RBF: rotation_weight_mm_per_rad must be > 0";
  }
  if (max_refine_iterations < 0)
    SINEW_THROW_INPUT() << "jaw RBF: max_refine_iterations must be >= 0";
  if (!(huber_scale_mm >= 0.0)) SINEW_THROW_INPUT() << "jaw RBF: huber_scale_mm must be >= 0";
  if (num_threads < 1) SINEW_THROW_INPUT() << "jaw RBF: num_threads must be >= 1";
}

JawRbf::JawRbf(const Eigen::MatrixX3d& centres,
               const Eigen::VectorXd& sigmas,
               const Eigen::MatrixXd& weights,
               const Eigen::Vector3d& input_scale)
    : centres_(centres), sigmas_(sigmas), weights_(weights), input_scale_(input_scale) {
  const int m = static_cast<int>(sigmas.size());
  if (m < 1) SINEW_THROW_INPUT() << "jaw RBF: needs at least one neuron";
  if (centres.rows() != m || weights.rows() != m || weights.cols() != 6) {
    SINEW_THROW_INPUT() << "jaw RBF: expected centres " << m << "x3 and weights " << m << "x6, got "
                        << centres.rows() << "x3 and " << weights.rows() << "x" << weights.cols();
  }
  if (!centres.allFinite() || !sigmas.allFinite() || !weights.allFinite()) {
    SINEW_THROW_INPUT() << "jaw RBF: non-finite parameters";
  }
  if (!input_scale.allFinite() || !(input_scale.minCoeff() > 0.0)) {
    SINEW_THROW_INPUT() << "jaw RBF: input_scale must be finite and > 0";
  }
  UpdateCache();
}

void JawRbf::UpdateCache() {
  const int m = num_neurons();
  centres_flat_.resize(3 * m);
  weights_flat_.resize(6 * m);
  for (int i = 0; i < m; ++i) {
    for (int k = 0; k < 3; ++k) centres_flat_[3 * i + k] = centres_(i, k);
    for (int k = 0; k < 6; ++k) weights_flat_[6 * i + k] = weights_(i, k);
  }
  inv_scale_ = input_scale_.cwiseInverse();
}

void JawRbf::Evaluate(const double* controls, double* out6) const {
  SINEW_CHECK(!empty()) << "jaw RBF not fitted";
  Evaluate<double>(controls, out6);
}

namespace {

// Per-neuron normalised activations w_i, exponents' building blocks and χ at p.
struct RbfState {
  Eigen::VectorXd w;   // M, w_i = g_i / Σ g
  Eigen::MatrixXd u;   // M x 3, (p − μ_i) ⊘ s
  Eigen::VectorXd d2;  // M, ‖u_i‖²
  Eigen::Matrix<double, 6, 1> chi;
};

RbfState ComputeState(int m,
                      const double* centres,
                      const double* sigmas,
                      const double* weights,
                      const Eigen::Vector3d& inv_scale,
                      const double* p) {
  RbfState s;
  s.w.resize(m);
  s.u.resize(m, 3);
  s.d2.resize(m);
  Eigen::VectorXd e(m);
  for (int i = 0; i < m; ++i) {
    for (int k = 0; k < 3; ++k) s.u(i, k) = (p[k] - centres[3 * i + k]) * inv_scale[k];
    s.d2[i] = s.u.row(i).squaredNorm();
    e[i] = sigmas[i] * sigmas[i] * s.d2[i];
  }
  const double e_min = e.minCoeff();
  for (int i = 0; i < m; ++i) s.w[i] = std::exp(e_min - e[i]);
  s.w /= s.w.sum();
  s.chi.setZero();
  for (int i = 0; i < m; ++i) {
    s.chi += s.w[i] * Eigen::Map<const Eigen::Matrix<double, 6, 1>>(weights + 6 * i);
  }
  return s;
}

}  // namespace

Eigen::Matrix<double, 6, 3> JawRbf::Jacobian(const double* controls) const {
  SINEW_CHECK(!empty()) << "jaw RBF not fitted";
  const int m = num_neurons();
  const RbfState s = ComputeState(m, centres_flat_.data(), sigmas_.data(), weights_flat_.data(),
                                  inv_scale_, controls);
  Eigen::Matrix<double, 6, 3> jac = Eigen::Matrix<double, 6, 3>::Zero();
  for (int i = 0; i < m; ++i) {
    // a_i = −2 σ_i² (p − μ_i) ⊘ s² = −2 σ_i² u_i ⊘ s.
    const Eigen::RowVector3d a =
        (-2.0 * sigmas_[i] * sigmas_[i]) * s.u.row(i).cwiseProduct(inv_scale_.transpose());
    jac += (s.w[i] * (weights_.row(i).transpose() - s.chi)) * a;
  }
  return jac;
}

namespace internal {
namespace {

Eigen::Matrix<double, 6, 1> ResidualWeights(double rotation_weight) {
  Eigen::Matrix<double, 6, 1> w;
  w << rotation_weight, rotation_weight, rotation_weight, 1.0, 1.0, 1.0;
  return w;
}

// Autodiff reference: the same χ through internal::EvaluateJawRbf with Jet parameters.
struct JawRbfSampleFunctor {
  template <typename T>
  bool operator()(T const* const* params, T* residual) const {
    T chi[6];
    EvaluateJawRbf<T>(num_neurons, params[0], params[1], params[2], inv_scale.data(),
                      controls.data(), chi);
    for (int k = 0; k < 6; ++k) residual[k] = weights[k] * (chi[k] - target[k]);
    return true;
  }
  int num_neurons;
  Eigen::Vector3d inv_scale;
  Eigen::Vector3d controls;
  Eigen::Matrix<double, 6, 1> target;
  Eigen::Matrix<double, 6, 1> weights;
};

// Closed form (§5.5), with w_i = g_i/Σg and ∂χ/∂e_i = −w_i (ψ_i − χ) for e_i = σ_i²‖u_i‖²:
//   ∂χ/∂ψ_i = w_i I,  ∂χ/∂μ_i = 2σ_i² w_i (ψ_i − χ) (u_i ⊘ s)ᵀ,  ∂χ/∂σ_i = −2σ_i ‖u_i‖² w_i (ψ_i −
//   χ).
class JawRbfAnalyticCost : public ceres::CostFunction {
 public:
  explicit JawRbfAnalyticCost(const JawRbfSampleFunctor& f) : f_(f) {
    set_num_residuals(6);
    mutable_parameter_block_sizes()->push_back(3 * f.num_neurons);
    mutable_parameter_block_sizes()->push_back(f.num_neurons);
    mutable_parameter_block_sizes()->push_back(6 * f.num_neurons);
  }

  bool Evaluate(double const* const* params, double* residuals, double** jacobians) const override {
    const int m = f_.num_neurons;
    const RbfState s =
        ComputeState(m, params[0], params[1], params[2], f_.inv_scale, f_.controls.data());
    for (int k = 0; k < 6; ++k) residuals[k] = f_.weights[k] * (s.chi[k] - f_.target[k]);
    if (!jacobians) return true;
    // Row-major jacobians: J[k * block_size + j].
    const int n_mu = 3 * m, n_sigma = m, n_psi = 6 * m;
    for (int i = 0; i < m; ++i) {
      const double sigma = params[1][i];
      Eigen::Matrix<double, 6, 1> diff =
          Eigen::Map<const Eigen::Matrix<double, 6, 1>>(params[2] + 6 * i) - s.chi;
      diff = diff.cwiseProduct(f_.weights) * s.w[i];  // weighted w_i (ψ_i − χ)
      if (jacobians[0]) {
        for (int c = 0; c < 3; ++c) {
          const double de = 2.0 * sigma * sigma * s.u(i, c) * f_.inv_scale[c];
          for (int k = 0; k < 6; ++k) jacobians[0][k * n_mu + 3 * i + c] = diff[k] * de;
        }
      }
      if (jacobians[1]) {
        const double de = -2.0 * sigma * s.d2[i];
        for (int k = 0; k < 6; ++k) jacobians[1][k * n_sigma + i] = diff[k] * de;
      }
      if (jacobians[2]) {
        for (int k = 0; k < 6; ++k) {
          for (int c = 0; c < 6; ++c) {
            jacobians[2][k * n_psi + 6 * i + c] = (k == c) ? f_.weights[k] * s.w[i] : 0.0;
          }
        }
      }
    }
    return true;
  }

 private:
  JawRbfSampleFunctor f_;
};

}  // namespace

ceres::CostFunction* CreateJawRbfSampleCost(bool analytic,
                                            int num_neurons,
                                            const Eigen::Vector3d& input_scale,
                                            const Eigen::Vector3d& controls,
                                            const Eigen::Matrix<double, 6, 1>& target6,
                                            double rotation_weight) {
  JawRbfSampleFunctor f{num_neurons, input_scale.cwiseInverse(), controls, target6,
                        ResidualWeights(rotation_weight)};
  if (analytic) return new JawRbfAnalyticCost(f);
  auto* cost =
      new ceres::DynamicAutoDiffCostFunction<JawRbfSampleFunctor, 10>(new JawRbfSampleFunctor(f));
  cost->AddParameterBlock(3 * num_neurons);
  cost->AddParameterBlock(num_neurons);
  cost->AddParameterBlock(6 * num_neurons);
  cost->SetNumResiduals(6);
  return cost;
}

}  // namespace internal

namespace {

// k-means++ seeding then Lloyd iterations on rows of `x` (already scaled). Deterministic.
Eigen::MatrixX3d KMeansPlusPlus(const Eigen::MatrixX3d& x, int k, int iterations, uint64_t seed) {
  const int n = static_cast<int>(x.rows());
  Random random(seed);
  Eigen::MatrixX3d centres(k, 3);
  centres.row(0) = x.row(random.UniformInt(n));
  Eigen::VectorXd d2 = (x.rowwise() - centres.row(0)).rowwise().squaredNorm();
  for (int c = 1; c < k; ++c) {
    const double total = d2.sum();
    if (!(total > 0.0)) {
      SINEW_THROW_INPUT() << "jaw RBF: only " << c << " distinct training controls for " << k
                          << " neurons";
    }
    double target = random.Uniform() * total;
    int pick = -1;
    for (int i = 0; i < n; ++i) {
      if (d2[i] <= 0.0) continue;
      pick = i;
      target -= d2[i];
      if (target < 0.0) break;
    }
    centres.row(c) = x.row(pick);
    d2 = d2.cwiseMin((x.rowwise() - centres.row(c)).rowwise().squaredNorm());
  }
  std::vector<int> assignment(n, -1);
  for (int it = 0; it < iterations; ++it) {
    bool changed = false;
    for (int i = 0; i < n; ++i) {
      int best = 0;
      (centres.rowwise() - x.row(i)).rowwise().squaredNorm().minCoeff(&best);
      if (best != assignment[i]) changed = true;
      assignment[i] = best;
    }
    if (!changed) break;
    Eigen::MatrixX3d sums = Eigen::MatrixX3d::Zero(k, 3);
    Eigen::VectorXi counts = Eigen::VectorXi::Zero(k);
    for (int i = 0; i < n; ++i) {
      sums.row(assignment[i]) += x.row(i);
      ++counts[assignment[i]];
    }
    for (int c = 0; c < k; ++c) {
      if (counts[c] > 0) centres.row(c) = sums.row(c) / counts[c];  // empty: keep
    }
  }
  return centres;
}

void ComputeErrors(const JawRbf& rbf,
                   const Eigen::MatrixX3d& controls,
                   const Eigen::MatrixXd& targets,
                   double* rot_rms,
                   double* trans_rms,
                   double* trans_max) {
  double rot = 0.0, trans = 0.0, tmax = 0.0;
  for (int i = 0; i < controls.rows(); ++i) {
    const Eigen::Vector3d c = controls.row(i).transpose();
    Eigen::Matrix<double, 6, 1> out;
    rbf.Evaluate(c.data(), out.data());
    const Eigen::Matrix<double, 6, 1> e = out - targets.row(i).transpose();
    rot += e.head<3>().squaredNorm();
    const double t2 = e.tail<3>().squaredNorm();
    trans += t2;
    tmax = std::max(tmax, std::sqrt(t2));
  }
  const double n = std::max<double>(1.0, static_cast<double>(controls.rows()));
  *rot_rms = std::sqrt(rot / n);
  *trans_rms = std::sqrt(trans / n);
  *trans_max = tmax;
}

}  // namespace

JawRbfFitSummary JawRbf::Fit(const JawRbfOptions& options,
                             const Eigen::MatrixX3d& controls,
                             const Eigen::MatrixXd& transforms6) {
  const auto start = std::chrono::steady_clock::now();
  options.Check();
  const int n = static_cast<int>(controls.rows());
  const int m = options.num_neurons;
  if (transforms6.cols() != 6 || transforms6.rows() != n) {
    SINEW_THROW_INPUT() << "jaw RBF fit: expected transforms " << n << "x6, got "
                        << transforms6.rows() << "x" << transforms6.cols();
  }
  if (!controls.allFinite()) SINEW_THROW_INPUT() << "jaw RBF fit: non-finite jaw controls";
  if (!transforms6.allFinite()) SINEW_THROW_INPUT() << "jaw RBF fit: non-finite jaw transforms";
  if (n < m) {
    SINEW_THROW_INPUT() << "jaw RBF fit: " << n << " samples for " << m
                        << " neurons (need at least as many samples as neurons)";
  }

  // Per-control scale s: extent of the training range.
  Eigen::Vector3d scale = controls.colwise().maxCoeff() - controls.colwise().minCoeff();
  for (int k = 0; k < 3; ++k) {
    if (!(scale[k] > 1e-12)) scale[k] = 1.0;
  }
  const Eigen::MatrixX3d scaled = controls * scale.cwiseInverse().asDiagonal();

  // Centres (k-means++) and widths from nearest-centre spacing, both in scaled units.
  const Eigen::MatrixX3d centres_scaled =
      KMeansPlusPlus(scaled, m, options.kmeans_iterations, options.seed);
  Eigen::VectorXd sigmas(m);
  for (int i = 0; i < m; ++i) {
    double nearest = std::numeric_limits<double>::infinity();
    for (int j = 0; j < m; ++j) {
      if (j != i)
        nearest = std::min(nearest, (centres_scaled.row(i) - centres_scaled.row(j)).norm());
    }
    if (!std::isfinite(nearest) || nearest <= 0.0) nearest = 1.0;  // M = 1 or coincident
    sigmas[i] = 1.0 / (options.width_factor * nearest);
  }
  centres_ = centres_scaled * scale.asDiagonal();
  sigmas_ = sigmas;
  input_scale_ = scale;
  weights_ = Eigen::MatrixXd::Zero(m, 6);
  UpdateCache();

  // Output weights: Σ w_i = 1, so ψ_i = mean + δ_i with a ridge on δ (linear least squares).
  Eigen::MatrixXd phi(n, m);
  for (int r = 0; r < n; ++r) {
    const Eigen::Vector3d c = controls.row(r).transpose();
    phi.row(r) = ComputeState(m, centres_flat_.data(), sigmas_.data(), weights_flat_.data(),
                              inv_scale_, c.data())
                     .w.transpose();
  }
  const Eigen::RowVectorXd mean = transforms6.colwise().mean();
  Eigen::MatrixXd gram = phi.transpose() * phi;
  const double lambda = options.ridge * std::max(gram.trace() / m, 1e-300);
  gram.diagonal().array() += lambda + 1e-14 * gram.diagonal().maxCoeff();
  const Eigen::MatrixXd rhs = phi.transpose() * (transforms6.rowwise() - mean);
  weights_ = gram.ldlt().solve(rhs);
  weights_.rowwise() += mean;
  UpdateCache();

  JawRbfFitSummary summary;
  summary.num_samples = n;
  summary.num_neurons = m;
  ComputeErrors(*this, controls, transforms6, &summary.initial_rotation_rms_rad,
                &summary.initial_translation_rms_mm, &summary.max_translation_error_mm);

  if (options.refine && options.max_refine_iterations > 0) {
    std::vector<double> mu = centres_flat_, sig(sigmas_.data(), sigmas_.data() + m),
                        psi = weights_flat_;
    ceres::Problem::Options problem_options;
    ceres::Problem problem(problem_options);
    for (int r = 0; r < n; ++r) {
      ceres::CostFunction* cost = internal::CreateJawRbfSampleCost(
          options.analytic_jacobians, m, input_scale_, controls.row(r).transpose(),
          transforms6.row(r).transpose(), options.rotation_weight_mm_per_rad);
      ceres::LossFunction* loss =
          options.huber_scale_mm > 0.0 ? new ceres::HuberLoss(options.huber_scale_mm) : nullptr;
      problem.AddResidualBlock(cost, loss, mu.data(), sig.data(), psi.data());
    }
    ceres::Solver::Options solver_options;
    solver_options.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
    solver_options.max_num_iterations = options.max_refine_iterations;
    solver_options.num_threads = options.num_threads;
    solver_options.logging_type = ceres::SILENT;
    solver_options.minimizer_progress_to_stdout = false;
    solver_options.function_tolerance = 1e-10;
    solver_options.parameter_tolerance = 1e-10;
    ceres::Solver::Summary ceres_summary;
    ceres::Solve(solver_options, &problem, &ceres_summary);
    summary.refine_iterations = static_cast<int>(ceres_summary.iterations.size()) - 1;
    summary.refine_message = ceres_summary.BriefReport();
    bool finite = true;
    for (double v : mu) finite = finite && std::isfinite(v);
    for (double v : sig) finite = finite && std::isfinite(v);
    for (double v : psi) finite = finite && std::isfinite(v);
    if (finite && ceres_summary.final_cost <= ceres_summary.initial_cost) {
      for (int i = 0; i < m; ++i) {
        for (int k = 0; k < 3; ++k) centres_(i, k) = mu[3 * i + k];
        for (int k = 0; k < 6; ++k) weights_(i, k) = psi[6 * i + k];
        sigmas_[i] = std::abs(sig[i]);  // g depends on σ² only
      }
      UpdateCache();
    }
  }
  ComputeErrors(*this, controls, transforms6, &summary.final_rotation_rms_rad,
                &summary.final_translation_rms_mm, &summary.max_translation_error_mm);
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

namespace {
constexpr const char* kJawRbfFormat = "sinew.jaw_rbf";
}

void JawRbf::Save(const std::string& dir, const std::string& prefix) const {
  SINEW_CHECK(!empty()) << "saving an empty jaw RBF";
  MakeDirectories(dir);
  const int m = num_neurons();
  WriteNpy(JoinPath(dir, prefix + "_centres.npy"), MatrixToNpy(centres_, NpyDtype::kFloat64));
  WriteNpy(JoinPath(dir, prefix + "_sigmas.npy"), MakeNpy(NpyDtype::kFloat64, {m}, sigmas_.data()));
  WriteNpy(JoinPath(dir, prefix + "_weights.npy"), MatrixToNpy(weights_, NpyDtype::kFloat64));
  Json j = MakeJsonDocument(kJawRbfFormat, 1);
  j["num_neurons"] = m;
  j["input_scale"] = {input_scale_[0], input_scale_[1], input_scale_[2]};
  j["inputs"] = {"open", "lateral", "protrusion"};
  j["outputs"] = "axis_angle[3] rad, translation[3] mm (head_from_jaw relative to rest)";
  j["centres"] = prefix + "_centres.npy";
  j["sigmas"] = prefix + "_sigmas.npy";
  j["weights"] = prefix + "_weights.npy";
  WriteJson(JoinPath(dir, prefix + ".json"), j);
}

JawRbf JawRbf::Load(const std::string& dir, const std::string& prefix) {
  const std::string path = JoinPath(dir, prefix + ".json");
  const Json j = ReadJsonFormat(path, kJawRbfFormat, 1);
  const JsonReader r(j, path);
  const int m = r.Int("num_neurons");
  if (m < 1) r.Fail("num_neurons", "a positive integer");
  const Eigen::Vector3d scale = r.Vector3("input_scale");
  if (!(scale.minCoeff() > 0.0)) r.Fail("input_scale", "three positive numbers");
  auto read = [&](const std::string& key, const std::vector<int64_t>& shape) {
    const std::string file = JoinPath(dir, r.String(key));
    const NpyArray a = ReadNpy(file);
    CheckShape(a, shape, file);
    CheckFinite(a, file);
    return std::make_pair(a, file);
  };
  const auto [centres_npy, centres_file] = read("centres", {m, 3});
  const auto [sigmas_npy, sigmas_file] = read("sigmas", {m});
  const auto [weights_npy, weights_file] = read("weights", {m, 6});
  const std::vector<double> sig = NpyToVector(sigmas_npy);
  return JawRbf(NpyToMatrix(centres_npy, centres_file, 3),
                Eigen::Map<const Eigen::VectorXd>(sig.data(), m),
                NpyToMatrix(weights_npy, weights_file, 6), scale);
}

}  // namespace sinew
