#include "solver/facs_baseline.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "core/random.h"
#include "tests/testing/test_puppet.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

// A random blendshape rig: N vertices, K shapes of a few mm.
FacsRig MakeRig(int N, int K, uint64_t seed) {
  Random rng(seed);
  FacsRig rig;
  rig.neutral.resize(N, 3);
  for (int v = 0; v < N; ++v) rig.neutral.row(v) << rng.Uniform(-50, 50), rng.Uniform(-60, 40), rng.Uniform(40, 80);
  rig.shapes.resize(3 * N, K);
  for (int i = 0; i < 3 * N; ++i)
    for (int k = 0; k < K; ++k) rig.shapes(i, k) = rng.Normal(0, 3.0);
  return rig;
}

// M markers, each on a triangle of three rig vertices with random barycentrics and an offset.
std::vector<MarkerEmbedding> MakeEmbeddings(int N, int M, uint64_t seed) {
  Random rng(seed);
  std::vector<MarkerEmbedding> e(M);
  for (int k = 0; k < M; ++k) {
    e[k].vertices << rng.UniformInt(N), rng.UniformInt(N), rng.UniformInt(N);
    Eigen::Vector3d b(rng.Uniform(0.1, 1), rng.Uniform(0.1, 1), rng.Uniform(0.1, 1));
    e[k].weights = b / b.sum();
    e[k].offset_mm = Eigen::Vector3d(rng.Normal(0, 1), rng.Normal(0, 1), rng.Normal(0, 1));
  }
  return e;
}

Eigen::Vector3d RigMarker(const FacsRig& rig, const MarkerEmbedding& e, const Eigen::VectorXd& w) {
  const Eigen::MatrixX3d V = FacsMesh(rig, w);
  Eigen::Vector3d p = e.offset_mm;
  for (int i = 0; i < 3; ++i) p += e.weights[i] * V.row(e.vertices[i]).transpose();
  return p;
}

// Weights per frame: smooth in time, some pinned at 0 and 1 so the bounds are active.
Eigen::MatrixXd MakeWeights(int F, int K, uint64_t seed) {
  Random rng(seed);
  Eigen::MatrixXd W(F, K);
  for (int k = 0; k < K; ++k) {
    const double phase = rng.Uniform(0, 6.28), speed = rng.Uniform(0.05, 0.2);
    for (int f = 0; f < F; ++f) W(f, k) = std::clamp(0.5 + 0.8 * std::sin(phase + speed * f), 0.0, 1.0);
  }
  return W;
}

SolveMarkers MakeMarkers(const FacsRig& rig, const std::vector<MarkerEmbedding>& emb, const Eigen::MatrixXd& W,
                         double noise_mm, double dropout, uint64_t seed) {
  Random rng(seed);
  const int F = int(W.rows()), M = int(emb.size());
  SolveMarkers m;
  m.embeddings = emb;
  for (int k = 0; k < M; ++k) m.names.push_back("m" + std::to_string(k));
  m.xyz = Eigen::MatrixXd::Constant(F, 3 * M, std::numeric_limits<double>::quiet_NaN());
  m.visible = VisibilityMask::Constant(F, M, false);
  for (int f = 0; f < F; ++f)
    for (int k = 0; k < M; ++k) {
      if (rng.Bernoulli(dropout)) continue;
      Eigen::Vector3d p = RigMarker(rig, emb[k], W.row(f).transpose());
      for (int i = 0; i < 3; ++i) p[i] += noise_mm * rng.Normal();
      m.xyz.row(f).segment<3>(3 * k) = p.transpose();
      m.visible(f, k) = true;
    }
  return m;
}

