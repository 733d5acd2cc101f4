#include "calibration/chessboard.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/random.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

std::string ErrorOf(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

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

}  // namespace
}  // namespace sinew
