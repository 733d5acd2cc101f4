#include "model/actor_import.h"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <map>
#include <numeric>

#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "core/logging.h"

namespace sinew {

double MillimetresPerUnit(const std::string& units, const std::string& field) {
  if (units == "mm") return 1.0;
  if (units == "cm") return 10.0;
  if (units == "m") return 1000.0;
  SINEW_THROW_INPUT() << field << ": expected mm, cm or m, got '" << units << "'";
}

// ---------------------------------------------------------------------------------------------
// OBJ.

namespace {

struct ObjData {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3i> faces;
  std::vector<int> face_lines;
};

ObjData ParseObj(const std::string& path, double scale, bool faces) {
  const std::string text = ReadFileToString(path);
  ObjData obj;
  const char* p = text.c_str();
  const char* end = p + text.size();
  int line = 0;
  std::vector<int> poly;
  while (p < end) {
    ++line;
    const char* eol = static_cast<const char*>(std::memchr(p, '\n', size_t(end - p)));
    if (!eol) eol = end;
    std::string s(p, eol);
    p = eol + 1;
    if (!s.empty() && s.back() == '\r') s.pop_back();
    if (s.size() < 2) continue;
    if (s[0] == 'v' && (s[1] == ' ' || s[1] == '\t')) {
      const char* q = s.c_str() + 2;
      double xyz[3];
      for (int k = 0; k < 3; ++k) {
        char* next = nullptr;
        xyz[k] = std::strtod(q, &next);
        if (next == q) SINEW_THROW_INPUT() << path << ":" << line << ": expected 'v x y z', got '" << s << "'";
        q = next;
      }
      const Eigen::Vector3d v(xyz[0], xyz[1], xyz[2]);
      if (!v.allFinite()) {
        SINEW_THROW_INPUT() << path << ":" << line << ": vertex " << obj.vertices.size()
                            << " is not finite (NaN or Inf): '" << s << "'";
      }
      obj.vertices.push_back(v * scale);
    } else if (faces && s[0] == 'f' && (s[1] == ' ' || s[1] == '\t')) {
      poly.clear();
      const char* q = s.c_str() + 2;
      while (*q) {
        while (*q == ' ' || *q == '\t') ++q;
        if (!*q) break;
        char* next = nullptr;
        const long id = std::strtol(q, &next, 10);
        if (next == q) SINEW_THROW_INPUT() << path << ":" << line << ": bad face record '" << s << "'";
        q = next;
        while (*q && *q != ' ' && *q != '\t') ++q;  // skip /vt/vn
        const long n = long(obj.vertices.size());
        const long v = id > 0 ? id - 1 : n + id;
        if (id == 0 || v < 0 || v >= n) {
          SINEW_THROW_INPUT() << path << ":" << line << ": face refers to vertex " << id << ", but only " << n
                              << " vertices precede it";
        }
        poly.push_back(int(v));
      }
      if (poly.size() < 3) SINEW_THROW_INPUT() << path << ":" << line << ": a face needs at least 3 vertices";
      for (size_t k = 1; k + 1 < poly.size(); ++k) {
        obj.faces.emplace_back(poly[0], poly[k], poly[k + 1]);
        obj.face_lines.push_back(line);
      }
    }
  }
  if (obj.vertices.empty()) SINEW_THROW_INPUT() << path << ": no vertices ('v' records)";
  if (faces && obj.faces.empty()) SINEW_THROW_INPUT() << path << ": no faces ('f' records)";
  for (size_t f = 0; f < obj.faces.size(); ++f) {
    const Eigen::Vector3i& t = obj.faces[f];
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) {
      SINEW_THROW_INPUT() << path << ":" << obj.face_lines[f] << ": face " << f << " repeats a vertex ("
                          << t[0] << ", " << t[1] << ", " << t[2] << ")";
    }
  }
  return obj;
}

}  // namespace

TriMesh ReadObjStrict(const std::string& path, double scale) {
  const ObjData obj = ParseObj(path, scale, true);
  TriMesh m;
  m.vertices.resize(obj.vertices.size(), 3);
  for (size_t v = 0; v < obj.vertices.size(); ++v) m.vertices.row(v) = obj.vertices[v].transpose();
  m.faces.resize(obj.faces.size(), 3);
  for (size_t f = 0; f < obj.faces.size(); ++f) m.faces.row(f) = obj.faces[f].transpose();
  return m;
}