// ½ the gradient of the baseline's window cost (one window) at the solved weights.
Eigen::MatrixXd HalfGradient(const FacsRig& rig, const SolveMarkers& m, const FacsBaselineOptions& o,
                             const Eigen::MatrixXd& W) {
  const int F = int(W.rows()), K = int(W.cols()), M = m.num_markers();
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(F, K);
  for (int f = 0; f < F; ++f) {
    const Eigen::VectorXd w = W.row(f).transpose();
    const Eigen::MatrixX3d V = FacsMesh(rig, w);
    Eigen::VectorXd g = o.ridge_weight * w;
    for (int k = 0; k < M; ++k) {
      if (!m.visible(f, k)) continue;
      const MarkerEmbedding& e = m.embeddings[k];
      Eigen::Vector3d p = e.offset_mm;
      Eigen::MatrixXd Bk = Eigen::MatrixXd::Zero(3, K);
      for (int i = 0; i < 3; ++i) {
        p += e.weights[i] * V.row(e.vertices[i]).transpose();
        Bk += e.weights[i] * rig.shapes.middleRows(3 * e.vertices[i], 3);
      }
      const Eigen::Vector3d r = p - m.xyz.row(f).segment<3>(3 * k).transpose();
      double c = 1.0;
      if (o.marker_loss_scale_mm > 0 && r.norm() > o.marker_loss_scale_mm) c = o.marker_loss_scale_mm / r.norm();
      g += (c / M) * Bk.transpose() * r;
    }
    const double lam = o.smoothness_weight * (m.fps / 60.0) * (m.fps / 60.0);
    if (f > 0) g += lam * (W.row(f) - W.row(f - 1)).transpose();
    if (f + 1 < F) g += lam * (W.row(f) - W.row(f + 1)).transpose();
    G.row(f) = g.transpose();
  }
  return G;
}

// KKT of the box [0, 1]: gradient ≈ 0 on free weights, ≥ 0 at 0, ≤ 0 at 1. Returns the largest
// violation.
double KktViolation(const Eigen::MatrixXd& W, const Eigen::MatrixXd& G) {
  double worst = 0;
  for (int f = 0; f < W.rows(); ++f)
    for (int k = 0; k < W.cols(); ++k) {
      const double w = W(f, k), g = G(f, k);
      double v;
      if (w <= 0.0) v = std::max(0.0, -g);
      else if (w >= 1.0) v = std::max(0.0, g);
      else v = std::abs(g);
      worst = std::max(worst, v);
    }
  return worst;
}

TEST(FacsBaseline, RecoversWeightsFromExactMarkers) {
  const FacsRig rig = MakeRig(60, 8, 1);
  const std::vector<MarkerEmbedding> emb = MakeEmbeddings(60, 30, 2);
  const Eigen::MatrixXd truth = MakeWeights(40, 8, 3);
  const SolveMarkers m = MakeMarkers(rig, emb, truth, 0.0, 0.0, 4);
  FacsBaselineOptions o;
  o.marker_filter.half_width_frames = 0;  // the solver's own terms on the markers as given
  o.ridge_weight = 1e-9;
  o.smoothness_weight = 0;
  o.threads = 1;
  const FacsSolveResult r = SolveFacsBaseline(rig, m, o);
  ASSERT_EQ(r.values.rows(), 40);
  ASSERT_EQ(r.values.cols(), 8);
  EXPECT_LT((r.values - truth).cwiseAbs().maxCoeff(), 1e-5);
  EXPECT_LT(r.summary.mean_marker_residual_mm(), 1e-5);
  EXPECT_EQ(r.channels.front(), "facs/shape_000");
  EXPECT_EQ(r.channels.back(), "facs/shape_007");
}

TEST(FacsBaseline, BoundsBindWhereTheMarkersAskForMore) {
  // Markers made with weights in [−0.3, 1.3]: the solve must stop at 0 and 1, at a KKT point.
  const FacsRig rig = MakeRig(60, 8, 1);
  const std::vector<MarkerEmbedding> emb = MakeEmbeddings(60, 30, 2);
  Eigen::MatrixXd truth(40, 8);
  for (int f = 0; f < 40; ++f)
    for (int k = 0; k < 8; ++k) truth(f, k) = 0.5 + 0.8 * std::sin(0.7 * k + 0.15 * f);
  const SolveMarkers m = MakeMarkers(rig, emb, truth, 0.0, 0.0, 4);
  FacsBaselineOptions o;
  o.marker_filter.half_width_frames = 0;  // the solver's own terms on the markers as given
  o.threads = 1;
  o.marker_loss_scale_mm = 0;
  o.function_tolerance = 0;
  const FacsSolveResult r = SolveFacsBaseline(rig, m, o);
  int at0 = 0, at1 = 0;
  for (int f = 0; f < 40; ++f) at0 += r.summary.weights_at_lower[f], at1 += r.summary.weights_at_upper[f];
  EXPECT_GT(at0, 0);
  EXPECT_GT(at1, 0);
  EXPECT_GE(r.values.minCoeff(), 0.0);
  EXPECT_LE(r.values.maxCoeff(), 1.0);
  EXPECT_LT(KktViolation(r.values, HalfGradient(rig, m, o, r.values)), 1e-9);
}

