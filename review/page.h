#pragma once
// The interactive review page (review.html, docs/review.md "The interactive page"): one
// self-contained HTML file, no network, that draws a solve's overlays over the plates in the
// browser, so a supervisor can scrub frames (slider, keys), toggle the skin wireframe, teeth,
// eyes, markers and marker residuals, follow jaw, gaze and per-frame error plots synced to the
// frame, jump to flagged frames, compare a second solve side by side (A/B) and zoom on the plate.
//
// What travels in the page: the overlays as vectors, not pixels. Each (solve, camera, frame) is
// one record of camera pixels quantised to 1/4 px in int16 (kPageMissing where a point is
// hidden, behind the camera or not observed):
//   fixed part (same length every frame):
//     wire[W] (x, y)           skin wireframe vertices (PageWire), visible ones only
//     solved_markers[M] (x, y) solved markers (every one the solve has, visible or not)
//     observed_markers[M]      the 2D tracks
//     pupil_solved[2], pupil_observed[2], incisor_solved[2], incisor_observed[2]  (x, y)
//   then polylines, each [layer, n, x0, y0, ... x_{n-1}, y_{n-1}]: visible runs of the teeth
//   silhouettes (layer 1 upper, 2 lower), iris (3 left, 4 right) and pupil (5, 6) contours.
// Records go in chunks of `chunk_frames` frames per camera: a little-endian header (uint32 count,
// count + 1 uint32 offsets in int16 units) and the records, the fixed parts delta-coded against
// the previous record (mod 2^16), zlib-compressed and base64-embedded; the page inflates a chunk
// the first time one of its frames is shown (DecompressionStream). Plates are downscaled JPEGs
// beside the page (page/<camera>/<frame %06d>.jpg, loaded as the frame is shown), so the page
// itself stays a few MB at 1,000 frames x 4 cameras.

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "core/mesh.h"
#include "review/overlay.h"
#include "review/report.h"

namespace sinew {

constexpr int16_t kPageMissing = -32768;
// Pixels per int16 unit in the records.
constexpr double kPageUnitsPerPixel = 4.0;

// A coarse wireframe of the skin: `vertex_ids` sampled over the face mask (farthest-point, in
// the neutral) and `edges` between samples whose geodesic Voronoi regions on the mesh touch, so
// that the wire follows the surface and never bridges the mouth or the eye openings.
struct PageWire {
  std::vector<int> vertex_ids;
  std::vector<std::pair<int, int>> edges;  // indices into vertex_ids
};
PageWire MakePageWire(const Eigen::MatrixX3d& neutral,
                      const FaceMatrix& faces,
                      const std::vector<int>& face_mask,
                      int count);

// One record (layout above). `projected` from ProjectFrame with ProjectOptions::skin_points =
// the wire's vertex ids.
std::vector<int16_t> EncodePageRecord(const ProjectedFrame& projected, const CameraObservations& observed);

// One solve as the page shows it.
struct PageSolve {
  std::string label;  // "A: solve", "B: solve_v2"
  // [camera][frame index] records, and the errors of the same frames.
  std::vector<std::vector<std::vector<int16_t>>> records;
  std::vector<std::vector<FrameErrors>> errors;
  std::vector<ReportCurve> jaw, eye;  // jaw controls; eye angles in degrees
};

struct PageData {
  std::string shot;
  double fps = 60;
  std::vector<int> frames;  // ascending frame numbers
  std::vector<std::string> cameras;
  std::vector<std::pair<int, int>> camera_sizes;  // width, height (px)
  PageWire wire;
  int markers = 0;
  std::vector<std::string> marker_names;
  // Plate image of (camera, frame) relative to the page, with "{camera}" and "{frame}" (%06d)
  // placeholders; "" when the shot has no plates.
  std::string plate_pattern;
  ReviewThresholds thresholds;
  std::vector<FlaggedFrame> flagged;
  std::vector<PageSolve> solves;  // 1, or 2 for A/B
  int chunk_frames = 50;
};

// The page as one HTML document.
std::string ReviewPageHtml(const PageData& data);

}  // namespace sinew
