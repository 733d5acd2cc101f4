// Issue 4 end to end on the synthetic generator: dot tracking on rendered plates, triangulation,
// stabilisation, outlier rejection, and the track / triangulate / tracks CLI commands.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

#include "calibration/camera.h"
#include "capture/dot_tracker.h"
#include "capture/multiview_labels.h"
#include "capture/shot.h"
#include "capture/shot_triangulation.h"
#include "capture/stabilization.h"
#include "capture/tracks.h"
#include "capture/triangulation.h"
#include "core/file.h"
#include "core/media.h"
#include "core/npy.h"
#include "core/random.h"
#include "model/actor.h"
#include "model/dataset.h"
#include "review/image_io.h"
#include "synth/synth_actor.h"
#include "synth/synth_shot.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

double Median(std::vector<double> v) {
  if (v.empty()) return -1;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return -1;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, size_t(q * v.size()))];
}

// One actor and three shots shared by the suite (generation dominates the run time).
class TrackingData {
 public:
  static TrackingData& Get() {
    static TrackingData data;
    return data;
  }
  std::string root, actor_dir, plates_shot, clean_shot, outlier_shot;

 private:
  TrackingData() {
    const char* base = std::getenv("SINEW_TEST_TMP");
    root = std::string(base ? base : std::filesystem::temp_directory_path().string()) +
           "/TrackingData-" + std::to_string(::getpid());
    std::filesystem::remove_all(root);
    MakeDirectories(root);
    synth::SynthActorOptions a;
    a.out_dir = JoinPath(root, "synth");
    a.face.vertices = 2000;
    a.frames = 60;
    a.threads = 2;
    synth::RunSynthActor(a);
    actor_dir = JoinPath(a.out_dir, "actor");

    synth::SynthShotOptions s;
    s.actor_dir = a.out_dir;
    s.seed = 7;
    s.threads = 2;
    // Plates: 24 frames at half resolution (dots ~6 px across).
    s.out_dir = plates_shot = JoinPath(root, "plates_shot");
    s.frames = 24;
    s.plates = true;
    s.width = 360;
    s.height = 640;
    synth::RunSynthShot(s);
    // The generator's own 2D tracks, no outliers.
    s.plates = false;
    s.width = 720;
    s.height = 1280;
    s.frames = 60;
    s.out_dir = clean_shot = JoinPath(root, "clean_shot");
    synth::RunSynthShot(s);
    s.out_dir = outlier_shot = JoinPath(root, "outlier_shot");
    s.outliers = 0.05;
    s.swaps = 0.01;
    synth::RunSynthShot(s);
  }
  ~TrackingData() {
    std::error_code ec;
    if (!std::getenv("SINEW_KEEP_TEST_TMP")) std::filesystem::remove_all(root, ec);
  }
};

// truth/markers3d.npy as per-frame #M x 3 rig-space positions.
std::vector<Eigen::MatrixX3d> ReadTruthMarkers(const std::string& shot_dir) {
  const NpyArray a = ReadNpy(JoinPath(shot_dir, "truth/markers3d.npy"));
  const int F = int(a.shape[0]), M = int(a.shape[1]);
  std::vector<Eigen::MatrixX3d> out(F, Eigen::MatrixX3d(M, 3));
  for (int f = 0; f < F; ++f) {
    for (int m = 0; m < M; ++m) {
      for (int k = 0; k < 3; ++k) out[f](m, k) = a.At((int64_t(f) * M + m) * 3 + k);
    }
  }
  return out;
}

// The painted dots' centres (the markers without their paint-thickness offset), rig space.
std::vector<Eigen::MatrixX3d> ReadTruthDotCentres(const std::string& shot_dir, const Actor& actor) {
  const ClipMeshes meshes =
      ReadClipMeshes(JoinPath(shot_dir, "truth/meshes.npy"), actor.num_vertices());
  const StabilizationResult slip = ReadHeadFromRig(JoinPath(shot_dir, "truth/head_from_rig.json"));
  MarkerLayout layout = actor.markers;
  for (MarkerDefinition& d : layout.markers) d.surface.depth_mm = 0.0;
  std::vector<Eigen::MatrixX3d> out(meshes.num_frames);
  for (int f = 0; f < meshes.num_frames; ++f) {
    out[f] = slip.head_from_rig[f].Inverse().Apply(layout.Evaluate(meshes.Frame(f), actor.neutral.faces));
  }
  return out;
}

std::vector<uint8_t> ReadFlags(const std::string& shot_dir, const std::string& camera) {
  const NpyArray a = ReadNpy(JoinPath(shot_dir, "truth/flags/" + camera + ".npy"));
  return std::vector<uint8_t>(a.bytes.begin(), a.bytes.end());
}

