#include "solver/pseudo_inverse.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/QR>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "core/random.h"

namespace sinew {
namespace {

// A random PCA prior over N vertices with r orthonormal components and decaying variances, and M
// markers embedded on random vertex triples with small offsets.
struct Scene {
  PseudoInversePrior prior;
  std::vector<MarkerEmbedding> markers;
};

Scene MakeScene(int num_vertices, int r, int num_markers, uint64_t seed) {
  Random rng(seed);
  Scene s;
  s.prior.mean.resize(3 * num_vertices);
  for (int i = 0; i < s.prior.mean.size(); ++i) s.prior.mean[i] = rng.Uniform(-50, 50);
  Eigen::MatrixXd g(3 * num_vertices, r);
  for (int i = 0; i < g.size(); ++i) g.data()[i] = rng.Normal();
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(g);
  s.prior.basis = qr.householderQ() * Eigen::MatrixXd::Identity(3 * num_vertices, r);
  s.prior.variances.resize(r);
  for (int i = 0; i < r; ++i) s.prior.variances[i] = 100.0 / (1 + i);  // mm²
  for (int k = 0; k < num_markers; ++k) {
    MarkerEmbedding e;
    for (int j = 0; j < 3; ++j) e.vertices[j] = rng.UniformInt(num_vertices);
    const double a = rng.Uniform(), b = rng.Uniform() * (1 - a);
    e.weights = Eigen::Vector3d(a, b, 1 - a - b);
    e.offset_mm = Eigen::Vector3d(rng.Normal(0, 1), rng.Normal(0, 1), rng.Normal(0, 1));
    s.markers.push_back(e);
  }
  return s;
}

Eigen::VectorXd SampleCoefficients(const PseudoInversePrior& prior, Random* rng) {
  Eigen::VectorXd c(prior.num_components());
  for (int i = 0; i < c.size(); ++i) c[i] = rng->Normal(0, std::sqrt(prior.variances[i]));
  return c;
}

// Markers from the model, computed directly from the embeddings (independently of S).
Eigen::VectorXd ModelMarkers(const Scene& s, const Eigen::VectorXd& c) {
  const Eigen::VectorXd x = s.prior.mean + s.prior.basis * c;
  Eigen::VectorXd m(3 * s.markers.size());
  for (size_t k = 0; k < s.markers.size(); ++k) {
    Eigen::Vector3d p = s.markers[k].offset_mm;
    for (int j = 0; j < 3; ++j) p += s.markers[k].weights[j] * x.segment<3>(3 * s.markers[k].vertices[j]);
    m.segment<3>(3 * k) = p;
  }
  return m;
}

TEST(PseudoInverse, Nominal) {
  // r = 12 <= 3M = 30: markers from the model are explained exactly as σ_n → 0.
  const Scene s = MakeScene(200, 12, 10, 1);
  PseudoInverseOptions options;
  options.noise_mm = 1e-6;
  const PseudoInverse pinv(options, s.prior, s.markers);
  EXPECT_EQ(pinv.num_markers(), 10);
  EXPECT_EQ(pinv.num_components(), 12);
  Random rng(2);
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::VectorXd c = SampleCoefficients(s.prior, &rng);
    const Eigen::VectorXd m = ModelMarkers(s, c);
    const Eigen::VectorXd c_hat = pinv.SolveFrame(m, std::vector<bool>(10, true));
    EXPECT_LT((c_hat - c).norm(), 1e-6 * c.norm());
    EXPECT_LT((pinv.MarkersFor(c_hat) - m).cwiseAbs().maxCoeff(), 1e-6);
    // Targets at a subset agree with the full mesh.
    const std::vector<int> ids = {0, 17, 199, 42};
    const Eigen::MatrixX3d sub = pinv.TargetAt(c_hat, ids);
    const Eigen::MatrixX3d full = pinv.FullTarget(c_hat);
    ASSERT_EQ(sub.rows(), 4);
    for (size_t i = 0; i < ids.size(); ++i) {
      EXPECT_LT((sub.row(i) - full.row(ids[i])).norm(), 1e-9);
      const Eigen::Vector3d truth = s.prior.mean.segment<3>(3 * ids[i]) +
                                    s.prior.basis.middleRows<3>(3 * ids[i]) * c;
      EXPECT_LT((sub.row(i).transpose() - truth).norm(), 1e-5);
    }
  }
}

TEST(PseudoInverse, SparseSelectionMatchesEmbeddings) {
  const Scene s = MakeScene(100, 8, 6, 3);
  PseudoInverseOptions options;
  const Eigen::SparseMatrix<double> sel = MarkerSelectionMatrix(s.markers, 100);
  EXPECT_EQ(sel.rows(), 18);
  EXPECT_EQ(sel.cols(), 300);
  Eigen::VectorXd offsets(18);
  for (int k = 0; k < 6; ++k) offsets.segment<3>(3 * k) = s.markers[k].offset_mm;
  const PseudoInverse a(options, s.prior, s.markers);
  const PseudoInverse b(options, s.prior, sel, offsets);
  Random rng(4);
  const Eigen::VectorXd m = ModelMarkers(s, SampleCoefficients(s.prior, &rng));
  const std::vector<bool> vis = {true, false, true, true, true, false};
  EXPECT_EQ(a.SolveFrame(m, vis), b.SolveFrame(m, vis));
}

TEST(PseudoInverse, MatchesClosedFormMap) {
  // Against a direct dense evaluation of c* = (U_oᵀU_o + σ²Λ⁻¹)⁻¹ U_oᵀ (m_o − S_o X̄ − o_o).
  const Scene s = MakeScene(60, 10, 5, 5);
  PseudoInverseOptions options;
  options.noise_mm = 2.0;
  const PseudoInverse pinv(options, s.prior, s.markers);
  Random rng(6);
  Eigen::VectorXd m = ModelMarkers(s, SampleCoefficients(s.prior, &rng));
  for (int i = 0; i < m.size(); ++i) m[i] += rng.Normal(0, 2.0);
  const Eigen::MatrixXd sel = Eigen::MatrixXd(MarkerSelectionMatrix(s.markers, 60));
  // Few markers missing (the full normal matrix less theirs) and most missing (built directly).
  for (const std::vector<bool>& vis : {std::vector<bool>{true, true, false, true, false},
                                       std::vector<bool>{false, true, false, false, false}}) {
    std::vector<int> rows;
    for (int k = 0; k < 5; ++k) {
      if (vis[k])
        for (int d = 0; d < 3; ++d) rows.push_back(3 * k + d);
    }
    Eigen::MatrixXd u_o(rows.size(), 10);
    Eigen::VectorXd r_o(rows.size());
    for (size_t i = 0; i < rows.size(); ++i) {
      u_o.row(i) = sel.row(rows[i]) * s.prior.basis;
      r_o[i] = m[rows[i]] - sel.row(rows[i]).dot(s.prior.mean) -
               s.markers[rows[i] / 3].offset_mm[rows[i] % 3];
    }
    Eigen::MatrixXd normal = u_o.transpose() * u_o;
    normal.diagonal() += (4.0 * s.prior.variances.cwiseInverse());
    const Eigen::VectorXd expected = normal.ldlt().solve(u_o.transpose() * r_o);
    EXPECT_LT((pinv.SolveFrame(m, vis) - expected).norm(), 1e-9 * (1 + expected.norm()));
  }
}

TEST(PseudoInverse, ReducesMarkerNoise) {
  // r = 5 components seen through 3M = 60 coordinates: the MAP fit removes most of the noise.
  const Scene s = MakeScene(300, 5, 20, 7);
  const double sigma = 1.0;
  PseudoInverseOptions options;
  options.noise_mm = sigma;
  const PseudoInverse pinv(options, s.prior, s.markers);
  Random rng(8);
  const int frames = 200;
  Eigen::MatrixXd clean(frames, 60), noisy(frames, 60);
  for (int t = 0; t < frames; ++t) {
    clean.row(t) = ModelMarkers(s, SampleCoefficients(s.prior, &rng)).transpose();
    for (int i = 0; i < 60; ++i) noisy(t, i) = clean(t, i) + rng.Normal(0, sigma);
  }
  const PseudoInverseResult result = pinv.Solve(noisy, VisibleWhereFinite(noisy));
  double err_in = 0, err_out = 0;
  for (int t = 0; t < frames; ++t) {
    err_in += (noisy.row(t) - clean.row(t)).squaredNorm();
    err_out += (pinv.MarkersFor(result.coefficients.row(t).transpose()) - clean.row(t).transpose())
                   .squaredNorm();
  }
  const double ratio = std::sqrt(err_out / err_in);
  EXPECT_LT(ratio, 0.45);  // ≈ sqrt(5 / 60) ≈ 0.29 expected.
  EXPECT_GT(ratio, 0.1);
}

TEST(PseudoInverse, MissingMarkers) {
  const Scene s = MakeScene(150, 6, 12, 9);
  PseudoInverseOptions options;
  options.noise_mm = 1e-5;
  options.threads = 1;
  const PseudoInverse pinv(options, s.prior, s.markers);
  Random rng(10);
  const int frames = 30;
  Eigen::MatrixXd markers(frames, 36);
  std::vector<Eigen::VectorXd> truth;
  for (int t = 0; t < frames; ++t) {
    truth.push_back(SampleCoefficients(s.prior, &rng));
    markers.row(t) = ModelMarkers(s, truth.back()).transpose();
    // Drop up to 8 of 12 markers (4 visible still give 12 >= r = 6 constraints).
    const int drop = t % 9;
    for (int d = 0; d < drop; ++d) {
      markers.block<1, 3>(t, 3 * ((t + 5 * d) % 12)).setConstant(
          std::numeric_limits<double>::quiet_NaN());
    }
  }
  markers.row(7).setConstant(std::numeric_limits<double>::quiet_NaN());  // No marker at all.
  const VisibilityMask vis = VisibleWhereFinite(markers);
  EXPECT_EQ(vis.row(7).count(), 0);
  const PseudoInverseResult result = pinv.Solve(markers, vis);
  EXPECT_EQ(result.summary.frames, frames);
  EXPECT_EQ(result.summary.frames_without_markers, 1);
  for (int t = 0; t < frames; ++t) {
    if (t == 7) {
      EXPECT_EQ(result.coefficients.row(t).norm(), 0.0);  // The prior mean.
      continue;
    }
    EXPECT_LT((result.coefficients.row(t).transpose() - truth[t]).norm(), 1e-4 * truth[t].norm())
        << "frame " << t << " visible " << vis.row(t).count();
  }
}

TEST(PseudoInverse, CachesOnePerVisibilityPattern) {
  const Scene s = MakeScene(80, 4, 6, 11);
  PseudoInverseOptions options;
  options.threads = 1;
  options.max_cache_entries = 2;
  const PseudoInverse pinv(options, s.prior, s.markers);
  Random rng(12);
  const Eigen::VectorXd m = ModelMarkers(s, SampleCoefficients(s.prior, &rng));
  const std::vector<bool> all(6, true);
  std::vector<bool> a = all, b = all;
  a[0] = false;
  b[1] = false;
  const Eigen::VectorXd first = pinv.SolveFrame(m, all);
  pinv.SolveFrame(m, all);
  pinv.SolveFrame(m, a);
  EXPECT_EQ(pinv.cache_stats().cache_misses, 2);
  EXPECT_EQ(pinv.cache_stats().cache_hits, 1);
  EXPECT_EQ(pinv.cache_size(), 2);
  pinv.SolveFrame(m, b);  // Evicts `all`, the least recently used.
  EXPECT_EQ(pinv.cache_stats().cache_evictions, 1);
  EXPECT_EQ(pinv.cache_size(), 2);
  pinv.SolveFrame(m, a);  // Still cached.
  EXPECT_EQ(pinv.cache_stats().cache_hits, 2);
  // A recomputed factor gives bit-identical results.
  EXPECT_EQ(pinv.SolveFrame(m, all), first);
  EXPECT_EQ(pinv.cache_stats().cache_misses, 4);

  // In a batch, frames sharing a pattern hit the cache.
  Eigen::MatrixXd batch(10, 18);
  VisibilityMask vis(10, 6);
  for (int t = 0; t < 10; ++t) {
    batch.row(t) = m.transpose();
    for (int k = 0; k < 6; ++k) vis(t, k) = !(t % 2 == 0 && k == 3);
  }
  const PseudoInverse fresh(options, s.prior, s.markers);
  const PseudoInverseResult r = fresh.Solve(batch, vis);
  EXPECT_EQ(r.summary.cache_misses, 2);
  EXPECT_EQ(r.summary.cache_hits, 8);
}

TEST(PseudoInverse, ResultsDoNotDependOnThreads) {
  const Scene s = MakeScene(120, 9, 15, 13);
  Random rng(14);
  const int frames = 64;
  Eigen::MatrixXd markers(frames, 45);
  for (int t = 0; t < frames; ++t) {
    markers.row(t) = ModelMarkers(s, SampleCoefficients(s.prior, &rng)).transpose();
    for (int i = 0; i < 45; ++i) markers(t, i) += rng.Normal(0, 0.3);
    if (t % 3 == 0) markers.block<1, 3>(t, 3 * (t % 15)).setConstant(NAN);
  }
  const VisibilityMask vis = VisibleWhereFinite(markers);
  Eigen::MatrixXd reference;
  for (int threads : {1, 2, 4, 7}) {
    PseudoInverseOptions options;
    options.threads = threads;
    options.max_cache_entries = 3;  // Forces evictions and recomputation mid-batch.
    const PseudoInverse pinv(options, s.prior, s.markers);
    const PseudoInverseResult r = pinv.Solve(markers, vis);
    if (threads == 1) {
      reference = r.coefficients;
    } else {
      EXPECT_EQ(r.coefficients, reference) << threads << " threads";
    }
  }
  // The batch matches frame-by-frame solves exactly.
  PseudoInverseOptions options;
  const PseudoInverse pinv(options, s.prior, s.markers);
  for (int t = 0; t < frames; t += 9) {
    std::vector<bool> v(15);
    for (int k = 0; k < 15; ++k) v[k] = vis(t, k);
    EXPECT_EQ(pinv.SolveFrame(markers.row(t).transpose(), v), reference.row(t).transpose());
  }
  // Subset targets for all frames agree with per-frame evaluation.
  const std::vector<int> ids = {3, 99, 50};
  const Eigen::MatrixXd targets = pinv.TargetsAt(reference, ids);
  ASSERT_EQ(targets.rows(), frames);
  ASSERT_EQ(targets.cols(), 9);
  for (int t = 0; t < frames; t += 13) {
    const Eigen::MatrixX3d one = pinv.TargetAt(reference.row(t).transpose(), ids);
    for (int i = 0; i < 3; ++i) {
      EXPECT_LT((targets.block<1, 3>(t, 3 * i) - one.row(i)).norm(), 1e-9);
    }
  }
}

TEST(PseudoInverse, BadInputs) {
  const Scene s = MakeScene(40, 3, 4, 15);
  PseudoInverseOptions options;
  {
    PseudoInverseOptions o;
    o.noise_mm = 0;
    EXPECT_THROW(o.Check(), InputError);
    o.noise_mm = NAN;
    EXPECT_THROW(o.Check(), InputError);
    o = PseudoInverseOptions();
    o.max_cache_entries = 0;
    EXPECT_THROW(o.Check(), InputError);
    o = PseudoInverseOptions();
    o.threads = -1;
    EXPECT_THROW(o.Check(), InputError);
    EXPECT_THROW(PseudoInverse(o, s.prior, s.markers), InputError);
  }
  {
    PseudoInversePrior p = s.prior;
    p.variances[1] = 0;
    EXPECT_THROW(PseudoInverse(options, p, s.markers), InputError);
    p = s.prior;
    p.variances.resize(2);
    EXPECT_THROW(PseudoInverse(options, p, s.markers), InputError);
    p = s.prior;
    p.mean.resize(p.mean.size() - 1);
    EXPECT_THROW(PseudoInverse(options, p, s.markers), InputError);
    p = s.prior;
    p.basis(0, 0) = NAN;
    EXPECT_THROW(PseudoInverse(options, p, s.markers), InputError);
  }
  {
    std::vector<MarkerEmbedding> m = s.markers;
    m[2].vertices[1] = 40;
    try {
      PseudoInverse(options, s.prior, m);
      FAIL() << "expected InputError";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("markers[2].vertices[1]"), std::string::npos) << e.what();
    }
    m = s.markers;
    m[0].weights[0] = NAN;
    EXPECT_THROW(PseudoInverse(options, s.prior, m), InputError);
    const Eigen::SparseMatrix<double> sel = MarkerSelectionMatrix(s.markers, 40);
    EXPECT_THROW(PseudoInverse(options, s.prior, sel, Eigen::VectorXd::Zero(11)), InputError);
    EXPECT_THROW(PseudoInverse(options, s.prior, Eigen::SparseMatrix<double>(12, 119),
                               Eigen::VectorXd::Zero(12)),
                 InputError);
  }
  const PseudoInverse pinv(options, s.prior, s.markers);
  Eigen::VectorXd m = Eigen::VectorXd::Zero(12);
  EXPECT_THROW(pinv.SolveFrame(Eigen::VectorXd::Zero(11), std::vector<bool>(4, true)), InputError);
  EXPECT_THROW(pinv.SolveFrame(m, std::vector<bool>(3, true)), InputError);
  m[4] = NAN;  // Marker 1 flagged visible with a NaN.
  EXPECT_THROW(pinv.SolveFrame(m, std::vector<bool>(4, true)), InputError);
  EXPECT_NO_THROW(pinv.SolveFrame(m, {true, false, true, true}));
  EXPECT_THROW(pinv.Solve(Eigen::MatrixXd::Zero(3, 12), VisibilityMask::Constant(2, 4, true)),
               InputError);
  EXPECT_THROW(pinv.TargetAt(Eigen::VectorXd::Zero(3), {40}), InputError);
  EXPECT_THROW(pinv.TargetAt(Eigen::VectorXd::Zero(2), {0}), InputError);
  EXPECT_THROW(pinv.TargetsAt(Eigen::MatrixXd::Zero(2, 3), {-1}), InputError);
  EXPECT_THROW(VisibleWhereFinite(Eigen::MatrixXd::Zero(2, 5)), InputError);
}

}  // namespace
}  // namespace sinew
