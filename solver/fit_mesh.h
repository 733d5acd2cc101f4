#pragma once
// Single-frame mesh fit (direct manipulation, paper §7.2.3, DESIGN §5.6–§5.7): the pose θ (jaw
// controls, eye yaw/pitch) and strains γ whose rig mesh M(θ, γ) = LBS(T + B_P(θ) + E·AE'(γ, θ), θ)
// best fits a target skin mesh with the puppet's topology (head space, mm), on the face mask.
//
// The fit follows the shot solve's two steps on one frame, with the target known at every vertex:
//   1. pose step on pose-sensitive fit vertices (jaw + eye LBS weight ≥ pose_sensitive_min_weight,
//      strided to max_pose_vertices), bounds from the training ranges, with the strains
//      eliminated (variable projection: θ against any linear strain displacement on those rows),
//      so expression is not read as pose;
//   2. strain step on the fit vertices against the unposed target
//      y = UnposedStrainTarget(rows, θ, target), in the reduced form G = EᵀE (precomputed once per
//      model), b = Eᵀy (once per round), so an iteration costs O(S²)–O(S³), independent of N; the
//      rig's own AE' (Puppet::ProjectStrains), the AE prior and bounds from the training strain
//      range; the cost is StrainFrameCost, minimised as SolveStrainWindow does on one frame;
//   3. optional alternations: the shot solve's pose step (SolvePoseWindow) with the strains'
//      unposed displacement E·AE'(γ, θ) held fixed, then the strains again from the previous γ;
//      rounds stop early once the pose stops moving.
// A warm start (the previous θ, γ) starts both steps there: an interactive refit after a small
// edit of the target converges in a few iterations. docs/solver.md "Fitting one mesh".

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/json.h"
#include "core/mesh.h"
#include "model/puppet.h"
#include "solver/pose_step.h"
#include "solver/solve.h"
#include "solver/strain_step.h"

