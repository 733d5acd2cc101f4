#include "model/head_delivery.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <numeric>

#include "capture/stabilization.h"
#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "core/rigid.h"

namespace sinew {

// ---------------------------------------------------------------------------------------------
// OBJ with groups.

namespace {

std::vector<std::string> Words(const std::string& s) {
  std::vector<std::string> out;
  size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
    size_t j = i;
    while (j < s.size() && !std::isspace(static_cast<unsigned char>(s[j]))) ++j;
    if (j > i) out.push_back(s.substr(i, j - i));
    i = j;
  }
  return out;
}

bool StartsWithWord(const std::string& s, const char* word) {
  const size_t n = std::strlen(word);
  return s.size() > n && s.compare(0, n, word) == 0 && (s[n] == ' ' || s[n] == '\t');
}

}  // namespace

ObjFile ReadObjFile(const std::string& path, double scale) {
  const std::string text = ReadFileToString(path);
  ObjFile obj;
  obj.path = path;
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3i> faces;
  std::map<std::string, int> label_ids;
  std::vector<int> groups, current;  // labels of `g`; current = g + o + usemtl
  int object = -1, material = -1;
  auto label = [&](const std::string& name) {
    auto it = label_ids.find(name);
    if (it != label_ids.end()) return it->second;
    obj.labels.push_back(name);
    return label_ids[name] = int(obj.labels.size()) - 1;
  };
  auto update_current = [&] {
    current = groups;
    if (object >= 0) current.push_back(object);
    if (material >= 0) current.push_back(material);
    std::sort(current.begin(), current.end());
    current.erase(std::unique(current.begin(), current.end()), current.end());
  };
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
    if (StartsWithWord(s, "v")) {
      const char* q = s.c_str() + 2;
      double xyz[3];
      for (int k = 0; k < 3; ++k) {
        char* next = nullptr;
        xyz[k] = std::strtod(q, &next);
        if (next == q) SINEW_THROW_INPUT() << path << ":" << line << ": expected 'v x y z', got '" << s << "'";
        q = next;
      }
      // Checked after the unit scale: 1e308 cm is no finite number of millimetres.
      const Eigen::Vector3d v = Eigen::Vector3d(xyz[0], xyz[1], xyz[2]) * scale;
      if (!v.allFinite()) {
        SINEW_THROW_INPUT() << path << ":" << line << ": vertex " << vertices.size()
                            << " is not finite (NaN or Inf" << (scale != 1.0 ? " once in mm" : "")
                            << "): '" << s << "'";
      }
      vertices.push_back(v);
      obj.vertex_lines.push_back(line);
    } else if (StartsWithWord(s, "f")) {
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
        const long n = long(vertices.size());
        const long v = id > 0 ? id - 1 : n + id;
        if (id == 0 || v < 0 || v >= n) {
          SINEW_THROW_INPUT() << path << ":" << line << ": face refers to vertex " << id << ", but only " << n
                              << " vertices precede it";
        }
        poly.push_back(int(v));
      }
      if (poly.size() < 3) SINEW_THROW_INPUT() << path << ":" << line << ": a face needs at least 3 vertices";
      for (size_t k = 1; k + 1 < poly.size(); ++k) {
        const Eigen::Vector3i t(poly[0], poly[k], poly[k + 1]);
        if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) {
          SINEW_THROW_INPUT() << path << ":" << line << ": face " << faces.size() << " repeats a vertex (" << t[0]
                              << ", " << t[1] << ", " << t[2] << ")";
        }
        faces.push_back(t);
        obj.face_lines.push_back(line);
        obj.face_labels.push_back(current);
      }
    } else if (StartsWithWord(s, "g")) {
      groups.clear();
      const std::vector<std::string> w = Words(s);
      for (size_t k = 1; k < w.size(); ++k) groups.push_back(label(w[k]));
      update_current();
    } else if (StartsWithWord(s, "o")) {
      const std::vector<std::string> w = Words(s);
      object = w.size() > 1 ? label(w[1]) : -1;
      update_current();
    } else if (StartsWithWord(s, "usemtl")) {
      const std::vector<std::string> w = Words(s);
      material = w.size() > 1 ? label(w[1]) : -1;
      update_current();
    }
  }
  if (vertices.empty()) SINEW_THROW_INPUT() << path << ": no vertices ('v' records)";
  if (faces.empty()) SINEW_THROW_INPUT() << path << ": no faces ('f' records)";
  obj.mesh.vertices.resize(vertices.size(), 3);
  for (size_t v = 0; v < vertices.size(); ++v) obj.mesh.vertices.row(v) = vertices[v].transpose();
  obj.mesh.faces.resize(faces.size(), 3);
  for (size_t f = 0; f < faces.size(); ++f) obj.mesh.faces.row(f) = faces[f].transpose();
  return obj;
}

