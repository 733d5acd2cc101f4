#include "solver/solve.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <map>
#include <mutex>

#include "core/error.h"
#include "core/hash.h"
#include "core/mesh.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "solver/fit_mesh.h"
#include "solver/pose_step.h"
#include "solver/strain_step.h"

namespace sinew {
namespace {

double Seconds(std::chrono::steady_clock::time_point a) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count();
}

void RequireFiniteNonNegative(double v, const char* name) {
  if (!std::isfinite(v) || v < 0) SINEW_THROW_INPUT() << "solve options: " << name << " must be finite and >= 0, got " << v;
}

}  // namespace

void PoseStepOptions::Check() const {
  RequireFiniteNonNegative(target_weight, "pose.target_weight");
  RequireFiniteNonNegative(marker_weight, "pose.marker_weight");
  RequireFiniteNonNegative(jaw_acceleration_weight, "pose.jaw_acceleration_weight");
  RequireFiniteNonNegative(jaw_protrusion_acceleration_weight, "pose.jaw_protrusion_acceleration_weight");
  RequireFiniteNonNegative(eye_acceleration_weight, "pose.eye_acceleration_weight");
  RequireFiniteNonNegative(eye_prior_weight, "pose.eye_prior_weight");
  RequireFiniteNonNegative(jaw_prior_weight, "pose.jaw_prior_weight");
  RequireFiniteNonNegative(pupil_weight, "pose.pupil_weight");
  if (!(pupil_loss_scale_px > 0) || !std::isfinite(pupil_loss_scale_px))
    SINEW_THROW_INPUT() << "solve options: pose.pupil_loss_scale_px must be > 0, got " << pupil_loss_scale_px;
  RequireFiniteNonNegative(teeth_weight, "pose.teeth_weight");
  if (!(teeth_loss_scale_px > 0) || !std::isfinite(teeth_loss_scale_px))
    SINEW_THROW_INPUT() << "solve options: pose.teeth_loss_scale_px must be > 0, got "
                        << teeth_loss_scale_px;
  RequireFiniteNonNegative(pose_sensitive_min_weight, "pose.pose_sensitive_min_weight");
  if (!(marker_loss_scale_mm > 0) || !std::isfinite(marker_loss_scale_mm))
    SINEW_THROW_INPUT() << "solve options: pose.marker_loss_scale_mm must be > 0, got " << marker_loss_scale_mm;
  if (target_weight + marker_weight <= 0) SINEW_THROW_INPUT() << "solve options: pose.target_weight and marker_weight are both 0";
  if (max_iterations < 1) SINEW_THROW_INPUT() << "solve options: pose.max_iterations must be >= 1";
  if (projected_start_iterations < 0) SINEW_THROW_INPUT() << "solve options: pose.projected_start_iterations must be >= 0";
  if (projected_max_iterations < 0) SINEW_THROW_INPUT() << "solve options: pose.projected_max_iterations must be >= 0";
  RequireFiniteNonNegative(function_tolerance, "pose.function_tolerance");
  RequireFiniteNonNegative(projection_ridge, "pose.projection_ridge");
}

void StrainStepOptions::Check() const {
  RequireFiniteNonNegative(target_weight, "strain.target_weight");
  RequireFiniteNonNegative(autoencoder_weight, "strain.autoencoder_weight");
  RequireFiniteNonNegative(marker_weight, "strain.marker_weight");
  RequireFiniteNonNegative(smoothness_weight, "strain.smoothness_weight");
  RequireFiniteNonNegative(smoothness_noise_mm, "strain.smoothness_noise_mm");
  RequireFiniteNonNegative(ridge_weight, "strain.ridge_weight");
  RequireFiniteNonNegative(bound_margin, "strain.bound_margin");
  RequireFiniteNonNegative(prior_weight, "strain.prior_weight");
  RequireFiniteNonNegative(prior_noise_floor_mm, "strain.prior_noise_floor_mm");
  RequireFiniteNonNegative(prior_floor, "strain.prior_floor");
  RequireFiniteNonNegative(window_prior_weight, "strain.window_prior_weight");
  RequireFiniteNonNegative(window_prior_min_noise_mm, "strain.window_prior_min_noise_mm");
  RequireFiniteNonNegative(window_prior_floor, "strain.window_prior_floor");
  if (window_prior_iterations < 0)
    SINEW_THROW_INPUT() << "solve options: strain.window_prior_iterations must be >= 0";
  RequireFiniteNonNegative(function_tolerance, "strain.function_tolerance");
  if (target_weight <= 0) SINEW_THROW_INPUT() << "solve options: strain.target_weight must be > 0";
  if (max_iterations < 0) SINEW_THROW_INPUT() << "solve options: strain.max_iterations must be >= 0";
  if (hessian_interval < 1)
    SINEW_THROW_INPUT() << "solve options: strain.hessian_interval must be >= 1";
}

void SolveOptions::Check() const {
  window.Check();
  marker_filter.Check();
  pseudo_inverse.Check();
  RequireFiniteNonNegative(target_noise_floor_mm, "target_noise_floor_mm");
  if (target_noise_from_markers && !(target_noise_floor_mm > 0))
    SINEW_THROW_INPUT() << "solve options: target_noise_floor_mm must be > 0";
  pose.Check();
  strain.Check();
  if (alternations < 0) SINEW_THROW_INPUT() << "solve options: alternations must be >= 0";
  if (alternation_pose_iterations < 1)
    SINEW_THROW_INPUT() << "solve options: alternation_pose_iterations must be >= 1, got "
                        << alternation_pose_iterations;
  if (max_solve_vertices < 1) SINEW_THROW_INPUT() << "solve options: max_solve_vertices must be >= 1";
  if (pose_start_iterations < 1)
    SINEW_THROW_INPUT() << "solve options: pose_start_iterations must be >= 1, got "
                        << pose_start_iterations;
  if (pose_start_vertices < 1)
    SINEW_THROW_INPUT() << "solve options: pose_start_vertices must be >= 1, got "
                        << pose_start_vertices;
  if (threads < 0) SINEW_THROW_INPUT() << "solve options: threads must be >= 0";
  for (const auto& [f, c] : jaw_keys)
    if (!c.allFinite()) SINEW_THROW_INPUT() << "solve options: jaw key at frame " << f << " is not finite";
}

