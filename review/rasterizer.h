#pragma once
// A z-buffered software triangle rasteriser that produces fragments (which mesh, which triangle,
// perspective-correct barycentrics, depth) rather than colours, so callers shade per pixel.
//
// Conventions (docs/review.md):
// - Screen coordinates follow OpenCV: u right, v down, in pixels; pixel (x, y) covers
//   [x, x+1) x [y, y+1) and is sampled at its centre (x + 0.5, y + 0.5). A vertex at (u, v) lands
//   in pixel (floor(u), floor(v)).
// - Vertices are snapped to 1/256 px and edge functions are evaluated exactly in integers, with a
//   top-left fill rule: pixels on an edge shared by two triangles are covered exactly once, and a
//   closed mesh leaves no holes.
// - Depth is camera-space z in millimetres (> 0 in front); smaller is nearer.
// - Faces are counter-clockwise seen from outside (core/mesh.h). Seen through a y-down camera a
//   front-facing triangle has a negative signed area
//     A = (u1 - u0)(v2 - v0) - (v1 - v0)(u2 - u0)
//   (it runs counter-clockwise on the displayed image); A > 0 is a back face.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/mesh.h"

namespace sinew {

// Per-pixel nearest fragment; arrays are row-major, `width * height` long.
struct FragmentBuffer {
  int width = 0, height = 0;
  std::vector<float> depth;  // camera-space z (mm) of the nearest fragment; +inf where empty
  std::vector<int> mesh_id;  // -1 where empty
  std::vector<int> face_id;  // triangle index within that mesh; -1 where empty
  std::vector<Eigen::Vector3f> barycentric;  // perspective-correct barycentrics of faces(f, 0..2)

  // Resizes to width x height (both >= 0) and empties every pixel.
  void Reset(int width, int height);
  int Index(int x, int y) const { return y * width + x; }
  // True when (x, y) is inside the image and holds a fragment.
  bool Covered(int x, int y) const;
};

enum class CullMode {
  kNone,  // draw both windings
  kBack,  // skip back faces (A > 0 above: clockwise on the displayed y-down image)
};
const char* ToString(CullMode mode);
// Throws InputError for names other than "none" and "back".
CullMode CullModeFromString(const std::string& name);

// Rasterises one mesh into `buffer`, depth-tested against what is already there (a fragment
// replaces the stored one only when strictly nearer, so on exact ties the first drawn wins).
// screen: #V x 3 = (u_px, v_px, z_mm); the caller has projected the vertices through its camera
// (distortion included) and passes camera-space depth z. faces: #F x 3 vertex ids.
// Triangles are skipped when any vertex has z <= near_mm or a non-finite coordinate, when they
// are degenerate after snapping, when culled, or when a vertex lies more than 2^21 px from the
// image origin (only vertices grazing the camera plane get there).
// Barycentrics are perspective-correct: screen-space weights divided by z, renormalised; depth is
// 1 / (interpolated 1/z). Exact for a pinhole camera, a close approximation with distortion.
void RasterizeMesh(const Eigen::MatrixX3d& screen,
                   const FaceMatrix& faces,
                   int mesh_id,
                   CullMode cull,
                   FragmentBuffer* buffer,
                   double near_mm = 1.0);

// Depth query for drawing overlays: is the point at screen (u, v) with camera depth z_mm visible?
// False when z_mm <= 0 or (u, v) falls outside the image; true on an empty pixel; otherwise true
// unless the point lies behind the stored fragment by more than tolerance_mm.
bool IsVisible(
    const FragmentBuffer& buffer, double u, double v, double z_mm, double tolerance_mm = 0.5);

}  // namespace sinew
