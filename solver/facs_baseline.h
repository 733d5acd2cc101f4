#pragma once
// The FACS-blendshape baseline (paper §8.1.2, DESIGN §5.9): a variant of Lewis & Anjyo 2010 that
// the sinew solve is measured against. The face is a linear blendshape rig in head space,
//
//   X(w) = T + D w,   w ∈ [0, 1]^K,
//
// T the puppet's neutral (3N, mm) and D (3N × K, mm per unit weight) deltas of K training meshes
// chosen by farthest-point sampling. Per window of frames (solver/windows.h) it minimises
//
//   Σ_t [ 1/M Σ_{k visible} ρ(‖S_k (T + D w_t) + o_k − m_{t,k}‖²) + α ‖w_t‖² ]
//     + λ (fps/60)² Σ_t ‖w_t − w_{t−1}‖²
//
// with ρ the Huber loss (scale `marker_loss_scale_mm`, as the sinew pose step), S_k o_k the
// marker embeddings of SolveMarkers and M the number of markers. The problem is a convex QP
// (strictly convex for α > 0) with box constraints, solved to its KKT conditions rather than
// approximately: projected Newton (Bertsekas 1982) over the whole window, the Newton step on the
// free variables through the block-tridiagonal reduced Hessian (K × K blocks per frame, coupled by
// the temporal term; block Cholesky), Armijo along the projection arc. First plain least squares
// (a QP: exact once the active set is found), then the Huber loss from there with reweighted
// Hessians (the weights' majoriser) and line search on the true cost, so the cost never
// increases. Windows are solved in parallel and cross-faded; results never depend on threads.
//
// Which shapes: the puppet's `facs_shapes`. Deltas of whole training meshes in head space (V − T,
// "posed") are the standard blendshape baseline, since a jaw-open training mesh then carries its
// jaw rotation; unposed deltas W⁻¹(V) − T carry no rigid jaw motion at all, and a rig of them
// cannot open the mouth. FarthestPointShapes picks posed shapes from training meshes;
// bench/solver_bench accuracy measures both kinds.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "model/puppet.h"
#include "solver/solve.h"
#include "solver/windows.h"

namespace sinew {

struct FacsBaselineOptions {
  WindowOptions window;  // the same windows and blending as the sinew solve
  MarkerFilterOptions marker_filter;  // the same temporal marker filter as the sinew solve
  // α: ridge on the weights, against the data term (mean squared marker residual, mm²).
  // Tuned on the training dataset's held-out clips (bench/solver_bench tune-facs), never on
  // benchmark shots; see docs/solver.md.
  double ridge_weight = 1e-4;
  // λ: velocity penalty on the weights at 60 fps (scaled by (fps/60)²), as the strain step.
  double smoothness_weight = 0.01;
  // Huber scale of marker residuals (mm); 0 gives plain least squares.
  double marker_loss_scale_mm = 1.0;
  // Projected Newton iterations per window and phase (least squares, then Huber); stop earlier
  // when the relative decrease of the window cost falls below `function_tolerance`.
  int max_iterations = 100;
  double function_tolerance = 1e-10;
  // Worker threads over windows (0: all cores). Results never depend on it.
  int threads = 0;
  void Check() const;  // Throws InputError naming the bad field.
};

// The blendshape rig: neutral T (N × 3) and deltas D (3N × K, stacked x0 y0 z0 x1 …).
struct FacsRig {
  Eigen::MatrixX3d neutral;
  Eigen::MatrixXd shapes;
  int num_vertices() const { return int(neutral.rows()); }
  int num_shapes() const { return int(shapes.cols()); }
  void Check() const;  // sizes and finiteness; InputError
};

// The puppet's neutral and `facs_shapes`; InputError when the puppet has none.
FacsRig FacsRigFromPuppet(const Puppet& puppet);

// Farthest-point sampling (on the face-mask rows) of head-space deltas V − T of candidate
// training meshes, the strongest first, as training's stage 6 does for unposed deltas.
// `candidates` is 3N × C (float, stacked deltas already minus T); returns the chosen column
// indices (at most K; fewer when fewer distinct shapes exist).
std::vector<int> FarthestPointShapes(const Eigen::MatrixXf& candidates,
                                     const std::vector<int>& face_mask,
                                     int K);

// Channels "facs/shape_000" … in the order of the weights.
std::vector<std::string> FacsChannels(int num_shapes);

// T + D w (N × 3, head space, mm).
Eigen::MatrixX3d FacsMesh(const FacsRig& rig, const Eigen::VectorXd& weights);

struct FacsWindowSummary {
  Window window;
  int iterations = 0;  // projected Newton iterations, both phases
  double cost = 0;            // final window cost
  double time_s = 0;
};

struct FacsSolveSummary {
  int frames = 0, markers = 0, shapes = 0;
  MarkerFilterStats marker_filter;
  // Per frame: mean distance (mm) of visible markers to the rig's markers; −1 when none.
  std::vector<double> marker_residual_mm;
  // Per frame: weights at 0 and at 1 (active bounds).
  std::vector<int> weights_at_lower, weights_at_upper;
  std::vector<FacsWindowSummary> windows;
  double total_s = 0;
  double mean_marker_residual_mm() const;
  Json ToJson() const;  // solve_report.json body
};

struct FacsSolveResult {
  std::vector<std::string> channels;  // FacsChannels(K)
  Eigen::MatrixXd values;             // F × K weights in [0, 1]
  FacsSolveSummary summary;
};

// Solves the markers onto the rig. Markers as for Solve() (MatchMarkers); an empty frame range,
// no markers, a visible non-finite sample or a rig without shapes throws InputError.
FacsSolveResult SolveFacsBaseline(const FacsRig& rig,
                                  const SolveMarkers& markers,
                                  const FacsBaselineOptions& options);

// ---- Building blocks (exposed for tests). ----

// min_w  wᵀ A w − 2 bᵀ w  subject to lower ≤ w ≤ upper, A symmetric positive definite (K × K).
// Projected Newton from `w` (updated in place, projected first); returns the iterations used.
// On return the KKT conditions hold to round-off: g = A w − b is ≈ 0 on free variables, ≥ 0 at
// lower and ≤ 0 at upper bounds.
int SolveBoxQp(const Eigen::MatrixXd& A,
               const Eigen::VectorXd& b,
               double lower,
               double upper,
               int max_iterations,
               Eigen::VectorXd* w);

}  // namespace sinew
