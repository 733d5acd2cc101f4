#include "calibration/chessboard.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/media.h"
#include "core/random.h"
#include "core/file.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

using testing::ErrorOf;

Camera TrueCamera(CameraModel model) {
  Camera c;
  c.name = "true";
  c.model = model;
  c.width = 640;
  c.height = 480;
  c.fx = 560;
  c.fy = 555;
  c.cx = 322.5;
  c.cy = 238.7;
  if (model == CameraModel::kOpenCV) c.distortion = {-0.25, 0.08, 5e-4, -3e-4, -0.01};
  if (model == CameraModel::kFisheye) c.distortion = {0.04, -0.01, 0.002, -0.0004};
  return c;
}

// Renders chessboard views through `camera` exactly (distortion included): each of 3x3 samples per
// pixel is unprojected to a ray and intersected with the board plane. Board: options' inner
// corners, one square of white margin, on a darker background; light blur and noise.
class BoardRenderer {
 public:
  BoardRenderer(const Camera& camera, const ChessboardOptions& options)
      : camera_(camera), options_(options) {
    for (int y = 0; y < camera.height; ++y) {
      for (int x = 0; x < camera.width; ++x) {
        for (int sy = 0; sy < kSamples; ++sy) {
          for (int sx = 0; sx < kSamples; ++sx) {
            const Eigen::Vector2d pixel(x - 0.5 + (sx + 0.5) / kSamples,
                                        y - 0.5 + (sy + 0.5) / kSamples);
            rays_.push_back(camera.Unproject(pixel));
          }
        }
      }
    }
  }

  cv::Mat Render(const Rigid3d& cam_from_board, Random* random) const {
    const double sq = options_.square_size_mm;
    const int nx = options_.inner_corners_x, ny = options_.inner_corners_y;
    const Eigen::Matrix3d Rt = cam_from_board.rotation.transpose();
    const Eigen::Vector3d normal = cam_from_board.rotation.col(2);
    const double offset = normal.dot(cam_from_board.translation);
    cv::Mat image(camera_.height, camera_.width, CV_32F);
    size_t k = 0;
    for (int y = 0; y < camera_.height; ++y) {
      for (int x = 0; x < camera_.width; ++x) {
        double sum = 0;
        for (int s = 0; s < kSamples * kSamples; ++s, ++k) {
          const Eigen::Vector3d& ray = rays_[k];
          const double depth = offset / normal.dot(ray);
          double value = 90;  // background
          if (depth > 0) {
            const Eigen::Vector3d in_board = Rt * (depth * ray - cam_from_board.translation);
            const double u = in_board.x() / sq, v = in_board.y() / sq;
            if (u >= -2 && u < nx + 1 && v >= -2 && v < ny + 1) value = 225;  // white margin
            if (u >= -1 && u < nx && v >= -1 && v < ny) {
              const int parity = (int(std::floor(u)) + int(std::floor(v))) & 1;
              value = parity == 0 ? 25 : 225;
            }
          }
          sum += value;
        }
        image.at<float>(y, x) = float(sum / (kSamples * kSamples));
      }
    }
    cv::GaussianBlur(image, image, cv::Size(0, 0), 0.7);
    cv::Mat out(image.size(), CV_8U);
    for (int y = 0; y < image.rows; ++y) {
      for (int x = 0; x < image.cols; ++x) {
        out.at<uint8_t>(y, x) =
            cv::saturate_cast<uint8_t>(image.at<float>(y, x) + random->Normal(0, 1.5));
      }
    }
    return out;
  }

 private:
  static constexpr int kSamples = 3;
  Camera camera_;
  ChessboardOptions options_;
  std::vector<Eigen::Vector3d> rays_;
};