// truth/dot_area/<camera>.npy: per frame and marker, the area of the painted dot showing in the
// plate (plate pixels).
std::vector<double> ReadDotArea(const std::string& shot_dir, const std::string& camera) {
  return NpyToVector(ReadNpy(JoinPath(shot_dir, "truth/dot_area/" + camera + ".npy")));
}

TEST(TrackAssignment, HungarianMatchesBruteForce) {
  Random rng(11);
  for (int trial = 0; trial < 40; ++trial) {
    const int n = 1 + rng.UniformInt(6), m = 1 + rng.UniformInt(6);
    Eigen::MatrixXd cost(n, m);
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < m; ++j) cost(i, j) = rng.Uniform(0, 10);
    }
    const std::vector<int> a = SolveAssignment(cost);
    ASSERT_EQ(int(a.size()), n);
    double total = 0;
    std::set<int> cols;
    int assigned = 0;
    for (int i = 0; i < n; ++i) {
      if (a[i] < 0) continue;
      ++assigned;
      total += cost(i, a[i]);
      EXPECT_TRUE(cols.insert(a[i]).second);
    }
    EXPECT_EQ(assigned, std::min(n, m));
    // Brute force over permutations of the larger side.
    const int big = std::max(n, m), small = std::min(n, m);
    std::vector<int> perm(big);
    for (int k = 0; k < big; ++k) perm[k] = k;
    double best = 1e300;
    do {
      double t = 0;
      for (int k = 0; k < small; ++k) t += n <= m ? cost(k, perm[k]) : cost(perm[k], k);
      best = std::min(best, t);
    } while (std::next_permutation(perm.begin(), perm.end()));
    EXPECT_NEAR(total, best, 1e-9);
  }
}

TEST(TrackAssignment, GatingLeavesFarPredictionsUnassigned) {
  const std::vector<Eigen::Vector2d> pred = {{0, 0}, {10, 0}, {50, 50}, {11, 0}};
  const std::vector<Eigen::Vector2d> det = {{10.5, 0}, {0.5, 0}, {30, 30}};
  const std::vector<int> a = GatedAssignment(pred, {true, true, true, false}, {2, 2, 2, 2}, det);
  EXPECT_EQ(a, (std::vector<int>{1, 0, -1, -1}));
  // Two predictions competing for one detection: the closer wins.
  const std::vector<int> b = GatedAssignment({{0, 0}, {1.5, 0}}, {true, true}, {3, 3}, {{1.4, 0}});
  EXPECT_EQ(b, (std::vector<int>{-1, 0}));
}

// Distances over the skin go around holes: on a 60 x 40 mm sheet (1 mm grid) with a 40 mm slit
// from its left edge, two points 4 mm apart across the slit are ~60 mm apart over the sheet
// (round the slit's end), points on one side keep their straight-line distance, and the reach
// cuts off.
TEST(TrackPrior, SurfaceDistancesGoAroundTheMouth) {
  TriMesh mesh;
  const int nx = 61, ny = 41;
  mesh.vertices.resize(nx * ny, 3);
  for (int y = 0; y < ny; ++y) {
    for (int x = 0; x < nx; ++x) mesh.vertices.row(y * nx + x) << x, y, 0;
  }
  std::vector<Eigen::Vector3i> faces;
  for (int y = 0; y + 1 < ny; ++y) {
    for (int x = 0; x + 1 < nx; ++x) {
      if (y == 19 && x < 40) continue;  // the slit: no faces between rows 19 and 20 for x < 40
      const int a = y * nx + x;
      faces.push_back({a, a + 1, a + nx + 1});
      faces.push_back({a, a + nx + 1, a + nx});
    }
  }
  mesh.faces.resize(int(faces.size()), 3);
  for (size_t f = 0; f < faces.size(); ++f) mesh.faces.row(f) = faces[f].transpose();
  // A point at the centroid of the first triangle of the cell at (x, y).
  const auto at = [&](int x, int y) {
    SurfacePoint p;
    const int a = y * nx + x;
    for (int f = 0; f < mesh.faces.rows(); ++f) {
      if (mesh.faces(f, 0) == a && mesh.faces(f, 1) == a + 1) p.triangle = f;
    }
    p.barycentric = Eigen::Vector3d::Constant(1.0 / 3);
    return p;
  };
  const std::vector<SurfacePoint> points = {at(10, 17), at(10, 21), at(14, 17)};
  const Eigen::MatrixXd d = SurfaceDistances(mesh, points, 80.0);
  ASSERT_EQ(d.rows(), 3);
  EXPECT_EQ(d(0, 0), 0.0);
  EXPECT_EQ(d(0, 1), d(1, 0));
  // Across the slit: to its end at x = 40 and back, about 2 * 30 mm.
  EXPECT_GT(d(0, 1), 58.0);
  EXPECT_LT(d(0, 1), 66.0);
  // Same side: the straight line (edge paths over a regular grid are within ~8%).
  EXPECT_NEAR(d(0, 2), 4.0, 0.35);
  // Beyond the reach: infinity.
  const Eigen::MatrixXd near = SurfaceDistances(mesh, points, 10.0);
  EXPECT_TRUE(std::isinf(near(0, 1)));
  EXPECT_NEAR(near(0, 2), d(0, 2), 1e-12);
  std::printf("[ prior    ] across the slit %.1f mm (straight 4.0), same side %.2f mm\n", d(0, 1), d(0, 2));
}

