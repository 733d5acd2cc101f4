#include "model/autoencoder.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include "core/error.h"
#include "core/npy.h"
#include "core/random.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

Eigen::VectorXd RandomVector(int n, double scale, Random* random) {
  Eigen::VectorXd v(n);
  for (int i = 0; i < n; ++i) v[i] = scale * random->Normal();
  return v;
}

// A random network with non-trivial normalisation and biases (so AE(0, c) != 0).
StrainAutoencoder RandomNetwork(int n, int c, uint64_t seed) {
  StrainAutoencoder ae = StrainAutoencoder::Initialize(AutoencoderLayout(), n, c, seed);
  Random random(seed + 100);
  Eigen::VectorXd params = ae.GetParameters();
  for (int i = 0; i < params.size(); ++i) params[i] += 0.1 * random.Normal();
  ae.SetParameters(params);
  Eigen::VectorXd gs(n), co(c), cs(c);
  for (int i = 0; i < n; ++i) gs[i] = random.Uniform(0.02, 0.2);
  for (int i = 0; i < c; ++i) {
    co[i] = random.Uniform(-1, 1);
    cs[i] = random.Uniform(0.5, 2);
  }
  ae.SetNormalization(gs, co, cs);
  return ae;
}

// Synthetic strains on a 2-D nonlinear manifold that moves with a scalar condition:
// γ = A z + 0.5 (B z)² + 0.3 c (C z), z ∈ [−1, 1]², so γ(z = 0) = 0 for every c.
struct Manifold {
  static constexpr int kN = 16;
  Eigen::MatrixXd a, b, cm;
  explicit Manifold(uint64_t seed) {
    Random random(seed);
    a.resize(kN, 2);
    b.resize(kN, 2);
    cm.resize(kN, 2);
    for (int i = 0; i < kN; ++i) {
      for (int k = 0; k < 2; ++k) {
        a(i, k) = 0.1 * random.Normal();
        b(i, k) = 0.3 * random.Normal();
        cm(i, k) = 0.1 * random.Normal();
      }
    }
  }
  Eigen::VectorXd Eval(const Eigen::Vector2d& z, double c) const {
    const Eigen::VectorXd bz = b * z;
    return a * z + 0.5 * bz.cwiseProduct(bz) + 0.3 * c * (cm * z);
  }
  // Distance from γ to the manifold at condition c, by a dense grid search in z.
  double Distance(const Eigen::VectorXd& gamma, double c) const {
    double best = std::numeric_limits<double>::infinity();
    const int steps = 120;
    for (int i = 0; i <= steps; ++i) {
      for (int j = 0; j <= steps; ++j) {
        const Eigen::Vector2d z(-1.2 + 2.4 * i / steps, -1.2 + 2.4 * j / steps);
        best = std::min(best, (Eval(z, c) - gamma).squaredNorm());
      }
    }
    return std::sqrt(best);
  }
  void Sample(int count, uint64_t seed, Eigen::MatrixXd* gammas, Eigen::MatrixXd* conds) const {
    Random random(seed);
    gammas->resize(count, kN);
    conds->resize(count, 1);
    for (int s = 0; s < count; ++s) {
      const Eigen::Vector2d z(random.Uniform(-1, 1), random.Uniform(-1, 1));
      const double c = random.Uniform(0, 1);
      gammas->row(s) = Eval(z, c).transpose();
      (*conds)(s, 0) = c;
    }
  }
};

const Manifold& TestManifold() {
  static const Manifold m(17);
  return m;
}

// Trained once, shared.
const StrainAutoencoder& TrainedNetwork(AutoencoderTrainSummary* summary_out = nullptr) {
  static AutoencoderTrainSummary summary;
  static const StrainAutoencoder ae = [] {
    Eigen::MatrixXd g, c, vg, vc;
    TestManifold().Sample(2000, 1, &g, &c);
    TestManifold().Sample(300, 2, &vg, &vc);
    AutoencoderTrainOptions options;
    options.epochs = 60;
    options.batch_size = 32;
    options.learning_rate = 2e-3;
    options.learning_rate_decay = 0.97;
    options.noise_std = 0.3;
    options.early_stopping_patience = 0;  // the test checks all 60 epochs ran
    StrainAutoencoder net;
    summary = net.Train(options, g, c, vg, vc);
    return net;
  }();
  if (summary_out) *summary_out = summary;
  return ae;
}

