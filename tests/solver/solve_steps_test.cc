#include "solver/pose_step.h"
#include "solver/strain_step.h"
#include "solver/solve.h"

#include <gtest/gtest.h>

#include <fstream>

#include "core/error.h"
#include "core/file.h"
#include "core/random.h"
#include "tests/testing/test_puppet.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

using testing::MakeTestPuppet;
using testing::RandomGamma;
using testing::RandomTheta;

// Central differences of a Ceres cost with one θ block against its analytic Jacobian.
void CheckCostJacobian(ceres::CostFunction* cost, PoseParameters theta) {
  const int R = cost->num_residuals();
  Eigen::VectorXd r(R);
  Eigen::Matrix<double, Eigen::Dynamic, kNumPoseParameters, Eigen::RowMajor> J(R, kNumPoseParameters);
  const double* params[1] = {theta.data()};
  double* jacs[1] = {J.data()};
  ASSERT_TRUE(cost->Evaluate(params, r.data(), jacs));
  const double h = 1e-6;
  for (int q = 0; q < kNumPoseParameters; ++q) {
    PoseParameters tp = theta, tm = theta;
    tp[q] += h;
    tm[q] -= h;
    Eigen::VectorXd rp(R), rm(R);
    const double* pp[1] = {tp.data()};
    const double* pm[1] = {tm.data()};
    ASSERT_TRUE(cost->Evaluate(pp, rp.data(), nullptr));
    ASSERT_TRUE(cost->Evaluate(pm, rm.data(), nullptr));
    const Eigen::VectorXd fd = (rp - rm) / (2 * h);
    EXPECT_LT((fd - J.col(q)).norm(), 1e-5 * (1.0 + fd.norm())) << "column " << q;
  }
}

TEST(PoseStep, CostJacobiansMatchFiniteDifferences) {
  const Puppet p = MakeTestPuppet();
  Random rng(11);
  std::vector<int> solve_ids;
  for (int v = 0; v < p.num_vertices(); v += 2) solve_ids.push_back(v);
  std::vector<MarkerEmbedding> markers(3);
  for (int k = 0; k < 3; ++k) {
    markers[k].vertices = p.faces.row(3 * k + 1).transpose();
    markers[k].weights = Eigen::Vector3d(0.2, 0.5, 0.3);
    markers[k].offset_mm = Eigen::Vector3d(0.1 * k, -0.2, 0.3);
  }
  const PoseStepModel model = MakePoseStepModel(p, solve_ids, markers, 0.05);
  ASSERT_GT(model.target_rows.size(), 0u);
  PoseFrameEvaluator evaluator(&model);
  const PoseParameters theta = RandomTheta(&rng);
  std::unique_ptr<ceres::CostFunction> target(
      MakePoseTargetCost(&evaluator, &model, Eigen::VectorXd::Random(3 * model.target_rows.size()), 0.7));
  CheckCostJacobian(target.get(), theta);
  for (int k = 0; k < 3; ++k) {
    std::unique_ptr<ceres::CostFunction> marker(
        MakePoseMarkerCost(&evaluator, &model, k, Eigen::Vector3d(1, 2, 3), 1.3));
    CheckCostJacobian(marker.get(), theta);
  }
  // The marker residual is the embedding evaluated on the posed mesh.
  const Eigen::MatrixX3d V = p.EvaluateMesh(theta, Eigen::VectorXd::Zero(p.num_strains()));
  std::unique_ptr<ceres::CostFunction> marker(MakePoseMarkerCost(&evaluator, &model, 1, Eigen::Vector3d::Zero(), 1.0));
  Eigen::Vector3d r;
  const double* params[1] = {theta.data()};
  ASSERT_TRUE(marker->Evaluate(params, r.data(), nullptr));
  Eigen::Vector3d expected = markers[1].offset_mm;
  for (int i = 0; i < 3; ++i) expected += markers[1].weights[i] * V.row(markers[1].vertices[i]).transpose();
  EXPECT_LT((r - expected).norm(), 1e-9 * (1 + expected.norm()));
}

TEST(PoseStep, AccelerationCostIsLinear) {
  PoseParameters w = PoseParameters::Constant(2.0);
  std::unique_ptr<ceres::CostFunction> cost(MakePoseAccelerationCost(w));
  PoseParameters a = PoseParameters::Random(), b = PoseParameters::Random(), c = PoseParameters::Random();
  PoseParameters r;
  Eigen::Matrix<double, 7, 7, Eigen::RowMajor> J0, J1, J2;
  const double* params[3] = {a.data(), b.data(), c.data()};
  double* jacs[3] = {J0.data(), J1.data(), J2.data()};
  ASSERT_TRUE(cost->Evaluate(params, r.data(), jacs));
  EXPECT_LT((r - 2.0 * (a - 2 * b + c)).norm(), 1e-12);
  EXPECT_LT((J1 + 4.0 * Eigen::Matrix<double, 7, 7>::Identity()).norm(), 1e-12);
}