TEST(TrackDetection, SubPixelCentroidsOfAntiAliasedDiscs) {
  // Discs rendered 8x super-sampled on a shaded background, box-filtered like the plates.
  const int ss = 8, W = 160, H = 120;
  cv::Mat hi(H * ss, W * ss, CV_32F);
  for (int y = 0; y < hi.rows; ++y) {
    for (int x = 0; x < hi.cols; ++x) hi.at<float>(y, x) = float(0.3 + 0.15 * x / hi.cols);
  }
  Random rng(3);
  std::vector<Eigen::Vector2d> centres;
  for (int i = 0; i < 12; ++i) {
    const Eigen::Vector2d c(20 + (i % 4) * 38 + rng.Uniform(0, 1), 20 + (i / 4) * 38 + rng.Uniform(0, 1));
    const double r = 2.5 + 0.4 * i;
    centres.push_back(c);
    // Low-res pixel j spans hi-res pixels [j ss, (j + 1) ss): centre (j + 0.5) ss - 0.5.
    cv::circle(hi, cv::Point(int(std::lround(((c.x() + 0.5) * ss - 0.5) * 16)),
                             int(std::lround(((c.y() + 0.5) * ss - 0.5) * 16))),
               int(r * ss * 16), cv::Scalar(0.035), cv::FILLED, cv::LINE_8, 4);
  }
  cv::Mat plate;
  cv::resize(hi, plate, cv::Size(W, H), 0, 0, cv::INTER_AREA);
  const std::vector<Dot> dots = DetectDots(DotDetectionOptions(), plate);
  ASSERT_EQ(dots.size(), centres.size());
  for (const Eigen::Vector2d& c : centres) {
    double best = 1e9;
    for (const Dot& d : dots) best = std::min(best, (d.center_px - c).norm());
    EXPECT_LT(best, 0.05) << c.transpose();
  }
}

TEST(TrackDetection, BadOptionsAndImages) {
  DotDetectionOptions o;
  o.max_radius_px = 0.5;
  EXPECT_THROW(o.Check(), InputError);
  EXPECT_THROW(DetectDots(DotDetectionOptions(), cv::Mat()), InputError);
  EXPECT_THROW(DetectDots(DotDetectionOptions(), cv::Mat(10, 10, CV_16SC1)), InputError);
  DotTrackerOptions t;
  t.lk_window_px = 20;
  EXPECT_THROW(t.Check(), InputError);
  DotTrackerOptions u;
  u.isolated_ratio = 0.5;
  EXPECT_THROW(u.Check(), InputError);
  u = DotTrackerOptions();
  u.isolated_gate_mm = -1;
  EXPECT_THROW(u.Check(), InputError);
}