TEST(StrainAutoencoder, Nominal) {
  const StrainAutoencoder ae = RandomNetwork(10, 3, 1);
  EXPECT_EQ(ae.input_size(), 10);
  EXPECT_EQ(ae.conditioning_size(), 3);
  EXPECT_EQ(ae.latent_size(), 5);
  EXPECT_EQ(ae.LayerSizes(), (std::vector<int>{13, 10, 8, 5, 8, 10, 10}));
  Random random(2);
  const Eigen::VectorXd g = RandomVector(10, 0.1, &random), c = RandomVector(3, 1, &random);
  const Eigen::VectorXd p = ae.Project(g, c);
  EXPECT_EQ(p.size(), 10);
  EXPECT_TRUE(p.allFinite());
  // AE' = AE(γ) − AE(0).
  EXPECT_LT((p - (ae.Reconstruct(g, c) - ae.Reconstruct(Eigen::VectorXd::Zero(10), c))).norm(),
            1e-12);
}

TEST(StrainAutoencoder, NeutralIsExactForEveryCondition) {
  const StrainAutoencoder ae = RandomNetwork(12, 3, 3);
  Random random(4);
  Eigen::MatrixXd batch_g(40, 12), batch_c(40, 3);
  for (int t = 0; t < 200; ++t) {
    const Eigen::VectorXd c = RandomVector(3, 2.0, &random);
    ASSERT_NE(ae.Reconstruct(Eigen::VectorXd::Zero(12), c).norm(), 0.0);  // AE(0) itself is not 0
    EXPECT_EQ(ae.Project(Eigen::VectorXd::Zero(12), c).norm(), 0.0);
    if (t < 40) {
      const Eigen::VectorXd g =
          (t % 3 == 0) ? Eigen::VectorXd::Zero(12) : RandomVector(12, 0.1, &random);
      batch_g.row(t) = g.transpose();
      batch_c.row(t) = c.transpose();
    }
  }
  // Zero rows inside a batch are exactly zero too.
  const Eigen::MatrixXd out = ae.ProjectBatch(batch_g, batch_c);
  for (int t = 0; t < 40; t += 3) EXPECT_EQ(out.row(t).norm(), 0.0) << "row " << t;
  // And for the trained network.
  const StrainAutoencoder& trained = TrainedNetwork();
  for (int t = 0; t < 50; ++t) {
    Eigen::VectorXd c(1);
    c[0] = random.Uniform(-1, 2);
    EXPECT_EQ(trained.Project(Eigen::VectorXd::Zero(Manifold::kN), c).norm(), 0.0);
  }
}

TEST(StrainAutoencoder, BatchMatchesSingle) {
  const StrainAutoencoder ae = RandomNetwork(8, 2, 5);
  Random random(6);
  Eigen::MatrixXd g(5, 8), c(5, 2);
  for (int i = 0; i < 5; ++i) {
    g.row(i) = RandomVector(8, 0.1, &random).transpose();
    c.row(i) = RandomVector(2, 1, &random).transpose();
  }
  const Eigen::MatrixXd batch = ae.ProjectBatch(g, c);
  for (int i = 0; i < 5; ++i) {
    EXPECT_LT(
        (batch.row(i).transpose() - ae.Project(g.row(i).transpose(), c.row(i).transpose())).norm(),
        1e-13);
  }
}

