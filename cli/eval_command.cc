// `sinew eval`: accuracy of a solve (sinew or the FACS baseline) against a synthetic shot's ground
// truth (truth/meshes.npy): vertex errors (mm, face mask) of the solved meshes and of the
// pseudo-inverse targets alone, marker residuals, jitter (mean vertex acceleration) and seams.
// The metrics are solver/evaluation.h's EvaluateSolve, which bench/solver_bench also runs.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <utility>

#include "capture/marker_layout.h"
#include "capture/shot.h"
#include "capture/tracks.h"
#include "cli/commands.h"
#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "export/curves.h"
#include "model/actor_import.h"
#include "model/dataset.h"
#include "model/puppet.h"
#include "solver/evaluation.h"
#include "solver/facs_baseline.h"
#include "solver/solve.h"

namespace sinew::cli {
namespace {

struct EvalArgs {
  std::string solve_dir, shot_dir, puppet_dir;
  std::string mask;  // vertex selection (ReadVertexSelection); empty: the puppet's face mask
  bool json = false;
};

// The solved meshes of a solve directory: meshes.npy when written, else evaluated from the curves
// (the puppet's rig, or the FACS-baseline rig for `facs/` channels).
std::vector<Eigen::MatrixX3d> SolvedMeshes(const EvalArgs& a, const Puppet& puppet, const Curves& curves) {
  const int N = puppet.num_vertices(), S = puppet.num_strains(), F = curves.num_frames();
  std::vector<Eigen::MatrixX3d> solved(F);
  const std::string meshes_path = JoinPath(a.solve_dir, "meshes.npy");
  if (FileExists(meshes_path)) {
    const ClipMeshes m = ReadClipMeshes(meshes_path, N, F);
    for (int f = 0; f < F; ++f) solved[f] = m.Frame(f);
    return solved;
  }
  const bool facs = !curves.channels.empty() && curves.channels[0].rfind("facs/", 0) == 0;
  const std::vector<std::string> channels =
      facs ? FacsChannels(int(puppet.facs_shapes.cols())) : SolveChannels(puppet);
  std::vector<int> column(channels.size());
  for (size_t c = 0; c < channels.size(); ++c) {
    column[c] = curves.ChannelIndex(channels[c]);
    if (column[c] < 0) SINEW_THROW_INPUT() << a.solve_dir << "/curves.json: lacks channel " << channels[c];
  }
  const FacsRig rig = facs ? FacsRigFromPuppet(puppet) : FacsRig();
  for (int f = 0; f < F; ++f) {
    Eigen::VectorXd row(channels.size());
    for (size_t c = 0; c < channels.size(); ++c) row[c] = curves.values(f, column[c]);
    if (facs) {
      solved[f] = FacsMesh(rig, row);
    } else {
      const PoseParameters theta = row.segment<kNumPoseParameters>(S);
      solved[f] = puppet.EvaluateMesh(theta, row.head(S));
    }
  }
  return solved;
}

void RunEval(const EvalArgs& a) {
  const Puppet puppet = ReadPuppet(a.puppet_dir);
  const ShotInfo shot = ReadShot(a.shot_dir);
  const int N = puppet.num_vertices();
  const Curves curves = ReadCurvesJson(JoinPath(a.solve_dir, "curves.json"));
  const ClipMeshes truth = ReadClipMeshes(shot.Path("truth/meshes.npy"), N);
  const int F = curves.num_frames();
  const int offset = curves.first_frame - shot.first_frame;
  if (offset < 0 || offset + F > truth.num_frames)
    SINEW_THROW_INPUT() << a.solve_dir << ": frames " << curves.first_frame << ".." << curves.last_frame()
                        << " are outside the shot's ground truth";
  const std::vector<Eigen::MatrixX3d> solved = SolvedMeshes(a, puppet, curves);
  std::vector<Eigen::MatrixX3d> truths(F);
  for (int f = 0; f < F; ++f) truths[f] = truth.Frame(offset + f);

  // The markers the solve used (for the pseudo-inverse targets alone) and its windows (seams).
  Json report_json;
  std::string markers_path = shot.Path("markers_head.c3d");
  const std::string report_path = JoinPath(a.solve_dir, "solve_report.json");
  EvaluateSolveOptions options;
  if (FileExists(report_path)) {
    report_json = ReadJson(report_path);
    if (report_json.contains("markers_file")) markers_path = report_json["markers_file"].get<std::string>();
    // The targets from the markers as the solve filtered them (a report without the field is
    // from a solve with no filter).
    options.marker_filter.half_width_frames = 0;
    if (report_json.contains("marker_filter")) {
      const Json& mf = report_json["marker_filter"];
      options.marker_filter.half_width_frames = mf.value("half_width_frames", 0);
      options.marker_filter.robust_iterations =
          mf.value("robust_iterations", options.marker_filter.robust_iterations);
      options.marker_filter.robust_min_mm =
          mf.value("robust_min_mm", options.marker_filter.robust_min_mm);
      options.marker_filter.fill_gaps_frames = mf.value("fill_gaps_frames", 0);
      // A report without the fields is from a filter of one width for every marker, whose
      // robustness passes did not look at the neighbours.
      options.marker_filter.adaptive_width = mf.value("adaptive_width", false);
      options.marker_filter.coherent_robustness = mf.value("coherent_robustness", false);
      options.marker_filter.max_half_width_frames =
          mf.value("max_half_width_frames", options.marker_filter.max_half_width_frames);
      options.marker_filter.min_noise_mm = mf.value("min_noise_mm", 0.0);
    }
    if (report_json.contains("summary") && report_json["summary"].contains("windows"))
      for (const Json& w : report_json["summary"]["windows"])
        options.windows.push_back({w.value("index", 0), w.value("begin", 0), w.value("end", 0)});
  }
  const MarkerLayout layout = ReadMarkerLayout(shot.Path(shot.markers), int(puppet.faces.rows()));
  const SolveMarkers markers = MatchMarkers(puppet, layout, ReadTracks3d(markers_path, shot.fps));
  options.puppet = &puppet;
  options.markers = &markers;
  options.marker_row_offset = curves.first_frame - markers.first_frame;
  const std::vector<int> mask =
      a.mask.empty() ? puppet.face_mask
                     : ReadVertexSelection(a.mask, "--mask", N, [N](int v) { return v >= 0 && v < N ? v : -1; });
  const SolveEvaluation e = EvaluateSolve(solved, truths, mask, options);

  Json out = MakeJsonDocument("sinew.eval", 1);
  out.update(e.ToJson());
  out["mask"] = {{"vertices", mask.size()}, {"source", a.mask.empty() ? "the puppet's face mask" : a.mask}};
  // The solve's report holds its marker residuals (null where none was measured): copied as
  // they are, a missing one null here too.
  if (report_json.contains("summary")) {
    const Json& summary = report_json["summary"];
    const std::pair<const char*, const char*> copies[] = {
        {"marker_residual_mm", "mean_marker_residual_mm"},
        {"target_marker_residual_mm", "mean_target_marker_residual_mm"}};
    for (const auto& [to, from] : copies) {
      const bool measured = summary.contains(from) && summary[from].is_number() && summary[from].get<double>() >= 0;
      out[to] = measured ? summary[from] : Json(nullptr);
    }
  }
  if (a.json) {
    std::printf("%s\n", out.dump(1).c_str());
    return;
  }
  std::printf("frames %d, %s vertices %zu\n", F, a.mask.empty() ? "face-mask" : "--mask", mask.size());
  std::printf("solve   vertex error mean %.3f mm  max %.3f mm\n", e.solve.mean_mm(), e.solve.max_mm);
  std::printf("targets vertex error mean %.3f mm  max %.3f mm (pseudo-inverse alone)\n", e.targets.mean_mm(),
              e.targets.max_mm);
  std::printf("jitter (mean vertex acceleration) solve %.4f  truth %.4f mm/frame^2\n", e.jitter_solve,
              e.jitter_truth);
  if (e.has_seams)
    std::printf("seams: max acceleration in %d blend frames %.4f (truth %.4f), elsewhere %.4f mm/frame^2\n",
                e.seams.blend_frames, e.seams.max_acceleration_blend, e.seams.truth_max_acceleration_blend,
                e.seams.max_acceleration_other);
  if (out.contains("marker_residual_mm")) {
    const auto mm = [&](const char* key) { return MmOrNone(out[key].is_number() ? out[key].get<double>() : -1.0); };
    std::printf("marker residual solve %s  targets %s\n", mm("marker_residual_mm").c_str(),
                mm("target_marker_residual_mm").c_str());
  }
}

}  // namespace

void AddEvalCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("eval", "Evaluate a solve against a synthetic shot's ground truth");
  auto a = std::make_shared<EvalArgs>();
  cmd->add_option("--solve", a->solve_dir, "solve directory (sinew solve --out)")->required();
  cmd->add_option("--shot", a->shot_dir, "shot directory with truth/meshes.npy")->required();
  cmd->add_option("--puppet", a->puppet_dir, "puppet directory")->required();
  cmd->add_option("--mask", a->mask,
                  "vertices to evaluate on: ranges 'A-B,C' of the puppet's mesh or a JSON file of ids "
                  "(default: the puppet's face mask)");
  cmd->add_flag("--json", a->json, "print the report as JSON");
  cmd->callback([a] { RunEval(*a); });
}

}  // namespace sinew::cli