SolveMarkers MatchMarkers(const Puppet& puppet, const MarkerLayout& layout, const Tracks3d& tracks) {
  if (tracks.num_frames() < 1) SINEW_THROW_INPUT() << "solve: the markers have no frames (empty frame range)";
  if (tracks.num_markers() < 1) SINEW_THROW_INPUT() << "solve: the markers file names no marker";
  if (tracks.xyz.cols() != 3 * tracks.num_markers() || tracks.residual.rows() != tracks.num_frames() ||
      tracks.residual.cols() != tracks.num_markers())
    SINEW_THROW_INPUT() << "solve: marker tracks have inconsistent sizes";
  const Eigen::MatrixX3d& V = puppet.neutral;
  const Eigen::MatrixX3d normals = VertexNormals(V, puppet.faces);
  SolveMarkers out;
  out.fps = tracks.fps;
  out.first_frame = tracks.first_frame;
  if (!(out.fps > 0) || !std::isfinite(out.fps)) SINEW_THROW_INPUT() << "solve: markers fps must be > 0";
  const int F = tracks.num_frames(), M = tracks.num_markers();
  std::vector<std::string> unknown;
  for (int k = 0; k < M; ++k) {
    const int li = layout.Find(tracks.markers[k]);
    if (li < 0) { unknown.push_back(tracks.markers[k]); continue; }
    const SurfacePoint& sp = layout.markers[li].surface;
    if (sp.triangle < 0 || sp.triangle >= puppet.faces.rows())
      SINEW_THROW_INPUT() << "solve: marker " << tracks.markers[k] << " lies on triangle " << sp.triangle
                          << ", outside the puppet's " << puppet.faces.rows() << " triangles";
    MarkerEmbedding e;
    e.vertices = puppet.faces.row(sp.triangle).transpose();
    e.weights = sp.barycentric;
    Eigen::Vector3d base = Eigen::Vector3d::Zero();
    for (int i = 0; i < 3; ++i) base += e.weights[i] * V.row(e.vertices[i]).transpose();
    e.offset_mm = EvaluateSurfacePoint(sp, V, puppet.faces, normals) - base;
    out.names.push_back(tracks.markers[k]);
    out.embeddings.push_back(e);
  }
  if (!unknown.empty()) {
    std::string list;
    for (size_t i = 0; i < unknown.size() && i < 5; ++i) list += (i ? ", " : "") + unknown[i];
    SINEW_THROW_INPUT() << "solve: " << unknown.size() << " marker(s) not in the marker layout: " << list;
  }
  out.xyz = Eigen::MatrixXd::Constant(F, 3 * M, std::numeric_limits<double>::quiet_NaN());
  out.visible = VisibilityMask::Constant(F, M, false);
  for (int f = 0; f < F; ++f) {
    for (int k = 0; k < M; ++k) {
      if (!tracks.Valid(f, k)) continue;
      const Eigen::Vector3d p = tracks.Position(f, k);
      if (!p.allFinite())
        SINEW_THROW_INPUT() << "solve: marker " << tracks.markers[k] << " at frame " << tracks.first_frame + f
                            << " is marked valid but not finite (NaN)";
      out.xyz.row(f).segment<3>(3 * k) = p.transpose();
      out.visible(f, k) = true;
    }
  }
  return out;
}

PseudoInverse MakePseudoInverse(const Puppet& puppet, const SolveMarkers& markers, const PseudoInverseOptions& options) {
  PseudoInversePrior prior{puppet.prior.mean, puppet.prior.basis, puppet.prior.variances};
  return PseudoInverse(options, std::move(prior), markers.embeddings);
}

std::vector<int> SolveVertexIds(const Puppet& puppet, const SolveMarkers& markers, int max_vertices) {
  std::vector<int> ids;
  const std::vector<int>& mask = puppet.face_mask;
  const int n = int(mask.size());
  if (n > 0) {
    const int count = std::min(n, max_vertices);
    for (int i = 0; i < count; ++i) ids.push_back(mask[(long(i) * n) / count]);
  }
  for (const MarkerEmbedding& e : markers.embeddings)
    for (int i = 0; i < 3; ++i) ids.push_back(e.vertices[i]);
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  return ids;
}

std::vector<std::string> SolveChannels(const Puppet& puppet) {
  std::vector<std::string> c;
  for (const PuppetMuscle& m : puppet.muscles) c.push_back("strain/" + m.name);
  for (const ControlRange& j : puppet.jaw_controls) c.push_back("jaw/" + j.name);
  for (const char* side : {"left", "right"})
    for (const char* angle : {"yaw", "pitch"}) c.push_back(std::string("eye_") + side + "/" + angle);
  return c;
}

PoseParameters ThetaFromValues(const Eigen::MatrixXd& values, int frame, int num_strains) {
  return values.row(frame).segment<kNumPoseParameters>(num_strains).transpose();
}

double SolveSummary::mean_marker_residual_mm() const {
  double s = 0;
  int n = 0;
  for (double r : marker_residual_mm)
    if (r >= 0) { s += r; ++n; }
  return n ? s / n : -1.0;
}

std::vector<int> SolveSummary::frames_without_markers() const {
  std::vector<int> frames;
  for (int f = 0; f < int(marker_residual_mm.size()); ++f)
    if (marker_residual_mm[f] < 0) frames.push_back(f);
  return frames;
}

double SolveSummary::mean_ae_change() const {
  double s = 0;
  for (double c : ae_change) s += c;
  return ae_change.empty() ? 0.0 : s / double(ae_change.size());
}