TEST(StrainAutoencoder, JacobiansMatchFiniteDifferences) {
  const StrainAutoencoder ae = RandomNetwork(9, 3, 7);
  Random random(8);
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::VectorXd g = RandomVector(9, 0.1, &random), c = RandomVector(3, 1, &random);
    const Eigen::MatrixXd jg = ae.JacobianGamma(g, c);
    const Eigen::MatrixXd jc = ae.JacobianConditioning(g, c);
    ASSERT_EQ(jg.rows(), 9);
    ASSERT_EQ(jg.cols(), 9);
    ASSERT_EQ(jc.rows(), 9);
    ASSERT_EQ(jc.cols(), 3);
    const double h = 1e-6;
    for (int k = 0; k < 9; ++k) {
      Eigen::VectorXd gp = g, gm = g;
      gp[k] += h;
      gm[k] -= h;
      const Eigen::VectorXd fd = (ae.Project(gp, c) - ae.Project(gm, c)) / (2 * h);
      EXPECT_LT((fd - jg.col(k)).norm(), 1e-6 * (1.0 + fd.norm())) << "gamma " << k;
    }
    for (int k = 0; k < 3; ++k) {
      Eigen::VectorXd cp = c, cm = c;
      cp[k] += h;
      cm[k] -= h;
      const Eigen::VectorXd fd = (ae.Project(g, cp) - ae.Project(g, cm)) / (2 * h);
      EXPECT_LT((fd - jc.col(k)).norm(), 1e-6 * (1.0 + fd.norm())) << "cond " << k;
    }
  }
  // At γ = 0 the conditioning Jacobian vanishes (AE'(0, c) ≡ 0).
  EXPECT_EQ(ae.JacobianConditioning(Eigen::VectorXd::Zero(9), Eigen::VectorXd::Ones(3)).norm(),
            0.0);
}

TEST(StrainAutoencoder, VectorJacobianProductIsTheTransposedJacobian) {
  const StrainAutoencoder ae = RandomNetwork(9, 3, 7);
  Random random(21);
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::VectorXd g = RandomVector(9, 0.1, &random), c = RandomVector(3, 1, &random);
    const Eigen::VectorXd v = RandomVector(9, 1, &random);
    const Eigen::VectorXd expected = ae.JacobianGamma(g, c).transpose() * v;
    EXPECT_LT((ae.VectorJacobianGamma(g, c, v) - expected).norm(), 1e-12 * (1 + expected.norm()));
  }
}

TEST(StrainAutoencoder, JacobianFactorsMeetAtTheLatentLayer) {
  const StrainAutoencoder ae = RandomNetwork(9, 3, 7);
  Random random(22);
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::VectorXd g = RandomVector(9, 0.1, &random), c = RandomVector(3, 1, &random);
    Eigen::MatrixXf left, right;
    ae.JacobianGammaFactors(g, c, &left, &right);
    ASSERT_EQ(left.rows(), 9);
    ASSERT_EQ(left.cols(), ae.latent_size());
    ASSERT_EQ(right.rows(), ae.latent_size());
    ASSERT_EQ(right.cols(), 9);
    const Eigen::MatrixXd expected = ae.JacobianGamma(g, c);
    const Eigen::MatrixXd product = (left * right).cast<double>();
    EXPECT_LT((product - expected).norm(), 1e-5 * (1 + expected.norm()));
    EXPECT_GT((product - expected).norm(), 0.0);  // float, not a copy of the double Jacobian
  }
}

TEST(StrainAutoencoder, TrainingLossGradientMatchesFiniteDifferences) {
  AutoencoderLayout layout;
  layout.encoder_hidden = {5, 4};
  layout.latent_size = 2;
  layout.decoder_hidden = {4, 5};
  StrainAutoencoder ae = StrainAutoencoder::Initialize(layout, 4, 2, 9);
  Random random(10);
  Eigen::VectorXd params = ae.GetParameters();
  for (int i = 0; i < params.size(); ++i) params[i] += 0.2 * random.Normal();  // non-zero biases
  ae.SetParameters(params);
  ae.SetNormalization(Eigen::Vector4d(0.1, 0.2, 0.05, 0.3), Eigen::Vector2d(0.5, -0.5),
                      Eigen::Vector2d(2.0, 0.5));
  Eigen::MatrixXd clean(7, 4), noisy(7, 4), conds(7, 2);
  for (int s = 0; s < 7; ++s) {
    clean.row(s) = RandomVector(4, 0.1, &random).transpose();
    noisy.row(s) = clean.row(s) + RandomVector(4, 0.02, &random).transpose();
    conds.row(s) = RandomVector(2, 1, &random).transpose();
  }
  Eigen::VectorXd grad;
  const double loss = ae.TrainingLoss(noisy, clean, conds, &grad);
  EXPECT_GT(loss, 0.0);
  ASSERT_EQ(grad.size(), ae.num_parameters());
  // Fourth-order central differences: truncation O(h⁴), so h can be large enough that rounding
  // in the loss (which depends on the compiler's FMA contraction) stays far below the bound.
  const double h = 1e-4;
  double max_err = 0.0;
  auto loss_at = [&](int i, double dx) {
    Eigen::VectorXd p = params;
    p[i] += dx;
    ae.SetParameters(p);
    return ae.TrainingLoss(noisy, clean, conds, nullptr);
  };
  for (int i = 0; i < params.size(); ++i) {
    const double fd = (-loss_at(i, 2 * h) + 8 * loss_at(i, h) - 8 * loss_at(i, -h) + loss_at(i, -2 * h)) / (12 * h);
    max_err = std::max(max_err, std::abs(fd - grad[i]) / (1e-6 + std::abs(fd) + std::abs(grad[i])));
    EXPECT_NEAR(fd, grad[i], 1e-6 * (1.0 + std::abs(fd))) << "parameter " << i;
  }
  EXPECT_LT(max_err, 1e-4);
}

