#include "model/muscles.h"

#include <cmath>
#include <set>

#include "core/error.h"
#include "core/json.h"

namespace sinew {

const char* ToString(MuscleRegion region) {
  return region == MuscleRegion::kUpper ? "upper" : "lower";
}
const char* ToString(MuscleSide side) {
  switch (side) {
    case MuscleSide::kLeft: return "left";
    case MuscleSide::kRight: return "right";
    case MuscleSide::kCenter: return "center";
  }
  return "?";
}
MuscleRegion MuscleRegionFromString(const std::string& name) {
  if (name == "upper") return MuscleRegion::kUpper;
  if (name == "lower") return MuscleRegion::kLower;
  SINEW_THROW_INPUT() << "muscle region: expected upper|lower, got '" << name << "'";
}
MuscleSide MuscleSideFromString(const std::string& name) {
  if (name == "left") return MuscleSide::kLeft;
  if (name == "right") return MuscleSide::kRight;
  if (name == "center") return MuscleSide::kCenter;
  SINEW_THROW_INPUT() << "muscle side: expected left|right|center, got '" << name << "'";
}

int MuscleSet::Find(const std::string& name) const {
  for (int i = 0; i < size(); ++i) {
    if (curves[i].name == name) return i;
  }
  return -1;
}

std::vector<int> MuscleSet::RegionIndices(MuscleRegion region) const {
  std::vector<int> ids;
  for (int i = 0; i < size(); ++i) {
    if (curves[i].region == region) ids.push_back(i);
  }
  return ids;
}

Eigen::MatrixX3d CurvePositions(const MuscleCurve& curve,
                                const Eigen::MatrixX3d& V,
                                const FaceMatrix& F,
                                const Eigen::MatrixX3d& normals) {
  Eigen::MatrixX3d P(curve.points.size(), 3);
  for (size_t i = 0; i < curve.points.size(); ++i) {
    P.row(i) = EvaluateSurfacePoint(curve.points[i], V, F, normals).transpose();
  }
  return P;
}

double CurveLength(const MuscleCurve& curve,
                   const Eigen::MatrixX3d& V,
                   const FaceMatrix& F,
                   const Eigen::MatrixX3d& normals) {
  const Eigen::MatrixX3d P = CurvePositions(curve, V, F, normals);
  double length = 0.0;
  for (int i = 1; i < P.rows(); ++i) length += (P.row(i) - P.row(i - 1)).norm();
  return length;
}

Eigen::VectorXd CurveLengths(const MuscleSet& muscles, const Eigen::MatrixX3d& V, const FaceMatrix& F) {
  const Eigen::MatrixX3d normals = VertexNormals(V, F);
  Eigen::VectorXd lengths(muscles.size());
  for (int i = 0; i < muscles.size(); ++i) {
    lengths[i] = CurveLength(muscles.curves[i], V, F, normals);
  }
  return lengths;
}

CurveLengthEvaluator::CurveLengthEvaluator(const MuscleSet& muscles, const FaceMatrix& F)
    : muscles_(muscles), faces_(F) {
  int num_vertices = F.size() > 0 ? F.maxCoeff() + 1 : 0;
  local_.assign(num_vertices, -1);
  for (const MuscleCurve& curve : muscles.curves) {
    for (const SurfacePoint& p : curve.points) {
      SINEW_CHECK(p.triangle >= 0 && p.triangle < F.rows());
      for (int k = 0; k < 3; ++k) {
        const int v = F(p.triangle, k);
        if (local_[v] < 0) {
          local_[v] = int(used_.size());
          used_.push_back(v);
        }
      }
    }
  }
  rings_.resize(used_.size());
  for (int f = 0; f < F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int id = local_[F(f, k)];
      if (id >= 0) rings_[id].push_back(f);
    }
  }
}

template <typename VertexFn>
Eigen::VectorXd CurveLengthEvaluator::Evaluate(VertexFn vertex) const {
  std::vector<Eigen::Vector3d> normals(used_.size());
  for (size_t i = 0; i < used_.size(); ++i) {
    Eigen::Vector3d n = Eigen::Vector3d::Zero();
    for (int f : rings_[i]) {
      const Eigen::Vector3d a = vertex(faces_(f, 0)), b = vertex(faces_(f, 1)), c = vertex(faces_(f, 2));
      n += (b - a).cross(c - a);
    }
    const double len = n.norm();
    normals[i] = len > 0 ? Eigen::Vector3d(n / len) : n;
  }
  Eigen::VectorXd lengths(muscles_.size());
  for (int i = 0; i < muscles_.size(); ++i) {
    double length = 0.0;
    Eigen::Vector3d prev = Eigen::Vector3d::Zero();
    const std::vector<SurfacePoint>& points = muscles_.curves[i].points;
    for (size_t j = 0; j < points.size(); ++j) {
      const SurfacePoint& p = points[j];
      Eigen::Vector3d x = Eigen::Vector3d::Zero(), n = Eigen::Vector3d::Zero();
      for (int k = 0; k < 3; ++k) {
        const int id = faces_(p.triangle, k);
        x += p.barycentric[k] * vertex(id);
        n += p.barycentric[k] * normals[local_[id]];
      }
      const double len = n.norm();
      if (len > 0) n /= len;
      const Eigen::Vector3d q = x + p.depth_mm * n;
      if (j > 0) length += (q - prev).norm();
      prev = q;
    }
    lengths[i] = length;
  }
  return lengths;
}

