// `sinew solve`: stabilised head-space markers -> animation curves of the puppet (DESIGN §4
// "Solve", §5.5–§5.8; solver/solve.h).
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

struct SolveArgs {
  std::string puppet_dir, shot_dir, out_dir, markers_file;
  bool write_meshes = false;
  SolveOptions options;
};

void RunSolve(const SolveArgs& a) {
  a.options.Check();
  const Puppet puppet = ReadPuppet(a.puppet_dir);
  const ShotInfo shot = ReadShot(a.shot_dir);
  const std::string layout_path = shot.Path(shot.markers);
  if (!FileExists(layout_path)) SINEW_THROW_INPUT() << layout_path << ": the shot has no marker layout";
  const MarkerLayout layout = ReadMarkerLayout(layout_path, int(puppet.faces.rows()));
  const std::string markers_path = a.markers_file.empty() ? shot.Path("markers_head.c3d") : a.markers_file;
  if (!FileExists(markers_path)) SINEW_THROW_INPUT() << markers_path << ": no head-space markers (run sinew triangulate)";
  Tracks3d tracks = ReadTracks3d(markers_path, shot.fps);
  const SolveMarkers markers = MatchMarkers(puppet, layout, tracks);
  const SolveResult r = Solve(puppet, markers, a.options);

  StagedDirectory out(a.out_dir);
  Curves curves;
  curves.fps = markers.fps;
  curves.first_frame = markers.first_frame;
  curves.channels = r.channels;
  curves.values = r.values;
  curves.provenance = {{"sinew_version", SINEW_VERSION}, {"puppet", a.puppet_dir}, {"puppet_hash", puppet.content_hash},
                       {"shot", a.shot_dir}, {"markers", markers_path},
                       {"window", {{"length", a.options.window.length}, {"overlap", a.options.window.overlap}}}};
  curves.Check();
  WriteCurvesJson(JoinPath(out.path(), "curves.json"), curves);
  WriteCurvesCsv(JoinPath(out.path(), "curves.csv"), curves);
  WriteCurvesAnim(JoinPath(out.path(), "curves.anim"), curves);
  Json report = MakeJsonDocument("sinew.solve_report", 1);
  report["markers_file"] = markers_path;
  report["puppet_hash"] = puppet.content_hash;
  report["first_frame"] = markers.first_frame;
  report["fps"] = markers.fps;
  report["summary"] = r.summary.ToJson();
  WriteJson(JoinPath(out.path(), "solve_report.json"), report);
  if (a.write_meshes) {
    ClipMeshes meshes;
    meshes.num_frames = markers.num_frames();
    meshes.num_vertices = puppet.num_vertices();
    meshes.data.resize(size_t(meshes.num_frames) * meshes.num_vertices * 3);
    for (int f = 0; f < meshes.num_frames; ++f)
      meshes.SetFrame(f, puppet.EvaluateMesh(r.theta[f], r.gamma.row(f).transpose()));
    WriteClipMeshes(JoinPath(out.path(), "meshes.npy"), meshes);
  }
  out.Commit();
  const SolveSummary& s = r.summary;
  std::printf("solved %d frames, %d markers, %d solve vertices (%d pose), %zu windows in %.1f s "
              "(pseudo-inverse %.2f s, windows %.1f s; %.1f fps)\n",
              s.frames, s.markers, s.solve_vertices, s.pose_vertices, s.windows.size(), s.total_s, s.pseudo_inverse_s,
              s.windows_s, s.frames / std::max(1e-9, s.total_s));
  std::printf("mean marker residual %.3f mm; wrote %s\n", s.mean_marker_residual_mm(), a.out_dir.c_str());
}

}  // namespace

void AddSolveCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("solve", "Solve a shot's stabilised markers into puppet animation curves");
  auto a = std::make_shared<SolveArgs>();
  cmd->add_option("--puppet", a->puppet_dir, "puppet directory (sinew train)")->required();
  cmd->add_option("--shot", a->shot_dir, "shot directory (shot.json, markers.json, markers_head.c3d)")->required();
  cmd->add_option("--out", a->out_dir, "output solve directory")->required();
  cmd->add_option("--markers", a->markers_file, "head-space markers (.c3d/.trc/.csv/.json; default: shot's markers_head.c3d)");
  cmd->add_option("--threads", a->options.threads, "threads over windows (0: all cores)")->capture_default_str();
  cmd->add_option("--window", a->options.window.length, "frames per window")->capture_default_str();
  cmd->add_option("--overlap", a->options.window.overlap, "frames shared by neighbouring windows")->capture_default_str();
  cmd->add_option("--solve-vertices", a->options.max_solve_vertices, "face-mask solve vertices (at most)")->capture_default_str();
  cmd->add_option("--ae-weight", a->options.strain.autoencoder_weight, "strain step AE prior weight")->capture_default_str();
  cmd->add_option("--strain-smoothness", a->options.strain.smoothness_weight, "strain velocity penalty")->capture_default_str();
  cmd->add_option("--strain-ridge", a->options.strain.ridge_weight, "strain ridge weight")->capture_default_str();
  cmd->add_option("--strain-iterations", a->options.strain.max_iterations, "strain step sweeps")->capture_default_str();
  cmd->add_flag("--pose-only", [a](int64_t) { a->options.solve_strains = false; }, "skip the strain step (γ = 0)");
  cmd->add_option("--jaw-acceleration", a->options.pose.jaw_acceleration_weight, "jaw acceleration penalty")->capture_default_str();
  cmd->add_flag("--write-meshes", a->write_meshes, "also write meshes.npy (F x N x 3 float32, head space)");
  cmd->callback([a] { RunSolve(*a); });
}

}  // namespace sinew::cli
