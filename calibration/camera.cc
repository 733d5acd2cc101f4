#include "calibration/camera.h"

#include <ceres/jet.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <opencv2/core.hpp>
#include <set>
#include <sstream>

#include "core/file.h"
#include "core/json.h"

namespace sinew {
namespace {

// Field checks shared by Camera::Check and the readers; `where` prefixes every message
// ("calibration.json.cameras[1]" or "camera 'left'").
void CheckCameraFields(const Camera& c, const std::string& where) {
  if (c.name.empty()) SINEW_THROW_INPUT() << where << ".name: expected a non-empty camera name";
  if (c.name.find_first_of("/\\") != std::string::npos) {
    SINEW_THROW_INPUT() << where << ".name: camera name '" << c.name
                        << "' must not contain '/' or '\\' (it names files)";
  }
  if (c.width <= 0) SINEW_THROW_INPUT() << where << ".width: expected a positive width, got " << c.width;
  if (c.height <= 0) {
    SINEW_THROW_INPUT() << where << ".height: expected a positive height, got " << c.height;
  }
  const auto check_positive = [&](const char* field, double v) {
    if (!std::isfinite(v) || v <= 0) {
      SINEW_THROW_INPUT() << where << "." << field << ": expected a positive focal length in pixels, got "
                          << v;
    }
  };
  check_positive("fx", c.fx);
  check_positive("fy", c.fy);
  const auto check_finite = [&](const char* field, double v) {
    if (!std::isfinite(v)) SINEW_THROW_INPUT() << where << "." << field << ": expected a finite number, got " << v;
  };
  check_finite("cx", c.cx);
  check_finite("cy", c.cy);
  const int expected = NumDistortionParams(c.model);
  if (int(c.distortion.size()) != expected) {
    SINEW_THROW_INPUT() << where << ".distortion: model '" << ToString(c.model) << "' expects "
                        << expected << " coefficients, got " << c.distortion.size();
  }
  for (size_t i = 0; i < c.distortion.size(); ++i) {
    if (!std::isfinite(c.distortion[i])) {
      SINEW_THROW_INPUT() << where << ".distortion[" << i << "]: expected a finite number, got "
                          << c.distortion[i];
    }
  }
  const Eigen::Matrix3d& R = c.cam_from_rig.rotation;
  if (!R.allFinite() ||
      (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6 ||
      std::abs(R.determinant() - 1.0) > 1e-6) {
    SINEW_THROW_INPUT() << where << ".cam_from_rig: rotation is not a proper rotation matrix";
  }
  if (!c.cam_from_rig.translation.allFinite()) {
    SINEW_THROW_INPUT() << where << ".cam_from_rig.translation_mm: expected finite numbers";
  }
}

void CheckUniqueNames(const Calibration& calibration, const std::string& where) {
  std::set<std::string> seen;
  for (size_t i = 0; i < calibration.cameras.size(); ++i) {
    const std::string& name = calibration.cameras[i].name;
    if (!seen.insert(name).second) {
      SINEW_THROW_INPUT() << where << "[" << i << "].name: duplicate camera name '" << name << "'";
    }
  }
}

double UnitsToMm(const JsonReader& root) {
  const std::string units = root.String("units", "mm");
  if (units == "mm") return 1.0;
  if (units == "cm") return 10.0;
  if (units == "m") return 1000.0;
  root.Fail(root.where() + ".units", "\"mm\", \"cm\" or \"m\", got \"" + units + "\"");
}

}  // namespace

std::string ToString(CameraModel model) {
  switch (model) {
    case CameraModel::kPinhole:
      return "pinhole";
    case CameraModel::kOpenCV:
      return "opencv";
    case CameraModel::kFullOpenCV:
      return "full_opencv";
    case CameraModel::kFisheye:
      return "fisheye";
  }
  return "unknown";
}

CameraModel CameraModelFromString(const std::string& name) {
  for (CameraModel m : {CameraModel::kPinhole, CameraModel::kOpenCV, CameraModel::kFullOpenCV,
                        CameraModel::kFisheye}) {
    if (ToString(m) == name) return m;
  }
  SINEW_THROW_INPUT() << "unknown camera model \"" << name
                      << "\" (expected pinhole, opencv, full_opencv or fisheye)";
}

int NumDistortionParams(CameraModel model) {
  switch (model) {
    case CameraModel::kPinhole:
      return 0;
    case CameraModel::kOpenCV:
      return 5;
    case CameraModel::kFullOpenCV:
      return 8;
    case CameraModel::kFisheye:
      return 4;
  }
  return 0;
}

Eigen::Vector2d UndistortNormalized(CameraModel model,
                                    const double* distortion,
                                    const Eigen::Vector2d& distorted,
                                    bool* converged) {
  using Jet = ceres::Jet<double, 2>;
  const int nd = NumDistortionParams(model);
  Jet d[8];
  for (int i = 0; i < nd; ++i) d[i] = Jet(distortion[i]);
  // Residual and Jacobian of the forward distortion at u.
  const auto evaluate = [&](const Eigen::Vector2d& u, Eigen::Vector2d* r, Eigen::Matrix2d* J) {
    const Jet x(u.x(), 0), y(u.y(), 1);
    Jet xd, yd;
    DistortNormalized(model, d, x, y, &xd, &yd);
    *r = Eigen::Vector2d(xd.a - distorted.x(), yd.a - distorted.y());
    if (J) *J << xd.v[0], xd.v[1], yd.v[0], yd.v[1];
  };
  Eigen::Vector2d u = distorted;
  Eigen::Vector2d r;
  Eigen::Matrix2d J;
  const double tolerance = 1e-12 * std::max(1.0, distorted.norm());
  for (int iter = 0; iter < 100; ++iter) {
    evaluate(u, &r, &J);
    if (!r.allFinite() || r.norm() < tolerance) break;
    if (std::abs(J.determinant()) < 1e-300) break;
    const Eigen::Vector2d step = J.inverse() * r;
    // Backtrack while the residual grows (outside the invertible region Newton can overshoot).
    bool improved = false;
    double scale = 1.0;
    Eigen::Vector2d next, r_next;
    for (int k = 0; k < 30 && !improved; ++k, scale *= 0.5) {
      next = u - scale * step;
      evaluate(next, &r_next, nullptr);
      improved = r_next.allFinite() && r_next.norm() < r.norm();
    }
    if (!improved) break;
    u = next;
  }
  // A root past the fold of the lens (where a strong barrel turns back on itself, far outside
  // the image) is not a valid inverse. There the radial derivative or the radial scale is
  // negative; for the nearly symmetric 2x2 Jacobian, both positive <=> det > 0 and trace > 0.
  evaluate(u, &r, &J);
  if (converged) {
    *converged = r.allFinite() && r.norm() < tolerance && J.determinant() > 0 && J.trace() > 0;
  }
  return u;
}

std::vector<double> Camera::Intrinsics() const {
  std::vector<double> v = {fx, fy, cx, cy};
  v.insert(v.end(), distortion.begin(), distortion.end());
  return v;
}

void Camera::SetIntrinsics(const std::vector<double>& intrinsics) {
  SINEW_CHECK_EQ(int(intrinsics.size()), NumIntrinsics(model));
  fx = intrinsics[0];
  fy = intrinsics[1];
  cx = intrinsics[2];
  cy = intrinsics[3];
  distortion.assign(intrinsics.begin() + 4, intrinsics.end());
}

Eigen::Matrix3d Camera::K() const {
  Eigen::Matrix3d k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

bool Camera::ProjectFromCamera(const Eigen::Vector3d& point_in_cam, Eigen::Vector2d* pixel) const {
  SINEW_CHECK_EQ(int(distortion.size()), NumDistortionParams(model));
  double intrinsics[12] = {fx, fy, cx, cy};
  std::copy(distortion.begin(), distortion.end(), intrinsics + 4);
  return ProjectPoint(model, intrinsics, point_in_cam.data(), pixel->data());
}

bool Camera::Project(const Eigen::Vector3d& point_in_rig, Eigen::Vector2d* pixel) const {
  return ProjectFromCamera(cam_from_rig * point_in_rig, pixel);
}

bool Camera::InImage(const Eigen::Vector2d& pixel, double margin_px) const {
  return pixel.x() >= -0.5 + margin_px && pixel.x() <= width - 0.5 - margin_px &&
         pixel.y() >= -0.5 + margin_px && pixel.y() <= height - 0.5 - margin_px;
}

Eigen::Vector3d Camera::Center() const {
  return -(cam_from_rig.rotation.transpose() * cam_from_rig.translation);
}

Eigen::Vector3d Camera::Unproject(const Eigen::Vector2d& pixel) const {
  SINEW_CHECK_EQ(int(distortion.size()), NumDistortionParams(model));
  const Eigen::Vector2d distorted((pixel.x() - cx) / fx, (pixel.y() - cy) / fy);
  const Eigen::Vector2d u = UndistortNormalized(model, distortion.data(), distorted);
  return Eigen::Vector3d(u.x(), u.y(), 1.0).normalized();
}

Eigen::Vector2d Camera::Undistort(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector3d ray = Unproject(pixel);
  return Eigen::Vector2d(fx * ray.x() / ray.z() + cx, fy * ray.y() / ray.z() + cy);
}

Eigen::Vector2d Camera::Distort(const Eigen::Vector2d& ideal_pixel) const {
  const Eigen::Vector3d point_in_cam((ideal_pixel.x() - cx) / fx, (ideal_pixel.y() - cy) / fy, 1.0);
  Eigen::Vector2d pixel;
  ProjectFromCamera(point_in_cam, &pixel);
  return pixel;
}

void Camera::Check() const { CheckCameraFields(*this, "camera '" + name + "'"); }

int Calibration::Find(const std::string& name) const {
  for (size_t i = 0; i < cameras.size(); ++i) {
    if (cameras[i].name == name) return int(i);
  }
  return -1;
}

const Camera& Calibration::Get(const std::string& name) const {
  const int i = Find(name);
  if (i < 0) {
    std::ostringstream known;
    for (size_t k = 0; k < cameras.size(); ++k) known << (k ? ", " : "") << cameras[k].name;
    SINEW_THROW_INPUT() << "no camera named '" << name << "' in the calibration (known: "
                        << (cameras.empty() ? "none" : known.str()) << ")";
  }
  return cameras[i];
}

std::vector<std::string> Calibration::Names() const {
  std::vector<std::string> names;
  for (const Camera& c : cameras) names.push_back(c.name);
  return names;
}

void Calibration::Check() const {
  for (size_t i = 0; i < cameras.size(); ++i) {
    CheckCameraFields(cameras[i], "calibration.cameras[" + std::to_string(i) + "]");
  }
  CheckUniqueNames(*this, "calibration.cameras");
}

// §4 calibration.json.
Calibration ReadCalibration(const std::string& path) {
  Json j;
  try {
    j = ReadJsonFormat(path, kCalibrationFormat, kCalibrationVersion);
  } catch (const Json::exception& e) {
    // nlohmann reports some bad numbers (1e999) as out_of_range rather than parse_error.
    SINEW_THROW_INPUT() << path << ": invalid JSON (" << e.what() << ")";
  }
  const JsonReader root(j, path);
  const double to_mm = UnitsToMm(root);
  const JsonReader cams = root.At("cameras");
  if (cams.Size() == 0) cams.Fail(cams.where(), "at least one camera");
  Calibration calibration;
  for (size_t i = 0; i < cams.Size(); ++i) {
    const JsonReader c = cams.At(i);
    Camera cam;
    cam.name = c.String("name");
    const std::string model = c.String("model");
    try {
      cam.model = CameraModelFromString(model);
    } catch (const InputError&) {
      c.Fail(c.where() + ".model",
             "pinhole, opencv, full_opencv or fisheye, got \"" + model + "\"");
    }
    cam.width = c.Int("width");
    cam.height = c.Int("height");
    cam.fx = c.Double("fx");
    cam.fy = c.Double("fy");
    cam.cx = c.Double("cx");
    cam.cy = c.Double("cy");
    // A pinhole camera may omit the (empty) distortion list.
    if (cam.model != CameraModel::kPinhole || c.Has("distortion")) {
      const int expected = NumDistortionParams(cam.model);
      const JsonReader d = c.At("distortion");
      if (d.json().is_array() && int(d.Size()) != expected) {
        d.Fail(d.where(), std::to_string(expected) + " coefficients for model '" + model +
                              "', got " + std::to_string(d.Size()));
      }
      cam.distortion = d.AsDoubles(expected);
    }
    const JsonReader pose = c.At("cam_from_rig");
    cam.cam_from_rig = Rigid3d::FromAxisAngle(pose.Vector3("axis_angle"),
                                              to_mm * pose.Vector3("translation_mm"));
    CheckCameraFields(cam, c.where());
    calibration.cameras.push_back(std::move(cam));
  }
  CheckUniqueNames(calibration, cams.where());
  return calibration;
}

void WriteCalibration(const std::string& path, const Calibration& calibration) {
  calibration.Check();
  Json j = MakeJsonDocument(kCalibrationFormat, kCalibrationVersion);
  j["units"] = "mm";
  Json cams = Json::array();
  for (const Camera& cam : calibration.cameras) {
    Json c = Json::object();
    c["name"] = cam.name;
    c["model"] = ToString(cam.model);
    c["width"] = cam.width;
    c["height"] = cam.height;
    c["fx"] = cam.fx;
    c["fy"] = cam.fy;
    c["cx"] = cam.cx;
    c["cy"] = cam.cy;
    c["distortion"] = cam.distortion;
    c["cam_from_rig"] = {{"axis_angle", ToJson(RotationToAxisAngle(cam.cam_from_rig.rotation))},
                         {"translation_mm", ToJson(cam.cam_from_rig.translation)}};
    cams.push_back(std::move(c));
  }
  j["cameras"] = std::move(cams);
  WriteJson(path, j);
}

// ---- OpenCV FileStorage YAML ----
namespace {

// Reads a numeric matrix node; throws naming `path: field`.
cv::Mat ReadMatNode(const cv::FileNode& node, const std::string& where) {
  cv::Mat m;
  try {
    if (node.isSeq()) {
      std::vector<double> v;
      node >> v;
      m = cv::Mat(v, true).reshape(1, int(v.size()));
    } else {
      node >> m;
    }
  } catch (const cv::Exception&) {
    SINEW_THROW_INPUT() << where << ": expected an !!opencv-matrix of numbers";
  }
  if (m.empty() && !node.isSeq()) {
    SINEW_THROW_INPUT() << where << ": expected an !!opencv-matrix of numbers";
  }
  if (m.channels() != 1) SINEW_THROW_INPUT() << where << ": expected a single-channel matrix";
  cv::Mat d;
  m.convertTo(d, CV_64F);
  for (int r = 0; r < d.rows; ++r) {
    for (int c = 0; c < d.cols; ++c) {
      if (!std::isfinite(d.at<double>(r, c))) {
        SINEW_THROW_INPUT() << where << "[" << r << "," << c << "]: expected a finite number";
      }
    }
  }
  return d;
}

int ReadIntNode(const cv::FileStorage& fs, const std::string& key, const std::string& path) {
  const cv::FileNode node = fs[key];
  if (node.empty() || node.isNone()) SINEW_THROW_INPUT() << path << ": " << key << ": missing field";
  if (!node.isInt()) SINEW_THROW_INPUT() << path << ": " << key << ": expected an integer";
  return int(node);
}

std::vector<double> MatToVector(const cv::Mat& m) {
  std::vector<double> v;
  for (int r = 0; r < m.rows; ++r) {
    for (int c = 0; c < m.cols; ++c) v.push_back(m.at<double>(r, c));
  }
  return v;
}

bool AllZero(const std::vector<double>& v, size_t from) {
  for (size_t i = from; i < v.size(); ++i) {
    if (v[i] != 0.0) return false;
  }
  return true;
}

}  // namespace

Camera ReadOpenCvYaml(const std::string& path, const std::string& name) {
  const std::string text = ReadFileToString(path);
  cv::FileStorage fs;
  try {
    fs.open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
  } catch (const cv::Exception& e) {
    SINEW_THROW_INPUT() << path << ": not a valid OpenCV FileStorage YAML file (" << e.err << ")";
  }
  if (!fs.isOpened()) SINEW_THROW_INPUT() << path << ": not a valid OpenCV FileStorage YAML file";

  Camera cam;
  cam.name = name;
  if (cam.name.empty()) {
    const cv::FileNode n = fs["camera_name"];
    if (n.isString()) cam.name = std::string(n);
    if (cam.name.empty()) cam.name = std::filesystem::path(path).stem().string();
  }
  cam.width = ReadIntNode(fs, "image_width", path);
  cam.height = ReadIntNode(fs, "image_height", path);

  const cv::FileNode k_node = fs["camera_matrix"];
  if (k_node.empty() || k_node.isNone()) SINEW_THROW_INPUT() << path << ": camera_matrix: missing field";
  const cv::Mat K = ReadMatNode(k_node, path + ": camera_matrix");
  if (K.total() != 9) {
    SINEW_THROW_INPUT() << path << ": camera_matrix: expected a 3x3 matrix, got " << K.rows << "x"
                        << K.cols;
  }
  const cv::Mat K3 = K.reshape(1, 3);
  if (K3.at<double>(0, 1) != 0.0) {
    SINEW_THROW_INPUT() << path << ": camera_matrix: non-zero skew (element [0,1]) is not supported";
  }
  if (K3.at<double>(1, 0) != 0.0 || K3.at<double>(2, 0) != 0.0 || K3.at<double>(2, 1) != 0.0 ||
      K3.at<double>(2, 2) != 1.0) {
    SINEW_THROW_INPUT() << path << ": camera_matrix: expected [fx 0 cx; 0 fy cy; 0 0 1]";
  }
  cam.fx = K3.at<double>(0, 0);
  cam.fy = K3.at<double>(1, 1);
  cam.cx = K3.at<double>(0, 2);
  cam.cy = K3.at<double>(1, 2);

  std::vector<double> dist;
  const cv::FileNode d_node = fs["distortion_coefficients"];
  if (!d_node.empty() && !d_node.isNone()) {
    const cv::Mat D = ReadMatNode(d_node, path + ": distortion_coefficients");
    if (D.rows != 1 && D.cols != 1 && !D.empty()) {
      SINEW_THROW_INPUT() << path << ": distortion_coefficients: expected a 1xN or Nx1 matrix, got "
                          << D.rows << "x" << D.cols;
    }
    dist = MatToVector(D);
  }

  // Model: sinew's "model", else ROS-style "distortion_model", else inferred from the count.
  std::string model_name;
  const cv::FileNode m_node = fs["model"];
  const cv::FileNode ros_node = fs["distortion_model"];
  if (m_node.isString()) {
    model_name = std::string(m_node);
    try {
      cam.model = CameraModelFromString(model_name);
    } catch (const InputError&) {
      SINEW_THROW_INPUT() << path << ": model: expected pinhole, opencv, full_opencv or fisheye, got \""
                          << model_name << "\"";
    }
  } else if (ros_node.isString()) {
    model_name = std::string(ros_node);
    if (model_name == "plumb_bob" || model_name == "radtan") {
      cam.model = CameraModel::kOpenCV;
    } else if (model_name == "rational_polynomial") {
      cam.model = CameraModel::kFullOpenCV;
    } else if (model_name == "equidistant" || model_name == "fisheye") {
      cam.model = CameraModel::kFisheye;
    } else {
      SINEW_THROW_INPUT() << path << ": distortion_model: expected plumb_bob, rational_polynomial "
                          << "or equidistant, got \"" << model_name << "\"";
    }
  } else {
    const size_t n = dist.size();
    if (n == 0 || (AllZero(dist, 0) && n != 4 && n != 5 && n != 8)) {
      cam.model = CameraModel::kPinhole;
    } else if (n == 4 || n == 5) {
      cam.model = CameraModel::kOpenCV;
    } else if (n == 8 || ((n == 12 || n == 14) && AllZero(dist, 8))) {
      cam.model = AllZero(dist, 5) ? CameraModel::kOpenCV : CameraModel::kFullOpenCV;
    } else {
      SINEW_THROW_INPUT() << path << ": distortion_coefficients: " << n
                          << " coefficients with non-zero thin-prism/tilt terms (or an unknown "
                          << "count) are not supported; expected 0, 4, 5 or 8";
    }
  }
  // Fit the coefficients to the model: OpenCV pads missing ones with zeros, and trailing zeros
  // (thin prism, tilt, an all-zero list for pinhole) carry no information.
  const size_t expected = size_t(NumDistortionParams(cam.model));
  if (dist.size() < expected) {
    // OpenCV reads 4 coefficients as k1 k2 p1 p2 (k3 = 0), 5 as the plumb-bob model.
    const bool padded_ok =
        (cam.model == CameraModel::kOpenCV && dist.size() == 4) ||
        (cam.model == CameraModel::kFullOpenCV && (dist.size() == 4 || dist.size() == 5));
    if (!padded_ok) {
      SINEW_THROW_INPUT() << path << ": distortion_coefficients: model '" << ToString(cam.model)
                          << "' expects " << expected << " coefficients, got " << dist.size();
    }
    dist.resize(expected, 0.0);
  } else if (dist.size() > expected) {
    if (!AllZero(dist, expected)) {
      SINEW_THROW_INPUT() << path << ": distortion_coefficients: model '" << ToString(cam.model)
                          << "' expects " << expected << " coefficients, got " << dist.size()
                          << " with non-zero extra terms";
    }
    dist.resize(expected);
  }
  cam.distortion = dist;

  const cv::FileNode r_node = fs["rotation"];
  if (!r_node.empty() && !r_node.isNone()) {
    const cv::Mat R = ReadMatNode(r_node, path + ": rotation");
    if (R.total() == 9) {
      Eigen::Matrix3d r;
      for (int i = 0; i < 9; ++i) r(i / 3, i % 3) = R.reshape(1, 1).at<double>(0, i);
      cam.cam_from_rig.rotation = r;
    } else if (R.total() == 3) {
      const std::vector<double> v = MatToVector(R);
      cam.cam_from_rig.rotation = AxisAngleToRotation<double>(Eigen::Vector3d(v[0], v[1], v[2]));
    } else {
      SINEW_THROW_INPUT() << path << ": rotation: expected a 3x3 matrix or a 3-vector (axis-angle)";
    }
  }
  const cv::FileNode t_node = fs["translation"];
  if (!t_node.empty() && !t_node.isNone()) {
    const cv::Mat T = ReadMatNode(t_node, path + ": translation");
    if (T.total() != 3) SINEW_THROW_INPUT() << path << ": translation: expected 3 numbers (mm)";
    const std::vector<double> v = MatToVector(T);
    cam.cam_from_rig.translation = Eigen::Vector3d(v[0], v[1], v[2]);
  }
  CheckCameraFields(cam, path + ": camera '" + cam.name + "'");
  return cam;
}

void WriteOpenCvYaml(const std::string& path, const Camera& camera) {
  camera.Check();
  cv::FileStorage fs(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY |
                                 cv::FileStorage::FORMAT_YAML);
  fs << "camera_name" << camera.name;
  fs << "model" << ToString(camera.model);
  fs << "image_width" << camera.width;
  fs << "image_height" << camera.height;
  cv::Mat K = (cv::Mat_<double>(3, 3) << camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
  fs << "camera_matrix" << K;
  // Pinhole: five zeros, which any OpenCV reader takes as "no distortion".
  std::vector<double> d = camera.distortion;
  if (d.empty()) d.assign(5, 0.0);
  fs << "distortion_coefficients" << cv::Mat(d, true).reshape(1, 1);
  cv::Mat R(3, 3, CV_64F), T(3, 1, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) R.at<double>(r, c) = camera.cam_from_rig.rotation(r, c);
    T.at<double>(r, 0) = camera.cam_from_rig.translation[r];
  }
  fs << "rotation" << R;
  fs << "translation" << T;
  WriteFileAtomic(path, fs.releaseAndGetString());
}

}  // namespace sinew
