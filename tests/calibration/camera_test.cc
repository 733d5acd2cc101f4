#include "calibration/camera.h"

#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <functional>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "core/file.h"
#include "core/json.h"
#include "core/random.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

using testing::ErrorOf;


const std::vector<CameraModel> kAllModels = {CameraModel::kPinhole, CameraModel::kOpenCV,
                                             CameraModel::kFullOpenCV, CameraModel::kFisheye};

// A head-mounted camera about 120 mm in front of the face with a wide lens (DESIGN §6).
Camera TestCamera(CameraModel model, const std::string& name = "cam") {
  Camera c;
  c.name = name;
  c.model = model;
  c.width = 1280;
  c.height = 720;
  c.fx = 812.5;
  c.fy = 806.25;
  c.cx = 641.3;
  c.cy = 357.8;
  switch (model) {
    case CameraModel::kPinhole:
      break;
    case CameraModel::kOpenCV:
      c.distortion = {-0.28, 0.09, 1.2e-3, -6e-4, -0.012};
      break;
    case CameraModel::kFullOpenCV:
      c.distortion = {0.45, -0.12, 8e-4, -1.1e-3, 0.021, 0.78, -0.05, 0.012};
      break;
    case CameraModel::kFisheye:
      c.distortion = {0.052, -0.011, 0.0031, -0.00047};
      break;
  }
  c.cam_from_rig = Rigid3d::FromAxisAngle(Eigen::Vector3d(0.12, -0.35, 0.05),
                                          Eigen::Vector3d(12.0, -4.0, 118.0));
  return c;
}

// Points in camera coordinates inside a field of view of half-width `max_tan` (tangent of the
// half angle), 60-250 mm deep; includes the optical axis.
std::vector<Eigen::Vector3d> PointsInCamera(double max_tan, int count, uint64_t seed) {
  Random random(seed);
  std::vector<Eigen::Vector3d> points = {Eigen::Vector3d(0, 0, 100)};
  for (int i = 0; i < count; ++i) {
    const double z = random.Uniform(60, 250);
    points.emplace_back(random.Uniform(-max_tan, max_tan) * z,
                        random.Uniform(-0.6 * max_tan, 0.6 * max_tan) * z, z);
  }
  return points;
}

double MaxTan(CameraModel model) { return model == CameraModel::kFisheye ? 4.0 : 0.75; }

std::vector<cv::Point2d> OpenCvProject(const Camera& camera,
                                       const std::vector<Eigen::Vector3d>& points,
                                       const Rigid3d& pose) {
  std::vector<cv::Point3d> object;
  for (const Eigen::Vector3d& p : points) object.emplace_back(p.x(), p.y(), p.z());
  const Eigen::Vector3d aa = RotationToAxisAngle(pose.rotation);
  const cv::Mat rvec = (cv::Mat_<double>(3, 1) << aa.x(), aa.y(), aa.z());
  const cv::Mat tvec =
      (cv::Mat_<double>(3, 1) << pose.translation.x(), pose.translation.y(), pose.translation.z());
  const cv::Mat K = (cv::Mat_<double>(3, 3) << camera.fx, 0, camera.cx, 0, camera.fy, camera.cy, 0,
                     0, 1);
  std::vector<cv::Point2d> image;
  if (camera.model == CameraModel::kFisheye) {
    cv::fisheye::projectPoints(object, image, rvec, tvec, K, cv::Mat(camera.distortion, true));
  } else {
    const cv::Mat D = camera.distortion.empty() ? cv::Mat() : cv::Mat(camera.distortion, true);
    cv::projectPoints(object, rvec, tvec, K, D, image);
  }
  return image;
}

TEST(Camera, Nominal) {
  const Camera camera = TestCamera(CameraModel::kOpenCV);
  camera.Check();
  EXPECT_EQ(camera.Intrinsics().size(), 9u);
  EXPECT_EQ(camera.Intrinsics()[0], camera.fx);
  EXPECT_EQ(camera.Intrinsics()[4], camera.distortion[0]);
  // The centre maps to the origin of camera space.
  const Eigen::Vector3d center = camera.Center();
  EXPECT_LT((camera.cam_from_rig * center).norm(), 1e-12);
  // A point on the optical axis lands on the principal point.
  const Eigen::Vector3d on_axis = camera.cam_from_rig.Inverse() * Eigen::Vector3d(0, 0, 150);
  Eigen::Vector2d pixel;
  ASSERT_TRUE(camera.Project(on_axis, &pixel));
  EXPECT_NEAR(pixel.x(), camera.cx, 1e-9);
  EXPECT_NEAR(pixel.y(), camera.cy, 1e-9);
  EXPECT_TRUE(camera.InImage(pixel));
  EXPECT_TRUE(camera.InImage(Eigen::Vector2d(-0.5, 719.5)));
  EXPECT_FALSE(camera.InImage(Eigen::Vector2d(-0.6, 100)));
  EXPECT_FALSE(camera.InImage(Eigen::Vector2d(5, 100), 10));
  // Unproject of that pixel is the optical axis.
  EXPECT_LT((camera.Unproject(pixel) - Eigen::Vector3d::UnitZ()).norm(), 1e-12);
}

