// `sinew eval`: accuracy of a solve against a synthetic shot's ground truth (truth/meshes.npy):
// vertex errors (mm, face mask) of the solved meshes and of the pseudo-inverse targets alone,
// marker residuals and jitter (mean vertex acceleration).
#include <cmath>
#include <algorithm>
#include <cstdio>
#include <memory>

#include "capture/marker_layout.h"
#include "capture/shot.h"
#include "capture/tracks.h"
#include "cli/commands.h"
#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "export/curves.h"
#include "model/dataset.h"
#include "model/puppet.h"
#include "solver/solve.h"

namespace sinew::cli {
namespace {

struct EvalArgs {
  std::string solve_dir, shot_dir, puppet_dir;
  bool json = false;
};

struct ErrorStats {
  double sum = 0, max = 0;
  long count = 0;
  void Add(double e) { sum += e; max = std::max(max, e); ++count; }
  double mean() const { return count ? sum / count : 0.0; }
  Json ToJson() const { return {{"mean_mm", mean()}, {"max_mm", max}, {"samples", count}}; }
};

// Mean over frames 1..F-2 and mask vertices of ‖V_{t+1} − 2V_t + V_{t−1}‖ (mm / frame²).
double Jitter(const std::vector<Eigen::MatrixX3d>& meshes, const std::vector<int>& mask) {
  double s = 0;
  long n = 0;
  for (size_t t = 1; t + 1 < meshes.size(); ++t)
    for (int v : mask) {
      s += (meshes[t + 1].row(v) - 2.0 * meshes[t].row(v) + meshes[t - 1].row(v)).norm();
      ++n;
    }
  return n ? s / n : 0.0;
}

void RunEval(const EvalArgs& a) {
  const Puppet puppet = ReadPuppet(a.puppet_dir);
  const ShotInfo shot = ReadShot(a.shot_dir);
  const int N = puppet.num_vertices(), S = puppet.num_strains();
  const Curves curves = ReadCurvesJson(JoinPath(a.solve_dir, "curves.json"));
  const ClipMeshes truth = ReadClipMeshes(shot.Path("truth/meshes.npy"), N);
  const std::vector<std::string> channels = SolveChannels(puppet);
  std::vector<int> column(channels.size());
  for (size_t c = 0; c < channels.size(); ++c) {
    column[c] = curves.ChannelIndex(channels[c]);
    if (column[c] < 0) SINEW_THROW_INPUT() << a.solve_dir << "/curves.json: lacks channel " << channels[c];
  }
  const int F = curves.num_frames();
  const int offset = curves.first_frame - shot.first_frame;
  if (offset < 0 || offset + F > truth.num_frames)
    SINEW_THROW_INPUT() << a.solve_dir << ": frames " << curves.first_frame << ".." << curves.last_frame()
                        << " are outside the shot's ground truth";
  const std::string meshes_path = JoinPath(a.solve_dir, "meshes.npy");
  std::vector<Eigen::MatrixX3d> solved(F), truths(F);
  if (FileExists(meshes_path)) {
    const ClipMeshes m = ReadClipMeshes(meshes_path, N, F);
    for (int f = 0; f < F; ++f) solved[f] = m.Frame(f);
  } else {
    for (int f = 0; f < F; ++f) {
      Eigen::VectorXd row(channels.size());
      for (size_t c = 0; c < channels.size(); ++c) row[c] = curves.values(f, column[c]);
      const PoseParameters theta = row.segment<kNumPoseParameters>(S);
      solved[f] = puppet.EvaluateMesh(theta, row.head(S));
    }
  }
  for (int f = 0; f < F; ++f) truths[f] = truth.Frame(offset + f);
  const std::vector<int>& mask = puppet.face_mask;
  ErrorStats solve_err;
  for (int f = 0; f < F; ++f)
    for (int v : mask) solve_err.Add((solved[f].row(v) - truths[f].row(v)).norm());

  // Pseudo-inverse targets alone, from the markers the solve used.
  Json report_json;
  std::string markers_path = shot.Path("markers_head.c3d");
  const std::string report_path = JoinPath(a.solve_dir, "solve_report.json");
  if (FileExists(report_path)) {
    report_json = ReadJson(report_path);
    if (report_json.contains("markers_file")) markers_path = report_json["markers_file"].get<std::string>();
  }
  ErrorStats target_err;
  const MarkerLayout layout = ReadMarkerLayout(shot.Path(shot.markers), int(puppet.faces.rows()));
  const SolveMarkers markers = MatchMarkers(puppet, layout, ReadTracks3d(markers_path, shot.fps));
  {
    const PseudoInverse pinv = MakePseudoInverse(puppet, markers, PseudoInverseOptions());
    const PseudoInverseResult c = pinv.Solve(markers.xyz, markers.visible);
    const Eigen::MatrixXd targets = pinv.TargetsAt(c.coefficients, mask);
    for (int f = 0; f < F && f + curves.first_frame - markers.first_frame < markers.num_frames(); ++f) {
      const int mf = f + curves.first_frame - markers.first_frame;
      if (mf < 0) continue;
      for (size_t i = 0; i < mask.size(); ++i)
        target_err.Add((targets.row(mf).segment<3>(3 * i).transpose() - truths[f].row(mask[i]).transpose()).norm());
    }
  }
  Json out = MakeJsonDocument("sinew.eval", 1);
  out["frames"] = F;
  out["face_mask_vertices"] = mask.size();
  out["solve_vertex_error"] = solve_err.ToJson();
  out["target_vertex_error"] = target_err.ToJson();
  out["jitter_mm_per_frame2"] = {{"solve", Jitter(solved, mask)}, {"truth", Jitter(truths, mask)}};
  if (report_json.contains("summary")) {
    out["marker_residual_mm"] = report_json["summary"].value("mean_marker_residual_mm", -1.0);
    out["target_marker_residual_mm"] = report_json["summary"].value("mean_target_marker_residual_mm", -1.0);
  }
  if (a.json) {
    std::printf("%s\n", out.dump(1).c_str());
    return;
  }
  std::printf("frames %d, face-mask vertices %zu\n", F, mask.size());
  std::printf("solve   vertex error mean %.3f mm  max %.3f mm\n", solve_err.mean(), solve_err.max);
  std::printf("targets vertex error mean %.3f mm  max %.3f mm (pseudo-inverse alone)\n", target_err.mean(),
              target_err.max);
  std::printf("jitter (mean vertex acceleration) solve %.4f  truth %.4f mm/frame^2\n", Jitter(solved, mask),
              Jitter(truths, mask));
  if (out.contains("marker_residual_mm"))
    std::printf("marker residual solve %.3f mm  targets %.3f mm\n", out["marker_residual_mm"].get<double>(),
                out["target_marker_residual_mm"].get<double>());
}

}  // namespace

void AddEvalCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("eval", "Evaluate a solve against a synthetic shot's ground truth");
  auto a = std::make_shared<EvalArgs>();
  cmd->add_option("--solve", a->solve_dir, "solve directory (sinew solve --out)")->required();
  cmd->add_option("--shot", a->shot_dir, "shot directory with truth/meshes.npy")->required();
  cmd->add_option("--puppet", a->puppet_dir, "puppet directory")->required();
  cmd->add_flag("--json", a->json, "print the report as JSON");
  cmd->callback([a] { RunEval(*a); });
}

}  // namespace sinew::cli