TEST(FacsBaseline, WindowSolveMeetsKktWithTemporalTermsAndDropouts) {
  // More shapes than the markers can separate well, noise, dropouts: the QP (least squares) and
  // the Huber problem, each solved to its optimality conditions over a 50-frame window.
  const FacsRig rig = MakeRig(50, 20, 5);
  const std::vector<MarkerEmbedding> emb = MakeEmbeddings(50, 12, 6);
  const Eigen::MatrixXd truth = MakeWeights(50, 20, 7);
  const SolveMarkers m = MakeMarkers(rig, emb, truth, 0.3, 0.1, 8);
  for (double huber : {0.0, 0.5}) {
    FacsBaselineOptions o;
    o.marker_filter.half_width_frames = 0;  // the solver's own terms on the markers as given
    o.window.length = 50;
    o.window.overlap = 0;
    o.ridge_weight = 1e-3;
    o.smoothness_weight = 0.5;
    o.marker_loss_scale_mm = huber;
    o.function_tolerance = 0;  // run to the round-off limit
    o.threads = 1;
    const FacsSolveResult r = SolveFacsBaseline(rig, m, o);
    ASSERT_EQ(r.summary.windows.size(), 1u);
    const Eigen::MatrixXd G = HalfGradient(rig, m, o, r.values);
    // The QP is exact to round-off; the Huber cost is not quadratic, so its last iterations are
    // limited by the round-off of the cost itself (a gradient of 1e-6 changes it by ~1e-14).
    EXPECT_LT(KktViolation(r.values, G), huber > 0 ? 1e-5 : 1e-9) << "Huber scale " << huber;
    EXPECT_GE(r.values.minCoeff(), 0.0);
    EXPECT_LE(r.values.maxCoeff(), 1.0);
  }
}

TEST(FacsBaseline, SmoothnessReducesJitter) {
  const FacsRig rig = MakeRig(50, 10, 9);
  const std::vector<MarkerEmbedding> emb = MakeEmbeddings(50, 20, 10);
  const Eigen::MatrixXd truth = MakeWeights(60, 10, 11);
  const SolveMarkers m = MakeMarkers(rig, emb, truth, 0.5, 0.0, 12);
  auto jitter = [](const Eigen::MatrixXd& W) {
    double s = 0;
    for (int f = 1; f + 1 < W.rows(); ++f) s += (W.row(f + 1) - 2 * W.row(f) + W.row(f - 1)).norm();
    return s;
  };
  FacsBaselineOptions o;
  o.marker_filter.half_width_frames = 0;  // the solver's own terms on the markers as given
  o.threads = 1;
  o.smoothness_weight = 0;
  const double rough = jitter(SolveFacsBaseline(rig, m, o).values);
  o.smoothness_weight = 10.0;
  const double smooth = jitter(SolveFacsBaseline(rig, m, o).values);
  EXPECT_LT(smooth, 0.5 * rough);
}

TEST(FacsBaseline, HuberResistsOutliers) {
  const FacsRig rig = MakeRig(60, 8, 13);
  const std::vector<MarkerEmbedding> emb = MakeEmbeddings(60, 40, 14);
  const Eigen::MatrixXd truth = MakeWeights(30, 8, 15);
  SolveMarkers m = MakeMarkers(rig, emb, truth, 0.05, 0.0, 16);
  for (int f = 0; f < 30; ++f) m.xyz(f, 3 * (f % 40)) += 25.0;  // one marker 25 mm off per frame
  FacsBaselineOptions o;
  o.marker_filter.half_width_frames = 0;  // the solver's own terms on the markers as given
  o.threads = 1;
  o.ridge_weight = 1e-6;
  o.smoothness_weight = 0;
  o.marker_loss_scale_mm = 0;
  const double ls = (SolveFacsBaseline(rig, m, o).values - truth).cwiseAbs().mean();
  o.marker_loss_scale_mm = 0.5;
  const double robust = (SolveFacsBaseline(rig, m, o).values - truth).cwiseAbs().mean();
  EXPECT_LT(robust, 0.3 * ls);
  EXPECT_LT(robust, 0.01);
}

