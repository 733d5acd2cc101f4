// `sinew shot import` end to end: a synthetic shot's rendered plates, written out as a studio
// would deliver them (videos, renamed image sequences, frame offsets), imported and tracked, agree
// with the synthetic shot's own tracking; its truth markers, written as a studio C3D (foreign
// labels, metres, Z-up axes), imported with a name map, are the same markers and solve like the
// triangulated shot; bad input exits 2 and leaves nothing.
#include "capture/shot_import.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "calibration/camera.h"
#include "capture/c3d.h"
#include "capture/marker_layout.h"
#include "capture/shot.h"
#include "capture/stabilization.h"
#include "capture/tracks.h"
#include "core/file.h"
#include "core/json.h"
#include "core/media.h"
#include "core/npy.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

using testing::RunCommand;

std::string Sinew() { return testing::SinewBinary() + " -q "; }

// Runs a sinew command line; fails the test (and returns false) unless it exits 0.
bool RunSinew(const std::string& args, std::string* out = nullptr) {
  std::string log;
  const int rc = RunCommand(Sinew() + args, &log);
  if (out) *out = log;
  if (rc != 0) ADD_FAILURE() << "sinew " << args << " exited " << rc << ":\n" << log;
  return rc == 0;
}

// One actor, a puppet, a 12-frame shot with plates (tracked) and a 30-frame shot without, made
// with the binary as a user would.
class ImportData {
 public:
  static ImportData& Get() {
    static ImportData data;
    return data;
  }
  std::string root, actor, puppet, plates_shot, markers_shot;
  std::vector<std::string> cameras;

 private:
  ImportData() {
    const char* base = std::getenv("SINEW_TEST_TMP");
    root = std::string(base ? base : std::filesystem::temp_directory_path().string()) +
           "/ShotImportData-" + std::to_string(::getpid());
    std::filesystem::remove_all(root);
    MakeDirectories(root);
    actor = JoinPath(root, "actor");
    puppet = JoinPath(root, "puppet");
    plates_shot = JoinPath(root, "plates_shot");
    markers_shot = JoinPath(root, "markers_shot");
    RunSinew("synth actor --out " + actor + " --vertices 2000 --frames 400 --threads 2");
    RunSinew("train --actor " + actor + "/actor --dataset " + actor + "/dataset --out " + puppet +
             " --ae-epochs 20 --strain-alternations 2 --facs-shapes 20 --threads 2");
    RunSinew("synth shot --actor " + actor + " --out " + plates_shot +
             " --frames 12 --plates --width 720 --height 1280 --seed 7 --threads 2");
    RunSinew("track --shot " + plates_shot + " --actor " + actor);
    RunSinew("synth shot --actor " + actor + " --out " + markers_shot +
             " --frames 30 --seed 5 --threads 2");
    for (const auto& [camera, pattern] : ReadShot(plates_shot).plates) cameras.push_back(camera);
  }
  ~ImportData() {
    std::error_code ec;
    if (!std::getenv("SINEW_KEEP_TEST_TMP")) std::filesystem::remove_all(root, ec);
  }
};

cv::Mat Plate(const ShotInfo& shot, const std::string& camera, int frame) {
  return media::ReadImage(shot.PlatePath(camera, frame), cv::IMREAD_UNCHANGED);
}

// Writes a camera's plates as a video: `leading` black frames first, one black frame last.
bool WriteVideo(const std::string& path,
                int fourcc,
                const ShotInfo& shot,
                const std::string& camera,
                int leading) {
  const cv::Mat first = Plate(shot, camera, shot.first_frame);
  media::VideoWriter video;
  if (!video.Open(path, fourcc, shot.fps, first.size(), /*color=*/false)) return false;
  const cv::Mat black = cv::Mat::zeros(first.size(), CV_8UC1);
  for (int k = 0; k < leading; ++k) video.Write(black);
  for (int f = 0; f < shot.frame_count; ++f) video.Write(Plate(shot, camera, shot.first_frame + f));
  video.Write(black);
  return true;
}

// Tracks of two shots compared sample by sample: distance of samples both have, and samples only
// one has.
struct TrackAgreement {
  long both = 0, only_one = 0;
  std::vector<double> distance_px;
  double Max() const {
    return distance_px.empty() ? 0 : *std::max_element(distance_px.begin(), distance_px.end());
  }
  double Percentile(double q) const {
    if (distance_px.empty()) return 0;
    std::vector<double> d = distance_px;
    std::sort(d.begin(), d.end());
    return d[std::min(d.size() - 1, size_t(q * d.size()))];
  }
};

