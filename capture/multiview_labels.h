#pragma once
// Cross-camera check of labelled 2D dot tracks (docs/tracking.md, "Across the cameras"): per frame
// and marker, the views that agree on a 3D point label the marker in the cameras that missed it
// or labelled another dot, from the detections nearest the point's projection.

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "calibration/camera.h"
#include "capture/dot_tracker.h"
#include "capture/tracks.h"

namespace sinew {

struct MultiViewLabelOptions {
  // Views agree when the point triangulated from them reprojects within this (pixels).
  double agree_px = 2.0;
  // Agreeing views needed before the point labels other cameras (>= 2).
  int min_views = 2;
  // A camera takes the detection within this of the point's projection (pixels; dots are several
  // pixels apart, a triangulated point reprojects within a few tenths).
  double take_px = 1.5;
  // Markers whose neutral normal faces a camera less than this (cosine) are not labelled there.
  // Lower than the tracker's (expressions turn the skin; the detection or the measured ink at the
  // projection decides), but a marker on the far side of the face is never labelled.
  double min_facing = 0.0;
  // Margin inside the image for a projection to be labelled (pixels).
  double image_margin_px = 1.0;
  // Unlabel views the agreeing ones contradict when no detection lies near the projection.
  bool remove_contradicted = true;
  // With plates: where no detection lies near the projection, measure the dot there (the
  // coverage-weighted centroid of the dark pixels inside the dot's predicted outline, a disc of
  // `dot_radius_mm` on the skin), taken when the ink covers at least `min_ink` of the outline,
  // the ring just outside it is mostly bright (at most `max_ring_ink` covered: not an iris or a
  // shadow) and the centroid is within take_px of the projection.
  bool measure_missing = true;
  double dot_radius_mm = 1.2;
  double min_ink = 0.5;
  double max_ring_ink = 0.35;
  double min_contrast = 0.02;  // linear units, background minus ink
  // The detector's largest dot radius (DotDetectionOptions::max_radius_px): sets the background
  // closing, as in DetectDots.
  double max_dot_radius_px = 12.0;
  int threads = 0;             // over frames; 0 = all cores. Results do not depend on it.

  void Check() const;  // Throws InputError naming the bad field.
};

struct MultiViewLabelSummary {
  long points = 0;    // (frame, marker) samples triangulated from agreeing views
  long added = 0;     // labels added in cameras that had none
  long replaced = 0;  // labels moved onto the detection at the projection
  long removed = 0;   // contradicted labels with no detection at the projection
  long measured = 0;  // labels measured at the projection where no detection was
};

// Checks and completes `tracks` (one per camera, as TrackDots returned them, all over the same
// frames and `prior.names`) against each other. `detections[c][f]` are camera c's detections on
// row f (TrackDots' `detections`). `head_from_rig` places the prior's normals for the facing test.
// A detection already labelled in a camera is not given to a second marker there. Throws
// InputError for mismatched tracks or detections. `plates` (optional, one loader per camera,
// frame numbers as in the tracks) enables options.measure_missing.
MultiViewLabelSummary LabelAcrossViews(const MultiViewLabelOptions& options,
                                       const Calibration& calibration,
                                       const MarkerPrior& prior,
                                       const Rigid3d& head_from_rig,
                                       const std::vector<std::vector<std::vector<Dot>>>& detections,
                                       std::vector<Tracks2d>* tracks,
                                       const std::vector<PlateLoader>& plates = {});

// The dot measured inside its predicted outline (see MultiViewLabelOptions::measure_missing):
// `outline` is a polygon in the image (pixels), `gray` the plate (CV_32FC1) and `background` its
// closing as DetectDots computes it, or empty to compute that closing around the outline only.
// The discs of `other_dots` (grown by a pixel) are left out of the ring test.
// False when the contrast, ink or ring tests fail or the outline leaves the image.
bool MeasureDotAt(const MultiViewLabelOptions& options,
                  const cv::Mat& gray,
                  const cv::Mat& background,
                  const std::vector<Eigen::Vector2d>& outline,
                  Eigen::Vector2d* center_px,
                  const std::vector<Dot>& other_dots = {});

}  // namespace sinew
