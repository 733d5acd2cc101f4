// Template transfer (issue 7): the landmark warp, closest points, and the transfer of sinew's
// template (data/template/) onto a smoothly deformed face with known correspondence.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>

#include "core/file.h"
#include "model/actor.h"
#include "model/template_transfer.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

const Actor& Template() {
  static const Actor a = ReadActor(std::string(SINEW_DATA_DIR) + "/template");
  return a;
}

// A smooth, non-affine change of proportions (narrower, longer, bigger nose, wavy midline), with
// local stretches within 0.9..1.1 of the overall scale, like a real second face.
Eigen::Vector3d Deform(const Eigen::Vector3d& p) {
  const double nose = 6.0 * std::exp(-(p.x() * p.x() + std::pow(p.y() + 5.0, 2)) / (2 * 15.0 * 15.0));
  return Eigen::Vector3d(0.94 * p.x() + 0.0004 * p.x() * p.y(), 1.06 * p.y() + 2.0 * std::sin(p.x() / 30.0),
                         0.95 * p.z() + nose);
}

TriMesh Deformed(const TriMesh& m) {
  TriMesh out = m;
  for (int v = 0; v < m.vertices.rows(); ++v) out.vertices.row(v) = Deform(m.vertices.row(v).transpose()).transpose();
  return out;
}

TEST(LandmarkWarp, InterpolatesCentresAndReproducesAffineMaps) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-50, 50);
  Eigen::MatrixX3d from(30, 3), to(30, 3), affine(30, 3);
  Eigen::Matrix3d A;
  A << 1.1, 0.1, 0.0, -0.05, 0.9, 0.2, 0.0, 0.1, 1.2;
  const Eigen::Vector3d b(3, -2, 5);
  for (int i = 0; i < 30; ++i) {
    from.row(i) << u(rng), u(rng), u(rng);
    to.row(i) = from.row(i) + Eigen::RowVector3d(u(rng), u(rng), u(rng)) * 0.1;
    affine.row(i) = (A * from.row(i).transpose() + b).transpose();
  }
  const LandmarkWarp w = LandmarkWarp::Fit(from, to);
  EXPECT_LT((w.Apply(from) - to).cwiseAbs().maxCoeff(), 1e-8);
  const LandmarkWarp wa = LandmarkWarp::Fit(from, affine);
  for (int k = 0; k < 10; ++k) {
    const Eigen::Vector3d x(u(rng) * 2, u(rng) * 2, u(rng) * 2);
    EXPECT_LT((wa.Apply(x) - (A * x + b)).norm(), 1e-7);
  }
  Eigen::MatrixX3d flat = from;
  flat.col(2).setZero();
  EXPECT_INPUT_ERROR(LandmarkWarp::Fit(flat, to), "coplanar");
}

TEST(ClosestPointQuery, MatchesBruteForce) {
  const TriMesh& m = Template().neutral;
  const ClosestPointQuery q(m.vertices, m.faces);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> ux(-80, 80), uy(-120, 110), uz(-20, 130);
  for (int k = 0; k < 60; ++k) {
    const Eigen::Vector3d p(ux(rng), uy(rng), uz(rng));
    SurfacePoint sp;
    double d = 0;
    ASSERT_TRUE(q.Closest(p, &sp, &d));
    double best = 1e300;
    for (int f = 0; f < m.faces.rows(); ++f) {
      const Eigen::Vector3d a = m.vertices.row(m.faces(f, 0)), b = m.vertices.row(m.faces(f, 1)),
                            c = m.vertices.row(m.faces(f, 2));
      const Eigen::Vector3d bc = ClosestPointBarycentric(p, a, b, c);
      best = std::min(best, (bc[0] * a + bc[1] * b + bc[2] * c - p).norm());
    }
    EXPECT_NEAR(d, best, 1e-9) << "query " << k;
    EXPECT_NEAR(sp.barycentric.sum(), 1.0, 1e-12);
    EXPECT_GE(sp.barycentric.minCoeff(), -1e-12);
  }
  // A filter that accepts nothing finds nothing.
  SurfacePoint sp;
  double d;
  EXPECT_FALSE(q.Closest(Eigen::Vector3d(0, 0, 100), &sp, &d, [](int) { return false; }));
}

TEST(ClosestPointBarycentric, RegionsOfATriangle) {
  const Eigen::Vector3d a(0, 0, 0), b(10, 0, 0), c(0, 10, 0);
  EXPECT_TRUE(ClosestPointBarycentric(Eigen::Vector3d(-5, -5, 3), a, b, c).isApprox(Eigen::Vector3d(1, 0, 0)));
  EXPECT_TRUE(ClosestPointBarycentric(Eigen::Vector3d(5, -5, 0), a, b, c).isApprox(Eigen::Vector3d(0.5, 0.5, 0)));
  EXPECT_TRUE(ClosestPointBarycentric(Eigen::Vector3d(2, 3, 7), a, b, c).isApprox(Eigen::Vector3d(0.5, 0.2, 0.3)));
  EXPECT_TRUE(ClosestPointBarycentric(Eigen::Vector3d(20, 20, 0), a, b, c).isApprox(Eigen::Vector3d(0, 0.5, 0.5)));
}