void Compare(const std::string& a_csv,
             const std::string& b_csv,
             const std::string& camera,
             const std::vector<std::string>& markers,
             TrackAgreement* out) {
  const Tracks2d a = ReadTracks2dCsv(a_csv, camera, 60, markers);
  const Tracks2d b = ReadTracks2dCsv(b_csv, camera, 60, markers);
  const int first = std::min(a.first_frame, b.first_frame);
  const int last = std::max(a.first_frame + a.num_frames(), b.first_frame + b.num_frames());
  for (int frame = first; frame < last; ++frame) {
    const int ra = frame - a.first_frame, rb = frame - b.first_frame;
    for (int m = 0; m < int(markers.size()); ++m) {
      const bool va = ra >= 0 && ra < a.num_frames() && a.Valid(ra, m);
      const bool vb = rb >= 0 && rb < b.num_frames() && b.Valid(rb, m);
      if (va && vb) {
        ++out->both;
        out->distance_px.push_back(
            std::hypot(a.x_px(ra, m) - b.x_px(rb, m), a.y_px(ra, m) - b.y_px(rb, m)));
      } else if (va || vb) {
        ++out->only_one;
      }
    }
  }
}

// Distances of every tracked sample of a shot's tracks2d/ to its marker's true projection (the
// synthetic shot's truth/markers3d.npy through its calibration), pixels.
std::vector<double> ErrorsAgainstTruth(const std::string& truth_shot,
                                       const std::string& tracked_shot,
                                       const std::vector<std::string>& cameras,
                                       const std::vector<std::string>& markers) {
  const NpyArray truth = ReadNpy(JoinPath(truth_shot, "truth/markers3d.npy"));
  const int M = int(truth.shape[1]);
  const Calibration calibration = ReadCalibration(JoinPath(truth_shot, "calibration.json"));
  std::vector<double> errors;
  for (const std::string& camera : cameras) {
    const Tracks2d t =
        ReadTracks2dCsv(JoinPath(tracked_shot, "tracks2d/" + camera + ".csv"), camera, 60, markers);
    for (int r = 0; r < t.num_frames(); ++r) {
      const int f = t.first_frame + r;
      for (int m = 0; m < t.num_markers(); ++m) {
        if (!t.Valid(r, m)) continue;
        const int64_t k = (int64_t(f) * M + m) * 3;
        Eigen::Vector2d px;
        if (!calibration.Get(camera).Project(
                Eigen::Vector3d(truth.At(k), truth.At(k + 1), truth.At(k + 2)), &px))
          continue;
        errors.push_back((px - Eigen::Vector2d(t.x_px(r, m), t.y_px(r, m))).norm());
      }
    }
  }
  return errors;
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, size_t(q * v.size()))];
}

std::vector<std::string> LayoutNames(const ImportData& d) {
  return ReadMarkerLayout(JoinPath(d.actor, "actor/markers.json")).Names();
}

