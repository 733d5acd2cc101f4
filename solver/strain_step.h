#pragma once
// Strain step (DESIGN §5.7, paper §B.3): θ_t fixed, unknowns γ_t, in unposed space through the
// reduced normal equations, so an iteration costs O(S²)–O(S³) per frame, independent of N:
//
//   f_t(γ) = w_d/n (gᵀ G g − 2 gᵀ b_t + yᵀy) + w_a ‖g − γ‖² + w_r ‖γ‖² + w_p (γ − μ)ᵀP(γ − μ),
//   g = AE'(γ, θ_t)
//   F(γ_1…γ_n) = Σ_t f_t(γ_t) + w_s Σ_t ‖γ_t − γ_{t−1}‖²,   γ ∈ [strain_min, strain_max]
//
// G = EᵀE over the n solve rows (StrainGram), b_t = Eᵀ y_t with y_t the inverse-skinned target
// minus T + B_P(θ_t) (Puppet::UnposedStrainTarget). AE' and its Jacobian are the rig's own
// (Puppet::ProjectStrains). Minimised by red-black block Gauss–Newton: even frames, then odd
// frames, each a damped GN step on its own block with its neighbours fixed, with the strains
// that a bound holds left out of the step (FreeStrains), projected onto the bounds and kept only
// if it lowers the block's cost, so F decreases monotonically. Between Hessian rebuilds
// (StrainStepOptions::hessian_interval) a sweep reuses the frame's factored matrix with the
// exact gradient. The frames of one colour are independent and run on `threads` threads (0: all
// cores); the order of operations within a frame is fixed, so the result does not depend on them.

#include <Eigen/Core>
#include <vector>

#include "model/puppet.h"