TriMesh SubMesh(const TriMesh& mesh, const std::vector<int>& vertices) {
  std::vector<int> index(mesh.vertices.rows(), -1);
  TriMesh out;
  out.vertices.resize(vertices.size(), 3);
  for (size_t i = 0; i < vertices.size(); ++i) {
    index[vertices[i]] = int(i);
    out.vertices.row(i) = mesh.vertices.row(vertices[i]);
  }
  std::vector<Eigen::Vector3i> faces;
  for (int f = 0; f < mesh.faces.rows(); ++f) {
    const Eigen::Vector3i t(index[mesh.faces(f, 0)], index[mesh.faces(f, 1)], index[mesh.faces(f, 2)]);
    if (t.minCoeff() >= 0) faces.push_back(t);
  }
  out.faces.resize(faces.size(), 3);
  for (size_t f = 0; f < faces.size(); ++f) out.faces.row(f) = faces[f].transpose();
  return out;
}

int ConnectedComponents(const TriMesh& mesh, std::vector<int>* component) {
  const int n = int(mesh.vertices.rows());
  std::vector<int> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int v) {
    while (parent[v] != v) v = parent[v] = parent[parent[v]];
    return v;
  };
  for (int f = 0; f < mesh.faces.rows(); ++f)
    for (int k = 1; k < 3; ++k) {
      const int a = find(mesh.faces(f, 0)), b = find(mesh.faces(f, k));
      if (a != b) parent[b] = a;
    }
  std::map<int, int> size;
  for (int v = 0; v < n; ++v) ++size[find(v)];
  std::vector<std::pair<int, int>> order;  // (-size, root)
  for (const auto& [root, count] : size) order.emplace_back(-count, root);
  std::sort(order.begin(), order.end());
  std::map<int, int> rank;
  for (size_t i = 0; i < order.size(); ++i) rank[order[i].second] = int(i);
  component->assign(n, 0);
  for (int v = 0; v < n; ++v) (*component)[v] = rank[find(v)];
  return int(order.size());
}

int DeliveredHead::SkinVertex(int source_id) const {
  auto it = std::lower_bound(skin_source_ids.begin(), skin_source_ids.end(), source_id);
  return it != skin_source_ids.end() && *it == source_id ? int(it - skin_source_ids.begin()) : -1;
}

// ---------------------------------------------------------------------------------------------
// The folder form.

