#pragma once
// Camera models, the one templated projection function and calibration files (DESIGN §2, §4).
//
// Cameras use the OpenCV convention (x right, y down, z forward), lengths in millimetres (§3).
// Every part of sinew that maps a 3D point to a pixel (triangulation, solver, review, synth) calls
// ProjectPoint, so the distortion model is defined in exactly one place and matches OpenCV's
// cv::projectPoints / cv::fisheye::projectPoints.

#include <Eigen/Core>
#include <cmath>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/rigid.h"

namespace sinew {

// Lens models. Distortion coefficients, in this order:
//   kPinhole     none
//   kOpenCV      k1 k2 p1 p2 k3                 (OpenCV's 5-coefficient "plumb bob")
//   kFullOpenCV  k1 k2 p1 p2 k3 k4 k5 k6        (OpenCV rational model, CALIB_RATIONAL_MODEL)
//   kFisheye     k1 k2 k3 k4                    (OpenCV fisheye / equidistant, no skew)
enum class CameraModel { kPinhole, kOpenCV, kFullOpenCV, kFisheye };

// "pinhole", "opencv", "full_opencv", "fisheye".
std::string ToString(CameraModel model);
// Inverse of ToString; throws InputError listing the known names.
CameraModel CameraModelFromString(const std::string& name);
// Number of distortion coefficients of a model (0, 5, 8, 4).
int NumDistortionParams(CameraModel model);
// Number of intrinsics, 4 + NumDistortionParams(model): [fx, fy, cx, cy, d0, d1, ...].
inline int NumIntrinsics(CameraModel model) { return 4 + NumDistortionParams(model); }

// Applies the lens distortion of `model` to a normalised image point (x, y) = (X/Z, Y/Z).
// `distortion` holds NumDistortionParams(model) coefficients. Templated for ceres::Jet.
template <typename T>
void DistortNormalized(CameraModel model,
                       const T* distortion,
                       const T& x,
                       const T& y,
                       T* x_distorted,
                       T* y_distorted) {
  using std::atan;
  using std::sqrt;
  const T* d = distortion;
  switch (model) {
    case CameraModel::kOpenCV:
    case CameraModel::kFullOpenCV: {
      // Same operation order as OpenCV's cvProjectPoints2Internal.
      const T r2 = x * x + y * y;
      const T r4 = r2 * r2;
      const T r6 = r4 * r2;
      const T a1 = T(2) * x * y;
      const T a2 = r2 + T(2) * x * x;
      const T a3 = r2 + T(2) * y * y;
      const T cdist = T(1) + d[0] * r2 + d[1] * r4 + d[4] * r6;
      if (model == CameraModel::kFullOpenCV) {
        const T icdist = T(1) / (T(1) + d[5] * r2 + d[6] * r4 + d[7] * r6);
        *x_distorted = x * cdist * icdist + d[2] * a1 + d[3] * a2;
        *y_distorted = y * cdist * icdist + d[2] * a3 + d[3] * a1;
      } else {
        *x_distorted = x * cdist + d[2] * a1 + d[3] * a2;
        *y_distorted = y * cdist + d[2] * a3 + d[3] * a1;
      }
      return;
    }
    case CameraModel::kFisheye: {
      // theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8), theta = atan(r).
      // As OpenCV: scale 1 on the axis (r <= 1e-8), where the limit of theta_d / r is 1 anyway;
      // comparing r^2 keeps sqrt away from 0 so jets stay finite.
      const T r2 = x * x + y * y;
      if (r2 > T(1e-16)) {
        const T r = sqrt(r2);
        const T theta = atan(r);
        const T theta2 = theta * theta;
        const T theta4 = theta2 * theta2;
        const T theta6 = theta4 * theta2;
        const T theta8 = theta4 * theta4;
        const T theta_d =
            theta * (T(1) + d[0] * theta2 + d[1] * theta4 + d[2] * theta6 + d[3] * theta8);
        const T cdist = theta_d / r;
        *x_distorted = x * cdist;
        *y_distorted = y * cdist;
      } else {
        *x_distorted = x;
        *y_distorted = y;
      }
      return;
    }
    case CameraModel::kPinhole:
    default:
      *x_distorted = x;
      *y_distorted = y;
      return;
  }
}

// THE projection: point in camera coordinates (mm) -> pixel.
// intrinsics = [fx, fy, cx, cy, d0, d1, ...] (NumIntrinsics(model) values).
// Returns false, leaving `pixel` untouched, when the point is not in front of the camera (z <= 0
// or not a number). Works with ceres::Jet for every argument.
template <typename T>
bool ProjectPoint(CameraModel model, const T* intrinsics, const T* point_in_cam, T* pixel) {
  const T& z = point_in_cam[2];
  if (!(z > T(0))) return false;
  T x, y;
  if (model == CameraModel::kFisheye) {
    // cv::fisheye::projectPoints divides; cv::projectPoints multiplies by 1/z.
    x = point_in_cam[0] / z;
    y = point_in_cam[1] / z;
  } else {
    const T inv_z = T(1) / z;
    x = point_in_cam[0] * inv_z;
    y = point_in_cam[1] * inv_z;
  }
  T xd, yd;
  DistortNormalized(model, intrinsics + 4, x, y, &xd, &yd);
  pixel[0] = xd * intrinsics[0] + intrinsics[2];
  pixel[1] = yd * intrinsics[1] + intrinsics[3];
  return true;
}

// Inverse of DistortNormalized by damped Newton iterations (starting at the distorted point).
// Returns the undistorted normalised point; `converged` (optional) tells whether the residual fell
// below 1e-12 at a point where the distortion is locally invertible and not folded over (radial
// scale and derivative positive); it is false for points past the fold of the lens.
Eigen::Vector2d UndistortNormalized(CameraModel model,
                                    const double* distortion,
                                    const Eigen::Vector2d& distorted,
                                    bool* converged = nullptr);

struct Camera {
  // Unique within a calibration; also a file-name stem (tracks2d/<name>.csv), so no '/'.
  std::string name;
  CameraModel model = CameraModel::kOpenCV;
  // Image size, pixels.
  int width = 0, height = 0;
  // Focal lengths and principal point, pixels (pixel centres at integers, OpenCV convention).
  double fx = 0, fy = 0, cx = 0, cy = 0;
  // NumDistortionParams(model) values, in the order documented at CameraModel.
  std::vector<double> distortion;
  // x_in_cam = R * x_in_rig + t (mm).
  Rigid3d cam_from_rig;

