// RunReview on in-memory synthetic truth: flags for a jaw opened by 2 mm and a gaze turned by
// 3 degrees, bad inputs, the self-contained report.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <set>

#include "core/file.h"
#include "core/json.h"
#include "core/random.h"
#include "review/image_io.h"
#include "review/review.h"
#include "synth/performance.h"
#include "synth/synth_face.h"
#include "synth/synth_shot.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

const synth::SynthFace& Face() {
  static const synth::SynthFace face([] {
    synth::SynthFaceOptions o;
    o.vertices = 2000;
    o.seed = 11;
    return o;
  }());
  return face;
}

constexpr int kFrames = 36;
const std::set<int> kJawFrames = {10, 11, 12};
const std::set<int> kGazeFrames = {22, 23, 24};

// A synthetic shot in memory: truth frames, clean-plus-noise observations of the truth, and a
// "solve" that is the truth except for a jaw opened by 2 mm at the incisors (frames 10-12:
// the lower teeth and the markers of the chin and lower lip rotate with it) and both eyes
// turned by 3 degrees (frames 22-24).
struct Shot {
  ReviewInputs inputs;
  std::vector<ReviewFrame> truth, solve;

  explicit Shot(int cameras = 2, bool with_markers = true) {
    const synth::SynthFace& face = Face();
    const Actor& actor = face.actor();
    inputs.shot_name = "memory";
    inputs.fps = 60;
    inputs.first_frame = 100;
    inputs.frame_count = kFrames;
    inputs.scene = ReviewScene::FromActor(actor);
    inputs.calibration = synth::MakeHmcRig(face, cameras, 720, 1280);  // HMC resolution
    const std::vector<synth::FaceState> states = synth::GeneratePerformance(face, kFrames, 5);
    const std::vector<Rigid3d> slip = synth::MakeHelmetSlip(kFrames, 0.5, 5);
    const ReviewScene& scene = inputs.scene;
    const Eigen::Vector3d pivot = actor.joint_rest_positions[int(Joint::kJaw)];
    const Eigen::Vector3d tip = IncisorPoint(*actor.FindPart("teeth_lower"));
    for (int f = 0; f < kFrames; ++f) {
      ReviewFrame r;
      r.frame = inputs.first_frame + f;
      r.skin_in_head = face.Evaluate(states[f]);
      const std::vector<Rigid3d> joints = face.JointTransforms(states[f]);
      for (const RigidPart& p : scene.parts) r.part_from_rest.push_back(joints[int(p.joint)]);
      r.markers_in_head = actor.markers.Evaluate(r.skin_in_head, actor.neutral.faces);
      r.head_from_rig = slip[f];
      truth.push_back(r);
      ReviewFrame s = r;
      if (kJawFrames.count(f)) {
        // Open by 2 mm at the incisor: rotate about the pivot's x axis.
        const Eigen::Vector3d tip_now = joints[int(Joint::kJaw)] * tip;
        const double angle = 2.0 / (tip_now - pivot).norm();
        const Eigen::Matrix3d R = AxisAngleToRotation<double>(Eigen::Vector3d(angle, 0, 0));
        const Rigid3d open(R, pivot - R * pivot);
        s.part_from_rest[scene.teeth[1]] = open * s.part_from_rest[scene.teeth[1]];
        for (int m = 0; m < s.markers_in_head.rows(); ++m) {
          const Eigen::Vector3d p = s.markers_in_head.row(m).transpose();
          if (p.y() < tip_now.y() + 2.0) s.markers_in_head.row(m) = (open * p).transpose();
        }
      }
      if (kGazeFrames.count(f)) {
        for (int e = 0; e < 2; ++e) {
          const Eigen::Vector3d c = actor.joint_rest_positions[int(scene.parts[scene.eye[e]].joint)];
          const Eigen::Matrix3d R = YawPitchToRotation(3.0 * M_PI / 180.0, 0.0);
          s.part_from_rest[scene.eye[e]] = s.part_from_rest[scene.eye[e]] * Rigid3d(R, c - R * c);
        }
      }
      solve.push_back(s);
    }
    // Observations: visible truth projections plus 0.2 px noise.
    Random rng(7);
    for (const Camera& cam : inputs.calibration.cameras) {
      Tracks2d m, p, t;
      m.camera = p.camera = t.camera = cam.name;
      m.first_frame = p.first_frame = t.first_frame = inputs.first_frame;
      m.Resize(kFrames, scene.marker_names);
      p.Resize(kFrames, {"eye_left", "eye_right"});
      t.Resize(kFrames, {"teeth_upper", "teeth_lower"});
      auto set = [&](Tracks2d* tr, int f, int k, const Eigen::Vector2d& px) {
        tr->x_px(f, k) = px.x() + 0.2 * rng.Normal();
        tr->y_px(f, k) = px.y() + 0.2 * rng.Normal();
        tr->weight(f, k) = 1;
      };
      for (int f = 0; f < kFrames; ++f) {
        const ProjectedFrame pr = ProjectFrame(scene, truth[f], cam);
        for (int k = 0; k < int(scene.marker_names.size()); ++k)
          if (pr.marker_visible[k] && cam.InImage(pr.markers.col(k))) set(&m, f, k, pr.markers.col(k));
        for (int s = 0; s < 2; ++s) {
          if (pr.pupil_visible[s] && cam.InImage(pr.pupil_centre[s])) set(&p, f, s, pr.pupil_centre[s]);
          if (pr.incisor_visible[s] && cam.InImage(pr.incisor[s])) set(&t, f, s, pr.incisor[s]);
        }
      }
      if (with_markers) inputs.markers2d[cam.name] = m;
      inputs.pupils2d[cam.name] = p;
      inputs.teeth2d[cam.name] = t;
    }
    inputs.frame_source = [this](int frame) { return solve[frame - inputs.first_frame]; };
    ReportCurve open{"open", {}};
    for (const auto& s : states) open.values.push_back(s.jaw[0]);
    inputs.jaw = {open};
  }
};

