#pragma once
// Painted-dot tracking on plates (DESIGN §5.10, issue 4): dark-dot detection with sub-pixel
// centroids, labelling against the projected marker layout by gated Hungarian assignment,
// pyramidal Lucas–Kanade from frame to frame snapped onto detections, dropping on occlusion and
// re-acquisition against the layout. Output: one Tracks2d per camera. See docs/tracking.md.
//
// Images are single-channel linear intensities (CV_32FC1, nominally [0, 1]; CV_8UC1 is taken as
// value / 255 and CV_32FC3 is averaged); dots are darker than the skin around them. Pixel
// centres are at integer coordinates (OpenCV / calibration convention).

#include <Eigen/Core>
#include <functional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "calibration/camera.h"
#include "capture/marker_layout.h"
#include "capture/tracks.h"
#include "core/mesh.h"
#include "core/rigid.h"

namespace sinew {

// One detected dark blob.
struct Dot {
  // Coverage-weighted centroid, pixels.
  Eigen::Vector2d center_px = Eigen::Vector2d::Zero();
  // Equivalent radius sqrt(coverage area / pi), pixels.
  double radius_px = 0;
  // Minor / major axis of the second moments, (0, 1]; 1 for a disc.
  double axis_ratio = 1;
  // Background minus dot intensity (linear units).
  double contrast = 0;
  // A piece of a blob cut at a neck (DotDetectionOptions::split_merged); the whole blob, when it
  // passes the gates, is listed as well.
  bool piece = false;
  // The blob a dot or piece comes from (shared by a whole blob and its pieces); -1 if unknown.
  int blob = -1;
};

struct DotDetectionOptions {
  // Blob equivalent-radius range, pixels. Also sets the background filter size.
  double min_radius_px = 1.5;
  double max_radius_px = 12.0;
  // A pixel belongs to a dot when background - value exceeds both of these: an absolute floor
  // (linear units, well above sensor noise) and a fraction of the local background. Blobs that
  // fail the gates are tried again at the stricter fractions 0.55 and 0.75 (dots touching an iris
  // or a crease separate there).
  double min_contrast = 0.02;
  double relative_contrast = 0.35;
  // Minimum minor/major axis ratio (rejects streaks, lid creases and strongly tilted dots).
  double min_axis_ratio = 0.25;
  // Pixels around the thresholded blob included in the centroid (anti-aliased rim).
  int rim_px = 2;
  // Also cut blobs at their necks (SplitAtNecks: watershed of the distance transform) and list
  // the pieces beside the whole: a dot joined by a neck to an eye corner, a nostril or another
  // dot separates at no threshold.
  bool split_merged = false;

  void Check() const;  // Throws InputError naming the bad field.
};

// Single-channel linear float view of a plate (CV_32FC1 as is; CV_32FC3 averaged; CV_8UC1
// scaled to [0, 1]). Throws InputError for other types.
cv::Mat PlateGray(const cv::Mat& image);
// DetectDots' background of a gray plate: the morphological closing with a square of side
// 2 ceil(max_radius_px) + 3, which removes every dark structure up to a dot's size.
cv::Mat DotBackground(const cv::Mat& gray, double max_radius_px);
// Half that side: how far outside a region the closing reaches in.
int DotBackgroundHalfWidth(double max_radius_px);

// Detects dark dots. Background: morphological closing of the image (removes structures smaller
// than the largest dot); a blob's centroid weights each pixel by its dot coverage
// (background - value) / (background - dot level), so anti-aliased rims count in proportion.
// Blobs touching the image border are skipped. Sorted by y then x.
std::vector<Dot> DetectDots(const DotDetectionOptions& options, const cv::Mat& image);

// Minimum-cost assignment (Hungarian / Kuhn–Munkres with potentials, O(n^2 m)). cost is
// rows x cols, finite. Returns, for each row, its column, or -1 for rows left over when
// rows > cols. Every column is used at most once.
std::vector<int> SolveAssignment(const Eigen::MatrixXd& cost);

// Gated assignment of predictions to detections: pairs farther apart than gate_px[i] are not
// allowed; among the rest, the assignment minimises the sum of squared distances plus
// gate_px[i]^2 for each prediction left unassigned (so a match inside the gate is always
// preferred to none). Predictions with active[i] false are skipped. Solved per connected
// component of the gating graph. Returns, per prediction, a detection index or -1.
std::vector<int> GatedAssignment(const std::vector<Eigen::Vector2d>& predicted_px,
                                 const std::vector<bool>& active,
                                 const std::vector<double>& gate_px,
                                 const std::vector<Eigen::Vector2d>& detections_px);

// The marker layout as the tracker sees it: neutral head-space positions and outward normals.
struct MarkerPrior {
  std::vector<std::string> names;
  Eigen::MatrixX3d position_in_head;  // #markers x 3, mm
  Eigen::MatrixX3d normal_in_head;    // #markers x 3, unit; empty = no facing test
  // Distances between markers over the skin (mm, #markers x #markers; infinity beyond the reach
  // they were computed to). The tracker's neighbour field weighs neighbours by these, so the
  // lips across the mouth slit and the lids across the eye do not pull on each other. Empty =
  // straight-line distances.
  Eigen::MatrixXd surface_distance_mm;
};
// Markers evaluated on the neutral mesh (MarkerLayout::Evaluate) with interpolated normals, and
// their distances over the mesh's edges (SurfaceDistances) up to `reach_mm`.
MarkerPrior MakeMarkerPrior(const MarkerLayout& layout,
                            const TriMesh& neutral,
                            double reach_mm = 60.0);

// Shortest paths along the edges of `mesh` between embedded points (each point joined to its
// triangle's corners by straight segments): #points x #points, symmetric, infinity where the
// path is longer than `reach_mm` (or there is none). Over a face mesh this exceeds the geodesic
// distance by a few percent; its point is that it goes around holes (mouth, eyes).
Eigen::MatrixXd SurfaceDistances(const TriMesh& mesh,
                                 const std::vector<SurfacePoint>& points,
                                 double reach_mm);

struct DotTrackerOptions {
  DotDetectionOptions detection;
  // Painted dot radius, mm: with a marker's depth it predicts the dot's size in the image.
  double dot_radius_mm = 1.2;
  // A detection may take a label only when its radius is within these factors of the predicted
  // one (the lower bound allows for foreshortening: an inclined disc looks smaller).
  double min_size_factor = 0.3;
  double max_size_factor = 1.6;
  // Detect with DotDetectionOptions::split_merged and use the pieces like the relaxed blobs.
  bool split_merged_dots = true;
  // Blobs below the detection gates (min_radius_px, min_axis_ratio) down to these are kept for
  // markers predicted to be strongly foreshortened (normal nearly across the view), gated
  // against the predicted ellipse.
  double foreshortened_min_radius_px = 0.6;
  double foreshortened_min_axis_ratio = 0.08;
  // Markers whose normal faces away from the camera (cosine below this) are not predicted.
  double min_facing = 0.1;
  // Margin inside the image for predicted markers, pixels. A dot cut by the border is not
  // detected (DetectDots skips blobs touching it), so a small margin only lets a dot 1-3 px from
  // the border be labelled.
  double image_margin_px = 1.0;

