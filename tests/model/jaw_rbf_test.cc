#include "model/jaw_rbf.h"

#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <memory>

#include "core/error.h"
#include "core/npy.h"
#include "core/random.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

// A smooth nonlinear jaw rig: hinge rotation about X with the condyle sliding forward and down
// along the eminence after ~11° of opening (softplus onset), lateral yaw/shift, protrusion.
// controls: open ∈ [0, 1], lateral ∈ [−1, 1], protrusion ∈ [−0.5, 1].
Eigen::Matrix<double, 6, 1> TrueJaw(const Eigen::Vector3d& c) {
  const double angle = 0.5236 * c[0];  // up to 30°
  const double onset = 11.0 * M_PI / 180.0, soft = 0.05;
  const double slide_mm = 12.0 * soft * std::log1p(std::exp((angle - onset) / soft));
  Eigen::Matrix<double, 6, 1> out;
  out << -angle, 0.08 * c[1], 0.02 * c[1] * c[0],                              // axis-angle
      3.0 * c[1] + 0.5 * c[1] * c[2], -0.5 * slide_mm, slide_mm + 4.0 * c[2];  // mm
  return out;
}

Eigen::Vector3d SampleControls(Random* random) {
  return Eigen::Vector3d(random->Uniform(0.0, 1.0), random->Uniform(-1.0, 1.0),
                         random->Uniform(-0.5, 1.0));
}

void MakeSamples(int n, uint64_t seed, Eigen::MatrixX3d* controls, Eigen::MatrixXd* transforms) {
  Random random(seed);
  controls->resize(n, 3);
  transforms->resize(n, 6);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d c = SampleControls(&random);
    controls->row(i) = c.transpose();
    transforms->row(i) = TrueJaw(c).transpose();
  }
}

// One fitted proxy shared by the tests (fitting takes a moment).
const JawRbf& FittedRbf(JawRbfFitSummary* summary_out = nullptr) {
  static JawRbfFitSummary summary;
  static const JawRbf rbf = [] {
    Eigen::MatrixX3d controls;
    Eigen::MatrixXd transforms;
    MakeSamples(300, 7, &controls, &transforms);
    JawRbf r;
    JawRbfOptions options;
    options.max_refine_iterations = 25;
    summary = r.Fit(options, controls, transforms);
    return r;
  }();
  if (summary_out) *summary_out = summary;
  return rbf;
}

TEST(JawRbf, Nominal) {
  JawRbfFitSummary summary;
  const JawRbf& rbf = FittedRbf(&summary);
  EXPECT_EQ(rbf.num_neurons(), 50);
  EXPECT_EQ(summary.num_samples, 300);
  // Through its training data.
  EXPECT_LT(summary.final_translation_rms_mm, 0.03);
  EXPECT_LT(summary.final_rotation_rms_rad, 2e-4);
  EXPECT_LE(summary.final_translation_rms_mm, summary.initial_translation_rms_mm);
  // Held out.
  Eigen::MatrixX3d controls;
  Eigen::MatrixXd transforms;
  MakeSamples(200, 99, &controls, &transforms);
  double rot2 = 0.0, trans2 = 0.0;
  for (int i = 0; i < controls.rows(); ++i) {
    Eigen::Matrix<double, 6, 1> out;
    const Eigen::Vector3d c = controls.row(i).transpose();
    rbf.Evaluate(c.data(), out.data());
    const Eigen::Matrix<double, 6, 1> e = out - transforms.row(i).transpose();
    rot2 += e.head<3>().squaredNorm();
    trans2 += e.tail<3>().squaredNorm();
  }
  EXPECT_LT(std::sqrt(trans2 / controls.rows()), 0.05);
  EXPECT_LT(std::sqrt(rot2 / controls.rows()), 5e-4);
}