ReviewOptions Options(const std::string& out) {
  ReviewOptions o;
  o.out_dir = out;
  o.every = 6;
  o.threads = 2;
  return o;
}

std::set<int> Flagged(const ReviewSummary& s) { return std::set<int>(s.flagged_frames.begin(), s.flagged_frames.end()); }

std::set<int> Shifted(const std::set<int>& rows, int first) {
  std::set<int> out;
  for (int r : rows) out.insert(r + first);
  return out;
}

TEST(Review, FlagsTheJawOpenedBy2mmAndTheGazeTurnedBy3Degrees) {
  testing::TempDir tmp;
  const Shot shot;
  const ReviewSummary s = RunReview(Options(tmp.File("out")), shot.inputs);
  std::set<int> expected = Shifted(kJawFrames, 100);
  for (int f : Shifted(kGazeFrames, 100)) expected.insert(f);
  EXPECT_EQ(Flagged(s), expected);
  EXPECT_EQ(s.frames, kFrames);
  // Every 6th frame plus the flagged ones not already among them, in both cameras.
  std::set<int> drawn = expected;
  for (int f = 100; f < 100 + kFrames; f += 6) drawn.insert(f);
  EXPECT_EQ(s.images, 2 * int(drawn.size()));
  // The reasons name what is wrong.
  const Json j = ReadJson(tmp.File("out/review.json"));
  for (const Json& f : j["flagged"]) {
    const std::string why = f["reasons"].dump();
    if (kGazeFrames.count(f["frame"].get<int>() - 100)) {
      EXPECT_NE(why.find("pupil"), std::string::npos) << why;
    }
    if (kJawFrames.count(f["frame"].get<int>() - 100)) {
      EXPECT_NE(why.find("marker rms"), std::string::npos) << why;
    }
  }
}

TEST(Review, TruthIsNotFlagged) {
  testing::TempDir tmp;
  Shot shot;
  shot.inputs.frame_source = [&shot](int frame) { return shot.truth[frame - shot.inputs.first_frame]; };
  ReviewOptions o = Options(tmp.File("out"));
  o.every = 12;
  const ReviewSummary s = RunReview(o, shot.inputs);
  EXPECT_EQ(s.flagged, 0);
  const Json j = ReadJson(tmp.File("out/review.json"));
  double worst = 0;
  for (const auto& cam : j["errors"].items())
    for (const Json& row : cam.value())
      if (!row["marker_rms_px"].is_null()) worst = std::max(worst, row["marker_rms_px"].get<double>());
  EXPECT_GT(worst, 0.0);
  EXPECT_LT(worst, 0.5);  // 0.2 px noise per axis
}

TEST(Review, GazeIsCaughtByPupilsAloneAndJawByMarkersAlone) {
  testing::TempDir tmp;
  {
    // Without marker tracks only the pupils (and the teeth, when visible) can tell.
    const Shot shot(2, false);
    const std::set<int> flagged = Flagged(RunReview(Options(tmp.File("a")), shot.inputs));
    for (int f : Shifted(kGazeFrames, 100)) EXPECT_TRUE(flagged.count(f)) << f;
  }
  {
    Shot shot;
    shot.inputs.pupils2d.clear();
    shot.inputs.teeth2d.clear();
    const std::set<int> flagged = Flagged(RunReview(Options(tmp.File("b")), shot.inputs));
    EXPECT_EQ(flagged, Shifted(kJawFrames, 100));
  }
}

TEST(Review, ThresholdsAreTheUsers) {
  testing::TempDir tmp;
  const Shot shot;
  ReviewOptions o = Options(tmp.File("out"));
  o.thresholds.marker_rms_px = 1000;
  o.thresholds.teeth_px = 1000;
  o.thresholds.pupil_px = 1000;
  EXPECT_EQ(RunReview(o, shot.inputs).flagged, 0);
  o.thresholds.pupil_px = -1;
  EXPECT_INPUT_ERROR(RunReview(o, shot.inputs), "pupil_px");
}

