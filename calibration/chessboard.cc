#include "calibration/chessboard.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "core/error.h"
#include "core/file.h"
#include "core/media.h"

namespace sinew {
namespace {

// Intrinsics and board poses from one calibration run.
struct Fit {
  Camera camera;
  std::vector<Rigid3d> cam_from_board;
};

Rigid3d PoseFromRvecTvec(const cv::Vec3d& rvec, const cv::Vec3d& tvec) {
  return Rigid3d::FromAxisAngle(Eigen::Vector3d(rvec[0], rvec[1], rvec[2]),
                                Eigen::Vector3d(tvec[0], tvec[1], tvec[2]));
}

Fit RunCalibration(const ChessboardOptions& options,
                   const cv::Size& size,
                   const std::vector<std::vector<Eigen::Vector2d>>& corners) {
  const std::vector<Eigen::Vector3d> board = ChessboardObjectPoints(options);
  std::vector<std::vector<cv::Point3d>> object_points(corners.size());
  std::vector<std::vector<cv::Point2d>> image_points(corners.size());
  for (size_t v = 0; v < corners.size(); ++v) {
    for (size_t k = 0; k < board.size(); ++k) {
      object_points[v].emplace_back(board[k].x(), board[k].y(), board[k].z());
      image_points[v].emplace_back(corners[v][k].x(), corners[v][k].y());
    }
  }
  Fit fit;
  Camera& cam = fit.camera;
  cam.name = options.camera_name;
  cam.model = options.model;
  cam.width = size.width;
  cam.height = size.height;
  std::vector<cv::Vec3d> rvecs, tvecs;
  // cv::calibrateCamera's default criteria (30 iterations, DBL_EPSILON), as OpenCV's
  // calibration sample runs it.
  const cv::TermCriteria criteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 30, DBL_EPSILON);
  try {
    if (options.model == CameraModel::kFisheye) {
      cv::Matx33d K;
      cv::Vec4d D;
      int flags = cv::fisheye::CALIB_RECOMPUTE_EXTRINSIC | cv::fisheye::CALIB_FIX_SKEW;
      if (options.fix_principal_point) flags |= cv::fisheye::CALIB_FIX_PRINCIPAL_POINT;
      if (options.fix_k3) flags |= cv::fisheye::CALIB_FIX_K3;
      cv::fisheye::calibrate(object_points, image_points, size, K, D, rvecs, tvecs, flags,
                             criteria);
      cam.fx = K(0, 0);
      cam.fy = K(1, 1);
      cam.cx = K(0, 2);
      cam.cy = K(1, 2);
      cam.distortion = {D[0], D[1], D[2], D[3]};
    } else {
      // calibrateCamera wants float points.
      std::vector<std::vector<cv::Point3f>> object_f(object_points.size());
      std::vector<std::vector<cv::Point2f>> image_f(image_points.size());
      for (size_t v = 0; v < object_points.size(); ++v) {
        for (size_t k = 0; k < object_points[v].size(); ++k) {
          object_f[v].emplace_back(object_points[v][k]);
          image_f[v].emplace_back(image_points[v][k]);
        }
      }
      int flags = 0;
      if (options.model == CameraModel::kPinhole) {
        flags =
            cv::CALIB_ZERO_TANGENT_DIST | cv::CALIB_FIX_K1 | cv::CALIB_FIX_K2 | cv::CALIB_FIX_K3;
      } else if (options.model == CameraModel::kFullOpenCV) {
        flags = cv::CALIB_RATIONAL_MODEL;
      }
      if (options.fix_principal_point) flags |= cv::CALIB_FIX_PRINCIPAL_POINT;
      if (options.fix_aspect_ratio) flags |= cv::CALIB_FIX_ASPECT_RATIO;
      if (options.zero_tangent) flags |= cv::CALIB_ZERO_TANGENT_DIST;
      if (options.fix_k3) flags |= cv::CALIB_FIX_K3;
      cv::Mat K = cv::Mat::eye(3, 3, CV_64F);
      cv::Mat D = cv::Mat::zeros(options.model == CameraModel::kFullOpenCV ? 8 : 5, 1, CV_64F);
      std::vector<cv::Mat> rmats, tmats;
      cv::calibrateCamera(object_f, image_f, size, K, D, rmats, tmats, flags, criteria);
      cam.fx = K.at<double>(0, 0);
      cam.fy = K.at<double>(1, 1);
      cam.cx = K.at<double>(0, 2);
      cam.cy = K.at<double>(1, 2);
      const int nd = NumDistortionParams(options.model);
      cam.distortion.clear();
      for (int i = 0; i < nd; ++i) cam.distortion.push_back(D.at<double>(i));
      for (size_t v = 0; v < rmats.size(); ++v) {
        rvecs.emplace_back(rmats[v].at<double>(0), rmats[v].at<double>(1), rmats[v].at<double>(2));
        tvecs.emplace_back(tmats[v].at<double>(0), tmats[v].at<double>(1), tmats[v].at<double>(2));
      }
    }
  } catch (const cv::Exception& e) {
    SINEW_THROW_INPUT() << "chessboard calibration of " << corners.size()
                        << " views failed in OpenCV (" << e.err
                        << "); the views may be too few or too similar";
  }
  for (size_t v = 0; v < rvecs.size(); ++v) {
    fit.cam_from_board.push_back(PoseFromRvecTvec(rvecs[v], tvecs[v]));
  }
  return fit;
}

// Sum of squared reprojection errors of one view (px^2), with sinew's projection.
double SquaredError(const Camera& camera,
                    const Rigid3d& cam_from_board,
                    const std::vector<Eigen::Vector3d>& board,
                    const std::vector<Eigen::Vector2d>& corners) {
  double sum = 0;
  for (size_t k = 0; k < board.size(); ++k) {
    Eigen::Vector2d pixel;
    if (!camera.ProjectFromCamera(cam_from_board * board[k], &pixel)) return INFINITY;
    sum += (pixel - corners[k]).squaredNorm();
  }
  return sum;
}

}  // namespace

