#include "core/mesh.h"

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Core/System/omstream.hh>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <unistd.h>

#include "core/error.h"
#include "core/file.h"

namespace sinew {
namespace {

struct DoubleTraits : public OpenMesh::DefaultTraits {
  typedef OpenMesh::Vec3d Point;
  typedef OpenMesh::Vec3d Normal;
};
using OmMesh = OpenMesh::TriMesh_ArrayKernelT<DoubleTraits>;

// OpenMesh logs every read and write to stdout; libraries never print there.
void SilenceOpenMesh() {
  static const bool silenced = [] {
    omlog().disable();
    omout().disable();
    omerr().disable();
    return true;
  }();
  (void)silenced;
}

std::string Extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = char(std::tolower(c));
  return ext;
}

// Checks the 'v' and 'f' records of an OBJ before OpenMesh reads it: OpenMesh drops faces that
// name a missing vertex (the error is then "no faces"), and aborts on an assertion for a face
// corner without a vertex index ("f /1 2 3"). Throws InputError naming the line.
void CheckObjRecords(const std::string& path) {
  const std::string text = ReadFileToString(path);
  long vertices = 0;
  int line = 0;
  size_t begin = 0;
  while (begin < text.size()) {
    size_t end = text.find('\n', begin);
    if (end == std::string::npos) end = text.size();
    const std::string s = text.substr(begin, end - begin);
    begin = end + 1;
    ++line;
    if (s.size() < 2 || (s[1] != ' ' && s[1] != '\t')) continue;
    if (s[0] == 'v') {
      const char* q = s.c_str() + 2;
      for (int k = 0; k < 3; ++k) {
        char* next = nullptr;
        const double x = std::strtod(q, &next);
        if (next == q || !std::isfinite(x)) {
          SINEW_THROW_INPUT() << path << ":" << line << ": expected 'v x y z' with finite numbers, got '"
                              << s << "'";
        }
        q = next;
      }
      ++vertices;
    } else if (s[0] == 'f') {
      const char* q = s.c_str() + 2;
      int corners = 0;
      while (*q) {
        while (*q == ' ' || *q == '\t' || *q == '\r') ++q;
        if (!*q) break;
        char* next = nullptr;
        const long id = std::strtol(q, &next, 10);
        const long v = id > 0 ? id - 1 : vertices + id;
        if (next == q || id == 0 || v < 0 || v >= vertices) {
          SINEW_THROW_INPUT() << path << ":" << line << ": face corner " << corners + 1
                              << " needs a vertex index 1.." << vertices << " (or -1..-" << vertices
                              << "), got '" << s << "'";
        }
        q = next;
        while (*q && *q != ' ' && *q != '\t' && *q != '\r') ++q;  // /vt/vn
        ++corners;
      }
      if (corners < 3) SINEW_THROW_INPUT() << path << ":" << line << ": a face needs at least 3 vertices";
    }
  }
}

}  // namespace

TriMesh ReadMesh(const std::string& path) {
  SilenceOpenMesh();
  const std::string ext = Extension(path);
  if (ext != ".obj" && ext != ".ply" && ext != ".off") {
    SINEW_THROW_INPUT() << path << ": unsupported mesh format '" << ext << "' (expected .obj or .ply)";
  }
  if (!FileExists(path)) SINEW_THROW_INPUT() << path << ": file not found";
  if (ext == ".obj") CheckObjRecords(path);
  OmMesh om;
  OpenMesh::IO::Options opt;
  if (!OpenMesh::IO::read_mesh(om, path, opt)) {
    SINEW_THROW_INPUT() << path << ": cannot read mesh";
  }
  TriMesh mesh;
  mesh.vertices.resize(om.n_vertices(), 3);
  for (const auto vh : om.vertices()) {
    const auto& p = om.point(vh);
    mesh.vertices.row(vh.idx()) << p[0], p[1], p[2];
  }
  mesh.faces.resize(om.n_faces(), 3);
  for (const auto fh : om.faces()) {
    int k = 0;
    for (const auto vh : om.fv_range(fh)) {
      if (k < 3) mesh.faces(fh.idx(), k) = vh.idx();
      ++k;
    }
  }
  if (mesh.vertices.rows() == 0 || mesh.faces.rows() == 0) {
    SINEW_THROW_INPUT() << path << ": mesh has no " << (mesh.vertices.rows() ? "faces" : "vertices");
  }
  ValidateMesh(mesh, path);
  return mesh;
}

