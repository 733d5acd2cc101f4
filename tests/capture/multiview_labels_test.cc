#include "capture/multiview_labels.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "tests/testing/testing.h"

namespace sinew {
namespace {

// A pinhole camera at `center` (rig space, mm) looking at `target`, image y down.
Camera Look(const std::string& name, const Eigen::Vector3d& center, const Eigen::Vector3d& target) {
  Camera c;
  c.name = name;
  c.model = CameraModel::kPinhole;
  c.width = 640;
  c.height = 480;
  c.fx = c.fy = 500;
  c.cx = 320;
  c.cy = 240;
  c.cam_from_rig = testing::CamFromRigLookingAt(center, target);
  return c;
}

struct Scene {
  Calibration calibration;
  MarkerPrior prior;
  std::vector<Tracks2d> tracks;
  std::vector<std::vector<std::vector<Dot>>> detections;
  std::vector<std::vector<Eigen::Vector2d>> truth;  // [camera][marker], frame 0
};

// Three cameras in front of five markers on a plane facing +Z; every camera detects every dot
// (plus a junk blob) and labels them all correctly on one frame.
Scene MakeScene() {
  Scene s;
  s.calibration.cameras = {Look("a", {60, 20, 200}, {0, 0, 0}),
                           Look("b", {-60, 20, 200}, {0, 0, 0}),
                           Look("c", {0, -60, 200}, {0, 0, 0})};
  const int M = 5;
  s.prior.position_in_head.resize(M, 3);
  s.prior.normal_in_head.resize(M, 3);
  for (int m = 0; m < M; ++m) {
    s.prior.names.push_back("m" + std::to_string(m));
    s.prior.position_in_head.row(m) << -20 + 10 * m, 3.0 * (m % 2), 0;
    s.prior.normal_in_head.row(m) << 0, 0, 1;
  }
  for (const Camera& cam : s.calibration.cameras) {
    Tracks2d t;
    t.camera = cam.name;
    t.Resize(1, s.prior.names);
    std::vector<Dot> dots;
    std::vector<Eigen::Vector2d> truth(M);
    for (int m = 0; m < M; ++m) {
      EXPECT_TRUE(cam.Project(s.prior.position_in_head.row(m).transpose(), &truth[m]));
      Dot d;
      d.center_px = truth[m];
      d.radius_px = 3;
      dots.push_back(d);
      t.x_px(0, m) = truth[m].x();
      t.y_px(0, m) = truth[m].y();
      t.weight(0, m) = 1;
    }
    Dot junk;
    junk.center_px = truth[2] + Eigen::Vector2d(0, 15);
    dots.push_back(junk);
    s.tracks.push_back(t);
    s.detections.push_back({dots});
    s.truth.push_back(truth);
  }
  return s;
}

TEST(LabelAcrossViews, AddsReplacesAndRemovesFromTheAgreeingViews) {
  Scene s = MakeScene();
  // Camera c lost m0; camera b labelled m2 on the junk blob; camera a labelled m4 where camera a
  // has no detection (m4's dot is gone there: it is off the other views' point).
  s.tracks[2].weight(0, 0) = 0;
  s.tracks[1].x_px(0, 2) = s.detections[1][0].back().center_px.x();
  s.tracks[1].y_px(0, 2) = s.detections[1][0].back().center_px.y();
  s.detections[0][0][4].center_px += Eigen::Vector2d(12, 0);
  s.tracks[0].x_px(0, 4) = s.detections[0][0][4].center_px.x();
  s.tracks[0].y_px(0, 4) = s.detections[0][0][4].center_px.y();
  const MultiViewLabelSummary summary = LabelAcrossViews(
      MultiViewLabelOptions(), s.calibration, s.prior, Rigid3d(), s.detections, &s.tracks);
  EXPECT_EQ(summary.added, 1);
  EXPECT_EQ(summary.replaced, 1);
  EXPECT_EQ(summary.removed, 1);
  ASSERT_TRUE(s.tracks[2].Valid(0, 0));
  EXPECT_LT(
      (Eigen::Vector2d(s.tracks[2].x_px(0, 0), s.tracks[2].y_px(0, 0)) - s.truth[2][0]).norm(),
      1e-9);
  EXPECT_LT(
      (Eigen::Vector2d(s.tracks[1].x_px(0, 2), s.tracks[1].y_px(0, 2)) - s.truth[1][2]).norm(),
      1e-9);
  EXPECT_FALSE(s.tracks[0].Valid(0, 4));
  // Everything else is untouched.
  for (int c = 0; c < 3; ++c) {
    for (int m = 0; m < 5; ++m) {
      if ((c == 2 && m == 0) || (c == 1 && m == 2) || (c == 0 && m == 4)) continue;
      ASSERT_TRUE(s.tracks[c].Valid(0, m));
      EXPECT_LT(
          (Eigen::Vector2d(s.tracks[c].x_px(0, m), s.tracks[c].y_px(0, m)) - s.truth[c][m]).norm(),
          1e-9);
    }
  }
}

TEST(LabelAcrossViews, LeavesWhatItCannotDecide) {
  Scene s = MakeScene();
  // Two views that disagree (m1 seen by a and b only, b on the junk blob): no agreeing pair.
  s.tracks[2].weight(0, 1) = 0;
  s.tracks[1].x_px(0, 1) = s.detections[1][0].back().center_px.x();
  s.tracks[1].y_px(0, 1) = s.detections[1][0].back().center_px.y();
  // A marker facing away from camera c is not labelled there.
  s.prior.normal_in_head.row(3) << 0, 1, 0;
  s.tracks[2].weight(0, 3) = 0;
  // In c, m4 holds m0's dot and m0 is unlabelled: m0 cannot take a held dot, m4 moves back to
  // its own, and the second sweep gives m0 the dot m4 let go.
  s.tracks[2].weight(0, 0) = 0;
  s.tracks[2].x_px(0, 4) = s.truth[2][0].x();
  s.tracks[2].y_px(0, 4) = s.truth[2][0].y();
  const std::vector<Tracks2d> before = s.tracks;
  const MultiViewLabelSummary summary = LabelAcrossViews(
      MultiViewLabelOptions(), s.calibration, s.prior, Rigid3d(), s.detections, &s.tracks);
  EXPECT_FALSE(s.tracks[2].Valid(0, 1));
  EXPECT_EQ(s.tracks[1].x_px(0, 1), before[1].x_px(0, 1));
  EXPECT_FALSE(s.tracks[2].Valid(0, 3));
  ASSERT_TRUE(s.tracks[2].Valid(0, 0));
  EXPECT_LT(
      (Eigen::Vector2d(s.tracks[2].x_px(0, 0), s.tracks[2].y_px(0, 0)) - s.truth[2][0]).norm(),
      1e-9);
  EXPECT_LT(
      (Eigen::Vector2d(s.tracks[2].x_px(0, 4), s.tracks[2].y_px(0, 4)) - s.truth[2][4]).norm(),
      1e-9);
  EXPECT_EQ(summary.added, 1);
  EXPECT_EQ(summary.replaced, 1);
}

// A plate with an anti-aliased dark disc (radius 4 px at (40.3, 30.6)), a large dark patch and
// bright skin elsewhere: the dot is measured from a slightly offset outline; the patch (an iris)
// and the bare skin are refused.
TEST(MeasureDotAt, MeasuresInkInsideTheOutlineOnly) {
  const int W = 120, H = 60, S = 8;
  cv::Mat fine(H * S, W * S, CV_32F, cv::Scalar(0.5));
  cv::circle(fine, cv::Point(int((40.3 + 0.5) * S), int((30.6 + 0.5) * S)), 4 * S, cv::Scalar(0.04),
             cv::FILLED);
  cv::circle(fine, cv::Point(90 * S, 30 * S), 14 * S, cv::Scalar(0.05), cv::FILLED);
  cv::Mat gray;
  cv::resize(fine, gray, cv::Size(W, H), 0, 0, cv::INTER_AREA);
  cv::Mat background;
  cv::morphologyEx(gray, background, cv::MORPH_CLOSE,
                   cv::getStructuringElement(cv::MORPH_RECT, cv::Size(27, 27)));
  // The closing cannot lift the large patch: give it the skin's background, as a plate would have.
  background.setTo(cv::Scalar(0.5));
  const auto outline = [](const Eigen::Vector2d& c, double r) {
    std::vector<Eigen::Vector2d> o;
    for (int k = 0; k < 24; ++k)
      o.push_back(c +
                  r * Eigen::Vector2d(std::cos(2 * M_PI * k / 24), std::sin(2 * M_PI * k / 24)));
    return o;
  };
  const MultiViewLabelOptions options;
  Eigen::Vector2d centre;
  ASSERT_TRUE(MeasureDotAt(options, gray, background, outline({40.6, 30.4}, 4.0), &centre));
  EXPECT_LT((centre - Eigen::Vector2d(40.3, 30.6)).norm(), 0.25) << centre.transpose();
  EXPECT_FALSE(
      MeasureDotAt(options, gray, background, outline({90, 30}, 4.0), &centre));  // ring dark
  EXPECT_FALSE(MeasureDotAt(options, gray, background, outline({15, 15}, 4.0), &centre));  // no ink
  EXPECT_FALSE(MeasureDotAt(options, gray, background, outline({1, 30}, 4.0), &centre));  // out
}

TEST(LabelAcrossViews, BadInputNamesTheProblem) {
  Scene s = MakeScene();
  MultiViewLabelOptions o;
  o.min_views = 1;
  EXPECT_INPUT_ERROR(o.Check(), "min_views");
  o = MultiViewLabelOptions();
  o.take_px = 0;
  EXPECT_INPUT_ERROR(o.Check(), "take_px");
  o = MultiViewLabelOptions();
  o.min_ink = 0;
  EXPECT_INPUT_ERROR(o.Check(), "min_ink");
  std::vector<std::vector<std::vector<Dot>>> short_detections = s.detections;
  short_detections.pop_back();
  EXPECT_INPUT_ERROR(LabelAcrossViews(MultiViewLabelOptions(), s.calibration, s.prior, Rigid3d(),
                                      short_detections, &s.tracks),
                     "detections");
  std::vector<Tracks2d> other = s.tracks;
  other[1].Resize(2, s.prior.names);
  EXPECT_INPUT_ERROR(LabelAcrossViews(MultiViewLabelOptions(), s.calibration, s.prior, Rigid3d(),
                                      s.detections, &other),
                     "camera 'b'");
}

}  // namespace
}  // namespace sinew
