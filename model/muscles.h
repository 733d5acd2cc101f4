#pragma once
// Muscle-fibre curves embedded beneath the skin and their strains (paper §5.1, DESIGN §5.1).

#include <string>
#include <vector>

#include "core/mesh.h"

namespace sinew {

// The strain-vector partition of the autoencoder (paper §5.4).
enum class MuscleRegion { kUpper, kLower };
enum class MuscleSide { kLeft, kRight, kCenter };
const char* ToString(MuscleRegion region);
const char* ToString(MuscleSide side);
MuscleRegion MuscleRegionFromString(const std::string& name);  // throws InputError
MuscleSide MuscleSideFromString(const std::string& name);      // throws InputError

struct MuscleCurve {
  std::string name;
  MuscleRegion region = MuscleRegion::kLower;
  MuscleSide side = MuscleSide::kCenter;
  // Free-form kind: "fibre", "sheet", "sphincter", "volume".
  std::string kind = "fibre";
  // Ordered control points; depth_mm < 0 is beneath the skin along the interpolated normal.
  std::vector<SurfacePoint> points;
  // Name of the mirrored curve ("" if none), for symmetric tools and AE plausibility tests.
  std::string mirror;
};

struct MuscleSet {
  std::vector<MuscleCurve> curves;

  int size() const { return int(curves.size()); }
  int Find(const std::string& name) const;
  // Indices of the curves in each partition, in curve order.
  std::vector<int> RegionIndices(MuscleRegion region) const;
};

// Control-point positions of one curve on a deformed skin, #points x 3.
Eigen::MatrixX3d CurvePositions(const MuscleCurve& curve,
                                const Eigen::MatrixX3d& V,
                                const FaceMatrix& F,
                                const Eigen::MatrixX3d& normals);
// Polyline length through the control points (mm).
double CurveLength(const MuscleCurve& curve,
                   const Eigen::MatrixX3d& V,
                   const FaceMatrix& F,
                   const Eigen::MatrixX3d& normals);
// Lengths of all curves on a mesh (normals computed here).
Eigen::VectorXd CurveLengths(const MuscleSet& muscles, const Eigen::MatrixX3d& V, const FaceMatrix& F);
// Curve lengths on many frames of one topology: normals only at the vertices the curves' triangles
// use, so one evaluation costs O(curve points) rather than O(mesh). Equal to CurveLengths bit for
// bit (the same sums in the same order).
class CurveLengthEvaluator {
 public:
  CurveLengthEvaluator(const MuscleSet& muscles, const FaceMatrix& F);
  Eigen::VectorXd Lengths(const Eigen::MatrixX3d& V) const;
  // V as N x 3 row-major (the dataset's C-order float meshes).
  Eigen::VectorXd Lengths(const float* V) const;

 private:
  template <typename VertexFn>
  Eigen::VectorXd Evaluate(VertexFn vertex) const;

  const MuscleSet& muscles_;
  const FaceMatrix& faces_;
  std::vector<int> local_;               // vertex -> index into used_ (-1: unused)
  std::vector<int> used_;                // vertices whose normals are needed
  std::vector<std::vector<int>> rings_;  // incident faces of each used vertex, ascending
};

// γ = (s − s̄) / s̄ per curve (§5.1); zero exactly when V is the mesh the rest lengths came from.
Eigen::VectorXd Strains(const MuscleSet& muscles,
                        const Eigen::VectorXd& rest_lengths,
                        const Eigen::MatrixX3d& V,
                        const FaceMatrix& F);

// muscles.json: {"format": "sinew.muscles", "version": 1, "muscles": [{"name", "region",
// "side", "kind", "mirror", "points": [{"triangle", "barycentric": [3], "depth_mm"}]}]}.
// Reading checks unique names, >= 2 points per curve, triangle ids (when num_triangles >= 0),
// barycentrics on the simplex and mirror names that exist.
MuscleSet ReadMuscles(const std::string& path, int num_triangles = -1);
void WriteMuscles(const std::string& path, const MuscleSet& muscles);
// Throws InputError naming the curve when its rest length is degenerate (< min_length_mm).
void CheckRestLengths(const MuscleSet& muscles, const Eigen::VectorXd& rest_lengths,
                      const std::string& name, double min_length_mm = 1e-3);

}  // namespace sinew