// Varied board poses, fully in view: depth 330-420 mm, tilts up to ~35 degrees.
std::vector<Rigid3d> BoardPoses(const ChessboardOptions& options, int count, uint64_t seed) {
  Random random(seed);
  const Eigen::Vector3d center((options.inner_corners_x - 1) * options.square_size_mm / 2,
                               (options.inner_corners_y - 1) * options.square_size_mm / 2, 0);
  std::vector<Rigid3d> poses;
  for (int i = 0; i < count; ++i) {
    const Eigen::Vector3d aa(random.Uniform(-0.6, 0.6), random.Uniform(-0.6, 0.6),
                             random.Uniform(-0.3, 0.3));
    const Eigen::Matrix3d R = AxisAngleToRotation<double>(aa);
    const Eigen::Vector3d at(random.Uniform(-45, 45), random.Uniform(-30, 30),
                             random.Uniform(330, 420));
    poses.emplace_back(R, at - R * center);
  }
  return poses;
}

// Largest pixel disagreement between two cameras where the views have data: the truth's ray
// through every detected corner, projected with the estimate. (Outside the boards' coverage, e.g.
// in the image corners, distortion is extrapolated and may differ by many pixels.)
double MaxPixelDisagreement(const Camera& truth, const Camera& estimate,
                            const ChessboardResult& result) {
  double worst = 0;
  for (const ChessboardView& view : result.views) {
    for (const Eigen::Vector2d& corner : view.corners_px) {
      Eigen::Vector2d pixel;
      EXPECT_TRUE(estimate.ProjectFromCamera(truth.Unproject(corner), &pixel));
      worst = std::max(worst, (pixel - corner).norm());
    }
  }
  return worst;
}

ChessboardOptions SmallBoard() {
  ChessboardOptions options;
  options.inner_corners_x = 9;
  options.inner_corners_y = 6;
  options.square_size_mm = 20;
  return options;
}

std::vector<std::string> RenderViews(const Camera& truth,
                                     const ChessboardOptions& options,
                                     int count,
                                     const testing::TempDir& tmp) {
  const BoardRenderer renderer(truth, options);
  Random random(5);
  std::vector<std::string> paths;
  int i = 0;
  for (const Rigid3d& pose : BoardPoses(options, count, 17)) {
    paths.push_back(tmp.File("view" + std::to_string(i++) + ".png"));
    media::WriteImage(paths.back(), renderer.Render(pose, &random));
  }
  return paths;
}

TEST(Chessboard, Nominal) {
  testing::TempDir tmp;
  const Camera truth = TrueCamera(CameraModel::kOpenCV);
  ChessboardOptions options = SmallBoard();
  options.camera_name = "left";
  const std::vector<std::string> paths = RenderViews(truth, options, 12, tmp);
  const ChessboardResult result = CalibrateChessboard(options, paths);
  EXPECT_EQ(result.num_accepted, 12);
  ASSERT_EQ(result.views.size(), 12u);
  for (const ChessboardView& view : result.views) {
    EXPECT_TRUE(view.found) << view.image_path;
    EXPECT_TRUE(view.accepted) << view.image_path << ": " << view.rejection;
    EXPECT_EQ(view.corners_px.size(), 54u);
    EXPECT_LT(view.rms_px, 0.2);
  }
  EXPECT_LT(result.rms_px, 0.15);
  const Camera& cam = result.camera;
  std::printf("[ measured ] rendered views: RMS %.3f px, fx %+.3f fy %+.3f cx %+.3f cy %+.3f px, "
              "k1 %+.4f from the truth, max pixel disagreement %.3f px\n",
              result.rms_px, cam.fx - truth.fx, cam.fy - truth.fy, cam.cx - truth.cx,
              cam.cy - truth.cy, cam.distortion[0] - truth.distortion[0],
              MaxPixelDisagreement(truth, cam, result));
  EXPECT_EQ(cam.name, "left");
  EXPECT_EQ(cam.model, CameraModel::kOpenCV);
  EXPECT_EQ(cam.width, 640);
  EXPECT_EQ(cam.height, 480);
  EXPECT_NEAR(cam.fx, truth.fx, 0.005 * truth.fx);
  EXPECT_NEAR(cam.fy, truth.fy, 0.005 * truth.fy);
  EXPECT_NEAR(cam.cx, truth.cx, 1.0);
  EXPECT_NEAR(cam.cy, truth.cy, 1.0);
  // k2 and k3 trade off against each other over the boards' coverage; k1 is well determined.
  EXPECT_NEAR(cam.distortion[0], truth.distortion[0], 0.02);
  // The principal point is determined to ~0.5 px by 12 views (the rest is absorbed by the board
  // rotations), and this map-to-map check sees that offset in full.
  EXPECT_LT(MaxPixelDisagreement(truth, cam, result), 1.0);
  // The recovered board poses agree with the rendered ones (up to the board's symmetry, none here).
  const std::vector<Rigid3d> poses = BoardPoses(options, 12, 17);
  for (size_t v = 0; v < poses.size(); ++v) {
    EXPECT_LT((result.views[v].cam_from_board.translation - poses[v].translation).norm(), 3.0);
    EXPECT_LT(RotationAngleBetween(result.views[v].cam_from_board.rotation, poses[v].rotation),
              0.01);
  }
}