TEST(FacsBaseline, FiltersTheMarkersAsTheSinewSolveDoes) {
  // Smooth weights, 0.5 mm noise: the default marker filter (solver/marker_filter.h) runs first,
  // reports the noise it estimated and brings the weights closer to the truth.
  const FacsRig rig = MakeRig(60, 8, 21);
  const std::vector<MarkerEmbedding> emb = MakeEmbeddings(60, 40, 22);
  const Eigen::MatrixXd truth = MakeWeights(120, 8, 23);
  const SolveMarkers m = MakeMarkers(rig, emb, truth, 0.5, 0.0, 24);
  FacsBaselineOptions o;
  o.threads = 1;
  o.smoothness_weight = 0;
  const FacsSolveResult filtered = SolveFacsBaseline(rig, m, o);
  EXPECT_EQ(filtered.summary.marker_filter.half_width_frames, 3);
  EXPECT_NEAR(filtered.summary.marker_filter.noise_mm, 0.5, 0.1);
  EXPECT_GT(filtered.summary.marker_filter.change_rms_mm, 0.2);
  o.marker_filter.half_width_frames = 0;
  const FacsSolveResult raw = SolveFacsBaseline(rig, m, o);
  EXPECT_EQ(raw.summary.marker_filter.change_rms_mm, 0.0);
  const double e_filtered = (filtered.values - truth).cwiseAbs().mean(),
               e_raw = (raw.values - truth).cwiseAbs().mean();
  EXPECT_LT(e_filtered, 0.8 * e_raw) << e_filtered << " against " << e_raw;
}

TEST(FacsBaseline, ResultDoesNotDependOnThreads) {
  const FacsRig rig = MakeRig(40, 6, 17);
  const std::vector<MarkerEmbedding> emb = MakeEmbeddings(40, 15, 18);
  const SolveMarkers m = MakeMarkers(rig, emb, MakeWeights(100, 6, 19), 0.2, 0.05, 20);
  FacsBaselineOptions o;
  o.window.length = 30;
  o.window.overlap = 8;
  o.threads = 1;
  const FacsSolveResult a = SolveFacsBaseline(rig, m, o);
  o.threads = 3;
  const FacsSolveResult b = SolveFacsBaseline(rig, m, o);
  EXPECT_GT(a.summary.windows.size(), 3u);
  EXPECT_EQ((a.values - b.values).cwiseAbs().maxCoeff(), 0.0);
}

TEST(FacsBaseline, BoxQpMeetsKkt) {
  Random rng(21);
  for (int trial = 0; trial < 20; ++trial) {
    const int K = 3 + trial;
    Eigen::MatrixXd R(K + 2, K);
    for (int i = 0; i < R.size(); ++i) R.data()[i] = rng.Normal();
    const Eigen::MatrixXd A = R.transpose() * R + 1e-3 * Eigen::MatrixXd::Identity(K, K);
    Eigen::VectorXd b(K);
    for (int i = 0; i < K; ++i) b[i] = rng.Normal(0, 3);
    Eigen::VectorXd w = Eigen::VectorXd::Constant(K, 0.5);
    SolveBoxQp(A, b, 0.0, 1.0, 100, &w);
    const Eigen::VectorXd g = A * w - b;
    EXPECT_LT(KktViolation(w.transpose(), g.transpose()), 1e-9 * (1 + b.norm())) << "K " << K;
  }
  // Interior optimum: the unconstrained solution.
  const Eigen::Matrix2d A = (Eigen::Matrix2d() << 2, 0.5, 0.5, 1).finished();
  const Eigen::Vector2d x(0.3, 0.6);
  Eigen::VectorXd w = Eigen::VectorXd::Zero(2);
  SolveBoxQp(A, A * x, 0.0, 1.0, 50, &w);
  EXPECT_LT((w - x).norm(), 1e-12);
}

TEST(FacsBaseline, FarthestPointShapes) {
  // Columns: 0 small, 1 large, 2 a copy of 1, 3 opposite of 1, 4 zero.
  Eigen::MatrixXf c = Eigen::MatrixXf::Zero(9, 5);
  c.col(0) << 1, 0, 0, 0, 0, 0, 0, 0, 0;
  c.col(1) << 0, 5, 0, 0, 0, 0, 0, 0, 0;
  c.col(2) = c.col(1);
  c.col(3) = -c.col(1);
  const std::vector<int> mask = {0, 1, 2};
  const std::vector<int> all = FarthestPointShapes(c, mask, 10);
  ASSERT_GE(all.size(), 3u);
  EXPECT_EQ(all[0], 1);  // the strongest first
  EXPECT_EQ(all[1], 3);  // then the farthest from it
  EXPECT_EQ(std::count(all.begin(), all.end(), 2), 0);  // never a duplicate
  EXPECT_EQ(all.size(), 4u);  // 0, 1, 3 and the zero shape are distinct; the copy is not
  EXPECT_EQ(FarthestPointShapes(c, mask, 2).size(), 2u);
  // Only mask rows count: outside the mask everything is equal.
  Eigen::MatrixXf d = Eigen::MatrixXf::Zero(9, 2);
  d.col(0) << 0, 0, 0, 9, 9, 9, 0, 0, 0;
  d.col(1) << 0, 0, 1, 0, 0, 0, 0, 0, 0;
  EXPECT_EQ(FarthestPointShapes(d, {0}, 1)[0], 1);
  EXPECT_INPUT_ERROR(FarthestPointShapes(d, {7}, 1), "face-mask vertex 7");
}

