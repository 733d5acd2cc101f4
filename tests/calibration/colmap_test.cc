#include "calibration/colmap.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calibration/colmap_runner.h"
#include "core/file.h"
#include "core/media.h"
#include "core/random.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

namespace fs = std::filesystem;

using testing::ErrorOf;

bool Contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

// One camera of every sinew model (opencv twice: k3 = 0 goes to OPENCV, k3 != 0 to FULL_OPENCV),
// random poses, and points seen by random subsets of them.
ColmapReconstruction EveryModel(uint64_t seed) {
  Random random(seed);
  ColmapReconstruction rec;
  const auto add = [&](const std::string& name, CameraModel model, std::vector<double> d) {
    Camera c;
    c.name = name;
    c.model = model;
    c.width = 640 + int(random.Uniform(0, 600));
    c.height = 480 + int(random.Uniform(0, 300));
    c.fx = random.Uniform(400, 1500);
    c.fy = c.fx * random.Uniform(0.98, 1.02);
    c.cx = c.width / 2.0 + random.Uniform(-20, 20);
    c.cy = c.height / 2.0 + random.Uniform(-20, 20);
    c.distortion = d;
    c.cam_from_rig = Rigid3d::FromAxisAngle(
        Eigen::Vector3d(random.Uniform(-2, 2), random.Uniform(-2, 2), random.Uniform(-2, 2)),
        Eigen::Vector3d(random.Uniform(-300, 300), random.Uniform(-300, 300), random.Uniform(-300, 300)));
    rec.calibration.cameras.push_back(c);
  };
  add("pin", CameraModel::kPinhole, {});
  add("radtan", CameraModel::kOpenCV, {-0.21, 0.07, 1e-3, -4e-4, 0.0});
  add("radtan_k3", CameraModel::kOpenCV, {-0.28, 0.11, -6e-4, 2e-4, -0.031});
  add("rational", CameraModel::kFullOpenCV, {0.4, -0.1, 3e-4, 1e-4, 0.02, 0.7, -0.05, 0.01});
  add("fish", CameraModel::kFisheye, {0.05, -0.012, 0.003, -5e-4});
  for (int i = 0; i < 40; ++i) {
    ColmapPoint p;
    p.id = uint64_t(1000 + 7 * i);
    p.point_in_rig = Eigen::Vector3d(random.Uniform(-500, 500), random.Uniform(-500, 500),
                                     random.Uniform(-500, 500));
    p.rgb = {uint8_t(i * 5), uint8_t(255 - i), uint8_t(i * 3)};
    p.error_px = random.Uniform(0, 2);
    for (int k = 0; k < 5; ++k) {
      if (random.Uniform(0, 1) < 0.6) {
        ColmapObservation obs;
        obs.camera_index = k;
        obs.pixel = Eigen::Vector2d(random.Uniform(-0.5, 639.5), random.Uniform(-0.5, 479.5));
        p.track.push_back(obs);
      }
    }
    rec.points.push_back(p);
  }
  return rec;
}

// Equality to a few ulps (the half-pixel shift between conventions rounds once each way).
void ExpectSameReconstruction(const ColmapReconstruction& a, const ColmapReconstruction& b,
                              bool check_image_names = false) {
  ASSERT_EQ(a.calibration.cameras.size(), b.calibration.cameras.size());
  for (size_t i = 0; i < a.calibration.cameras.size(); ++i) {
    const Camera& x = a.calibration.cameras[i];
    const Camera& y = b.calibration.cameras[i];
    SCOPED_TRACE(x.name);
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.model, y.model);
    EXPECT_EQ(x.width, y.width);
    EXPECT_EQ(x.height, y.height);
    EXPECT_EQ(x.fx, y.fx);
    EXPECT_EQ(x.fy, y.fy);
    EXPECT_NEAR(x.cx, y.cx, 1e-12);
    EXPECT_NEAR(x.cy, y.cy, 1e-12);
    ASSERT_EQ(x.distortion.size(), y.distortion.size());
    for (size_t k = 0; k < x.distortion.size(); ++k) EXPECT_EQ(x.distortion[k], y.distortion[k]);
    EXPECT_LT((x.cam_from_rig.rotation - y.cam_from_rig.rotation).cwiseAbs().maxCoeff(), 1e-15 * 4);
    EXPECT_EQ(x.cam_from_rig.translation, y.cam_from_rig.translation);
  }
  if (check_image_names) {
    EXPECT_EQ(a.image_names, b.image_names);
  }
  ASSERT_EQ(a.points.size(), b.points.size());
  for (size_t i = 0; i < a.points.size(); ++i) {
    const ColmapPoint& p = a.points[i];
    const ColmapPoint& q = b.points[i];
    EXPECT_EQ(p.id, q.id);
    EXPECT_EQ(p.point_in_rig, q.point_in_rig);
    EXPECT_EQ(p.rgb, q.rgb);
    EXPECT_EQ(p.error_px, q.error_px);
    ASSERT_EQ(p.track.size(), q.track.size());
    for (size_t k = 0; k < p.track.size(); ++k) {
      EXPECT_EQ(p.track[k].camera_index, q.track[k].camera_index);
      EXPECT_NEAR(p.track[k].pixel.x(), q.track[k].pixel.x(), 1e-12);
      EXPECT_NEAR(p.track[k].pixel.y(), q.track[k].pixel.y(), 1e-12);
    }
  }
}

ColmapExportOptions Export(ColmapFormat format) {
  ColmapExportOptions o;
  o.format = format;
  return o;
}