TEST(StrainAutoencoder, ProjectsOntoTrainedManifold) {
  AutoencoderTrainSummary summary;
  const StrainAutoencoder& ae = TrainedNetwork(&summary);
  const Manifold& manifold = TestManifold();
  ASSERT_EQ(summary.train_rmse.size(), 60u);
  ASSERT_EQ(summary.validation_rmse.size(), 60u);
  EXPECT_LT(summary.validation_rmse.back(), 0.5 * summary.validation_rmse.front());
  EXPECT_NEAR(summary.final_validation_rmse, summary.validation_rmse[summary.best_epoch],
              1e-4 * summary.final_validation_rmse);

  Eigen::MatrixXd g, c;
  manifold.Sample(40, 3, &g, &c);  // held out
  Random random(11);
  double on_ratio = 0.0, off_ratio = 0.0;
  int moved_closer = 0;
  for (int s = 0; s < g.rows(); ++s) {
    const Eigen::VectorXd gamma = g.row(s).transpose(), cond = c.row(s).transpose();
    // On the manifold: comes back nearly unchanged.
    const Eigen::VectorXd p = ae.Project(gamma, cond);
    on_ratio += (p - gamma).norm() / gamma.norm();
    // Off the manifold: a random perturbation of 50% of its norm is pulled back towards it.
    Eigen::VectorXd noise = RandomVector(Manifold::kN, 1.0, &random);
    noise *= 0.5 * gamma.norm() / noise.norm();
    const Eigen::VectorXd off = gamma + noise;
    const double before = manifold.Distance(off, cond[0]);
    const double after = manifold.Distance(ae.Project(off, cond), cond[0]);
    off_ratio += after / before;
    if (after < before) ++moved_closer;
  }
  on_ratio /= g.rows();
  off_ratio /= g.rows();
  // Thresholds: on-manifold error under 12% of ‖γ‖ on average; off-manifold distance at least
  // halved on average and reduced for 90% of the samples.
  EXPECT_LT(on_ratio, 0.12);  // observed 0.08
  EXPECT_LT(off_ratio, 0.5);
  EXPECT_GE(moved_closer, 36);
}

// Strains of 8 mirrored muscle pairs (inputs 2k, 2k + 1) on a 3-D nonlinear manifold, moving with
// a scalar condition: both sides follow the same base curve up to a small asymmetry, as a face's
// left and right muscles do. γ(z = 0) = 0 for every c.
struct MirroredManifold {
  static constexpr int kPairs = 8, kN = 2 * kPairs, kDim = 3;
  Eigen::MatrixXd a, b, d, cm;
  explicit MirroredManifold(uint64_t seed) {
    Random random(seed);
    a.resize(kPairs, kDim);
    b.resize(kPairs, kDim);
    d.resize(kPairs, kDim);
    cm.resize(kPairs, kDim);
    for (int i = 0; i < kPairs; ++i) {
      for (int k = 0; k < kDim; ++k) {
        a(i, k) = 0.1 * random.Normal();
        b(i, k) = 0.2 * random.Normal();
        d(i, k) = 0.02 * random.Normal();
        cm(i, k) = 0.05 * random.Normal();
      }
    }
  }
  void Sample(int count, uint64_t seed, Eigen::MatrixXd* gammas, Eigen::MatrixXd* conds) const {
    Random random(seed);
    gammas->resize(count, kN);
    conds->resize(count, 1);
    for (int s = 0; s < count; ++s) {
      Eigen::VectorXd z(kDim);
      for (int k = 0; k < kDim; ++k) z[k] = random.Uniform(-1, 1);
      const double c = random.Uniform(0, 1);
      const Eigen::VectorXd bz = b * z;
      const Eigen::VectorXd base = a * z + 0.5 * bz.cwiseProduct(bz) + c * (cm * z);
      const Eigen::VectorXd asym = d * z;
      for (int i = 0; i < kPairs; ++i) {
        (*gammas)(s, 2 * i) = base[i] + asym[i];
        (*gammas)(s, 2 * i + 1) = base[i] - asym[i];
      }
      (*conds)(s, 0) = c;
    }
  }
};