// Issue 4: labelling and sub-pixel accuracy of the dot tracker on synthetic plates.
TEST(TrackDots, SyntheticPlates) {
  const TrackingData& data = TrackingData::Get();
  const Actor actor = ReadActor(data.actor_dir);
  const ShotInfo shot = ReadShot(data.plates_shot);
  const Calibration calib = ReadCalibration(shot.Path(shot.calibration));
  const std::vector<Eigen::MatrixX3d> truth = ReadTruthMarkers(data.plates_shot);
  const std::vector<Eigen::MatrixX3d> dots_truth = ReadTruthDotCentres(data.plates_shot, actor);
  const MarkerPrior prior = MakeMarkerPrior(actor.markers, actor.neutral);
  DotTrackerOptions options;
  long visible = 0, correct_visible = 0, labelled = 0, correct = 0;
  // Samples the flags call visible whose dot shows at least one pixel in the plate, and those
  // correctly labelled (a flag's visibility tests the skin alone, at a quarter resolution: a dot
  // behind an eyeball or seen edge-on is flagged visible yet shows nothing).
  long shown = 0, correct_shown = 0;
  long labelled_hidden = 0;  // labelled samples of markers the flags call not visible
  std::vector<double> error_px, error_dot_px;
  const int C = int(calib.cameras.size());
  std::vector<Tracks2d> all_tracks(C);
  std::vector<DotTrackerSummary> summaries(C);
  std::vector<std::vector<std::vector<Dot>>> detections(C);
  for (int c = 0; c < C; ++c) {
    const Camera& cam = calib.cameras[c];
    all_tracks[c] = TrackDots(options, cam, prior, Rigid3d(), shot.first_frame, shot.frame_count, shot.fps,
                              [&](int f) { return ReadPlate(shot.PlatePath(cam.name, f)); }, &summaries[c],
                              &detections[c]);
  }
  std::vector<PlateLoader> plates;
  for (const Camera& cam : calib.cameras) {
    plates.push_back([&shot, name = cam.name](int f) { return ReadPlate(shot.PlatePath(name, f)); });
  }
  const MultiViewLabelSummary across =
      LabelAcrossViews(MultiViewLabelOptions(), calib, prior, Rigid3d(), detections, &all_tracks, plates);
  std::printf("[ tracker  ] across the cameras: %ld points, %ld labels added, %ld replaced, %ld removed, "
              "%ld measured at the projection\n",
              across.points, across.added, across.replaced, across.removed, across.measured);
  for (int c = 0; c < C; ++c) {
    const Camera& cam = calib.cameras[c];
    const Tracks2d& tracks = all_tracks[c];
    const DotTrackerSummary& summary = summaries[c];
    const std::vector<uint8_t> flags = ReadFlags(data.plates_shot, cam.name);
    const std::vector<double> area = ReadDotArea(data.plates_shot, cam.name);
    const int M = tracks.num_markers();
    for (int f = 0; f < tracks.num_frames(); ++f) {
      std::vector<Eigen::Vector2d> t(M), td(M);
      std::vector<bool> ok(M);
      // A label is judged against the dots that show in the plate: a dot wholly hidden (behind
      // the nose, say) can project next to a visible one, but it is not what the plate shows.
      for (int m = 0; m < M; ++m) {
        ok[m] = cam.Project(truth[f].row(m).transpose(), &t[m]) &&
                cam.Project(dots_truth[f].row(m).transpose(), &td[m]) &&
                area[size_t(f) * M + m] > 0.0;
      }
      for (int m = 0; m < M; ++m) {
        const bool vis = flags[size_t(f) * M + m] != synth::kNotVisible;
        const bool shows = vis && area[size_t(f) * M + m] >= 1.0;
        visible += vis;
        shown += shows;
        if (!tracks.Valid(f, m)) continue;
        ++labelled;
        const Eigen::Vector2d p(tracks.x_px(f, m), tracks.y_px(f, m));
        // Correct: the nearest truth dot is this marker's.
        int nearest = -1;
        double best = 1e18;
        for (int k = 0; k < M; ++k) {
          if (ok[k] && (td[k] - p).squaredNorm() < best) {
            best = (td[k] - p).squaredNorm();
            nearest = k;
          }
        }
        const bool good = nearest == m && std::sqrt(best) < 3.0;
        correct += good;
        correct_visible += good && vis;
        labelled_hidden += !vis;
        correct_shown += good && shows;
        if (good) {
          error_px.push_back((p - t[m]).norm());
          error_dot_px.push_back((p - td[m]).norm());
        }
      }
    }
    std::printf("[ tracker  ] %s: %ld detections, %ld samples, first frame %d labelled, %ld tracked, %ld "
                "dropped, %ld re-acquired\n",
                cam.name.c_str(), summary.detections, summary.samples, summary.labelled_first_frame,
                summary.tracked, summary.dropped, summary.reacquired);
  }
  const double precision = double(correct) / std::max(1L, labelled);
  const double recall = double(correct_visible) / std::max(1L, visible);
  const double recall_shown = double(correct_shown) / std::max(1L, shown);
  std::printf("[ tracker  ] labelled %ld samples, %.3f%% correctly; %.2f%% of %ld visible samples "
              "correctly labelled\n",
              labelled, 100 * precision, 100 * recall, visible);
  std::printf("[ tracker  ] %ld labelled samples of markers not visible; %.3f%% of labelled samples are "
              "correct and visible\n",
              labelled_hidden, 100.0 * correct_visible / std::max(1L, labelled));
  std::printf("[ tracker  ] %.2f%% of the %ld visible samples whose dot shows >= 1 px in the plate "
              "correctly labelled\n",
              100 * recall_shown, shown);
  std::printf("[ tracker  ] 2D error vs truth marker projection: median %.3f px, p90 %.3f px; vs painted "
              "dot centre: median %.3f px, p90 %.3f px\n",
              Median(error_px), Percentile(error_px, 0.9), Median(error_dot_px),
              Percentile(error_dot_px, 0.9));
  // Issue 4 asks >= 99% of visible samples correctly labelled. Steps that got here from 95.1%:
  // the neighbour field over the skin (97.9%), blobs cut at their necks (98.3%), labels checked
  // across the cameras (precision 98.9% -> 99.4%), dots measured at the other views'
  // projection (98.7%), dots 1-3 px from the border predicted (98.8%), pieces competing with
  // their whole only (98.8%), thin lines trimmed off dots (99.0%), labels judged against the dots
  // that show (99.1%, precision 99.3%). docs/tracking.md lists what remains.
  std::printf("[ target   ] issue 4: precision and recall >= 99%%: %s\n",
              precision >= 0.99 && recall >= 0.99 ? "met" : "NOT MET");
  EXPECT_GE(precision, 0.99);
  EXPECT_GE(recall, 0.99);
  EXPECT_LE(Median(error_px), 0.25);
}

