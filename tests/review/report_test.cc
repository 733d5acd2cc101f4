// Flags and the HTML report (review/report.h), layer names (review/overlay.h).
#include "review/report.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/testing/testing.h"

namespace sinew {
namespace {

FrameErrors Errors(double marker, double pupil_l, double teeth_lower) {
  FrameErrors e;
  e.marker_rms_px = marker;
  e.markers = marker < 0 ? 0 : 10;
  e.pupil_px[0] = pupil_l;
  e.teeth_px[1] = teeth_lower;
  return e;
}

TEST(ReviewReport, FlagsOnlyOverThresholdsAndSaysWhy) {
  const ReviewThresholds t;  // 3 px markers, 2 px pupils, 3 px teeth
  FlaggedFrame f;
  EXPECT_FALSE(FlagFrame(7, {"a", "b"}, {Errors(2.9, 1.9, 2.9), Errors(-1, -1, -1)}, t, &f));
  ASSERT_TRUE(FlagFrame(7, {"a", "b"}, {Errors(1.0, 2.5, -1), Errors(3.5, -1, 9.0)}, t, &f));
  EXPECT_EQ(f.frame, 7);
  ASSERT_EQ(f.reasons.size(), 3u);
  EXPECT_EQ(f.reasons[0], "a: pupil L 2.5 px > 2.0");
  EXPECT_EQ(f.reasons[1], "b: marker rms 3.5 px > 3.0");
  EXPECT_EQ(f.reasons[2], "b: lower teeth 9.0 px > 3.0");
  EXPECT_EQ(f.camera, "b");  // the largest excess (9 / 3)
}

TEST(ReviewReport, ThresholdsMustBePositive) {
  ReviewThresholds t;
  t.teeth_px = 0;
  EXPECT_INPUT_ERROR(t.Check(), "teeth_px");
  t = ReviewThresholds();
  t.marker_rms_px = NAN;
  EXPECT_INPUT_ERROR(t.Check(), "marker_rms_px");
}

TEST(ReviewReport, HtmlIsSelfContainedAndEscaped) {
  ReportData d;
  d.shot = "a<b>&\"c\"";
  d.frames = {10, 11, 12, 13};
  d.cameras = {"cam0"};
  d.errors = {{Errors(0.5, 0.2, -1), Errors(0.6, 4.0, -1), Errors(-1, -1, -1), Errors(0.4, 0.1, -1)}};
  d.jaw = {{"open", {0.1, 0.2, 0.3, NAN}}};
  d.eye = {{"left yaw", {1, 2, 3, 4}}};
  d.strain = {{"m1", {0, 0.1, 0.2, 0.1}}, {"m2", {0, -0.1, 0, 0}}};
  FlaggedFrame f;
  ASSERT_TRUE(FlagFrame(11, d.cameras, {d.errors[0][1]}, d.thresholds, &f));
  d.flagged = {f};
  d.overlays["cam0"][11] = "overlays/cam0/000011.jpg";
  const std::string html = ReportHtml(d);
  EXPECT_EQ(html.find("a<b>"), std::string::npos);
  EXPECT_NE(html.find("a&lt;b&gt;&amp;&quot;c&quot;"), std::string::npos);
  for (const char* bad : {"<script", "<link", "<img", "src=", "http:", "https:", "url("}) {
    EXPECT_EQ(html.find(bad), std::string::npos) << bad;
  }
  EXPECT_NE(html.find("href=\"overlays/cam0/000011.jpg\""), std::string::npos);
  EXPECT_NE(html.find("1 flagged frame<"), std::string::npos);
  EXPECT_NE(html.find("cam0: pupil L 4.0 px &gt; 2.0"), std::string::npos);
  // Three plots (jaw, eyes, strains) and one error strip.
  size_t plots = 0;
  for (size_t p = html.find("class=\"plot\""); p != std::string::npos; p = html.find("class=\"plot\"", p + 1)) ++plots;
  EXPECT_EQ(plots, 3u);
  EXPECT_NE(html.find("class=\"strip\""), std::string::npos);
  // Frames without observations are drawn as such, not as zero error.
  EXPECT_NE(html.find("frame 12: no observation"), std::string::npos);
}

TEST(ReviewOverlay, LayersParseAndNameTheUnknownOne) {
  EXPECT_EQ(LayersFromString("teeth,eyes"), unsigned(kLayerTeeth | kLayerEyes));
  EXPECT_EQ(LayersFromString("all"), unsigned(kLayerAll));
  EXPECT_EQ(LayersToString(kLayerMesh | kLayerMarkers), "mesh,markers");
  EXPECT_INPUT_ERROR(LayersFromString("teeth,gums"), "gums");
}

}  // namespace
}  // namespace sinew