TEST(Chessboard, FisheyeRecoversTheLens) {
  testing::TempDir tmp;
  const Camera truth = TrueCamera(CameraModel::kFisheye);
  ChessboardOptions options = SmallBoard();
  options.model = CameraModel::kFisheye;
  const ChessboardResult result = CalibrateChessboard(options, RenderViews(truth, options, 10, tmp));
  EXPECT_EQ(result.num_accepted, 10);
  EXPECT_EQ(result.camera.model, CameraModel::kFisheye);
  EXPECT_EQ(result.camera.distortion.size(), 4u);
  EXPECT_LT(result.rms_px, 0.15);
  EXPECT_NEAR(result.camera.fx, truth.fx, 0.005 * truth.fx);
  EXPECT_NEAR(result.camera.cx, truth.cx, 1.0);
  EXPECT_NEAR(result.camera.cy, truth.cy, 1.0);
  EXPECT_LT(MaxPixelDisagreement(truth, result.camera, result), 1.0);
}

TEST(Chessboard, RejectsViewsWithAReason) {
  testing::TempDir tmp;
  const Camera truth = TrueCamera(CameraModel::kOpenCV);
  const ChessboardOptions options = SmallBoard();
  std::vector<std::string> paths = RenderViews(truth, options, 6, tmp);
  media::WriteImage(tmp.File("blank.png"), cv::Mat(480, 640, CV_8U, cv::Scalar(128)));
  media::WriteImage(tmp.File("small.png"), cv::Mat(240, 320, CV_8U, cv::Scalar(128)));
  paths.insert(paths.begin() + 2, tmp.File("blank.png"));
  paths.push_back(tmp.File("small.png"));
  paths.push_back(tmp.File("missing.png"));
  const ChessboardResult result = CalibrateChessboard(options, paths);
  EXPECT_EQ(result.num_accepted, 6);
  ASSERT_EQ(result.views.size(), 9u);
  EXPECT_FALSE(result.views[2].accepted);
  EXPECT_EQ(result.views[2].rejection, "chessboard not found");
  EXPECT_FALSE(result.views[7].accepted);
  EXPECT_EQ(result.views[7].rejection, "image size 320x240 differs from the first image's 640x480");
  EXPECT_EQ(result.views[8].rejection, "cannot read image (no such file)");
  EXPECT_TRUE(result.views[0].accepted);
  EXPECT_TRUE(result.views[0].rejection.empty());
  EXPECT_LT(MaxPixelDisagreement(truth, result.camera, result), 1.0);

  // A threshold no view can meet: every view rejected by RMS, then too few views.
  ChessboardOptions strict = options;
  strict.max_view_rms_px = 1e-6;
  const std::string error = ErrorOf([&] { CalibrateChessboard(strict, paths); });
  EXPECT_NE(error.find("only 0 usable views"), std::string::npos) << error;
  EXPECT_NE(error.find("reprojection RMS"), std::string::npos) << error;
  EXPECT_NE(error.find("blank.png: chessboard not found"), std::string::npos) << error;
}

