#include "synth/obj_export.h"

#include <cstdio>
#include <string>

#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "core/rigid.h"
#include "model/actor.h"
#include "model/actor_import.h"
#include "model/dataset.h"
#include "synth/synth_actor.h"

namespace sinew::synth {

void ObjExportOptions::Check() const {
  if (synth_dir.empty()) SINEW_THROW_INPUT() << "--actor: the synthetic actor directory is required";
  if (out_dir.empty()) SINEW_THROW_INPUT() << "--out: an output directory is required";
  MillimetresPerUnit(units);
  if (threads < 0) SINEW_THROW_INPUT() << "--threads: expected >= 0, got " << threads;
}

void WritePlainObj(const std::string& path, const Eigen::MatrixX3d& V, const FaceMatrix& F, double mm_per_unit) {
  std::string s;
  s.reserve(size_t(V.rows()) * 40 + size_t(F.rows()) * 24);
  char line[128];
  for (int v = 0; v < V.rows(); ++v) {
    std::snprintf(line, sizeof(line), "v %.6f %.6f %.6f\n", V(v, 0) / mm_per_unit, V(v, 1) / mm_per_unit,
                  V(v, 2) / mm_per_unit);
    s += line;
  }
  for (int f = 0; f < F.rows(); ++f) {
    std::snprintf(line, sizeof(line), "f %d %d %d\n", F(f, 0) + 1, F(f, 1) + 1, F(f, 2) + 1);
    s += line;
  }
  WriteFileAtomic(path, s);
}

namespace {

Json MatrixRows(const Eigen::MatrixXd& M) {
  Json rows = Json::array();
  for (int i = 0; i < M.rows(); ++i) {
    Json r = Json::array();
    for (int k = 0; k < M.cols(); ++k) r.push_back(M(i, k));
    rows.push_back(r);
  }
  return rows;
}

}  // namespace

ObjExportSummary RunObjExport(const ObjExportOptions& o) {
  o.Check();
  const double unit = MillimetresPerUnit(o.units);
  const std::string actor_dir = ResolveActorDir(o.synth_dir);
  const std::string dataset_dir = JoinPath(DirName(actor_dir), "dataset");
  const Actor actor = ReadActor(actor_dir);
  const DatasetIndex index = ReadDatasetIndex(dataset_dir);
  const FaceMatrix& F = actor.neutral.faces;
  const Eigen::Vector3d pivot = actor.joint_rest_positions[int(Joint::kJaw)];

  StagedDirectory out(o.out_dir);
  MakeDirectories(JoinPath(out.path(), "parts"));
  WritePlainObj(JoinPath(out.path(), "neutral.obj"), actor.neutral.vertices, F, unit);
  for (const RigidPart& p : actor.parts) {
    WritePlainObj(JoinPath(out.path(), "parts/" + p.name + ".obj"), p.mesh.vertices, p.mesh.faces, unit);
  }
  Json lm = MakeJsonDocument("sinew.landmarks", 1);
  lm["units"] = o.units;
  Json list = Json::array();
  for (int k = 0; k < int(actor.landmarks.size()); ++k) {
    const Eigen::Vector3d p = actor.neutral.vertices.row(actor.landmarks[k]).transpose() / unit;
    list.push_back({{"index", k}, {"position", {p.x(), p.y(), p.z()}}});
  }
  lm["landmarks"] = list;
  WriteJson(JoinPath(out.path(), "landmarks.json"), lm);

  Json poses = MakeJsonDocument("sinew.pose_import", 1);
  poses["units"] = o.units;
  Json clips = Json::array();
  ObjExportSummary summary;
  Progress progress("synth export-obj", index.TotalFrames(), "frames");
  for (const ClipInfo& clip : index.clips) {
    const std::string dir = ClipDir(dataset_dir, clip.name);
    const ClipMeshes meshes = ReadClipMeshes(JoinPath(dir, "meshes.npy"), actor.num_vertices(), clip.num_frames);
    const PoseTrack track = ReadPoses(JoinPath(dir, "poses.json"));
    const std::string clip_out = JoinPath(out.path(), "clips", clip.name);
    MakeDirectories(clip_out);
    ParallelFor(0, meshes.num_frames, o.threads, [&](int f) {
      char name[64];
      std::snprintf(name, sizeof(name), "frame_%04d.obj", f + 1);
      WritePlainObj(JoinPath(clip_out, name), meshes.Frame(f), F, unit);
      progress.Advance();
    });
    Json frames = Json::array();
    for (const FramePose& p : track.frames) {
      // head_from_jaw without the pivot: x' = R x + T, T = pivot + t − R pivot.
      const Eigen::Matrix3d R = AxisAngleToRotation<double>(Eigen::Vector3d(p.jaw_transform.head<3>()));
      const Eigen::Vector3d T = (pivot + p.jaw_transform.tail<3>() - R * pivot) / unit;
      Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
      M.topLeftCorner<3, 3>() = R;
      M.topRightCorner<3, 1>() = T;
      Json e;
      e["jaw_matrix"] = MatrixRows(M);
      for (int side = 0; side < 2; ++side) {
        const Eigen::Vector2d& yp = side == 0 ? p.eye_left : p.eye_right;
        const Eigen::Vector3d aa = RotationToAxisAngle(YawPitchToRotation(yp.x(), yp.y()));
        e[side == 0 ? "eye_left_rotation" : "eye_right_rotation"] = {aa.x(), aa.y(), aa.z()};
      }
      frames.push_back(e);
    }
    clips.push_back({{"name", clip.name}, {"kind", clip.kind}, {"fps", track.fps},
                     {"first_frame", track.first_frame}, {"frames", frames}});
    summary.frames += meshes.num_frames;
    ++summary.clips;
  }
  progress.Finish();
  poses["clips"] = clips;
  WriteJson(JoinPath(out.path(), "poses.json"), poses);
  out.Commit();
  summary.vertices = actor.num_vertices();
  return summary;
}

}  // namespace sinew::synth
