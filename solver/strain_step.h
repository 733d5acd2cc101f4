#pragma once
// Strain step (DESIGN §5.7, paper §B.3): θ_t fixed, unknowns γ_t, in unposed space through the
// reduced normal equations, so an iteration costs O(S²)–O(S³) per frame, independent of N:
//
//   f_t(γ) = w_d/n (gᵀ G g − 2 gᵀ b_t + yᵀy) + w_a ‖g − γ‖² + w_r ‖γ‖²,   g = AE'(γ, θ_t)
//   F(γ_1…γ_n) = Σ_t f_t(γ_t) + w_s Σ_t ‖γ_t − γ_{t−1}‖²,   γ ∈ [strain_min, strain_max]
//
// G = EᵀE over the n solve rows (StrainGram), b_t = Eᵀ y_t with y_t the inverse-skinned target
// minus T + B_P(θ_t) (Puppet::UnposedStrainTarget). AE' and its Jacobian are the rig's own
// (Puppet::ProjectStrains). Minimised by red-black block Gauss–Newton: even frames, then odd
// frames, each a damped GN step on its own block with its neighbours fixed, projected onto the
// bounds and kept only if it lowers the block's cost, so F decreases monotonically. The order of
// operations is fixed, so the result does not depend on threads.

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
};

// f_t at γ (without the smoothness term); gradient and Gauss–Newton Hessian on request. `gram`
// is the shared G, replaced by frame.gram when that is set.
double StrainFrameCost(const Puppet& puppet, const Eigen::MatrixXd& gram, const StrainFrameData& frame,
                       const StrainWeights& w, const Eigen::VectorXd& gamma,
                       Eigen::VectorXd* gradient = nullptr, Eigen::MatrixXd* hessian = nullptr);

struct StrainWindowResult {
  Eigen::MatrixXd gamma;  // n × S
  int iterations = 0;
  double cost = 0;
};

// Starts from `initial` (n × S) when given, else from the linear solution of each frame,
// γ_t = clamp((w_d G + w_r I)⁻¹ w_d b_t) (AE'(γ) ≈ γ on the manifold; one factorisation of the
// shared G for the whole window), which leaves Gauss–Newton only the AE's curvature to fix.
StrainWindowResult SolveStrainWindow(const Puppet& puppet, const Eigen::MatrixXd& gram,
                                     const std::vector<StrainFrameData>& frames, const StrainWeights& w,
                                     const Eigen::VectorXd& lower, const Eigen::VectorXd& upper,
                                     const StrainStepOptions& options,
                                     const Eigen::MatrixXd* initial = nullptr);

}  // namespace sinew