TEST(Chessboard, TooFewViews) {
  const ChessboardOptions options = SmallBoard();
  const std::string error = ErrorOf([&] { CalibrateChessboard(options, {"/nonexistent/a.png"}); });
  EXPECT_NE(error.find("only 0 usable views (min_views = 3)"), std::string::npos) << error;
  EXPECT_NE(error.find("/nonexistent/a.png: cannot read image (no such file)"), std::string::npos) << error;
}

TEST(Chessboard, OptionsCheckNamesTheField) {
  ChessboardOptions good;
  good.Check();
  const auto error_with = [&](const std::function<void(ChessboardOptions*)>& edit) {
    ChessboardOptions o = good;
    edit(&o);
    return ErrorOf([&] { o.Check(); });
  };
  EXPECT_NE(error_with([](ChessboardOptions* o) { o->inner_corners_x = 1; }).find("inner_corners_x"),
            std::string::npos);
  EXPECT_NE(error_with([](ChessboardOptions* o) { o->inner_corners_y = 0; }).find("inner_corners_y"),
            std::string::npos);
  EXPECT_NE(error_with([](ChessboardOptions* o) { o->square_size_mm = 0; }).find("square_size_mm"),
            std::string::npos);
  EXPECT_NE(error_with([](ChessboardOptions* o) { o->square_size_mm = NAN; }).find("square_size_mm"),
            std::string::npos);
  EXPECT_NE(error_with([](ChessboardOptions* o) { o->camera_name = ""; }).find("camera_name"),
            std::string::npos);
  EXPECT_NE(error_with([](ChessboardOptions* o) { o->subpix_half_window_px = 0; })
                .find("subpix_half_window_px"),
            std::string::npos);
  EXPECT_NE(error_with([](ChessboardOptions* o) { o->max_view_rms_px = -1; }).find("max_view_rms_px"),
            std::string::npos);
  EXPECT_NE(error_with([](ChessboardOptions* o) { o->min_views = 0; }).find("min_views"),
            std::string::npos);
  // CalibrateChessboard checks its options first.
  ChessboardOptions bad = good;
  bad.square_size_mm = -2;
  EXPECT_NE(ErrorOf([&] { CalibrateChessboard(bad, {}); }).find("square_size_mm"), std::string::npos);
}

TEST(Chessboard, ObjectPointsOrder) {
  ChessboardOptions options = SmallBoard();
  const std::vector<Eigen::Vector3d> points = ChessboardObjectPoints(options);
  ASSERT_EQ(points.size(), 54u);
  EXPECT_EQ(points[0], Eigen::Vector3d(0, 0, 0));
  EXPECT_EQ(points[1], Eigen::Vector3d(20, 0, 0));
  EXPECT_EQ(points[9], Eigen::Vector3d(0, 20, 0));
  EXPECT_EQ(points[53], Eigen::Vector3d(160, 100, 0));
}

// OpenCV's calibration sample (samples/cpp/calibration.cpp) as it runs on its own photos, for a
// reference: findChessboardCorners (adaptive threshold, fast check, normalised image),
// cornerSubPix with winSize (11, 11), no dead zone, 30 iterations or 1e-4 px, then
// cv::calibrateCamera with its default criteria and the given flags.
struct OpenCvCalibration {
  double rms = 0;
  cv::Mat K, D;
  std::vector<std::vector<cv::Point2f>> corners;  // per photo where the board was found
};

OpenCvCalibration CalibrateAsOpenCvSample(const std::vector<std::string>& paths, int flags) {
  OpenCvCalibration out;
  std::vector<std::vector<cv::Point3f>> object;
  cv::Size size;
  for (const std::string& path : paths) {
    const cv::Mat gray = media::ReadImage(path, cv::IMREAD_GRAYSCALE);
    size = gray.size();
    std::vector<cv::Point2f> corners;
    if (!cv::findChessboardCorners(gray, cv::Size(9, 6), corners,
                                   cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_FAST_CHECK |
                                       cv::CALIB_CB_NORMALIZE_IMAGE)) {
      continue;
    }
    cv::cornerSubPix(gray, corners, cv::Size(11, 11), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 1e-4));
    out.corners.push_back(corners);
    object.emplace_back();
    for (int j = 0; j < 6; ++j) {
      for (int i = 0; i < 9; ++i) object.back().emplace_back(25.f * i, 25.f * j, 0.f);
    }
  }
  std::vector<cv::Mat> rvecs, tvecs;
  out.K = cv::Mat::eye(3, 3, CV_64F);
  out.D = cv::Mat::zeros(flags & cv::CALIB_RATIONAL_MODEL ? 8 : 5, 1, CV_64F);
  out.rms = cv::calibrateCamera(object, out.corners, size, out.K, out.D, rvecs, tvecs, flags);
  return out;
}