Json SolveSummary::ToJson() const {
  Json j;
  j["frames"] = frames;
  j["markers"] = markers;
  j["solve_vertices"] = solve_vertices;
  j["pose_vertices"] = pose_vertices;
  j["rejected_marker_samples"] = rejected_samples;
  j["marker_filter"] = marker_filter.ToJson();
  j["strain_smoothness_weight"] = strain_smoothness_weight;
  j["strain_prior_weight"] = strain_prior_weight;
  j["window_prior"] = window_prior;
  j["target_noise_mm"] = target_noise_mm;
  j["mean_marker_residual_mm"] = MeasuredOrNull(mean_marker_residual_mm());
  j["frames_without_markers"] = frames_without_markers();
  double ts = 0;
  int tn = 0;
  for (double r : target_marker_residual_mm)
    if (r >= 0) { ts += r; ++tn; }
  j["mean_target_marker_residual_mm"] = tn ? Json(ts / tn) : Json(nullptr);
  j["timing_s"] = {{"marker_filter", marker_filter_s},
                   {"pseudo_inverse", pseudo_inverse_s},
                   {"pose_start", pose_start_s},
                   {"windows", windows_s},
                   {"total", total_s}};
  j["pose_start_iterations"] = pose_start_iterations;
  j["mean_ae_change"] = mean_ae_change();
  Json fr = Json::array();
  for (int f = 0; f < int(marker_residual_mm.size()); ++f) {
    fr.push_back({{"frame", f},
                  {"marker_residual_mm", MeasuredOrNull(marker_residual_mm[f])},
                  {"target_marker_residual_mm",
                   MeasuredOrNull(f < int(target_marker_residual_mm.size()) ? target_marker_residual_mm[f] : -1.0)},
                  {"ae_change", f < int(ae_change.size()) ? ae_change[f] : 0.0}});
  }
  j["per_frame"] = fr;
  Json wj = Json::array();
  for (const WindowSolveSummary& w : windows) {
    wj.push_back({{"index", w.window.index}, {"begin", w.window.begin}, {"end", w.window.end},
                  {"pose_iterations", w.pose_iterations}, {"pose_cost", w.pose_cost}, {"pose_time_s", w.pose_time_s},
                  {"strain_iterations", w.strain_iterations}, {"strain_cost", w.strain_cost},
                  {"strain_time_s", w.strain_time_s}});
  }
  j["windows"] = wj;
  return j;
}

namespace {

struct Fnv {
  uint64_t h = kFnv1a64Offset;
  void Bytes(const void* data, size_t n) { h = Fnv1a64(data, n, h); }
  void Double(double v) { Bytes(&v, sizeof v); }
  void Int(long v) { Bytes(&v, sizeof v); }
  void String(const std::string& v) {
    Int(long(v.size()));
    Bytes(v.data(), v.size());
  }
};

}  // namespace

std::string SolveSignature(const Puppet& puppet,
                           const SolveMarkers& markers,
                           const SolveOptions& o,
                           const LandmarkObservations* landmarks) {
  Fnv h;
  if (landmarks != nullptr) {
    for (const auto* tracks : {&landmarks->pupils, &landmarks->teeth}) {
      h.Int(int(tracks->size()));
      for (const Eigen::MatrixXd& px : *tracks)
        for (int i = 0; i < int(px.size()); ++i)
          if (std::isfinite(px.data()[i])) h.Double(px.data()[i]);
    }
    for (const Rigid3d& r : landmarks->head_from_rig)
      h.Bytes(r.rotation.data(), 9 * sizeof(double));
  }
  // What the puppet's content hash (its arrays) leaves out but the 2D terms read.
  for (int s = 0; s < 2; ++s) {
    h.Double(puppet.pupil_distance_mm[s]);
    if (puppet.has_incisor(s))
      for (int d = 0; d < 3; ++d) h.Double(puppet.incisor_mm[s][d]);
  }
  for (const std::string& n : markers.names) h.String(n);
  for (int f = 0; f < markers.num_frames(); ++f)
    for (int k = 0; k < markers.num_markers(); ++k) {
      h.Int(markers.visible(f, k));
      if (markers.visible(f, k))
        for (int d = 0; d < 3; ++d) h.Double(markers.xyz(f, 3 * k + d));
    }
  h.Double(markers.fps);
  h.Int(markers.first_frame);
  Fnv opt;
  for (double v : {double(o.window.length),
                   double(o.window.overlap),
                   double(o.marker_filter.half_width_frames),
                   double(o.marker_filter.robust_iterations),
                   double(o.marker_filter.adaptive_width),
                   double(o.marker_filter.coherent_robustness),
                   double(o.marker_filter.max_half_width_frames),
                   o.marker_filter.robust_min_mm,
                   double(o.marker_filter.fill_gaps_frames),
                   o.marker_filter.min_noise_mm,
                   o.pseudo_inverse.noise_mm,
                   double(o.target_noise_from_markers),
                   o.target_noise_floor_mm,
                   double(o.pseudo_inverse.outlier_passes),
                   o.pseudo_inverse.outlier_min_mm,
                   o.pseudo_inverse.outlier_mad_factor,
                   o.pose.target_weight,
                   o.pose.marker_weight,
                   o.pose.marker_loss_scale_mm,
                   o.pose.jaw_acceleration_weight,
                   o.pose.jaw_protrusion_acceleration_weight,
                   o.pose.eye_acceleration_weight,
                   o.pose.eye_prior_weight,
                   o.pose.jaw_prior_weight,
                   o.pose.pupil_weight,
                   o.pose.pupil_loss_scale_px,
                   o.pose.teeth_weight,
                   o.pose.teeth_loss_scale_px,
                   o.pose.pose_sensitive_min_weight,
                   double(o.pose.max_iterations),
                   o.pose.function_tolerance,
                   double(o.pose.project_strains),
                   o.pose.projection_ridge,
                   double(o.pose.projected_start_iterations),
                   double(o.pose.projected_max_iterations),
                   o.strain.target_weight,
                   o.strain.marker_weight,
                   o.strain.autoencoder_weight,
                   o.strain.smoothness_weight,
                   o.strain.smoothness_noise_mm,
                   o.strain.ridge_weight,
                   o.strain.bound_margin,
                   o.strain.prior_weight,
                   o.strain.prior_noise_floor_mm,
                   o.strain.prior_floor,
                   double(o.strain.window_prior),
                   o.strain.window_prior_min_noise_mm,
                   o.strain.window_prior_weight,
                   o.strain.window_prior_floor,
                   double(o.strain.window_prior_iterations),
                   double(o.strain.max_iterations),
                   double(o.strain.hessian_interval),
                   double(o.strain.single_precision_hessian),
                   o.strain.function_tolerance,
                   double(o.max_solve_vertices),
                   double(o.pose_start_from_targets),
                   double(o.pose_start_iterations),
                   double(o.pose_start_vertices),
                   double(o.solve_strains),
                   double(o.alternations),
                   double(o.alternation_pose_iterations),
                   double(o.alternation_all_vertices)})
    opt.Double(v);
  for (const auto& [f, c] : o.jaw_keys) {
    opt.Int(f);
    for (int q = 0; q < 3; ++q) opt.Double(c[q]);
  }
  char buf[128];
  std::snprintf(buf, sizeof buf, "markers:%016llx options:%016llx", static_cast<unsigned long long>(h.h),
                static_cast<unsigned long long>(opt.h));
  return "puppet:" + puppet.content_hash + " " + buf;
}

