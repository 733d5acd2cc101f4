#pragma once
// Multi-view triangulation of labelled 2D marker tracks into rig-space 3D tracks (DESIGN §5.10).
//
// Per frame and marker: a DLT over every view that sees the marker (on undistorted, normalised
// image coordinates), then a Ceres refinement of the pixel reprojection error through the one
// projection function, ProjectPoint<T> (Huber loss), then outlier rejection: while the worst
// view is over `max_reprojection_px` and more than `min_views` views remain, that view is dropped
// and the point is solved again from a fresh DLT. Lengths in mm, image errors in pixels.

#include <ceres/ceres.h>

#include <Eigen/Core>
#include <string>
#include <vector>

#include "calibration/camera.h"
#include "capture/tracks.h"

namespace sinew {

struct TriangulationOptions {
  // Huber scale of the reprojection residual, pixels.
  double huber_px = 1.0;
  // A view whose reprojection error (pixels) is above this after refinement is rejected.
  double max_reprojection_px = 3.0;
  // Rejection stops at this many views; a point needs at least this many agreeing views (>= 2).
  int min_views = 2;
  // Ceres iterations per solve.
  int max_iterations = 20;
  // Threads over frames; 0 = all cores. Results do not depend on it.
  int threads = 0;
  // Temporal screen of each camera's 2D tracks before triangulation (ScreenTrackJumps): a jump
  // of a track more than `temporal_gate_px` off its neighbours' velocity that is undone within
  // `temporal_max_frames` marks the samples between as bad (an outlier, a label swap). 0 = off.
  double temporal_gate_px = 3.0;
  int temporal_max_frames = 15;

