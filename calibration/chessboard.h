#pragma once
// Intrinsic calibration from images of a planar chessboard (OpenCV detection and calibration,
// DESIGN §2 calibration/). Reprojection errors are measured with sinew's own ProjectPoint.

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "calibration/camera.h"
#include "core/rigid.h"

namespace sinew {

struct ChessboardOptions {
  // Inner corners along a board row (x) and column (y): OpenCV's patternSize. A board with one
  // even and one odd count has no 180-degree ambiguity.
  int inner_corners_x = 9;
  int inner_corners_y = 6;
  // Edge length of one square, mm.
  double square_size_mm = 25.0;
  // Lens model to fit. pinhole fixes all distortion at 0; full_opencv uses CALIB_RATIONAL_MODEL;
  // fisheye uses cv::fisheye::calibrate.
  CameraModel model = CameraModel::kOpenCV;
  // Name given to the calibrated camera.
  std::string camera_name = "cam";
  // Half size of the cornerSubPix search window, pixels (window is 2 * half + 1). Must be smaller
  // than half a square in the image.
  int subpix_half_window_px = 5;
  // A view whose reprojection RMS exceeds this is rejected and the calibration re-run, pixels.
  double max_view_rms_px = 1.0;
  // Fewest accepted views for a calibration; fewer is an InputError.
  int min_views = 3;

  void Check() const;  // Throws InputError naming the bad field.
};

// One input image.
struct ChessboardView {
  std::string image_path;
  // The board was detected in this image.
  bool found = false;
  // The view was used in the final calibration.
  bool accepted = false;
  // Why the view was not used ("cannot read image", "chessboard not found", "image size ...",
  // "reprojection RMS ... px > max_view_rms_px ..."); empty when accepted.
  std::string rejection;
  // Reprojection RMS of this view, pixels: under the final calibration for accepted views, at
  // the time of rejection for views rejected by RMS, 0 otherwise.
  double rms_px = 0;
  // Detected inner corners (row-major, inner_corners_x per row), pixels; empty when not found.
  std::vector<Eigen::Vector2d> corners_px;
  // Board pose (board plane z = 0, x along rows, mm) for accepted views.
  Rigid3d cam_from_board;
};

struct ChessboardResult {
  // The calibrated camera: options.model, image size, intrinsics; cam_from_rig is identity.
  Camera camera;
  // Reprojection RMS over all corners of the accepted views, pixels.
  double rms_px = 0;
  int num_accepted = 0;
  // One per input image, in input order.
  std::vector<ChessboardView> views;
};

// Board corners in board coordinates (z = 0, mm), in the order DetectChessboard returns them.
std::vector<Eigen::Vector3d> ChessboardObjectPoints(const ChessboardOptions& options);

// Detects the inner corners in an 8-bit grayscale image (cv::findChessboardCorners, refined by
// cv::cornerSubPix). Returns false when the board is not found.
bool DetectChessboard(const ChessboardOptions& options,
                      const cv::Mat& gray,
                      std::vector<Eigen::Vector2d>* corners_px);

// Detects the board in every image and calibrates the intrinsics (cv::calibrateCamera or
// cv::fisheye::calibrate), then rejects views over max_view_rms_px and re-calibrates until none
// is rejected. Throws InputError (listing each view's rejection) when fewer than min_views remain.
ChessboardResult CalibrateChessboard(const ChessboardOptions& options,
                                     const std::vector<std::string>& image_paths);

}  // namespace sinew
