#include "model/dataset.h"

#include <cmath>
#include <cstring>
#include <fstream>
#include <set>

#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "model/actor.h"

namespace sinew {

std::vector<Rigid3d> FramePoseTransforms(const std::vector<Eigen::Vector3d>& joints, const FramePose& p) {
  SINEW_CHECK_EQ(int(joints.size()), kNumJoints);
  std::vector<Rigid3d> t(kNumJoints);
  const Eigen::Vector3d pivot = joints[int(Joint::kJaw)];
  const Eigen::Matrix3d R = AxisAngleToRotation<double>(Eigen::Vector3d(p.jaw_transform.head<3>()));
  t[int(Joint::kJaw)] = Rigid3d(R, pivot + p.jaw_transform.tail<3>() - R * pivot);
  for (int side = 0; side < 2; ++side) {
    const int j = side == 0 ? int(Joint::kEyeLeft) : int(Joint::kEyeRight);
    const Eigen::Vector2d& e = side == 0 ? p.eye_left : p.eye_right;
    const Eigen::Matrix3d Re = YawPitchToRotation(e.x(), e.y());
    t[j] = Rigid3d(Re, joints[j] - Re * joints[j]);
  }
  return t;
}

PoseTrack ReadPoses(const std::string& path) {
  const Json j = ReadJsonFormat(path, "sinew.poses", 1);
  const JsonReader r(j, path);
  PoseTrack p;
  p.fps = r.Double("fps");
  if (!(p.fps > 0)) r.Fail(path + ".fps", "a positive frame rate");
  p.first_frame = r.Int("first_frame", 0);
  const JsonReader frames = r.At("frames");
  for (size_t i = 0; i < frames.Size(); ++i) {
    const JsonReader f = frames.At(i);
    FramePose pose;
    pose.has_jaw_controls = f.Has("jaw_controls");
    if (pose.has_jaw_controls) {
      pose.jaw_controls = f.Vector3("jaw_controls");
    }
    const std::vector<double> t = f.Doubles("jaw_transform", 6);
    for (int k = 0; k < 6; ++k) pose.jaw_transform[k] = t[k];
    const std::vector<double> l = f.Doubles("eye_left", 2), rr = f.Doubles("eye_right", 2);
    pose.eye_left = Eigen::Vector2d(l[0], l[1]);
    pose.eye_right = Eigen::Vector2d(rr[0], rr[1]);
    p.frames.push_back(pose);
  }
  return p;
}

void WritePoses(const std::string& path, const PoseTrack& poses) {
  Json j = MakeJsonDocument("sinew.poses", 1);
  j["fps"] = poses.fps;
  j["first_frame"] = poses.first_frame;
  Json frames = Json::array();
  for (const FramePose& f : poses.frames) {
    Json e;
    if (f.has_jaw_controls) e["jaw_controls"] = ToJson(f.jaw_controls);
    e["jaw_transform"] = std::vector<double>(f.jaw_transform.data(), f.jaw_transform.data() + 6);
    e["eye_left"] = {f.eye_left.x(), f.eye_left.y()};
    e["eye_right"] = {f.eye_right.x(), f.eye_right.y()};
    frames.push_back(e);
  }
  j["frames"] = frames;
  WriteJson(path, j, -1);
}

int DatasetIndex::TotalFrames() const {
  int n = 0;
  for (const ClipInfo& c : clips) n += c.num_frames;
  return n;
}

DatasetIndex ReadDatasetIndex(const std::string& dir) {
  const std::string path = JoinPath(dir, "dataset.json");
  const Json j = ReadJsonFormat(path, "sinew.dataset", 1);
  const JsonReader r(j, path);
  DatasetIndex index;
  index.num_vertices = r.Int("vertex_count");
  const JsonReader clips = r.At("clips");
  std::set<std::string> names;
  for (size_t i = 0; i < clips.Size(); ++i) {
    const JsonReader c = clips.At(i);
    ClipInfo info;
    info.name = c.String("name");
    if (info.name.empty() || info.name.find('/') != std::string::npos || !names.insert(info.name).second) {
      c.Fail(c.where() + ".name", "a unique clip name without '/'");
    }
    info.fps = c.Double("fps");
    info.num_frames = c.Int("frames");
    if (info.num_frames <= 0) c.Fail(c.where() + ".frames", "a positive frame count");
    info.kind = c.String("kind", "");
    index.clips.push_back(info);
  }
  return index;
}

void WriteDatasetIndex(const std::string& dir, const DatasetIndex& index) {
  Json j = MakeJsonDocument("sinew.dataset", 1);
  j["vertex_count"] = index.num_vertices;
  Json clips = Json::array();
  for (const ClipInfo& c : index.clips) {
    clips.push_back({{"name", c.name}, {"fps", c.fps}, {"frames", c.num_frames}, {"kind", c.kind}});
  }
  j["clips"] = clips;
  WriteJson(JoinPath(dir, "dataset.json"), j);
}

std::string ClipDir(const std::string& dataset_dir, const std::string& clip) {
  return JoinPath(dataset_dir, "clips", clip);
}

Eigen::MatrixX3d ClipMeshes::Frame(int f) const {
  SINEW_CHECK(f >= 0 && f < num_frames);
  Eigen::MatrixX3d V(num_vertices, 3);
  const float* p = data.data() + size_t(f) * num_vertices * 3;
  for (int v = 0; v < num_vertices; ++v) {
    V(v, 0) = p[3 * v];
    V(v, 1) = p[3 * v + 1];
    V(v, 2) = p[3 * v + 2];
  }
  return V;
}

void ClipMeshes::SetFrame(int f, const Eigen::MatrixX3d& V) {
  SINEW_CHECK(f >= 0 && f < num_frames && V.rows() == num_vertices);
  float* p = data.data() + size_t(f) * num_vertices * 3;
  for (int v = 0; v < num_vertices; ++v) {
    for (int k = 0; k < 3; ++k) p[3 * v + k] = float(V(v, k));
  }
}

NpyArray ClipMeshes::ToNpy() const {
  return MakeNpy({num_frames, num_vertices, 3}, data);
}

ClipMeshes ReadClipMeshes(const std::string& path, int expected_vertices, int expected_frames) {
  const NpyArray a = ReadNpy(path);
  CheckShape(a, {expected_frames, expected_vertices, 3}, path);
  if (a.dtype != NpyDtype::kFloat32 && a.dtype != NpyDtype::kFloat64) {
    SINEW_THROW_INPUT() << path << ": expected float32 or float64 meshes, got " << ToString(a.dtype);
  }
  CheckFinite(a, path);
  ClipMeshes m;
  m.num_frames = int(a.shape[0]);
  m.num_vertices = int(a.shape[1]);
  m.data.resize(a.size());
  if (a.dtype == NpyDtype::kFloat32) {
    std::memcpy(m.data.data(), a.bytes.data(), a.bytes.size());
  } else {
    for (int64_t i = 0; i < a.size(); ++i) m.data[i] = float(a.At(i));
  }
  return m;
}

void ReadClipMeshes(const std::string& path, int expected_vertices, int expected_frames, ClipMeshes* out) {
  const NpyFileHeader h = ReadNpyHeader(path);
  NpyArray shape_only;
  shape_only.dtype = h.dtype;
  shape_only.shape = h.shape;
  CheckShape(shape_only, {expected_frames, expected_vertices, 3}, path);
  if (h.dtype != NpyDtype::kFloat32) {
    *out = ReadClipMeshes(path, expected_vertices, expected_frames);
    return;
  }
  out->num_frames = int(h.shape[0]);
  out->num_vertices = int(h.shape[1]);
  out->data.resize(h.data_bytes / sizeof(float));
  std::ifstream in(path, std::ios::binary);
  in.seekg(std::streamoff(h.data_offset));
  in.read(reinterpret_cast<char*>(out->data.data()), std::streamsize(h.data_bytes));
  if (!in) SINEW_THROW_INPUT() << path << ": cannot read " << h.data_bytes << " bytes of mesh data";
  const float* d = out->data.data();
  const size_t n = out->data.size();
  bool finite = true;
  for (size_t i = 0; i < n; ++i) finite &= std::isfinite(d[i]);
  if (!finite) {
    for (size_t i = 0; i < n; ++i) {
      if (!std::isfinite(d[i])) {
        const size_t per_frame = size_t(out->num_vertices) * 3;
        SINEW_THROW_INPUT() << path << ": non-finite value (NaN or Inf) at index [" << i / per_frame << ","
                            << (i % per_frame) / 3 << "," << i % 3 << "]";
      }
    }
  }
}

void WriteClipMeshes(const std::string& path, const ClipMeshes& meshes) {
  WriteNpy(path, meshes.ToNpy());
}

}  // namespace sinew