// Triangulation of the generator's own 2D tracks (noise 0.2 px, no outliers) and stabilisation,
// as `sinew triangulate` runs them (ShotTriangulationOptions defaults unless given).
struct ShotSolve {
  Tracks3d markers;
  TriangulationSummary summary;
  StabilizationResult head;
};

ShotSolve SolveShot(const std::string& shot_dir,
                    const Actor& actor,
                    ShotTriangulationOptions options = ShotTriangulationOptions()) {
  const ShotInfo shot = ReadShot(shot_dir);
  const Calibration calib = ReadCalibration(shot.Path(shot.calibration));
  const std::vector<std::string> names = actor.markers.Names();
  std::vector<Tracks2d> tracks;
  for (const auto& [camera, file] : shot.tracks2d) {
    tracks.push_back(ReadTracks2dCsv(shot.Path(file), camera, shot.fps, names));
  }
  ShotSolve out;
  options.triangulation.threads = 2;
  options.stabilization.threads = 2;
  out.markers = Triangulate(options.triangulation, calib, tracks, &out.summary, names);
  const Eigen::MatrixX3d neutral = actor.markers.Evaluate(actor.neutral.vertices, actor.neutral.faces);
  std::vector<std::string> stable_names;
  const std::vector<int> stable = actor.markers.StableIndices();
  Eigen::MatrixX3d stable_in_head(stable.size(), 3);
  for (size_t i = 0; i < stable.size(); ++i) {
    stable_names.push_back(names[stable[i]]);
    stable_in_head.row(i) = neutral.row(stable[i]);
  }
  std::vector<std::vector<Eigen::Matrix3d>> information;
  std::vector<std::vector<StableObservation>> observations;
  if (options.pixel_refinement) {
    observations = StableObservations(calib, tracks, out.summary, out.markers, stable_names);
  } else if (options.covariance_weighting) {
    information = TriangulationInformation(calib, tracks, out.summary, out.markers, stable_names);
  }
  out.head = Stabilize(options.stabilization, out.markers, stable_names, stable_in_head,
                       information, observations);
  return out;
}

std::vector<double> PointErrors(const Tracks3d& markers, const std::vector<Eigen::MatrixX3d>& truth) {
  std::vector<double> e;
  for (int f = 0; f < markers.num_frames(); ++f) {
    for (int m = 0; m < markers.num_markers(); ++m) {
      if (markers.Valid(f, m)) e.push_back((markers.Position(f, m) - truth[f].row(m).transpose()).norm());
    }
  }
  return e;
}

// Errors of an estimated head_from_rig against the truth, maxima over frames: translation at the
// head origin, rotation angle, and the RMS displacement over the face (the neutral markers) that
// the error causes in head space, |est * truth^-1 * x - x|.
struct SlipErrors {
  double origin_mm = 0, deg = 0, face_rms_mm = 0;
  int invalid = 0;
};

SlipErrors CompareSlip(const StabilizationResult& est,
                       const StabilizationResult& truth,
                       const Eigen::MatrixX3d& face) {
  SlipErrors e;
  for (int f = 0; f < truth.num_frames(); ++f) {
    if (!est.Valid(f)) {
      ++e.invalid;
      continue;
    }
    const Rigid3d& a = est.head_from_rig[f];
    const Rigid3d& b = truth.head_from_rig[f];
    e.origin_mm = std::max(e.origin_mm, (a.translation - b.translation).norm());
    e.deg = std::max(e.deg, RotationAngleBetween(a.rotation, b.rotation) * 180.0 / M_PI);
    const Eigen::MatrixX3d moved = (a * b.Inverse()).Apply(face);
    e.face_rms_mm =
        std::max(e.face_rms_mm, std::sqrt((moved - face).rowwise().squaredNorm().mean()));
  }
  return e;
}