Eigen::VectorXd CurveLengthEvaluator::Lengths(const Eigen::MatrixX3d& V) const {
  return Evaluate([&](int v) { return Eigen::Vector3d(V.row(v).transpose()); });
}

Eigen::VectorXd CurveLengthEvaluator::Lengths(const float* V) const {
  return Evaluate([&](int v) { return Eigen::Vector3d(V[3 * v], V[3 * v + 1], V[3 * v + 2]); });
}

Eigen::VectorXd Strains(const MuscleSet& muscles,
                        const Eigen::VectorXd& rest_lengths,
                        const Eigen::MatrixX3d& V,
                        const FaceMatrix& F) {
  SINEW_CHECK_EQ(rest_lengths.size(), muscles.size());
  const Eigen::VectorXd s = CurveLengths(muscles, V, F);
  return ((s - rest_lengths).array() / rest_lengths.array()).matrix();
}

void CheckRestLengths(const MuscleSet& muscles, const Eigen::VectorXd& rest_lengths,
                      const std::string& name, double min_length_mm) {
  for (int i = 0; i < muscles.size(); ++i) {
    if (!(rest_lengths[i] >= min_length_mm)) {
      SINEW_THROW_INPUT() << name << ": muscle '" << muscles.curves[i].name
                          << "' has a degenerate rest length " << rest_lengths[i]
                          << " mm (expected >= " << min_length_mm << " mm)";
    }
  }
}

MuscleSet ReadMuscles(const std::string& path, int num_triangles) {
  const Json j = ReadJsonFormat(path, "sinew.muscles", 1);
  const JsonReader list = JsonReader(j, path).At("muscles");
  MuscleSet set;
  std::set<std::string> names;
  for (size_t i = 0; i < list.Size(); ++i) {
    const JsonReader m = list.At(i);
    MuscleCurve c;
    c.name = m.String("name");
    if (c.name.empty() || !names.insert(c.name).second) {
      m.Fail(m.where() + ".name", "a unique, non-empty name");
    }
    try {
      c.region = MuscleRegionFromString(m.String("region"));
      c.side = MuscleSideFromString(m.String("side", "center"));
    } catch (const InputError& e) {
      SINEW_THROW_INPUT() << m.where() << ": " << e.what();
    }
    c.kind = m.String("kind", "fibre");
    c.mirror = m.String("mirror", "");
    const JsonReader pts = m.At("points");
    if (pts.Size() < 2) pts.Fail(pts.where(), "at least 2 control points");
    for (size_t k = 0; k < pts.Size(); ++k) {
      const JsonReader p = pts.At(k);
      SurfacePoint sp;
      sp.triangle = p.Int("triangle");
      if (sp.triangle < 0 || (num_triangles >= 0 && sp.triangle >= num_triangles)) {
        p.Fail(p.where() + ".triangle", "a triangle id in [0, " + std::to_string(num_triangles) + ")");
      }
      const std::vector<double> b = p.Doubles("barycentric", 3);
      sp.barycentric = Eigen::Vector3d(b[0], b[1], b[2]);
      if (std::abs(sp.barycentric.sum() - 1.0) > 1e-4 || sp.barycentric.minCoeff() < -1e-4) {
        p.Fail(p.where() + ".barycentric", "non-negative weights summing to 1");
      }
      sp.depth_mm = p.Double("depth_mm");
      c.points.push_back(sp);
    }
    set.curves.push_back(std::move(c));
  }
  for (const MuscleCurve& c : set.curves) {
    if (!c.mirror.empty() && set.Find(c.mirror) < 0) {
      SINEW_THROW_INPUT() << path << ": muscle '" << c.name << "' names mirror '" << c.mirror
                          << "', which is not defined";
    }
  }
  return set;
}

void WriteMuscles(const std::string& path, const MuscleSet& muscles) {
  Json j = MakeJsonDocument("sinew.muscles", 1);
  Json list = Json::array();
  for (const MuscleCurve& c : muscles.curves) {
    Json e;
    e["name"] = c.name;
    e["region"] = ToString(c.region);
    e["side"] = ToString(c.side);
    e["kind"] = c.kind;
    e["mirror"] = c.mirror;
    Json pts = Json::array();
    for (const SurfacePoint& p : c.points) {
      pts.push_back({{"triangle", p.triangle},
                     {"barycentric", ToJson(p.barycentric)},
                     {"depth_mm", p.depth_mm}});
    }
    e["points"] = pts;
    list.push_back(e);
  }
  j["muscles"] = list;
  WriteJson(path, j);
}

}  // namespace sinew
