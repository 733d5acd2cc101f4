#pragma once
// `sinew synth export-obj`: a synthetic actor and its dataset as a studio would deliver them
// (docs/actor.md): plain per-frame OBJs, the neutral, rigid parts, 68 landmark positions and
// one poses file with the jaw as 4x4 head_from_jaw matrices and the eyes as rotations (no jaw
// controls), in the chosen units. `sinew actor import` and `sinew dataset import` read it back.

#include <string>

#include "core/mesh.h"

namespace sinew::synth {

struct ObjExportOptions {
  std::string synth_dir;     // a `synth actor --out` directory (actor/ and dataset/)
  std::string out_dir;       // receives neutral.obj, parts/, landmarks.json, clips/, poses.json
  std::string units = "mm";  // mm, cm or m
  int threads = 0;           // 0: all cores
  void Check() const;        // throws InputError naming the bad option
};

struct ObjExportSummary {
  int clips = 0, frames = 0, vertices = 0;
};

ObjExportSummary RunObjExport(const ObjExportOptions& options);

// Writes a plain OBJ (v and 1-based f records) of V scaled by 1 / mm_per_unit, atomically.
void WritePlainObj(const std::string& path, const Eigen::MatrixX3d& V, const FaceMatrix& F, double mm_per_unit = 1.0);

}  // namespace sinew::synth