TEST(Camera, ModelNames) {
  for (CameraModel m : kAllModels) EXPECT_EQ(CameraModelFromString(ToString(m)), m);
  EXPECT_EQ(ToString(CameraModel::kFullOpenCV), "full_opencv");
  EXPECT_EQ(NumDistortionParams(CameraModel::kPinhole), 0);
  EXPECT_EQ(NumDistortionParams(CameraModel::kOpenCV), 5);
  EXPECT_EQ(NumDistortionParams(CameraModel::kFullOpenCV), 8);
  EXPECT_EQ(NumDistortionParams(CameraModel::kFisheye), 4);
  EXPECT_EQ(NumIntrinsics(CameraModel::kFullOpenCV), 12);
  EXPECT_INPUT_ERROR(CameraModelFromString("kannala_brandt"), "unknown camera model");
}

TEST(Camera, MatchesOpenCvProjection) {
  for (CameraModel model : kAllModels) {
    SCOPED_TRACE(ToString(model));
    const Camera camera = TestCamera(model);
    const std::vector<Eigen::Vector3d> in_cam = PointsInCamera(MaxTan(model), 500, 7);
    // In camera space (identity pose): the distortion model alone.
    const std::vector<cv::Point2d> expected = OpenCvProject(camera, in_cam, Rigid3d());
    double max_error = 0;
    for (size_t i = 0; i < in_cam.size(); ++i) {
      Eigen::Vector2d pixel;
      ASSERT_TRUE(camera.ProjectFromCamera(in_cam[i], &pixel));
      max_error = std::max(max_error, (pixel - Eigen::Vector2d(expected[i].x, expected[i].y)).norm());
    }
    EXPECT_LT(max_error, 1e-9);
    // Through cam_from_rig: rig-space points.
    std::vector<Eigen::Vector3d> in_rig;
    for (const Eigen::Vector3d& p : in_cam) in_rig.push_back(camera.cam_from_rig.Inverse() * p);
    const std::vector<cv::Point2d> expected_rig = OpenCvProject(camera, in_rig, camera.cam_from_rig);
    max_error = 0;
    for (size_t i = 0; i < in_rig.size(); ++i) {
      Eigen::Vector2d pixel;
      ASSERT_TRUE(camera.Project(in_rig[i], &pixel));
      max_error =
          std::max(max_error, (pixel - Eigen::Vector2d(expected_rig[i].x, expected_rig[i].y)).norm());
    }
    EXPECT_LT(max_error, 1e-9);
  }
}

TEST(Camera, JetJacobianMatchesFiniteDifferences) {
  constexpr int kMaxParams = 12 + 3;
  using Jet = ceres::Jet<double, kMaxParams>;
  for (CameraModel model : kAllModels) {
    SCOPED_TRACE(ToString(model));
    const Camera camera = TestCamera(model);
    const std::vector<double> intrinsics = camera.Intrinsics();
    const int ni = int(intrinsics.size());
    // Include the optical axis (r = 0), where the fisheye model switches branch.
    for (const Eigen::Vector3d& point : PointsInCamera(MaxTan(model), 20, 11)) {
      std::vector<Jet> ji(ni);
      for (int k = 0; k < ni; ++k) ji[k] = Jet(intrinsics[k], k);
      Jet jp[3], jpixel[2];
      for (int k = 0; k < 3; ++k) jp[k] = Jet(point[k], ni + k);
      ASSERT_TRUE(ProjectPoint(model, ji.data(), jp, jpixel));
      // Central differences over every parameter.
      std::vector<double> params = intrinsics;
      params.insert(params.end(), point.data(), point.data() + 3);
      const auto project = [&](const std::vector<double>& p) {
        double pixel[2];
        EXPECT_TRUE(ProjectPoint(model, p.data(), p.data() + ni, pixel));
        return Eigen::Vector2d(pixel[0], pixel[1]);
      };
      const Eigen::Vector2d value = project(params);
      EXPECT_NEAR(jpixel[0].a, value.x(), 1e-12);
      EXPECT_NEAR(jpixel[1].a, value.y(), 1e-12);
      for (int k = 0; k < ni + 3; ++k) {
        const double h = 1e-6 * std::max(1.0, std::abs(params[k]));
        std::vector<double> plus = params, minus = params;
        plus[k] += h;
        minus[k] -= h;
        const Eigen::Vector2d fd = (project(plus) - project(minus)) / (2 * h);
        for (int row = 0; row < 2; ++row) {
          EXPECT_TRUE(std::isfinite(jpixel[row].v[k]));
          EXPECT_NEAR(jpixel[row].v[k], fd[row], 1e-5 * (1 + std::abs(fd[row])))
              << "d pixel[" << row << "] / d param[" << k << "]";
        }
      }
    }
  }
}