TEST(JawRbf, JacobianMatchesFiniteDifferences) {
  const JawRbf& rbf = FittedRbf();
  Random random(3);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::Vector3d c = SampleControls(&random);
    const Eigen::Matrix<double, 6, 3> jac = rbf.Jacobian(c.data());
    for (int k = 0; k < 3; ++k) {
      const double h = 1e-6;
      Eigen::Vector3d cp = c, cm = c;
      cp[k] += h;
      cm[k] -= h;
      Eigen::Matrix<double, 6, 1> op, om;
      rbf.Evaluate(cp.data(), op.data());
      rbf.Evaluate(cm.data(), om.data());
      const Eigen::Matrix<double, 6, 1> fd = (op - om) / (2 * h);
      EXPECT_LT((fd - jac.col(k)).norm(), 1e-5 * (1.0 + fd.norm())) << "control " << k;
    }
  }
}

TEST(JawRbf, JetEvaluationEqualsDouble) {
  using Jet = ceres::Jet<double, 3>;
  const JawRbf& rbf = FittedRbf();
  Random random(4);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::Vector3d c = SampleControls(&random);
    Jet cj[3];
    for (int k = 0; k < 3; ++k) cj[k] = Jet(c[k], k);
    Jet out_jet[6];
    double out[6];
    rbf.Evaluate(cj, out_jet);
    rbf.Evaluate(c.data(), out);
    const Eigen::Matrix<double, 6, 3> jac = rbf.Jacobian(c.data());
    for (int i = 0; i < 6; ++i) {
      EXPECT_NEAR(out_jet[i].a, out[i], 1e-12 * (1.0 + std::abs(out[i])));
      for (int k = 0; k < 3; ++k)
        EXPECT_NEAR(out_jet[i].v[k], jac(i, k), 1e-9 * (1 + std::abs(jac(i, k))));
    }
  }
}

TEST(JawRbf, AnalyticCostMatchesAutodiff) {
  const int m = 6;
  Random random(5);
  std::vector<double> mu(3 * m), sigma(m), psi(6 * m);
  for (double& v : mu) v = random.Uniform(-1, 1);
  for (double& v : sigma) v = random.Uniform(0.5, 2.0);
  for (double& v : psi) v = random.Uniform(-5, 5);
  const Eigen::Vector3d scale(1.0, 2.0, 1.5);
  const Eigen::Vector3d c(0.3, -0.4, 0.2);
  Eigen::Matrix<double, 6, 1> target;
  target << 0.1, 0.2, -0.1, 1.0, 2.0, 3.0;
  std::unique_ptr<ceres::CostFunction> analytic(
      internal::CreateJawRbfSampleCost(true, m, scale, c, target, 100.0));
  std::unique_ptr<ceres::CostFunction> autodiff(
      internal::CreateJawRbfSampleCost(false, m, scale, c, target, 100.0));
  const double* params[3] = {mu.data(), sigma.data(), psi.data()};
  const int sizes[3] = {3 * m, m, 6 * m};
  std::vector<double> ja[3], jd[3];
  double* jac_a[3];
  double* jac_d[3];
  for (int b = 0; b < 3; ++b) {
    ja[b].resize(6 * sizes[b]);
    jd[b].resize(6 * sizes[b]);
    jac_a[b] = ja[b].data();
    jac_d[b] = jd[b].data();
  }
  double ra[6], rd[6];
  ASSERT_TRUE(analytic->Evaluate(params, ra, jac_a));
  ASSERT_TRUE(autodiff->Evaluate(params, rd, jac_d));
  for (int k = 0; k < 6; ++k) EXPECT_NEAR(ra[k], rd[k], 1e-10);
  for (int b = 0; b < 3; ++b) {
    for (size_t i = 0; i < ja[b].size(); ++i) {
      EXPECT_NEAR(ja[b][i], jd[b][i], 1e-8 * (1.0 + std::abs(jd[b][i]))) << "block " << b;
    }
  }
  // And against numeric differentiation.
  ceres::NumericDiffOptions numeric_options;
  const std::vector<const ceres::Manifold*>* no_manifolds = nullptr;
  ceres::GradientChecker checker(analytic.get(), no_manifolds, numeric_options);
  ceres::GradientChecker::ProbeResults results;
  EXPECT_TRUE(checker.Probe(params, 1e-6, &results)) << results.error_log;
}