void WriteMesh(const std::string& path, const TriMesh& mesh) {
  SilenceOpenMesh();
  const std::string ext = Extension(path);
  if (ext != ".obj" && ext != ".ply" && ext != ".off") {
    SINEW_THROW_INPUT() << path << ": unsupported mesh format '" << ext << "' (expected .obj or .ply)";
  }
  OmMesh om;
  std::vector<OmMesh::VertexHandle> vh(mesh.vertices.rows());
  for (int i = 0; i < mesh.vertices.rows(); ++i) {
    vh[i] = om.add_vertex(OmMesh::Point(mesh.vertices(i, 0), mesh.vertices(i, 1), mesh.vertices(i, 2)));
  }
  for (int f = 0; f < mesh.faces.rows(); ++f) {
    om.add_face(vh[mesh.faces(f, 0)], vh[mesh.faces(f, 1)], vh[mesh.faces(f, 2)]);
  }
  if (om.n_faces() != size_t(mesh.faces.rows())) {
    SINEW_THROW_INPUT() << path << ": mesh is not manifold (" << mesh.faces.rows() - om.n_faces()
                        << " faces could not be added)";
  }
  // Write beside, then rename: OpenMesh picks the writer from the extension.
  const std::string tmp = DirName(path) + "/.tmp-" + std::to_string(::getpid()) + "-" +
                          std::filesystem::path(path).filename().string();
  if (!DirName(path).empty()) MakeDirectories(DirName(path));
  OpenMesh::IO::Options opt = OpenMesh::IO::Options::Default;
  if (!OpenMesh::IO::write_mesh(om, tmp, opt, 10)) {
    std::remove(tmp.c_str());
    SINEW_THROW_INPUT() << path << ": cannot write mesh";
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) SINEW_THROW_INPUT() << path << ": cannot move the written mesh into place";
}

Eigen::MatrixX3d FaceNormals(const Eigen::MatrixX3d& V, const FaceMatrix& F) {
  Eigen::MatrixX3d N(F.rows(), 3);
  for (int f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
    Eigen::Vector3d n = (b - a).cross(c - a);
    const double len = n.norm();
    N.row(f) = len > 0 ? Eigen::Vector3d(n / len) : Eigen::Vector3d::Zero();
  }
  return N;
}

Eigen::MatrixX3d VertexNormals(const Eigen::MatrixX3d& V, const FaceMatrix& F) {
  Eigen::MatrixX3d N = Eigen::MatrixX3d::Zero(V.rows(), 3);
  for (int f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
    const Eigen::Vector3d n = (b - a).cross(c - a);  // length = 2 * area: area weighting
    for (int k = 0; k < 3; ++k) N.row(F(f, k)) += n.transpose();
  }
  for (int v = 0; v < N.rows(); ++v) {
    const double len = N.row(v).norm();
    if (len > 0) N.row(v) /= len;
  }
  return N;
}

Eigen::VectorXd VertexAreas(const Eigen::MatrixX3d& V, const FaceMatrix& F) {
  Eigen::VectorXd A = Eigen::VectorXd::Zero(V.rows());
  for (int f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
    const double area = 0.5 * (b - a).cross(c - a).norm();
    for (int k = 0; k < 3; ++k) A[F(f, k)] += area / 3.0;
  }
  return A;
}

void ValidateMesh(const TriMesh& mesh, const std::string& name) {
  for (int v = 0; v < mesh.vertices.rows(); ++v) {
    if (!mesh.vertices.row(v).allFinite()) {
      SINEW_THROW_INPUT() << name << ": vertex " << v << " is not finite (NaN or Inf)";
    }
  }
  for (int f = 0; f < mesh.faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int id = mesh.faces(f, k);
      if (id < 0 || id >= mesh.vertices.rows()) {
        SINEW_THROW_INPUT() << name << ": face " << f << " refers to vertex " << id << " of "
                            << mesh.vertices.rows();
      }
    }
  }
}

Eigen::Vector3d EvaluateSurfacePoint(const SurfacePoint& p,
                                     const Eigen::MatrixX3d& V,
                                     const FaceMatrix& F,
                                     const Eigen::MatrixX3d& normals) {
  Eigen::Vector3d x = Eigen::Vector3d::Zero(), n = Eigen::Vector3d::Zero();
  for (int k = 0; k < 3; ++k) {
    const int id = F(p.triangle, k);
    x += p.barycentric[k] * V.row(id).transpose();
    n += p.barycentric[k] * normals.row(id).transpose();
  }
  const double len = n.norm();
  if (len > 0) n /= len;
  return x + p.depth_mm * n;
}

}  // namespace sinew
