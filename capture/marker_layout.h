#pragma once
// Marker layouts: named painted dots embedded on the skin (markers.json of an actor package).

#include <string>
#include <vector>

#include "core/json.h"
#include "core/mesh.h"

namespace sinew {

struct MarkerDefinition {
  std::string name;
  // Embedding on the skin; `surface.depth_mm` is the offset along the normal (paint/marker
  // thickness, usually >= 0).
  SurfacePoint surface;
  // Used for head stabilisation (forehead, nose bridge, temples): moves rigidly with the skull.
  bool stable = false;
  // Free-form region tag ("mouth", "eye_left", "brow", ...), used for reports and dropouts.
  std::string region;
};

struct MarkerLayout {
  std::vector<MarkerDefinition> markers;

  int size() const { return int(markers.size()); }
  // Index of a marker by name, or -1.
  int Find(const std::string& name) const;
  std::vector<std::string> Names() const;
  std::vector<int> StableIndices() const;
  // Marker positions on a (deformed) mesh, #markers x 3.
  Eigen::MatrixX3d Evaluate(const Eigen::MatrixX3d& V, const FaceMatrix& F) const;
};

// markers.json: {"format": "sinew.markers", "version": 1, "markers": [{"name", "triangle",
// "barycentric": [3], "offset_mm", "stable", "region"}]}. Reading checks names are unique,
// barycentrics sum to 1, and (when num_triangles >= 0) triangle ids are in range.
MarkerLayout ReadMarkerLayout(const std::string& path, int num_triangles = -1);
void WriteMarkerLayout(const std::string& path, const MarkerLayout& layout);

}  // namespace sinew