TEST(Camera, UnprojectInvertsProject) {
  for (CameraModel model : kAllModels) {
    SCOPED_TRACE(ToString(model));
    const Camera camera = TestCamera(model);
    double max_ray_error = 0, max_pixel_error = 0;
    for (const Eigen::Vector3d& point : PointsInCamera(MaxTan(model), 500, 3)) {
      Eigen::Vector2d pixel;
      ASSERT_TRUE(camera.ProjectFromCamera(point, &pixel));
      const Eigen::Vector3d ray = camera.Unproject(pixel);
      EXPECT_NEAR(ray.norm(), 1.0, 1e-12);
      EXPECT_GT(ray.z(), 0);
      max_ray_error = std::max(max_ray_error, (ray - point.normalized()).norm());
      Eigen::Vector2d back;
      ASSERT_TRUE(camera.ProjectFromCamera(ray * 150.0, &back));
      max_pixel_error = std::max(max_pixel_error, (back - pixel).norm());
    }
    EXPECT_LT(max_ray_error, 1e-10);
    EXPECT_LT(max_pixel_error, 1e-8);
  }
}

TEST(Camera, UndistortInvertsDistortOverTheImage) {
  for (CameraModel model : kAllModels) {
    SCOPED_TRACE(ToString(model));
    const Camera camera = TestCamera(model);
    double max_error = 0;
    for (double y = -0.5; y <= camera.height; y += camera.height / 8.0) {
      for (double x = -0.5; x <= camera.width; x += camera.width / 8.0) {
        const Eigen::Vector2d pixel(x, y);
        const Eigen::Vector2d ideal = camera.Undistort(pixel);
        max_error = std::max(max_error, (camera.Distort(ideal) - pixel).norm());
      }
    }
    EXPECT_LT(max_error, 1e-8);
  }
  // Pinhole: Undistort is the identity.
  const Camera pinhole = TestCamera(CameraModel::kPinhole);
  EXPECT_LT((pinhole.Undistort(Eigen::Vector2d(3, 700)) - Eigen::Vector2d(3, 700)).norm(), 1e-9);
  // Barrel distortion moves a corner pixel outwards when undistorted.
  const Camera barrel = TestCamera(CameraModel::kOpenCV);
  const Eigen::Vector2d corner(0, 0);
  EXPECT_GT((barrel.Undistort(corner) - Eigen::Vector2d(barrel.cx, barrel.cy)).norm(),
            (corner - Eigen::Vector2d(barrel.cx, barrel.cy)).norm());
}

TEST(Camera, UndistortNormalizedReportsConvergence) {
  const Camera camera = TestCamera(CameraModel::kOpenCV);
  bool converged = false;
  UndistortNormalized(camera.model, camera.distortion.data(), Eigen::Vector2d(0.3, -0.2), &converged);
  EXPECT_TRUE(converged);
  // Far beyond the fold of this barrel lens (max distorted radius ~0.55) there is no inverse.
  UndistortNormalized(camera.model, camera.distortion.data(), Eigen::Vector2d(3.0, 0.0), &converged);
  EXPECT_FALSE(converged);
}