namespace sinew {

struct FitMeshOptions {
  FitMeshOptions();  // pose/strain defaults for a dense, noise-free target (see fit_mesh.cc)
  // Face-mask vertices (evenly strided) in the fit's data terms; 0: the whole mask. The strain
  // step's per-iteration cost does not depend on it; b = Eᵀy costs 3·K·S per round.
  int max_fit_vertices = 2000;
  // Pose-sensitive fit vertices (jaw + eye LBS weight ≥ pose_sensitive_min_weight) in the pose
  // step, evenly strided to at most this many.
  int max_pose_vertices = 300;
  double pose_sensitive_min_weight = 0.05;
  // The first pose step of every fit eliminates the strains instead of fixing them (variable
  // projection): on the pose rows it minimises min_g ‖y(θ) − E g‖² + ρ‖g‖² over θ alone, the
  // unposed target y(θ) against any linear strain displacement, by a projected Gauss–Newton on
  // the 7 pose parameters (Kaufman's Hessian JᵀJ − Bᵀ(EᵀE + ρI)⁻¹B, B = EᵀJ). A first pose at
  // γ = 0 reads expression as pose and needs several alternations to undo it; false: the shot
  // solve's pose step at γ = 0 (or at the warm start's strains) first.
  bool projected_pose_step = true;
  // A cold fit runs the projected step from two starts and keeps the lower cost: everything from
  // rest, and the jaw opening and eyes alone for this many iterations (lateral and protrusion
  // held at rest) before everything (0: the first start only). From rest a full Gauss–Newton
  // step on a wide-open, expressive target can overshoot lateral and protrusion into controls the
  // RBF jaw proxy was hardly trained on, whose cost has basins of its own (demo shot's 300 truth
  // meshes: 0.32 mm mean error from rest alone, 0.026 mm with both starts); on random rig poses
  // with large lateral and protrusion the staged start is the one that fails (docs/solver.md).
  int projected_open_first_iterations = 5;
  // Pose step (markers unused; one frame, so no acceleration terms). The defaults leave out the
  // jaw prior of the shot solve: a dense target sees the jaw directly.
  PoseStepOptions pose;
  // Strain step (AE prior weight, ridge, iterations; smoothness unused on one frame).
  StrainStepOptions strain;
  // The strain step on one frame: true, the same cost as SolveStrainWindow (StrainFrameCost) by
  // the same damped, bound-projected Gauss–Newton, with the Gauss–Newton matrix of
  // StrainFrameCost in float through the latent layers (strain.single_precision_hessian, the
  // default) or assembled in double by partition blocks through a Cholesky factor of G (about
  // 3x fewer flops than the dense products at S = 178); false, SolveStrainWindow.
  bool block_strain_solver = true;
  // The block solver also stops once an iteration lowers the strain cost (a mean squared unposed
  // vertex error, mm²) by less than strain_precision_mm²: the shot solve's relative tolerance
  // alone never triggers on an exactly reachable target, whose cost falls towards 0.
  double strain_precision_mm = 1e-4;
  // Extra rounds of (pose with the strains fixed, then strains) after the first.
  int alternations = 0;
  // Rounds stop when the pose step moved no pose parameter more than pose_tolerance (control
  // units / rad) and the strains were fitted at that pose already (an earlier round) or moved no
  // more than strain_tolerance.
  double pose_tolerance = 1e-5;
  double strain_tolerance = 1e-5;
  // Threads of one fit (0: all cores): the cold fit's two pose starts run side by side, and so
  // do the passes over the two blocks of fit vertices (FitMeshModel::fit_blocks). The result
  // does not depend on it. The shot solve, which fits many frames in parallel, uses 1.
  int threads = 0;
  void Check() const;  // Throws InputError naming the bad field.
};

// Everything that depends only on the puppet and the options, built once.
struct FitMeshModel {
  const Puppet* puppet = nullptr;
  std::vector<int> fit_ids;   // fit vertices (sorted)
  // Model rows (with E) of the fit vertices in kFitBlocks consecutive blocks of fit_ids, so
  // that the per-round passes over them (the unposed target, b = Eᵀy, the final error) run on
  // two threads; the blocks and their sums are the same whatever the thread count.
  static constexpr int kFitBlocks = 2;
  std::vector<PuppetRows> fit_blocks;
  std::vector<int> fit_block_begin;  // first position in fit_ids of each block, then #fit_ids
  Eigen::MatrixXd gram;              // S x S, G = EᵀE over the fit vertices
  std::vector<int> pose_ids;  // pose-step vertices (a subset of fit_ids)
  PoseStepModel pose_model;   // rows of pose_ids (target_columns index pose_ids)
  Eigen::VectorXd strain_lower, strain_upper;  // S, training range widened to contain 0
  // The reduced strain Hessian by partition blocks (AE' is block diagonal: lower and upper
  // muscles): muscle indices grouped lower first (`strain_order`, `num_lower` of them) and the
  // upper-triangular Q with QᵀQ = G(order, order) + gram_shift·I, gram_shift = w_r/w_d (+ a jitter
  // that keeps Q finite), so that Q⁻¹Q⁻ᵀb is the strain step's linear start.
  std::vector<int> strain_order;
  int num_lower = 0;
  Eigen::MatrixXd gram_factor;
  double gram_shift = 0;
  double gram_ridge_ratio = 0;  // w_r/w_d of the options the model was built with
  // The projected pose step: Cholesky of E_pᵀE_p + ρ_p I over the pose rows (E_p =
  // pose_model.strain_basis), ρ_p = w_r·#pose_ids / target weight.
  Eigen::LLT<Eigen::MatrixXd> pose_strain_llt;
  // Z = E_p L⁻ᵀ with LLᵀ = E_pᵀE_p + ρ_p I, in float: the Gauss–Newton matrix's strain term
  // BᵀK⁻¹B = (ZᵀJ)ᵀ(ZᵀJ) as one float product (the cost and gradient stay double).
  Eigen::MatrixXf pose_strain_whitened;
  // The pose step's bounds (training ranges widened to contain the rest pose); a warm start is
  // clamped to them.
  PoseParameters theta_lower = PoseParameters::Zero(), theta_upper = PoseParameters::Zero();
};

// Throws InputError on invalid options or a face-mask id out of range. An empty face mask
// stands for the whole mesh.
FitMeshModel MakeFitMeshModel(const Puppet& puppet, const FitMeshOptions& options);

// Where a fit starts (a previous solution: θ and γ of S muscles, muscle order).
struct FitMeshStart {
  PoseParameters theta = PoseParameters::Zero();
  Eigen::VectorXd gamma;
};

struct FitMeshResult {
  PoseParameters theta = PoseParameters::Zero();
  Eigen::VectorXd gamma;  // S, muscle order
  int rounds = 0;             // pose + strain rounds run (1 + alternations done)
  int pose_iterations = 0;    // Gauss–Newton (projected) and Ceres iterations, summed over rounds
  int strain_iterations = 0;  // Gauss–Newton sweeps, summed over rounds
  int iterations() const { return pose_iterations + strain_iterations; }
  double strain_cost = 0;     // final strain-step cost f(γ)
  // |M(θ, γ)_v − target_v| over the fit vertices, mm.
  double fit_error_mean_mm = 0, fit_error_max_mm = 0;
  double time_s = 0;  // the whole fit
  double pose_time_s = 0, strain_time_s = 0;  // of which the two steps
};

// target: N x 3 (head space, mm), the puppet's vertex order. `start` (optional) is a warm start.
// Throws InputError when the target is not N x 3 or not finite, or `start` has the wrong size or
// non-finite values.
FitMeshResult FitMesh(const FitMeshModel& model, const Eigen::MatrixX3d& target, const FitMeshOptions& options,
                      const FitMeshStart* start = nullptr);

// FitMesh's projected pose step alone: θ for a target given at the model's pose vertices
// (`pose_posed`, 3 × #pose_ids stacked in pose_ids order), from `start` (clamped to the bounds);
// `cold` adds the second start (FitMeshOptions::projected_open_first_iterations). `iterations`
// (optional) receives the Gauss–Newton iterations of both starts.
PoseParameters ProjectedPoseFit(const FitMeshModel& model,
                                const Eigen::VectorXd& pose_posed,
                                const FitMeshOptions& options,
                                const PoseParameters& start,
                                bool cold,
                                int* iterations = nullptr);

// The projected pose step's cost per pose vertex (mm²), F(θ) = min_g ‖y(θ) − E_p g‖² + ρ‖g‖²
// over the model's pose rows, `posed` their target (3 × #pose_ids, pose_ids order); with its
// exact gradient (7) on request. Exposed for gradient checks.
double ProjectedPoseCost(const FitMeshModel& model, const PoseParameters& theta, const Eigen::VectorXd& posed,
                         Eigen::VectorXd* gradient = nullptr);

// Vertex error |M(θ, γ)_v − target_v| over the face mask (the whole mesh when the mask is empty).
struct MeshError {
  double mean_mm = 0, max_mm = 0;
  int vertices = 0;
};
MeshError FaceMaskError(const Puppet& puppet, const PoseParameters& theta, const Eigen::VectorXd& gamma,
                        const Eigen::MatrixX3d& target);

// Throws InputError naming `name` unless `mesh` has the puppet's vertex count and faces (each
// face the same vertices in the same cyclic order) and finite vertices.
void CheckPuppetTopology(const Puppet& puppet, const TriMesh& mesh, const std::string& name);

// The "sinew.fit" v1 document (docs/formats.md): jaw controls and eye angles (rad), strains by
// muscle name, errors, iterations and times.
Json FitMeshToJson(const Puppet& puppet, const FitMeshModel& model, const FitMeshResult& result,
                   const MeshError& error);
// Reads a "sinew.fit" document as a warm start for this puppet: every jaw control, both eyes and
// every muscle by name; throws InputError naming the file and the field that is missing, unknown
// or not finite.
FitMeshStart ReadFitMeshStart(const std::string& path, const Puppet& puppet);

}  // namespace sinew