TEST(TrackTriangulation, GeneratorTracksAndStabilisation) {
  const TrackingData& data = TrackingData::Get();
  const Actor actor = ReadActor(data.actor_dir);
  const ShotSolve s = SolveShot(data.clean_shot, actor);
  const std::vector<Eigen::MatrixX3d> truth_markers = ReadTruthMarkers(data.clean_shot);
  const std::vector<double> e = PointErrors(s.markers, truth_markers);
  ASSERT_FALSE(e.empty());
  std::printf("[ triang   ] %d views screened by the temporal test\n", s.summary.views_screened);
  std::printf("[ triang   ] %d points, %d views rejected; median error %.4f mm, p99 %.4f mm; median "
              "reprojection %.3f px\n",
              s.summary.points_triangulated, s.summary.views_rejected, Median(e), Percentile(e, 0.99),
              s.summary.median_reprojection_px);
  EXPECT_LE(Median(e), 0.1);
  const StabilizationResult truth = ReadHeadFromRig(JoinPath(data.clean_shot, "truth/head_from_rig.json"));
  ASSERT_EQ(truth.num_frames(), s.head.num_frames());
  const Eigen::MatrixX3d face = actor.markers.Evaluate(actor.neutral.vertices, actor.neutral.faces);
  // The generator's stable markers stay put on the skull (skin motion in head space, truth).
  const std::vector<int> stable = actor.markers.StableIndices();
  double skin_mm = 0;
  for (int f = 0; f < truth.num_frames(); ++f) {
    const Eigen::MatrixX3d head = truth.head_from_rig[f].Apply(truth_markers[f]);
    for (int m : stable) skin_mm = std::max(skin_mm, (head.row(m) - face.row(m)).norm());
  }
  int triangulated = 0;
  for (int m : stable) triangulated += s.markers.Valid(truth.num_frames() / 2, m);
  std::printf(
      "[ stabil   ] %zu stable markers (%d triangulated mid-shot), skin motion max %.4f mm\n",
      stable.size(), triangulated, skin_mm);
  // Baselines: per-frame fits on the triangulated stable markers (isotropic, then weighted by
  // their covariance), per-frame pixel refinement, then the shot default (pixel refinement and
  // se(3) smoothing).
  ShotTriangulationOptions isotropic;
  isotropic.stabilization.smoothing_frames = 0;
  isotropic.pixel_refinement = false;
  isotropic.covariance_weighting = false;
  ShotTriangulationOptions covariance = isotropic;
  covariance.covariance_weighting = true;
  ShotTriangulationOptions pixels = isotropic;
  pixels.pixel_refinement = true;
  const struct {
    const char* name;
    SlipErrors e;
  } rows[] = {{"per frame, 3D isotropic",
               CompareSlip(SolveShot(data.clean_shot, actor, isotropic).head, truth, face)},
              {"per frame, 3D covariance",
               CompareSlip(SolveShot(data.clean_shot, actor, covariance).head, truth, face)},
              {"per frame, pixels",
               CompareSlip(SolveShot(data.clean_shot, actor, pixels).head, truth, face)},
              {"default (pixels, smoothed)", CompareSlip(s.head, truth, face)}};
  for (const auto& r : rows) {
    std::printf(
        "[ stabil   ] %-27s max over %d frames: %.4f mm at the head origin, %.4f deg, face rms "
        "%.4f mm\n",
        r.name, truth.num_frames(), r.e.origin_mm, r.e.deg, r.e.face_rms_mm);
  }
  const SlipErrors& d = rows[3].e;
  EXPECT_EQ(d.invalid, 0);
  std::printf("[ target   ] issue 4: slip within 0.1 mm and 0.05 deg (head origin): %s\n",
              d.origin_mm <= 0.1 && d.deg <= 0.05 ? "met" : "NOT MET");
  EXPECT_LE(skin_mm, 0.01);
  EXPECT_LE(d.origin_mm, 0.1);
  EXPECT_LE(d.deg, 0.05);
  EXPECT_LE(d.face_rms_mm, 0.1);
}