void ChessboardOptions::Check() const {
  if (inner_corners_x < 2) {
    SINEW_THROW_INPUT() << "chessboard options: inner_corners_x: expected at least 2, got "
                        << inner_corners_x;
  }
  if (inner_corners_y < 2) {
    SINEW_THROW_INPUT() << "chessboard options: inner_corners_y: expected at least 2, got "
                        << inner_corners_y;
  }
  if (!std::isfinite(square_size_mm) || square_size_mm <= 0) {
    SINEW_THROW_INPUT() << "chessboard options: square_size_mm: expected a positive length, got "
                        << square_size_mm;
  }
  if (camera_name.empty() || camera_name.find_first_of("/\\") != std::string::npos) {
    SINEW_THROW_INPUT() << "chessboard options: camera_name: expected a non-empty name without "
                        << "'/' or '\\', got '" << camera_name << "'";
  }
  if (subpix_half_window_px < 1) {
    SINEW_THROW_INPUT() << "chessboard options: subpix_half_window_px: expected at least 1, got "
                        << subpix_half_window_px;
  }
  if (model == CameraModel::kFisheye && (fix_aspect_ratio || zero_tangent)) {
    SINEW_THROW_INPUT()
        << "chessboard options: " << (fix_aspect_ratio ? "fix_aspect_ratio" : "zero_tangent")
        << ": not available for the fisheye model (cv::fisheye::calibrate has no such flag)";
  }
  if (!(outlier_rms_factor > 1)) {
    SINEW_THROW_INPUT() << "chessboard options: outlier_rms_factor: expected a number > 1, got "
                        << outlier_rms_factor;
  }
  if (!(max_view_rms_px >= 0)) {
    SINEW_THROW_INPUT() << "chessboard options: max_view_rms_px: expected a number >= 0 (0: keep "
                        << "every view), got " << max_view_rms_px;
  }
  if (min_views < 1) {
    SINEW_THROW_INPUT() << "chessboard options: min_views: expected at least 1, got " << min_views;
  }
}

