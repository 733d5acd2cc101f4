#pragma once
// The jaw proxy χ (§5.5): a normalised Gaussian RBF network from the 3 jaw controls
// c = (open, lateral, protrusion) to the 6-D rigid jaw transform
// [axis-angle (3, rad), translation (3, mm)] = head_from_jaw relative to rest.
//
//   χ(p) = Σ_i ψ_i g_i(p) / Σ_i g_i(p),   g_i(p) = exp(−σ_i² ‖(p − μ_i) ⊘ s‖²)
//
// μ_i (3) are centres in control units, σ_i (scalar) inverse widths, ψ_i (6) output weights and
// s (3) a fixed per-control scale: the extent (max − min) of each control over the training set
// (1 where a control never varies). Dividing by s makes σ comparable across controls whatever
// their units (the paper's single σ per neuron assumes commensurate inputs). Evaluation subtracts
// the smallest exponent before exponentiating, which leaves χ unchanged and keeps it finite far
// from every centre (there χ tends to the ψ of the nearest centre).

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace ceres {
class CostFunction;
}

namespace sinew {

struct JawRbfOptions {
  // Number of neurons M (§5.5: 50).
  int num_neurons = 50;
  // k-means++ seeding and Lloyd iterations on the scaled controls.
  int kmeans_iterations = 30;
  uint64_t seed = 1;
  // Width of neuron i = width_factor × (distance from μ_i to its nearest other centre, in scaled
  // units); σ_i = 1 / width. Larger factors give smoother, more overlapping kernels.
  double width_factor = 1.0;
  // Ridge on the output weights of the linear solve (weights are solved as offsets from the mean
  // output, so the ridge pulls towards the mean transform, not towards zero).
  double ridge = 1e-9;
  // Residual weight of rotation against translation, mm per radian (a jaw rotation of 1 rad moves
  // the incisors by about this much), so one residual mixes commensurate units.
  double rotation_weight_mm_per_rad = 100.0;
  // Joint refinement of μ, σ, ψ with Ceres after the linear solve.
  bool refine = true;
  int max_refine_iterations = 50;
  // Huber scale on the weighted 6-D residual, mm; 0: plain least squares.
  double huber_scale_mm = 0.0;
  // Analytic cost Jacobians in the refinement; false uses DynamicAutoDiffCostFunction (slower,
  // kept as the reference the analytic one is tested against).
  bool analytic_jacobians = true;
  int num_threads = 1;

  void Check() const;  // Throws InputError naming the bad field.
};

struct JawRbfFitSummary {
  int num_samples = 0;
  int num_neurons = 0;
  // After the linear solve and after refinement: RMS over samples of the rotation error (rad,
  // norm of the axis-angle difference) and translation error (mm, Euclidean).
  double initial_rotation_rms_rad = 0.0, initial_translation_rms_mm = 0.0;
  double final_rotation_rms_rad = 0.0, final_translation_rms_mm = 0.0;
  double max_translation_error_mm = 0.0;
  int refine_iterations = 0;
  std::string refine_message;
  double seconds = 0.0;
};

class JawRbf {
 public:
  JawRbf() = default;
  // centres M x 3 (control units), sigmas M, weights M x 6, input_scale 3 (> 0).
  // Throws InputError on inconsistent shapes or non-finite values.
  JawRbf(const Eigen::MatrixX3d& centres,
         const Eigen::VectorXd& sigmas,
         const Eigen::MatrixXd& weights,
         const Eigen::Vector3d& input_scale);

  int num_neurons() const { return static_cast<int>(sigmas_.size()); }
  bool empty() const { return sigmas_.size() == 0; }
  // M x 3, M, M x 6, 3.
  const Eigen::MatrixX3d& centres() const { return centres_; }
  const Eigen::VectorXd& sigmas() const { return sigmas_; }
  const Eigen::MatrixXd& weights() const { return weights_; }
  const Eigen::Vector3d& input_scale() const { return input_scale_; }