namespace {

// The frame's markers as strain data in unposed space at θ: Σ_k E_kᵀy_k and Σ_k ‖y_k‖² over the
// inlier markers, y_k the unposed observation less T + B_P(θ) (b, yy of a StrainFrameData of the
// markers alone). Their Gram Σ_k E_kᵀE_k does not depend on the pose: the window's marker Gram
// less the frame's OutlierMarkerGram.
void MarkerStrainData(const Puppet& puppet,
                      const PuppetRows& rows,
                      const SolveMarkers& markers,
                      const VisibilityMask& inliers,
                      int f,
                      const PoseParameters& theta,
                      Eigen::VectorXd* b,
                      double* yy) {
  const int M = markers.num_markers();
  Eigen::VectorXd posed = Eigen::VectorXd::Zero(3 * M);
  for (int k = 0; k < M; ++k)
    if (inliers(f, k)) posed.segment<3>(3 * k) = markers.xyz.row(f).segment<3>(3 * k).transpose() - markers.embeddings[k].offset_mm;
  Eigen::VectorXd y;
  UnposedPoseResidual(puppet, rows, theta, posed, &y, nullptr);
  for (int k = 0; k < M; ++k)
    if (!inliers(f, k)) y.segment<3>(3 * k).setZero();
  *b = rows.strain_basis.transpose() * y;
  *yy = y.squaredNorm();
}

// Σ_k E_kᵀE_k over the markers that are not inliers at frame f (empty when every marker is one).
Eigen::MatrixXd OutlierMarkerGram(const PuppetRows& rows, const VisibilityMask& inliers, int f) {
  const int M = int(inliers.cols()), S = int(rows.strain_basis.cols());
  std::vector<int> out_rows;
  for (int k = 0; k < M; ++k)
    if (!inliers(f, k)) out_rows.push_back(k);
  if (out_rows.empty()) return Eigen::MatrixXd();
  Eigen::MatrixXd Em(3 * out_rows.size(), S);
  for (size_t i = 0; i < out_rows.size(); ++i)
    Em.middleRows<3>(3 * i) = rows.strain_basis.middleRows<3>(3 * out_rows[i]);
  return Em.transpose() * Em;
}

void CheckSolveInputs(const Puppet& puppet, const SolveMarkers& markers, const LandmarkObservations* landmarks) {
  const int F = markers.num_frames(), M = markers.num_markers();
  if (F < 1) SINEW_THROW_INPUT() << "solve: no frames to solve (empty frame range)";
  if (M < 1) SINEW_THROW_INPUT() << "solve: no markers";
  if (int(markers.embeddings.size()) != M || markers.xyz.cols() != 3 * M || markers.visible.rows() != F ||
      markers.visible.cols() != M)
    SINEW_THROW_INPUT() << "solve: marker arrays have inconsistent sizes";
  if (puppet.prior.rank() < 1) SINEW_THROW_INPUT() << "solve: the puppet has no pseudo-inverse prior";
  if (landmarks != nullptr) landmarks->Check(F);
  for (int f = 0; f < F; ++f)
    for (int k = 0; k < M; ++k)
      if (markers.visible(f, k) && !markers.xyz.row(f).segment<3>(3 * k).allFinite())
        SINEW_THROW_INPUT() << "solve: marker " << markers.names[k] << " at frame " << f << " is visible but not finite";
  if (!markers.visible.any())
    SINEW_THROW_INPUT() << "solve: no marker is visible on any of the " << F << " frames: nothing to solve from";
}

// The windows of the shot, which of them this solve computes (SolveOptions::only_windows, valid
// checkpoints with resume or blend_only) and the values of those it reads from checkpoints.
struct WindowPlan {
  std::vector<Window> windows;
  std::vector<int> to_solve;
  std::vector<Eigen::MatrixXd> values;  // per window; the read checkpoints' so far
  std::string signature;                // "" without a checkpoint directory
};

WindowPlan PlanWindows(const Puppet& puppet,
                       const SolveMarkers& markers,
                       const SolveOptions& options,
                       const LandmarkObservations* landmarks,
                       SolveResult* result) {
  WindowPlan plan;
  plan.windows = SplitIntoWindows(markers.num_frames(), options.window);
  const std::vector<Window>& windows = plan.windows;
  SolveSummary& summary = result->summary;
  plan.values.resize(windows.size());
  summary.windows.resize(windows.size());
  for (size_t wi = 0; wi < windows.size(); ++wi) summary.windows[wi].window = windows[wi];
  plan.to_solve.resize(windows.size());
  for (size_t wi = 0; wi < windows.size(); ++wi) plan.to_solve[wi] = int(wi);
  if (!options.checkpoint_dir.empty()) {
    plan.signature = SolveSignature(puppet, markers, options, landmarks);
    const std::vector<CheckpointStatus> status =
        CheckWindowCheckpoints(options.checkpoint_dir, windows, result->channels, plan.signature);
    plan.to_solve = WindowsToSolve(status, options.resume || options.blend_only);
    if (options.blend_only && !plan.to_solve.empty()) {
      const int k = plan.to_solve.front();
      SINEW_THROW_INPUT() << WindowCheckpointPath(options.checkpoint_dir, k) << ": window " << k << " of "
                          << windows.size() << " has no valid checkpoint ("
                          << (status[k].state == CheckpointState::kMissing ? "missing" : status[k].reason)
                          << "); solve it first (--window-index " << k << ")";
    }
    for (size_t wi = 0; wi < windows.size(); ++wi) {
      if (std::find(plan.to_solve.begin(), plan.to_solve.end(), int(wi)) != plan.to_solve.end()) continue;
      const WindowCheckpoint c = ReadWindowCheckpoint(WindowCheckpointPath(options.checkpoint_dir, int(wi)));
      plan.values[wi] = c.values;
      summary.windows[wi].pose_cost = c.cost;
      summary.windows[wi].pose_iterations = c.iterations;
      summary.windows[wi].pose_time_s = c.time_s;
      result->resumed_windows.push_back(int(wi));
    }
  } else if (options.blend_only || options.resume) {
    SINEW_THROW_INPUT() << "solve options: resume and blend need a checkpoint directory";
  }
  if (!options.only_windows.empty()) {
    for (int k : options.only_windows)
      if (k < 0 || k >= int(windows.size()))
        SINEW_THROW_INPUT() << "solve options: window " << k << " does not exist (the shot has " << windows.size()
                            << " windows of " << options.window.length << " frames, overlap " << options.window.overlap
                            << ")";
    std::vector<int> keep;
    for (int k : plan.to_solve)
      if (std::find(options.only_windows.begin(), options.only_windows.end(), k) != options.only_windows.end())
        keep.push_back(k);
    plan.to_solve = keep;
    result->complete = false;
  }
  result->solved_windows = plan.to_solve;
  return plan;
}

// The frames a solve reads targets and inliers of: every frame when it blends (the residuals
// cover the shot), else those of the windows it solves (a farm task).
std::vector<int> NeededFrames(const WindowPlan& plan, bool complete, int num_frames) {
  std::vector<char> needed(num_frames, complete ? 1 : 0);
  for (int wi : plan.to_solve)
    for (int f = plan.windows[wi].begin; f < plan.windows[wi].end; ++f) needed[f] = 1;
  std::vector<int> frames;
  for (int f = 0; f < num_frames; ++f)
    if (needed[f]) frames.push_back(f);
  return frames;
}

// 1. The pseudo-inverse fitted to the markers of `frames`; the rows of other frames stay zero
// coefficients without inliers (nothing reads them). Each frame's fit is independent of the
// others, so a farm task's rows equal a whole-shot solve's.
struct TargetFit {
  PseudoInverse pinv;
  Eigen::MatrixXd coefficients;  // F × r
  VisibilityMask inliers;        // F × M
  std::vector<int> solve_ids;
  Eigen::MatrixXd targets;  // F × 3n at solve_ids
};

TargetFit FitTargets(const Puppet& puppet,
                     const SolveMarkers& markers,
                     const SolveOptions& options,
                     const std::vector<int>& frames,
                     SolveSummary* summary) {
  const auto t0 = std::chrono::steady_clock::now();
  const int F = markers.num_frames(), M = markers.num_markers();
  PseudoInverseOptions pio = options.pseudo_inverse;
  pio.threads = options.threads;
  if (options.target_noise_from_markers)
    pio.noise_mm = std::max(summary->marker_filter.kept_noise_fraction * summary->marker_filter.noise_mm,
                            options.target_noise_floor_mm);
  summary->target_noise_mm = pio.noise_mm;
  TargetFit fit{MakePseudoInverse(puppet, markers, pio), {}, {}, {}, {}};
  if (int(frames.size()) == F) {
    PseudoInverseResult r = fit.pinv.Solve(markers.xyz, markers.visible);
    fit.coefficients = std::move(r.coefficients);
    fit.inliers = std::move(r.inliers);
    summary->rejected_samples = r.rejected;
  } else {
    Eigen::MatrixXd xyz(frames.size(), markers.xyz.cols());
    VisibilityMask visible(frames.size(), M);
    for (size_t i = 0; i < frames.size(); ++i) {
      xyz.row(i) = markers.xyz.row(frames[i]);
      visible.row(i) = markers.visible.row(frames[i]);
    }
    const PseudoInverseResult r = fit.pinv.Solve(xyz, visible);
    fit.coefficients = Eigen::MatrixXd::Zero(F, r.coefficients.cols());
    fit.inliers = VisibilityMask::Constant(F, M, false);
    for (size_t i = 0; i < frames.size(); ++i) {
      fit.coefficients.row(frames[i]) = r.coefficients.row(i);
      fit.inliers.row(frames[i]) = r.inliers.row(i);
    }
    summary->rejected_samples = r.rejected;
  }
  fit.solve_ids = SolveVertexIds(puppet, markers, options.max_solve_vertices);
  fit.targets = fit.pinv.TargetsAt(fit.coefficients, fit.solve_ids);
  summary->target_marker_residual_mm.assign(F, -1.0);
  for (int f : frames) {
    const Eigen::VectorXd m = fit.pinv.MarkersFor(fit.coefficients.row(f).transpose());
    double s = 0;
    int n = 0;
    for (int k = 0; k < M; ++k)
      if (fit.inliers(f, k)) {
        s += (m.segment<3>(3 * k) - markers.xyz.row(f).segment<3>(3 * k).transpose()).norm();
        ++n;
      }
    if (n) summary->target_marker_residual_mm[f] = s / n;
  }
  summary->pseudo_inverse_s = Seconds(t0);
  summary->solve_vertices = int(fit.solve_ids.size());
  return fit;
}

// The models and weights every window shares. `strain_prior` is what `weights` points at, so
// the struct is built in place and never moved.
struct WindowModels {
  PoseStepModel pose_model, alternation_model;
  PuppetRows solve_rows;
  Eigen::MatrixXd gram;  // EᵀE on the solve vertices
  StrainPriorTerm strain_prior;
  bool window_prior = false;         // SolveSummary::window_prior
  double window_prior_noise_mm = 0;  // σ of the markers the strain step reads (FitWindowStrainPrior)
  StrainWeights weights;
  Eigen::VectorXd lower, upper;  // strain bounds
  FitMeshOptions fit_options;
  FitMeshModel fit_model;
  Eigen::MatrixXd pose_targets;  // F × 3p: the targets at fit_model.pose_ids
  // Markers in the strain step: their blended rows, Gram, and weight relative to the targets'.
  PuppetRows marker_strain_rows;
  Eigen::MatrixXd marker_gram;
  double marker_ratio = 0;
  // The strain step's shared G, which gives each window its linear start: every marker seen.
  Eigen::MatrixXd window_gram;
  const PoseStepModel& round_model(const SolveOptions& o) const {
    return o.alternation_all_vertices ? alternation_model : pose_model;
  }
};

// The weights go into the summary whether windows are solved or not; the models the windows
// alone use are built only when `solving`.
void MakeWindowModels(const Puppet& puppet,
                      const SolveMarkers& markers,
                      const TargetFit& fit,
                      const SolveOptions& options,
                      bool solving,
                      SolveSummary* summary,
                      WindowModels* m) {
  const int M = markers.num_markers(), S = puppet.num_strains();
  // Without a target weight the pose step sees the markers alone: no target rows to evaluate.
  const std::vector<int> pose_target_ids = options.pose.target_weight > 0 ? fit.solve_ids : std::vector<int>();
  // The strain prior at its MAP weight σ² / M (StrainStepOptions::prior_weight), scaled per step.
  const double sigma = std::max(summary->marker_filter.noise_mm, options.strain.prior_noise_floor_mm);
  m->strain_prior = MakeStrainPriorTerm(puppet.strain_prior, M > 0 ? sigma * sigma / M : 0.0, options.strain.prior_floor);
  m->window_prior_noise_mm = std::max(summary->marker_filter.kept_noise_fraction * summary->marker_filter.noise_mm,
                                      options.strain.prior_noise_floor_mm);
  summary->strain_prior_weight = options.strain.prior_weight * m->strain_prior.weight;
  m->pose_model = MakePoseStepModel(puppet, pose_target_ids, markers.embeddings, options.pose.pose_sensitive_min_weight);
  summary->pose_vertices = int(m->pose_model.target_rows.size());
  const double rate = (markers.fps / 60.0) * (markers.fps / 60.0);
  StrainWeights& sw = m->weights;
  sw.data = options.strain.target_weight / double(fit.solve_ids.size());
  sw.autoencoder = options.strain.autoencoder_weight;
  sw.ridge = options.strain.ridge_weight;
  summary->strain_smoothness_weight = options.strain.smoothness_weight;
  const double noise = summary->marker_filter.noise_mm, noise_scale = options.strain.smoothness_noise_mm;
  if (noise_scale > 0 && noise > noise_scale)
    summary->strain_smoothness_weight *= (noise / noise_scale) * (noise / noise_scale);
  sw.smoothness = summary->strain_smoothness_weight * rate;
  m->strain_prior.Apply(options.strain.prior_weight, &sw);
  summary->window_prior = options.strain.window_prior && m->strain_prior.weight > 0 &&
                          options.strain.window_prior_weight > 0 &&
                          summary->marker_filter.noise_mm >= options.strain.window_prior_min_noise_mm;
  if (summary->window_prior) summary->strain_prior_weight = options.strain.window_prior_weight * m->strain_prior.weight;
  m->window_prior = summary->window_prior;
  if (!solving) return;

  if (options.alternation_all_vertices && options.alternations > 0)
    m->alternation_model = MakePoseStepModel(puppet, pose_target_ids, markers.embeddings, 0.0);
  m->solve_rows = puppet.Rows(fit.solve_ids);
  m->gram = StrainGram(m->solve_rows);
  m->lower = puppet.training_ranges.strain_min;
  m->upper = puppet.training_ranges.strain_max;
  if (m->lower.size() != S || m->upper.size() != S) {
    m->lower = Eigen::VectorXd::Constant(S, -std::numeric_limits<double>::infinity());
    m->upper = Eigen::VectorXd::Constant(S, std::numeric_limits<double>::infinity());
  }
  m->lower = m->lower.cwiseMin(0.0);
  m->upper = m->upper.cwiseMax(0.0);
  const Eigen::VectorXd width = m->upper - m->lower;
  m->lower -= options.strain.bound_margin * width;
  m->upper += options.strain.bound_margin * width;

  // fit-mesh's pose step on the targets, for the pose step's start: a few iterations per start
  // (SolveOptions::pose_start_iterations) and a stop at a cost decrease of 1e-6 mm² per vertex
  // instead of fit-mesh's own 30 and 1e-8.
  m->fit_options.pose.max_iterations = options.pose_start_iterations;
  m->fit_options.max_pose_vertices = options.pose_start_vertices;
  m->fit_options.strain_precision_mm = 1e-3;
  m->fit_options.threads = 1;  // the frames run in parallel
  if (options.pose_start_from_targets) {
    m->fit_model = MakeFitMeshModel(puppet, m->fit_options);
    m->pose_targets = fit.pinv.TargetsAt(fit.coefficients, m->fit_model.pose_ids);
  }

  m->marker_strain_rows = MarkerProjectionRows(m->pose_model);
  m->marker_gram = m->marker_strain_rows.strain_basis.transpose() * m->marker_strain_rows.strain_basis;
  m->marker_ratio = S > 0 && M > 0 ? (options.strain.marker_weight / M) / sw.data : 0.0;
  m->window_gram = m->marker_ratio > 0 ? Eigen::MatrixXd(m->gram + m->marker_ratio * m->marker_gram) : m->gram;
}

// The pose starts of every frame the solved windows cover, each fitted to its target (empty
// without SolveOptions::pose_start_from_targets).
std::vector<PoseParameters> FitPoseStarts(const Puppet& puppet,
                                          const WindowModels& models,
                                          const WindowPlan& plan,
                                          const SolveOptions& options,
                                          SolveSummary* summary) {
  std::vector<PoseParameters> pose_start;
  if (!options.pose_start_from_targets || models.fit_model.pose_ids.empty()) return pose_start;
  const auto t0 = std::chrono::steady_clock::now();
  const int F = int(models.pose_targets.rows());
  const std::vector<int> frames = NeededFrames(plan, false, F);
  pose_start.resize(F);
  std::vector<int> iterations(F, 0);
  const PoseParameters rest =
      MakePoseParameters(puppet.rest_jaw_controls, Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero());
  ParallelFor(0, int(frames.size()), options.threads, [&](int i) {
    const int f = frames[i];
    pose_start[f] = ProjectedPoseFit(models.fit_model, Eigen::VectorXd(models.pose_targets.row(f).transpose()),
                                     models.fit_options, rest, true, &iterations[f]);
  });
  for (int f : frames) summary->pose_start_iterations += iterations[f];
  summary->pose_start_s = Seconds(t0);
  return pose_start;
}

// The strain step's data of the window's frames (from `begin`) at the poses `theta`: the targets'
// and, with markers in the strain step, the markers' at their weight relative to the targets
// (`frame_grams`: a frame's own G where it lacks markers, else empty for the window's); with
// `marker_b`, each frame's markers alone as a row Σ_k E_kᵀy_k (MarkerStrainData), for the
// window's strain prior.
std::vector<StrainFrameData> StrainRoundData(const Puppet& puppet,
                                             const SolveMarkers& markers,
                                             const TargetFit& fit,
                                             const WindowModels& models,
                                             const std::vector<Eigen::MatrixXd>& frame_grams,
                                             int begin,
                                             const std::vector<PoseParameters>& theta,
                                             int threads,
                                             Eigen::MatrixXd* marker_b) {
  const int n = int(theta.size());
  std::vector<StrainFrameData> frames(n);
  if (marker_b != nullptr) marker_b->resize(n, puppet.num_strains());
  ParallelFor(0, n, threads, [&](int t) {
    frames[t].theta = theta[t];
    const Eigen::VectorXd y =
        puppet.UnposedStrainTarget(models.solve_rows, theta[t], fit.targets.row(begin + t).transpose());
    frames[t].b = models.solve_rows.strain_basis.transpose() * y;
    frames[t].yy = y.squaredNorm();
    if (models.marker_ratio <= 0 && marker_b == nullptr) return;
    Eigen::VectorXd b;
    double yy = 0;
    MarkerStrainData(puppet, models.marker_strain_rows, markers, fit.inliers, begin + t, theta[t], &b, &yy);
    if (marker_b != nullptr) marker_b->row(t) = b.transpose();
    if (models.marker_ratio > 0) {
      frames[t].gram = frame_grams[t];
      frames[t].b += models.marker_ratio * b;
      frames[t].yy += models.marker_ratio * yy;
    }
  });
  return frames;
}

// 2–3. One window: the pose step, then strain steps alternating with pose re-fits. Returns the
// window's values (n × channels: strains, then the pose).
Eigen::MatrixXd SolveOneWindow(const Puppet& puppet,
                               const SolveMarkers& markers,
                               const TargetFit& fit,
                               const WindowModels& models,
                               const std::vector<PoseParameters>& pose_start,
                               const Window& w,
                               const SolveOptions& options,
                               const LandmarkObservations* landmarks,
                               WindowSolveSummary* ws) {
  const int n = w.size(), S = puppet.num_strains();
  ws->window = w;
  auto tw = std::chrono::steady_clock::now();
  const Eigen::MatrixXd window_targets = fit.targets.middleRows(w.begin, n);
  const Eigen::MatrixXd window_markers = markers.xyz.middleRows(w.begin, n);
  const VisibilityMask window_visible = fit.inliers.middleRows(w.begin, n);
  std::map<int, Eigen::Vector3d> keys;  // window-relative
  for (const auto& [f, c] : options.jaw_keys)
    if (f >= w.begin && f < w.end) keys[f - w.begin] = c;
  // The projected pose step is started from each frame's pose fitted to its target, or from a
  // cheap pose at γ = 0 (projected_start_iterations iterations of the plain step), which it
  // then corrects.
  std::vector<PoseParameters> start;
  if (!pose_start.empty()) {
    start.assign(pose_start.begin() + w.begin, pose_start.begin() + w.end);
  } else if (options.pose.project_strains && options.pose.projected_start_iterations > 0) {
    PoseStepOptions plain = options.pose;
    plain.project_strains = false;
    plain.max_iterations = options.pose.projected_start_iterations;
    const PoseWindowResult p0 = SolvePoseWindow(models.pose_model, window_targets, window_markers, window_visible,
                                                markers.fps, plain, nullptr, nullptr, &keys, landmarks, w.begin);
    start = p0.theta;
    ws->pose_iterations += p0.iterations;
  }
  PoseWindowResult pose =
      SolvePoseWindow(models.pose_model, window_targets, window_markers, window_visible, markers.fps, options.pose,
                      start.empty() ? nullptr : &start, nullptr, &keys, landmarks, w.begin);
  ws->pose_iterations += pose.iterations;
  ws->pose_cost = pose.cost;
  ws->pose_time_s += Seconds(tw);
  Eigen::MatrixXd gamma = Eigen::MatrixXd::Zero(n, S);
  // Each frame's OutlierMarkerGram and, with markers in the strain step, its own G where it has
  // outliers (empty: the window's G), both independent of the pose.
  std::vector<Eigen::MatrixXd> outlier_grams(n), frame_grams(n);
  for (int t = 0; t < n; ++t) {
    outlier_grams[t] = OutlierMarkerGram(models.marker_strain_rows, fit.inliers, w.begin + t);
    if (models.marker_ratio > 0 && outlier_grams[t].size() > 0)
      frame_grams[t] = models.window_gram - models.marker_ratio * outlier_grams[t];
  }
  const bool strains = options.solve_strains && S > 0;
  const bool window_prior = models.window_prior;
  StrainPrior prior = puppet.strain_prior;  // the window's, re-fitted each round from the last
  StrainPriorTerm prior_term;
  StrainWeights weights = models.weights;
  const PoseStepModel& round_model = models.round_model(options);
  for (int round = 0; strains && round <= options.alternations; ++round) {
    if (round > 0) {
      tw = std::chrono::steady_clock::now();
      std::vector<Eigen::VectorXd> offsets(n);
      ParallelFor(0, n, options.threads, [&](int t) {
        offsets[t] = round_model.strain_basis * puppet.ProjectStrains(gamma.row(t).transpose(), pose.theta[t]);
      });
      const std::vector<PoseParameters> initial = pose.theta;
      PoseStepOptions round_options = options.pose;
      round_options.max_iterations = options.alternation_pose_iterations;
      pose = SolvePoseWindow(round_model, window_targets, window_markers, window_visible, markers.fps,
                             round_options, &initial, &offsets, &keys, landmarks, w.begin);
      ws->pose_iterations += pose.iterations;
      ws->pose_cost = pose.cost;
      ws->pose_time_s += Seconds(tw);
    }
    tw = std::chrono::steady_clock::now();
    Eigen::MatrixXd marker_b;  // each frame's markers' Σ_k E_kᵀy_k, for the window's prior
    const std::vector<StrainFrameData> frames = StrainRoundData(puppet, markers, fit, models, frame_grams, w.begin,
                                                                pose.theta, options.threads,
                                                                window_prior ? &marker_b : nullptr);
    if (window_prior) {
      prior = FitWindowStrainPrior(marker_b, models.marker_gram, outlier_grams, models.window_prior_noise_mm, prior,
                                   options.strain.window_prior_floor, options.strain.window_prior_iterations);
      prior_term = MakeStrainPriorTerm(prior, models.strain_prior.weight, options.strain.window_prior_floor);
      prior_term.Apply(options.strain.window_prior_weight, &weights);
    }
    // Round 0 starts from the linear solution, later rounds from the previous strains.
    const StrainWindowResult sr =
        SolveStrainWindow(puppet, models.window_gram, frames, weights, models.lower, models.upper,
                          options.strain, round > 0 ? &gamma : nullptr, options.threads);
    gamma = sr.gamma;
    ws->strain_iterations += sr.iterations;
    ws->strain_cost = sr.cost;
    ws->strain_time_s += Seconds(tw);
  }
  Eigen::MatrixXd v(n, S + kNumPoseParameters);
  for (int t = 0; t < n; ++t) {
    v.row(t).head(S) = gamma.row(t);
    v.row(t).segment<kNumPoseParameters>(S) = pose.theta[t].transpose();
  }
  return v;
}

// Marker residuals and AE plausibility of the blended solve, per frame.
void MeasureBlendedSolve(const Puppet& puppet,
                         const SolveMarkers& markers,
                         const VisibilityMask& inliers,
                         const PoseStepModel& pose_model,
                         const SolveResult& result,
                         int threads,
                         SolveSummary* summary) {
  const int F = markers.num_frames(), M = markers.num_markers(), S = puppet.num_strains();
  summary->marker_residual_mm.assign(F, -1.0);
  summary->ae_change.assign(F, 0.0);
  const PuppetRows marker_rows = puppet.Rows(pose_model.rows.vertex_ids);
  ParallelFor(0, F, threads, [&](int f) {
    const Eigen::VectorXd x = puppet.Evaluate(marker_rows, result.theta[f], result.gamma.row(f).transpose());
    double s = 0;
    int n = 0;
    for (int k = 0; k < M; ++k) {
      if (!inliers(f, k)) continue;
      const MarkerEmbedding& e = markers.embeddings[k];
      Eigen::Vector3d p = e.offset_mm;
      for (int i = 0; i < 3; ++i) p += e.weights[i] * x.segment<3>(3 * pose_model.marker_rows[k][i]);
      s += (p - markers.xyz.row(f).segment<3>(3 * k).transpose()).norm();
      ++n;
    }
    if (n) summary->marker_residual_mm[f] = s / n;
    const Eigen::VectorXd gamma = result.gamma.row(f).transpose();
    const double norm = gamma.norm();
    if (S > 0 && norm > 0) summary->ae_change[f] = (puppet.ProjectStrains(gamma, result.theta[f]) - gamma).norm() / norm;
  });
}

}  // namespace