namespace sinew {

struct StrainStepOptions;

struct StrainFrameData {
  PoseParameters theta = PoseParameters::Zero();
  Eigen::VectorXd b;  // Eᵀ y (S)
  double yy = 0;      // yᵀ y
  // The frame's own G when not empty (S × S), used instead of the window's shared one: a data
  // term whose rows change from frame to frame, e.g. the markers seen at this frame.
  Eigen::MatrixXd gram;
};

struct StrainWeights {
  double data = 1;  // w_d / n (already divided by the number of solve vertices)
  double autoencoder = 1, ridge = 0, smoothness = 0;
  // The strain prior w_p (γ − μ)ᵀ P (γ − μ), P the inverse of the training strains' covariance
  // (Puppet::strain_prior); off while `prior_precision` is null.
  double prior = 0;
  const Eigen::MatrixXd* prior_precision = nullptr;
  const Eigen::VectorXd* prior_mean = nullptr;
  bool has_prior() const { return prior > 0 && prior_precision != nullptr && prior_mean != nullptr; }
};

// f_t at γ (without the smoothness term); gradient and Gauss–Newton Hessian on request (its
// products in float with `single_precision_hessian`), and AE'(γ, θ_t) (`projected`). `gram` is the
// shared G, replaced by frame.gram when that is set. The gradient without the Hessian comes from
// StrainFrameGradient (no S × S Jacobian).
double StrainFrameCost(const Puppet& puppet,
                       const Eigen::MatrixXd& gram,
                       const StrainFrameData& frame,
                       const StrainWeights& w,
                       const Eigen::VectorXd& gamma,
                       Eigen::VectorXd* gradient = nullptr,
                       Eigen::MatrixXd* hessian = nullptr,
                       Eigen::VectorXd* projected = nullptr,
                       bool single_precision_hessian = false);

// ∇f_t at γ given g = AE'(γ, θ_t): 2(Aᵀv − w_a(g − γ) + w_r γ), v = w_d(Gg − b) + w_a(g − γ),
// with Aᵀv by one backward pass through the autoencoders (Puppet::ProjectStrainsVjp).
Eigen::VectorXd StrainFrameGradient(const Puppet& puppet,
                                    const Eigen::MatrixXd& gram,
                                    const StrainFrameData& frame,
                                    const StrainWeights& w,
                                    const Eigen::VectorXd& gamma,
                                    const Eigen::VectorXd& projected);

// The strains a bound-constrained Newton step may move: all but those at a bound that the
// gradient pushes outwards (projected Newton). Clamping a full step instead spoils the others'
// step: on the demo shot a tenth of the strains sit at a bound, and clamped full steps raised the
// cost in a third of the frames.
std::vector<int> FreeStrains(const Eigen::VectorXd& gamma,
                             const Eigen::VectorXd& gradient,
                             const Eigen::VectorXd& lower,
                             const Eigen::VectorXd& upper);

// The step minimising gᵀs + ½sᵀHs with the strains FreeStrains leaves out held (s_i = 0), by a
// Cholesky factor of H on the free strains; the caller projects γ + s onto the bounds.
Eigen::VectorXd BoundedNewtonStep(const Eigen::MatrixXd& H,
                                  const Eigen::VectorXd& gradient,
                                  const Eigen::VectorXd& gamma,
                                  const Eigen::VectorXd& lower,
                                  const Eigen::VectorXd& upper);

// The puppet's strain prior as StrainWeights reads it: P = (Σ + εI)⁻¹ with ε = `floor` × the
// mean of Σ's diagonal, and μ. Empty (no prior) when the puppet has none or `weight` is 0.
struct StrainPriorTerm {
  double weight = 0;
  Eigen::MatrixXd precision;
  Eigen::VectorXd mean;
  // Points `w` at this term, which must outlive it, at `scale` times its weight.
  void Apply(double scale, StrainWeights* w) const;
};
// The term of `prior` (empty: none) at `weight`, its covariance floored by `floor` × its mean
// variance before it is inverted.
StrainPriorTerm MakeStrainPriorTerm(const StrainPrior& prior, double weight, double floor);

// The window's strain prior by empirical Bayes (docs/solver.md, "The window's strain prior"):
// the Gaussian N(μ, Σ) under which the window's marker observations are most likely, with
// y_t = A_t γ_t + n, n ~ N(0, σ² I) and γ_t ~ N(μ, Σ), found by `iterations` steps of EM from
// `start` (its covariance floored by `floor` × its mean variance). `b` holds each frame's A_tᵀ y_t
// as a row (n × S) over the markers it sees, `gram` the Gram AᵀA of every marker and `missing`
// (empty, or one per frame) each frame's Gram of the markers it lacks; EM takes their positions
// as missing data, imputed from the frame's last posterior mean, so that every frame has the
// posterior covariance (gram/σ² + Σ⁻¹)⁻¹ and one factorisation serves the window. The training
// strains' Gaussian spans every expression of the dataset; a window's performance uses a few of
// them, and combinations the dataset lacks.
StrainPrior FitWindowStrainPrior(const Eigen::MatrixXd& b, const Eigen::MatrixXd& gram,
                                 const std::vector<Eigen::MatrixXd>& missing, double noise_mm,
                                 const StrainPrior& start, double floor, int iterations);

struct StrainWindowResult {
  Eigen::MatrixXd gamma;  // n × S
  int iterations = 0;
  double cost = 0;
};

// Starts from `initial` (n × S) when given, else from the linear solution of each frame,
// γ_t = clamp((w_d G + w_r I + w_p P)⁻¹ (w_d b_t + w_p P μ)) (AE'(γ) ≈ γ on the manifold; one factorisation of the
// shared G for the whole window, also for frames with a G of their own, which differs from it
// only by a few missing markers), which leaves Gauss–Newton only the AE's curvature to fix.
StrainWindowResult SolveStrainWindow(const Puppet& puppet,
                                     const Eigen::MatrixXd& gram,
                                     const std::vector<StrainFrameData>& frames,
                                     const StrainWeights& w,
                                     const Eigen::VectorXd& lower,
                                     const Eigen::VectorXd& upper,
                                     const StrainStepOptions& options,
                                     const Eigen::MatrixXd* initial = nullptr,
                                     int threads = 1);

}  // namespace sinew