TEST(Camera, BehindCameraIsRejected) {
  for (CameraModel model : kAllModels) {
    SCOPED_TRACE(ToString(model));
    const Camera camera = TestCamera(model);
    const std::vector<double> intrinsics = camera.Intrinsics();
    for (const Eigen::Vector3d& p : {Eigen::Vector3d(1, 2, 0), Eigen::Vector3d(1, 2, -50),
                                     Eigen::Vector3d(0, 0, -1e-9),
                                     Eigen::Vector3d(0, 0, std::nan(""))}) {
      double pixel[2] = {-7, -7};
      EXPECT_FALSE(ProjectPoint(model, intrinsics.data(), p.data(), pixel));
      EXPECT_EQ(pixel[0], -7);  // untouched
      EXPECT_EQ(pixel[1], -7);
    }
    Eigen::Vector2d pixel;
    EXPECT_FALSE(camera.Project(camera.Center(), &pixel));
    EXPECT_FALSE(camera.ProjectFromCamera(Eigen::Vector3d(0, 0, -100), &pixel));
  }
}

TEST(Camera, CheckNamesTheBadField) {
  const Camera good = TestCamera(CameraModel::kOpenCV, "left");
  good.Check();
  const auto with = [&](const std::function<void(Camera*)>& edit) {
    Camera c = good;
    edit(&c);
    return [c] { c.Check(); };
  };
  EXPECT_INPUT_ERROR(with([](Camera* c) { c->name = ""; })(), ".name: expected a non-empty");
  EXPECT_INPUT_ERROR(with([](Camera* c) { c->name = "a/b"; })(), "must not contain '/'");
  EXPECT_INPUT_ERROR(with([](Camera* c) { c->width = 0; })(), "camera 'left'.width");
  EXPECT_INPUT_ERROR(with([](Camera* c) { c->height = -3; })(), "camera 'left'.height");
  EXPECT_INPUT_ERROR(with([](Camera* c) { c->fx = 0; })(), "camera 'left'.fx: expected a positive");
  EXPECT_INPUT_ERROR(with([](Camera* c) { c->fy = std::nan(""); })(), "camera 'left'.fy");
  EXPECT_INPUT_ERROR(with([](Camera* c) { c->cx = INFINITY; })(), "camera 'left'.cx");
  EXPECT_INPUT_ERROR(with([](Camera* c) { c->cy = std::nan(""); })(), "camera 'left'.cy");
  EXPECT_INPUT_ERROR(with([](Camera* c) { c->distortion.pop_back(); })(),
                     "camera 'left'.distortion: model 'opencv' expects 5 coefficients, got 4");
  EXPECT_INPUT_ERROR(with([](Camera* c) { c->model = CameraModel::kFisheye; })(),
                     "model 'fisheye' expects 4 coefficients, got 5");
  EXPECT_INPUT_ERROR(with([](Camera* c) { c->distortion[2] = std::nan(""); })(),
                     "camera 'left'.distortion[2]: expected a finite number");
  EXPECT_INPUT_ERROR(with([](Camera* c) { c->cam_from_rig.rotation(0, 0) = 2; })(),
                     "camera 'left'.cam_from_rig");
  EXPECT_INPUT_ERROR(with([](Camera* c) { c->cam_from_rig.rotation *= -1; })(),
                     "camera 'left'.cam_from_rig");  // a reflection
  EXPECT_INPUT_ERROR(with([](Camera* c) { c->cam_from_rig.translation.x() = NAN; })(),
                     "camera 'left'.cam_from_rig.translation_mm");
}

TEST(Calibration, FindAndGet) {
  Calibration calibration;
  calibration.cameras = {TestCamera(CameraModel::kOpenCV, "left"),
                         TestCamera(CameraModel::kFisheye, "right")};
  EXPECT_EQ(calibration.Find("right"), 1);
  EXPECT_EQ(calibration.Find("middle"), -1);
  EXPECT_EQ(calibration.Get("left").model, CameraModel::kOpenCV);
  EXPECT_EQ(calibration.Names(), (std::vector<std::string>{"left", "right"}));
  EXPECT_INPUT_ERROR(calibration.Get("middle"), "no camera named 'middle'");
  EXPECT_INPUT_ERROR(calibration.Get("middle"), "known: left, right");
  EXPECT_INPUT_ERROR(Calibration().Get("x"), "known: none");
  calibration.Check();
  calibration.cameras[1].name = "left";
  EXPECT_INPUT_ERROR(calibration.Check(), "cameras[1].name: duplicate camera name 'left'");
}

void ExpectSameCamera(const Camera& a, const Camera& b) {
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.model, b.model);
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  EXPECT_EQ(a.fx, b.fx);
  EXPECT_EQ(a.fy, b.fy);
  EXPECT_EQ(a.cx, b.cx);
  EXPECT_EQ(a.cy, b.cy);
  EXPECT_EQ(a.distortion, b.distortion);
  EXPECT_LT((a.cam_from_rig.rotation - b.cam_from_rig.rotation).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_EQ(a.cam_from_rig.translation, b.cam_from_rig.translation);
}