TEST(TrackTriangulation, OutliersAndSwapsAreRejected) {
  const TrackingData& data = TrackingData::Get();
  const Actor actor = ReadActor(data.actor_dir);
  const ShotSolve s = SolveShot(data.outlier_shot, actor);
  const ShotInfo shot = ReadShot(data.outlier_shot);
  const std::vector<std::string> names = actor.markers.Names();
  std::map<std::string, int> index;
  for (size_t m = 0; m < names.size(); ++m) index[names[m]] = int(m);
  std::set<std::tuple<std::string, int, int>> rejected;
  for (const RejectedView& r : s.summary.rejected) rejected.insert({r.camera, r.frame, index[r.marker]});
  long bad = 0, bad_rejected = 0, bad_in_failed = 0, good = 0, good_rejected = 0;
  long outliers_kept = 0, swaps_kept = 0;
  for (const auto& [camera, file] : shot.tracks2d) {
    const std::vector<uint8_t> flags = ReadFlags(data.outlier_shot, camera);
    const int M = int(names.size());
    for (int f = 0; f < shot.frame_count; ++f) {
      for (int m = 0; m < M; ++m) {
        const uint8_t flag = flags[size_t(f) * M + m];
        if (flag == synth::kNotVisible || flag == synth::kDropped) continue;
        const bool is_bad = flag == synth::kOutlier || flag == synth::kSwapped;
        const bool was_rejected = rejected.count({camera, f, m}) > 0;
        if (is_bad) {
          ++bad;
          bad_rejected += was_rejected;
          bad_in_failed += !was_rejected && !s.markers.Valid(f, m);
          if (!was_rejected && s.markers.Valid(f, m)) ++(flag == synth::kOutlier ? outliers_kept : swaps_kept);
        } else {
          ++good;
          good_rejected += was_rejected;
        }
      }
    }
  }
  const std::vector<double> e = PointErrors(s.markers, ReadTruthMarkers(data.outlier_shot));
  const double bad_rate = double(bad_rejected + bad_in_failed) / std::max(1L, bad);
  std::printf("[ outliers ] %ld outlier/swapped views: %.2f%% rejected, %.2f%% in failed points, %.2f%% kept; "
              "%ld good views: %.3f%% rejected\n",
              bad, 100.0 * bad_rejected / std::max(1L, bad), 100.0 * bad_in_failed / std::max(1L, bad),
              100.0 * (1 - bad_rate), good, 100.0 * good_rejected / std::max(1L, good));
  std::printf("[ outliers ] kept: %ld outlier views, %ld swapped views; %d views screened by the temporal test\n",
              outliers_kept, swaps_kept, s.summary.views_screened);
  std::printf("[ outliers ] %zu points: median error %.4f mm, p99 %.4f mm, max %.3f mm\n", e.size(), Median(e),
              Percentile(e, 0.99), Percentile(e, 1.0));
  ASSERT_GT(bad, 0);
  // Issue 4 asks outliers and swaps to be rejected rather than averaged in. Per point, dropping the
  // view whose removal leaves the most consistent subset reached 95.7%; two-view points displaced
  // along the epipolar line (and 10-frame label swaps) need the temporal screen of each camera's
  // track (ScreenTrackJumps), which brought it to 99.97% with fewer good views lost (0.083% ->
  // 0.042%).
  std::printf("[ target   ] issue 4: >= 99%% of bad views rejected, p99 <= 0.5 mm: %s\n",
              bad_rate >= 0.99 && Percentile(e, 0.99) <= 0.5 ? "met" : "NOT MET");
  EXPECT_GE(bad_rate, 0.99);
  EXPECT_LE(double(good_rejected) / std::max(1L, good), 0.002);
  EXPECT_LE(Median(e), 0.1);
  EXPECT_LE(Percentile(e, 0.99), 0.5);
}

