#pragma once
// Triangle meshes as plain Eigen matrices (libigl style), with OBJ/PLY I/O through OpenMesh.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>

namespace sinew {

using FaceMatrix = Eigen::Matrix<int, Eigen::Dynamic, 3>;

struct TriMesh {
  Eigen::MatrixX3d vertices;  // #V x 3, millimetres
  FaceMatrix faces;           // #F x 3 vertex ids, counter-clockwise seen from outside
};

// Reads OBJ or PLY (by extension). Polygons are fan-triangulated. Throws InputError naming the
// file on a read failure, an empty mesh, non-finite vertices or out-of-range face ids.
TriMesh ReadMesh(const std::string& path);
// Writes OBJ or PLY (by extension), atomically.
void WriteMesh(const std::string& path, const TriMesh& mesh);

// Area-weighted unit vertex normals. V #V x 3, F #F x 3 -> #V x 3.
Eigen::MatrixX3d VertexNormals(const Eigen::MatrixX3d& V, const FaceMatrix& F);
// Unit face normals, #F x 3.
Eigen::MatrixX3d FaceNormals(const Eigen::MatrixX3d& V, const FaceMatrix& F);
// Per-vertex barycentric area (one third of incident triangle areas).
Eigen::VectorXd VertexAreas(const Eigen::MatrixX3d& V, const FaceMatrix& F);
// Throws InputError naming `name` unless faces index valid vertices and vertices are finite.
void ValidateMesh(const TriMesh& mesh, const std::string& name);

// A point embedded on a triangle: p = sum_k b_k V[f_k] + depth * n, n the interpolated normal.
struct SurfacePoint {
  int triangle = 0;
  Eigen::Vector3d barycentric = Eigen::Vector3d(1, 0, 0);
  double depth_mm = 0.0;  // along the interpolated unit normal; negative is beneath the skin
};

// Evaluates an embedded point on a (deformed) mesh with precomputed vertex normals.
Eigen::Vector3d EvaluateSurfacePoint(const SurfacePoint& p,
                                     const Eigen::MatrixX3d& V,
                                     const FaceMatrix& F,
                                     const Eigen::MatrixX3d& normals);

}  // namespace sinew