  // Labelling (first frame, and re-acquisition): gated Hungarian rounds against the projected
  // layout plus a smooth displacement field interpolated from the labelled neighbours (leave-one-
  // out weighted median, Gaussian in head space). The gate shrinks geometrically from
  // initial_gate_mm to label_gate_mm (on the face, converted to pixels at each marker's depth);
  // the field's sigma from 2 x field_sigma_mm to field_sigma_mm.
  double initial_gate_mm = 6.0;
  double label_gate_mm = 1.5;
  double field_sigma_mm = 8.0;
  int label_rounds = 5;
  // Re-acquisition gate (mm on the face) for markers that are not tracked.
  double reacquire_gate_mm = 1.5;
  // First frame, after the gated rounds: a still unlabelled marker takes a free detection up to
  // isolated_gate_mm (on the face) from its prediction when the match is unambiguous: the next
  // free detection and the next unlabelled prediction are isolated_ratio times farther. 0 = off.
  double isolated_gate_mm = 6.0;
  double isolated_ratio = 3.0;

  // Pyramidal Lucas–Kanade (cv::calcOpticalFlowPyrLK) window (pixels, odd) and pyramid levels.
  int lk_window_px = 21;
  int lk_levels = 3;
  // A track is dropped when the forward-backward LK error exceeds this, pixels.
  double max_forward_backward_px = 1.0;
  // LK prediction -> nearest detection within this radius (pixels), else the dot is occluded
  // and the track dropped.
  double snap_radius_px = 3.0;

  void Check() const;  // Throws InputError naming the bad field.
};

struct DotTrackerSummary {
  std::string camera;
  int frames = 0;
  // Dots detected over all frames, and labelled samples written.
  long detections = 0;
  long samples = 0;
  // Markers labelled on the first frame.
  int labelled_first_frame = 0;
  // Samples carried by LK + snapping, tracks dropped (occlusion, LK or forward-backward failure),
  // and samples re-acquired by re-labelling.
  long tracked = 0;
  long dropped = 0;
  long reacquired = 0;
};

// Supplies the image of a frame number (first_frame based); throws InputError if unreadable.
using PlateLoader = std::function<cv::Mat(int frame)>;

// Tracks the dots of one camera over frames [first_frame, first_frame + num_frames). The layout is
// projected with `head_from_rig` (x_in_head = head_from_rig * x_in_rig; identity when the rig
// starts at the head's rest pose) for the first frame; later predictions follow the tracked
// markers. Returns Tracks2d (camera name, fps, first_frame, prior.names; weight 1 for labelled
// samples). Progress on stderr ("track <camera>: 12/30 frames"). `summary` may be null.
Tracks2d TrackDots(const DotTrackerOptions& options,
                   const Camera& camera,
                   const MarkerPrior& prior,
                   const Rigid3d& head_from_rig,
                   int first_frame,
                   int num_frames,
                   double fps,
                   const PlateLoader& load_plate,
                   DotTrackerSummary* summary = nullptr,
                   std::vector<std::vector<Dot>>* detections = nullptr);
// `detections` (optional) receives every frame's detections (ordinary, pieces, relaxed).

}  // namespace sinew