Eigen::MatrixX3d ReadObjVertices(const std::string& path, double scale) {
  const ObjData obj = ParseObj(path, scale, false);
  Eigen::MatrixX3d V(obj.vertices.size(), 3);
  for (size_t v = 0; v < obj.vertices.size(); ++v) V.row(v) = obj.vertices[v].transpose();
  return V;
}

// ---------------------------------------------------------------------------------------------
// Skin checks.

void ValidateSkin(const TriMesh& skin, const std::string& name) {
  ValidateMesh(skin, name);
  const int n = int(skin.vertices.rows()), nf = int(skin.faces.rows());
  // Edges: each undirected edge in at most 2 faces, and then in opposite directions.
  std::map<std::pair<int, int>, std::vector<int>> edges;  // (min, max) -> faces (sign: direction)
  for (int f = 0; f < nf; ++f) {
    for (int k = 0; k < 3; ++k) {
      const int a = skin.faces(f, k), b = skin.faces(f, (k + 1) % 3);
      edges[{std::min(a, b), std::max(a, b)}].push_back(a < b ? f + 1 : -(f + 1));
    }
  }
  for (const auto& [e, fs] : edges) {
    if (fs.size() > 2) {
      SINEW_THROW_INPUT() << name << ": non-manifold edge (" << e.first << ", " << e.second << ") is shared by "
                          << fs.size() << " faces (faces " << std::abs(fs[0]) - 1 << ", " << std::abs(fs[1]) - 1
                          << ", " << std::abs(fs[2]) - 1 << "); the skin must be a manifold surface";
    }
    if (fs.size() == 2 && (fs[0] > 0) == (fs[1] > 0)) {
      SINEW_THROW_INPUT() << name << ": faces " << std::abs(fs[0]) - 1 << " and " << std::abs(fs[1]) - 1
                          << " have opposite orientations across edge (" << e.first << ", " << e.second
                          << "); orient every face the same way";
    }
  }
  // Unused vertices and connected components (union-find over faces).
  std::vector<int> parent(n), used(n, 0);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int v) {
    while (parent[v] != v) v = parent[v] = parent[parent[v]];
    return v;
  };
  for (int f = 0; f < nf; ++f) {
    for (int k = 0; k < 3; ++k) {
      used[skin.faces(f, k)] = 1;
      const int a = find(skin.faces(f, 0)), b = find(skin.faces(f, k));
      if (a != b) parent[b] = a;
    }
  }
  for (int v = 0; v < n; ++v) {
    if (!used[v]) {
      SINEW_THROW_INPUT() << name << ": vertex " << v << " belongs to no face (the skin has stray vertices)";
    }
  }
  // Non-manifold vertices: the faces around each vertex must form one fan.
  {
    std::vector<std::vector<int>> vf(n);
    for (int f = 0; f < nf; ++f)
      for (int k = 0; k < 3; ++k) vf[skin.faces(f, k)].push_back(f);
    for (int v = 0; v < n; ++v) {
      const std::vector<int>& fs = vf[v];
      std::vector<int> p(fs.size());
      std::iota(p.begin(), p.end(), 0);
      std::function<int(int)> root = [&](int i) { return p[i] == i ? i : p[i] = root(p[i]); };
      std::map<int, int> other;  // neighbour vertex -> first fan index touching it
      for (size_t i = 0; i < fs.size(); ++i) {
        for (int k = 0; k < 3; ++k) {
          const int w = skin.faces(fs[i], k);
          if (w == v) continue;
          auto it = other.find(w);
          if (it == other.end()) {
            other[w] = int(i);
          } else {
            p[root(int(i))] = root(it->second);
          }
        }
      }
      int fans = 0;
      for (size_t i = 0; i < fs.size(); ++i) fans += root(int(i)) == int(i);
      if (fans > 1) {
        SINEW_THROW_INPUT() << name << ": non-manifold vertex " << v << " (" << fans
                            << " separate fans of faces meet there); the skin must be a manifold surface";
      }
    }
  }
  std::map<int, int> sizes;
  for (int v = 0; v < n; ++v) ++sizes[find(v)];
  if (sizes.size() > 1) {
    int largest = 0, root = -1;
    for (const auto& [r, c] : sizes) {
      if (c > largest) {
        largest = c;
        root = r;
      }
    }
    int stray = 0;
    for (int v = 0; v < n; ++v) {
      if (find(v) != root) {
        stray = v;
        break;
      }
    }
    SINEW_THROW_INPUT() << name << ": the skin is disconnected: " << sizes.size() << " pieces (the largest has "
                        << largest << " of " << n << " vertices; vertex " << stray
                        << " is in another); give the skin as one piece and teeth/eyes as parts";
  }
  // Size (units) and orientation.
  const Eigen::Vector3d lo = skin.vertices.colwise().minCoeff(), hi = skin.vertices.colwise().maxCoeff();
  const double width = hi.x() - lo.x();
  if (!(width >= 60.0 && width <= 400.0)) {
    SINEW_THROW_INPUT() << name << ": the face is " << width << " mm wide (X extent); a human face is 60..400 mm "
                        << "wide: are the units right (--units mm|cm|m)?";
  }
  const Eigen::MatrixX3d fn = FaceNormals(skin.vertices, skin.faces);
  Eigen::Vector3d mean_normal = Eigen::Vector3d::Zero();
  for (int f = 0; f < nf; ++f) {
    const Eigen::Vector3d a = skin.vertices.row(skin.faces(f, 0)), b = skin.vertices.row(skin.faces(f, 1)),
                          c = skin.vertices.row(skin.faces(f, 2));
    mean_normal += (b - a).cross(c - a);
  }
  if (!(mean_normal.z() > 0)) {
    SINEW_THROW_INPUT() << name << ": the skin's faces point away from +Z (inside out, or the face does not "
                        << "look down +Z in head space: +Y up, +X towards the actor's left)";
  }
}

