#pragma once
// Bring your own actor (issue 7, docs/actor.md): `sinew actor import` turns a studio's neutral
// scan, rigid parts and 68 landmarks into an actor package (model/actor.h), transferring sinew's
// muscle-curve and marker-layout template onto it (model/template_transfer.h) and placing the
// joints. Everything imported is validated before any heavy work; each error names the file
// and the item (line, vertex, face, landmark) and what was expected.

#include <string>
#include <vector>

#include "core/mesh.h"
#include "model/actor.h"
#include "model/template_transfer.h"

namespace sinew {

// Millimetres per unit for "mm", "cm", "m"; throws InputError naming `field` otherwise.
double MillimetresPerUnit(const std::string& units, const std::string& field = "--units");

// Reads a Wavefront OBJ (v and f records; polygons fan-triangulated; 1-based or negative ids;
// v/vt/vn forms) scaled by `scale` into millimetres. Keeps every face (unlike a half-edge
// reader), so the topology checks below see the file as written. Errors name path:line.
TriMesh ReadObjStrict(const std::string& path, double scale = 1.0);
// Only the vertex positions of an OBJ (for per-frame meshes), scaled.
Eigen::MatrixX3d ReadObjVertices(const std::string& path, double scale = 1.0);

// The skin must be one connected, edge-manifold, consistently oriented surface without unused
// vertices or degenerate faces, facing +Z, 60..400 mm wide (catches wrong units).
void ValidateSkin(const TriMesh& skin, const std::string& name);

struct SphereFit {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double radius_mm = 0.0;
  double rms_mm = 0.0;  // RMS of |‖p − c‖ − r|
};
// Algebraic least-squares sphere through the rows of P (≥ 4 points, not coplanar).
SphereFit FitSphere(const Eigen::MatrixX3d& P);

// landmarks.json: {"format": "sinew.landmarks", "version": 1, "units": "mm" (optional),
// "landmarks": [{"index": 0..67, "position": [x, y, z]} or {"index", "vertex": id}, ...]},
// Multi-PIE order. Positions (scaled by `scale` unless the file names its units) snap to the
// closest vertex of the closest skin triangle and must lie within tolerance_mm of the skin.
// Returns 68 vertex ids in index order.
std::vector<int> ReadLandmarks(const std::string& path,
                               const TriMesh& skin,
                               double scale,
                               double tolerance_mm);

struct ActorImportOptions {
  std::string neutral_path;    // NEUTRAL.obj
  std::string parts_dir;       // teeth_upper.obj, teeth_lower.obj, eye_left.obj, eye_right.obj
  std::string landmarks_path;  // landmarks.json
  std::string out_dir;         // actor package, written atomically
  // The template actor package (muscles, markers, landmarks on the template face).
  std::string template_dir = std::string(SINEW_DATA_DIR) + "/template";
  std::string units = "mm";  // of the OBJs (and of landmarks.json unless it says)
  std::string name = "actor";
  // Landmark positions farther than this from the skin are errors (mm).
  double landmark_tolerance_mm = 2.0;
  TemplateTransferOptions transfer;
  void Check() const;  // Throws InputError naming the bad option.
};

struct ActorImportSummary {
  int vertices = 0, faces = 0, muscles = 0, markers = 0, face_mask = 0;
  int mask_added_for_curves = 0;  // see TemplateTransferResult
  double face_width_mm = 0.0, scale = 1.0;  // scale: face size relative to the template
  double mean_projection_mm = 0.0, max_projection_mm = 0.0;
  // Rest length of each transferred curve / (template rest length × scale): min and max.
  double min_length_ratio = 1.0, max_length_ratio = 1.0;
  // Curves whose ratio is outside [0.85, 1.15], worst first (name, ratio).
  std::vector<std::pair<std::string, double>> length_outliers;
  // What the transfer rules changed (TemplateTransferResult): curves re-placed by arc length
  // (name, ratio as projected, ratio after), points kept on their side of the mouth or an eye,
  // marker neighbour-order violations before / after the repair, markers moved and the largest
  // move (mm).
  std::vector<TemplateTransferResult::ReplacedCurve> replaced_curves;
  int side_constrained = 0;
  int marker_order_violations_before = 0, marker_order_violations = 0, markers_moved_for_order = 0;
  double max_marker_move_mm = 0.0;
  Eigen::Vector3d jaw_pivot = Eigen::Vector3d::Zero(), eye_left = Eigen::Vector3d::Zero(),
                  eye_right = Eigen::Vector3d::Zero();
  double seconds = 0.0;
};

// Validates the inputs, then builds the actor in memory.
Actor ImportActor(const ActorImportOptions& options, ActorImportSummary* summary = nullptr);
// ImportActor, then writes the package (plus import_report.json) into options.out_dir.
ActorImportSummary RunActorImport(const ActorImportOptions& options);

}  // namespace sinew
