#include "model/dataset_import.h"

#include <glob.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>

#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "core/npy.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "model/actor_import.h"

namespace sinew {

std::vector<std::string> GlobFiles(const std::string& pattern) {
  glob_t g{};
  const int rc = ::glob(pattern.c_str(), 0, nullptr, &g);
  std::vector<std::string> files;
  if (rc == 0) {
    for (size_t i = 0; i < g.gl_pathc; ++i) {
      if (!IsDirectory(g.gl_pathv[i])) files.emplace_back(g.gl_pathv[i]);
    }
  }
  globfree(&g);
  std::sort(files.begin(), files.end());
  return files;
}

Eigen::Vector3d CanonicalJawControls(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  // R = R_y(a) R_x(b): row 1 = [0, cos b, −sin b]; column 0 = [cos a, 0, −sin a].
  const double open = std::atan2(-R(1, 2), R(1, 1));
  const double lateral = std::atan2(-R(2, 0), R(0, 0));
  return {open, lateral, t.z()};
}

PoseTrack WithCanonicalJawControls(PoseTrack poses,
                                   const Eigen::Vector3d& from_pivot,
                                   const Eigen::Vector3d& pivot) {
  for (FramePose& fp : poses.frames) {
    const Eigen::Matrix3d R =
        AxisAngleToRotation<double>(Eigen::Vector3d(fp.jaw_transform.head<3>()));
    const Eigen::Vector3d T = from_pivot + fp.jaw_transform.tail<3>() - R * from_pivot;
    fp.jaw_controls = CanonicalJawControls(R, T + R * pivot - pivot);
    fp.has_jaw_controls = true;
  }
  return poses;
}

Eigen::Vector2d EyeRotationToYawPitch(const Eigen::Matrix3d& R) {
  // R = R_y(yaw) R_x(−pitch): row 1 = [0, cos p, sin p]; column 2 = [sin y cos p, sin p, cos y cos p].
  return {std::atan2(R(0, 2), R(2, 2)), std::atan2(R(1, 2), R(1, 1))};
}

void DatasetImportOptions::Check() const {
  if (actor_dir.empty()) SINEW_THROW_INPUT() << "--actor: the actor package is required";
  if (meshes_pattern.empty()) SINEW_THROW_INPUT() << "--meshes: a mesh file pattern is required";
  if (poses_path.empty()) SINEW_THROW_INPUT() << "--poses: the poses file is required";
  if (out_dir.empty()) SINEW_THROW_INPUT() << "--out: an output directory is required";
  MillimetresPerUnit(units);
  if (threads < 0) SINEW_THROW_INPUT() << "--threads: expected >= 0, got " << threads;
}

namespace {

// Trailing number of a file name (frame_0012.obj -> 12), or -1.
long FrameNumber(const std::string& path) {
  const std::string stem = std::filesystem::path(path).stem().string();
  size_t end = stem.size();
  while (end > 0 && !std::isdigit(static_cast<unsigned char>(stem[end - 1]))) --end;
  size_t begin = end;
  while (begin > 0 && std::isdigit(static_cast<unsigned char>(stem[begin - 1]))) --begin;
  if (begin == end) return -1;
  return std::stol(stem.substr(begin, end - begin));
}

Eigen::Matrix3d ReadRotation(const JsonReader& r, const std::string& key) {
  const Json& j = r.json()[key];
  if (j.is_array() && j.size() == 3 && j[0].is_array()) {
    Eigen::Matrix3d R;
    const JsonReader m = r.At(key);
    for (int i = 0; i < 3; ++i) {
      const std::vector<double> row = m.At(i).AsDoubles(3);
      for (int k = 0; k < 3; ++k) R(i, k) = row[k];
    }
    if (!((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() < 1e-4 && R.determinant() > 0)) {
      r.Fail(r.where() + "." + key, "a rotation matrix (orthonormal, determinant +1)");
    }
    return R;
  }
  const std::vector<double> aa = r.Doubles(key, 3);
  return AxisAngleToRotation<double>(Eigen::Vector3d(aa[0], aa[1], aa[2]));
}

struct ClipPoses {
  std::string name, kind;
  double fps = 60.0;
  int first_frame = 0;
  std::vector<FramePose> frames;
};

std::vector<ClipPoses> ReadImportPoses(const std::string& path, const Eigen::Vector3d& pivot, double scale,
                                       bool* derived) {
  const Json j = ReadJsonFormat(path, "sinew.pose_import", 1);
  const JsonReader r(j, path);
  if (r.Has("units")) scale = MillimetresPerUnit(r.String("units"), path + ".units");
  const double default_fps = r.Double("fps", 60.0);
  const JsonReader clips = r.At("clips");
  std::vector<ClipPoses> out;
  std::set<std::string> names;
  int with_controls = 0, without_controls = 0;
  for (size_t c = 0; c < clips.Size(); ++c) {
    const JsonReader cr = clips.At(c);
    ClipPoses clip;
    clip.name = cr.String("name");
    if (clip.name.empty() || clip.name.find('/') != std::string::npos || !names.insert(clip.name).second) {
      cr.Fail(cr.where() + ".name", "a unique clip name without '/'");
    }
    clip.kind = cr.String("kind", "");
    clip.fps = cr.Double("fps", default_fps);
    if (!(clip.fps > 0)) cr.Fail(cr.where() + ".fps", "a positive frame rate");
    clip.first_frame = cr.Int("first_frame", 0);
    const JsonReader frames = cr.At("frames");
    for (size_t f = 0; f < frames.Size(); ++f) {
      const JsonReader fr = frames.At(f);
      FramePose p;
      p.has_jaw_controls = fr.Has("jaw_controls");
      if (p.has_jaw_controls) {
        p.jaw_controls = fr.Vector3("jaw_controls");
        ++with_controls;
      } else {
        ++without_controls;
      }
      Eigen::Matrix3d R;
      Eigen::Vector3d t;  // relative to rest about the pivot
      if (fr.Has("jaw_transform")) {
        const std::vector<double> v = fr.Doubles("jaw_transform", 6);
        R = AxisAngleToRotation<double>(Eigen::Vector3d(v[0], v[1], v[2]));
        t = Eigen::Vector3d(v[3], v[4], v[5]) * scale;
      } else if (fr.Has("jaw_matrix")) {
        // head_from_jaw relative to rest as a 4x4 (or 3x4) matrix: x' = R x + T.
        const JsonReader m = fr.At("jaw_matrix");
        if (m.Size() != 3 && m.Size() != 4) m.Fail(m.where(), "a 4x4 or 3x4 matrix (rows)");
        Eigen::Matrix<double, 3, 4> M;
        for (int i = 0; i < 3; ++i) {
          const std::vector<double> row = m.At(i).AsDoubles(4);
          for (int k = 0; k < 4; ++k) M(i, k) = row[k];
        }
        R = M.leftCols<3>();
        if (!((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() < 1e-4 && R.determinant() > 0)) {
          m.Fail(m.where(), "a rigid transform (orthonormal rotation block, determinant +1)");
        }
        const Eigen::Vector3d T = M.col(3) * scale;
        t = T + R * pivot - pivot;
      } else {
        fr.Fail(fr.where(), "\"jaw_transform\" [6] or \"jaw_matrix\" [[4]x4]");
      }
      const Eigen::Vector3d aa = RotationToAxisAngle(R);
      p.jaw_transform << aa, t;
      for (int side = 0; side < 2; ++side) {
        const std::string key = side == 0 ? "eye_left" : "eye_right";
        Eigen::Vector2d e;
        if (fr.Has(key)) {
          const std::vector<double> v = fr.Doubles(key, 2);
          e = Eigen::Vector2d(v[0], v[1]);
        } else if (fr.Has(key + "_rotation")) {
          e = EyeRotationToYawPitch(ReadRotation(fr, key + "_rotation"));
        } else {
          fr.Fail(fr.where(), "\"" + key + "\" [yaw, pitch] or \"" + key + "_rotation\" (axis-angle or 3x3)");
        }
        (side == 0 ? p.eye_left : p.eye_right) = e;
      }
      if (!p.jaw_transform.allFinite() || !p.jaw_controls.allFinite() || !p.eye_left.allFinite() ||
          !p.eye_right.allFinite()) {
        fr.Fail(fr.where(), "finite values");
      }
      clip.frames.push_back(p);
    }
    if (clip.frames.empty()) cr.Fail(cr.where() + ".frames", "at least one frame");
    out.push_back(std::move(clip));
  }
  if (out.empty()) r.Fail(path + ".clips", "at least one clip");
  if (with_controls > 0 && without_controls > 0) {
    SINEW_THROW_INPUT() << path << ": " << with_controls << " frames give jaw_controls and " << without_controls
                        << " do not; give them for every frame or for none (then they are derived)";
  }
  *derived = without_controls > 0;
  if (*derived) {
    for (ClipPoses& c : out)
      for (FramePose& p : c.frames) {
        const Eigen::Matrix3d R = AxisAngleToRotation<double>(Eigen::Vector3d(p.jaw_transform.head<3>()));
        p.jaw_controls = CanonicalJawControls(R, p.jaw_transform.tail<3>());
        p.has_jaw_controls = true;
      }
  }
  return out;
}

}  // namespace

DatasetImportSummary RunDatasetImport(const DatasetImportOptions& o) {
  o.Check();
  const auto start = std::chrono::steady_clock::now();
  const double scale = MillimetresPerUnit(o.units);
  const Actor actor = ReadActor(o.actor_dir);
  const int N = actor.num_vertices();
  const TriMesh& neutral = actor.neutral;
  DatasetImportSummary summary;
  const std::vector<ClipPoses> poses =
      ReadImportPoses(o.poses_path, actor.joint_rest_positions[int(Joint::kJaw)], scale, &summary.derived_jaw_controls);

  // Files per clip (the clip is the file's directory name).
  const std::vector<std::string> files = GlobFiles(o.meshes_pattern);
  if (files.empty()) SINEW_THROW_INPUT() << "--meshes: no file matches '" << o.meshes_pattern << "'";
  std::map<std::string, std::vector<std::string>> by_clip;
  for (const std::string& f : files) {
    const std::string ext = std::filesystem::path(f).extension().string();
    if (ext != ".obj" && ext != ".npy") SINEW_THROW_INPUT() << f << ": expected .obj or .npy meshes";
    by_clip[std::filesystem::path(f).parent_path().filename().string()].push_back(f);
  }
  for (auto& [clip, list] : by_clip) {
    const bool npy = list.front().size() > 4 && list.front().substr(list.front().size() - 4) == ".npy";
    if (npy && list.size() != 1) SINEW_THROW_INPUT() << list[1] << ": clip " << clip << " has several NPY files";
    std::map<long, std::string> seen;
    for (const std::string& f : list) {
      if (npy) break;
      const long n = FrameNumber(f);
      if (n < 0) SINEW_THROW_INPUT() << f << ": no frame number in the file name (e.g. frame_0001.obj)";
      if (seen.count(n)) SINEW_THROW_INPUT() << f << ": frame " << n << " also in " << seen[n];
      seen[n] = f;
    }
    if (!npy) {
      list.clear();
      for (const auto& [n, f] : seen) list.push_back(f);
    }
  }
  for (const ClipPoses& c : poses) {
    if (!by_clip.count(c.name)) {
      SINEW_THROW_INPUT() << o.poses_path << ": clip " << c.name << " has poses but no meshes match '"
                          << o.meshes_pattern << "' in a directory named " << c.name;
    }
  }
  std::map<std::string, const ClipPoses*> pose_of;
  for (const ClipPoses& c : poses) pose_of[c.name] = &c;
  for (const auto& [clip, list] : by_clip) {
    if (!pose_of.count(clip)) SINEW_THROW_INPUT() << list.front() << ": clip " << clip << " has no poses in " << o.poses_path;
  }

  const double neutral_width = neutral.vertices.col(0).maxCoeff() - neutral.vertices.col(0).minCoeff();
  auto check_frame = [&](const Eigen::MatrixX3d& V, const std::string& name) {
    if (V.rows() != N) {
      SINEW_THROW_INPUT() << name << ": " << V.rows() << " vertices, but the actor's neutral has " << N
                          << " (topology mismatch: every frame must be registered to the neutral)";
    }
    if (!V.allFinite()) {
      for (int v = 0; v < N; ++v)
        if (!V.row(v).allFinite()) SINEW_THROW_INPUT() << name << ": vertex " << v << " is not finite (NaN or Inf)";
    }
    const double width = V.col(0).maxCoeff() - V.col(0).minCoeff();
    if (!(width > 0.8 * neutral_width && width < 1.25 * neutral_width)) {
      SINEW_THROW_INPUT() << name << ": the face is " << width << " mm wide, the actor's neutral " << neutral_width
                          << " mm: are the units right (--units mm|cm|m) and the frame in head space?";
    }
  };

  StagedDirectory out(o.out_dir);
  DatasetIndex index;
  index.num_vertices = N;
  long total = 0;
  for (const auto& [clip, list] : by_clip) {
    const bool npy = list.front().substr(list.front().size() - 4) == ".npy";
    if (!npy) total += long(list.size());
  }
  Progress progress("dataset import", std::max(1L, total), "frames");
  for (const auto& [clip, list] : by_clip) {
    const ClipPoses& cp = *pose_of[clip];
    const bool npy = list.front().substr(list.front().size() - 4) == ".npy";
    ClipMeshes meshes;
    if (npy) {
      meshes = ReadClipMeshes(list.front(), N);
      if (scale != 1.0)
        for (float& x : meshes.data) x = float(x * scale);
      check_frame(meshes.Frame(0), list.front() + " frame 0");
    } else {
      meshes.num_frames = int(list.size());
      meshes.num_vertices = N;
      meshes.data.resize(size_t(meshes.num_frames) * N * 3);
      ParallelFor(0, meshes.num_frames, o.threads, [&](int f) {
        const TriMesh m = ReadObjStrict(list[f], scale);
        check_frame(m.vertices, list[f]);
        if (m.faces.rows() != neutral.faces.rows()) {
          SINEW_THROW_INPUT() << list[f] << ": " << m.faces.rows() << " triangles, but the actor's neutral has "
                              << neutral.faces.rows() << " (topology mismatch)";
        }
        for (int t = 0; t < m.faces.rows(); ++t) {
          if (m.faces.row(t) != neutral.faces.row(t)) {
            SINEW_THROW_INPUT() << list[f] << ": triangle " << t << " is (" << m.faces(t, 0) << ", " << m.faces(t, 1)
                                << ", " << m.faces(t, 2) << "), the actor's neutral has (" << neutral.faces(t, 0)
                                << ", " << neutral.faces(t, 1) << ", " << neutral.faces(t, 2)
                                << ") (topology mismatch)";
          }
        }
        meshes.SetFrame(f, m.vertices);
        progress.Advance();
      });
    }
    if (int(cp.frames.size()) != meshes.num_frames) {
      SINEW_THROW_INPUT() << o.poses_path << ": clip " << clip << " has " << cp.frames.size() << " poses but "
                          << meshes.num_frames << " meshes";
    }
    PoseTrack track;
    track.fps = cp.fps;
    track.first_frame = cp.first_frame;
    track.frames = cp.frames;
    const std::string dir = ClipDir(out.path(), clip);
    MakeDirectories(dir);
    WriteClipMeshes(JoinPath(dir, "meshes.npy"), meshes);
    WritePoses(JoinPath(dir, "poses.json"), track);
    index.clips.push_back({clip, cp.fps, meshes.num_frames, cp.kind});
    summary.frames += meshes.num_frames;
  }
  progress.Finish();
  // Keep the poses file's clip order (the first clip is usually the range of motion).
  std::vector<ClipInfo> ordered;
  for (const ClipPoses& c : poses)
    for (const ClipInfo& i : index.clips)
      if (i.name == c.name) ordered.push_back(i);
  index.clips = ordered;
  WriteDatasetIndex(out.path(), index);
  out.Commit();
  summary.clips = int(index.clips.size());
  summary.vertices = N;
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace sinew