std::vector<std::string> OpenCvSamplePhotos() {
  const std::string dir = "/usr/share/doc/opencv-doc/examples/data";
  std::vector<std::string> paths;
  for (int i = 1; i <= 14; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "/left%02d.jpg", i);
    if (std::ifstream(dir + name)) paths.push_back(dir + name);
  }
  return paths;
}

// sinew's chessboard calibration agrees with OpenCV's calibration sample on OpenCV's own photos
// (Debian opencv-doc, left01..left14.jpg, 13 photos, 9x6): the same corners, RMS within 1 %,
// fx, fy, cx, cy within 0.5 %, k1 within 5 %, by default and with each flag. Measured numbers are
// printed and written into docs/calibration.md.
TEST(Chessboard, OpenCvSamplePhotosMatchOpenCvCalibration) {
  const std::vector<std::string> paths = OpenCvSamplePhotos();
  if (paths.empty()) GTEST_SKIP() << "OpenCV sample photos absent (apt-get install opencv-doc)";
  struct Case {
    const char* flags;
    int cv_flags;
  };
  const Case cases[] = {
      {"", 0},
      {"fix-principal-point", cv::CALIB_FIX_PRINCIPAL_POINT},
      {"zero-tangent", cv::CALIB_ZERO_TANGENT_DIST},
      {"fix-aspect-ratio", cv::CALIB_FIX_ASPECT_RATIO},
      {"rational-model", cv::CALIB_RATIONAL_MODEL},
      {"fix-principal-point,zero-tangent,rational-model",
       cv::CALIB_FIX_PRINCIPAL_POINT | cv::CALIB_ZERO_TANGENT_DIST | cv::CALIB_RATIONAL_MODEL},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(std::string("flags '") + c.flags + "'");
    ChessboardOptions options;  // defaults: 9x6, corner window 11, model opencv
    options.square_size_mm = 25;
    SetChessboardFlags(c.flags, &options);
    const ChessboardResult result = CalibrateChessboard(options, paths);
    const OpenCvCalibration cv_result = CalibrateAsOpenCvSample(paths, c.cv_flags);
    for (const ChessboardView& view : result.views) {
      EXPECT_TRUE(view.accepted) << view.image_path << ": " << view.rejection;
    }
    ASSERT_EQ(result.num_accepted, int(cv_result.corners.size()));
    EXPECT_EQ(result.num_accepted, 13);
    double corner_difference = 0;
    int v = 0;
    for (const ChessboardView& view : result.views) {
      if (!view.accepted) continue;
      for (size_t k = 0; k < view.corners_px.size(); ++k) {
        const cv::Point2f& p = cv_result.corners[v][k];
        corner_difference =
            std::max(corner_difference, (view.corners_px[k] - Eigen::Vector2d(p.x, p.y)).norm());
      }
      ++v;
    }
    EXPECT_LT(corner_difference, 1e-4);
    const Camera& cam = result.camera;
    const double fx = cv_result.K.at<double>(0, 0), fy = cv_result.K.at<double>(1, 1);
    const double cx = cv_result.K.at<double>(0, 2), cy = cv_result.K.at<double>(1, 2);
    const double k1 = cv_result.D.at<double>(0);
    std::printf(
        "[ measured ] flags '%s': sinew RMS %.4f px fx %.3f fy %.3f cx %.3f cy %.3f k1 %.5f; "
        "OpenCV RMS %.4f fx %.3f fy %.3f cx %.3f cy %.3f k1 %.5f; corners within %.1g px\n",
        c.flags, result.rms_px, cam.fx, cam.fy, cam.cx, cam.cy, cam.distortion[0], cv_result.rms,
        fx, fy, cx, cy, k1, corner_difference);
    EXPECT_NEAR(result.rms_px, cv_result.rms, 0.01 * cv_result.rms);
    EXPECT_NEAR(cam.fx, fx, 0.005 * fx);
    EXPECT_NEAR(cam.fy, fy, 0.005 * fy);
    EXPECT_NEAR(cam.cx, cx, 0.005 * cx);
    EXPECT_NEAR(cam.cy, cy, 0.005 * cy);
    EXPECT_NEAR(cam.distortion[0], k1, 0.05 * std::fabs(k1));
    EXPECT_EQ(cam.model, c.cv_flags & cv::CALIB_RATIONAL_MODEL ? CameraModel::kFullOpenCV
                                                               : CameraModel::kOpenCV);
    if (c.cv_flags & cv::CALIB_FIX_PRINCIPAL_POINT) {
      EXPECT_EQ(cam.cx, 319.5);  // the image centre, (640 - 1) / 2
      EXPECT_EQ(cam.cy, 239.5);
    }
    if (c.cv_flags & cv::CALIB_ZERO_TANGENT_DIST) {
      EXPECT_EQ(cam.distortion[2], 0.0);
      EXPECT_EQ(cam.distortion[3], 0.0);
    }
    if (c.cv_flags & cv::CALIB_FIX_ASPECT_RATIO) {
      EXPECT_EQ(cam.fx, cam.fy);
      // OpenCV's published result for these photos, calibrated with a fixed aspect ratio
      // (left_intrinsics.yml: fx = fy = 535.9, cx 342.3, cy 235.6, RMS 0.39 px).
      EXPECT_NEAR(cam.fx, 535.9, 0.005 * 535.9);
      EXPECT_NEAR(cam.cx, 342.3, 0.005 * 342.3);
      EXPECT_NEAR(cam.cy, 235.6, 0.005 * 235.6);
    }
    // The per-image report: every view has an RMS; none is an outlier by default on these photos
    // unless it is over twice the median.
    std::string outliers;
    for (const ChessboardView& view : result.views) {
      EXPECT_TRUE(view.has_rms);
      EXPECT_EQ(view.outlier, view.rms_px > 2 * result.median_view_rms_px);
      if (view.outlier) {
        outliers += " " + std::filesystem::path(view.image_path).filename().string() + " (" +
                    std::to_string(view.rms_px) + " px)";
      }
    }
    std::printf("[ measured ] flags '%s': median view RMS %.3f px, outliers:%s\n", c.flags,
                result.median_view_rms_px, outliers.empty() ? " none" : outliers.c_str());
  }
  // The former 5 px window (an 11 px window) refines to other corners: a lower RMS and a focal
  // length off OpenCV's, as measured before the default became 11.
  ChessboardOptions narrow;
  narrow.subpix_half_window_px = 5;
  const ChessboardResult r5 = CalibrateChessboard(narrow, paths);
  const OpenCvCalibration ref = CalibrateAsOpenCvSample(paths, 0);
  std::printf(
      "[ measured ] corner window 5: sinew RMS %.4f px fx %.3f (%.2f%% from OpenCV's %.3f)\n",
      r5.rms_px, r5.camera.fx,
      100 * (r5.camera.fx - ref.K.at<double>(0, 0)) / ref.K.at<double>(0, 0),
      ref.K.at<double>(0, 0));
  EXPECT_LT(r5.rms_px, 0.9 * ref.rms);
}

