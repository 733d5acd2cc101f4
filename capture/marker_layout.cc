#include "capture/marker_layout.h"

#include <cmath>
#include <set>

#include "core/error.h"

namespace sinew {

int MarkerLayout::Find(const std::string& name) const {
  for (int i = 0; i < size(); ++i) {
    if (markers[i].name == name) return i;
  }
  return -1;
}

std::vector<std::string> MarkerLayout::Names() const {
  std::vector<std::string> names;
  for (const auto& m : markers) names.push_back(m.name);
  return names;
}

std::vector<int> MarkerLayout::StableIndices() const {
  std::vector<int> ids;
  for (int i = 0; i < size(); ++i) {
    if (markers[i].stable) ids.push_back(i);
  }
  return ids;
}

Eigen::MatrixX3d MarkerLayout::Evaluate(const Eigen::MatrixX3d& V, const FaceMatrix& F) const {
  const Eigen::MatrixX3d normals = VertexNormals(V, F);
  Eigen::MatrixX3d out(size(), 3);
  for (int i = 0; i < size(); ++i) {
    out.row(i) = EvaluateSurfacePoint(markers[i].surface, V, F, normals).transpose();
  }
  return out;
}

MarkerLayout ReadMarkerLayout(const std::string& path, int num_triangles) {
  const Json j = ReadJsonFormat(path, "sinew.markers", 1);
  const JsonReader root(j, path);
  const JsonReader list = root.At("markers");
  MarkerLayout layout;
  std::set<std::string> names;
  for (size_t i = 0; i < list.Size(); ++i) {
    const JsonReader m = list.At(i);
    MarkerDefinition d;
    d.name = m.String("name");
    if (d.name.empty()) m.Fail(m.where() + ".name", "a non-empty name");
    if (!names.insert(d.name).second) {
      m.Fail(m.where() + ".name", "a unique name ('" + d.name + "' appears twice)");
    }
    d.surface.triangle = m.Int("triangle");
    if (d.surface.triangle < 0 || (num_triangles >= 0 && d.surface.triangle >= num_triangles)) {
      m.Fail(m.where() + ".triangle", "a triangle id in [0, " + std::to_string(num_triangles) + ")");
    }
    const std::vector<double> b = m.Doubles("barycentric", 3);
    d.surface.barycentric = Eigen::Vector3d(b[0], b[1], b[2]);
    if (std::abs(d.surface.barycentric.sum() - 1.0) > 1e-4 || d.surface.barycentric.minCoeff() < -1e-4) {
      m.Fail(m.where() + ".barycentric", "non-negative weights summing to 1");
    }
    d.surface.depth_mm = m.Double("offset_mm", 0.0);
    d.stable = m.Bool("stable", false);
    d.region = m.String("region", "");
    layout.markers.push_back(d);
  }
  return layout;
}

void WriteMarkerLayout(const std::string& path, const MarkerLayout& layout) {
  Json j = MakeJsonDocument("sinew.markers", 1);
  Json list = Json::array();
  for (const auto& m : layout.markers) {
    Json e;
    e["name"] = m.name;
    e["triangle"] = m.surface.triangle;
    e["barycentric"] = ToJson(m.surface.barycentric);
    e["offset_mm"] = m.surface.depth_mm;
    e["stable"] = m.stable;
    e["region"] = m.region;
    list.push_back(e);
  }
  j["markers"] = list;
  WriteJson(path, j);
}

}  // namespace sinew