SolveResult Solve(const Puppet& puppet,
                  const SolveMarkers& input_markers,
                  const SolveOptions& options,
                  const LandmarkObservations* landmarks) {
  options.Check();
  const auto t_start = std::chrono::steady_clock::now();
  CheckSolveInputs(puppet, input_markers, landmarks);
  const int F = input_markers.num_frames(), S = puppet.num_strains();
  SolveResult result;
  result.channels = SolveChannels(puppet);
  SolveSummary& summary = result.summary;
  summary.frames = F;
  summary.markers = input_markers.num_markers();

  // 0. The markers filtered in time (SolveOptions::marker_filter); every step below reads these.
  SolveMarkers markers = input_markers;
  MarkerFilterOptions filter = options.marker_filter;
  filter.threads = options.threads;
  summary.marker_filter = FilterMarkerTracks(filter, markers.fps, &markers.visible, &markers.xyz);
  summary.marker_filter_s = Seconds(t_start);

  WindowPlan plan = PlanWindows(puppet, markers, options, landmarks, &result);
  const TargetFit fit = FitTargets(puppet, markers, options, NeededFrames(plan, result.complete, F), &summary);
  WindowModels models;
  MakeWindowModels(puppet, markers, fit, options, !plan.to_solve.empty(), &summary, &models);
  const std::vector<PoseParameters> pose_start = FitPoseStarts(puppet, models, plan, options, &summary);

  Progress progress("solve", long(plan.to_solve.size()), "windows");
  const auto t0 = std::chrono::steady_clock::now();
  ParallelFor(0, int(plan.to_solve.size()), options.threads, [&](int job) {
    const int wi = plan.to_solve[job];
    WindowSolveSummary& ws = summary.windows[wi];
    Eigen::MatrixXd v =
        SolveOneWindow(puppet, markers, fit, models, pose_start, plan.windows[wi], options, landmarks, &ws);
    if (!options.checkpoint_dir.empty()) {
      WindowCheckpoint c;
      c.window = plan.windows[wi];
      c.channels = result.channels;
      c.values = v;
      c.cost = ws.pose_cost + ws.strain_cost;
      c.iterations = ws.pose_iterations + ws.strain_iterations;
      c.time_s = ws.pose_time_s + ws.strain_time_s;
      c.signature = plan.signature;
      WriteWindowCheckpoint(options.checkpoint_dir, c);
    }
    plan.values[wi] = std::move(v);
    progress.Advance(1);
  });
  progress.Finish();
  summary.windows_s = Seconds(t0);
  if (!result.complete) {
    summary.total_s = Seconds(t_start);
    return result;
  }
  result.values = BlendWindows(plan.windows, plan.values, F);
  result.theta.resize(F);
  result.gamma = result.values.leftCols(S);
  for (int f = 0; f < F; ++f) result.theta[f] = ThetaFromValues(result.values, f, S);
  MeasureBlendedSolve(puppet, markers, fit.inliers, models.pose_model, result, options.threads, &summary);
  summary.total_s = Seconds(t_start);
  return result;
}

}  // namespace sinew
