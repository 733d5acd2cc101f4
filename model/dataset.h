#pragma once
// The actor's dynamic scans (DESIGN §4): clips of stabilised meshes with jaw and eye poses.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/npy.h"
#include "core/rigid.h"

namespace sinew {

// Pose of one frame. Eye angles are [yaw, pitch] radians (core/rigid.h YawPitchToRotation).
struct FramePose {
  bool has_jaw_controls = true;
  Eigen::Vector3d jaw_controls = Eigen::Vector3d::Zero();  // open, lateral, protrusion
  // head_from_jaw relative to rest: axis-angle(3) about the jaw joint's rest position, then
  // translation(3) mm. x' = R (x - pivot) + pivot + t.
  Eigen::Matrix<double, 6, 1> jaw_transform = Eigen::Matrix<double, 6, 1>::Zero();
  Eigen::Vector2d eye_left = Eigen::Vector2d::Zero();
  Eigen::Vector2d eye_right = Eigen::Vector2d::Zero();
};

// The joint transforms (joint_from_rest, one per Joint) of a frame's pose about the given joint
// rest positions: the jaw by its transform about its pivot, the eyes by yaw and pitch about their
// centres, the head at rest.
std::vector<Rigid3d> FramePoseTransforms(const std::vector<Eigen::Vector3d>& joint_rest_positions,
                                         const FramePose& pose);

struct PoseTrack {
  double fps = 60.0;
  int first_frame = 0;
  std::vector<FramePose> frames;
};

// poses.json: {"format": "sinew.poses", "version": 1, "fps", "first_frame", "frames": [{
// "jaw_controls": [3] (optional), "jaw_transform": [6], "eye_left": [2], "eye_right": [2]}]}.
PoseTrack ReadPoses(const std::string& path);
void WritePoses(const std::string& path, const PoseTrack& poses);

struct ClipInfo {
  std::string name;
  double fps = 60.0;
  int num_frames = 0;
  std::string kind;  // rom, facs, emotion, speech, ...
};

struct DatasetIndex {
  std::vector<ClipInfo> clips;
  int num_vertices = 0;
  int TotalFrames() const;
};

// A clip's meshes: F x N x 3 float32 in head space (mm).
struct ClipMeshes {
  int num_frames = 0, num_vertices = 0;
  std::vector<float> data;  // C order
  Eigen::MatrixX3d Frame(int f) const;
  void SetFrame(int f, const Eigen::MatrixX3d& V);
  NpyArray ToNpy() const;
};

// dataset.json: {"format": "sinew.dataset", "version": 1, "vertex_count", "clips": [{"name",
// "fps", "frames", "kind"}]}; clip data in clips/<name>/meshes.npy and poses.json.
DatasetIndex ReadDatasetIndex(const std::string& dir);
void WriteDatasetIndex(const std::string& dir, const DatasetIndex& index);
// Reads and validates (shape F x N x 3 with N = expected_vertices, finite values).
ClipMeshes ReadClipMeshes(const std::string& path, int expected_vertices, int expected_frames = -1);
// The same into *out, keeping its storage: float32 files stream straight into the buffer (no
// intermediate copies, no fresh pages), which is what reading a paper-scale dataset many times
// needs.
void ReadClipMeshes(const std::string& path, int expected_vertices, int expected_frames, ClipMeshes* out);
void WriteClipMeshes(const std::string& path, const ClipMeshes& meshes);
std::string ClipDir(const std::string& dataset_dir, const std::string& clip);

}  // namespace sinew
