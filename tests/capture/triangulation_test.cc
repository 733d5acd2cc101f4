#include "capture/triangulation.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <chrono>
#include <functional>
#include <iostream>
#include <memory>

#include "core/random.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

using testing::ErrorOf;


// An OpenCV-model camera at `center` (rig space, mm) looking at `target`, image y down.
Camera LookAtCamera(const std::string& name,
                    const Eigen::Vector3d& center,
                    const Eigen::Vector3d& target,
                    double k1) {
  Camera c;
  c.name = name;
  c.model = CameraModel::kOpenCV;
  c.width = 1280;
  c.height = 720;
  c.fx = 610.0;
  c.fy = 607.5;
  c.cx = 641.2;
  c.cy = 358.7;
  c.distortion = {k1, 0.05, 2e-4, -3e-4, -0.004};
  c.cam_from_rig = testing::CamFromRigLookingAt(center, target);
  return c;
}

// Four head-mounted cameras about 120 mm in front of a face-sized blob (rig +Z towards them).
Calibration FourCameras() {
  Calibration calibration;
  calibration.cameras = {
      LookAtCamera("upper_left", {48, 36, 172}, {0, 8, 20}, -0.20),
      LookAtCamera("upper_right", {-46, 38, 170}, {0, 8, 20}, -0.21),
      LookAtCamera("lower_left", {42, -40, 168}, {0, -8, 20}, -0.19),
      LookAtCamera("lower_right", {-44, -38, 171}, {0, -8, 20}, -0.20),
  };
  return calibration;
}

// Points on the front of an ellipsoid 130 x 150 x 100 mm (a face-sized blob), z >= 10 mm.
std::vector<Eigen::Vector3d> FacePoints(int count, uint64_t seed) {
  Random random(seed);
  std::vector<Eigen::Vector3d> points;
  while (int(points.size()) < count) {
    const Eigen::Vector3d d(random.Normal(), random.Normal(), random.Normal());
    const Eigen::Vector3d p(65 * d.x() / d.norm(), 75 * d.y() / d.norm(), 50 * d.z() / d.norm());
    if (p.z() >= 10) points.push_back(p);
  }
  return points;
}

std::vector<const Camera*> Pointers(const Calibration& calibration) {
  std::vector<const Camera*> cameras;
  for (const Camera& c : calibration.cameras) cameras.push_back(&c);
  return cameras;
}

std::vector<Eigen::Vector2d> ProjectAll(const Calibration& calibration, const Eigen::Vector3d& p) {
  std::vector<Eigen::Vector2d> pixels;
  for (const Camera& c : calibration.cameras) {
    Eigen::Vector2d pixel;
    EXPECT_TRUE(c.Project(p, &pixel));
    EXPECT_TRUE(c.InImage(pixel)) << c.name << " " << pixel.transpose() << " of " << p.transpose();
    pixels.push_back(pixel);
  }
  return pixels;
}

// Tracks of `points[frame][marker]` seen by every camera, optionally with pixel noise.
std::vector<Tracks2d> MakeTracks(const Calibration& calibration,
                                 const std::vector<std::vector<Eigen::Vector3d>>& points,
                                 double noise_px,
                                 uint64_t seed) {
  Random random(seed);
  std::vector<std::string> names;
  for (size_t m = 0; m < points[0].size(); ++m) names.push_back("m" + std::to_string(m));
  std::vector<Tracks2d> tracks;
  for (const Camera& c : calibration.cameras) {
    Tracks2d t;
    t.camera = c.name;
    t.fps = 50;
    t.first_frame = 100;
    t.Resize(int(points.size()), names);
    for (size_t f = 0; f < points.size(); ++f) {
      for (size_t m = 0; m < names.size(); ++m) {
        Eigen::Vector2d pixel;
        EXPECT_TRUE(c.Project(points[f][m], &pixel));
        t.x_px(f, m) = pixel.x() + noise_px * random.Normal();
        t.y_px(f, m) = pixel.y() + noise_px * random.Normal();
        t.weight(f, m) = 1;
      }
    }
    tracks.push_back(t);
  }
  return tracks;
}

