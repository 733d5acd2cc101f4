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
    cv::imwrite(paths.back(), renderer.Render(pose, &random));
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
  cv::imwrite(tmp.File("blank.png"), cv::Mat(480, 640, CV_8U, cv::Scalar(128)));
  cv::imwrite(tmp.File("small.png"), cv::Mat(240, 320, CV_8U, cv::Scalar(128)));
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

// OpenCV's own sample photos (Debian opencv-doc), 9x6 inner corners. Reference: cv::calibrateCamera
// with its default termination criteria, run here on exactly the corners CalibrateChessboard
// detected and accepted; sinew's RMS (measured with ProjectPoint) and fx, fy, cx, cy must agree
// within 1 %. Measured: all 13 photos accepted, RMS 0.1954 px, fx 532.83, fy 532.95, cx 342.49,
// cy 233.86 on both sides (agreement to the printed digits).
TEST(Chessboard, OpenCvSamplePhotosMatchCalibrateCamera) {
  const std::string dir = "/usr/share/doc/opencv-doc/examples/data";
  std::vector<std::string> paths;
  for (int i = 1; i <= 14; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "/left%02d.jpg", i);
    if (std::ifstream(dir + name)) paths.push_back(dir + name);
  }
  if (paths.empty()) GTEST_SKIP() << "OpenCV sample photos absent (apt-get install opencv-doc)";
  {
    const double max_view_rms_px = 1.0;
    ChessboardOptions options;
    options.inner_corners_x = 9;
    options.inner_corners_y = 6;
    options.square_size_mm = 25;
    options.max_view_rms_px = max_view_rms_px;
    const ChessboardResult result = CalibrateChessboard(options, paths);
    std::vector<std::vector<cv::Point3f>> object;
    std::vector<std::vector<cv::Point2f>> image;
    const std::vector<Eigen::Vector3d> board = ChessboardObjectPoints(options);
    int found = 0;
    for (const ChessboardView& view : result.views) {
      found += view.found;
      if (!view.accepted) continue;
      object.emplace_back();
      image.emplace_back();
      for (size_t k = 0; k < board.size(); ++k) {
        object.back().emplace_back(float(board[k].x()), float(board[k].y()), 0.f);
        image.back().emplace_back(float(view.corners_px[k].x()), float(view.corners_px[k].y()));
      }
    }
    EXPECT_GE(found, 12) << "of " << paths.size() << " photos";
    ASSERT_EQ(int(object.size()), result.num_accepted);
    cv::Mat K, D;
    std::vector<cv::Mat> rvecs, tvecs;
    const double rms = cv::calibrateCamera(object, image, cv::Size(640, 480), K, D, rvecs, tvecs);
    const Camera& c = result.camera;
    std::printf("[ measured ] max_view_rms_px %g: %d views; sinew RMS %.4f px fx %.3f fy %.3f cx %.3f "
                "cy %.3f; cv::calibrateCamera RMS %.4f fx %.3f fy %.3f cx %.3f cy %.3f\n",
                max_view_rms_px, result.num_accepted, result.rms_px, c.fx, c.fy, c.cx, c.cy, rms,
                K.at<double>(0, 0), K.at<double>(1, 1), K.at<double>(0, 2), K.at<double>(1, 2));
    EXPECT_NEAR(result.rms_px, rms, 0.01 * rms);
    EXPECT_NEAR(c.fx, K.at<double>(0, 0), 0.01 * K.at<double>(0, 0));
    EXPECT_NEAR(c.fy, K.at<double>(1, 1), 0.01 * K.at<double>(1, 1));
    EXPECT_NEAR(c.cx, K.at<double>(0, 2), 0.01 * K.at<double>(0, 2));
    EXPECT_NEAR(c.cy, K.at<double>(1, 2), 0.01 * K.at<double>(1, 2));
    // And near OpenCV's published result for these photos (left_intrinsics.yml, fixed aspect
    // ratio: fx = fy = 535.9, cx 342.3, cy 235.6, RMS 0.39 px).
    EXPECT_NEAR(c.fx, 535.9, 0.02 * 535.9);
    EXPECT_NEAR(c.cx, 342.3, 5);
    EXPECT_NEAR(c.cy, 235.6, 5);
    EXPECT_LT(result.rms_px, 0.5);
  }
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
    cv::imwrite(tmp.File(std::string("left/") + name), render_left.Render(pose, &random));
    cv::imwrite(tmp.File(std::string("right/") + name), render_right.Render(right_from_left * pose, &random));
  }
  std::string out;
  const int rc = testing::RunCommand(sinew + " calibrate chessboard --images '" + tmp.File("left/*.png") +
                                         "' --images '" + tmp.File("right/*.png") +
                                         "' --board 9x6 --square-mm 20 --out " + tmp.File("cal.json"),
                                     &out);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("camera left: 12 images"), std::string::npos) << out;
  EXPECT_NE(out.find("right from left:"), std::string::npos) << out;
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
  // Measured 0.0017 rad and 0.20 mm (12 views, 60 mm baseline, boards at 330-420 mm).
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
}

}  // namespace
}  // namespace sinew