TEST(Colmap, TextRoundTripIsLossless) {
  testing::TempDir tmp;
  const ColmapReconstruction rec = EveryModel(3);
  WriteColmapModel(tmp.path(), rec, Export(ColmapFormat::kText));
  EXPECT_TRUE(FileExists(tmp.File("cameras.txt")));
  EXPECT_TRUE(FileExists(tmp.File("images.txt")));
  EXPECT_TRUE(FileExists(tmp.File("points3D.txt")));
  const ColmapReconstruction back = ReadColmapModel(tmp.path());
  ExpectSameReconstruction(rec, back);
  EXPECT_EQ(back.image_names[0], "pin.png");
  // The exported models, as COLMAP names them.
  const std::string cameras = ReadFileToString(tmp.File("cameras.txt"));
  EXPECT_TRUE(Contains(cameras, " PINHOLE ")) << cameras;
  EXPECT_TRUE(Contains(cameras, "2 OPENCV ")) << cameras;
  EXPECT_TRUE(Contains(cameras, "3 FULL_OPENCV ")) << cameras;
  EXPECT_TRUE(Contains(cameras, "4 FULL_OPENCV ")) << cameras;
  EXPECT_TRUE(Contains(cameras, "5 OPENCV_FISHEYE ")) << cameras;
}

TEST(Colmap, BinaryRoundTripIsLossless) {
  testing::TempDir tmp;
  const ColmapReconstruction rec = EveryModel(4);
  WriteColmapModel(tmp.path(), rec, Export(ColmapFormat::kBinary));
  EXPECT_TRUE(FileExists(tmp.File("cameras.bin")));
  const ColmapReconstruction back = ReadColmapModel(tmp.path());
  ExpectSameReconstruction(rec, back);
  // Writing text into the same folder removes the binary model, which would otherwise win.
  WriteColmapModel(tmp.path(), rec, Export(ColmapFormat::kText));
  EXPECT_FALSE(FileExists(tmp.File("cameras.bin")));
  ExpectSameReconstruction(rec, ReadColmapModel(tmp.path()));
}

TEST(Colmap, BinaryLayoutMatchesColmapDocs) {
  // One PINHOLE camera, one image, no points, byte by byte: cameras.bin is
  // u64 count | u32 id | i32 model | u64 width | u64 height | f64 params[4].
  testing::TempDir tmp;
  Calibration cal;
  Camera c;
  c.name = "a";
  c.model = CameraModel::kPinhole;
  c.width = 640;
  c.height = 480;
  c.fx = c.fy = 500;
  c.cx = 319.5;
  c.cy = 239.5;
  cal.cameras.push_back(c);
  WriteColmapModel(tmp.path(), cal, Export(ColmapFormat::kBinary));
  const std::string cameras = ReadFileToString(tmp.File("cameras.bin"));
  ASSERT_EQ(cameras.size(), 8u + 4 + 4 + 8 + 8 + 4 * 8);
  EXPECT_EQ(cameras[0], 1);
  EXPECT_EQ(cameras[8], 1);   // camera id
  EXPECT_EQ(cameras[12], 1);  // PINHOLE
  EXPECT_EQ(uint8_t(cameras[16]), 640 & 0xff);
  EXPECT_EQ(uint8_t(cameras[17]), 640 >> 8);
  double cx = 0;
  std::memcpy(&cx, cameras.data() + 32 + 16, 8);
  EXPECT_EQ(cx, 320.0);  // COLMAP's pixel convention: + 0.5
  // images.bin: u64 count | u32 id | f64 q[4] (w first) | f64 t[3] | u32 camera | name\0 | u64 n.
  const std::string images = ReadFileToString(tmp.File("images.bin"));
  ASSERT_EQ(images.size(), 8u + 4 + 32 + 24 + 4 + 6 + 8);
  double qw = 0;
  std::memcpy(&qw, images.data() + 12, 8);
  EXPECT_EQ(qw, 1.0);
  EXPECT_EQ(images.substr(72, 6), std::string("a.png\0", 6));
}

// A hand-written text model with every COLMAP model sinew reads.
void WriteEveryColmapModel(const std::string& dir) {
  MakeDirectories(dir);
  WriteFileAtomic(JoinPath(dir, "cameras.txt"),
                  "# comment\n"
                  "1 SIMPLE_PINHOLE 100 80 90 50.5 40.5\n"
                  "2 PINHOLE 100 80 90 91 50.5 40.5\n"
                  "3 SIMPLE_RADIAL 100 80 90 50.5 40.5 -0.1\n"
                  "4 RADIAL 100 80 90 50.5 40.5 -0.1 0.02\n"
                  "\n"
                  "5 OPENCV 100 80 90 91 50.5 40.5 -0.1 0.02 0.001 -0.002\r\n"
                  "6 OPENCV_FISHEYE 100 80 90 91 50.5 40.5 0.1 0.02 0.003 0.004\n"
                  "7 FULL_OPENCV 100 80 90 91 50.5 40.5 -0.1 0.02 0.001 -0.002 0.03 0.1 0.2 0.3\n");
  std::string images = "# two lines per image\n";
  for (int i = 1; i <= 7; ++i) {
    images += std::to_string(i) + " 1 0 0 0 " + std::to_string(i) + " 0 0 " + std::to_string(i) +
              " cam" + std::to_string(i) + "/frame.png\n";
    images += i == 1 ? "10.5 20.5 1 3 4 -1\n" : "\n";
  }
  WriteFileAtomic(JoinPath(dir, "images.txt"), images);
  WriteFileAtomic(JoinPath(dir, "points3D.txt"), "1 1 2 3 255 0 0 0.5 1 0\n");
}