TEST(Triangulation, Nominal) {
  const Calibration calibration = FourCameras();
  const std::vector<const Camera*> cameras = Pointers(calibration);
  const TriangulationOptions options;
  double max_error = 0, max_rms = 0;
  for (const Eigen::Vector3d& truth : FacePoints(200, 1)) {
    const std::vector<Eigen::Vector2d> pixels = ProjectAll(calibration, truth);
    Eigen::Vector3d point;
    std::vector<bool> inlier;
    double rms = -1;
    ASSERT_TRUE(TriangulatePoint(cameras, pixels, options, &point, &inlier, &rms));
    EXPECT_EQ(inlier, std::vector<bool>(4, true));
    max_error = std::max(max_error, (point - truth).norm());
    max_rms = std::max(max_rms, rms);
    // The linear estimate alone is exact too on exact data.
    Eigen::Vector3d dlt;
    ASSERT_TRUE(TriangulateDlt(cameras, pixels, &dlt));
    EXPECT_LT((dlt - truth).norm(), 1e-6);
  }
  EXPECT_LT(max_error, 1e-6);
  EXPECT_LT(max_rms, 1e-6);
}

TEST(Triangulation, TracksNominal) {
  const Calibration calibration = FourCameras();
  std::vector<std::vector<Eigen::Vector3d>> truth;
  for (int f = 0; f < 6; ++f) truth.push_back(FacePoints(30, 10 + f));
  const std::vector<Tracks2d> tracks = MakeTracks(calibration, truth, 0.0, 1);
  TriangulationOptions options;
  options.threads = 2;
  options.temporal_gate_px = 0;  // independent points per frame, not a track
  TriangulationSummary summary;
  const Tracks3d out = Triangulate(options, calibration, tracks, &summary);
  EXPECT_EQ(out.fps, 50);
  EXPECT_EQ(out.first_frame, 100);
  ASSERT_EQ(out.num_frames(), 6);
  ASSERT_EQ(out.num_markers(), 30);
  EXPECT_EQ(out.markers, tracks[0].markers);
  for (int f = 0; f < 6; ++f) {
    for (int m = 0; m < 30; ++m) {
      ASSERT_TRUE(out.Valid(f, m));
      EXPECT_LT((out.Position(f, m) - truth[f][m]).norm(), 1e-6);
      EXPECT_LT(out.residual(f, m), 1e-6);
    }
  }
  EXPECT_EQ(summary.num_frames, 6);
  EXPECT_EQ(summary.num_markers, 30);
  EXPECT_EQ(summary.points_triangulated, 180);
  EXPECT_EQ(summary.points_failed, 0);
  EXPECT_EQ(summary.views_used, 720);
  EXPECT_EQ(summary.views_rejected, 0);
  EXPECT_TRUE(summary.rejected.empty());
  EXPECT_GE(summary.median_reprojection_px, 0);
  EXPECT_LT(summary.median_reprojection_px, 1e-6);
  EXPECT_LT(summary.mean_reprojection_px, 1e-6);
}

