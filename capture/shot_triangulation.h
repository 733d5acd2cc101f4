#pragma once
// Triangulation and stabilisation of a whole shot (what `sinew triangulate` and `sinew demo` run):
// tracks2d/ -> markers3d.c3d (rig space) -> head_from_rig.json + markers_head.c3d (head space).

#include <string>

#include "capture/marker_layout.h"
#include "capture/stabilization.h"
#include "capture/triangulation.h"

namespace sinew {

struct ShotTriangulationOptions {
  TriangulationOptions triangulation;
  StabilizationOptions stabilization;
  void Check() const { triangulation.Check(); stabilization.Check(); }
};

struct ShotTriangulationSummary {
  TriangulationSummary triangulation;
  int frames = 0, frames_failed = 0;
  double median_stabilization_rms_mm = -1.0;
  std::string markers3d_path, head_from_rig_path, markers_head_path;
};

// Reads the shot's calibration and 2D tracks, triangulates every marker of `layout`, stabilises
// on its `stable` markers against `neutral_markers_in_head` (#markers x 3, the layout evaluated on
// the neutral), writes the three files into the shot and points shot.json's markers3d at them.
// Throws InputError when the shot has no 2D tracks, names an unknown camera or the layout has
// fewer than 3 stable markers.
ShotTriangulationSummary TriangulateShot(const ShotTriangulationOptions& options,
                                         const std::string& shot_dir,
                                         const MarkerLayout& layout,
                                         const Eigen::MatrixX3d& neutral_markers_in_head);

}  // namespace sinew