TEST(JawRbf, FitIsDeterministic) {
  Eigen::MatrixX3d controls;
  Eigen::MatrixXd transforms;
  MakeSamples(60, 11, &controls, &transforms);
  JawRbfOptions options;
  options.num_neurons = 12;
  options.max_refine_iterations = 5;
  JawRbf a, b;
  a.Fit(options, controls, transforms);
  b.Fit(options, controls, transforms);
  EXPECT_EQ(a.centres(), b.centres());
  EXPECT_EQ(a.sigmas(), b.sigmas());
  EXPECT_EQ(a.weights(), b.weights());
}

TEST(JawRbf, FarFromCentresStaysFinite) {
  const JawRbf& rbf = FittedRbf();
  const double far[3] = {1e3, -1e3, 1e3};
  double out[6];
  rbf.Evaluate(far, out);
  for (double v : out) EXPECT_TRUE(std::isfinite(v));
  EXPECT_TRUE(rbf.Jacobian(far).allFinite());
}

TEST(JawRbf, SaveLoadRoundTrip) {
  const JawRbf& rbf = FittedRbf();
  testing::TempDir dir;
  rbf.Save(dir.path(), "jaw_rbf");
  const JawRbf loaded = JawRbf::Load(dir.path(), "jaw_rbf");
  EXPECT_EQ(loaded.centres(), rbf.centres());
  EXPECT_EQ(loaded.sigmas(), rbf.sigmas());
  EXPECT_EQ(loaded.weights(), rbf.weights());
  EXPECT_EQ(loaded.input_scale(), rbf.input_scale());
  const double c[3] = {0.4, 0.1, 0.2};
  double a[6], b[6];
  rbf.Evaluate(c, a);
  loaded.Evaluate(c, b);
  for (int k = 0; k < 6; ++k) EXPECT_EQ(a[k], b[k]);
}

TEST(JawRbf, LoadRejectsBadFiles) {
  const JawRbf& rbf = FittedRbf();
  testing::TempDir dir;
  EXPECT_THROW(JawRbf::Load(dir.path(), "missing"), InputError);
  rbf.Save(dir.path(), "jaw");
  // Wrong shape for the weights.
  WriteNpy(dir.File("jaw_weights.npy"),
           MatrixToNpy(Eigen::MatrixXd::Zero(rbf.num_neurons(), 5), NpyDtype::kFloat64));
  EXPECT_THROW(JawRbf::Load(dir.path(), "jaw"), InputError);
}

TEST(JawRbf, BadInputsThrow) {
  Eigen::MatrixX3d controls;
  Eigen::MatrixXd transforms;
  MakeSamples(40, 12, &controls, &transforms);
  JawRbfOptions options;  // 50 neurons > 40 samples
  JawRbf rbf;
  EXPECT_THROW(rbf.Fit(options, controls, transforms), InputError);
  options.num_neurons = 10;
  Eigen::MatrixX3d nan_controls = controls;
  nan_controls(3, 1) = std::nan("");
  EXPECT_THROW(rbf.Fit(options, nan_controls, transforms), InputError);
  Eigen::MatrixXd nan_transforms = transforms;
  nan_transforms(5, 4) = std::nan("");
  EXPECT_THROW(rbf.Fit(options, controls, nan_transforms), InputError);
  EXPECT_THROW(rbf.Fit(options, controls, transforms.leftCols(5)), InputError);
  EXPECT_THROW(rbf.Fit(options, controls, transforms.topRows(30)), InputError);
  // 40 samples but only 3 distinct controls.
  Eigen::MatrixX3d repeated = controls;
  for (int i = 0; i < repeated.rows(); ++i) repeated.row(i) = controls.row(i % 3);
  EXPECT_THROW(rbf.Fit(options, repeated, transforms), InputError);
  options.width_factor = -1.0;
  EXPECT_THROW(options.Check(), InputError);
  EXPECT_THROW(JawRbf(Eigen::MatrixX3d::Zero(2, 3), Eigen::VectorXd::Ones(3),
                      Eigen::MatrixXd::Zero(2, 6), Eigen::Vector3d::Ones()),
               InputError);
}

}  // namespace
}  // namespace sinew