SphereFit FitSphere(const Eigen::MatrixX3d& P) {
  const int n = int(P.rows());
  SINEW_CHECK(n >= 4);
  // |p|² = 2 c·p + (r² − |c|²): linear in (c, d).
  Eigen::MatrixXd A(n, 4);
  Eigen::VectorXd b(n);
  for (int i = 0; i < n; ++i) {
    A.row(i) << 2 * P(i, 0), 2 * P(i, 1), 2 * P(i, 2), 1.0;
    b[i] = P.row(i).squaredNorm();
  }
  const Eigen::Vector4d x = A.colPivHouseholderQr().solve(b);
  SphereFit s;
  s.center = x.head<3>();
  s.radius_mm = std::sqrt(std::max(0.0, x[3] + s.center.squaredNorm()));
  double e = 0;
  for (int i = 0; i < n; ++i) e += std::pow((P.row(i).transpose() - s.center).norm() - s.radius_mm, 2);
  s.rms_mm = std::sqrt(e / n);
  return s;
}

// ---------------------------------------------------------------------------------------------
// Landmarks.

std::vector<int> ReadLandmarks(const std::string& path, const TriMesh& skin, double scale, double tolerance_mm) {
  const Json j = ReadJsonFormat(path, "sinew.landmarks", 1);
  const JsonReader r(j, path);
  if (r.Has("units")) scale = MillimetresPerUnit(r.String("units"), path + ".units");
  const JsonReader list = r.At("landmarks");
  std::vector<int> ids(68, -1), entry(68, -1);
  const ClosestPointQuery query(skin.vertices, skin.faces);
  const int n = int(skin.vertices.rows());
  for (size_t i = 0; i < list.Size(); ++i) {
    const JsonReader e = list.At(i);
    const int index = e.Int("index");
    if (index < 0 || index >= 68) e.Fail(e.where() + ".index", "a landmark index 0..67 (Multi-PIE order)");
    if (entry[index] >= 0) {
      SINEW_THROW_INPUT() << e.where() << ": landmark " << index << " appears twice (also landmarks["
                          << entry[index] << "])";
    }
    entry[index] = int(i);
    int vertex = -1;
    if (e.Has("vertex")) {
      vertex = e.Int("vertex");
      if (vertex < 0 || vertex >= n) {
        e.Fail(e.where() + ".vertex", "a vertex id of the neutral in [0, " + std::to_string(n) + ")");
      }
    } else if (e.Has("position")) {
      const Eigen::Vector3d p = e.Vector3("position") * scale;
      SurfacePoint sp;
      double d = 0;
      SINEW_CHECK(query.Closest(p, &sp, &d));
      if (d > tolerance_mm) {
        SINEW_THROW_INPUT() << e.where() << ": landmark " << index << " lies " << d
                            << " mm off the neutral skin (tolerance " << tolerance_mm
                            << " mm); landmarks must be on the neutral mesh";
      }
      int best = 0;
      for (int k = 1; k < 3; ++k) {
        if (sp.barycentric[k] > sp.barycentric[best]) best = k;
      }
      vertex = skin.faces(sp.triangle, best);
      // Exact vertex hits keep their vertex (the two lips may share positions within a hair).
      for (int k = 0; k < 3; ++k) {
        if ((skin.vertices.row(skin.faces(sp.triangle, k)).transpose() - p).norm() <
            (skin.vertices.row(vertex).transpose() - p).norm()) {
          vertex = skin.faces(sp.triangle, k);
        }
      }
    } else {
      e.Fail(e.where(), "a \"position\" [x, y, z] or a \"vertex\" id");
    }
    ids[index] = vertex;
  }
  for (int k = 0; k < 68; ++k) {
    if (ids[k] < 0) {
      SINEW_THROW_INPUT() << path << ": landmark " << k << " is missing (68 are needed, indices 0..67 in "
                          << "Multi-PIE order)";
    }
  }
  for (int a = 0; a < 68; ++a)
    for (int b = a + 1; b < 68; ++b)
      if (ids[a] == ids[b]) {
        SINEW_THROW_INPUT() << path << ": landmarks " << a << " and " << b << " fall on the same vertex " << ids[a]
                            << " (duplicate landmarks)";
      }
  return ids;
}