void SetChessboardFlags(const std::string& flags, ChessboardOptions* options) {
  size_t start = 0;
  while (start < flags.size()) {
    size_t end = flags.find(',', start);
    if (end == std::string::npos) end = flags.size();
    const std::string flag = flags.substr(start, end - start);
    start = end + 1;
    if (flag == "fix-principal-point") {
      options->fix_principal_point = true;
    } else if (flag == "fix-aspect-ratio") {
      options->fix_aspect_ratio = true;
    } else if (flag == "zero-tangent") {
      options->zero_tangent = true;
    } else if (flag == "fix-k3") {
      options->fix_k3 = true;
    } else if (flag == "rational-model") {
      if (options->model == CameraModel::kOpenCV) options->model = CameraModel::kFullOpenCV;
      if (options->model != CameraModel::kFullOpenCV) {
        SINEW_THROW_INPUT() << "calibration flag rational-model: selects the full_opencv model "
                            << "(CALIB_RATIONAL_MODEL), but the model is "
                            << ToString(options->model);
      }
    } else {
      SINEW_THROW_INPUT() << "calibration flag '" << flag << "': expected fix-principal-point, "
                          << "fix-aspect-ratio, zero-tangent, fix-k3 or rational-model "
                          << "(comma-separated)";
    }
  }
}

std::string ChessboardFlagsToString(const ChessboardOptions& options) {
  std::string out;
  const auto add = [&](bool on, const char* name) {
    if (on) out += (out.empty() ? "" : ",") + std::string(name);
  };
  add(options.fix_principal_point, "fix-principal-point");
  add(options.fix_aspect_ratio, "fix-aspect-ratio");
  add(options.zero_tangent, "zero-tangent");
  add(options.fix_k3, "fix-k3");
  add(options.model == CameraModel::kFullOpenCV, "rational-model");
  return out;
}

Json ChessboardReportJson(const ChessboardOptions& options, const ChessboardResult& result) {
  Json j;
  const Camera& c = result.camera;
  j["camera"] = c.name;
  j["model"] = ToString(c.model);
  j["width"] = c.width;
  j["height"] = c.height;
  j["fx"] = c.fx;
  j["fy"] = c.fy;
  j["cx"] = c.cx;
  j["cy"] = c.cy;
  j["distortion"] = c.distortion;
  j["corner_window_half_px"] = options.subpix_half_window_px;
  j["flags"] = ChessboardFlagsToString(options);
  // null: no view rejection (every found view kept).
  j["max_view_rms_px"] =
      options.max_view_rms_px > 0 ? Json(options.max_view_rms_px) : Json(nullptr);
  j["outlier_rms_factor"] = options.outlier_rms_factor;
  j["rms_px"] = result.rms_px;
  j["median_view_rms_px"] = result.median_view_rms_px;
  j["num_images"] = result.views.size();
  j["num_accepted"] = result.num_accepted;
  Json views = Json::array(), outliers = Json::array();
  for (const ChessboardView& v : result.views) {
    Json view;
    view["image"] = v.image_path;
    view["found"] = v.found;
    view["accepted"] = v.accepted;
    view["rejection"] = v.accepted ? Json(nullptr) : Json(v.rejection);
    view["rms_px"] = v.has_rms ? Json(v.rms_px) : Json(nullptr);
    view["outlier"] = v.outlier;
    views.push_back(view);
    if (v.outlier) outliers.push_back(v.image_path);
  }
  j["views"] = views;
  j["outliers"] = outliers;
  return j;
}

std::vector<Eigen::Vector3d> ChessboardObjectPoints(const ChessboardOptions& options) {
  std::vector<Eigen::Vector3d> points;
  for (int j = 0; j < options.inner_corners_y; ++j) {
    for (int i = 0; i < options.inner_corners_x; ++i) {
      points.emplace_back(i * options.square_size_mm, j * options.square_size_mm, 0.0);
    }
  }
  return points;
}

bool DetectChessboard(const ChessboardOptions& options,
                      const cv::Mat& gray,
                      std::vector<Eigen::Vector2d>* corners_px) {
  SINEW_CHECK(gray.type() == CV_8UC1) << "DetectChessboard expects an 8-bit grayscale image";
  corners_px->clear();
  const cv::Size pattern(options.inner_corners_x, options.inner_corners_y);
  std::vector<cv::Point2f> corners;
  const bool found = cv::findChessboardCorners(
      gray, pattern, corners, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
  if (!found || int(corners.size()) != pattern.area()) return false;
  // As OpenCV's calibration sample refines them: winSize (w, w), no dead zone, 30 iterations or
  // a move below 1e-4 px.
  const int w = options.subpix_half_window_px;
  cv::cornerSubPix(gray, corners, cv::Size(w, w), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 1e-4));
  for (const cv::Point2f& p : corners) corners_px->emplace_back(p.x, p.y);
  return true;
}