TEST(Chessboard, FlagsParseAndCheck) {
  ChessboardOptions o;
  SetChessboardFlags("fix-principal-point,zero-tangent,rational-model", &o);
  EXPECT_TRUE(o.fix_principal_point);
  EXPECT_TRUE(o.zero_tangent);
  EXPECT_FALSE(o.fix_aspect_ratio);
  EXPECT_EQ(o.model, CameraModel::kFullOpenCV);
  EXPECT_EQ(ChessboardFlagsToString(o), "fix-principal-point,zero-tangent,rational-model");
  ChessboardOptions none;
  SetChessboardFlags("", &none);
  EXPECT_EQ(ChessboardFlagsToString(none), "");
  EXPECT_NE(ErrorOf([&] { SetChessboardFlags("fix-principal-point,bogus", &o); }).find("'bogus'"),
            std::string::npos);
  ChessboardOptions fisheye;
  fisheye.model = CameraModel::kFisheye;
  EXPECT_NE(ErrorOf([&] { SetChessboardFlags("rational-model", &fisheye); }).find("fisheye"),
            std::string::npos);
  SetChessboardFlags("zero-tangent", &fisheye);
  EXPECT_NE(ErrorOf([&] { fisheye.Check(); }).find("zero_tangent"), std::string::npos);
}