Calibration FourCameras() {
  Calibration calibration;
  for (CameraModel model : kAllModels) {
    calibration.cameras.push_back(TestCamera(model, "cam_" + ToString(model)));
  }
  calibration.cameras[2].cam_from_rig =
      Rigid3d::FromAxisAngle(Eigen::Vector3d(0, 3.1, 0.02), Eigen::Vector3d(-40, 0, 0));
  calibration.cameras[0].cam_from_rig = Rigid3d();
  return calibration;
}

TEST(Calibration, JsonRoundTrip) {
  testing::TempDir tmp;
  const Calibration calibration = FourCameras();
  WriteCalibration(tmp.File("calibration.json"), calibration);
  const Calibration read = ReadCalibration(tmp.File("calibration.json"));
  ASSERT_EQ(read.cameras.size(), calibration.cameras.size());
  for (size_t i = 0; i < read.cameras.size(); ++i) {
    ExpectSameCamera(read.cameras[i], calibration.cameras[i]);
  }
  const Json j = ReadJson(tmp.File("calibration.json"));
  EXPECT_EQ(j["format"], "sinew.calibration");
  EXPECT_EQ(j["version"], 1);
  EXPECT_EQ(j["units"], "mm");
  EXPECT_EQ(j["cameras"][1]["distortion"].size(), 5u);
  EXPECT_EQ(j["cameras"][0]["cam_from_rig"]["translation_mm"].size(), 3u);
}

TEST(Calibration, JsonUnitsConvertToMm) {
  testing::TempDir tmp;
  WriteCalibration(tmp.File("a.json"), FourCameras());
  Json j = ReadJson(tmp.File("a.json"));
  j["units"] = "m";
  j["cameras"][1]["cam_from_rig"]["translation_mm"] = {0.012, -0.004, 0.118};
  WriteJson(tmp.File("m.json"), j);
  const Calibration read = ReadCalibration(tmp.File("m.json"));
  EXPECT_LT((read.cameras[1].cam_from_rig.translation - Eigen::Vector3d(12, -4, 118)).norm(), 1e-12);
  // A pinhole camera may leave out its empty distortion list.
  j["units"] = "mm";
  j["cameras"][0].erase("distortion");
  WriteJson(tmp.File("p.json"), j);
  EXPECT_TRUE(ReadCalibration(tmp.File("p.json")).cameras[0].distortion.empty());
}