// ---------------------------------------------------------------------------------------------
// Import.

void ActorImportOptions::Check() const {
  if (neutral_path.empty()) SINEW_THROW_INPUT() << "--neutral: the neutral skin OBJ is required";
  if (parts_dir.empty()) SINEW_THROW_INPUT() << "--parts: the parts directory is required";
  if (landmarks_path.empty()) SINEW_THROW_INPUT() << "--landmarks: the landmarks file is required";
  if (out_dir.empty()) SINEW_THROW_INPUT() << "--out: an output directory is required";
  MillimetresPerUnit(units);
  if (!(landmark_tolerance_mm > 0)) {
    SINEW_THROW_INPUT() << "--landmark-tolerance-mm: expected > 0, got " << landmark_tolerance_mm;
  }
  transfer.Check();
}

namespace {

// Signed distance of p along the skin's normal at its closest skin point (< 0: behind).
double SignedSkinDistance(const ClosestPointQuery& query, const TriMesh& skin, const Eigen::MatrixX3d& normals,
                          const Eigen::Vector3d& p) {
  SurfacePoint sp;
  double d;
  SINEW_CHECK(query.Closest(p, &sp, &d));
  const Eigen::Vector3d q = EvaluateSurfacePoint(sp, skin.vertices, skin.faces, normals);
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  for (int k = 0; k < 3; ++k) n += sp.barycentric[k] * normals.row(skin.faces(sp.triangle, k)).transpose();
  return (p - q).dot(n.normalized());
}

}  // namespace