TEST(StrainStep, GradientMatchesFiniteDifferences) {
  const Puppet p = MakeTestPuppet();
  Random rng(5);
  const int S = p.num_strains();
  std::vector<int> ids;
  for (int v = 0; v < p.num_vertices(); ++v) ids.push_back(v);
  const PuppetRows rows = p.Rows(ids);
  const Eigen::MatrixXd G = StrainGram(rows);
  StrainFrameData frame;
  frame.theta = RandomTheta(&rng);
  const Eigen::VectorXd y = Eigen::VectorXd::Random(3 * rows.size()) * 3.0;
  frame.b = rows.strain_basis.transpose() * y;
  frame.yy = y.squaredNorm();
  StrainWeights w;
  w.data = 0.1;
  w.autoencoder = 2.0;
  w.ridge = 0.01;
  const Eigen::VectorXd gamma = RandomGamma(S, &rng);
  Eigen::VectorXd grad;
  Eigen::MatrixXd H;
  const double c = StrainFrameCost(p, G, frame, w, gamma, &grad, &H);
  // The reduced form equals the full residual form.
  const Eigen::VectorXd g = p.ProjectStrains(gamma, frame.theta);
  const double full = w.data * (rows.strain_basis * g - y).squaredNorm() + w.autoencoder * (g - gamma).squaredNorm() +
                      w.ridge * gamma.squaredNorm();
  EXPECT_NEAR(c, full, 1e-8 * (1 + full));
  const double h = 1e-6;
  for (int i = 0; i < S; ++i) {
    Eigen::VectorXd gp = gamma, gm = gamma;
    gp[i] += h;
    gm[i] -= h;
    const double fd = (StrainFrameCost(p, G, frame, w, gp) - StrainFrameCost(p, G, frame, w, gm)) / (2 * h);
    EXPECT_NEAR(fd, grad[i], 1e-5 * (1 + std::abs(fd))) << i;
  }
  EXPECT_EQ(H.rows(), S);
  EXPECT_LT((H - H.transpose()).norm(), 1e-9 * H.norm());
}

TEST(StrainStep, WindowRecoversStrainsOfTheLinearModel) {
  // Without autoencoders AE' is the identity: the window solve must recover γ used to build y.
  Puppet p = MakeTestPuppet();
  p.ae_lower = StrainAutoencoder();
  p.ae_upper = StrainAutoencoder();
  Random rng(8);
  const int S = p.num_strains();
  std::vector<int> ids;
  for (int v = 0; v < p.num_vertices(); ++v) ids.push_back(v);
  const PuppetRows rows = p.Rows(ids);
  const Eigen::MatrixXd G = StrainGram(rows);
  std::vector<StrainFrameData> frames(5);
  Eigen::MatrixXd truth(5, S);
  for (int t = 0; t < 5; ++t) {
    truth.row(t) = RandomGamma(S, &rng).cwiseMax(-0.29).cwiseMin(0.29).transpose();
    const Eigen::VectorXd y = rows.strain_basis * truth.row(t).transpose();
    frames[t].theta = RandomTheta(&rng);
    frames[t].b = rows.strain_basis.transpose() * y;
    frames[t].yy = y.squaredNorm();
  }
  StrainWeights w;
  w.data = 1.0;
  w.autoencoder = 0.0;
  StrainStepOptions o;
  o.max_iterations = 30;
  const StrainWindowResult r = SolveStrainWindow(p, G, frames, w, p.training_ranges.strain_min,
                                                 p.training_ranges.strain_max, o);
  EXPECT_LT((r.gamma - truth).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_LT(r.cost, 1e-6);
}

TEST(SolveOptions, CheckRejectsBadValues) {
  SolveOptions o;
  o.Check();
  o.pose.marker_loss_scale_mm = 0;
  EXPECT_INPUT_ERROR(o.Check(), "marker_loss_scale_mm");
  o = SolveOptions();
  o.strain.smoothness_weight = -1;
  EXPECT_INPUT_ERROR(o.Check(), "smoothness_weight");
  o = SolveOptions();
  o.window.overlap = 200;
  EXPECT_THROW(o.Check(), InputError);
}

}  // namespace
}  // namespace sinew