namespace {

bool ContainsNoCase(const std::string& s, const std::string& word) {
  std::string a = s;
  std::transform(a.begin(), a.end(), a.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return a.find(word) != std::string::npos;
}

std::vector<int> AllVertices(int n) {
  std::vector<int> v(n);
  std::iota(v.begin(), v.end(), 0);
  return v;
}

// An eye file: iris and cornea from groups named so, else the largest shell is the sclera and
// any other shells the iris.
DeliveredEye SplitEye(const ObjFile& obj) {
  const int n = int(obj.mesh.vertices.rows());
  std::vector<int> role(n, 0);  // 0 sclera, 1 iris, 2 cornea
  bool named = false;
  for (int f = 0; f < obj.mesh.faces.rows(); ++f)
    for (int l : obj.face_labels[f]) {
      const int r = ContainsNoCase(obj.labels[l], "iris") ? 1 : ContainsNoCase(obj.labels[l], "cornea") ? 2 : 0;
      if (r == 0) continue;
      named = true;
      for (int k = 0; k < 3; ++k) role[obj.mesh.faces(f, k)] = r;
    }
  if (!named) {
    std::vector<int> component;
    if (ConnectedComponents(obj.mesh, &component) > 1) {
      for (int v = 0; v < n; ++v) role[v] = component[v] == 0 ? 0 : 1;
    }
  }
  DeliveredEye eye;
  TriMesh* out[3] = {&eye.sclera, &eye.iris, &eye.cornea};
  for (int r = 0; r < 3; ++r) {
    std::vector<int> ids;
    for (int v = 0; v < n; ++v)
      if (role[v] == r) ids.push_back(v);
    if (!ids.empty()) *out[r] = SubMesh(obj.mesh, ids);
  }
  return eye;
}

}  // namespace

DeliveredHead ReadHeadFolder(const std::string& neutral_path, const std::string& parts_dir, double scale) {
  if (!IsDirectory(parts_dir)) SINEW_THROW_INPUT() << parts_dir << ": --parts is not a directory";
  DeliveredHead h;
  h.source = neutral_path;
  h.skin = ReadObjFile(neutral_path, scale).mesh;
  h.source_vertex_count = int(h.skin.vertices.rows());
  h.skin_source_ids = AllVertices(h.source_vertex_count);
  for (const char* name : {"teeth_upper", "teeth_lower", "eye_left", "eye_right", "gums"}) {
    const std::string path = JoinPath(parts_dir, std::string(name) + ".obj");
    if (!FileExists(path)) {
      if (std::string(name) == "gums") continue;
      SINEW_THROW_INPUT() << path << ": missing (the parts directory needs teeth_upper.obj, teeth_lower.obj, "
                          << "eye_left.obj, eye_right.obj; gums.obj is optional)";
    }
    const ObjFile obj = ReadObjFile(path, scale);
    const std::string n = name;
    if (n == "teeth_upper") h.teeth_upper = obj.mesh;
    if (n == "teeth_lower") {
      h.teeth_lower = obj.mesh;
      h.teeth_lower_source_ids = AllVertices(int(obj.mesh.vertices.rows()));
    }
    if (n == "gums") h.gums = obj.mesh;
    if (n == "eye_left") h.eye_left = SplitEye(obj);
    if (n == "eye_right") h.eye_right = SplitEye(obj);
  }
  return h;
}

// ---------------------------------------------------------------------------------------------
// The one-OBJ forms.

namespace {

// The vertices a part specification names: ranges and/or groups.
std::vector<int> SpecVertices(const JsonReader& spec, const ObjFile& obj) {
  const int n = int(obj.mesh.vertices.rows());
  std::vector<char> in(n, 0);
  auto ranges = [&](const JsonReader& r) {
    for (size_t i = 0; i < r.Size(); ++i) {
      const JsonReader e = r.At(i);
      const std::vector<double> ab = e.AsDoubles(2);
      const long a = long(ab[0]), b = long(ab[1]);
      if (double(a) != ab[0] || double(b) != ab[1] || a < 0 || b < a || b >= n) {
        e.Fail(e.where(), "an inclusive vertex range [first, last] with 0 <= first <= last < " + std::to_string(n) +
                              " (the OBJ's vertex count)");
      }
      for (long v = a; v <= b; ++v) in[v] = 1;
    }
  };
  auto groups = [&](const JsonReader& g) {
    for (size_t i = 0; i < g.Size(); ++i) {
      const std::string name = g.At(i).json().is_string() ? g.At(i).json().get<std::string>() : "";
      auto it = std::find(obj.labels.begin(), obj.labels.end(), name);
      if (name.empty() || it == obj.labels.end()) {
        std::string known;
        for (const std::string& l : obj.labels) known += (known.empty() ? "" : ", ") + l;
        g.At(i).Fail(g.At(i).where(), "the name of a g/o/usemtl group of " + obj.path + " (" +
                                          (known.empty() ? std::string("it has none") : known) + ")");
      }
      const int label = int(it - obj.labels.begin());
      for (int f = 0; f < obj.mesh.faces.rows(); ++f) {
        const std::vector<int>& fl = obj.face_labels[f];
        if (std::find(fl.begin(), fl.end(), label) == fl.end()) continue;
        for (int k = 0; k < 3; ++k) in[obj.mesh.faces(f, k)] = 1;
      }
    }
  };
  if (spec.json().is_array()) {
    ranges(spec);
  } else if (spec.json().is_object() && (spec.Has("ranges") || spec.Has("groups"))) {
    if (spec.Has("ranges")) ranges(spec.At("ranges"));
    if (spec.Has("groups")) groups(spec.At("groups"));
  } else {
    spec.Fail(spec.where(), "a list of vertex ranges [[first, last], ...] or {\"ranges\": [...], \"groups\": [...]}");
  }
  std::vector<int> ids;
  for (int v = 0; v < n; ++v)
    if (in[v]) ids.push_back(v);
  if (ids.empty()) spec.Fail(spec.where(), "at least one vertex");
  return ids;
}

}  // namespace

DeliveredHead ReadHeadObj(const std::string& obj_path, const std::string& parts_path, double scale) {
  const ObjFile obj = ReadObjFile(obj_path, scale);
  const int n = int(obj.mesh.vertices.rows());
  const Json j = ReadJsonFormat(parts_path, "sinew.head_parts", 1);
  const JsonReader parts = JsonReader(j, parts_path).At("parts");
  static const char* kKnown[] = {"skin", "teeth_upper", "teeth_lower", "eye_left", "eye_right", "gums", "ignore"};
  for (auto it = parts.json().begin(); it != parts.json().end(); ++it) {
    if (std::find_if(std::begin(kKnown), std::end(kKnown), [&](const char* k) { return it.key() == k; }) ==
        std::end(kKnown)) {
      SINEW_THROW_INPUT() << parts.where() << "." << it.key() << ": unknown part (expected skin, teeth_upper, "
                          << "teeth_lower, eye_left, eye_right, gums or ignore)";
    }
  }
  // Each vertex's owner: a part name, "<eye>.sclera|iris|cornea", or "ignore".
  std::vector<std::string> owner(n);
  std::map<std::string, std::vector<int>> members;
  auto assign = [&](const std::string& who, const JsonReader& spec) {
    for (int v : SpecVertices(spec, obj)) {
      if (!owner[v].empty()) {
        SINEW_THROW_INPUT() << parts_path << ": vertex " << v << " (" << obj_path << ":" << obj.vertex_lines[v]
                            << ") is in both '" << owner[v] << "' and '" << who << "'; each vertex belongs to one part";
      }
      owner[v] = who;
      members[who].push_back(v);
    }
  };
  for (const char* name : {"skin", "teeth_upper", "teeth_lower", "eye_left", "eye_right"}) {
    if (!parts.Has(name)) {
      SINEW_THROW_INPUT() << parts.where() << "." << name << ": missing (a head needs skin, teeth_upper, teeth_lower, "
                          << "eye_left and eye_right; gums and ignore are optional)";
    }
  }
  for (const char* name : {"skin", "teeth_upper", "teeth_lower", "gums", "ignore"}) {
    if (parts.Has(name)) assign(name, parts.At(name));
  }
  for (const char* eye : {"eye_left", "eye_right"}) {
    const JsonReader e = parts.At(eye);
    if (e.json().is_object() && e.Has("sclera")) {
      for (const char* shell : {"sclera", "iris", "cornea"})
        if (e.Has(shell)) assign(std::string(eye) + "." + shell, e.At(shell));
    } else {
      assign(std::string(eye) + ".sclera", e);
    }
  }
  for (int v = 0; v < n; ++v) {
    if (owner[v].empty()) {
      SINEW_THROW_INPUT() << parts_path << ": vertex " << v << " (" << obj_path << ":" << obj.vertex_lines[v]
                          << ") belongs to no part; list it under a part or under \"ignore\" (nothing is dropped "
                          << "silently)";
    }
  }
  for (int f = 0; f < obj.mesh.faces.rows(); ++f) {
    const std::string& a = owner[obj.mesh.faces(f, 0)];
    for (int k = 1; k < 3; ++k) {
      const std::string& b = owner[obj.mesh.faces(f, k)];
      if (a != b && a != "ignore" && b != "ignore") {
        SINEW_THROW_INPUT() << obj_path << ":" << obj.face_lines[f] << ": a face joins parts '" << a << "' (vertex "
                            << obj.mesh.faces(f, 0) << ") and '" << b << "' (vertex " << obj.mesh.faces(f, k)
                            << "); " << parts_path << " must split the mesh along whole faces";
      }
    }
  }
  DeliveredHead h;
  h.source = obj_path;
  h.source_vertex_count = n;
  auto sub = [&](const std::string& who) {
    auto it = members.find(who);
    return it == members.end() ? TriMesh() : SubMesh(obj.mesh, it->second);
  };
  h.skin_source_ids = members["skin"];
  h.skin = sub("skin");
  h.teeth_upper = sub("teeth_upper");
  h.teeth_lower = sub("teeth_lower");
  h.teeth_lower_source_ids = members["teeth_lower"];
  h.gums = sub("gums");
  h.eye_left = {sub("eye_left.sclera"), sub("eye_left.iris"), sub("eye_left.cornea")};
  h.eye_right = {sub("eye_right.sclera"), sub("eye_right.iris"), sub("eye_right.cornea")};
  h.ignored_vertices = int(members["ignore"].size());
  auto needs_faces = [&](const TriMesh& m, const std::string& who) {
    if (m.vertices.rows() > 0 && m.faces.rows() == 0) {
      SINEW_THROW_INPUT() << parts_path << ": part '" << who << "' has vertices but no faces of its own";
    }
  };
  for (const char* who : {"skin", "teeth_upper", "teeth_lower", "gums"}) needs_faces(sub(who), who);
  needs_faces(h.eye_left.sclera, "eye_left.sclera");
  needs_faces(h.eye_right.sclera, "eye_right.sclera");
  return h;
}

// ---------------------------------------------------------------------------------------------
// Rays.

RayScene::RayScene(const std::vector<const TriMesh*>& meshes) {
  int nv = 0, nf = 0;
  for (const TriMesh* m : meshes) {
    nv += int(m->vertices.rows());
    nf += int(m->faces.rows());
  }
  SINEW_CHECK(nf > 0);
  V_.resize(nv, 3);
  F_.resize(nf, 3);
  int v0 = 0, f0 = 0;
  for (const TriMesh* m : meshes) {
    V_.middleRows(v0, m->vertices.rows()) = m->vertices;
    F_.middleRows(f0, m->faces.rows()) = m->faces.array() + v0;
    v0 += int(m->vertices.rows());
    f0 += int(m->faces.rows());
  }
  grid_ = TriangleGrid::Build(V_, F_);
  stamp_.assign(nf, -1);
}

bool RayScene::Hits(const Eigen::Vector3d& p, const Eigen::Vector3d& d, double min_t) const {
  ++ray_;
  // Amanatides–Woo traversal of the grid from where the ray enters it.
  double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
  const Eigen::Vector3d hi = grid_.origin + grid_.cell * grid_.dims.cast<double>();
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-15) {
      if (p[k] < grid_.origin[k] || p[k] > hi[k]) return false;
      continue;
    }
    double a = (grid_.origin[k] - p[k]) / d[k], b = (hi[k] - p[k]) / d[k];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a);
    t1 = std::min(t1, b);
  }
  if (t0 > t1) return false;
  const Eigen::Vector3d start = p + t0 * d;
  Eigen::Vector3i c, step;
  Eigen::Vector3d t_max, t_delta;
  for (int k = 0; k < 3; ++k) {
    c[k] = std::clamp(int(std::floor((start[k] - grid_.origin[k]) / grid_.cell)), 0, grid_.dims[k] - 1);
    step[k] = d[k] > 0 ? 1 : -1;
    if (std::abs(d[k]) < 1e-15) {
      t_max[k] = t_delta[k] = std::numeric_limits<double>::infinity();
    } else {
      const double boundary = grid_.origin[k] + (c[k] + (d[k] > 0 ? 1 : 0)) * grid_.cell;
      t_max[k] = (boundary - p[k]) / d[k];
      t_delta[k] = grid_.cell / std::abs(d[k]);
    }
  }
  while (true) {
    for (int f : grid_.At(c.x(), c.y(), c.z())) {
      if (stamp_[f] == ray_) continue;
      stamp_[f] = ray_;
      double t = 0, u = 0, v = 0;
      if (IntersectRayTriangle(p, d, V_.row(F_(f, 0)).transpose(), V_.row(F_(f, 1)).transpose(),
                               V_.row(F_(f, 2)).transpose(), &t, &u, &v) &&
          t > min_t)
        return true;
    }
    int k = 0;
    if (t_max[1] < t_max[k]) k = 1;
    if (t_max[2] < t_max[k]) k = 2;
    c[k] += step[k];
    if (c[k] < 0 || c[k] >= grid_.dims[k]) return false;
    t_max[k] += t_delta[k];
  }
}