TEST(FacsBaseline, RigFromPuppetAndMesh) {
  const Puppet p = testing::MakeTestPuppet();
  const FacsRig rig = FacsRigFromPuppet(p);
  EXPECT_EQ(rig.num_shapes(), 5);
  Eigen::VectorXd w = Eigen::VectorXd::Zero(5);
  EXPECT_EQ((FacsMesh(rig, w) - p.neutral).norm(), 0.0);  // zero weights → the neutral exactly
  w[2] = 1;
  const Eigen::MatrixX3d V = FacsMesh(rig, w);
  EXPECT_NEAR(V(4, 1) - p.neutral(4, 1), p.facs_shapes(3 * 4 + 1, 2), 1e-12);
  Puppet none = p;
  none.facs_shapes.resize(0, 0);
  EXPECT_INPUT_ERROR(FacsRigFromPuppet(none), "no FACS-baseline shapes");
}

TEST(FacsBaseline, BadInput) {
  const FacsRig rig = MakeRig(20, 4, 22);
  const std::vector<MarkerEmbedding> emb = MakeEmbeddings(20, 6, 23);
  SolveMarkers m = MakeMarkers(rig, emb, MakeWeights(10, 4, 24), 0.0, 0.0, 25);
  FacsBaselineOptions o;
  SolveMarkers empty = m;
  empty.xyz.resize(0, 18);
  empty.visible.resize(0, 6);
  EXPECT_INPUT_ERROR(SolveFacsBaseline(rig, empty, o), "empty frame range");
  SolveMarkers nan = m;
  nan.xyz(3, 4) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_INPUT_ERROR(SolveFacsBaseline(rig, nan, o), "visible but not finite");
  FacsRig no_shapes = rig;
  no_shapes.shapes.resize(60, 0);
  EXPECT_INPUT_ERROR(SolveFacsBaseline(no_shapes, m, o), "no shapes");
  FacsRig bad_rows = rig;
  bad_rows.shapes.resize(30, 4);
  bad_rows.shapes.setZero();
  EXPECT_INPUT_ERROR(SolveFacsBaseline(bad_rows, m, o), "expected 3N");
  o.ridge_weight = 0;
  EXPECT_INPUT_ERROR(SolveFacsBaseline(rig, m, o), "ridge_weight");
  o = FacsBaselineOptions();
  o.smoothness_weight = -1;
  EXPECT_INPUT_ERROR(o.Check(), "smoothness_weight");
  o = FacsBaselineOptions();
  o.window.length = 0;
  EXPECT_THROW(o.Check(), InputError);
  // Every marker missing in a frame: the weights fall back to the prior (0) there, no failure.
  SolveMarkers gap = m;
  for (int k = 0; k < 6; ++k) gap.visible(5, k) = false;
  o = FacsBaselineOptions();
  o.smoothness_weight = 0;
  o.marker_filter.fill_gaps_frames = 0;
  const FacsSolveResult r = SolveFacsBaseline(rig, gap, o);
  EXPECT_EQ(r.values.row(5).norm(), 0.0);
  EXPECT_EQ(r.summary.marker_residual_mm[5], -1.0);
  // With the filter's gap filling (the default) that one-frame gap is filled from its
  // neighbours, so the frame is solved like the others.
  o.marker_filter = MarkerFilterOptions();
  o.marker_filter.min_noise_mm = 0;  // these markers are exact
  const FacsSolveResult filled = SolveFacsBaseline(rig, gap, o);
  EXPECT_EQ(filled.summary.marker_filter.filled_samples, 6);
  EXPECT_GE(filled.summary.marker_residual_mm[5], 0.0);
  EXPECT_GT(filled.values.row(5).norm(), 0.0);
}

}  // namespace
}  // namespace sinew