  // out6 = χ(controls) = [axis-angle (rad), translation (mm)].
  void Evaluate(const double* controls, double* out6) const;
  // The same for any scalar type (ceres::Jet); equals the double version for T = double.
  template <typename T>
  void Evaluate(const T* controls, T* out6) const;
  // ∂χ/∂c, 6 x 3, closed form:  J = Σ_i w_i (ψ_i − χ) a_iᵀ,  w_i = g_i / Σ g,
  // a_i = −2 σ_i² (p − μ_i) ⊘ s².
  Eigen::Matrix<double, 6, 3> Jacobian(const double* controls) const;

  // Fits χ to samples: controls K x 3, transforms6 K x 6 (axis-angle, translation). Needs
  // K ≥ num_neurons and at least num_neurons distinct controls; throws InputError otherwise or on
  // non-finite input. Deterministic for a seed. §6 / DESIGN §5.4 step 5.
  JawRbfFitSummary Fit(const JawRbfOptions& options,
                       const Eigen::MatrixX3d& controls,
                       const Eigen::MatrixXd& transforms6);

  // Files in `dir`: <prefix>.json (format "sinew.jaw_rbf", version 1, input_scale, file names),
  // <prefix>_centres.npy (M,3), <prefix>_sigmas.npy (M,), <prefix>_weights.npy (M,6), float64.
  void Save(const std::string& dir, const std::string& prefix) const;
  // Throws InputError naming the file on a bad format, shape or value.
  static JawRbf Load(const std::string& dir, const std::string& prefix);

 private:
  Eigen::MatrixX3d centres_;  // M x 3, μ_i in control units
  Eigen::VectorXd sigmas_;    // M, σ_i
  Eigen::MatrixXd weights_;   // M x 6, ψ_i
  Eigen::Vector3d input_scale_ = Eigen::Vector3d::Ones();
  // Row-major copies and 1/s for evaluation, rebuilt by UpdateCache().
  std::vector<double> centres_flat_, weights_flat_;
  Eigen::Vector3d inv_scale_ = Eigen::Vector3d::Ones();
  void UpdateCache();
};

namespace internal {

// χ with parameters and input of possibly different scalar types, computed in type R.
// centres 3M (row-major x y z per neuron), sigmas M, weights 6M (row-major), inv_scale 3 = 1/s.
template <typename R, typename P, typename Q>
void EvaluateJawRbf(int num_neurons,
                    const P* centres,
                    const P* sigmas,
                    const P* weights,
                    const double* inv_scale,
                    const Q* controls,
                    R* out6) {
  using std::exp;
  // Exponent e_i = σ_i² ‖(p − μ_i) ⊘ s‖²; two passes so no buffer is needed.
  auto exponent = [&](int i) {
    R d2 = R(0.0);
    for (int k = 0; k < 3; ++k) {
      const R u = (R(controls[k]) - R(centres[3 * i + k])) * inv_scale[k];
      d2 += u * u;
    }
    const R s = R(sigmas[i]);
    return R(s * s * d2);
  };
  R e_min = exponent(0);
  for (int i = 1; i < num_neurons; ++i) {
    const R e = exponent(i);
    if (e < e_min) e_min = e;
  }
  R total = R(0.0);
  for (int k = 0; k < 6; ++k) out6[k] = R(0.0);
  for (int i = 0; i < num_neurons; ++i) {
    const R g = exp(e_min - exponent(i));
    total += g;
    for (int k = 0; k < 6; ++k) out6[k] += R(weights[6 * i + k]) * g;
  }
  for (int k = 0; k < 6; ++k) out6[k] /= total;
}

// The refinement residual of one sample: weights ⊙ (χ(controls) − target6), weights =
// (rotation_weight × 3, 1 × 3). Parameter blocks: centres[3M], sigmas[M], output weights[6M], all
// row-major per neuron. `analytic` picks the closed-form Jacobian, otherwise autodiff.
ceres::CostFunction* CreateJawRbfSampleCost(bool analytic,
                                            int num_neurons,
                                            const Eigen::Vector3d& input_scale,
                                            const Eigen::Vector3d& controls,
                                            const Eigen::Matrix<double, 6, 1>& target6,
                                            double rotation_weight);

}  // namespace internal

template <typename T>
void JawRbf::Evaluate(const T* controls, T* out6) const {
  internal::EvaluateJawRbf<T>(num_neurons(), centres_flat_.data(), sigmas_.data(),
                              weights_flat_.data(), inv_scale_.data(), controls, out6);
}

}  // namespace sinew
