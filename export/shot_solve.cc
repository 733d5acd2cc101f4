// A shot's solve from files to files (export/shot_solve.h): `sinew solve` and the Python module.
#include "export/shot_solve.h"

#include <filesystem>
#include <functional>
#include <limits>
#include <utility>

#include "calibration/camera.h"
#include "capture/marker_layout.h"
#include "capture/shot.h"
#include "capture/stabilization.h"
#include "capture/tracks.h"
#include "core/error.h"
#include "core/file.h"
#include "core/hash.h"
#include "model/dataset.h"
#include "model/puppet.h"
#include "solver/jaw_keys.h"

namespace sinew {
namespace {

// Writes curves.{json,csv,anim}, solve_report.json and, when `mesh` is given, meshes.npy into dir;
// returns the report written.
Json WriteSolveOutputs(const std::string& dir,
                       const Curves& curves,
                       Json report,
                       const std::string& markers_path,
                       const Puppet& puppet,
                       const SolveMarkers& markers,
                       const MarkerFilterOptions& filter,
                       const Json& summary,
                       const std::function<Eigen::MatrixX3d(int)>& mesh) {
  curves.Check();
  WriteCurvesJson(JoinPath(dir, "curves.json"), curves);
  WriteCurvesCsv(JoinPath(dir, "curves.csv"), curves);
  WriteCurvesAnim(JoinPath(dir, "curves.anim"), curves);
  report["markers_file"] = markers_path;
  report["puppet_hash"] = puppet.content_hash;
  report["first_frame"] = markers.first_frame;
  report["fps"] = markers.fps;
  // The filter's options, so `sinew eval` reads the targets from the markers as the solve did.
  report["marker_filter"] = {{"half_width_frames", filter.half_width_frames},
                             {"adaptive_width", filter.adaptive_width},
                             {"max_half_width_frames", filter.max_half_width_frames},
                             {"robust_iterations", filter.robust_iterations},
                             {"coherent_robustness", filter.coherent_robustness},
                             {"robust_min_mm", filter.robust_min_mm},
                             {"fill_gaps_frames", filter.fill_gaps_frames},
                             {"min_noise_mm", filter.min_noise_mm}};
  report["summary"] = summary;
  WriteJson(JoinPath(dir, "solve_report.json"), report);
  if (mesh) {
    ClipMeshes meshes;
    meshes.num_frames = markers.num_frames();
    meshes.num_vertices = puppet.num_vertices();
    meshes.data.resize(size_t(meshes.num_frames) * meshes.num_vertices * 3);
    for (int f = 0; f < meshes.num_frames; ++f) meshes.SetFrame(f, mesh(f));
    WriteClipMeshes(JoinPath(dir, "meshes.npy"), meshes);
  }
  return report;
}

// `baseline facs` (DESIGN §5.9): the FACS-blendshape baseline on the puppet's facs_shapes, with
// the same windows, threads and outputs as the sinew solve (channels facs/shape_###).
void SolveFacsShot(const ShotSolveOptions& a, const Puppet& puppet, const SolveMarkers& markers,
                   ShotSolveOutcome* outcome) {
  const FacsRig rig = FacsRigFromPuppet(puppet);
  FacsBaselineOptions o;
  o.window = a.solve.window;
  o.marker_filter = a.solve.marker_filter;
  o.threads = a.solve.threads;
  const FacsSolveResult r = SolveFacsBaseline(rig, markers, o);
  StagedDirectory out(a.out_dir);
  Curves& curves = outcome->curves;
  curves.fps = markers.fps;
  curves.first_frame = markers.first_frame;
  curves.channels = r.channels;
  curves.values = r.values;
  curves.provenance = {{"sinew_version", SINEW_VERSION}, {"baseline", "facs"}, {"puppet", a.puppet_dir},
                       {"puppet_hash", puppet.content_hash}, {"shot", a.shot_dir}, {"markers", outcome->markers_path},
                       {"window", {{"length", o.window.length}, {"overlap", o.window.overlap}}},
                       {"ridge_weight", o.ridge_weight}, {"smoothness_weight", o.smoothness_weight},
                       {"marker_loss_scale_mm", o.marker_loss_scale_mm}};
  Json report = MakeJsonDocument("sinew.solve_report", 1);
  report["baseline"] = "facs";
  std::function<Eigen::MatrixX3d(int)> mesh;
  if (a.write_meshes) mesh = [&](int f) { return FacsMesh(rig, r.values.row(f).transpose()); };
  outcome->report = WriteSolveOutputs(out.path(), curves, report, outcome->markers_path, puppet, markers,
                                      o.marker_filter, r.summary.ToJson(), mesh);
  out.Commit();
  outcome->facs_summary = r.summary;
  outcome->facs_shapes = r.summary.shapes;
}

// The shot's pupils2d/<camera>.csv and teeth2d/<camera>.csv (DESIGN §4) with its calibration
// and head_from_rig.json, for the pose step's 2D pupil and lower-incisor terms; false (and nothing
// loaded) when the calibration or stabilisation is absent, when neither track kind exists or when
// the puppet knows neither its pupils nor its incisors.
bool LoadLandmarks(const ShotInfo& shot,
                   const Puppet& puppet,
                   const SolveMarkers& markers,
                   LandmarkObservations* out) {
  const bool pupils = puppet.pupil_distance_mm[0] > 0 || puppet.pupil_distance_mm[1] > 0;
  const bool teeth = puppet.has_incisor(1);
  if (!pupils && !teeth) return false;
  const std::string head_path = shot.Path("head_from_rig.json");
  if (!FileExists(head_path) || !FileExists(shot.Path(shot.calibration))) return false;
  const Calibration calibration = ReadCalibration(shot.Path(shot.calibration));
  const StabilizationResult head = ReadHeadFromRig(head_path);
  const int F = markers.num_frames();
  out->head_from_rig.assign(F, Rigid3d());
  out->head_valid.assign(F, false);
  for (int f = 0; f < F; ++f) {
    const int row = markers.first_frame + f - head.first_frame;
    if (row < 0 || row >= head.num_frames()) continue;
    out->head_from_rig[f] = head.head_from_rig[row];
    out->head_valid[f] = head.Valid(row);
  }
  // F × 4 pixels of two named landmarks from one camera's track file (NaN where absent).
  auto read = [&](const std::string& path, const std::string& name, const char* first,
                  const char* second, bool* found) {
    Eigen::MatrixXd px = Eigen::MatrixXd::Constant(F, 4, std::numeric_limits<double>::quiet_NaN());
    if (!FileExists(path)) return px;
    *found = true;
    const Tracks2d t = ReadTracks2dCsv(path, name, markers.fps);
    for (int i = 0; i < 2; ++i) {
      const int k = t.MarkerIndex(i == 0 ? first : second);
      if (k < 0) continue;
      for (int r = 0; r < t.num_frames(); ++r) {
        const int f = t.first_frame + r - markers.first_frame;
        if (f < 0 || f >= F || !t.Valid(r, k)) continue;
        px(f, 2 * i) = t.x_px(r, k);
        px(f, 2 * i + 1) = t.y_px(r, k);
      }
    }
    return px;
  };
  bool any_teeth = false;
  for (const Camera& cam : calibration.cameras) {
    bool p = false, t = false;
    Eigen::MatrixXd pupil_px =
        read(shot.Path("pupils2d/" + cam.name + ".csv"), cam.name, "eye_left", "eye_right", &p);
    Eigen::MatrixXd teeth_px =
        read(shot.Path("teeth2d/" + cam.name + ".csv"), cam.name, "teeth_upper", "teeth_lower", &t);
    p = p && pupils;
    t = t && teeth;
    if (!p && !t) continue;
    if (!p) pupil_px.setConstant(std::numeric_limits<double>::quiet_NaN());
    if (!t) teeth_px.setConstant(std::numeric_limits<double>::quiet_NaN());
    any_teeth |= t;
    out->cameras.push_back(cam);
    out->pupils.push_back(std::move(pupil_px));
    out->teeth.push_back(std::move(teeth_px));
  }
  if (!any_teeth) out->teeth.clear();
  return !out->cameras.empty();
}

}  // namespace

void ShotSolveOptions::Check() const {
  if (puppet_dir.empty()) SINEW_THROW_INPUT() << "puppet: a puppet directory is required";
  if (shot_dir.empty()) SINEW_THROW_INPUT() << "shot: a shot directory is required";
  if (out_dir.empty()) SINEW_THROW_INPUT() << "out: an output directory is required";
  if (baseline != "sinew" && baseline != "facs")
    SINEW_THROW_INPUT() << "baseline: '" << baseline << "' is neither sinew nor facs";
  for (int k : window_indices)
    if (k < 0) SINEW_THROW_INPUT() << "--window-index " << k << ": window indices are 0-based";
  if (skip_if_blended && !solve.blend_only)
    SINEW_THROW_INPUT() << "--skip-if-blended: only with --blend (it skips a blend that is already done)";
  solve.Check();
}

Json CheckpointDigests(const std::string& windows_dir, int num_windows) {
  Json digests = Json::array();
  for (int k = 0; k < num_windows; ++k)
    digests.push_back(
        {{"window", k}, {"fnv1a64", Hex64(Fnv1a64(ReadFileToString(WindowCheckpointPath(windows_dir, k))))}});
  return digests;
}

bool CurvesBlendedFromCheckpoints(const std::string& out_dir) {
  const std::string report_path = JoinPath(out_dir, "solve_report.json");
  const std::string windows_dir = JoinPath(out_dir, "windows");
  if (!FileExists(report_path) || !FileExists(JoinPath(out_dir, "curves.json")) || !IsDirectory(windows_dir))
    return false;
  Json report;
  try {
    report = ReadJson(report_path);
  } catch (const InputError&) {
    return false;  // a damaged report: blend again
  }
  if (!report.contains("checkpoints") || !report["checkpoints"].is_array() || report["checkpoints"].empty())
    return false;
  const int n = int(report["checkpoints"].size());
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(windows_dir))
    files += entry.path().extension() == ".json";
  if (files != n) return false;
  for (int k = 0; k < n; ++k)
    if (!FileExists(WindowCheckpointPath(windows_dir, k))) return false;
  return CheckpointDigests(windows_dir, n) == report["checkpoints"];
}

