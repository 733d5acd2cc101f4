#pragma once
// The Animatomy solve (paper §7.1, DESIGN §5.5–§5.8): stabilised head-space markers → per-frame
// pose θ_t (jaw controls, eye angles) and strains γ_t of the puppet.
//
//   1. Pseudo-inverse targets (solver/pseudo_inverse.h) at a few hundred solve vertices (the face
//      mask, subsampled, plus the vertices of every marker's triangle), all frames at once.
//   2. Pose step (§5.6, solver/pose_step.h) per window: each frame's pose first fitted to its
//      target (fit-mesh's projected pose step, solver/fit_mesh.h), then Ceres over θ_t with the
//      strains eliminated on the markers, pupil and teeth 2D terms, temporal acceleration.
//   3. Strain step (§5.7, solver/strain_step.h) per window: θ_t fixed; γ_t by block Gauss–Newton
//      on the reduced unposed normal equations (G = EᵀE, b_t = Eᵀy_t), AE prior, bounds, smoothing.
//   4. Windows are solved in parallel and cross-faded (solver/windows.h); within a window the
//      strain step's sweeps and the per-frame set-up also run on all threads, so that the last
//      windows do not leave a thread idle. The pose starts of step 2 are fitted for all frames
//      at once, before the windows.
//
// The solve is a pure function of its inputs: no result depends on `threads`.

#include <Eigen/Core>
#include <map>
#include <string>
#include <vector>

#include "capture/marker_layout.h"
#include "capture/tracks.h"
#include "core/json.h"
#include "model/puppet.h"
#include "solver/marker_filter.h"
#include "solver/pose_step.h"
#include "solver/pseudo_inverse.h"
#include "solver/windows.h"