  // [fx, fy, cx, cy, distortion...].
  std::vector<double> Intrinsics() const;
  // Sets fx..cy and distortion from [fx, fy, cx, cy, distortion...] (NumIntrinsics(model) values).
  void SetIntrinsics(const std::vector<double>& intrinsics);
  // The 3x3 calibration matrix [fx 0 cx; 0 fy cy; 0 0 1].
  Eigen::Matrix3d K() const;

  // Rig-space point (mm) -> pixel; false if behind the camera.
  bool Project(const Eigen::Vector3d& point_in_rig, Eigen::Vector2d* pixel) const;
  // Camera-space point (mm) -> pixel; false if behind the camera.
  bool ProjectFromCamera(const Eigen::Vector3d& point_in_cam, Eigen::Vector2d* pixel) const;
  // Whether the pixel lies in [-0.5 + margin, width - 0.5 - margin] x [.. height ..], i.e. on the
  // image with pixel centres at integer coordinates.
  bool InImage(const Eigen::Vector2d& pixel, double margin_px = 0) const;
  // Camera centre in rig space (mm).
  Eigen::Vector3d Center() const;
  // Pixel -> unit-length undistorted ray direction in camera coordinates (z > 0), by iterative
  // inversion of the distortion. Multiply by depth / z to get a point at that depth.
  Eigen::Vector3d Unproject(const Eigen::Vector2d& pixel) const;
  // Pixel -> the pixel an ideal pinhole camera with the same fx, fy, cx, cy would see.
  Eigen::Vector2d Undistort(const Eigen::Vector2d& pixel) const;
  // Inverse of Undistort: ideal pinhole pixel -> distorted pixel.
  Eigen::Vector2d Distort(const Eigen::Vector2d& ideal_pixel) const;

  // Throws InputError naming the bad field: empty name, non-positive size or focal length,
  // non-finite values, wrong distortion count, cam_from_rig not a rotation.
  void Check() const;
};

struct Calibration {
  std::vector<Camera> cameras;

  // Index of the camera called `name`, or -1.
  int Find(const std::string& name) const;
  // The camera called `name`; throws InputError listing the known names.
  const Camera& Get(const std::string& name) const;
  std::vector<std::string> Names() const;
  // Checks every camera and that names are unique; throws InputError.
  void Check() const;
};

// calibration.json (§4):
// {"format": "sinew.calibration", "version": 1, "units": "mm",
//  "cameras": [{"name", "model", "width", "height", "fx", "fy", "cx", "cy", "distortion": [...],
//               "cam_from_rig": {"axis_angle": [3], "translation_mm": [3]}}]}
// The reader also accepts "units": "cm" or "m" and converts translations to mm.
inline constexpr const char* kCalibrationFormat = "sinew.calibration";
inline constexpr int kCalibrationVersion = 1;
Calibration ReadCalibration(const std::string& path);
void WriteCalibration(const std::string& path, const Calibration& calibration);

// OpenCV FileStorage YAML, as cv::calibrateCamera users write it: camera_matrix (3x3),
// distortion_coefficients (1xN or Nx1), image_width, image_height; optional rotation (3x3 matrix
// or 3-vector axis-angle, cam_from_rig) and translation (3, mm); optional "model" (a sinew model
// name) or ROS-style "distortion_model" ("plumb_bob", "rational_polynomial", "equidistant").
// Without a model name it is inferred from the count: 0 pinhole, 4 or 5 opencv (k3 = 0 for 4),
// 8 full_opencv; 12 or 14 only if the thin-prism/tilt terms are zero. `name` names the camera;
// if empty, the file's "camera_name" is used.
Camera ReadOpenCvYaml(const std::string& path, const std::string& name);
// Writes the fields above plus "camera_name" and "model" (atomically).
void WriteOpenCvYaml(const std::string& path, const Camera& camera);

}  // namespace sinew