TEST(Calibration, JsonBadInputNamesFileAndField) {
  testing::TempDir tmp;
  const std::string good_path = tmp.File("good.json");
  WriteCalibration(good_path, FourCameras());
  const Json good = ReadJson(good_path);
  const std::string path = tmp.File("bad.json");
  // Applies `edit` to a copy of the good document, writes it and expects an error with `field`.
  const auto expect_error = [&](const std::function<void(Json&)>& edit, const std::string& field) {
    Json j = good;
    edit(j);
    WriteJson(path, j);
    const std::string error = ErrorOf([&] { ReadCalibration(path); });
    EXPECT_NE(error.find(path), std::string::npos) << error;
    EXPECT_NE(error.find(field), std::string::npos) << "\"" << error << "\" lacks \"" << field << "\"";
  };
  const std::string c1 = path + ".cameras[1]";
  expect_error([](Json& j) { j["format"] = "sinew.tracks"; }, "field 'format'");
  expect_error([](Json& j) { j["version"] = 2; }, "version 2 is not supported");
  expect_error([](Json& j) { j["units"] = "inch"; }, ".units: expected \"mm\"");
  expect_error([](Json& j) { j.erase("cameras"); }, ".cameras: missing field");
  expect_error([](Json& j) { j["cameras"] = Json::array(); }, ".cameras: expected at least one");
  expect_error([](Json& j) { j["cameras"] = 3; }, ".cameras: expected an array");
  for (const char* field : {"name", "model", "width", "height", "fx", "fy", "cx", "cy",
                            "distortion", "cam_from_rig"}) {
    expect_error([&](Json& j) { j["cameras"][1].erase(field); },
                 c1 + "." + field + ": missing field");
  }
  expect_error([](Json& j) { j["cameras"][1]["cam_from_rig"].erase("axis_angle"); },
               c1 + ".cam_from_rig.axis_angle: missing field");
  expect_error([](Json& j) { j["cameras"][1]["cam_from_rig"]["translation_mm"] = {1, 2}; },
               c1 + ".cam_from_rig.translation_mm: expected an array of 3 numbers");
  expect_error([](Json& j) { j["cameras"][1]["model"] = "kannala"; },
               c1 + ".model: expected pinhole, opencv, full_opencv or fisheye, got \"kannala\"");
  expect_error([](Json& j) { j["cameras"][1]["model"] = 3; }, c1 + ".model: expected a string");
  expect_error([](Json& j) { j["cameras"][1]["width"] = 12.5; }, c1 + ".width: expected an integer");
  expect_error([](Json& j) { j["cameras"][1]["width"] = 0; }, c1 + ".width: expected a positive");
  expect_error([](Json& j) { j["cameras"][1]["height"] = -720; }, c1 + ".height: expected a positive");
  expect_error([](Json& j) { j["cameras"][1]["fx"] = -800; }, c1 + ".fx: expected a positive");
  expect_error([](Json& j) { j["cameras"][1]["fy"] = "800"; }, c1 + ".fy: expected a number");
  expect_error([](Json& j) { j["cameras"][1]["cx"] = nullptr; }, c1 + ".cx: expected a number");
  expect_error([](Json& j) { j["cameras"][1]["distortion"] = {0.1, 0.2, 0, 0}; },
               c1 + ".distortion: expected 5 coefficients for model 'opencv', got 4");
  expect_error([](Json& j) { j["cameras"][3]["distortion"] = {0.1, 0.2, 0, 0, 0}; },
               path + ".cameras[3].distortion: expected 4 coefficients for model 'fisheye'");
  expect_error([](Json& j) { j["cameras"][1]["distortion"][2] = "nan"; },
               c1 + ".distortion[2]: expected a number");
  expect_error([](Json& j) { j["cameras"][1]["name"] = ""; }, c1 + ".name: expected a non-empty");
  expect_error([](Json& j) { j["cameras"][2]["name"] = j["cameras"][0]["name"]; },
               path + ".cameras[2].name: duplicate camera name 'cam_pinhole'");
  // A value too large for a double: inf after parsing, or a parse error; either names the file.
  {
    WriteFileAtomic(path, good.dump().replace(good.dump().find("812.5"), 5, "1e999"));
    const std::string error = ErrorOf([&] { ReadCalibration(path); });
    EXPECT_NE(error.find(path), std::string::npos) << error;
  }
  EXPECT_INPUT_ERROR(ReadCalibration(tmp.File("missing.json")), "cannot open");
  WriteFileAtomic(path, "{\"format\": \"sinew.calibration\", ");
  EXPECT_INPUT_ERROR(ReadCalibration(path), "invalid JSON");
}

TEST(Calibration, WriteRejectsInvalidCameras) {
  testing::TempDir tmp;
  Calibration calibration = FourCameras();
  calibration.cameras[1].fx = -1;
  EXPECT_INPUT_ERROR(WriteCalibration(tmp.File("c.json"), calibration), "cameras[1].fx");
  EXPECT_FALSE(FileExists(tmp.File("c.json")));
}

TEST(OpenCvYaml, RoundTripEveryModel) {
  testing::TempDir tmp;
  for (const Camera& camera : FourCameras().cameras) {
    SCOPED_TRACE(camera.name);
    const std::string path = tmp.File(camera.name + ".yml");
    WriteOpenCvYaml(path, camera);
    ExpectSameCamera(ReadOpenCvYaml(path, camera.name), camera);
    // The name comes from the file when not given.
    EXPECT_EQ(ReadOpenCvYaml(path, "").name, camera.name);
    EXPECT_EQ(ReadOpenCvYaml(path, "renamed").name, "renamed");
  }
}

// Writes a YAML file the way OpenCV's calibration sample does (no sinew fields).
void WriteOpenCvStyle(const std::string& path,
                      const std::vector<double>& distortion,
                      const std::function<void(cv::FileStorage&)>& extra = nullptr,
                      const cv::Mat& camera_matrix = cv::Mat()) {
  cv::FileStorage fs(path, cv::FileStorage::WRITE);
  fs << "calibration_time" << "today";
  fs << "image_width" << 1280;
  fs << "image_height" << 720;
  fs << "camera_matrix"
     << (camera_matrix.empty()
             ? cv::Mat((cv::Mat_<double>(3, 3) << 810, 0, 640, 0, 805, 360, 0, 0, 1))
             : camera_matrix);
  if (!distortion.empty()) fs << "distortion_coefficients" << cv::Mat(distortion, true);
  fs << "avg_reprojection_error" << 0.21;
  if (extra) extra(fs);
}