// A view whose corners are noisier than the rest is named an outlier (RMS over twice the median)
// but kept; the report says so.
TEST(Chessboard, ReportNamesOutlierViews) {
  testing::TempDir tmp;
  const Camera truth = TrueCamera(CameraModel::kOpenCV);
  const ChessboardOptions options = SmallBoard();
  std::vector<std::string> paths = RenderViews(truth, options, 8, tmp);
  // View 3 seen through heavy sensor noise.
  cv::Mat noisy = media::ReadImage(paths[3], cv::IMREAD_GRAYSCALE);
  cv::Mat noise(noisy.size(), CV_8S);
  cv::randn(noise, 0, 20);
  cv::Mat sum;
  cv::add(noisy, noise, sum, cv::noArray(), CV_8U);
  media::WriteImage(paths[3], sum);
  const ChessboardResult result = CalibrateChessboard(options, paths);
  EXPECT_EQ(result.num_accepted, 8);
  std::printf("[ measured ] outlier view RMS %.3f px, median %.3f px\n", result.views[3].rms_px,
              result.median_view_rms_px);
  EXPECT_EQ(result.num_outliers, 1);
  EXPECT_TRUE(result.views[3].outlier);
  EXPECT_TRUE(result.views[3].accepted);
  const Json report = ChessboardReportJson(options, result);
  ASSERT_EQ(report["outliers"].size(), 1u);
  EXPECT_EQ(report["outliers"][0], paths[3]);
  EXPECT_EQ(report["views"][3]["outlier"], true);
  EXPECT_EQ(report["views"][3]["rms_px"], result.views[3].rms_px);
  EXPECT_EQ(report["corner_window_half_px"], 11);
  EXPECT_TRUE(report["max_view_rms_px"].is_null());  // no rejection by default
  EXPECT_EQ(report["median_view_rms_px"], result.median_view_rms_px);
}