TEST(Colmap, ImportsEveryColmapModel) {
  testing::TempDir tmp;
  WriteEveryColmapModel(tmp.path());
  const ColmapReconstruction rec = ReadColmapModel(tmp.path());
  const std::vector<Camera>& c = rec.calibration.cameras;
  ASSERT_EQ(c.size(), 7u);
  // Stems repeat ("frame"), so names are the flattened image names.
  EXPECT_EQ(c[0].name, "cam1_frame");
  EXPECT_EQ(c[0].model, CameraModel::kPinhole);
  EXPECT_EQ(c[0].fx, 90);
  EXPECT_EQ(c[0].fy, 90);
  EXPECT_EQ(c[0].cx, 50);
  EXPECT_EQ(c[0].cy, 40);
  EXPECT_EQ(c[1].model, CameraModel::kPinhole);
  EXPECT_EQ(c[1].fy, 91);
  EXPECT_EQ(c[2].model, CameraModel::kOpenCV);
  EXPECT_EQ(c[2].distortion, (std::vector<double>{-0.1, 0, 0, 0, 0}));
  EXPECT_EQ(c[3].distortion, (std::vector<double>{-0.1, 0.02, 0, 0, 0}));
  EXPECT_EQ(c[4].model, CameraModel::kOpenCV);
  EXPECT_EQ(c[4].distortion, (std::vector<double>{-0.1, 0.02, 0.001, -0.002, 0}));
  EXPECT_EQ(c[5].model, CameraModel::kFisheye);
  EXPECT_EQ(c[5].distortion, (std::vector<double>{0.1, 0.02, 0.003, 0.004}));
  EXPECT_EQ(c[6].model, CameraModel::kFullOpenCV);
  EXPECT_EQ(c[6].distortion, (std::vector<double>{-0.1, 0.02, 0.001, -0.002, 0.03, 0.1, 0.2, 0.3}));
  EXPECT_EQ(c[6].cam_from_rig.translation, Eigen::Vector3d(7, 0, 0));
  ASSERT_EQ(rec.points.size(), 1u);
  ASSERT_EQ(rec.points[0].track.size(), 1u);
  EXPECT_EQ(rec.points[0].track[0].camera_index, 0);
  EXPECT_EQ(rec.points[0].track[0].pixel, Eigen::Vector2d(10, 20));
  EXPECT_EQ(rec.image_names[3], "cam4/frame.png");

  // One camera per COLMAP camera: named after the folder.
  ColmapImportOptions per_camera;
  per_camera.grouping = ColmapCameraGrouping::kPerCamera;
  per_camera.scale_to_mm = 10;
  const ColmapReconstruction rig = ReadColmapModel(tmp.path(), per_camera);
  ASSERT_EQ(rig.calibration.cameras.size(), 7u);
  EXPECT_EQ(rig.calibration.cameras[2].name, "cam3");
  EXPECT_EQ(rig.calibration.cameras[2].cam_from_rig.translation, Eigen::Vector3d(30, 0, 0));
  EXPECT_EQ(rig.points[0].point_in_rig, Eigen::Vector3d(10, 20, 30));
}

TEST(Colmap, NamesFollowStems) {
  EXPECT_EQ(CameraNamesFromImageNames({"left/0001.png", "right/0002.png"}),
            (std::vector<std::string>{"0001", "0002"}));
  EXPECT_EQ(CameraNamesFromImageNames({"left/0001.png", "right/0001.png", "x.jpg"}),
            (std::vector<std::string>{"left_0001", "right_0001", "x"}));
  EXPECT_EQ(CameraNamesFromImageNames({"a_b/c/d.png", "a/b_c/d.png", "e.png"}),
            (std::vector<std::string>{"a_b_c_d_1", "a_b_c_d_2", "e"}));
}

TEST(Colmap, PerCameraNeedsOneImagePerCamera) {
  testing::TempDir tmp;
  WriteFileAtomic(tmp.File("cameras.txt"), "1 PINHOLE 100 80 90 91 50 40\n");
  WriteFileAtomic(tmp.File("images.txt"),
                  "1 1 0 0 0 0 0 0 1 a.png\n\n2 1 0 0 0 1 0 0 1 b.png\n\n");
  EXPECT_EQ(ReadColmapModel(tmp.path()).calibration.cameras.size(), 2u);
  ColmapImportOptions o;
  o.grouping = ColmapCameraGrouping::kPerCamera;
  const std::string error = ErrorOf([&] { ReadColmapModel(tmp.path(), o); });
  EXPECT_TRUE(Contains(error, "images.txt: CAMERA_ID 1 has more than one image")) << error;
}

// Writes `text` as `file` in a copy of a good text model and returns the import error. For
// cameras.txt, cameras 2..7 are kept, so only camera 1 needs to be given.
std::string TextError(const std::string& file, const std::string& text) {
  testing::TempDir tmp;
  WriteEveryColmapModel(tmp.path());
  std::string contents = text;
  if (file == "cameras.txt" && !text.empty()) {
    const std::string good = ReadFileToString(tmp.File("cameras.txt"));
    contents += good.substr(good.find("\n2 ") + 1);
  }
  WriteFileAtomic(tmp.File(file), contents);
  return ErrorOf([&] { ReadColmapModel(tmp.path()); });
}