TEST(OpenCvYaml, ReadsOpenCvSampleFiles) {
  testing::TempDir tmp;
  const std::string path = tmp.File("c.yml");
  WriteOpenCvStyle(path, {-0.2, 0.05, 0.001, 0.002, -0.01});
  Camera c = ReadOpenCvYaml(path, "left");
  EXPECT_EQ(c.name, "left");
  EXPECT_EQ(c.model, CameraModel::kOpenCV);
  EXPECT_EQ(c.width, 1280);
  EXPECT_EQ(c.fx, 810);
  EXPECT_EQ(c.fy, 805);
  EXPECT_EQ(c.cx, 640);
  EXPECT_EQ(c.cy, 360);
  EXPECT_EQ(c.distortion, (std::vector<double>{-0.2, 0.05, 0.001, 0.002, -0.01}));
  EXPECT_TRUE(c.cam_from_rig.rotation.isIdentity());
  // 4 coefficients: k1 k2 p1 p2 with k3 = 0.
  WriteOpenCvStyle(path, {-0.2, 0.05, 0.001, 0.002});
  EXPECT_EQ(ReadOpenCvYaml(path, "a").distortion,
            (std::vector<double>{-0.2, 0.05, 0.001, 0.002, 0}));
  // 8: rational; 14 with zero thin-prism and tilt terms: rational.
  WriteOpenCvStyle(path, {0.1, 0.2, 0, 0, 0.3, 0.4, 0.5, 0.6});
  EXPECT_EQ(ReadOpenCvYaml(path, "a").model, CameraModel::kFullOpenCV);
  WriteOpenCvStyle(path, {0.1, 0.2, 0, 0, 0.3, 0.4, 0.5, 0.6, 0, 0, 0, 0, 0, 0});
  EXPECT_EQ(ReadOpenCvYaml(path, "a").distortion.size(), 8u);
  // No distortion at all: pinhole.
  WriteOpenCvStyle(path, {});
  EXPECT_EQ(ReadOpenCvYaml(path, "a").model, CameraModel::kPinhole);
  // ROS-style model names; rotation as an axis-angle vector.
  WriteOpenCvStyle(path, {0.05, -0.01, 0.003, -0.0005}, [](cv::FileStorage& fs) {
    fs << "distortion_model" << "equidistant";
    fs << "rotation" << cv::Mat((cv::Mat_<double>(3, 1) << 0.1, 0.2, -0.3));
    fs << "translation" << cv::Mat((cv::Mat_<double>(1, 3) << 5, 6, 7));
  });
  c = ReadOpenCvYaml(path, "a");
  EXPECT_EQ(c.model, CameraModel::kFisheye);
  EXPECT_LT((c.cam_from_rig.rotation -
             AxisAngleToRotation<double>(Eigen::Vector3d(0.1, 0.2, -0.3)))
                .norm(),
            1e-15);
  EXPECT_EQ(c.cam_from_rig.translation, Eigen::Vector3d(5, 6, 7));
}