// §5.4 plausibility at a realistic data size: held-out plausible vectors come back nearly
// unchanged, noisy vectors and vectors with one muscle of a mirrored pair missing move towards
// the manifold (represented by a dense sample of it), with the training defaults plus the pairs.
TEST(StrainAutoencoder, PlausibilityOnMirroredManifold) {
  const MirroredManifold m(23);
  Eigen::MatrixXd g, c, vg, vc, ref, rc;
  m.Sample(2400, 1, &g, &c);
  m.Sample(300, 2, &vg, &vc);
  m.Sample(20000, 3, &ref, &rc);  // the manifold, densely
  std::vector<std::pair<int, int>> pairs;
  for (int i = 0; i < MirroredManifold::kPairs; ++i) pairs.push_back({2 * i, 2 * i + 1});
  AutoencoderTrainOptions options;
  options.epochs = 80;
  options.mirror_pairs = pairs;
  StrainAutoencoder ae;
  const AutoencoderTrainSummary summary = ae.Train(options, g, c, vg, vc);
  const AutoencoderPlausibility pl =
      EvaluatePlausibility(ae, vg, vc, ref, pairs, PlausibilityOptions());
  std::printf("plausibility: train %.4f val %.4f (rms %.4f), best epoch %d of %zu; plausible %.3f; "
              "noise source %.3f manifold %.3f closer %.2f; pair (%d) source %.3f manifold %.3f "
              "closer %.2f\n",
              summary.final_train_rmse, summary.final_validation_rmse, pl.strain_rms,
              summary.best_epoch, summary.train_rmse.size(), pl.plausible.mean_relative_change,
              pl.noise.mean_source_distance_ratio, pl.noise.mean_manifold_distance_ratio,
              pl.noise.fraction_moved_closer, pl.one_of_pair.samples,
              pl.one_of_pair.mean_source_distance_ratio,
              pl.one_of_pair.mean_manifold_distance_ratio,
              pl.one_of_pair.fraction_moved_closer);
  EXPECT_GT(pl.plausible.samples, 250);
  EXPECT_GT(pl.one_of_pair.samples, 200);
  // Thresholds: held-out vectors change by under 12 % on average; noisy vectors end at most half
  // as far from the manifold, 95 % of them closer; one-of-a-pair vectors move closer to the
  // manifold (90 %) and back towards their source (distance ratio < 0.7). Observed: 0.082; noise
  // manifold ratio 0.17, all closer; pair source ratio 0.43, manifold ratio 0.23, all closer
  // (without the pair augmentation: 0.056; 0.27; 0.58, 0.35).
  EXPECT_LT(pl.plausible.mean_relative_change, 0.12);
  EXPECT_LT(pl.noise.mean_manifold_distance_ratio, 0.5);
  EXPECT_GE(pl.noise.fraction_moved_closer, 0.95);
  EXPECT_LT(pl.one_of_pair.mean_source_distance_ratio, 0.7);
  EXPECT_GE(pl.one_of_pair.fraction_moved_closer, 0.9);
}