// Measured (this synthetic rig, 2000 points, 0.2 px per axis): median 3D error 0.062 mm, 90th
// percentile 0.128 mm, median per-point RMS reprojection 0.21 px; about 29 us per point on one
// core (Release).
TEST(Triangulation, NoiseGivesSubTenthMillimetreError) {
  const Calibration calibration = FourCameras();
  const std::vector<const Camera*> cameras = Pointers(calibration);
  const TriangulationOptions options;
  Random random(2);
  std::vector<double> errors, rms_values;
  const auto start = std::chrono::steady_clock::now();
  for (const Eigen::Vector3d& truth : FacePoints(2000, 3)) {
    std::vector<Eigen::Vector2d> pixels = ProjectAll(calibration, truth);
    for (Eigen::Vector2d& p : pixels) p += 0.2 * Eigen::Vector2d(random.Normal(), random.Normal());
    Eigen::Vector3d point;
    double rms = -1;
    ASSERT_TRUE(TriangulatePoint(cameras, pixels, options, &point, nullptr, &rms));
    errors.push_back((point - truth).norm());
    rms_values.push_back(rms);
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::sort(errors.begin(), errors.end());
  std::sort(rms_values.begin(), rms_values.end());
  const double median = errors[errors.size() / 2];
  const double p90 = errors[errors.size() * 9 / 10];
  RecordProperty("median_error_mm", std::to_string(median));
  RecordProperty("p90_error_mm", std::to_string(p90));
  RecordProperty("median_rms_px", std::to_string(rms_values[rms_values.size() / 2]));
  RecordProperty("us_per_point", std::to_string(1e6 * seconds / errors.size()));
  std::cerr << "[ measured ] median " << median << " mm, p90 " << p90 << " mm, median rms "
            << rms_values[rms_values.size() / 2] << " px, " << 1e6 * seconds / errors.size()
            << " us/point\n";
  EXPECT_LE(median, 0.1);
  EXPECT_GT(median, 0.0);
  // No view is rejected at 0.2 px noise with a 3 px threshold.
  EXPECT_LT(rms_values.back(), 1.0);
}

TEST(Triangulation, GrossOutlierIsRejectedAndDoesNotPull) {
  const Calibration calibration = FourCameras();
  const std::vector<const Camera*> cameras = Pointers(calibration);
  const TriangulationOptions options;
  int index = 0;
  for (const Eigen::Vector3d& truth : FacePoints(40, 4)) {
    std::vector<Eigen::Vector2d> pixels = ProjectAll(calibration, truth);
    const int bad = index++ % 4;
    pixels[bad] += Eigen::Vector2d(35.0, -22.0);  // a mislabelled dot, ~41 px away
    Eigen::Vector3d point;
    std::vector<bool> inlier;
    double rms = -1;
    ASSERT_TRUE(TriangulatePoint(cameras, pixels, options, &point, &inlier, &rms));
    std::vector<bool> expected(4, true);
    expected[bad] = false;
    EXPECT_EQ(inlier, expected);
    EXPECT_LT((point - truth).norm(), 1e-6);
    EXPECT_LT(rms, 1e-6);
    // Without rejection the outlier does pull the linear estimate.
    Eigen::Vector3d dlt;
    ASSERT_TRUE(TriangulateDlt(cameras, pixels, &dlt));
    EXPECT_GT((dlt - truth).norm(), 0.5);
  }
}

TEST(Triangulation, OutlierIsFlaggedInTheSummary) {
  const Calibration calibration = FourCameras();
  std::vector<std::vector<Eigen::Vector3d>> truth = {FacePoints(10, 5), FacePoints(10, 6)};
  std::vector<Tracks2d> tracks = MakeTracks(calibration, truth, 0.0, 1);
  tracks[2].x_px(1, 7) += 25.0;  // frame 101, marker m7, camera lower_left
  TriangulationSummary summary;
  const Tracks3d out = Triangulate(TriangulationOptions(), calibration, tracks, &summary);
  EXPECT_LT((out.Position(1, 7) - truth[1][7]).norm(), 1e-6);
  EXPECT_EQ(summary.points_triangulated, 20);
  EXPECT_EQ(summary.views_rejected, 1);
  EXPECT_EQ(summary.views_used, 79);
  ASSERT_EQ(summary.rejected.size(), 1u);
  EXPECT_EQ(summary.rejected[0].frame, 101);
  EXPECT_EQ(summary.rejected[0].marker, "m7");
  EXPECT_EQ(summary.rejected[0].camera, "lower_left");
  EXPECT_NEAR(summary.rejected[0].error_px, 25.0, 2.0);
}

TEST(Triangulation, OneViewIsInvalid) {
  const Calibration calibration = FourCameras();
  const std::vector<const Camera*> cameras = Pointers(calibration);
  const Eigen::Vector3d truth(5, 10, 40);
  const std::vector<Eigen::Vector2d> pixels = ProjectAll(calibration, truth);
  Eigen::Vector3d point;
  std::vector<bool> inlier;
  double rms = 0;
  EXPECT_FALSE(
      TriangulatePoint({cameras[0]}, {pixels[0]}, TriangulationOptions(), &point, &inlier, &rms));
  EXPECT_EQ(inlier, std::vector<bool>(1, false));
  EXPECT_EQ(rms, -1);
  EXPECT_FALSE(TriangulatePoint({}, {}, TriangulationOptions(), &point, &inlier, &rms));

  // In tracks: marker m3 seen only by camera 0 in frame 0, by nobody in frame 1.
  std::vector<std::vector<Eigen::Vector3d>> points = {FacePoints(5, 7), FacePoints(5, 8)};
  std::vector<Tracks2d> tracks = MakeTracks(calibration, points, 0.0, 1);
  for (int c = 1; c < 4; ++c) tracks[c].weight(0, 3) = 0;
  for (int c = 0; c < 4; ++c) tracks[c].weight(1, 3) = 0;
  TriangulationSummary summary;
  const Tracks3d out = Triangulate(TriangulationOptions(), calibration, tracks, &summary);
  EXPECT_FALSE(out.Valid(0, 3));
  EXPECT_EQ(out.residual(0, 3), -1);
  EXPECT_FALSE(out.Valid(1, 3));
  EXPECT_TRUE(out.Valid(0, 2));
  EXPECT_EQ(summary.points_triangulated, 8);
  EXPECT_EQ(summary.points_failed, 1);
  EXPECT_EQ(summary.points_too_few_views, 1);

  // min_views = 3: a marker seen by two cameras fails.
  TriangulationOptions three;
  three.min_views = 3;
  EXPECT_FALSE(TriangulatePoint({cameras[0], cameras[1]}, {pixels[0], pixels[1]}, three, &point));
  EXPECT_TRUE(TriangulatePoint({cameras[0], cameras[1], cameras[2]},
                               {pixels[0], pixels[1], pixels[2]}, three, &point));
}

TEST(Triangulation, TwoDisagreeingViewsFail) {
  const Calibration calibration = FourCameras();
  const std::vector<const Camera*> cameras = Pointers(calibration);
  const Eigen::Vector3d truth(-12, 4, 45);
  std::vector<Eigen::Vector2d> pixels = ProjectAll(calibration, truth);
  // Upper-left and lower-left are stacked vertically: an x offset leaves the epipolar line.
  pixels[2].x() += 30;
  Eigen::Vector3d point;
  std::vector<bool> inlier;
  EXPECT_FALSE(TriangulatePoint({cameras[0], cameras[2]}, {pixels[0], pixels[2]},
                                TriangulationOptions(), &point, &inlier));
  EXPECT_EQ(inlier, std::vector<bool>(2, false));
}

TEST(TriangulationCost, JetJacobianMatchesFiniteDifferences) {
  const Calibration calibration = FourCameras();
  for (const Camera& camera : calibration.cameras) {
    for (const Eigen::Vector3d& p : FacePoints(10, 9)) {
      const Eigen::Vector2d observed = ProjectAll(calibration, p)[0] + Eigen::Vector2d(3.5, -1.25);
      std::unique_ptr<ceres::CostFunction> cost(ReprojectionResidual::Create(camera, observed));
      ASSERT_EQ(cost->num_residuals(), 2);
      ASSERT_EQ(cost->parameter_block_sizes(), std::vector<int32_t>{3});
      double x[3] = {p.x() + 0.3, p.y() - 0.2, p.z() + 0.1};
      double residual[2], jacobian[6];
      double* parameters[1] = {x};
      double* jacobians[1] = {jacobian};
      ASSERT_TRUE(cost->Evaluate(parameters, residual, jacobians));
      // The residual is the projection minus the observation.
      Eigen::Vector2d pixel;
      ASSERT_TRUE(camera.Project(Eigen::Vector3d(x[0], x[1], x[2]), &pixel));
      EXPECT_NEAR(residual[0], pixel.x() - observed.x(), 1e-9);
      EXPECT_NEAR(residual[1], pixel.y() - observed.y(), 1e-9);
      for (int k = 0; k < 3; ++k) {
        const double h = 1e-5;
        double plus[3] = {x[0], x[1], x[2]}, minus[3] = {x[0], x[1], x[2]};
        plus[k] += h;
        minus[k] -= h;
        double r_plus[2], r_minus[2];
        double* p_plus[1] = {plus};
        double* p_minus[1] = {minus};
        ASSERT_TRUE(cost->Evaluate(p_plus, r_plus, nullptr));
        ASSERT_TRUE(cost->Evaluate(p_minus, r_minus, nullptr));
        for (int row = 0; row < 2; ++row) {
          const double fd = (r_plus[row] - r_minus[row]) / (2 * h);
          EXPECT_NEAR(jacobian[row * 3 + k], fd, 1e-6 * (1 + std::abs(fd)))
              << camera.name << " d r[" << row << "] / d x[" << k << "]";
        }
      }
    }
  }
  // Behind the camera the evaluation fails rather than returning garbage.
  const Camera& camera = calibration.cameras[0];
  std::unique_ptr<ceres::CostFunction> cost(
      ReprojectionResidual::Create(camera, Eigen::Vector2d(600, 300)));
  Eigen::Vector3d behind = camera.Center() - 50 * camera.cam_from_rig.rotation.row(2).transpose();
  double* parameters[1] = {behind.data()};
  double residual[2];
  EXPECT_FALSE(cost->Evaluate(parameters, residual, nullptr));
}

TEST(Triangulation, IndependentOfThreadCount) {
  const Calibration calibration = FourCameras();
  std::vector<std::vector<Eigen::Vector3d>> truth;
  for (int f = 0; f < 40; ++f) truth.push_back(FacePoints(25, 100 + f));
  std::vector<Tracks2d> tracks = MakeTracks(calibration, truth, 0.3, 11);
  Random random(12);
  for (int k = 0; k < 60; ++k) {  // outliers and dropouts
    Tracks2d& t = tracks[random.UniformInt(4)];
    const int f = random.UniformInt(40), m = random.UniformInt(25);
    if (k % 2) {
      t.x_px(f, m) += random.Uniform(-40, 40);
    } else {
      t.weight(f, m) = 0;
    }
  }
  Tracks3d reference;
  TriangulationSummary reference_summary;
  for (int threads : {1, 2, 3, 0}) {
    TriangulationOptions options;
    options.threads = threads;
    TriangulationSummary summary;
    const Tracks3d out = Triangulate(options, calibration, tracks, &summary);
    if (threads == 1) {
      reference = out;
      reference_summary = summary;
      EXPECT_GT(summary.views_rejected, 0);
      continue;
    }
    EXPECT_TRUE(out.xyz == reference.xyz) << threads << " threads";
    EXPECT_TRUE(out.residual == reference.residual) << threads << " threads";
    EXPECT_EQ(summary.points_triangulated, reference_summary.points_triangulated);
    EXPECT_EQ(summary.views_rejected, reference_summary.views_rejected);
    EXPECT_EQ(summary.median_reprojection_px, reference_summary.median_reprojection_px);
    EXPECT_EQ(summary.mean_reprojection_px, reference_summary.mean_reprojection_px);
    ASSERT_EQ(summary.rejected.size(), reference_summary.rejected.size());
    for (size_t i = 0; i < summary.rejected.size(); ++i) {
      EXPECT_EQ(summary.rejected[i].frame, reference_summary.rejected[i].frame);
      EXPECT_EQ(summary.rejected[i].marker, reference_summary.rejected[i].marker);
    }
  }
}

TEST(Triangulation, MatchesMarkersByNameAcrossFrameRanges) {
  const Calibration calibration = FourCameras();
  std::vector<std::vector<Eigen::Vector3d>> truth;
  for (int f = 0; f < 4; ++f) truth.push_back(FacePoints(6, 200 + f));
  std::vector<Tracks2d> tracks = MakeTracks(calibration, truth, 0.0, 1);
  // Camera 1 lists its markers in reverse order plus one only it sees; camera 3 starts a frame
  // later and has lost its first row.
  {
    Tracks2d& t = tracks[1];
    Tracks2d reversed;
    reversed.camera = t.camera;
    reversed.fps = t.fps;
    reversed.first_frame = t.first_frame;
    std::vector<std::string> names(t.markers.rbegin(), t.markers.rend());
    names.push_back("solo");
    reversed.Resize(t.num_frames(), names);
    for (int f = 0; f < t.num_frames(); ++f) {
      for (int m = 0; m < 6; ++m) {
        reversed.x_px(f, 5 - m) = t.x_px(f, m);
        reversed.y_px(f, 5 - m) = t.y_px(f, m);
        reversed.weight(f, 5 - m) = 1;
      }
      reversed.x_px(f, 6) = 100;
      reversed.y_px(f, 6) = 100;
      reversed.weight(f, 6) = 1;
    }
    t = reversed;
  }
  {
    Tracks2d& t = tracks[3];
    Tracks2d later = t;
    later.first_frame = t.first_frame + 1;
    later.x_px = t.x_px.bottomRows(3);
    later.y_px = t.y_px.bottomRows(3);
    later.weight = t.weight.bottomRows(3);
    t = later;
  }
  TriangulationOptions options;
  options.temporal_gate_px = 0;  // independent points per frame, not a track
  TriangulationSummary summary;
  const Tracks3d out = Triangulate(options, calibration, tracks, &summary);
  ASSERT_EQ(out.num_markers(), 7);
  EXPECT_EQ(out.markers.back(), "solo");
  EXPECT_EQ(out.first_frame, 100);
  ASSERT_EQ(out.num_frames(), 4);
  for (int f = 0; f < 4; ++f) {
    for (int m = 0; m < 6; ++m) {
      const int col = out.MarkerIndex("m" + std::to_string(m));
      ASSERT_TRUE(out.Valid(f, col));
      EXPECT_LT((out.Position(f, col) - truth[f][m]).norm(), 1e-6);
    }
    EXPECT_FALSE(out.Valid(f, 6));
  }
  EXPECT_EQ(summary.views_used, 6 * 3 + 6 * 4 * 3);
  EXPECT_EQ(summary.points_too_few_views, 4);

  // An explicit order gives exactly those markers and ignores the others.
  const Tracks3d ordered =
      Triangulate(options, calibration, tracks, &summary, {"m4", "m1", "absent"});
  EXPECT_EQ(ordered.markers, (std::vector<std::string>{"m4", "m1", "absent"}));
  EXPECT_LT((ordered.Position(2, 0) - truth[2][4]).norm(), 1e-6);
  EXPECT_FALSE(ordered.Valid(2, 2));
  // Per frame 4 of camera 0's and 2's markers, 5 of camera 1's; camera 3 has 3 frames of 4.
  EXPECT_EQ(summary.observations_ignored, 4 * 4 + 4 * 5 + 4 * 4 + 3 * 4);
}

// An outlier displaced along the epipolar line of one view pair drags the joint solution so that
// a good view has the largest error; the view to drop is the one whose removal leaves a consistent
// subset with the smallest residual, not the joint solution's worst.
TEST(Triangulation, OutlierAlongAnEpipolarLineIsTheViewDropped) {
  const Calibration calibration = FourCameras();
  const std::vector<const Camera*> all = Pointers(calibration);
  const std::vector<const Camera*> views = {all[0], all[1], all[2]};
  int greedy_would_fail = 0;
  for (const Eigen::Vector3d& truth : FacePoints(40, 33)) {
    std::vector<Eigen::Vector2d> pixels;
    for (const Camera* c : views) {
      Eigen::Vector2d p;
      ASSERT_TRUE(c->Project(truth, &p));
      pixels.push_back(p);
    }
    // Move view 0's pixel 25 px along its epipolar line for view 1: the image in view 0 of
    // points on view 1's ray through the truth.
    const Eigen::Vector3d ray = (truth - views[1]->Center()).normalized();
    Eigen::Vector2d q;
    ASSERT_TRUE(views[0]->Project(truth + 5.0 * ray, &q));
    const Eigen::Vector2d along = (q - pixels[0]).normalized();
    pixels[0] += 25.0 * along;
    Eigen::Vector3d point;
    std::vector<bool> inlier;
    ASSERT_TRUE(TriangulatePoint(views, pixels, TriangulationOptions(), &point, &inlier));
    EXPECT_EQ(inlier, (std::vector<bool>{false, true, true})) << truth.transpose();
    EXPECT_LT((point - truth).norm(), 1e-4);
    // How often the joint solution's worst view is a good one (then dropping it would keep the
    // outlier with view 1, which agrees with it).
    Eigen::Vector3d joint;
    ASSERT_TRUE(TriangulateDlt(views, pixels, &joint));
    double worst = -1;
    int worst_view = -1;
    for (int k = 0; k < 3; ++k) {
      Eigen::Vector2d p;
      ASSERT_TRUE(views[k]->Project(joint, &p));
      if ((p - pixels[k]).norm() > worst) {
        worst = (p - pixels[k]).norm();
        worst_view = k;
      }
    }
    greedy_would_fail += worst_view != 0;
  }
  std::cerr << "[ measured ] joint worst view is a good one for " << greedy_would_fail
            << " of 40 points\n";
}

// A smooth 2D track (a fast expression: up to 6 px per frame, 0.2 px noise): rows carrying an
// outlier, an outlier burst, a 10-frame label swap, or an outlier on the last row are exactly the
// rows screened; nothing is screened on the clean track.
TEST(TrackScreen, MarksOutliersBurstsAndSwapsOnly) {
  Random random(4);
  const int n = 90;
  std::vector<Eigen::Vector2d> clean(n);
  for (int f = 0; f < n; ++f) {
    const double t = f / 60.0;
    clean[f] = Eigen::Vector2d(400 + 60 * std::sin(6 * t), 300 + 40 * std::cos(9 * t)) +
               0.2 * Eigen::Vector2d(random.Normal(), random.Normal());
  }
  const std::vector<bool> valid(n, true);
  for (double v : ScreenTrackJumps(clean, valid, 3.0, 15)) EXPECT_EQ(v, 0.0);
  std::vector<Eigen::Vector2d> px = clean;
  std::vector<bool> bad(n, false);
  const auto spoil = [&](int f, const Eigen::Vector2d& d) {
    px[f] += d;
    bad[f] = true;
  };
  spoil(10, {14, -6});
  spoil(30, {-9, 20});  // a burst of three different outliers
  spoil(31, {25, 3});
  spoil(32, {8, 8});
  for (int f = 50; f < 60; ++f) spoil(f, {-7, 2});  // the neighbour's dot for 10 frames
  spoil(n - 1, {0, 12});
  const std::vector<double> flags = ScreenTrackJumps(px, valid, 3.0, 15);
  for (int f = 0; f < n; ++f) {
    EXPECT_EQ(flags[f] > 0, bad[f]) << "row " << f;
  }
  EXPECT_NEAR(flags[10], 15.2, 1.0);
  // A gap splits the track into runs: a swap straddling it is not paired, runs under 4 rows are
  // kept, and a gate of 0 turns the screen off.
  std::vector<bool> gappy = valid;
  gappy[55] = false;
  const std::vector<double> split = ScreenTrackJumps(px, gappy, 3.0, 15);
  EXPECT_EQ(split[55], 0.0);
  EXPECT_GT(split[10], 0.0);
  EXPECT_EQ(ScreenTrackJumps({px.begin(), px.begin() + 3}, {true, true, true}, 3.0, 15),
            std::vector<double>(3, 0.0));
  for (double v : ScreenTrackJumps(px, valid, 0.0, 15)) EXPECT_EQ(v, 0.0);
}

// Two cameras only: a 10-frame offset of one view along the epipolar line cannot be seen by any
// per-point test (the two rays still meet), so without the screen the point is triangulated
// wrong; the screen leaves those views out and lists them as temporal rejections.
TEST(Triangulation, TemporalScreenRejectsWhatEpipolarGeometryCannot) {
  Calibration calibration = FourCameras();
  calibration.cameras.resize(2);
  const int frames = 40;
  std::vector<std::vector<Eigen::Vector3d>> truth(frames);
  for (int f = 0; f < frames; ++f) {
    truth[f] = FacePoints(5, 9);
    for (Eigen::Vector3d& p : truth[f]) p += Eigen::Vector3d(0.1 * f, 0.05 * f, 0);
  }
  std::vector<Tracks2d> tracks = MakeTracks(calibration, truth, 0.1, 5);
  const Camera& c0 = calibration.cameras[0];
  const Camera& c1 = calibration.cameras[1];
  for (int f = 20; f < 30; ++f) {
    // Along view 0's epipolar line for view 1: the image of a point 4 mm deeper on view 1's ray.
    const Eigen::Vector3d ray = (truth[f][2] - c1.Center()).normalized();
    Eigen::Vector2d q;
    ASSERT_TRUE(c0.Project(truth[f][2] + 4.0 * ray, &q));
    tracks[0].x_px(f, 2) = q.x();
    tracks[0].y_px(f, 2) = q.y();
  }
  TriangulationOptions off;
  off.temporal_gate_px = 0;
  TriangulationSummary summary;
  Tracks3d out = Triangulate(off, calibration, tracks, &summary);
  EXPECT_EQ(summary.views_screened, 0);
  EXPECT_GT((out.Position(25, 2) - truth[25][2]).norm(), 3.0);
  out = Triangulate(TriangulationOptions(), calibration, tracks, &summary);
  EXPECT_EQ(summary.views_screened, 10);
  int temporal = 0;
  for (const RejectedView& r : summary.rejected) {
    if (r.reason != RejectedView::Reason::kTemporal) continue;
    ++temporal;
    EXPECT_EQ(r.marker, "m2");
    EXPECT_EQ(r.camera, c0.name);
    EXPECT_GE(r.frame, 120);
    EXPECT_LT(r.frame, 130);
    EXPECT_GT(r.error_px, 3.0);
  }
  EXPECT_EQ(temporal, 10);
  for (int f = 20; f < 30; ++f) EXPECT_FALSE(out.Valid(f, 2)) << f;  // one view left: not triangulated
  for (int f = 0; f < frames; ++f) {
    for (int m = 0; m < 5; ++m) {
      if (m == 2 && f >= 20 && f < 30) continue;
      EXPECT_LT((out.Position(f, m) - truth[f][m]).norm(), 0.2);
    }
  }
  EXPECT_EQ(summary.points_failed, 10);
}

// The information matrix predicts the scatter of noisy triangulations: its inverse matches the
// Monte-Carlo covariance, two views are less certain in depth than across the view, and views the
// triangulation rejected do not count.
TEST(TriangulationInformation, PredictsTheCovarianceOfNoisyPoints) {
  const Calibration calibration = FourCameras();
  const std::vector<const Camera*> all = Pointers(calibration);
  const std::vector<const Camera*> two = {all[0], all[1]};
  const Eigen::Vector3d truth(5, 20, 40);
  const double noise = 0.2;
  Random random(21);
  TriangulationOptions options;
  for (const std::vector<const Camera*>& views : {all, two}) {
    Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
    const int n = 1500;
    for (int k = 0; k < n; ++k) {
      std::vector<Eigen::Vector2d> pixels;
      for (const Camera* c : views) {
        Eigen::Vector2d p;
        ASSERT_TRUE(c->Project(truth, &p));
        pixels.push_back(p + noise * Eigen::Vector2d(random.Normal(), random.Normal()));
      }
      Eigen::Vector3d point;
      ASSERT_TRUE(TriangulatePoint(views, pixels, options, &point));
      scatter += (point - truth) * (point - truth).transpose() / n;
    }
    const Eigen::Matrix3d predicted = TriangulationInformation(views, truth, noise).inverse();
    // Compare along the predicted principal axes (1500 samples: ~4% standard error on variances).
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> axes(predicted);
    for (int a = 0; a < 3; ++a) {
      const Eigen::Vector3d u = axes.eigenvectors().col(a);
      EXPECT_NEAR(u.dot(scatter * u) / axes.eigenvalues()[a], 1.0, 0.15)
          << views.size() << " views, axis " << a;
    }
    if (views.size() == 2) {
      // Depth (the major axis, along the mean viewing direction) is several times less certain.
      EXPECT_GT(std::sqrt(axes.eigenvalues()[2] / axes.eigenvalues()[0]), 2.0);
    }
  }
  // Per-sample information from the tracks: a rejected view does not count, invalid samples are 0.
  std::vector<std::vector<Eigen::Vector3d>> points = {{truth, Eigen::Vector3d(-10, 0, 30)}};
  std::vector<Tracks2d> tracks = MakeTracks(calibration, points, 0.0, 3);
  tracks[2].x_px(0, 0) += 30;  // lower_left's view of m0 is an outlier
  tracks[3].weight(0, 1) = 0;
  for (int c = 0; c < 3; ++c) tracks[c].weight(0, 1) = c == 0 ? 1 : 0;  // m1 seen once: invalid
  TriangulationSummary summary;
  const Tracks3d markers = Triangulate(options, calibration, tracks, &summary);
  ASSERT_EQ(summary.views_rejected, 1);
  const std::vector<std::vector<Eigen::Matrix3d>> info =
      TriangulationInformation(calibration, tracks, summary, markers, {"m1", "m0"}, noise);
  ASSERT_EQ(info.size(), 1u);
  ASSERT_EQ(info[0].size(), 2u);
  EXPECT_TRUE(info[0][0].isZero());
  const std::vector<const Camera*> kept = {all[0], all[1], all[3]};
  EXPECT_LT((info[0][1] - TriangulationInformation(kept, markers.Position(0, 0), noise)).norm(),
            1e-9 * info[0][1].norm());
  EXPECT_THROW(TriangulationInformation(calibration, tracks, summary, markers, {"nope"}),
               InputError);
}

TEST(Triangulation, OptionsCheckNamesTheField) {
  const auto check = [](const std::function<void(TriangulationOptions&)>& edit,
                        const std::string& field) {
    TriangulationOptions options;
    edit(options);
    EXPECT_INPUT_ERROR(options.Check(), field);
  };
  EXPECT_NO_THROW(TriangulationOptions().Check());
  check([](TriangulationOptions& o) { o.huber_px = 0; }, "huber_px");
  check([](TriangulationOptions& o) { o.max_reprojection_px = -1; }, "max_reprojection_px");
  check([](TriangulationOptions& o) { o.min_views = 1; }, "min_views");
  check([](TriangulationOptions& o) { o.max_iterations = 0; }, "max_iterations");
  check([](TriangulationOptions& o) { o.threads = -2; }, "threads");
  check([](TriangulationOptions& o) { o.temporal_gate_px = -1; }, "temporal_gate_px");
  check([](TriangulationOptions& o) { o.temporal_max_frames = 0; }, "temporal_max_frames");
}

TEST(Triangulation, BadInputNamesTheProblem) {
  const Calibration calibration = FourCameras();
  std::vector<std::vector<Eigen::Vector3d>> truth = {FacePoints(3, 300)};
  const std::vector<Tracks2d> good = MakeTracks(calibration, truth, 0.0, 1);
  TriangulationSummary summary;
  EXPECT_INPUT_ERROR(Triangulate(TriangulationOptions(), calibration, {}, &summary),
                     "no 2D tracks");
  {
    std::vector<Tracks2d> tracks = good;
    tracks[1].camera = "side";
    EXPECT_INPUT_ERROR(Triangulate(TriangulationOptions(), calibration, tracks, &summary), "side");
  }
  {
    std::vector<Tracks2d> tracks = good;
    tracks[2].camera = tracks[0].camera;
    EXPECT_INPUT_ERROR(Triangulate(TriangulationOptions(), calibration, tracks, &summary),
                       "both from camera 'upper_left'");
  }
  {
    std::vector<Tracks2d> tracks = good;
    tracks[3].fps = 60;
    EXPECT_INPUT_ERROR(Triangulate(TriangulationOptions(), calibration, tracks, &summary), "fps");
  }
  {
    TriangulationOptions options;
    options.min_views = 0;
    EXPECT_INPUT_ERROR(Triangulate(options, calibration, good, &summary), "min_views");
  }
  EXPECT_INPUT_ERROR(Triangulate(TriangulationOptions(), calibration, good, &summary, {"m0", "m0"}),
                     "twice");
  // A null summary is fine.
  EXPECT_EQ(Triangulate(TriangulationOptions(), calibration, good, nullptr).NumValid(), 3);
}

}  // namespace
}  // namespace sinew