TEST(OpenCvYaml, BadInputNamesFileAndField) {
  testing::TempDir tmp;
  const std::string path = tmp.File("bad.yml");
  const auto error_of_file = [&] { return ErrorOf([&] { ReadOpenCvYaml(path, "a"); }); };
  const auto expect_error = [&](const std::string& field) {
    const std::string error = error_of_file();
    EXPECT_NE(error.find(path), std::string::npos) << error;
    EXPECT_NE(error.find(field), std::string::npos) << "\"" << error << "\" lacks \"" << field << "\"";
  };
  EXPECT_INPUT_ERROR(ReadOpenCvYaml(tmp.File("missing.yml"), "a"), "cannot open");
  WriteFileAtomic(path, "%YAML:1.0\n---\nimage_width: [1, 2\n  }}}: {\n");
  expect_error("not a valid OpenCV FileStorage YAML");
  {
    cv::FileStorage fs(path, cv::FileStorage::WRITE);
    fs << "image_width" << 1280 << "image_height" << 720;
  }
  expect_error("camera_matrix: missing field");
  {
    cv::FileStorage fs(path, cv::FileStorage::WRITE);
    fs << "image_height" << 720 << "camera_matrix" << cv::Mat::eye(3, 3, CV_64F);
  }
  expect_error("image_width: missing field");
  {
    cv::FileStorage fs(path, cv::FileStorage::WRITE);
    fs << "image_width" << "wide" << "image_height" << 720 << "camera_matrix"
       << cv::Mat::eye(3, 3, CV_64F);
  }
  expect_error("image_width: expected an integer");
  WriteOpenCvStyle(path, {0.1}, nullptr, cv::Mat::eye(2, 3, CV_64F));
  expect_error("camera_matrix: expected a 3x3 matrix, got 2x3");
  WriteOpenCvStyle(path, {}, nullptr,
                   cv::Mat((cv::Mat_<double>(3, 3) << 800, 1.5, 640, 0, 800, 360, 0, 0, 1)));
  expect_error("camera_matrix: non-zero skew");
  WriteOpenCvStyle(path, {}, nullptr,
                   cv::Mat((cv::Mat_<double>(3, 3) << -800, 0, 640, 0, 800, 360, 0, 0, 1)));
  expect_error(".fx: expected a positive focal length");
  WriteOpenCvStyle(path, {}, [](cv::FileStorage& fs) { fs << "image_height_again" << 1; },
                   cv::Mat((cv::Mat_<double>(3, 3) << 800, 0, 640, 0, 800, 360, 0, 0, 2)));
  expect_error("camera_matrix: expected [fx 0 cx; 0 fy cy; 0 0 1]");
  WriteOpenCvStyle(path, {0.1, 0.2, 0.3, 0.4, 0.5, 0.6});
  expect_error("distortion_coefficients: 6 coefficients");
  WriteOpenCvStyle(path, {0.1, 0.2, 0, 0, 0.3, 0.4, 0.5, 0.6, 0.01, 0, 0, 0});
  expect_error("non-zero thin-prism/tilt");
  WriteOpenCvStyle(path, {0.1, 0.2, 0, 0, 0.3},
                   [](cv::FileStorage& fs) { fs << "model" << "fisheye"; });
  expect_error("distortion_coefficients: model 'fisheye' expects 4 coefficients, got 5");
  WriteOpenCvStyle(path, {0.1, 0.2, 0, 0, 0.3},
                   [](cv::FileStorage& fs) { fs << "model" << "pinhole"; });
  expect_error("model 'pinhole' expects 0 coefficients, got 5 with non-zero extra terms");
  WriteOpenCvStyle(path, {0.1, 0.2, 0, 0, 0.3},
                   [](cv::FileStorage& fs) { fs << "model" << "kannala"; });
  expect_error("model: expected pinhole, opencv, full_opencv or fisheye, got \"kannala\"");
  WriteOpenCvStyle(path, {0.1, 0.2, 0, 0, 0.3},
                   [](cv::FileStorage& fs) { fs << "distortion_model" << "unified"; });
  expect_error("distortion_model: expected plumb_bob");
  WriteOpenCvStyle(path, {0.1, 0.2, 0, 0, 0.3}, [](cv::FileStorage& fs) {
    fs << "rotation" << cv::Mat::eye(2, 2, CV_64F);
  });
  expect_error("rotation: expected a 3x3 matrix or a 3-vector");
  WriteOpenCvStyle(path, {0.1, 0.2, 0, 0, 0.3}, [](cv::FileStorage& fs) {
    fs << "rotation" << cv::Mat((cv::Mat_<double>(3, 3) << 1, 0, 0, 0, 1, 0, 0, 0, 3));
  });
  expect_error("cam_from_rig: rotation is not a proper rotation");
  WriteOpenCvStyle(path, {0.1, 0.2, 0, 0, 0.3}, [](cv::FileStorage& fs) {
    fs << "translation" << cv::Mat((cv::Mat_<double>(2, 1) << 1, 2));
  });
  expect_error("translation: expected 3 numbers");
  WriteOpenCvStyle(path, {0.1, std::nan(""), 0, 0, 0.3});
  expect_error("distortion_coefficients[1,0]: expected a finite number");
  WriteOpenCvStyle(path, {0.1, 0.2, 0, 0, 0.3}, [](cv::FileStorage& fs) {
    fs << "translation" << "far";
  });
  expect_error("translation: expected an !!opencv-matrix");
}

TEST(OpenCvYaml, WriteRejectsInvalidCamera) {
  testing::TempDir tmp;
  Camera camera = TestCamera(CameraModel::kOpenCV);
  camera.distortion.resize(3);
  EXPECT_INPUT_ERROR(WriteOpenCvYaml(tmp.File("c.yml"), camera), "distortion");
  EXPECT_FALSE(FileExists(tmp.File("c.yml")));
}

}  // namespace
}  // namespace sinew