TEST(StrainAutoencoder, TrainIsDeterministic) {
  Eigen::MatrixXd g, c;
  TestManifold().Sample(100, 5, &g, &c);
  AutoencoderTrainOptions options;
  options.epochs = 3;
  options.mask_fraction = 0.1;
  options.weight_decay = 1e-4;
  StrainAutoencoder a, b;
  const AutoencoderTrainSummary sa =
      a.Train(options, g, c, Eigen::MatrixXd(0, 16), Eigen::MatrixXd(0, 1));
  const AutoencoderTrainSummary sb =
      b.Train(options, g, c, Eigen::MatrixXd(0, 16), Eigen::MatrixXd(0, 1));
  EXPECT_EQ(a.GetParameters(), b.GetParameters());
  EXPECT_EQ(sa.train_rmse, sb.train_rmse);
  EXPECT_TRUE(sa.validation_rmse.empty());
}

TEST(StrainAutoencoder, Float32TrainingMatchesDouble) {
  Eigen::MatrixXd g, c;
  TestManifold().Sample(300, 5, &g, &c);
  AutoencoderTrainOptions options;
  options.epochs = 10;
  StrainAutoencoder a, b;
  a.Train(options, g, c, g, c);
  options.float32_training = false;
  b.Train(options, g, c, g, c);
  const Eigen::MatrixXd pa = a.ProjectBatch(g, c), pb = b.ProjectBatch(g, c);
  EXPECT_LT((pa - pb).norm(), 1e-4 * pb.norm());
}

TEST(StrainAutoencoder, SaveLoadRoundTripIsBitExact) {
  const StrainAutoencoder& ae = TrainedNetwork();
  testing::TempDir dir;
  ae.Save(dir.path(), "ae_lower");
  const StrainAutoencoder loaded = StrainAutoencoder::Load(dir.path(), "ae_lower");
  EXPECT_EQ(loaded.GetParameters(), ae.GetParameters());
  EXPECT_EQ(loaded.gamma_scale(), ae.gamma_scale());
  EXPECT_EQ(loaded.cond_offset(), ae.cond_offset());
  EXPECT_EQ(loaded.cond_scale(), ae.cond_scale());
  EXPECT_EQ(loaded.LayerSizes(), ae.LayerSizes());
  Eigen::MatrixXd g, c;
  TestManifold().Sample(10, 6, &g, &c);
  EXPECT_EQ(loaded.ProjectBatch(g, c), ae.ProjectBatch(g, c));
}

TEST(StrainAutoencoder, BadInputsThrow) {
  const StrainAutoencoder ae = RandomNetwork(6, 2, 12);
  EXPECT_THROW(ae.Project(Eigen::VectorXd::Zero(5), Eigen::VectorXd::Zero(2)), InputError);
  EXPECT_THROW(ae.Project(Eigen::VectorXd::Zero(6), Eigen::VectorXd::Zero(3)), InputError);
  EXPECT_THROW(ae.ProjectBatch(Eigen::MatrixXd::Zero(3, 6), Eigen::MatrixXd::Zero(2, 2)),
               InputError);

  Eigen::MatrixXd g, c;
  TestManifold().Sample(20, 7, &g, &c);
  AutoencoderTrainOptions options;
  options.epochs = 1;
  StrainAutoencoder net;
  const Eigen::MatrixXd none_g(0, 16), none_c(0, 1);
  EXPECT_THROW(net.Train(options, g, c.topRows(10), none_g, none_c), InputError);
  EXPECT_THROW(net.Train(options, g, c, g.leftCols(3), c), InputError);
  EXPECT_THROW(net.Train(options, Eigen::MatrixXd(0, 16), none_c, none_g, none_c), InputError);
  Eigen::MatrixXd bad = g;
  bad(2, 3) = std::nan("");
  EXPECT_THROW(net.Train(options, bad, c, none_g, none_c), InputError);
  options.batch_size = 0;
  EXPECT_THROW(options.Check(), InputError);
  options = AutoencoderTrainOptions();
  options.layout.encoder_hidden = {4};
  EXPECT_THROW(options.Check(), InputError);

  testing::TempDir dir;
  EXPECT_THROW(StrainAutoencoder::Load(dir.path(), "missing"), InputError);
  ae.Save(dir.path(), "ae");
  WriteNpy(dir.File("ae_w3.npy"), MatrixToNpy(Eigen::MatrixXd::Zero(2, 2), NpyDtype::kFloat64));
  EXPECT_THROW(StrainAutoencoder::Load(dir.path(), "ae"), InputError);
}

}  // namespace
}  // namespace sinew
