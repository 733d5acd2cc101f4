#pragma once
// `sinew dataset import` (issue 7, docs/actor.md): per-frame OBJs (or per-clip NPY) of an
// imported actor plus one poses file → the dataset layout of DESIGN §4 (dataset.json,
// clips/<clip>/meshes.npy, clips/<clip>/poses.json). Every frame is checked against the actor
// (vertex count, face list, units, finiteness) before anything is written.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/rigid.h"
#include "model/actor.h"
#include "model/dataset.h"

namespace sinew {

// Files matching a shell pattern ('*', '?', '[..]' in any path component), sorted.
std::vector<std::string> GlobFiles(const std::string& pattern);

// Canonical jaw controls of a head_from_jaw rotation R and translation t relative to rest
// (x' = R (x − pivot) + pivot + t), with R = R_y(lateral) R_x(open):
// [opening angle (rad, chin down), lateral angle (rad, about +Y), protrusion (mm, t along +Z)].
Eigen::Vector3d CanonicalJawControls(const Eigen::Matrix3d& R, const Eigen::Vector3d& t);
// `poses` with their jaw controls replaced by the canonical ones (CanonicalJawControls) about
// `pivot`, from jaw transforms given about `from_pivot`: with x' = R x + T,
// T = p + t − R p = p' + t' − R p'. For a synthetic shot's truth poses (the generator's pivot and
// controls) against a puppet built by `actor import` and `dataset import`.
PoseTrack WithCanonicalJawControls(PoseTrack poses,
                                   const Eigen::Vector3d& from_pivot,
                                   const Eigen::Vector3d& pivot);
// Inverse of YawPitchToRotation (core/rigid.h): [yaw, pitch] of an eye rotation.
Eigen::Vector2d EyeRotationToYawPitch(const Eigen::Matrix3d& R);

struct DatasetImportOptions {
  std::string actor_dir;       // actor package (actor.json)
  std::string meshes_pattern;  // e.g. clips/*/frame_*.obj, or clips/*/meshes.npy
  std::string poses_path;      // poses.json (format sinew.pose_import, docs/actor.md)
  std::string out_dir;         // dataset directory, written atomically
  std::string units = "mm";    // of the meshes and pose translations
  int threads = 0;             // 0: all cores; results do not depend on it
  void Check() const;          // Throws InputError naming the bad option.
};

struct DatasetImportSummary {
  int clips = 0, frames = 0, vertices = 0;
  bool derived_jaw_controls = false;  // poses had no jaw_controls: canonical ones derived
  double seconds = 0.0;
};

DatasetImportSummary RunDatasetImport(const DatasetImportOptions& options);

}  // namespace sinew