ShotSolveOutcome SolveShot(const ShotSolveOptions& a) {
  a.Check();
  ShotSolveOutcome outcome;
  outcome.baseline = a.baseline;
  outcome.windows_dir = JoinPath(a.out_dir, "windows");
  if (a.skip_if_blended && a.solve.blend_only && CurvesBlendedFromCheckpoints(a.out_dir)) {
    outcome.already_blended = true;
    return outcome;
  }
  const Puppet puppet = ReadPuppet(a.puppet_dir);
  const ShotInfo shot = ReadShot(a.shot_dir);
  const std::string layout_path = shot.Path(shot.markers);
  if (!FileExists(layout_path)) SINEW_THROW_INPUT() << layout_path << ": the shot has no marker layout";
  const MarkerLayout layout = ReadMarkerLayout(layout_path, int(puppet.faces.rows()));
  const std::string markers_path = a.markers_file.empty() ? shot.Path("markers_head.c3d") : a.markers_file;
  outcome.markers_path = markers_path;
  if (!FileExists(markers_path)) SINEW_THROW_INPUT() << markers_path << ": no head-space markers (run sinew triangulate)";
  Tracks3d tracks = ReadTracks3d(markers_path, shot.fps);
  const SolveMarkers markers = MatchMarkers(puppet, layout, tracks);
  if (a.baseline == "facs") {
    SolveFacsShot(a, puppet, markers, &outcome);
    return outcome;
  }
  SolveOptions options = a.solve;
  if (!a.jaw_keys_file.empty()) {
    const JawKeys keys = ReadJawKeys(a.jaw_keys_file);
    std::vector<std::pair<double, double>> ranges;
    for (const ControlRange& c : puppet.jaw_controls) ranges.emplace_back(c.min, c.max);
    keys.CheckAgainst(a.jaw_keys_file, markers.first_frame, markers.num_frames(), ranges);
    for (const JawKey& k : keys.keys) options.jaw_keys[k.frame - markers.first_frame] = k.jaw_controls;
  }
  // Window checkpoints live in <out>/windows from the first finished window on, so a killed solve
  // can be resumed; the other outputs appear only when the solve is complete.
  const std::string windows_dir = JoinPath(a.out_dir, "windows");
  outcome.windows_dir = windows_dir;
  options.checkpoint_dir = windows_dir;
  options.only_windows = a.window_indices;
  const int num_windows = int(SplitIntoWindows(markers.num_frames(), options.window).size());
  for (int k : options.only_windows)
    if (k >= num_windows)
      SINEW_THROW_INPUT() << "--window-index " << k << ": the shot has " << num_windows << " window(s) of "
                          << options.window.length << " frames (overlap " << options.window.overlap << "), 0.."
                          << num_windows - 1;
  if (options.blend_only && !IsDirectory(windows_dir))
    SINEW_THROW_INPUT() << windows_dir << ": no window checkpoints to blend (run sinew solve --window-index K first)";
  MakeDirectories(windows_dir);
  LandmarkObservations landmarks;
  const bool use_landmarks = LoadLandmarks(shot, puppet, markers, &landmarks);
  auto observed = [](const std::vector<Eigen::MatrixXd>& tracks) {
    for (const Eigen::MatrixXd& px : tracks)
      if (px.array().isFinite().any()) return true;
    return false;
  };
  outcome.pose_uses_pupils = use_landmarks && options.pose.pupil_weight > 0 && observed(landmarks.pupils);
  outcome.pose_uses_teeth = use_landmarks && options.pose.teeth_weight > 0 && observed(landmarks.teeth);
  const SolveResult r = Solve(puppet, markers, options, use_landmarks ? &landmarks : nullptr);
  outcome.complete = r.complete;
  outcome.solved_windows = r.solved_windows;
  outcome.resumed_windows = r.resumed_windows;
  outcome.summary = r.summary;
  if (!r.complete) return outcome;

  StagedDirectory out(a.out_dir);
  Curves& curves = outcome.curves;
  curves.fps = markers.fps;
  curves.first_frame = markers.first_frame;
  curves.channels = r.channels;
  curves.values = r.values;
  curves.provenance = {{"sinew_version", SINEW_VERSION}, {"puppet", a.puppet_dir}, {"puppet_hash", puppet.content_hash},
                       {"shot", a.shot_dir}, {"markers", markers_path},
                       {"window", {{"length", a.solve.window.length}, {"overlap", a.solve.window.overlap}}}};
  std::function<Eigen::MatrixX3d(int)> mesh;
  if (a.write_meshes) mesh = [&](int f) { return puppet.EvaluateMesh(r.theta[f], r.gamma.row(f).transpose()); };
  Json report = MakeJsonDocument("sinew.solve_report", 1);
  report["checkpoints"] = CheckpointDigests(windows_dir, num_windows);
  outcome.report = WriteSolveOutputs(out.path(), curves, report, markers_path, puppet, markers,
                                     a.solve.marker_filter, r.summary.ToJson(), mesh);
  std::filesystem::rename(windows_dir, JoinPath(out.path(), "windows"));  // keep the checkpoints
  out.Commit();
  return outcome;
}

}  // namespace sinew