TEST(Colmap, BadTextFilesNameTheFileAndLine) {
  EXPECT_TRUE(Contains(TextError("cameras.txt", "1 FOV 100 80 90 91 50 40 0.1\n"),
                       "cameras.txt:1: unsupported COLMAP camera model FOV"));
  EXPECT_TRUE(Contains(TextError("cameras.txt", "1 WEIRD 100 80 90 91 50 40\n"),
                       "cameras.txt:1: unknown COLMAP camera model 'WEIRD'"));
  EXPECT_TRUE(Contains(TextError("cameras.txt", "# c\n1 PINHOLE 100 80 90 91 50\n"),
                       "cameras.txt:2: model PINHOLE expects 4 parameters, got 3"));
  EXPECT_TRUE(Contains(TextError("cameras.txt", "1 PINHOLE 100 80 90 nan 50 40\n"),
                       "cameras.txt:1: camera parameter: expected a finite number, got 'nan'"));
  EXPECT_TRUE(Contains(TextError("cameras.txt", "1 PINHOLE 100 -80 90 91 50 40\n"), "cameras.txt:1: HEIGHT"));
  EXPECT_TRUE(Contains(TextError("cameras.txt", "1 PINHOLE 0 80 90 91 50 40\n"), "bad image size 0x80"));
  EXPECT_TRUE(Contains(TextError("cameras.txt", "1 PINHOLE 100 80 -90 91 50 40\n"),
                       "expected a positive focal length"));
  EXPECT_TRUE(Contains(TextError("cameras.txt", ""), "images.txt: image 1 ('cam1/frame.png') refers to "
                                                     "CAMERA_ID 1"));
  EXPECT_TRUE(Contains(TextError("images.txt", "1 1 0 0 0 0 0 0 1 a.png\n"),
                       "images.txt:1: truncated file: image 1 has no POINTS2D line"));
  EXPECT_TRUE(Contains(TextError("images.txt", "1 1 0 0 0 0 0 0 1 a.png\n1 2\n"),
                       "images.txt:2: POINTS2D: expected X Y POINT3D_ID triplets"));
  EXPECT_TRUE(Contains(TextError("images.txt", "1 0 0 0 0 0 0 0 1 a.png\n\n"), "quaternion QW QX QY QZ is zero"));
  EXPECT_TRUE(Contains(TextError("images.txt", "1 1 0 0\n"), "images.txt:1: expected IMAGE_ID"));
  EXPECT_TRUE(Contains(TextError("images.txt", "# nothing\n"), "images.txt: the model has no images"));
  EXPECT_TRUE(Contains(TextError("images.txt", "1 1 0 0 0 0 0 0 1 a.png\n\n1 1 0 0 0 0 0 0 1 b.png\n\n"),
                       "images.txt:3: duplicate IMAGE_ID 1"));
  EXPECT_TRUE(Contains(TextError("points3D.txt", "1 1 2 3 255 0 0 0.5 9 0\n"),
                       "points3D.txt: point 1: track refers to IMAGE_ID 9"));
  EXPECT_TRUE(Contains(TextError("points3D.txt", "1 1 2 3 255 0 0 0.5 1 5\n"),
                       "points3D.txt: point 1: POINT2D_IDX 5 out of range for image 1 (2 points2D)"));
  EXPECT_TRUE(Contains(TextError("points3D.txt", "1 1 2 3 256 0 0 0.5\n"), "points3D.txt:1: colour"));
  EXPECT_TRUE(Contains(TextError("points3D.txt", "1 1 2 3 255 0 0 0.5 1\n"), "points3D.txt:1: expected POINT3D_ID"));
  EXPECT_TRUE(Contains(TextError("points3D.txt", "\x01\x02 garbage\n"), "points3D.txt:1: expected POINT3D_ID"));
  // Missing folder or files.
  testing::TempDir tmp;
  EXPECT_TRUE(Contains(ErrorOf([&] { ReadColmapModel(tmp.File("none")); }), "not a directory"));
  EXPECT_TRUE(Contains(ErrorOf([&] { ReadColmapModel(tmp.path()); }), "no cameras.bin or cameras.txt"));
  WriteFileAtomic(tmp.File("cameras.txt"), "");
  EXPECT_TRUE(Contains(ErrorOf([&] { ReadColmapModel(tmp.path()); }), "images.txt: missing file"));
}

TEST(Colmap, TruncatedBinaryFilesAreInputErrors) {
  testing::TempDir tmp;
  const std::string good = tmp.File("good"), bad = tmp.File("bad");
  ColmapReconstruction rec = EveryModel(5);
  rec.points.resize(6);
  WriteColmapModel(good, rec, Export(ColmapFormat::kBinary));
  WriteColmapModel(bad, rec, Export(ColmapFormat::kBinary));
  int checked = 0;
  for (const char* file : {"cameras.bin", "images.bin", "points3D.bin"}) {
    const std::string bytes = ReadFileToString(JoinPath(good, file));
    for (size_t length = 0; length < bytes.size(); ++length) {
      WriteFileAtomic(JoinPath(bad, file), bytes.substr(0, length));
      const std::string error = ErrorOf([&] { ReadColmapModel(bad); });
      ASSERT_TRUE(Contains(error, JoinPath(bad, file))) << file << " cut at " << length << ": " << error;
      ++checked;
    }
    // Extra bytes are rejected as well.
    WriteFileAtomic(JoinPath(bad, file), bytes + "x");
    EXPECT_TRUE(Contains(ErrorOf([&] { ReadColmapModel(bad); }), "unexpected bytes")) << file;
    WriteFileAtomic(JoinPath(bad, file), bytes);
  }
  ExpectSameReconstruction(rec, ReadColmapModel(bad));
  EXPECT_GT(checked, 1000);
}

