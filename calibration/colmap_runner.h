#pragma once
// Structure from motion by the `colmap` program (CPU SIFT): feature_extractor, exhaustive_matcher,
// mapper, then import (calibration/colmap.h). The library starts `colmap` only from
// RunColmap; its output goes to a log file in the work folder, never to stdout.

#include <cstdint>
#include <string>
#include <vector>

#include "calibration/camera.h"
#include "calibration/colmap.h"

namespace sinew {

struct ColmapRunOptions {
  // Images, searched recursively (png, jpg, jpeg, tif, tiff, bmp; any case). COLMAP names them
  // by their path relative to this folder; sinew names cameras as ColmapCameraGrouping::kPerImage.
  std::string image_dir;
  // Database, logs and sparse models (created; reused files are overwritten).
  std::string work_dir;
  // The program, found on PATH when it has no '/'.
  std::string colmap_binary = "colmap";
  // COLMAP camera model for cameras without known intrinsics ("SIMPLE_RADIAL", "OPENCV", ...).
  std::string camera_model = "SIMPLE_RADIAL";
  // All images without known intrinsics share one COLMAP camera (one physical camera).
  bool single_camera = false;
  // Known intrinsics by sinew camera name (image stem). When every camera is listed they are
  // fixed during bundle adjustment; when only some are, they are used as initial values and
  // refined with the rest. Images with identical intrinsics share one COLMAP camera. Extrinsics
  // in this calibration are ignored.
  Calibration known_intrinsics;
  // Metric scale: the distance between the centres of two cameras (names), or between two 3D
  // points (COLMAP POINT3D_IDs of this run) when the camera names are empty, mm. 0: no scaling
  // (the model keeps COLMAP's arbitrary unit, read as mm).
  double known_distance_mm = 0;
  std::string scale_camera_a, scale_camera_b;
  uint64_t scale_point_a = 0, scale_point_b = 0;
  // The camera whose frame becomes the rig frame (cam_from_rig = identity); empty: the first
  // camera in name order. COLMAP's world frame is arbitrary, so it is never kept.
  std::string rig_camera;
  // Worker threads for colmap (-1: all cores).
  int threads = -1;
  // Largest image side SIFT sees, pixels (COLMAP's SiftExtraction.max_image_size).
  int max_image_size = 3200;
  // Most SIFT features per image (SiftExtraction.max_num_features); exhaustive matching costs
  // about its square per image pair.
  int max_num_features = 8192;
  // Fewest registered images for a result; fewer is an InputError.
  int min_registered_images = 2;

  void Check() const;  // Throws InputError naming the bad field.
};

struct ColmapRunSummary {
  // Cameras in rig_camera's frame (scaled to mm when a known distance was given) and points.
  ColmapReconstruction reconstruction;
  // Images found, and those COLMAP did not register (relative names).
  int num_images = 0;
  std::vector<std::string> unregistered_images;
  // Mean of the points' COLMAP reprojection errors, pixels.
  double mean_reprojection_error_px = 0;
  // Millimetres per COLMAP unit applied (1 without a known distance).
  double scale_to_mm = 1;
  // Whether intrinsics were held fixed in bundle adjustment.
  bool intrinsics_fixed = false;
  std::string rig_camera;
  // The sparse model folder used (the largest of the mapper's models) and colmap's log.
  std::string model_dir;
  std::string log_path;
  double seconds = 0;
};

// Path of the colmap program (options.colmap_binary resolved on PATH), or "" when not installed.
std::string FindColmap(const std::string& colmap_binary = "colmap");

// Runs COLMAP on options.image_dir and imports the largest model. Throws InputError when colmap
// is not installed ("install it with apt-get install colmap"), a step fails (naming the step and
// the log), too few images register, or a scale camera/point is unknown.
ColmapRunSummary RunColmap(const ColmapRunOptions& options);

// Re-expresses a reconstruction in the frame of camera `camera_index` (its cam_from_rig becomes
// the identity) and scales lengths by `scale` (mm per unit): cam_from_rig and points.
void ReframeReconstruction(int camera_index, double scale, ColmapReconstruction* reconstruction);

}  // namespace sinew
