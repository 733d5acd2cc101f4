#pragma once
// COLMAP sparse models (cameras, images, points3D; text or binary) to and from sinew calibrations
// (DESIGN §3, §4). See docs/calibration.md for the model mapping and conventions.
//
// Conventions crossed here:
// - COLMAP stores cam_from_world as a unit quaternion w-first (QW QX QY QZ) and a translation in
//   the model's (arbitrary) unit; sinew's cam_from_rig takes the world as the rig and the unit as
//   millimetres times ColmapImportOptions::scale_to_mm.
// - COLMAP puts the centre of the top-left pixel at (0.5, 0.5), sinew (as OpenCV) at (0, 0):
//   principal points and 2D observations shift by 0.5 px on the way in and out.
// - Binary files are little-endian (COLMAP's documented layout); text files are COLMAP's
//   whitespace-separated lines with '#' comments.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "calibration/camera.h"

namespace sinew {

// COLMAP camera model ids and names (the subset sinew maps; others are rejected on import).
enum class ColmapModel {
  kSimplePinhole = 0,  // f, cx, cy
  kPinhole = 1,        // fx, fy, cx, cy
  kSimpleRadial = 2,   // f, cx, cy, k
  kRadial = 3,         // f, cx, cy, k1, k2
  kOpenCV = 4,         // fx, fy, cx, cy, k1, k2, p1, p2
  kOpenCVFisheye = 5,  // fx, fy, cx, cy, k1, k2, k3, k4
  kFullOpenCV = 6,     // fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6
};
// "SIMPLE_PINHOLE", "PINHOLE", ... as COLMAP spells them.
std::string ToString(ColmapModel model);
// Inverse of ToString; throws InputError listing the supported names.
ColmapModel ColmapModelFromString(const std::string& name);
// Number of COLMAP parameters of a model (3, 4, 4, 5, 8, 8, 12).
int NumColmapParams(ColmapModel model);

// A COLMAP camera (model id, size, parameters in COLMAP's order and pixel convention) to a sinew
// camera (name empty, cam_from_rig identity). SIMPLE_* models get fx = fy = f; SIMPLE_RADIAL and
// RADIAL become opencv with the missing coefficients zero; OPENCV becomes opencv with k3 = 0;
// FULL_OPENCV becomes full_opencv, or opencv when k4 = k5 = k6 = 0 exactly (the same projection;
// this keeps an opencv camera with k3 != 0 exported as FULL_OPENCV an opencv camera).
// `params.size()` must be NumColmapParams(model); throws InputError otherwise.
Camera CameraFromColmap(ColmapModel model, int width, int height, const std::vector<double>& params);
// A sinew camera to COLMAP: pinhole -> PINHOLE, opencv -> OPENCV (k3 = 0) or FULL_OPENCV with
// k4 = k5 = k6 = 0 (k3 != 0), full_opencv -> FULL_OPENCV, fisheye -> OPENCV_FISHEYE.
void CameraToColmap(const Camera& camera, ColmapModel* model, std::vector<double>* params);

// One observation of a 3D point.
struct ColmapObservation {
  // Index into ColmapReconstruction::calibration.cameras.
  int camera_index = -1;
  // The 2D point, pixels, sinew convention (top-left pixel centre at (0, 0)).
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
};

struct ColmapPoint {
  // COLMAP's POINT3D_ID (unordered, not contiguous).
  uint64_t id = 0;
  // Position in the rig (COLMAP world) frame, mm.
  Eigen::Vector3d point_in_rig = Eigen::Vector3d::Zero();
  std::array<uint8_t, 3> rgb = {0, 0, 0};
  // COLMAP's mean reprojection error of the point, pixels.
  double error_px = 0;
  // Observations in COLMAP's track order.
  std::vector<ColmapObservation> track;
};

// A sparse model as sinew holds it: one camera per registered image (or per COLMAP camera) and the
// triangulated points. 2D keypoints without a 3D point are not kept.
struct ColmapReconstruction {
  Calibration calibration;
  // COLMAP image name of each camera (same order as calibration.cameras), e.g. "left/0001.png".
  std::vector<std::string> image_names;
  std::vector<ColmapPoint> points;
};

enum class ColmapFormat { kAuto, kText, kBinary };

// How COLMAP images become sinew cameras.
enum class ColmapCameraGrouping {
  // One sinew camera per registered image, with its COLMAP camera's intrinsics; named after the
  // image file stem ("left/0001.png" -> "0001"), or, where stems repeat, after the whole name
  // without extension with '/' -> '_' ("left_0001").
  kPerImage,
  // One sinew camera per COLMAP camera (a rig whose cameras each have one image); named after the
  // image's folder ("left/0001.png" -> "left"), or its stem when it has none. A camera with more
  // than one registered image is an InputError.
  kPerCamera,
};

struct ColmapImportOptions {
  // kAuto: binary when cameras.bin exists, else text.
  ColmapFormat format = ColmapFormat::kAuto;
  ColmapCameraGrouping grouping = ColmapCameraGrouping::kPerImage;
  // Millimetres per model unit; translations and points are multiplied by it.
  double scale_to_mm = 1.0;

  void Check() const;  // Throws InputError naming the bad field.
};

// Reads a sparse model folder (cameras, images and, if present, points3D). Throws InputError
// naming the file (and line, for text) on a missing or truncated file, a bad count, an unknown or
// unsupported camera model, a wrong parameter count, an unknown camera/image id, a point2D index
// out of range, a non-finite value or a zero quaternion.
ColmapReconstruction ReadColmapModel(const std::string& model_dir,
                                     const ColmapImportOptions& options = ColmapImportOptions());

struct ColmapExportOptions {
  ColmapFormat format = ColmapFormat::kText;  // kAuto means text.
  // Image names are the camera name plus this extension.
  std::string image_extension = ".png";
  // Model units per millimetre (translations and points are multiplied by it).
  double scale_from_mm = 1.0;

  void Check() const;  // Throws InputError naming the bad field.
};

// Writes `reconstruction` as a COLMAP model into `model_dir` (created): camera i and image i get
// id i + 1; each image lists its observations as points2D, in point then track order. Image names
// come from reconstruction.image_names when it has one per camera, else camera name + extension.
// Files are written atomically. Throws InputError if the calibration fails Check() or a track
// refers to a camera that does not exist.
void WriteColmapModel(const std::string& model_dir,
                      const ColmapReconstruction& reconstruction,
                      const ColmapExportOptions& options = ColmapExportOptions());

// Camera names for images under ColmapCameraGrouping::kPerImage: the file stem where unique, else
// the name without extension with '/' -> '_', else that plus "_<position + 1>".
std::vector<std::string> CameraNamesFromImageNames(const std::vector<std::string>& image_names);

// The calibration alone, without points.
void WriteColmapModel(const std::string& model_dir,
                      const Calibration& calibration,
                      const ColmapExportOptions& options = ColmapExportOptions());

}  // namespace sinew