// The commands on a copy of the clean shot: triangulate, convert; bad input exits 2.
TEST(TrackCli, CommandsAndBadInput) {
  const TrackingData& data = TrackingData::Get();
  testing::TempDir tmp;
  const std::string shot = tmp.File("shot");
  std::filesystem::copy(data.plates_shot, shot, std::filesystem::copy_options::recursive);
  const std::string bin = testing::SinewBinary() + " -q ";
  std::string out;
  // Track two frames of one camera, then triangulate the shot's (generator) tracks of the others.
  EXPECT_EQ(testing::RunCommand(bin + "track --shot " + shot + " --actor " + data.actor_dir +
                                    " --cameras cam_upper_left --frames 0:2",
                                &out), 0) << out;
  EXPECT_TRUE(FileExists(shot + "/tracks2d/cam_upper_left.csv.bak"));
  const Tracks2d t = ReadTracks2dCsv(shot + "/tracks2d/cam_upper_left.csv", "cam_upper_left", 60.0);
  EXPECT_EQ(t.num_frames(), 2);
  EXPECT_GT(t.num_markers(), 100);
  EXPECT_EQ(testing::RunCommand(bin + "triangulate --shot " + shot + " --actor " + data.actor_dir, &out), 0)
      << out;
  EXPECT_NE(out.find("median reprojection"), std::string::npos) << out;
  EXPECT_EQ(ReadShot(shot).markers3d, "markers3d.c3d");
  const Tracks3d m3 = ReadTracks3d(shot + "/markers3d.c3d");
  EXPECT_GT(m3.NumValid(), 0);
  EXPECT_TRUE(FileExists(shot + "/head_from_rig.json"));
  EXPECT_TRUE(FileExists(shot + "/markers_head.c3d"));
  EXPECT_EQ(testing::RunCommand(bin + "tracks convert " + shot + "/markers3d.c3d " + tmp.File("m.trc"), &out), 0)
      << out;
  const Tracks3d trc = ReadTrc(tmp.File("m.trc"));
  EXPECT_EQ(trc.NumValid(), m3.NumValid());

  const std::string actor = " --actor " + data.actor_dir;
  EXPECT_EQ(testing::RunCommand(bin + "track --shot " + tmp.File("missing") + actor, &out), 2) << out;
  EXPECT_EQ(testing::RunCommand(bin + "track --shot " + shot + actor + " --cameras nope", &out), 2) << out;
  EXPECT_NE(out.find("nope"), std::string::npos) << out;
  EXPECT_EQ(testing::RunCommand(bin + "track --shot " + shot + actor + " --frames 5:2", &out), 2) << out;
  EXPECT_EQ(testing::RunCommand(bin + "track --shot " + shot + actor + " --frames 0:999", &out), 2) << out;
  EXPECT_EQ(testing::RunCommand(bin + "track --shot " + shot + actor + " --frames x", &out), 2) << out;
  EXPECT_EQ(testing::RunCommand(bin + "track --shot " + shot + actor + " --across-take-px 0", &out),
            2)
      << out;
  EXPECT_NE(out.find("take_px"), std::string::npos) << out;
  EXPECT_EQ(testing::RunCommand(bin + "triangulate --shot " + tmp.File("missing") + actor, &out), 2) << out;
  EXPECT_EQ(testing::RunCommand(
                bin + "triangulate --shot " + shot + actor + " --temporal-gate-px -1", &out),
            2)
      << out;
  EXPECT_NE(out.find("temporal_gate_px"), std::string::npos) << out;
  EXPECT_EQ(testing::RunCommand(bin + "tracks convert " + tmp.File("none.c3d") + " " + tmp.File("x.trc"), &out), 2)
      << out;
  EXPECT_EQ(testing::RunCommand(bin + "tracks convert " + shot + "/markers3d.c3d " + tmp.File("x.xyz"), &out), 2)
      << out;
  EXPECT_FALSE(FileExists(tmp.File("x.xyz")));
}

// No silent failure: a camera whose plates show no dot on any tracked frame stops the command
// with exit code 2, naming the camera, and writes no track file; the others' frames without a
// dot are counted in the printed summary.
TEST(TrackCli, ACameraWithNoDotOnAnyFrameExitsTwo) {
  const TrackingData& data = TrackingData::Get();
  testing::TempDir tmp;
  const std::string shot = tmp.File("shot");
  std::filesystem::copy(data.plates_shot, shot, std::filesystem::copy_options::recursive);
  const ShotInfo info = ReadShot(shot);
  for (int f = 0; f < 2; ++f) {
    const std::string path = info.PlatePath("cam_upper_left", info.first_frame + f);
    const cv::Mat plate = media::ReadImage(path, cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(plate.empty()) << path;
    ASSERT_TRUE(media::WriteImage(path, cv::Mat::zeros(plate.size(), plate.type())));
  }
  const std::string csv = shot + "/tracks2d/cam_upper_left.csv";
  const std::string before = ReadFileToString(csv);
  const std::string bin = testing::SinewBinary() + " -q ";
  std::string out;
  EXPECT_EQ(testing::RunCommand(bin + "track --shot " + shot + " --actor " + data.actor_dir +
                                    " --cameras cam_upper_left --frames 0:2",
                                &out), 2) << out;
  EXPECT_NE(out.find("no dot labelled on any of the 2 frames 0:2 of camera(s) cam_upper_left (0 dots "
                     "detected)"), std::string::npos) << out;
  EXPECT_EQ(ReadFileToString(csv), before);
  EXPECT_FALSE(FileExists(csv + ".bak"));
  EXPECT_EQ(testing::RunCommand(bin + "track --shot " + shot + " --actor " + data.actor_dir +
                                    " --cameras cam_upper_right --frames 0:2",
                                &out), 0) << out;
  EXPECT_NE(out.find(", 0 frames without a labelled dot"), std::string::npos) << out;
}

}  // namespace
}  // namespace sinew