// Copies a good binary model, overwrites `size` bytes of `file` at `offset` with `value`.
std::string PatchedBinaryError(const std::string& file, size_t offset, uint64_t value, int size) {
  testing::TempDir tmp;
  ColmapReconstruction rec = EveryModel(6);
  rec.points.resize(3);
  WriteColmapModel(tmp.path(), rec, Export(ColmapFormat::kBinary));
  std::string bytes = ReadFileToString(tmp.File(file));
  for (int i = 0; i < size; ++i) bytes[offset + i] = char((value >> (8 * i)) & 0xff);
  WriteFileAtomic(tmp.File(file), bytes);
  return ErrorOf([&] { ReadColmapModel(tmp.path()); });
}

TEST(Colmap, BadBinaryFilesNameTheFile) {
  // Counts far beyond the file's size: no allocation, an error.
  std::string e = PatchedBinaryError("cameras.bin", 0, uint64_t(1) << 62, 8);
  EXPECT_TRUE(Contains(e, "cameras.bin: byte 8: number of cameras 4611686018427387904 does not fit")) << e;
  e = PatchedBinaryError("images.bin", 0, 1000000, 8);
  EXPECT_TRUE(Contains(e, "images.bin: byte 8: number of images 1000000 does not fit")) << e;
  e = PatchedBinaryError("points3D.bin", 0, ~uint64_t(0), 8);
  EXPECT_TRUE(Contains(e, "points3D.bin")) << e;
  // Model id of the first camera: unknown, and a COLMAP model sinew does not support.
  e = PatchedBinaryError("cameras.bin", 12, 99, 4);
  EXPECT_TRUE(Contains(e, "cameras.bin: byte 8: camera 1: unknown camera model id 99")) << e;
  e = PatchedBinaryError("cameras.bin", 12, 10, 4);
  EXPECT_TRUE(Contains(e, "unsupported camera model THIN_PRISM_FISHEYE")) << e;
  // A model id with a different parameter count than written: the records no longer line up.
  e = PatchedBinaryError("cameras.bin", 12, 6, 4);
  EXPECT_TRUE(Contains(e, "cameras.bin")) << e;
  // First image's camera id.
  e = PatchedBinaryError("images.bin", 8 + 4 + 56, 77, 4);
  EXPECT_TRUE(Contains(e, "refers to CAMERA_ID 77")) << e;
  // A NaN in the first image's quaternion.
  e = PatchedBinaryError("images.bin", 12, 0x7ff8000000000000ull, 8);
  EXPECT_TRUE(Contains(e, "images.bin: byte 12: quaternion is not a finite number")) << e;
  // A track element's image id (point 1: count 8 + id 8 + xyz 24 + rgb 3 + error 8 + length 8).
  e = PatchedBinaryError("points3D.bin", 8 + 51, 4242, 4);
  EXPECT_TRUE(Contains(e, "track refers to IMAGE_ID 4242")) << e;
}

TEST(Colmap, ExportRejectsBadInput) {
  ColmapReconstruction rec = EveryModel(7);
  testing::TempDir tmp;
  rec.points[0].track.push_back({9, Eigen::Vector2d(1, 2)});
  EXPECT_TRUE(Contains(ErrorOf([&] { WriteColmapModel(tmp.path(), rec); }), "observed by camera index 9"));
  rec = EveryModel(7);
  rec.points[1].id = rec.points[0].id;
  EXPECT_TRUE(Contains(ErrorOf([&] { WriteColmapModel(tmp.path(), rec); }), "duplicate point id"));
  rec = EveryModel(7);
  rec.calibration.cameras[0].fx = -1;
  EXPECT_TRUE(Contains(ErrorOf([&] { WriteColmapModel(tmp.path(), rec); }), "fx"));
  EXPECT_TRUE(Contains(ErrorOf([&] { WriteColmapModel(tmp.path(), Calibration()); }), "no cameras"));
  ColmapExportOptions o;
  o.scale_from_mm = 0;
  EXPECT_TRUE(Contains(ErrorOf([&] { WriteColmapModel(tmp.path(), EveryModel(7), o); }), "scale_from_mm"));
}

TEST(Colmap, CameraConversionKeepsTheProjection) {
  // Every sinew model through COLMAP's parameters and back projects every point identically.
  const ColmapReconstruction rec = EveryModel(8);
  Random random(1);
  for (const Camera& c : rec.calibration.cameras) {
    ColmapModel model;
    std::vector<double> params;
    CameraToColmap(c, &model, &params);
    EXPECT_EQ(int(params.size()), NumColmapParams(model));
    EXPECT_EQ(ColmapModelFromString(ToString(model)), model);
    const Camera back = CameraFromColmap(model, c.width, c.height, params);
    for (int i = 0; i < 50; ++i) {
      const Eigen::Vector3d x(random.Uniform(-1, 1), random.Uniform(-1, 1), random.Uniform(1, 3));
      Eigen::Vector2d a, b;
      ASSERT_TRUE(c.ProjectFromCamera(x, &a));
      ASSERT_TRUE(back.ProjectFromCamera(x, &b));
      EXPECT_LT((a - b).norm(), 1e-9) << c.name;
    }
  }
  EXPECT_TRUE(Contains(ErrorOf([] { CameraFromColmap(ColmapModel::kOpenCV, 10, 10, {1, 2}); }),
                       "OPENCV expects 8 parameters, got 2"));
}

// ---------------------------------------------------------------------------------------------
// Through the real colmap program.

std::string ColmapOrEmpty() { return FindColmap("colmap"); }

int RunColmapTool(const std::string& args, std::string* output) {
  return testing::RunCommand("QT_QPA_PLATFORM=offscreen colmap " + args, output);
}