TEST(TemplateTransfer, OntoItselfIsTheIdentity) {
  const Actor& t = Template();
  const TemplateTransferResult r = TransferTemplate(t, t.neutral, t.landmarks);
  EXPECT_NEAR(r.scale, 1.0, 1e-12);
  EXPECT_LT(r.max_projection_mm, 1e-6);
  EXPECT_EQ(r.face_mask, t.face_mask);
  const Eigen::MatrixX3d n = VertexNormals(t.neutral.vertices, t.neutral.faces);
  for (int c = 0; c < t.muscles.size(); ++c)
    for (size_t k = 0; k < t.muscles.curves[c].points.size(); ++k) {
      const Eigen::Vector3d a = EvaluateSurfacePoint(t.muscles.curves[c].points[k], t.neutral.vertices, t.neutral.faces, n);
      const Eigen::Vector3d b = EvaluateSurfacePoint(r.muscles.curves[c].points[k], t.neutral.vertices, t.neutral.faces, n);
      EXPECT_LT((a - b).norm(), 1e-6) << t.muscles.curves[c].name << " point " << k;
    }
  EXPECT_LT((r.markers.Evaluate(t.neutral.vertices, t.neutral.faces) -
             t.markers.Evaluate(t.neutral.vertices, t.neutral.faces)).cwiseAbs().maxCoeff(), 1e-6);
}

// Curves keep rest lengths within 15% (scaled by face size), stay in the face mask, keep their
// partition and depths; markers land where the known correspondence puts them and keep the
// angular order of their neighbours.
TEST(TemplateTransfer, DeformedFaceWithKnownCorrespondence) {
  const Actor& t = Template();
  const TriMesh target = Deformed(t.neutral);
  const TemplateTransferResult r = TransferTemplate(t, target, t.landmarks);
  std::printf("deformed face: scale %.3f, projection mean %.3f max %.3f mm, %d side-constrained points\n", r.scale,
              r.mean_projection_mm, r.max_projection_mm, r.side_constrained);
  ASSERT_EQ(r.muscles.size(), t.muscles.size());
  ASSERT_EQ(r.markers.size(), t.markers.size());
  const Eigen::VectorXd l0 = CurveLengths(t.muscles, t.neutral.vertices, t.neutral.faces);
  const Eigen::VectorXd l1 = CurveLengths(r.muscles, target.vertices, target.faces);
  const Eigen::ArrayXd ratio = l1.array() / (l0.array() * r.scale);
  std::printf("rest-length ratio %.3f..%.3f\n", ratio.minCoeff(), ratio.maxCoeff());
  for (int c = 0; c < ratio.size(); ++c)
    if (std::abs(ratio[c] - 1) > 0.15) std::printf("  %s %.3f (%.1f mm)\n", t.muscles.curves[c].name.c_str(), ratio[c], l0[c]);
  EXPECT_GT(ratio.minCoeff(), 0.85);
  EXPECT_LT(ratio.maxCoeff(), 1.15);
  std::set<int> mask(r.face_mask.begin(), r.face_mask.end());
  for (int c = 0; c < r.muscles.size(); ++c) {
    const MuscleCurve& a = t.muscles.curves[c];
    const MuscleCurve& b = r.muscles.curves[c];
    EXPECT_EQ(a.name, b.name);
    EXPECT_EQ(a.region, b.region);
    EXPECT_EQ(a.mirror, b.mirror);
    for (size_t k = 0; k < b.points.size(); ++k) {
      EXPECT_EQ(a.points[k].depth_mm, b.points[k].depth_mm);
      for (int j = 0; j < 3; ++j) EXPECT_TRUE(mask.count(target.faces(b.points[k].triangle, j))) << b.name << " " << k;
    }
  }
  // The carried mask (before the curve rule) already held nearly all of them.
  std::printf("mask: %zu vertices, %d added for curve triangles\n", r.face_mask.size(), r.mask_added_for_curves);
  EXPECT_LT(r.mask_added_for_curves, int(0.02 * r.face_mask.size()));
  // Correspondence: a marker lands within 2 mm of the deformed template marker.
  const Eigen::MatrixX3d m0 = t.markers.Evaluate(t.neutral.vertices, t.neutral.faces);
  const Eigen::MatrixX3d m1 = r.markers.Evaluate(target.vertices, target.faces);
  double worst = 0;
  for (int m = 0; m < m0.rows(); ++m) worst = std::max(worst, (m1.row(m).transpose() - Deform(m0.row(m).transpose())).norm());
  std::printf("markers: worst distance to the true correspondence %.3f mm\n", worst);
  EXPECT_LT(worst, 2.0);
  // Mask: the same vertices (the deformation is a bijection), up to a thin rim.
  std::set<int> m_t(t.face_mask.begin(), t.face_mask.end());
  int differ = 0;
  for (int v = 0; v < target.vertices.rows(); ++v) differ += int(m_t.count(v) != mask.count(v));
  EXPECT_LT(differ, int(0.03 * t.face_mask.size()));
}

TEST(TemplateTransfer, BadLandmarks) {
  const Actor& t = Template();
  std::vector<int> few(t.landmarks.begin(), t.landmarks.begin() + 60);
  EXPECT_INPUT_ERROR(TransferTemplate(t, t.neutral, few), "68 landmarks");
  TemplateTransferOptions o;
  o.mouth_side_radius_mm = -1;
  EXPECT_INPUT_ERROR(TransferTemplate(t, t.neutral, t.landmarks, o), "mouth_side_radius_mm");
}

}  // namespace
}  // namespace sinew
