#pragma once
// Accuracy of a solve against ground truth (DESIGN §8; what `sinew eval` and bench/solver_bench
// report): vertex errors on the face mask (mm) of the solved meshes and of the pseudo-inverse
// targets alone, jitter (mean vertex acceleration) of solve and truth, and seam continuity in
// the window blend regions.

#include <Eigen/Core>
#include <vector>

#include "core/json.h"
#include "model/puppet.h"
#include "model/training.h"
#include "solver/pseudo_inverse.h"
#include "solver/solve.h"
#include "solver/windows.h"

namespace sinew {

// Mean and max of ‖solved_v − truth_v‖ over the mask vertices of every frame (mm). Both
// sequences F meshes of N × 3; InputError on mismatched sizes or a mask vertex outside N.
VertexErrorStats MeshVertexErrors(const std::vector<Eigen::MatrixX3d>& solved,
                                  const std::vector<Eigen::MatrixX3d>& truth,
                                  const std::vector<int>& face_mask);

// Per frame t (0 < t < F−1): mean over the mask of ‖V_{t+1} − 2V_t + V_{t−1}‖ (mm/frame²);
// 0 at the first and last frame.
std::vector<double> FrameAccelerations(const std::vector<Eigen::MatrixX3d>& meshes,
                                       const std::vector<int>& face_mask);
// Mean of FrameAccelerations over frames 1 … F−2 (the `jitter` of sinew eval); 0 when F < 3.
double MeanVertexAcceleration(const std::vector<Eigen::MatrixX3d>& meshes, const std::vector<int>& face_mask);

// The pseudo-inverse targets alone (solver/pseudo_inverse.h with `options`, on the markers
// filtered with `filter` as the solve filters them) at the mask vertices against truth: frame t
// of `truth` is markers row t + marker_row_offset (frames outside the markers are skipped).
VertexErrorStats TargetVertexErrors(const Puppet& puppet,
                                    const SolveMarkers& markers,
                                    const std::vector<Eigen::MatrixX3d>& truth,
                                    const std::vector<int>& face_mask,
                                    int marker_row_offset = 0,
                                    const MarkerFilterOptions& filter = MarkerFilterOptions(),
                                    const PseudoInverseOptions& options = PseudoInverseOptions());

// The rig's floor: each truth frame at its pose theta[t] with the strain displacement g free
// (any vector of S: no autoencoder, no bounds) fitted by linear least squares to the truth on
// the mask vertices. M(θ, g) = LBS(T + B_P(θ) + E g, θ) is affine in g at fixed θ and the rig's
// AE'(γ) is one such g, so no solve through this puppet at these poses fits the truth better in
// the least-squares sense. `theta` and `truth` are the same frames; frames run in parallel.
VertexErrorStats RigFloorErrors(const Puppet& puppet,
                                const std::vector<PoseParameters>& theta,
                                const std::vector<Eigen::MatrixX3d>& truth,
                                const std::vector<int>& face_mask,
                                int threads = 1);

// Seams: frames shared by two windows (blend regions) against the others. A step at a window
// boundary shows as a spike of the per-frame mean vertex acceleration there.
struct SeamReport {
  int blend_frames = 0, other_frames = 0;
  double max_acceleration_blend = 0, max_acceleration_other = 0;  // solve, mm/frame²
  double mean_acceleration_blend = 0, mean_acceleration_other = 0;
  double truth_max_acceleration_blend = 0;  // the truth's own, same frames
  Json ToJson() const;
};
// Frames 1 … F−2 only; a frame is in a blend region when at least two windows cover it.
SeamReport EvaluateSeams(const std::vector<Eigen::MatrixX3d>& solved,
                         const std::vector<Eigen::MatrixX3d>& truth,
                         const std::vector<int>& face_mask,
                         const std::vector<Window>& windows);

struct EvaluateSolveOptions {
  // With both set: also the pseudo-inverse targets alone, from the markers the solve used; frame
  // t of the solve is markers row t + marker_row_offset.
  const Puppet* puppet = nullptr;
  const SolveMarkers* markers = nullptr;
  int marker_row_offset = 0;
  // The markers are filtered as the solve filters them (SolveOptions::marker_filter) first.
  MarkerFilterOptions marker_filter;
  PseudoInverseOptions pseudo_inverse;
  // The solve's windows (solve_report.json): seam report when there are at least two.
  std::vector<Window> windows;
};

struct SolveEvaluation {
  int frames = 0;
  int face_mask_vertices = 0;
  VertexErrorStats solve;             // solved meshes vs truth (mm)
  std::vector<double> frame_mean_mm;  // per frame mean over the mask
  bool has_targets = false;
  VertexErrorStats targets;           // pseudo-inverse targets alone
  double jitter_solve = 0, jitter_truth = 0;  // mean vertex acceleration, mm/frame²
  bool has_seams = false;
  SeamReport seams;
  // The `sinew eval --json` body: frames, face_mask_vertices, solve_vertex_error,
  // target_vertex_error, jitter_mm_per_frame2, seams (each error {mean_mm, max_mm, samples}).
  Json ToJson() const;
};

// Everything above for one solve. `solved` and `truth` are the same F frames (N × 3 each).
SolveEvaluation EvaluateSolve(const std::vector<Eigen::MatrixX3d>& solved,
                              const std::vector<Eigen::MatrixX3d>& truth,
                              const std::vector<int>& face_mask,
                              const EvaluateSolveOptions& options = EvaluateSolveOptions());

}  // namespace sinew