std::vector<char> OuterSkinFaces(const TriMesh& skin, const std::vector<const TriMesh*>& occluders) {
  std::vector<const TriMesh*> meshes = {&skin};
  meshes.insert(meshes.end(), occluders.begin(), occluders.end());
  const RayScene scene(meshes);
  const Eigen::MatrixX3d normals = FaceNormals(skin.vertices, skin.faces);
  std::vector<char> outer(skin.faces.rows(), 0);
  const double tilt = std::sin(M_PI / 6.0), keep = std::cos(M_PI / 6.0);
  for (int f = 0; f < skin.faces.rows(); ++f) {
    const Eigen::Vector3d n = normals.row(f).transpose();
    if (!n.allFinite() || n.squaredNorm() < 0.5) continue;
    const Eigen::Vector3d c =
        (skin.vertices.row(skin.faces(f, 0)) + skin.vertices.row(skin.faces(f, 1)) + skin.vertices.row(skin.faces(f, 2)))
            .transpose() / 3.0;
    const Eigen::Vector3d e1 = n.unitOrthogonal(), e2 = n.cross(e1);
    const Eigen::Vector3d dirs[5] = {n, keep * n + tilt * e1, keep * n - tilt * e1, keep * n + tilt * e2,
                                     keep * n - tilt * e2};
    for (const Eigen::Vector3d& d : dirs) {
      if (!scene.Hits(c, d.normalized(), 1e-3)) {
        outer[f] = 1;
        break;
      }
    }
  }
  return outer;
}