Actor ImportActor(const ActorImportOptions& o, ActorImportSummary* summary) {
  o.Check();
  const auto start = std::chrono::steady_clock::now();
  const double scale = MillimetresPerUnit(o.units);
  // 1. Validation, before any heavy work.
  TriMesh skin = ReadObjStrict(o.neutral_path, scale);
  ValidateSkin(skin, o.neutral_path);
  const std::vector<int> landmarks = ReadLandmarks(o.landmarks_path, skin, scale, o.landmark_tolerance_mm);
  const Eigen::MatrixX3d skin_normals = VertexNormals(skin.vertices, skin.faces);
  const ClosestPointQuery skin_query(skin.vertices, skin.faces);
  const Eigen::Vector3d lo = skin.vertices.colwise().minCoeff(), hi = skin.vertices.colwise().maxCoeff();

  if (!IsDirectory(o.parts_dir)) SINEW_THROW_INPUT() << o.parts_dir << ": --parts is not a directory";
  const char* kPartNames[4] = {"teeth_upper", "teeth_lower", "eye_left", "eye_right"};
  std::vector<RigidPart> parts;
  std::vector<SphereFit> eyes;
  for (const char* part_name : kPartNames) {
    const std::string path = JoinPath(o.parts_dir, std::string(part_name) + ".obj");
    if (!FileExists(path)) {
      SINEW_THROW_INPUT() << path << ": missing (the parts directory needs teeth_upper.obj, teeth_lower.obj, "
                          << "eye_left.obj, eye_right.obj)";
    }
    RigidPart part;
    part.name = part_name;
    part.file = "parts/" + part.name + ".obj";
    part.mesh = ReadObjStrict(path, scale);
    ValidateMesh(part.mesh, path);
    const Eigen::Vector3d centroid = part.mesh.vertices.colwise().mean().transpose();
    if (part.name.rfind("eye_", 0) == 0) {
      part.is_eye = true;
      part.joint = part.name == "eye_left" ? Joint::kEyeLeft : Joint::kEyeRight;
      if (part.mesh.vertices.rows() < 8) SINEW_THROW_INPUT() << path << ": an eyeball needs at least 8 vertices";
      const SphereFit s = FitSphere(part.mesh.vertices);
      if (!(s.radius_mm >= 6.0 && s.radius_mm <= 20.0) || s.rms_mm > 0.05 * s.radius_mm) {
        SINEW_THROW_INPUT() << path << ": not an eyeball: best sphere radius " << s.radius_mm << " mm, RMS "
                            << s.rms_mm << " mm (expected a sphere of radius 6..20 mm)";
      }
      const bool inside_box = (s.center.array() > lo.array()).all() && (s.center.array() < hi.array()).all();
      const double depth = SignedSkinDistance(skin_query, skin, skin_normals, s.center);
      if (!inside_box || !(depth < 0) || -depth > 3.0 * s.radius_mm) {
        SINEW_THROW_INPUT() << path << ": the eyeball (centre " << s.center.transpose() << " mm) lies outside the head: "
                            << "its centre must sit behind the skin, within " << 3.0 * s.radius_mm
                            << " mm of it (signed distance " << depth << " mm)";
      }
      if ((part.name == "eye_left") != (s.center.x() > 0)) {
        SINEW_THROW_INPUT() << path << ": centre at x = " << s.center.x() << " mm, but the actor's left eye is at "
                            << "+X and the right eye at -X (head space)";
      }
      part.eye.eyeball_radius_mm = s.radius_mm;
      eyes.push_back(s);
    } else {
      part.joint = part.name == "teeth_upper" ? Joint::kHead : Joint::kJaw;
      const double depth = SignedSkinDistance(skin_query, skin, skin_normals, centroid);
      const bool inside_box = (centroid.array() > lo.array()).all() && (centroid.array() < hi.array()).all();
      if (!inside_box || !(depth < 0)) {
        SINEW_THROW_INPUT() << path << ": the teeth (centroid " << centroid.transpose()
                            << " mm) lie outside the head: they must sit behind the skin";
      }
    }
    parts.push_back(std::move(part));
  }

  // 2. Template transfer.
  const Actor tmpl = ReadActor(o.template_dir);
  SINEW_LOG(Info) << "actor import: transferring " << tmpl.muscles.size() << " curves and " << tmpl.markers.size()
                  << " markers from the template";
  const TemplateTransferResult t = TransferTemplate(tmpl, skin, landmarks, o.transfer);

  Actor a;
  a.name = o.name;
  a.neutral = skin;
  a.landmarks = landmarks;
  a.muscles = t.muscles;
  a.markers = t.markers;
  a.face_mask = t.face_mask;
  if (a.face_mask.empty()) SINEW_THROW_INPUT() << o.landmarks_path << ": the template's face mask found no vertex";
  // Canonical jaw controls (what `sinew dataset import` derives when poses lack them):
  // opening angle (rad), lateral angle (rad), protrusion (mm).
  a.jaw_controls = {{"open", -0.1, 0.6}, {"lateral", -0.25, 0.25}, {"protrusion", -4.0, 8.0}};
  a.eye_yaw = tmpl.eye_yaw;
  a.eye_pitch = tmpl.eye_pitch;
  // Joints: head at the origin; eyes at the eyeball centres; jaw pivot = the template's pivot
  // through the landmark warp, on the lower teeth's midline.
  a.joint_rest_positions[int(Joint::kHead)] = Eigen::Vector3d::Zero();
  Eigen::Vector3d pivot = t.warped_joints[int(Joint::kJaw)];
  for (const RigidPart& p : parts) {
    if (p.name == "teeth_lower") {
      pivot.x() = 0.5 * (p.mesh.vertices.col(0).minCoeff() + p.mesh.vertices.col(0).maxCoeff());
    }
  }
  a.joint_rest_positions[int(Joint::kJaw)] = pivot;
  a.joint_rest_positions[int(Joint::kEyeLeft)] = eyes[0].center;
  a.joint_rest_positions[int(Joint::kEyeRight)] = eyes[1].center;
  for (RigidPart& p : parts) {
    if (!p.is_eye) continue;
    // Iris, pupil and cornea geometry from the template's eye, scaled by the eyeball radius.
    const RigidPart* te = tmpl.FindPart(p.name);
    if (te && te->is_eye) {
      const double k = p.eye.eyeball_radius_mm / te->eye.eyeball_radius_mm;
      const double r = p.eye.eyeball_radius_mm;
      p.eye = te->eye;
      p.eye.eyeball_radius_mm = r;
      p.eye.iris_radius_mm *= k;
      p.eye.pupil_radius_mm *= k;
      p.eye.iris_depth_mm *= k;
      p.eye.cornea_radius_mm *= k;
      p.eye.cornea_offset_mm *= k;
    }
  }
  a.parts = parts;

  if (summary) {
    ActorImportSummary& s = *summary;
    s.vertices = a.num_vertices();
    s.faces = int(skin.faces.rows());
    s.muscles = a.muscles.size();
    s.markers = a.markers.size();
    s.face_mask = int(a.face_mask.size());
    s.mask_added_for_curves = t.mask_added_for_curves;
    s.face_width_mm = hi.x() - lo.x();
    s.scale = t.scale;
    s.replaced_curves = t.replaced_curves;
    s.side_constrained = t.side_constrained;
    s.marker_order_violations_before = t.marker_order_violations_before;
    s.marker_order_violations = t.marker_order_violations;
    s.markers_moved_for_order = t.markers_moved_for_order;
    s.max_marker_move_mm = t.max_marker_move_mm;
    s.mean_projection_mm = t.mean_projection_mm;
    s.max_projection_mm = t.max_projection_mm;
    const Eigen::VectorXd l0 = CurveLengths(tmpl.muscles, tmpl.neutral.vertices, tmpl.neutral.faces);
    const Eigen::VectorXd l1 = CurveLengths(a.muscles, skin.vertices, skin.faces);
    const Eigen::VectorXd ratio = l1.array() / (l0.array() * t.scale);
    s.min_length_ratio = ratio.minCoeff();
    s.max_length_ratio = ratio.maxCoeff();
    for (int c = 0; c < ratio.size(); ++c) {
      if (std::abs(ratio[c] - 1.0) > 0.15) s.length_outliers.emplace_back(a.muscles.curves[c].name, ratio[c]);
    }
    std::sort(s.length_outliers.begin(), s.length_outliers.end(),
              [](const auto& x, const auto& y) { return std::abs(x.second - 1) > std::abs(y.second - 1); });
    for (const auto& [name, r] : s.length_outliers) {
      SINEW_LOG(Warning) << "actor import: curve " << name << " has " << r
                         << " x the template's rest length (scaled by face size); check its landmarks";
    }
    s.jaw_pivot = pivot;
    s.eye_left = eyes[0].center;
    s.eye_right = eyes[1].center;
    s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  return a;
}

ActorImportSummary RunActorImport(const ActorImportOptions& options) {
  ActorImportSummary s;
  const Actor actor = ImportActor(options, &s);
  StagedDirectory out(options.out_dir);
  WriteActor(out.path(), actor);
  Json report = MakeJsonDocument("sinew.actor_import", 1);
  report["units"] = options.units;
  report["vertices"] = s.vertices;
  report["faces"] = s.faces;
  report["muscles"] = s.muscles;
  report["markers"] = s.markers;
  report["face_mask_vertices"] = s.face_mask;
  report["face_mask_added_for_curves"] = s.mask_added_for_curves;
  report["face_width_mm"] = s.face_width_mm;
  report["scale_vs_template"] = s.scale;
  report["projection_mm"] = {{"mean", s.mean_projection_mm}, {"max", s.max_projection_mm}};
  Json outliers = Json::array();
  for (const auto& [name, r] : s.length_outliers) outliers.push_back({{"curve", name}, {"ratio", r}});
  report["rest_length_ratio"] = {{"min", s.min_length_ratio}, {"max", s.max_length_ratio}, {"outside_15_percent", outliers}};
  Json replaced = Json::array();
  for (const auto& r : s.replaced_curves) {
    replaced.push_back(
        {{"curve", r.name}, {"ratio_projected", r.ratio_before}, {"ratio_after", r.ratio_after}});
  }
  report["curves_replaced_by_arc_length"] = replaced;
  report["points_kept_on_their_side"] = s.side_constrained;
  report["marker_order"] = {{"violations_projected", s.marker_order_violations_before},
                            {"violations_after", s.marker_order_violations},
                            {"markers_moved", s.markers_moved_for_order},
                            {"max_move_mm", s.max_marker_move_mm}};
  WriteJson(JoinPath(out.path(), "import_report.json"), report);
  out.Commit();
  return s;
}

}  // namespace sinew
