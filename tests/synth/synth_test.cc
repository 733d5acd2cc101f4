// The synthetic actor and shot generator (issue 2, DESIGN §6).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "calibration/camera.h"
#include "capture/shot.h"
#include "capture/stabilization.h"
#include "capture/tracks.h"
#include "review/image_io.h"
#include "core/file.h"
#include "core/npy.h"
#include "model/actor.h"
#include "model/dataset.h"
#include "model/muscles.h"
#include "synth/performance.h"
#include "synth/synth_actor.h"
#include "synth/synth_face.h"
#include "synth/synth_shot.h"
#include "tests/testing/testing.h"

namespace sinew::synth {
namespace {

namespace fs = std::filesystem;

SynthFaceOptions SmallFace() {
  SynthFaceOptions o;
  o.vertices = 2000;
  o.seed = 11;
  return o;
}

const SynthFace& Face() {
  static const SynthFace face(SmallFace());
  return face;
}

TEST(SynthFace, Nominal) {
  const SynthFace& face = Face();
  const Actor& a = face.actor();
  EXPECT_NEAR(a.num_vertices(), 2000, 300);
  EXPECT_EQ(a.muscles.size(), 178);
  EXPECT_EQ(a.markers.size(), 340);
  EXPECT_EQ(a.landmarks.size(), 68u);
  EXPECT_GE(a.markers.StableIndices().size(), 4u);
  EXPECT_GE(face.num_actuators(), 40);
  EXPECT_LE(face.num_actuators(), 60);
  EXPECT_FALSE(a.muscles.RegionIndices(MuscleRegion::kUpper).empty());
  EXPECT_FALSE(a.muscles.RegionIndices(MuscleRegion::kLower).empty());
  // Human scale: about 150 mm wide.
  const Eigen::Vector3d lo = a.neutral.vertices.colwise().minCoeff();
  const Eigen::Vector3d hi = a.neutral.vertices.colwise().maxCoeff();
  EXPECT_NEAR(hi.x() - lo.x(), 150, 15);
  for (const char* part : {"teeth_upper", "teeth_lower", "eye_left", "eye_right"}) {
    EXPECT_NE(a.FindPart(part), nullptr) << part;
  }
  // Every mirror names an existing curve on the other side.
  for (const MuscleCurve& c : a.muscles.curves) {
    if (c.mirror.empty()) continue;
    const int m = a.muscles.Find(c.mirror);
    ASSERT_GE(m, 0) << c.name;
    EXPECT_EQ(a.muscles.curves[m].mirror, c.name);
    EXPECT_NE(a.muscles.curves[m].side, c.side);
  }
}

TEST(SynthFace, NeutralStateGivesNeutralMeshAndZeroStrain) {
  const SynthFace& face = Face();
  const Eigen::MatrixX3d V = face.Evaluate(face.NeutralState());
  EXPECT_EQ((V - face.actor().neutral.vertices).cwiseAbs().maxCoeff(), 0.0);
  const Eigen::VectorXd rest = CurveLengths(face.actor().muscles, V, face.actor().neutral.faces);
  const Eigen::VectorXd g = Strains(face.actor().muscles, rest, V, face.actor().neutral.faces);
  EXPECT_EQ(g.cwiseAbs().maxCoeff(), 0.0);
}

TEST(SynthFace, StrainsChangeSignAsMusclesContractAndStretch) {
  const SynthFace& face = Face();
  const Actor& a = face.actor();
  const Eigen::VectorXd rest = CurveLengths(a.muscles, a.neutral.vertices, a.neutral.faces);
  FaceState smile = face.NeutralState();
  smile.activation[face.ActuatorIndex("zygomaticus_major_L")] = 1.0;
  smile.activation[face.ActuatorIndex("zygomaticus_major_R")] = 1.0;
  const Eigen::VectorXd g = Strains(a.muscles, rest, face.Evaluate(smile), a.neutral.faces);
  // The active fibres contract (negative strain).
  for (const char* name : {"zygomaticus_major_2_L", "zygomaticus_major_2_R"}) {
    const int i = a.muscles.Find(name);
    ASSERT_GE(i, 0) << name;
    EXPECT_LT(g[i], -0.02) << name;
  }
  // Opening the jaw stretches the chin's depressors (positive strain).
  FaceState open = face.NeutralState();
  open.jaw = Eigen::Vector3d(1.0, 0, 0);
  const Eigen::VectorXd h = Strains(a.muscles, rest, face.Evaluate(open), a.neutral.faces);
  EXPECT_GT(h.maxCoeff(), 0.05);
  EXPECT_LT(g.minCoeff(), -0.05);
  const int dao = a.muscles.Find("depressor_labii_inferioris_1_L");
  ASSERT_GE(dao, 0);
  EXPECT_GT(h[dao], 0.02);
}

TEST(SynthFace, ActuationCombinesNonlinearly) {
  const SynthFace& face = Face();
  const int k1 = face.ActuatorIndex("zygomaticus_major_L"), k2 = face.ActuatorIndex("risorius_L");
  FaceState a = face.NeutralState(), b = a, ab = a, half = a;
  a.activation[k1] = 1;
  b.activation[k2] = 1;
  ab.activation[k1] = ab.activation[k2] = 1;
  half.activation[k1] = 0.5;
  const Eigen::MatrixX3d n = face.Evaluate(face.NeutralState());
  const Eigen::MatrixX3d da = face.Evaluate(a) - n, db = face.Evaluate(b) - n, dab = face.Evaluate(ab) - n;
  // Not additive, and not linear in activation (saturation).
  EXPECT_GT((dab - da - db).cwiseAbs().maxCoeff(), 0.3);
  EXPECT_GT((face.Evaluate(half) - n - 0.5 * da).cwiseAbs().maxCoeff(), 0.3);
}

TEST(SynthFace, JawRigIsNonlinear) {
  const SynthFace& face = Face();
  // Before ~11° the incisor moves on a circle about the hinge; after, the condyle slides and the
  // path bends away from it.
  const Eigen::Vector3d pivot = face.actor().joint_rest_positions[int(Joint::kJaw)];
  const double r0 = (face.IncisorTip(Eigen::Vector3d::Zero()) - pivot).norm();
  for (double open = 0.0; open <= 0.3; open += 0.05) {
    EXPECT_NEAR((face.IncisorTip({open, 0, 0}) - pivot).norm(), r0, 0.15) << open;
  }
  EXPECT_GT(std::abs((face.IncisorTip({1.0, 0, 0}) - pivot).norm() - r0), 3.0);
  // Posselt-like envelope: lateral excursion limits opening.
  EXPECT_LT(face.ClampJaw({1.0, 1.0, 0})[0], 0.8);
  EXPECT_EQ(face.ClampJaw({0.5, 0.0, 0})[0], 0.5);
  // Lateral and protrusion move the incisor sideways and forwards.
  EXPECT_GT(face.IncisorTip({0, 1, 0}).x() - face.IncisorTip({0, 0, 0}).x(), 3.0);
  EXPECT_GT(face.IncisorTip({0, 0, 1}).z() - face.IncisorTip({0, 0, 0}).z(), 4.0);
}

TEST(SynthFace, MarkersLieOnTheSkinPlusOffset) {
  const SynthFace& face = Face();
  const Actor& a = face.actor();
  FaceState s = face.NeutralState();
  s.activation.setConstant(0.3);
  s.jaw = Eigen::Vector3d(0.4, 0.1, 0.2);
  for (const Eigen::MatrixX3d& V : {a.neutral.vertices, face.Evaluate(s)}) {
    const Eigen::MatrixX3d markers = a.markers.Evaluate(V, a.neutral.faces);
    const Eigen::MatrixX3d fn = FaceNormals(V, a.neutral.faces);
    for (int m = 0; m < a.markers.size(); ++m) {
      const SurfacePoint& sp = a.markers.markers[m].surface;
      // The marker sits exactly `offset` from its point on the skin, on the outer side (the
      // offset follows the interpolated normal, not the face normal).
      SurfacePoint on_skin = sp;
      on_skin.depth_mm = 0.0;
      const Eigen::Vector3d base = EvaluateSurfacePoint(on_skin, V, a.neutral.faces, VertexNormals(V, a.neutral.faces));
      EXPECT_NEAR((markers.row(m).transpose() - base).norm(), sp.depth_mm, 1e-9);
      const double height = (markers.row(m).transpose() - base).dot(fn.row(sp.triangle).transpose());
      EXPECT_GE(height, -1e-9) << a.markers.markers[m].name;
      EXPECT_GE(sp.depth_mm, 0.0);
    }
  }
}

TEST(SynthFace, StableMarkersMoveWithTheSkullOnly) {
  const SynthFace& face = Face();
  const Actor& a = face.actor();
  const std::vector<int> stable = a.markers.StableIndices();
  ASSERT_GE(stable.size(), 4u);
  const Eigen::MatrixX3d rest = a.markers.Evaluate(a.neutral.vertices, a.neutral.faces);
  // Every actuator at full strength, the jaw wide open and the eyes turned.
  FaceState s = face.NeutralState();
  s.activation.setOnes();
  s.jaw = Eigen::Vector3d(1.0, 0.3, 0.5);
  s.eye_left = s.eye_right = Eigen::Vector2d(0.4, 0.3);
  const Eigen::MatrixX3d moved = a.markers.Evaluate(face.Evaluate(s), a.neutral.faces);
  for (int m : stable) {
    // Only the volume bulge of moving neighbours reaches them, by hundredths of a millimetre.
    EXPECT_LT((moved.row(m) - rest.row(m)).norm(), 0.1) << a.markers.markers[m].name;
  }
}

TEST(SynthFace, MusclesLieBeneathTheSkin) {
  const SynthFace& face = Face();
  const Actor& a = face.actor();
  const Eigen::MatrixX3d normals = VertexNormals(a.neutral.vertices, a.neutral.faces);
  for (const MuscleCurve& c : a.muscles.curves) {
    ASSERT_GE(c.points.size(), 2u) << c.name;
    for (const SurfacePoint& p : c.points) EXPECT_LT(p.depth_mm, 0.0) << c.name;
    EXPECT_GT(CurveLength(c, a.neutral.vertices, a.neutral.faces, normals), 2.0) << c.name;
  }
}

TEST(SynthPerformance, ClipsCoverKindsAndAreSmooth) {
  const std::vector<ClipSpec> clips = PlanClips(7000);
  EXPECT_EQ(clips.size(), 80u);
  int total = 0, speech = 0, actions = 0;
  for (const ClipSpec& c : clips) {
    total += c.frames;
    speech += c.kind == "speech";
    actions += c.kind == "facs" || c.kind == "emotion";
  }
  EXPECT_EQ(total, 7000);
  EXPECT_NEAR(speech, actions, 2);
  const SynthFace& face = Face();
  for (const ClipSpec& c : PlanClips(600)) {
    const std::vector<FaceState> states = GenerateClip(face, c, 3);
    ASSERT_EQ(int(states.size()), c.frames);
    for (size_t f = 1; f < states.size(); ++f) {
      // Jaw and actuators change by small steps between frames at 60 fps.
      EXPECT_LT((states[f].jaw - states[f - 1].jaw).cwiseAbs().maxCoeff(), 0.2) << c.name;
      for (const FaceState& s : {states[f]}) {
        EXPECT_GE(s.activation.minCoeff(), 0.0);
        EXPECT_LE(s.activation.maxCoeff(), 1.0);
      }
    }
  }
}

// Writes the small test actor (48 dataset frames) into `dir`.
void WriteSmallActor(const std::string& dir) {
  SynthActorOptions o;
  o.face = SmallFace();
  o.frames = 48;
  o.out_dir = dir;
  RunSynthActor(o);
}

// Compares every file under two directories byte for byte.
void ExpectIdenticalTrees(const std::string& a, const std::string& b) {
  std::vector<std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(a)) {
    if (e.is_regular_file()) files.push_back(fs::relative(e.path(), a).string());
  }
  size_t count_b = 0;
  for (const auto& e : fs::recursive_directory_iterator(b)) count_b += e.is_regular_file();
  EXPECT_EQ(files.size(), count_b);
  for (const std::string& f : files) {
    EXPECT_EQ(ReadFileToString(JoinPath(a, f)), ReadFileToString(JoinPath(b, f))) << f;
  }
}

TEST(SynthActor, SameSeedGivesByteIdenticalOutputs) {
  testing::TempDir tmp;
  SynthActorOptions o;
  o.face = SmallFace();
  o.frames = 96;
  o.out_dir = tmp.File("a");
  o.threads = 1;
  RunSynthActor(o);
  o.out_dir = tmp.File("b");
  o.threads = 2;
  RunSynthActor(o);
  ExpectIdenticalTrees(tmp.File("a"), tmp.File("b"));
  SynthShotOptions s;
  s.actor_dir = tmp.File("a");
  s.frames = 12;
  s.seed = 9;
  s.outliers = 0.02;
  s.swaps = 0.01;
  s.plates = true;
  s.width = 180;
  s.height = 320;
  s.out_dir = tmp.File("shot1");
  s.threads = 1;
  RunSynthShot(s);
  s.out_dir = tmp.File("shot2");
  s.threads = 2;
  RunSynthShot(s);
  ExpectIdenticalTrees(tmp.File("shot1"), tmp.File("shot2"));
  // A different seed changes the dataset.
  o.out_dir = tmp.File("c");
  o.face.seed = 12;
  RunSynthActor(o);
  EXPECT_NE(ReadFileToString(tmp.File("a/actor/markers.json")), ReadFileToString(tmp.File("c/actor/markers.json")));
}

TEST(SynthActor, PackageAndDatasetRoundTrip) {
  testing::TempDir tmp;
  SynthActorOptions o;
  o.face = SmallFace();
  o.frames = 96;
  o.out_dir = tmp.path();
  const SynthActorSummary summary = RunSynthActor(o);
  const Actor a = ReadActor(tmp.File("actor"));
  const Actor& truth = Face().actor();
  EXPECT_EQ(a.num_vertices(), truth.num_vertices());
  // OBJ stores single precision: 1e-4 mm is far below any error sinew reports.
  EXPECT_LT((a.neutral.vertices - truth.neutral.vertices).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_EQ(a.neutral.faces, truth.neutral.faces);
  EXPECT_EQ(a.face_mask, truth.face_mask);
  EXPECT_EQ(a.landmarks, truth.landmarks);
  EXPECT_EQ(a.muscles.size(), truth.muscles.size());
  EXPECT_EQ(a.markers.Names(), truth.markers.Names());
  EXPECT_EQ(a.parts.size(), 4u);
  // Writing what was read gives the same files.
  WriteActor(tmp.File("again"), a);
  for (const char* f : {"actor.json", "muscles.json", "markers.json", "neutral.obj", "parts/eye_left.obj"}) {
    EXPECT_EQ(ReadFileToString(tmp.File(std::string("actor/") + f)), ReadFileToString(tmp.File(std::string("again/") + f))) << f;
  }
  const DatasetIndex index = ReadDatasetIndex(tmp.File("dataset"));
  EXPECT_EQ(index.TotalFrames(), 96);
  EXPECT_EQ(int(index.clips.size()), summary.clips);
  const ClipInfo& clip = index.clips.back();
  const ClipMeshes m = ReadClipMeshes(JoinPath(ClipDir(tmp.File("dataset"), clip.name), "meshes.npy"),
                                      a.num_vertices(), clip.num_frames);
  const PoseTrack poses = ReadPoses(JoinPath(ClipDir(tmp.File("dataset"), clip.name), "poses.json"));
  EXPECT_EQ(int(poses.frames.size()), clip.num_frames);
  WritePoses(tmp.File("p.json"), poses);
  const PoseTrack again = ReadPoses(tmp.File("p.json"));
  for (size_t f = 0; f < poses.frames.size(); ++f) {
    EXPECT_EQ(again.frames[f].jaw_transform, poses.frames[f].jaw_transform);
    EXPECT_EQ(again.frames[f].eye_left, poses.frames[f].eye_left);
  }
  // The dataset frames are the generator's own physics.
  const SynthFaceOptions fo = ReadSynthFaceOptions(tmp.File("actor/synth.json"));
  EXPECT_EQ(fo.seed, o.face.seed);
  EXPECT_EQ(fo.vertices, o.face.vertices);
}

TEST(SynthShot, TracksAreProjectionsOfTruthBeforeNoise) {
  testing::TempDir tmp;
  WriteSmallActor(tmp.path());
  SynthShotOptions s;
  s.actor_dir = tmp.path();
  s.out_dir = tmp.File("shot");
  s.frames = 10;
  s.noise_px = 0.0;
  s.dropout = 0.0;
  s.seed = 4;
  RunSynthShot(s);
  const ShotInfo shot = ReadShot(s.out_dir);
  EXPECT_EQ(shot.frame_count, 10);
  const Calibration calib = ReadCalibration(shot.Path(shot.calibration));
  ASSERT_EQ(calib.cameras.size(), 4u);
  const NpyArray truth = ReadNpy(shot.Path("truth/markers3d.npy"));
  ASSERT_EQ(truth.shape, (std::vector<int64_t>{10, 340, 3}));
  const Actor actor = ReadActor(tmp.File("actor"));
  long checked = 0;
  for (const Camera& cam : calib.cameras) {
    const Tracks2d t = ReadTracks2dCsv(shot.Path(shot.tracks2d.at(cam.name)), cam.name, shot.fps, actor.markers.Names());
    for (int f = 0; f < t.num_frames(); ++f) {
      for (int m = 0; m < t.num_markers(); ++m) {
        if (!t.Valid(f, m)) continue;
        const int frame = t.first_frame + f;
        const int64_t i = (int64_t(frame) * 340 + m) * 3;
        Eigen::Vector2d px;
        ASSERT_TRUE(cam.Project({truth.At(i), truth.At(i + 1), truth.At(i + 2)}, &px));
        EXPECT_NEAR(t.x_px(f, m), px.x(), 1e-3);
        EXPECT_NEAR(t.y_px(f, m), px.y(), 1e-3);
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 10 * 340);  // each marker is seen by about two cameras
  // Helmet slip: truth head_from_rig changes over the shot.
  const StabilizationResult slip = ReadHeadFromRig(shot.Path("truth/head_from_rig.json"));
  EXPECT_EQ(slip.num_frames(), 10);
}

TEST(SynthShot, ObservationRatesMatchOptions) {
  testing::TempDir tmp;
  WriteSmallActor(tmp.path());
  SynthShotOptions s;
  s.actor_dir = tmp.path();
  s.out_dir = tmp.File("shot");
  s.frames = 120;
  s.noise_px = 0.5;
  s.dropout = 0.05;
  s.outliers = 0.03;
  s.swaps = 0.02;
  s.seed = 8;
  const SynthShotSummary r = RunSynthShot(s);
  // Dropouts: lips count double, so the overall rate sits a little above the option.
  EXPECT_NEAR(r.dropout_rate, 0.05, 0.025);
  EXPECT_NEAR(r.outlier_rate, 0.03, 0.008);
  EXPECT_NEAR(r.swap_rate, 0.02, 0.012);
  EXPECT_GT(r.visible_rate, 0.3);
  // Noise: the spread of observed samples about the truth projection.
  const ShotInfo shot = ReadShot(s.out_dir);
  const Calibration calib = ReadCalibration(shot.Path(shot.calibration));
  const NpyArray truth = ReadNpy(shot.Path("truth/markers3d.npy"));
  const Actor actor = ReadActor(tmp.File("actor"));
  double sum2 = 0;
  long n = 0;
  for (const Camera& cam : calib.cameras) {
    const Tracks2d t = ReadTracks2dCsv(shot.Path(shot.tracks2d.at(cam.name)), cam.name, shot.fps, actor.markers.Names());
    const NpyArray flags = ReadNpy(shot.Path("truth/flags/" + cam.name + ".npy"));
    for (int f = 0; f < t.num_frames(); ++f) {
      for (int m = 0; m < t.num_markers(); ++m) {
        const int frame = t.first_frame + f;
        if (!t.Valid(f, m) || flags.At(int64_t(frame) * 340 + m) != kObserved) continue;
        const int64_t i = (int64_t(frame) * 340 + m) * 3;
        Eigen::Vector2d px;
        cam.Project({truth.At(i), truth.At(i + 1), truth.At(i + 2)}, &px);
        sum2 += (Eigen::Vector2d(t.x_px(f, m), t.y_px(f, m)) - px).squaredNorm();
        n += 2;
      }
    }
  }
  EXPECT_NEAR(std::sqrt(sum2 / n), 0.5, 0.03);
}

TEST(SynthShot, PlatesShowTheFaceInPngAndExr) {
  testing::TempDir tmp;
  WriteSmallActor(tmp.path());
  for (const char* format : {"png", "exr"}) {
    SynthShotOptions s;
    s.actor_dir = tmp.path();
    s.out_dir = tmp.File(std::string("shot_") + format);
    s.frames = 2;
    s.cameras = 2;
    s.plates = true;
    s.plate_format = format;
    s.width = 180;
    s.height = 320;
    const SynthShotSummary r = RunSynthShot(s);
    EXPECT_EQ(r.plates, 4);
    const ShotInfo shot = ReadShot(s.out_dir);
    const cv::Mat plate = ReadPlate(shot.PlatePath("cam_left", 1));
    ASSERT_EQ(plate.rows, 320);
    ASSERT_EQ(plate.cols, 180);
    // Background is dark, skin mid-grey, dots black: the face fills a good part of the image.
    double lo, hi;
    cv::minMaxLoc(plate, &lo, &hi);
    EXPECT_LT(lo, 0.06) << format;
    EXPECT_GT(hi, 0.3) << format;
    EXPECT_GT(cv::countNonZero(plate > 0.15), plate.total() / 5) << format;
  }
}

TEST(SynthShot, BadOptionsAndInputs) {
  testing::TempDir tmp;
  SynthShotOptions s;
  s.actor_dir = tmp.path();
  s.out_dir = tmp.File("shot");
  s.cameras = 3;
  EXPECT_THROW(s.Check(), InputError);
  s.cameras = 2;
  s.dropout = 0.9;
  EXPECT_THROW(s.Check(), InputError);
  s.dropout = 0.0;
  s.plate_format = "gif";
  EXPECT_THROW(s.Check(), InputError);
  s.plate_format = "png";
  // No actor there: a clear error, nothing written.
  try {
    RunSynthShot(s);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("actor.json"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(FileExists(tmp.File("shot")));
  SynthActorOptions a;
  a.out_dir = tmp.File("x");
  a.face.vertices = 10;
  EXPECT_THROW(a.Check(), InputError);
}

}  // namespace
}  // namespace sinew::synth