TEST(ColmapProgram, ModelConverterRoundTripIsLossless) {
  if (ColmapOrEmpty().empty()) GTEST_SKIP() << "colmap is not installed (apt-get install colmap)";
  testing::TempDir tmp;
  ColmapReconstruction rec = EveryModel(9);
  // Image names in folders: the cameras are still named after their stems.
  for (const Camera& c : rec.calibration.cameras) rec.image_names.push_back("rig/" + c.name + ".jpg");
  // sinew text -> colmap BIN -> sinew, and sinew binary -> colmap TXT -> sinew.
  WriteColmapModel(tmp.File("a_txt"), rec, Export(ColmapFormat::kText));
  MakeDirectories(tmp.File("b_bin"));
  std::string output;
  ASSERT_EQ(RunColmapTool("model_converter --input_path " + tmp.File("a_txt") + " --output_path " +
                              tmp.File("b_bin") + " --output_type BIN",
                          &output),
            0)
      << output;
  ASSERT_TRUE(FileExists(tmp.File("b_bin/cameras.bin")));
  ExpectSameReconstruction(rec, ReadColmapModel(tmp.File("b_bin")), true);

  WriteColmapModel(tmp.File("c_bin"), rec, Export(ColmapFormat::kBinary));
  MakeDirectories(tmp.File("d_txt"));
  ASSERT_EQ(RunColmapTool("model_converter --input_path " + tmp.File("c_bin") + " --output_path " +
                              tmp.File("d_txt") + " --output_type TXT",
                          &output),
            0)
      << output;
  ASSERT_TRUE(FileExists(tmp.File("d_txt/cameras.txt")));
  ExpectSameReconstruction(rec, ReadColmapModel(tmp.File("d_txt")), true);
}

// A textured scene for structure from motion: a box on a ground plane (z = 0, z up), seen by a
// ring of cameras. Rendered by casting 2x2 sample rays per pixel through the true (distorted)
// camera; the texture is band-limited noise at three scales, so SIFT finds many features.
class TexturedScene {
 public:
  explicit TexturedScene(uint64_t seed) {
    cv::RNG rng(seed);
    texture_ = cv::Mat::zeros(kTextureSize, kTextureSize, CV_32F);
    for (double sigma : {1.5, 4.0, 12.0}) {
      cv::Mat noise(kTextureSize, kTextureSize, CV_32F);
      rng.fill(noise, cv::RNG::NORMAL, 0.0, 1.0);
      cv::GaussianBlur(noise, noise, cv::Size(0, 0), sigma);
      cv::Scalar mean, stddev;
      cv::meanStdDev(noise, mean, stddev);
      texture_ += noise / stddev[0];
    }
    cv::normalize(texture_, texture_, 0.1, 0.9, cv::NORM_MINMAX);
  }

  cv::Mat Render(const Camera& camera) const {
    const Eigen::Matrix3d Rt = camera.cam_from_rig.rotation.transpose();
    const Eigen::Vector3d origin = camera.Center();
    cv::Mat image(camera.height, camera.width, CV_8U);
    for (int y = 0; y < camera.height; ++y) {
      for (int x = 0; x < camera.width; ++x) {
        double sum = 0;
        for (int s = 0; s < 4; ++s) {
          const Eigen::Vector2d pixel(x - 0.25 + 0.5 * (s % 2), y - 0.25 + 0.5 * (s / 2));
          sum += Shade(origin, Rt * camera.Unproject(pixel));
        }
        image.at<uint8_t>(y, x) = cv::saturate_cast<uint8_t>(255.0 * sum / 4);
      }
    }
    return image;
  }

 private:
  static constexpr int kTextureSize = 1024;
  static constexpr double kMmPerTexel = 0.7;

  double Texture(double u_mm, double v_mm) const {
    const double u = u_mm / kMmPerTexel + kTextureSize / 2, v = v_mm / kMmPerTexel + kTextureSize / 2;
    const int iu = std::clamp(int(std::floor(u)), 0, kTextureSize - 2);
    const int iv = std::clamp(int(std::floor(v)), 0, kTextureSize - 2);
    const double fu = std::clamp(u - iu, 0.0, 1.0), fv = std::clamp(v - iv, 0.0, 1.0);
    const auto t = [&](int r, int c) { return double(texture_.at<float>(r, c)); };
    return (1 - fv) * ((1 - fu) * t(iv, iu) + fu * t(iv, iu + 1)) +
           fv * ((1 - fu) * t(iv + 1, iu) + fu * t(iv + 1, iu + 1));
  }

  // Box [-80, 80] x [-60, 60] x [0, 100] mm on the plane z = 0 (|x|, |y| < 420 mm).
  double Shade(const Eigen::Vector3d& o, const Eigen::Vector3d& d) const {
    const Eigen::Vector3d lo(-80, -60, 0), hi(80, 60, 100);
    double t_near = -INFINITY, t_far = INFINITY;
    int axis = -1;
    for (int k = 0; k < 3; ++k) {
      const double t1 = (lo[k] - o[k]) / d[k], t2 = (hi[k] - o[k]) / d[k];
      const double a = std::min(t1, t2), b = std::max(t1, t2);
      if (a > t_near) {
        t_near = a;
        axis = k;
      }
      t_far = std::min(t_far, b);
    }
    if (t_near <= t_far && t_near > 0) {
      const Eigen::Vector3d p = o + t_near * d;
      // Each face its own part of the texture and its own brightness.
      if (axis == 2) return 0.95 * Texture(p.x() + 300, p.y() - 250);
      if (axis == 0) return (p.x() > 0 ? 0.85 : 0.7) * Texture(p.y() - 300, p.z() + 200 * (p.x() > 0));
      return (p.y() > 0 ? 0.8 : 0.75) * Texture(p.x() + 250, p.z() + 250 + 150 * (p.y() > 0));
    }
    if (d.z() < 0) {
      const double t = -o.z() / d.z();
      const Eigen::Vector3d p = o + t * d;
      if (std::abs(p.x()) < 340 && std::abs(p.y()) < 340) return 0.6 * Texture(p.x(), p.y());
    }
    return 0.3;
  }