// `sinew calibrate chessboard` with two cameras seeing the board at once (left/viewNN.png and
// right/viewNN.png): intrinsics of both, and right's cam_from_rig with left as the rig.
TEST(Chessboard, CliCalibratesAStereoRig) {
  const std::string sinew = testing::SinewBinary();
  ASSERT_TRUE(FileExists(sinew)) << "sinew binary not built: " << sinew;
  testing::TempDir tmp;
  const ChessboardOptions options = SmallBoard();
  Camera left = TrueCamera(CameraModel::kOpenCV);
  Camera right = left;
  right.fx = 575;
  right.fy = 572;
  right.cx = 318.1;
  const Rigid3d right_from_left =
      Rigid3d::FromAxisAngle(Eigen::Vector3d(0.01, 0.15, 0.02), Eigen::Vector3d(-60, 1, 5));
  const BoardRenderer render_left(left, options), render_right(right, options);
  Random random(9);
  std::filesystem::create_directories(tmp.File("left"));
  std::filesystem::create_directories(tmp.File("right"));
  int v = 0;
  for (const Rigid3d& pose : BoardPoses(options, 12, 23)) {
    char name[32];
    std::snprintf(name, sizeof name, "view%02d.png", v++);
    media::WriteImage(tmp.File(std::string("left/") + name), render_left.Render(pose, &random));
    media::WriteImage(tmp.File(std::string("right/") + name), render_right.Render(right_from_left * pose, &random));
  }
  std::string out;
  const int rc = testing::RunCommand(sinew + " calibrate chessboard --images '" + tmp.File("left/*.png") +
                                         "' --images '" + tmp.File("right/*.png") +
                                         "' --board 9x6 --square-mm 20 --out " + tmp.File("cal.json"),
                                     &out);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("camera left: 12 images"), std::string::npos) << out;
  EXPECT_NE(out.find("right from left:"), std::string::npos) << out;
  EXPECT_NE(out.find("(corner window 11, flags none)"), std::string::npos) << out;
  EXPECT_NE(out.find("reprojection RMS per image (median"), std::string::npos) << out;
  EXPECT_NE(out.find("outlier images: "), std::string::npos) << out;
  // The report beside the calibration: every image with its RMS, per camera.
  const Json report = ReadJsonFormat(tmp.File("cal_report.json"), "sinew.calibration_report", 1);
  ASSERT_EQ(report["cameras"].size(), 2u);
  EXPECT_EQ(report["cameras"][1]["camera"], "right");
  ASSERT_EQ(report["cameras"][0]["views"].size(), 12u);
  EXPECT_TRUE(report["cameras"][0]["views"][0]["rms_px"].is_number());
  EXPECT_TRUE(report["cameras"][0]["outliers"].is_array());
  EXPECT_EQ(report["rig"][0]["camera"], "right");
  const Calibration cal = ReadCalibration(tmp.File("cal.json"));
  ASSERT_EQ(cal.cameras.size(), 2u);
  EXPECT_EQ(cal.cameras[0].name, "left");
  EXPECT_EQ(cal.cameras[0].cam_from_rig.translation, Eigen::Vector3d::Zero());
  const Camera& got = cal.Get("right");
  EXPECT_NEAR(got.fx, right.fx, 0.005 * right.fx);
  const double rotation = RotationAngleBetween(got.cam_from_rig.rotation, right_from_left.rotation);
  const double translation = (got.cam_from_rig.translation - right_from_left.translation).norm();
  std::printf("[ measured ] stereo rig from shared board poses: rotation error %.5f rad, "
              "translation error %.3f mm\n",
              rotation, translation);
  // Measured 0.00093 rad and 0.28 mm (12 views, 60 mm baseline, boards at 330-420 mm).
  EXPECT_LT(rotation, 0.005);
  EXPECT_LT(translation, 1.5);

  // Bad input exits 2 with a message.
  EXPECT_EQ(testing::RunCommand(sinew + " calibrate chessboard --images '" + tmp.File("none/*.png") +
                                    "' --board 9x6 --out " + tmp.File("x.json"),
                                &out),
            2);
  EXPECT_NE(out.find("no files match"), std::string::npos) << out;
  EXPECT_EQ(testing::RunCommand(sinew + " calibrate chessboard --images '" + tmp.File("left/*.png") +
                                    "' --board 9by6 --out " + tmp.File("x.json"),
                                &out),
            2);
  EXPECT_NE(out.find("--board: expected inner corners as COLSxROWS"), std::string::npos) << out;
  EXPECT_EQ(
      testing::RunCommand(sinew + " calibrate chessboard --images '" + tmp.File("left/*.png") +
                              "' --flags fix-principal-point,fix-k4 --out " + tmp.File("x.json"),
                          &out),
      2);
  EXPECT_NE(out.find("calibration flag 'fix-k4'"), std::string::npos) << out;
  EXPECT_EQ(
      testing::RunCommand(sinew + " calibrate chessboard --images '" + tmp.File("left/*.png") +
                              "' --corner-window 0 --out " + tmp.File("x.json"),
                          &out),
      2);
  EXPECT_NE(out.find("subpix_half_window_px"), std::string::npos) << out;
  EXPECT_FALSE(FileExists(tmp.File("x.json")));
}

}  // namespace
}  // namespace sinew