// Lossless delivery: an FFV1 video with two leading frames, a renamed sequence numbered from
// 1001, a glob over unpadded names and a TIFF sequence. The plates come back bit for bit, so
// sinew track gives the synthetic shot's tracks exactly.
TEST(ShotImportEndToEnd, FootageTracksLikeTheSyntheticShot) {
  const ImportData& d = ImportData::Get();
  ASSERT_EQ(d.cameras.size(), 4u);
  testing::TempDir tmp;
  const ShotInfo shot = ReadShot(d.plates_shot);
  const std::string video = tmp.File("upper_left.mkv");
  ASSERT_TRUE(WriteVideo(video, media::Fourcc('F', 'F', 'V', '1'), shot, d.cameras[0], 2))
      << "OpenCV cannot write FFV1";
  MakeDirectories(tmp.File("seq"));
  MakeDirectories(tmp.File("glob"));
  MakeDirectories(tmp.File("tif"));
  for (int f = 0; f < shot.frame_count; ++f) {
    char name[64];
    std::snprintf(name, sizeof(name), "seq/take_%04d.png", 1001 + f);
    std::filesystem::copy_file(shot.PlatePath(d.cameras[1], f), tmp.File(name));
    std::filesystem::copy_file(shot.PlatePath(d.cameras[2], f),
                               tmp.File("glob/frame_" + std::to_string(f + 1) + ".png"));
    std::snprintf(name, sizeof(name), "tif/%03d.tif", f);
    ASSERT_TRUE(media::WriteImage(tmp.File(name), Plate(shot, d.cameras[3], f)));
  }
  const std::string out = tmp.File("imported");
  std::string log;
  ASSERT_TRUE(RunSinew("shot import --out " + out + " --calibration " +
                           shot.Path("calibration.json") + " --camera " + d.cameras[0] + "=" +
                           video + "@2 --camera " + d.cameras[1] + "=" +
                           tmp.File("seq/take_%04d.png") + "@1001 --camera '" + d.cameras[2] + "=" +
                           tmp.File("glob/frame_*.png") + "' --camera " + d.cameras[3] + "=" +
                           tmp.File("tif/%03d.tif"),
                       &log));
  EXPECT_NE(log.find("shot frames 0..11 at 60 fps (video)"), std::string::npos) << log;
  const ShotInfo imported = ReadShot(out);
  EXPECT_EQ(imported.first_frame, 0);
  EXPECT_EQ(imported.frame_count, 12);
  EXPECT_EQ(imported.fps, 60);
  for (const std::string& camera : d.cameras) {
    for (int f = 0; f < 12; ++f) {
      const cv::Mat a = Plate(shot, camera, f), b = Plate(imported, camera, f);
      ASSERT_EQ(b.type(), a.type()) << camera << " " << f;
      ASSERT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0) << camera << " " << f;
    }
  }
  ASSERT_TRUE(RunSinew("track --shot " + out + " --actor " + d.actor));
  TrackAgreement agreement;
  for (const std::string& camera : d.cameras) {
    Compare(JoinPath(d.plates_shot, "tracks2d/" + camera + ".csv"),
            JoinPath(out, "tracks2d/" + camera + ".csv"), camera, LayoutNames(d), &agreement);
  }
  std::printf("[ footage  ] lossless: %ld samples in both, %ld in one only, max %.3g px\n",
              agreement.both, agreement.only_one, agreement.Max());
  EXPECT_GT(agreement.both, 10000);
  EXPECT_EQ(agreement.only_one, 0);
  EXPECT_EQ(agreement.Max(), 0.0);
}

// Lossy delivery: every camera as an MPEG-4 video, one with three leading frames. Tracking
// agrees within the codec's blur of the dots.
TEST(ShotImportEndToEnd, CompressedVideoTracksWithinTolerance) {
  const ImportData& d = ImportData::Get();
  testing::TempDir tmp;
  const ShotInfo shot = ReadShot(d.plates_shot);
  std::string cameras;
  for (size_t c = 0; c < d.cameras.size(); ++c) {
    const std::string path = tmp.File(d.cameras[c] + ".mp4");
    const int leading = c == 1 ? 3 : 0;
    ASSERT_TRUE(
        WriteVideo(path, media::Fourcc('m', 'p', '4', 'v'), shot, d.cameras[c], leading))
        << "OpenCV cannot write MPEG-4";
    cameras += " --camera " + d.cameras[c] + "=" + path + "@" + std::to_string(leading);
  }
  const std::string out = tmp.File("imported");
  // The videos run one frame past the shot: --frames keeps the shot's length.
  ASSERT_TRUE(RunSinew("shot import --out " + out + " --calibration " +
                       shot.Path("calibration.json") + cameras + " --frames 12"));
  ASSERT_TRUE(RunSinew("track --shot " + out + " --actor " + d.actor));
  TrackAgreement agreement;
  for (const std::string& camera : d.cameras) {
    Compare(JoinPath(d.plates_shot, "tracks2d/" + camera + ".csv"),
            JoinPath(out, "tracks2d/" + camera + ".csv"), camera, LayoutNames(d), &agreement);
  }
  const double only_one =
      double(agreement.only_one) / std::max(1L, agreement.both + agreement.only_one);
  std::printf(
      "[ footage  ] mpeg-4: %ld samples in both, %.2f%% in one only; distance median %.3f px, p90 "
      "%.3f px, "
      "p99 %.3f px, max %.3f px\n",
      agreement.both, 100 * only_one, agreement.Percentile(0.5), agreement.Percentile(0.9),
      agreement.Percentile(0.99), agreement.Max());
  // Against the truth, the compressed plates track as well as the rendered ones.
  const std::vector<double> original =
      ErrorsAgainstTruth(d.plates_shot, d.plates_shot, d.cameras, LayoutNames(d));
  const std::vector<double> compressed =
      ErrorsAgainstTruth(d.plates_shot, out, d.cameras, LayoutNames(d));
  std::printf(
      "[ footage  ] error against the true projections: rendered plates median %.3f px, p90 %.3f "
      "px; "
      "mpeg-4 median %.3f px, p90 %.3f px\n",
      Percentile(original, 0.5), Percentile(original, 0.9), Percentile(compressed, 0.5),
      Percentile(compressed, 0.9));
  EXPECT_GT(agreement.both, 10000);
  EXPECT_LT(only_one, 0.03);
  EXPECT_LT(agreement.Percentile(0.5), 0.15);
  EXPECT_LT(agreement.Percentile(0.9), 0.5);
  EXPECT_LT(Percentile(compressed, 0.5), Percentile(original, 0.5) + 0.08);
  EXPECT_LT(Percentile(compressed, 0.9), Percentile(original, 0.9) + 0.2);
}