// ---------------------------------------------------------------------------------------------
// Enclosure.

HeadEnclosure::HeadEnclosure(const TriMesh& skin) {
  // Boundary edges (in one face only), chained into loops and closed by a fan to the loop's centroid.
  std::map<std::pair<int, int>, int> directed;
  for (int f = 0; f < skin.faces.rows(); ++f)
    for (int k = 0; k < 3; ++k) directed[{skin.faces(f, k), skin.faces(f, (k + 1) % 3)}]++;
  std::map<int, int> next;  // boundary edge a -> b (a face has a -> b, none has b -> a)
  for (const auto& [e, count] : directed)
    if (!directed.count({e.second, e.first})) next[e.first] = e.second;
  std::vector<Eigen::Vector3d> V;
  for (int v = 0; v < skin.vertices.rows(); ++v) V.push_back(skin.vertices.row(v).transpose());
  std::vector<Eigen::Vector3i> F;
  for (int f = 0; f < skin.faces.rows(); ++f) F.push_back(skin.faces.row(f).transpose());
  std::map<int, char> used;
  for (const auto& [start, unused] : next) {
    if (used[start]) continue;
    std::vector<int> loop;
    int v = start;
    while (!used[v] && next.count(v)) {
      used[v] = 1;
      loop.push_back(v);
      v = next[v];
    }
    if (loop.size() < 3) continue;
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int x : loop) c += V[x];
    V.push_back(c / double(loop.size()));
    const int centre = int(V.size()) - 1;
    for (size_t i = 0; i < loop.size(); ++i) F.emplace_back(loop[(i + 1) % loop.size()], loop[i], centre);
    ++boundary_loops_;
  }
  TriMesh closed;  // RayScene keeps its own copy
  closed.vertices.resize(V.size(), 3);
  for (size_t i = 0; i < V.size(); ++i) closed.vertices.row(i) = V[i].transpose();
  closed.faces.resize(F.size(), 3);
  for (size_t f = 0; f < F.size(); ++f) closed.faces.row(f) = F[f].transpose();
  scene_ = std::make_unique<RayScene>(std::vector<const TriMesh*>{&closed});
}