  cv::Mat texture_;
};

// Cameras on an arc 520 mm from the box, 35 degrees up, looking at its centre.
Calibration RingRig(int count) {
  Calibration rig;
  for (int i = 0; i < count; ++i) {
    Camera c;
    c.name = "cam" + std::to_string(i);
    c.model = CameraModel::kOpenCV;
    c.width = 640;
    c.height = 480;
    c.fx = 540;
    c.fy = 540;
    c.cx = 321.3;
    c.cy = 238.2;
    c.distortion = {-0.08, 0.01, 0, 0, 0};
    const double azimuth = -0.8 + 1.6 * i / (count - 1), elevation = 0.6 + 0.1 * (i % 2);
    const Eigen::Vector3d target(0, 0, 40);
    const Eigen::Vector3d center = target + 520 * Eigen::Vector3d(std::sin(azimuth) * std::cos(elevation),
                                                                  -std::cos(azimuth) * std::cos(elevation),
                                                                  std::sin(elevation));
    const Eigen::Vector3d z = (target - center).normalized();
    const Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
    const Eigen::Vector3d y = z.cross(x);
    Eigen::Matrix3d cam_from_world;
    cam_from_world.row(0) = x;
    cam_from_world.row(1) = y;
    cam_from_world.row(2) = z;
    c.cam_from_rig = Rigid3d(cam_from_world, -cam_from_world * center);
    rig.cameras.push_back(c);
  }
  return rig;
}