// The same calibration as a COLMAP model and as OpenCV YAML files gives the same cameras.
TEST(ShotImportEndToEnd, CalibrationFromColmapAndOpenCv) {
  const ImportData& d = ImportData::Get();
  testing::TempDir tmp;
  const ShotInfo shot = ReadShot(d.plates_shot);
  const Calibration reference = ReadCalibration(shot.Path("calibration.json"));
  ASSERT_TRUE(RunSinew("calibrate export-colmap --calibration " + shot.Path("calibration.json") +
                       " --out " + tmp.File("colmap") + " --binary"));
  MakeDirectories(tmp.File("yaml"));
  for (const Camera& cam : reference.cameras)
    WriteOpenCvYaml(tmp.File("yaml/" + cam.name + ".yaml"), cam);
  std::string cameras;
  for (const std::string& c : d.cameras)
    cameras += " --camera " + c + "=" + d.plates_shot + "/plates/" + c + "/%06d.png";
  for (const std::string& calibration : {tmp.File("colmap"), tmp.File("yaml")}) {
    SCOPED_TRACE(calibration);
    const std::string out = tmp.File("shot");
    std::string log;
    ASSERT_TRUE(RunSinew("shot import --out " + out + " --calibration " + calibration + cameras +
                             " --fps 60 --frames 2",
                         &log));
    EXPECT_NE(log.find(calibration == tmp.File("colmap") ? "(colmap)" : "(opencv)"),
              std::string::npos)
        << log;
    const Calibration got = ReadCalibration(JoinPath(out, "calibration.json"));
    std::vector<std::string> names = got.Names(), expected = reference.Names();
    std::sort(names.begin(), names.end());
    std::sort(expected.begin(), expected.end());
    ASSERT_EQ(names, expected);
    for (const Camera& cam : got.cameras) {
      const Camera& ref = reference.Get(cam.name);
      for (size_t i = 0; i < ref.Intrinsics().size(); ++i)
        EXPECT_NEAR(cam.Intrinsics()[i], ref.Intrinsics()[i], 1e-9);
      EXPECT_LT((cam.cam_from_rig.rotation - ref.cam_from_rig.rotation).norm(), 1e-12);
      EXPECT_LT((cam.cam_from_rig.translation - ref.cam_from_rig.translation).norm(), 1e-9);
    }
  }
  // A camera the calibration does not have: both lists in the message.
  std::string log;
  EXPECT_EQ(RunCommand(Sinew() + "shot import --out " + tmp.File("bad") + " --calibration " +
                           shot.Path("calibration.json") + " --camera cam_middle=" + d.plates_shot +
                           "/plates/cam_upper_left/%06d.png --fps 60",
                       &log),
            2)
      << log;
  EXPECT_NE(
      log.find("no camera called cam_middle in the calibration (--camera names: cam_middle; the "
               "calibration's cameras: cam_upper_left, cam_upper_right, cam_lower_left, "
               "cam_lower_right)"),
      std::string::npos)
      << log;
  EXPECT_FALSE(FileExists(tmp.File("bad")));
}

// The synthetic shot's truth markers as a studio's C3D: labels "FACE_<NAME>", metres, Z up
// (source axes: sinew X = x, Y = z, Z = -y).
struct StudioC3d {
  Tracks3d truth_rig;  // sinew's names, mm, rig space
  std::string path, map_path;
};

