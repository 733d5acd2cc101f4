#include "capture/shot_triangulation.h"

#include <algorithm>

#include "calibration/camera.h"
#include "capture/shot.h"
#include "capture/tracks.h"
#include "core/error.h"

namespace sinew {

ShotTriangulationSummary TriangulateShot(const ShotTriangulationOptions& options,
                                         const std::string& shot_dir,
                                         const MarkerLayout& layout,
                                         const Eigen::MatrixX3d& neutral_markers_in_head) {
  options.Check();
  SINEW_CHECK_EQ(neutral_markers_in_head.rows(), layout.size());
  ShotInfo shot = ReadShot(shot_dir);
  const Calibration calib = ReadCalibration(shot.Path(shot.calibration));
  calib.Check();
  if (shot.tracks2d.empty()) {
    SINEW_THROW_INPUT() << shot.Path("shot.json") << ": tracks2d: no 2D tracks (run `sinew track` first)";
  }
  const std::vector<std::string> names = layout.Names();
  std::vector<Tracks2d> tracks;
  for (const auto& [camera, file] : shot.tracks2d) {
    calib.Get(camera);
    tracks.push_back(ReadTracks2dCsv(shot.Path(file), camera, shot.fps, names));
  }
  ShotTriangulationSummary summary;
  const Tracks3d markers_in_rig = Triangulate(options.triangulation, calib, tracks, &summary.triangulation, names);

  const std::vector<int> stable = layout.StableIndices();
  if (stable.size() < 3) {
    SINEW_THROW_INPUT() << "markers: need at least 3 stable markers for stabilisation, found " << stable.size();
  }
  std::vector<std::string> stable_names;
  Eigen::MatrixX3d stable_in_head(stable.size(), 3);
  for (size_t i = 0; i < stable.size(); ++i) {
    stable_names.push_back(names[stable[i]]);
    stable_in_head.row(i) = neutral_markers_in_head.row(stable[i]);
  }
  const StabilizationResult head = Stabilize(options.stabilization, markers_in_rig, stable_names, stable_in_head);

  // Every file is complete before shot.json names it (each writer is atomic).
  summary.markers3d_path = shot.Path("markers3d.c3d");
  summary.head_from_rig_path = shot.Path("head_from_rig.json");
  summary.markers_head_path = shot.Path("markers_head.c3d");
  WriteTracks3d(summary.markers3d_path, markers_in_rig);
  WriteHeadFromRig(summary.head_from_rig_path, head);
  WriteTracks3d(summary.markers_head_path, head.markers_in_head);
  shot.markers3d = "markers3d.c3d";
  WriteShot(shot.dir, shot);

  std::vector<double> rms;
  for (int f = 0; f < head.num_frames(); ++f) {
    if (head.Valid(f)) rms.push_back(head.rms_mm[f]);
  }
  std::sort(rms.begin(), rms.end());
  summary.frames = head.num_frames();
  summary.frames_failed = head.frames_failed;
  summary.median_stabilization_rms_mm = rms.empty() ? -1.0 : rms[rms.size() / 2];
  return summary;
}

}  // namespace sinew