double HeadEnclosure::Coverage(const Eigen::Vector3d& p) const {
  constexpr int kDirections = 192;
  int hits = 0;
  for (int i = 0; i < kDirections; ++i) {  // a Fibonacci sphere
    const double z = 1.0 - (2.0 * i + 1.0) / kDirections, r = std::sqrt(std::max(0.0, 1.0 - z * z));
    const double phi = i * M_PI * (3.0 - std::sqrt(5.0));
    hits += scene_->Hits(p, Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), z));
  }
  return double(hits) / kDirections;
}

// ---------------------------------------------------------------------------------------------
// Hinge.

Hinge FitHinge(const Eigen::MatrixX3d& from, const Eigen::MatrixX3d& to, const Eigen::Vector3d& near) {
  SINEW_CHECK(from.rows() == to.rows() && from.rows() >= 3);
  const Rigid3d T = WeightedKabsch(from, to, Eigen::VectorXd::Ones(from.rows()));
  Hinge h;
  h.rms_mm = std::sqrt(((T.rotation * from.transpose()).colwise() + T.translation - to.transpose())
                           .colwise()
                           .squaredNorm()
                           .mean());
  const Eigen::Vector3d aa = RotationToAxisAngle(T.rotation);
  h.angle = aa.norm();
  if (h.angle < 1e-6) {
    h.point = near;
    h.slide_mm = T.translation.norm();
    return h;
  }
  h.axis = aa / h.angle;
  h.slide_mm = T.translation.dot(h.axis);
  // Points on the axis solve (I − R) p = t − (t·w) w; the pseudo-inverse gives the one ⟂ w.
  const Eigen::Vector3d rhs = T.translation - h.slide_mm * h.axis;
  const Eigen::Matrix3d A = Eigen::Matrix3d::Identity() - T.rotation;
  const Eigen::Vector3d p0 = A.completeOrthogonalDecomposition().solve(rhs);
  h.point = p0 + h.axis * h.axis.dot(near - p0);
  return h;
}

}  // namespace sinew