namespace sinew {

struct PoseStepOptions {
  // Weight of a target-vertex coordinate residual (per mm) on pose-sensitive solve vertices;
  // the sum is normalised by the number of those vertices, so this is a per-vertex mean.
  // 0 by default: the pseudo-inverse targets carry the training prior's reading of the jaw (a
  // blend of training shapes), measured to bias it (docs/solver.md); the markers are the data.
  double target_weight = 0.0;
  // Weight of a marker residual (per mm), normalised by the number of markers.
  double marker_weight = 1.0;
  // Huber scale of marker residuals (mm): a marker further than this pulls linearly, not
  // quadratically, so one bad marker cannot drag the jaw.
  double marker_loss_scale_mm = 1.0;
  // Acceleration penalties w‖θ_{t−1} − 2θ_t + θ_{t+1}‖² at 60 fps (scaled by (fps/60)², so the
  // same weight means the same physical smoothness at other rates): the jaw's opening and
  // lateral angles per rad/frame², its protrusion per mm/frame², the eyes per rad/frame². Speech
  // opens and shuts the jaw within a dozen frames and stops it hard at closure: 50 on every
  // control rounded the ICT world's closures to 0.14 rad open and flattened protrusion (jaw open
  // error 0.043 / 0.055 rad rms, protrusion 0.37 / 0.43 mm; solve 0.142 / 0.156 mm). Swept on
  // that world's two shots (docs/solver.md, "The jaw's smoothness"): 3 and 0.03 give 0.007 /
  // 0.010 rad, 0.074 / 0.082 mm and 0.118 / 0.125 mm, the demo shots as good or better.
  double jaw_acceleration_weight = 3.0;
  double jaw_protrusion_acceleration_weight = 0.03;
  // The eyes: small, since saccades are fast, but not 0, so that the lids alone (without pupil
  // tracks) do not shake the gaze: 0 / 1 / 3 / 10 on the ICT world 0.118 / 0.116 / 0.116 /
  // 0.117 and 0.125 / 0.123 / 0.123 / 0.123 mm, the demo shots equal or 0.001 mm lower at 1.
  double eye_acceleration_weight = 1.0;
  // Pull of the eye angles towards straight ahead (per rad², normalised like the targets). Without
  // pupil tracks the eyes are seen only through the lids, which expressions move as well.
  double eye_prior_weight = 0.0;
  // Gaussian prior on the lateral and protrusion jaw controls around what the training poses show
  // at the frame's opening (Puppet::CoupledJaw), with the spread seen in training (σ = range /
  // 4): w ((c − m(c_open)) / σ)², w in mm² against the mean squared marker error. Lips pushed
  // forward or sideways by muscles look like a protruded or shifted jaw. ICT world (1,200
  // frames, two 400-frame shots): 0.02 / 0.1 / 0.3 / 1 → 0.151 / 0.138 / 0.141 / 0.143 mm and
  // 0.191 / 0.168 / 0.166 / 0.171 mm; at 0.3 the opening's error is 0.030 rad rms (0.051 at 0.02).
  double jaw_prior_weight = 0.3;
  // 2D pupil terms (when the shot has pupils2d/ and the puppet knows its pupils): weight per
  // pixel of reprojection error, and the Huber scale (px) beyond which a detection pulls linearly.
  double pupil_weight = 1.0;
  double pupil_loss_scale_px = 2.0;
  // 2D lower-incisor terms (when the shot has teeth2d/ and the puppet knows its incisors): the
  // teeth are the jaw bone seen directly, where the markers sit on skin a muscle also moves.
  // Weight per pixel and Huber scale (px). Unlike the pupils (the only data on the eyes) the
  // teeth share the jaw with 340 markers (weighted 1/√M per mm each): at 1 per px one incisor
  // outweighed them all and, seen from two cameras almost edge-on to protrusion, dragged the jaw
  // into poses the RBF jaw proxy was never trained on (demo shot: 0.089 → 0.103 mm). At 0.03 a
  // pixel weighs about as much as a few markers: 0.086 mm; 0.003–0.1 gave 0.086–0.094
  // (docs/solver.md, "Teeth").
  double teeth_weight = 0.03;
  double teeth_loss_scale_px = 2.0;
  // Vertices whose LBS weight on the jaw and eyes is at least this are pose-sensitive.
  double pose_sensitive_min_weight = 0.05;
  // The first pose step of every window eliminates the strains instead of fixing them at 0
  // (variable projection, MakeProjectedPoseCost): targets and markers are compared in unposed
  // space with whatever linear strain displacement fits them best, so a lip pushed forward by a
  // muscle is not read as a protruded jaw. Markers enter least squares there (the pseudo-inverse
  // has already left out the outliers), with the same weights as below. Alternation rounds fit
  // the pose with the strains' displacement held fixed. false: the first pose step at γ = 0.
  bool project_strains = true;
  // Ridge on the eliminated strains, ρ = projection_ridge · Σ row weights² (the targets' and
  // markers' weights below; γ unitless).
  double projection_ridge = 1e-5;
  // Iterations of the plain pose step (γ = 0, markers under the Huber loss) that give the
  // projected step its start when SolveOptions::pose_start_from_targets is off (0: start at the
  // rest pose), and the projected step's own cap (0: max_iterations). Measured on the demo-scale
  // shot (11,910 vertices, 300 frames, triangulated markers): from the rest pose with 30 projected
  // iterations 0.112 mm mean vertex error and 55 s of pose step; from 30 plain iterations, then 10
  // projected, 0.078 mm and 18 s. From the target pose start 5 projected iterations leave the demo
  // shot's error where 10 did (0.0400 mm; 3: 0.0403, 1: 0.0430) in two thirds of the pose step's
  // time (9.6 → 6.6 s).
  int projected_start_iterations = 30;
  int projected_max_iterations = 5;
  // Ceres iterations per pose step. The small benchmark's shots (little expression) lose nothing
  // at 8, but on the demo-scale shot 10 iterations raised the mean vertex error from 0.112 to
  // 0.160 mm.
  int max_iterations = 30;
  // Ceres stops when the relative cost decrease of an iteration falls below this.
  double function_tolerance = 1e-7;
  void Check() const;  // Throws InputError naming the bad field.
};

struct StrainStepOptions {
  // Data term ‖E AE'(γ,θ) − y‖² in unposed space, divided by the number of solve vertices (mm²).
  // A tenth of the markers' weight: the targets are a linear reading of the markers through the
  // training prior (0.036–0.040 mm from truth on the benchmark shots, above the solve itself), so
  // they fill in between the markers and the markers decide. Chosen with autoencoder_weight on
  // two validation shots (seeds 505, 606; not the benchmark's), 1 / 0.1 → 0.1 / 0.01: every
  // marker set lower, triangulated 0.0267 / 0.0242 → 0.0208 / 0.0207 mm, 0.2 mm 3D markers
  // 0.0324 / 0.0290 → 0.0292 / 0.0284, 20% dropouts 0.0349 / 0.0315 → 0.0325 / 0.0310.
  double target_weight = 0.1;
  // Markers directly, in unposed space at the solved pose, in the same units (per-marker mean):
  // w_m/M Σ_k ‖E_k AE'(γ, θ) − y_k‖², E_k the marker's blended rows and y_k its inverse-skinned
  // observation (minus its offset) less T + B_P(θ); the pseudo-inverse's outliers left out. The
  // targets interpolate between markers with the training prior; the markers are the
  // measurement. 0: targets only.
  double marker_weight = 1.0;
  // AE prior w‖AE'(γ, θ) − γ‖² (γ unitless). The rig's forward model is AE' already; the prior
  // only keeps γ near the strains AE' reproduces. 0.1 held the truth-mesh fit of the benchmark
  // shots at 0.019–0.023 mm against 0.011–0.012 without it (docs/benchmarks.md).
  double autoencoder_weight = 0.01;
  // Velocity smoothness w‖γ_t − γ_{t−1}‖² (at 60 fps, scaled by (fps/60)²), for markers whose
  // noise (MarkerFilterStats::noise_mm, estimated from the raw markers) is at most
  // smoothness_noise_mm; noisier markers get w·(σ̂ / smoothness_noise_mm)²: the data term is in
  // mm², so a prior keeps its weight against it only if it grows with the noise variance.
  // Chosen on two validation shots (not the benchmark's; docs/solver.md, "Marker filtering"):
  // 0.05 at 0.026 mm (triangulated) and 0.3 at 0.2 mm. 0: never scaled.
  double smoothness_weight = 0.05;
  double smoothness_noise_mm = 0.08;
  // Ridge w‖γ‖², keeps the reduced system well posed where solve rows do not see a muscle.
  double ridge_weight = 1e-5;
  // The strain prior (Puppet::strain_prior, the training strains as a Gaussian N(μ, Σ)):
  // w_p (γ − μ)ᵀ(Σ + εI)⁻¹(γ − μ) with w_p = prior_weight · σ² / M, the maximum a posteriori
  // weight of M markers of noise σ against the prior (σ the markers' estimated noise, at least
  // prior_noise_floor_mm, for the model error a marker also carries); ε = prior_floor × the mean
  // strain variance keeps directions the training never moved from being frozen. 0: off (also
  // for a puppet without one).
  double prior_weight = 0.1;
  double prior_noise_floor_mm = 0.1;
  double prior_floor = 0.01;
  // Each window's strain prior fitted to its own markers by empirical Bayes, in place of the
  // training strains' Gaussian: FitWindowStrainPrior, window_prior_iterations EM steps from the
  // training's Gaussian, with the markers' noise as the strain step reads them
  // (MarkerFilterStats::kept_noise_fraction × the estimated noise, at least
  // prior_noise_floor_mm), re-fitted at each round's pose; then w_p = window_prior_weight · σ²/M
  // and ε = window_prior_floor × its mean variance. A performance moves a few of the dataset's
  // expressions at a time and combines them in ways the dataset lacks, so the window's own
  // Gaussian is both tighter and truer than the training's. EM run to convergence over-fits the
  // window's noise (demo 3D rows 0.020 / 0.027 mm at 10 steps, 0.021 / 0.029 at 40). Only for
  // markers whose estimated noise (MarkerFilterStats::noise_mm) is at least
  // window_prior_min_noise_mm: precise markers determine the strains a window moves, and its
  // Gaussian fitted to them adds its own estimation error (the end-to-end test's 0.025 mm
  // triangulated markers: 0.027 against 0.026 mm). Chosen on both benchmarks (docs/solver.md,
  // "The window's strain prior"). false: the training strains' Gaussian at prior_weight.
  bool window_prior = true;
  double window_prior_min_noise_mm = 0.08;
  double window_prior_weight = 1.0;
  double window_prior_floor = 1e-4;
  int window_prior_iterations = 10;
  // The strain bounds: the training range widened by this fraction of its width on each side.
  // A dataset samples the actor's range of motion; a performance combines its actions, and a
  // curve that two actions both stretch goes past either one's range (on the ICT world held to
  // the training range, fit-mesh on a held-out truth frame stops at 0.44 mm, at 0.15 widened by
  // half; docs/decisions.md). 0: the training range itself.
  double bound_margin = 0.5;
  // Block Gauss–Newton sweeps at most (each frame solved with its neighbours at the previous
  // iterate; strains held at a bound they are pushed against leave the frame's system), and the
  // stop: a sweep that lowers the window cost by less than function_tolerance of it ends the
  // step. How many sweeps a window needs depends on the puppet: the demo shot's windows stop
  // after 4 and 2 (first and alternation round; 0.0386 mm), the end-to-end test's small puppet,
  // with a third of its strains at a bound, runs all 6 (0.166 mm, jitter 0.034 mm/frame²; with
  // 3 fixed sweeps 0.198 mm and 0.087). 0.02 instead of 0.03: the same on both, the paper-scale
  // solve 92 instead of 99 fps; 0.05: demo shot 0.0401 mm.
  int max_iterations = 6;
  // A frame's Gauss–Newton matrix (autoencoder Jacobian, AᵀGA, factorisation: most of a sweep's
  // cost) is rebuilt every this many sweeps in rounds that start from earlier strains (the
  // alternation); the sweeps between reuse its factor with the exact gradient, and rebuild it
  // when that step does not lower the cost. 1: every sweep. Demo shot: 3 (one rebuilt and two
  // reused per round) 0.0386 mm in 0.9× the time of 1.
  int hessian_interval = 3;
  // The Gauss–Newton matrix's products (AᵀGA by partition blocks) in single precision: twice the
  // SIMD width, a relative error near 1e-7 in a model whose steps are accepted only when the
  // exact (double) cost falls. Demo shot: 0.0387 mm either way, the strain step 13% faster.
  bool single_precision_hessian = true;
  double function_tolerance = 0.03;
  void Check() const;
};

struct SolveOptions {
  WindowOptions window;  // length 240, overlap 24 (DESIGN §5.8)
  // The markers are filtered in time before anything reads them (solver/marker_filter.h: robust
  // local quadratic, each marker's half-width chosen from its samples; half_width_frames 0 turns
  // it off).
  MarkerFilterOptions marker_filter;
  PseudoInverseOptions pseudo_inverse;
  // The targets' σ_n from the markers: MarkerFilterStats::kept_noise_fraction (the share of white
  // noise the marker filter keeps) × the markers' estimated noise, at least target_noise_floor_mm, instead
  // of pseudo_inverse.noise_mm. A fixed 0.5 mm over-smoothed the ICT world's targets, whose
  // markers carry 0.2 mm (solve 0.172 → 0.143 mm at σ_n 0.2; docs/solver.md).
  bool target_noise_from_markers = true;
  double target_noise_floor_mm = 0.1;
  PoseStepOptions pose;
  StrainStepOptions strain;
  // Face-mask vertices kept as solve vertices (evenly strided); marker-triangle vertices are
  // always added. The strain step cost per iteration does not depend on it (reduction).
  int max_solve_vertices = 800;
  // Each window's pose step starts, frame by frame, from fit-mesh's projected pose step on the
  // frame's pseudo-inverse target (FitMeshOptions defaults: 300 pose-sensitive face-mask
  // vertices, strains eliminated, two starts) instead of from the plain pose step on the markers
  // (PoseStepOptions::projected_start_iterations, then unused). The targets are a dense reading
  // of the whole face, so the jaw is seen through the chin and the cheeks as well as the markers.
  bool pose_start_from_targets = true;
  // Gauss–Newton iterations of each of that fit's two starts, and its pose-sensitive vertices.
  // Demo shot: 4 iterations on 100 vertices 0.0387 mm, 8 on 300 0.0385, in 0.4× the time.
  int pose_start_iterations = 4;
  int pose_start_vertices = 100;
  // Run the strain step (false: pose only, γ = 0).
  bool solve_strains = true;
  // Extra rounds of (pose step with the strains' displacement held fixed, then strain step).
  // The first pose step sees γ = 0, so expressions it cannot explain (a lip pulled sideways)
  // bias the jaw; the next round re-fits the pose to what the strains leave.
  int alternations = 1;
  // Ceres iterations of the pose step in each alternation round (it starts from the previous
  // round's pose). Demo shot: 10 gave the error of 30 (0.0385 mm) in half the time.
  int alternation_pose_iterations = 10;
  // In the alternation rounds the pose fits every solve vertex (true) or only the pose-sensitive
  // ones (false): once the strains explain the expression, the whole face informs the jaw.
  bool alternation_all_vertices = false;
  // Jaw keys (solver/jaw_keys.h) as hard constraints: shot-relative frame (0 … F−1) → the three
  // jaw controls, held in every pose step of every window that covers the frame.
  std::map<int, Eigen::Vector3d> jaw_keys;
  // Window checkpoints (DESIGN §5.8, solver/windows.h): when `checkpoint_dir` is set every solved
  // window is written there as it finishes. With `resume`, windows whose checkpoint is valid for
  // this solve (same frames, channels and SolveSignature) are read instead of solved.
  // `only_windows` (indices) solves just those windows (a farm task; the result is then
  // incomplete, no blend); `blend_only` solves nothing and blends the checkpoints, all of which
  // must be valid (InputError naming the first that is not).
  std::string checkpoint_dir;
  bool resume = false;
  std::vector<int> only_windows;
  bool blend_only = false;
  // Worker threads over windows (0: all cores). Results never depend on it.
  int threads = 0;
  void Check() const;
};

// The markers of the tracks, matched by name to the layout and embedded on the puppet's skin.
struct SolveMarkers {
  std::vector<std::string> names;           // M, the tracks' order
  std::vector<MarkerEmbedding> embeddings;  // M, triangle vertices, barycentrics, offset (neutral)
  Eigen::MatrixXd xyz;                      // F × 3M, NaN where missing
  VisibilityMask visible;                   // F × M
  double fps = 60;
  int first_frame = 0;
  int num_frames() const { return int(xyz.rows()); }
  int num_markers() const { return int(names.size()); }
};

// Matches names (a track marker absent from the layout is an InputError), takes the offset of
// each marker along the normal at the neutral as a constant head-space offset, and checks the
// samples: a valid sample with a non-finite coordinate, no frames or no marker → InputError.
SolveMarkers MatchMarkers(const Puppet& puppet, const MarkerLayout& layout, const Tracks3d& tracks);

// The pseudo-inverse of the puppet's prior for these markers.
PseudoInverse MakePseudoInverse(const Puppet& puppet, const SolveMarkers& markers,
                                const PseudoInverseOptions& options);

// Face-mask vertices strided to at most `max_vertices`, plus all marker-triangle vertices,
// sorted and unique.
std::vector<int> SolveVertexIds(const Puppet& puppet, const SolveMarkers& markers, int max_vertices);

// Channels in the order of SolveResult::values: strain/<muscle> (S), jaw/<control> (3),
// eye_left/yaw, eye_left/pitch, eye_right/yaw, eye_right/pitch.
std::vector<std::string> SolveChannels(const Puppet& puppet);

struct WindowSolveSummary {
  Window window;
  int pose_iterations = 0, strain_iterations = 0;
  double pose_cost = 0, strain_cost = 0;
  double pose_time_s = 0, strain_time_s = 0;
};

struct SolveSummary {
  int frames = 0, markers = 0, solve_vertices = 0, pose_vertices = 0;
  // Visible marker samples the pseudo-inverse rejected as outliers (left out of the solve and of
  // the residuals below).
  int rejected_samples = 0;
  // The marker filter's noise estimate of the raw markers, how far it moved them and how many
  // samples it replaced (SolveOptions::marker_filter).
  MarkerFilterStats marker_filter;
  // The strain step's smoothness weight after scaling by that noise (StrainStepOptions).
  double strain_smoothness_weight = 0;
  double strain_prior_weight = 0;  // w_p (0: no strain prior)
  bool window_prior = false;        // the strain prior each window's own (StrainStepOptions::window_prior)
  double target_noise_mm = 0;       // the pseudo-inverse's σ_n
  // Per frame: mean distance (mm) of visible markers to the solved model's markers; −1 when none.
  std::vector<double> marker_residual_mm;
  std::vector<double> target_marker_residual_mm;  // the same for the pseudo-inverse targets
  // Per frame: ‖AE'(γ_t, θ_t) − γ_t‖ / ‖γ_t‖ (0 at γ_t = 0), how far the solved strain curves are
  // from the strains the rig's autoencoders reproduce from them (DESIGN §4's AE plausibility;
  // the training report's "plausible: mean relative change" is the same measure on held-out
  // training strains). The strain step's AE prior (StrainStepOptions::autoencoder_weight) keeps
  // it small.
  std::vector<double> ae_change;
  std::vector<WindowSolveSummary> windows;
  // The pose step's start (SolveOptions::pose_start_from_targets), fitted for every frame of the
  // solved windows before them, in parallel over frames: wall seconds and Gauss–Newton iterations.
  double pose_start_s = 0;
  long pose_start_iterations = 0;
  double marker_filter_s = 0, pseudo_inverse_s = 0, windows_s = 0, total_s = 0;
  double mean_marker_residual_mm() const;
  double mean_ae_change() const;
  // Frames without a usable marker (none visible, or all rejected as outliers): a partial failure.
  // Their values rest on the neighbouring frames through the temporal terms, and on the priors.
  std::vector<int> frames_without_markers() const;
  Json ToJson() const;  // solve_report.json body (format added by the caller)
};

struct SolveResult {
  // False when only some windows were solved (SolveOptions::only_windows): `values` and the
  // per-frame fields are then empty and only the windows' checkpoints carry the result.
  bool complete = true;
  std::vector<int> solved_windows, resumed_windows;
  std::vector<std::string> channels;
  Eigen::MatrixXd values;  // F × channels
  std::vector<PoseParameters> theta;  // F
  Eigen::MatrixXd gamma;              // F × S
  SolveSummary summary;
};

// θ (row of 7) and γ (S) of a values row laid out as SolveChannels.
PoseParameters ThetaFromValues(const Eigen::MatrixXd& values, int frame, int num_strains);

// Fingerprint of everything a window's values depend on: the puppet's content hash, the markers
// (names, samples, visibility, fps) and every option except threads and checkpoint handling.
std::string SolveSignature(const Puppet& puppet,
                           const SolveMarkers& markers,
                           const SolveOptions& options,
                           const LandmarkObservations* landmarks = nullptr);

// `landmarks` (optional): 2D pupil and teeth observations of the same frames (rows 0 … F−1).
SolveResult Solve(const Puppet& puppet,
                  const SolveMarkers& markers,
                  const SolveOptions& options,
                  const LandmarkObservations* landmarks = nullptr);

}  // namespace sinew
