#include "review/page.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>

namespace sinew {
namespace {

// Two separate grid patches side by side (a mouth-like gap between them), 5 mm spacing.
void TwoPatches(Eigen::MatrixX3d* V, FaceMatrix* F) {
  const int G = 12;
  V->resize(2 * G * G, 3);
  F->resize(2 * 2 * (G - 1) * (G - 1), 3);
  int f = 0;
  for (int p = 0; p < 2; ++p) {
    const int base = p * G * G;
    for (int i = 0; i < G; ++i)
      for (int j = 0; j < G; ++j) V->row(base + i * G + j) << j * 5.0, i * 5.0 + p * (G * 5.0 + 2.0), 0.0;
    for (int i = 0; i + 1 < G; ++i)
      for (int j = 0; j + 1 < G; ++j) {
        const int a = base + i * G + j, b = a + 1, c = a + G, d = c + 1;
        F->row(f++) << a, b, d;
        F->row(f++) << a, d, c;
      }
  }
}

TEST(PageWire, Nominal) {
  Eigen::MatrixX3d V;
  FaceMatrix F;
  TwoPatches(&V, &F);
  const PageWire wire = MakePageWire(V, F, {}, 40);
  ASSERT_EQ(wire.vertex_ids.size(), 40u);
  EXPECT_EQ(std::set<int>(wire.vertex_ids.begin(), wire.vertex_ids.end()).size(), 40u);  // distinct
  EXPECT_GT(wire.edges.size(), 40u);
  const int half = int(V.rows()) / 2;
  for (const auto& e : wire.edges) {
    ASSERT_LT(e.first, e.second);
    // Edges follow the surface: none bridges the gap between the two patches.
    EXPECT_EQ(wire.vertex_ids[e.first] < half, wire.vertex_ids[e.second] < half);
  }
  // Deterministic.
  EXPECT_EQ(MakePageWire(V, F, {}, 40).edges, wire.edges);
}

TEST(PageWire, FaceMaskAndDegenerate) {
  Eigen::MatrixX3d V;
  FaceMatrix F;
  TwoPatches(&V, &F);
  const std::vector<int> mask = {0, 1, 2, 3, 12, 13, 14, 15};
  const PageWire wire = MakePageWire(V, F, mask, 100);
  EXPECT_EQ(wire.vertex_ids.size(), mask.size());  // at most the mask
  for (int v : wire.vertex_ids) EXPECT_TRUE(std::count(mask.begin(), mask.end(), v));
  EXPECT_TRUE(MakePageWire(V, F, {}, 0).vertex_ids.empty());
  EXPECT_TRUE(MakePageWire(Eigen::MatrixX3d(0, 3), FaceMatrix(0, 3), {}, 10).vertex_ids.empty());
}

TEST(PageRecord, Layout) {
  ProjectedFrame p;
  p.skin_points = {Eigen::Vector2d(10.25, 20.5), Eigen::Vector2d(30, 40), Eigen::Vector2d(NAN, NAN)};
  p.skin_point_visible = {1, 0, 1};
  p.markers.resize(2, 2);
  p.markers << 1, NAN, 2, NAN;
  CameraObservations o;
  o.markers.resize(2, 2);
  o.markers << 1.5, 7, 2.5, 8;
  p.pupil_centre[0] = p.pupil_centre[1] = Eigen::Vector2d(5, 6);
  p.incisor[0] = p.incisor[1] = Eigen::Vector2d(NAN, NAN);
  p.iris[0].px = {Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0), Eigen::Vector2d(1, 1), Eigen::Vector2d(0, 1)};
  p.iris[0].visible = {1, 1, 0, 1};
  const std::vector<int16_t> r = EncodePageRecord(p, o);
  const size_t fixed = 2 * 3 + 4 * 2 + 16;
  ASSERT_GE(r.size(), fixed);
  EXPECT_EQ(r[0], int16_t(10.25 * kPageUnitsPerPixel));
  EXPECT_EQ(r[1], int16_t(20.5 * kPageUnitsPerPixel));
  EXPECT_EQ(r[2], kPageMissing);  // hidden
  EXPECT_EQ(r[4], kPageMissing);  // behind the camera
  EXPECT_EQ(r[6], 4);             // solved marker 0 at (1, 2)
  EXPECT_EQ(r[8], kPageMissing);  // marker 1 not solved
  EXPECT_EQ(r[10], 6);            // observed marker 0 at (1.5, 2.5)
  // The iris: a visible run of two points (0, 0)-(1, 0), then a lone visible point (dropped).
  ASSERT_EQ(r.size(), fixed + 2 + 4);
  EXPECT_EQ(r[fixed], 3);      // layer: iris left
  EXPECT_EQ(r[fixed + 1], 2);  // points
  EXPECT_EQ(r[fixed + 4], int16_t(kPageUnitsPerPixel));
  // Far off the image: missing, not wrapped.
  p.skin_points[0] = Eigen::Vector2d(1e5, 0);
  EXPECT_EQ(EncodePageRecord(p, o)[0], kPageMissing);
}

TEST(PageHtml, SelfContained) {
  PageData d;
  d.shot = "shot </script>";
  d.frames = {10, 11, 12};
  d.cameras = {"cam"};
  d.camera_sizes = {{64, 48}};
  d.markers = 0;
  d.chunk_frames = 2;
  PageSolve s;
  s.label = "A";
  s.records.assign(1, std::vector<std::vector<int16_t>>(3, std::vector<int16_t>(16, kPageMissing)));
  s.errors.assign(1, std::vector<FrameErrors>(3));
  d.solves = {s};
  const std::string html = ReviewPageHtml(d);
  EXPECT_EQ(html.find("://"), std::string::npos);
  EXPECT_NE(html.find("id=\"d0_0_0\""), std::string::npos);
  EXPECT_NE(html.find("id=\"d0_0_1\""), std::string::npos);  // 3 frames in chunks of 2
  EXPECT_EQ(html.find("id=\"d0_0_2\""), std::string::npos);
  EXPECT_EQ(html.find("shot </script>"), std::string::npos);  // escaped in the title and the JSON
  EXPECT_NE(html.find("window.sinewReview"), std::string::npos);
}

}  // namespace
}  // namespace sinew