TEST(Review, ReportIsSelfContainedAndLinksFlaggedOverlays) {
  testing::TempDir tmp;
  const Shot shot;
  ReviewOptions o = Options(tmp.File("out"));
  const ReviewSummary s = RunReview(o, shot.inputs);
  const std::string html = ReadFileToString(tmp.File("out/report.html"));
  EXPECT_NE(html.find("<svg"), std::string::npos);
  EXPECT_NE(html.find("Jaw controls"), std::string::npos);
  // Nothing to fetch: no scripts, stylesheets, images or remote addresses.
  for (const char* bad : {"<script", "<link", "<img", "src=", "http:", "https:", "url("}) {
    EXPECT_EQ(html.find(bad), std::string::npos) << bad;
  }
  // Every flagged frame links to an overlay that exists.
  ASSERT_GT(s.flagged, 0);
  for (int f : s.flagged_frames) {
    char name[32];
    std::snprintf(name, sizeof(name), "%06d.jpg", f);
    const std::string rel = "overlays/" + shot.inputs.calibration.cameras[0].name + "/" + name;
    EXPECT_NE(html.find("href=\"" + rel + "\""), std::string::npos) << rel;
    EXPECT_TRUE(FileExists(tmp.File("out/" + rel))) << rel;
  }
  EXPECT_TRUE(FileExists(tmp.File("out/contact_sheet.png")));
  const cv::Mat sheet = ReadPlate(tmp.File("out/contact_sheet.png"));
  EXPECT_GT(sheet.rows, 2 * 400);  // two camera rows of 720 x 1280 plates scaled to 240 wide
}

TEST(Review, BadInputsNameTheCameraFileOrFrame) {
  testing::TempDir tmp;
  Shot shot;
  ReviewOptions o = Options(tmp.File("out"));
  o.cameras = {"cam_nowhere"};
  EXPECT_INPUT_ERROR(RunReview(o, shot.inputs), "cam_nowhere");
  o.cameras.clear();
  o.first_frame = 90;
  o.last_frame = 120;
  EXPECT_INPUT_ERROR(RunReview(o, shot.inputs), "outside the frames available");
  o.first_frame = o.last_frame = ReviewOptions::kUnset;
  {
    Shot bad;
    bad.inputs.pupils2d["cam_ghost"] = Tracks2d();
    EXPECT_INPUT_ERROR(RunReview(o, bad.inputs), "cam_ghost");
  }
  // Plates: write them, then break one of each kind.
  const std::string plates = tmp.File("plates");
  for (const Camera& cam : shot.inputs.calibration.cameras) {
    for (int f = 100; f < 100 + kFrames; ++f) {
      WritePlate(JoinPath(plates, cam.name + "/" + std::to_string(f) + ".png"),
                 cv::Mat(cam.height, cam.width, CV_32FC1, cv::Scalar(0.2)));
    }
  }
  shot.inputs.plate_path = [plates](const std::string& cam, int f) {
    return JoinPath(plates, cam + "/" + std::to_string(f) + ".png");
  };
  o.every = 12;
  {
    ReviewOptions ok = o;
    ok.out_dir = tmp.File("ok");
    EXPECT_EQ(RunReview(ok, shot.inputs).frames, kFrames);  // complete plates review fine
  }
  const std::string cam0 = shot.inputs.calibration.cameras[0].name;
  std::filesystem::remove(JoinPath(plates, cam0 + "/117.png"));
  EXPECT_INPUT_ERROR(RunReview(o, shot.inputs), cam0 + "/117.png");
  EXPECT_INPUT_ERROR(RunReview(o, shot.inputs), "missing for 1 of the 36");
  WritePlate(JoinPath(plates, cam0 + "/117.png"), cv::Mat(200, 100, CV_32FC1, cv::Scalar(0.2)));
  o.every = 1;  // frame 117 is drawn
  EXPECT_INPUT_ERROR(RunReview(o, shot.inputs), "100 x 200");
  EXPECT_FALSE(FileExists(tmp.File("out/report.html"))) << "a failed review leaves nothing behind";
}

TEST(Review, PlatesWithoutSomeCamerasAreAnError) {
  testing::TempDir tmp;
  Shot shot;
  const std::string plates = tmp.File("plates");
  const Camera& cam0 = shot.inputs.calibration.cameras[0];
  for (int f = 100; f < 100 + kFrames; ++f)
    WritePlate(JoinPath(plates, std::to_string(f) + ".png"), cv::Mat(cam0.height, cam0.width, CV_32FC1, cv::Scalar(0.2)));
  const std::string name0 = cam0.name;
  shot.inputs.plate_path = [plates, name0](const std::string& cam, int f) {
    return cam == name0 ? JoinPath(plates, std::to_string(f) + ".png") : std::string();
  };
  ReviewOptions o = Options(tmp.File("out"));
  EXPECT_INPUT_ERROR(RunReview(o, shot.inputs), shot.inputs.calibration.cameras[1].name);
  o.cameras = {name0};
  EXPECT_EQ(RunReview(o, shot.inputs).frames, kFrames);
}

}  // namespace
}  // namespace sinew
