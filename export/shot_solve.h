#pragma once
// A shot's solve from files to files (DESIGN §4 "Solve"): what `sinew solve` and the Python
// module's `solve` both run. Reads the puppet, the shot's marker layout and head-space markers
// (and its pupils2d/, teeth2d/, calibration and head_from_rig.json for the pose step's 2D
// terms), solves with solver/solve.h (or the FACS baseline, solver/facs_baseline.h) and writes
// curves.{json,csv,anim}, solve_report.json, optional meshes.npy and windows/ into `out_dir`,
// staged (complete or not at all). Window checkpoints go to <out_dir>/windows as they finish.

#include <string>
#include <vector>

#include "core/json.h"
#include "export/curves.h"
#include "solver/facs_baseline.h"
#include "solver/solve.h"

namespace sinew {

struct ShotSolveOptions {
  std::string puppet_dir, shot_dir, out_dir;
  // Head-space markers (.c3d/.trc/.csv/.json); "": the shot's markers_head.c3d.
  std::string markers_file;
  // jaw_keys.json (sinew review): jaw controls held at these frames; "": none.
  std::string jaw_keys_file;
  // Also write meshes.npy (F x N x 3 float32, head space).
  bool write_meshes = false;
  // Solve only these windows (a farm task), writing checkpoints; empty: all.
  std::vector<int> window_indices;
  // "sinew", or "facs" for the FACS-blendshape baseline (DESIGN §5.9).
  std::string baseline = "sinew";
  // With SolveOptions::blend_only: nothing to do, and nothing read but the outputs, when the
  // curves in out_dir were blended from exactly the checkpoints there (solve_report.json's
  // `checkpoints` digests); the farm's blend job after a task that solved and blended the shot.
  bool skip_if_blended = false;
  SolveOptions solve;
  void Check() const;  // Throws InputError naming the bad field.
};

struct ShotSolveOutcome {
  std::string baseline;      // as asked
  std::string markers_path;  // the markers file read
  std::string windows_dir;   // where the window checkpoints are
  // False when only some windows were solved (window_indices): nothing but checkpoints written.
  bool complete = true;
  // skip_if_blended found the curves current: nothing was read or written.
  bool already_blended = false;
  std::vector<int> solved_windows, resumed_windows;
  // The pose step had pupil / lower-incisor observations to use.
  bool pose_uses_pupils = false, pose_uses_teeth = false;
  Curves curves;  // what curves.json holds (complete solves)
  Json report;    // what solve_report.json holds (complete solves)
  SolveSummary summary;            // baseline "sinew"
  FacsSolveSummary facs_summary;   // baseline "facs"
  int facs_shapes = 0;
};

// Throws InputError naming the file or option when an input is missing or malformed.
ShotSolveOutcome SolveShot(const ShotSolveOptions& options);

// The digests of the window checkpoints a complete solve in `out_dir` blended, as its
// solve_report.json records them ({"window", "fnv1a64"} per window), and whether the files in
// out_dir/windows are still exactly those (and no others).
Json CheckpointDigests(const std::string& windows_dir, int num_windows);
bool CurvesBlendedFromCheckpoints(const std::string& out_dir);

}  // namespace sinew
