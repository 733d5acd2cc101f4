// `sinew triangulate`: a shot's 2D tracks -> rig-space markers, head stabilisation, head-space
// markers (capture/triangulation.h, capture/stabilization.h).
#include <algorithm>
#include <cstdio>
#include <memory>

#include "calibration/camera.h"
#include "capture/shot.h"
#include "capture/stabilization.h"
#include "capture/tracks.h"
#include "capture/triangulation.h"
#include "cli/commands.h"
#include "core/error.h"
#include "core/file.h"
#include "model/actor.h"

namespace sinew::cli {
namespace {

struct TriangulateArgs {
  std::string shot_dir, actor_dir;
  TriangulationOptions triangulation;
  StabilizationOptions stabilization;
};

void RunTriangulate(const TriangulateArgs& args) {
  args.triangulation.Check();
  args.stabilization.Check();
  ShotInfo shot = ReadShot(args.shot_dir);
  const Calibration calib = ReadCalibration(shot.Path(shot.calibration));
  calib.Check();
  const std::string actor_dir =
      FileExists(JoinPath(args.actor_dir, "actor/actor.json")) ? JoinPath(args.actor_dir, "actor") : args.actor_dir;
  const Actor actor = ReadActor(actor_dir);
  if (shot.tracks2d.empty()) {
    SINEW_THROW_INPUT() << shot.Path("shot.json") << ": tracks2d: no 2D tracks (run `sinew track` first)";
  }
  const std::vector<std::string> names = actor.markers.Names();
  std::vector<Tracks2d> tracks;
  for (const auto& [camera, file] : shot.tracks2d) {
    calib.Get(camera);
    tracks.push_back(ReadTracks2dCsv(shot.Path(file), camera, shot.fps, names));
  }
  TriangulationSummary tri;
  const Tracks3d markers_in_rig = Triangulate(args.triangulation, calib, tracks, &tri, names);

  // Stable markers and their neutral head-space positions.
  const Eigen::MatrixX3d neutral = actor.markers.Evaluate(actor.neutral.vertices, actor.neutral.faces);
  std::vector<std::string> stable_names;
  std::vector<int> stable = actor.markers.StableIndices();
  Eigen::MatrixX3d stable_in_head(stable.size(), 3);
  for (size_t i = 0; i < stable.size(); ++i) {
    stable_names.push_back(names[stable[i]]);
    stable_in_head.row(i) = neutral.row(stable[i]);
  }
  if (stable.size() < 3) {
    SINEW_THROW_INPUT() << actor_dir << ": markers: need at least 3 stable markers for stabilisation, found "
                        << stable.size();
  }
  const StabilizationResult head = Stabilize(args.stabilization, markers_in_rig, stable_names, stable_in_head);

  // Every file is complete before shot.json names it (each writer is atomic).
  WriteTracks3d(shot.Path("markers3d.c3d"), markers_in_rig);
  WriteHeadFromRig(shot.Path("head_from_rig.json"), head);
  WriteTracks3d(shot.Path("markers_head.c3d"), head.markers_in_head);
  shot.markers3d = "markers3d.c3d";
  WriteShot(shot.dir, shot);

  std::vector<double> rms;
  for (int f = 0; f < head.num_frames(); ++f) {
    if (head.Valid(f)) rms.push_back(head.rms_mm[f]);
  }
  std::sort(rms.begin(), rms.end());
  std::printf("triangulated %d points over %d frames and %d markers (%d failed, %d with too few views)\n",
              tri.points_triangulated, tri.num_frames, tri.num_markers, tri.points_failed,
              tri.points_too_few_views);
  std::printf("views: %d used, %d rejected over %.2f px; median reprojection %.3f px\n", tri.views_used,
              tri.views_rejected, args.triangulation.max_reprojection_px, tri.median_reprojection_px);
  std::printf("stabilisation: %d frames, %d failed; median rms %.3f mm\n", head.num_frames(), head.frames_failed,
              rms.empty() ? -1.0 : rms[rms.size() / 2]);
  std::printf("wrote %s, %s, %s\n", shot.Path("markers3d.c3d").c_str(), shot.Path("head_from_rig.json").c_str(),
              shot.Path("markers_head.c3d").c_str());
}

}  // namespace

void AddTriangulateCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("triangulate", "Triangulate a shot's 2D tracks and stabilise the head");
  auto a = std::make_shared<TriangulateArgs>();
  cmd->add_option("--shot", a->shot_dir, "shot directory (shot.json with tracks2d)")->required();
  cmd->add_option("--actor", a->actor_dir, "actor package (stable markers, neutral mesh)")->required();
  cmd->add_option("--max-reprojection-px", a->triangulation.max_reprojection_px,
                  "reject views over this reprojection error")->capture_default_str();
  cmd->add_option("--huber-px", a->triangulation.huber_px, "Huber scale of the reprojection residual")
      ->capture_default_str();
  cmd->add_option("--min-views", a->triangulation.min_views, "views a point needs")->capture_default_str();
  cmd->add_option("--smoothing-frames", a->stabilization.smoothing_frames,
                  "temporal smoothing of head_from_rig (0: off)")->capture_default_str();
  cmd->add_option("--threads", a->triangulation.threads, "threads over frames (0: all cores)")->capture_default_str();
  cmd->callback([a] {
    a->stabilization.threads = a->triangulation.threads;
    RunTriangulate(*a);
  });
}

}  // namespace sinew::cli