TEST(ColmapProgram, RunnerRecoversARigsRelativePoses) {
  if (ColmapOrEmpty().empty()) GTEST_SKIP() << "colmap is not installed (apt-get install colmap)";
  const auto start = std::chrono::steady_clock::now();
  testing::TempDir tmp;
  const Calibration truth = RingRig(8);
  const TexturedScene scene(11);
  MakeDirectories(tmp.File("images"));
  for (const Camera& c : truth.cameras) {
    ASSERT_TRUE(media::WriteImage(tmp.File("images/" + c.name + ".png"), scene.Render(c)));
  }
  ColmapRunOptions options;
  options.image_dir = tmp.File("images");
  options.work_dir = tmp.File("work");
  options.known_intrinsics = truth;
  options.known_distance_mm = (truth.cameras[0].Center() - truth.cameras[7].Center()).norm();
  options.scale_camera_a = "cam0";
  options.scale_camera_b = "cam7";
  // Plenty for 640x480 and keeps exhaustive matching quick on 2 cores.
  options.max_num_features = 2048;
  const ColmapRunSummary summary = RunColmap(options);
  EXPECT_TRUE(FileExists(summary.log_path));
  EXPECT_TRUE(summary.unregistered_images.empty());
  EXPECT_TRUE(summary.intrinsics_fixed);
  EXPECT_EQ(summary.rig_camera, "cam0");
  const Calibration& got = summary.reconstruction.calibration;
  ASSERT_EQ(got.cameras.size(), 8u);
  EXPECT_GT(summary.reconstruction.points.size(), 500u);
  EXPECT_LT(summary.mean_reprojection_error_px, 1.0);

  // Relative poses cam_from_cam0 against the truth. Tolerance: 0.1 degree and 1 mm at a 520 mm
  // working distance and a ~570 mm longest baseline (measured 0.026-0.038 degree,
  // 0.15-0.22 mm over runs; colmap's threads make it vary).
  const Rigid3d cam0_from_world_inv = truth.cameras[0].cam_from_rig.Inverse();
  double worst_rotation = 0, worst_center = 0;
  for (const Camera& c : got.cameras) {
    const Camera& t = truth.Get(c.name);
    const Rigid3d expected = t.cam_from_rig * cam0_from_world_inv;
    EXPECT_EQ(c.fx, t.fx) << "intrinsics were fixed";
    const double rotation = RotationAngleBetween(c.cam_from_rig.rotation, expected.rotation);
    const double center = (c.Center() - (-(expected.rotation.transpose() * expected.translation))).norm();
    worst_rotation = std::max(worst_rotation, rotation);
    worst_center = std::max(worst_center, center);
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("[ measured ] %zu points, mean error %.3f px, worst rotation %.4f deg, worst centre "
              "%.3f mm, colmap %.1f s, total %.1f s\n",
              summary.reconstruction.points.size(), summary.mean_reprojection_error_px,
              worst_rotation * 180 / M_PI, worst_center, summary.seconds, seconds);
  EXPECT_LT(worst_rotation, 0.1 * M_PI / 180);
  EXPECT_LT(worst_center, 1.0);

  // The points lie on the scene: on the plane z = 0 or the box, in cam0's frame.
  int on_scene = 0;
  for (const ColmapPoint& p : summary.reconstruction.points) {
    const Eigen::Vector3d w = truth.cameras[0].cam_from_rig.Inverse() * p.point_in_rig;
    const bool on_plane = std::abs(w.z()) < 2;
    const bool on_box = w.x() > -82 && w.x() < 82 && w.y() > -62 && w.y() < 62 && w.z() > -2 && w.z() < 102;
    on_scene += on_plane || on_box;
  }
  EXPECT_GT(on_scene, 0.98 * summary.reconstruction.points.size());
}

TEST(ColmapRunner, MissingProgramIsAClearError) {
  testing::TempDir tmp;
  ColmapRunOptions options;
  options.image_dir = tmp.path();
  options.work_dir = tmp.File("work");
  options.colmap_binary = "colmap-not-installed-here";
  const std::string error = ErrorOf([&] { RunColmap(options); });
  EXPECT_TRUE(Contains(error, "colmap is not installed")) << error;
  EXPECT_TRUE(Contains(error, "apt-get install colmap")) << error;
  EXPECT_FALSE(FileExists(tmp.File("work"))) << "nothing is written before colmap is found";
}

TEST(ColmapRunner, OptionsCheckNamesTheField) {
  testing::TempDir tmp;
  ColmapRunOptions good;
  good.image_dir = tmp.path();
  good.work_dir = tmp.File("w");
  good.Check();
  const auto error_with = [&](const std::function<void(ColmapRunOptions*)>& edit) {
    ColmapRunOptions o = good;
    edit(&o);
    return ErrorOf([&] { o.Check(); });
  };
  EXPECT_TRUE(Contains(error_with([](ColmapRunOptions* o) { o->image_dir = "/nonexistent"; }), "image_dir"));
  EXPECT_TRUE(Contains(error_with([](ColmapRunOptions* o) { o->work_dir = ""; }), "work_dir"));
  EXPECT_TRUE(Contains(error_with([](ColmapRunOptions* o) { o->camera_model = "FOV"; }), "camera_model"));
  EXPECT_TRUE(Contains(error_with([](ColmapRunOptions* o) { o->known_distance_mm = -1; }), "known_distance_mm"));
  EXPECT_TRUE(Contains(error_with([](ColmapRunOptions* o) {
                         o->known_distance_mm = 10;
                         o->scale_camera_a = "a";
                       }),
                       "scale_camera_a/b"));
  EXPECT_TRUE(Contains(error_with([](ColmapRunOptions* o) { o->known_distance_mm = 10; }), "scale_point_a/b"));
  EXPECT_TRUE(Contains(error_with([](ColmapRunOptions* o) { o->threads = 0; }), "threads"));
  EXPECT_TRUE(Contains(error_with([](ColmapRunOptions* o) { o->max_num_features = 0; }), "max_num_features"));
  EXPECT_TRUE(Contains(error_with([](ColmapRunOptions* o) { o->min_registered_images = 1; }),
                       "min_registered_images"));
}

TEST(ColmapRunner, ReframeMovesTheRigToACamera) {
  ColmapReconstruction rec = EveryModel(12);
  const ColmapReconstruction before = rec;
  ReframeReconstruction(2, 3.0, &rec);
  EXPECT_LT((rec.calibration.cameras[2].cam_from_rig.rotation - Eigen::Matrix3d::Identity()).norm(), 1e-15);
  EXPECT_EQ(rec.calibration.cameras[2].cam_from_rig.translation, Eigen::Vector3d::Zero());
  // Every point keeps its camera-space position (times the scale) in every camera.
  for (size_t p = 0; p < rec.points.size(); ++p) {
    for (size_t c = 0; c < rec.calibration.cameras.size(); ++c) {
      const Eigen::Vector3d a = 3.0 * (before.calibration.cameras[c].cam_from_rig * before.points[p].point_in_rig);
      const Eigen::Vector3d b = rec.calibration.cameras[c].cam_from_rig * rec.points[p].point_in_rig;
      EXPECT_LT((a - b).norm(), 1e-9);
    }
  }
}

// The CLI: export -> import through files, and the colmap command's argument checks.
TEST(CalibrateCli, ExportImportColmap) {
  const std::string sinew = testing::SinewBinary();
  ASSERT_TRUE(FileExists(sinew)) << "sinew binary not built: " << sinew;
  testing::TempDir tmp;
  const ColmapReconstruction rec = EveryModel(13);
  WriteCalibration(tmp.File("cal.json"), rec.calibration);
  std::string out;
  ASSERT_EQ(testing::RunCommand(sinew + " calibrate export-colmap --calibration " + tmp.File("cal.json") +
                                    " --out " + tmp.File("model") + " --binary",
                                &out),
            0)
      << out;
  EXPECT_TRUE(FileExists(tmp.File("model/images.bin")));
  ASSERT_EQ(testing::RunCommand(sinew + " calibrate import-colmap --model " + tmp.File("model") +
                                    " --out " + tmp.File("back.json"),
                                &out),
            0)
      << out;
  ColmapReconstruction back;
  back.calibration = ReadCalibration(tmp.File("back.json"));
  ColmapReconstruction expected;
  expected.calibration = rec.calibration;
  ExpectSameReconstruction(expected, back);
  // Bad input: exit 2 with the file named.
  EXPECT_EQ(testing::RunCommand(sinew + " calibrate import-colmap --model " + tmp.File("nothing") +
                                    " --out " + tmp.File("x.json"),
                                &out),
            2);
  EXPECT_TRUE(Contains(out, "nothing: not a directory")) << out;
  EXPECT_EQ(testing::RunCommand(sinew + " calibrate colmap --images " + tmp.path() + " --out " +
                                    tmp.File("y.json") + " --known-distance-mm 100",
                                &out),
            2);
  EXPECT_TRUE(Contains(out, "--known-distance-mm needs --between")) << out;
}

}  // namespace
}  // namespace sinew