ChessboardResult CalibrateChessboard(const ChessboardOptions& options,
                                     const std::vector<std::string>& image_paths) {
  options.Check();
  ChessboardResult result;
  result.views.resize(image_paths.size());
  cv::Size size(0, 0);
  for (size_t v = 0; v < image_paths.size(); ++v) {
    ChessboardView& view = result.views[v];
    view.image_path = image_paths[v];
    // Checked first so OpenCV does not log its own warning for a missing file.
    if (!FileExists(image_paths[v])) {
      view.rejection = "cannot read image (no such file)";
      continue;
    }
    const cv::Mat gray = media::ReadImage(image_paths[v], cv::IMREAD_GRAYSCALE);
    if (gray.empty()) {
      view.rejection = "cannot read image";
      continue;
    }
    if (size.area() == 0) size = gray.size();
    if (gray.size() != size) {
      std::ostringstream why;
      why << "image size " << gray.cols << "x" << gray.rows << " differs from the first image's "
          << size.width << "x" << size.height;
      view.rejection = why.str();
      continue;
    }
    view.found = DetectChessboard(options, gray, &view.corners_px);
    view.accepted = view.found;
    if (!view.found) view.rejection = "chessboard not found";
  }

  const std::vector<Eigen::Vector3d> board = ChessboardObjectPoints(options);
  const auto fail = [&](const std::string& what) {
    std::ostringstream message;
    message << "chessboard calibration: " << what << " (min_views = " << options.min_views
            << "); views:";
    for (const ChessboardView& view : result.views) {
      message << "\n  " << view.image_path << ": " << (view.accepted ? "accepted" : view.rejection);
    }
    SINEW_THROW_INPUT() << message.str();
  };
  // Calibrate, reject views over the RMS threshold, repeat until none is rejected.
  for (int round = 0;; ++round) {
    std::vector<int> used;
    std::vector<std::vector<Eigen::Vector2d>> corners;
    for (size_t v = 0; v < result.views.size(); ++v) {
      if (result.views[v].accepted) {
        used.push_back(int(v));
        corners.push_back(result.views[v].corners_px);
      }
    }
    if (int(used.size()) < options.min_views) {
      fail("only " + std::to_string(used.size()) + " usable views");
    }
    const Fit fit = RunCalibration(options, size, corners);
    result.camera = fit.camera;
    double total = 0;
    int rejected = 0;
    for (size_t u = 0; u < used.size(); ++u) {
      ChessboardView& view = result.views[used[u]];
      const double sq = SquaredError(fit.camera, fit.cam_from_board[u], board, view.corners_px);
      view.rms_px = std::sqrt(sq / board.size());
      view.has_rms = true;
      view.cam_from_board = fit.cam_from_board[u];
      total += sq;
      if (options.max_view_rms_px > 0 && !(view.rms_px <= options.max_view_rms_px)) {
        std::ostringstream why;
        why << "reprojection RMS " << view.rms_px << " px > max_view_rms_px "
            << options.max_view_rms_px << " (calibration round " << round + 1 << ")";
        view.rejection = why.str();
        view.accepted = false;
        view.cam_from_board = Rigid3d();
        ++rejected;
      }
    }
    if (rejected == 0) {
      result.num_accepted = int(used.size());
      result.rms_px = std::sqrt(total / (used.size() * board.size()));
      break;
    }
  }
  // Outliers: accepted views far above the typical view.
  std::vector<double> view_rms;
  for (const ChessboardView& view : result.views) {
    if (view.accepted) view_rms.push_back(view.rms_px);
  }
  std::sort(view_rms.begin(), view_rms.end());
  const size_t n = view_rms.size();
  result.median_view_rms_px =
      n % 2 ? view_rms[n / 2] : 0.5 * (view_rms[n / 2 - 1] + view_rms[n / 2]);
  for (ChessboardView& view : result.views) {
    view.outlier =
        view.accepted && view.rms_px > options.outlier_rms_factor * result.median_view_rms_px;
    result.num_outliers += view.outlier;
  }
  result.camera.Check();
  return result;
}

}  // namespace sinew