  void Check() const;  // Throws InputError naming the bad field.
};

// One observation dropped by the pixel threshold (or because the point fell behind the camera),
// or screened out of its camera's track before triangulation.
struct RejectedView {
  enum class Reason { kReprojection, kTemporal };
  int frame = 0;  // frame number (not row)
  std::string marker;
  std::string camera;
  // kReprojection: reprojection error when it was dropped (inf: behind the camera).
  // kTemporal: size of the jump that flagged it, pixels.
  double error_px = 0;
  Reason reason = Reason::kReprojection;
};

struct TriangulationSummary {
  int num_frames = 0;
  int num_markers = 0;
  // Samples (frame, marker) stored valid.
  int points_triangulated = 0;
  // Samples seen by at least one view that were not triangulated (includes the next count).
  int points_failed = 0;
  // Samples seen by fewer than max(2, min_views) views.
  int points_too_few_views = 0;
  // Observations of triangulated points that were kept / dropped; their sum is the number of
  // observations of triangulated points.
  int views_used = 0;
  int views_rejected = 0;
  // Observations screened out by the temporal test (whatever became of their point); they are
  // not in views_used / views_rejected, and are listed in `rejected` with Reason::kTemporal.
  int views_screened = 0;
  // Observations whose marker is not in an explicit marker order (ignored).
  int observations_ignored = 0;
  // Per-point RMS reprojection error over triangulated points, pixels (-1 when there are none).
  double median_reprojection_px = -1;
  double mean_reprojection_px = -1;
  // Every screened view, and every rejected view of a triangulated point; frame-major, then
  // marker order (screened views of a sample first).
  std::vector<RejectedView> rejected;
};

// Triangulates one point from views `cameras[i]` observing distorted pixels `pixels[i]`.
// Returns true when at least max(2, min_views) views agree within `max_reprojection_px`.
// `point` (rig space, mm) receives the estimate, also the last one on failure when finite;
// `inlier` (optional) the views kept (all false on failure); `rms_px` (optional) the RMS
// reprojection error over the kept views (-1 on failure).
bool TriangulatePoint(const std::vector<const Camera*>& cameras,
                      const std::vector<Eigen::Vector2d>& pixels,
                      const TriangulationOptions& options,
                      Eigen::Vector3d* point,
                      std::vector<bool>* inlier = nullptr,
                      double* rms_px = nullptr);

// The linear (DLT) estimate alone, in rig space (mm), from homogeneous least squares on
// normalised coordinates with the rig origin moved to the cameras' centroid. False when
// degenerate (fewer than 2 views, a point at infinity).
bool TriangulateDlt(const std::vector<const Camera*>& cameras,
                    const std::vector<Eigen::Vector2d>& pixels,
                    Eigen::Vector3d* point);

// The temporal screen of one camera's track of one marker: `px` holds one pixel per row and
// `valid` which rows were observed. Within each run of consecutive observed rows, a row's
// velocity is compared with the median velocity of the five rows either side; a difference over
// `gate_px` is a jump. A jump and the first later jump within `max_frames` rows that brings the
// track back (the sum of the differences from one to the other within max(gate_px, 15% of the
// first)) mark the rows between: an outlier burst, a label swap. A jump never undone marks the
// shorter side of its run when that is at most 2 rows. Two passes: the second takes its
// reference from the velocities the first found no jump in and that do not cross the edge of a
// marked stretch (a quadratic through 6 or more of them, a line through 4-5, else the median;
// the window widened up to 8 rows to find two). Returns per row the size of the jump that marked
// it (pixels), 0 for rows kept. Runs shorter than 4 rows are kept.
std::vector<double> ScreenTrackJumps(const std::vector<Eigen::Vector2d>& px,
                                     const std::vector<bool>& valid,
                                     double gate_px,
                                     int max_frames);

// Triangulates every frame and marker of `tracks` (one Tracks2d per camera, matched to the
// calibration by Tracks2d::camera; sample weights only mark validity). Markers are matched by
// name across cameras; the output lists the union of names in order of first appearance (camera
// by camera) unless `marker_order` is non-empty, which gives exactly those markers. Frames span
// the union of the cameras' frame ranges; all tracks must share one fps. Tracks3d::residual holds
// the per-point RMS reprojection error in pixels (-1 = invalid). Observations flagged by the
// temporal screen (options.temporal_gate_px > 0) are left out. Throws InputError for bad
// options, unknown or duplicate cameras, mismatched fps. `summary` may be null.
Tracks3d Triangulate(const TriangulationOptions& options,
                     const Calibration& calibration,
                     const std::vector<Tracks2d>& tracks,
                     TriangulationSummary* summary,
                     const std::vector<std::string>& marker_order = {});

// Information matrix (inverse covariance, rig space, 1/mm^2) of a point triangulated from
// `cameras` under isotropic pixel noise of `noise_px`: sum_c J_c^T J_c / noise_px^2, J_c the 2x3
// Jacobian of camera c's projection at `point` (the first-order covariance of the least-squares
// point is its inverse). Cameras that cannot project the point contribute nothing.
Eigen::Matrix3d TriangulationInformation(const std::vector<const Camera*>& cameras,
                                         const Eigen::Vector3d& point,
                                         double noise_px = 1.0);

// For each row of `markers` (what Triangulate returned for `tracks` and `summary`) and each name
// of `marker_names`: the information of that sample from the views triangulation kept (observed
// and not in summary.rejected). Zero for invalid samples. Throws InputError for a name that is
// not among the markers.
std::vector<std::vector<Eigen::Matrix3d>> TriangulationInformation(
    const Calibration& calibration,
    const std::vector<Tracks2d>& tracks,
    const TriangulationSummary& summary,
    const Tracks3d& markers,
    const std::vector<std::string>& marker_names,
    double noise_px = 1.0);

// Pixel reprojection error of a rig-space point in one camera.
// Residual: 2 (pixels, projected - observed). Blocks: point_in_rig[3] (mm).
// Evaluation fails (returns false) when the point is not in front of the camera.
struct ReprojectionResidual {
  ReprojectionResidual(const Camera& camera, const Eigen::Vector2d& observed_px);

  template <typename T>
  bool operator()(const T* point_in_rig, T* residual) const {
    T point_in_cam[3];
    for (int r = 0; r < 3; ++r) {
      point_in_cam[r] = T(cam_from_rig.translation[r]);
      for (int c = 0; c < 3; ++c) {
        point_in_cam[r] += T(cam_from_rig.rotation(r, c)) * point_in_rig[c];
      }
    }
    T intrinsics_t[12];
    for (int i = 0; i < num_intrinsics; ++i) intrinsics_t[i] = T(intrinsics[i]);
    T pixel[2];
    if (!ProjectPoint(model, intrinsics_t, point_in_cam, pixel)) return false;
    residual[0] = pixel[0] - T(observed_px.x());
    residual[1] = pixel[1] - T(observed_px.y());
    return true;
  }

  static ceres::CostFunction* Create(const Camera& camera, const Eigen::Vector2d& observed_px);

  CameraModel model;
  int num_intrinsics;
  double intrinsics[12];  // [fx, fy, cx, cy, distortion...]
  Rigid3d cam_from_rig;
  Eigen::Vector2d observed_px;
};

}  // namespace sinew