StudioC3d WriteStudioC3d(const ImportData& d,
                         const std::string& dir,
                         const std::vector<std::string>& drop = {},
                         const std::string& rename_from = "",
                         const std::string& rename_to = "") {
  StudioC3d s;
  const NpyArray a = ReadNpy(JoinPath(d.markers_shot, "truth/markers3d.npy"));
  const int F = int(a.shape[0]), M = int(a.shape[1]);
  const std::vector<std::string> names = LayoutNames(d);
  EXPECT_EQ(int(names.size()), M);
  s.truth_rig.fps = 60;
  s.truth_rig.first_frame = 0;
  s.truth_rig.Resize(F, names);
  Tracks3d studio;
  studio.fps = 60;
  studio.first_frame = 0;
  std::vector<std::string> labels;
  MarkerNameMap map;
  for (const std::string& n : names) {
    std::string label = "FACE_" + n;
    for (char& c : label) c = char(std::toupper(static_cast<unsigned char>(c)));
    map.map[label] = n;
    if (label == rename_from) label = rename_to;
    labels.push_back(label);
  }
  studio.Resize(F, labels);
  for (int f = 0; f < F; ++f) {
    for (int m = 0; m < M; ++m) {
      const Eigen::Vector3d p(a.At((int64_t(f) * M + m) * 3), a.At((int64_t(f) * M + m) * 3 + 1),
                              a.At((int64_t(f) * M + m) * 3 + 2));
      s.truth_rig.Set(f, m, p, 0.0);
      studio.Set(f, m, Eigen::Vector3d(p.x(), -p.z(), p.y()), 0.0);  // mm; written in m
    }
  }
  // Dropped labels leave the file.
  Tracks3d kept = studio;
  std::vector<int> keep;
  for (int m = 0; m < M; ++m) {
    if (std::find(drop.begin(), drop.end(), labels[m]) == drop.end()) keep.push_back(m);
  }
  std::vector<std::string> kept_labels;
  for (int m : keep) kept_labels.push_back(labels[m]);
  kept.Resize(F, kept_labels);
  for (int f = 0; f < F; ++f) {
    for (size_t k = 0; k < keep.size(); ++k) kept.Set(f, int(k), studio.Position(f, keep[k]), 0.0);
  }
  C3dWriteOptions o;
  o.units = "m";
  s.path = JoinPath(dir, "take.c3d");
  WriteC3d(s.path, kept, o);
  s.map_path = JoinPath(dir, "name_map.json");
  WriteMarkerNameMap(s.map_path, map);
  return s;
}

TEST(ShotImportEndToEnd, C3dWithForeignLabelsSolvesLikeTheTriangulatedShot) {
  const ImportData& d = ImportData::Get();
  testing::TempDir tmp;
  const StudioC3d c3d = WriteStudioC3d(d, tmp.path());
  const std::string out = tmp.File("shot");
  std::string log;
  ASSERT_TRUE(RunSinew("shot import --out " + out + " --tracks " + c3d.path + " --name-map " +
                           c3d.map_path + " --markers " + d.actor +
                           "/actor/markers.json --axes x,z,-y",
                       &log));
  EXPECT_NE(log.find("units m (file)"), std::string::npos) << log;
  // Rig space: the truth, through metres in float32 and back (relative float precision).
  const Tracks3d rig = ReadC3d(JoinPath(out, "markers3d.c3d"));
  ASSERT_EQ(rig.markers, c3d.truth_rig.markers);
  ASSERT_EQ(rig.num_frames(), c3d.truth_rig.num_frames());
  double rig_mm = 0;
  for (int f = 0; f < rig.num_frames(); ++f) {
    for (int m = 0; m < rig.num_markers(); ++m) {
      ASSERT_TRUE(rig.Valid(f, m));
      rig_mm = std::max(rig_mm, (rig.Position(f, m) - c3d.truth_rig.Position(f, m)).norm());
    }
  }
  // Head space: against the truth's helmet slip.
  const StabilizationResult slip =
      ReadHeadFromRig(JoinPath(d.markers_shot, "truth/head_from_rig.json"));
  const Tracks3d head = ReadC3d(JoinPath(out, "markers_head.c3d"));
  double head_mm = 0;
  for (int f = 0; f < head.num_frames(); ++f) {
    for (int m = 0; m < head.num_markers(); ++m) {
      head_mm = std::max(
          head_mm,
          (head.Position(f, m) - slip.head_from_rig[f] * c3d.truth_rig.Position(f, m)).norm());
    }
  }
  std::printf(
      "[ c3d      ] rig space: max %.2g mm from the truth (metres, float32); head space: max %.3g "
      "mm\n",
      rig_mm, head_mm);
  EXPECT_LT(rig_mm, 1e-4);
  EXPECT_LT(head_mm, 0.02);

  // sinew solve reads the imported shot; against the truth it does as well as the synthetic shot
  // triangulated from its own (noisy) 2D tracks. Markers only: the imported shot has no footage,
  // so no 2D pupils or teeth for the pose step.
  ASSERT_TRUE(RunSinew("triangulate --shot " + d.markers_shot + " --actor " + d.actor));
  const auto solve_error = [&](const std::string& shot, const std::string& solve) {
    std::string json;
    if (!RunSinew("solve --puppet " + d.puppet + " --shot " + shot + " --out " + solve +
                  " --threads 2 --pupil-weight 0 --teeth-weight 0")) {
      return 1e9;
    }
    if (RunCommand(testing::SinewBinary() + " eval --json --solve " + solve + " --shot " +
                       d.markers_shot + " --puppet " + d.puppet + " 2>/dev/null",
                   &json) != 0) {
      ADD_FAILURE() << json;
      return 1e9;
    }
    return Json::parse(json)["solve_vertex_error"]["mean_mm"].get<double>();
  };
  const double imported = solve_error(out, tmp.File("solve_imported"));
  const double triangulated = solve_error(d.markers_shot, tmp.File("solve_triangulated"));
  std::printf("[ c3d      ] solve vertex error: imported C3D %.4f mm, triangulated shot %.4f mm\n",
              imported, triangulated);
  EXPECT_LT(imported, triangulated * 1.05);
}

TEST(ShotImportEndToEnd, BadMarkerInputExitsTwoAndWritesNothing) {
  const ImportData& d = ImportData::Get();
  testing::TempDir tmp;
  const std::string layout = " --markers " + d.actor + "/actor/markers.json --axes x,z,-y";
  const std::string out = tmp.File("shot");
  struct Case {
    std::string what, extra, expected;
    std::vector<std::string> drop;
    std::string rename_from, rename_to;
  };
  const std::vector<Case> cases = {
      {"wrong units", " --units cm", "POINT:UNITS says m, --units says cm", {}, "", ""},
      {"wrong units, forced", " --units cm --force-units", "the units are wrong", {}, "", ""},
      {"a missing label",
       "",
       "1 mapped label(s) missing from the file: FACE_M000 (-> m000)",
       {"FACE_M000"},
       "",
       ""},
      {"an unknown label",
       "",
       "label(s) in the file neither mapped nor ignored: HEAD_TOP",
       {},
       "FACE_M001",
       "HEAD_TOP"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    std::string dir = c.what;
    for (char& ch : dir) ch = std::isalnum(static_cast<unsigned char>(ch)) ? ch : '_';
    MakeDirectories(tmp.File(dir));
    const StudioC3d c3d = WriteStudioC3d(d, tmp.File(dir), c.drop, c.rename_from, c.rename_to);
    std::string log;
    EXPECT_EQ(RunCommand(Sinew() + "shot import --out " + out + " --tracks " + c3d.path +
                             " --name-map " + c3d.map_path + layout + c.extra,
                         &log),
              2)
        << log;
    EXPECT_NE(log.find(c.expected), std::string::npos) << log;
    EXPECT_EQ(std::count(log.begin(), log.end(), '\n'), 1) << "one line: " << log;
    EXPECT_FALSE(FileExists(out));
  }
  // The missing label allowed: imported without it, listed in the report and printed.
  const StudioC3d c3d = WriteStudioC3d(d, tmp.File("a_missing_label"), {"FACE_M000"});
  std::string log;
  ASSERT_TRUE(RunSinew("shot import --out " + out + " --tracks " + c3d.path + " --name-map " +
                           c3d.map_path + layout + " --allow-missing",
                       &log));
  EXPECT_NE(log.find("missing labels (mapped, not in the file) (1): FACE_M000->m000"),
            std::string::npos)
      << log;
  const Json report = ReadJson(JoinPath(out, "shot_import_report.json"));
  EXPECT_EQ(report["missing_labels"][0]["label"], "FACE_M000");
  EXPECT_EQ(ReadC3d(JoinPath(out, "markers_head.c3d")).MarkerIndex("m000"), -1);
  // Both forms at once, or neither.
  EXPECT_EQ(RunCommand(Sinew() + "shot import --out " + tmp.File("x") + " --tracks " + c3d.path +
                           " --calibration c.json",
                       &log),
            2)
      << log;
  EXPECT_EQ(RunCommand(Sinew() + "shot import --out " + tmp.File("x"), &log), 2) << log;
  EXPECT_NE(log.find("give footage"), std::string::npos) << log;
  EXPECT_FALSE(FileExists(tmp.File("x")));
}

}  // namespace
}  // namespace sinew
