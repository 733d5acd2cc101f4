#include "solver/pose_step.h"
#include "solver/strain_step.h"
#include "solver/solve.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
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

// The test puppet without autoencoders: AE' is the identity, the rig is linear in γ.
Puppet LinearTestPuppet() {
  Puppet p = MakeTestPuppet();
  p.ae_lower = StrainAutoencoder();
  p.ae_upper = StrainAutoencoder();
  return p;
}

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

// A marker whose vertices only the head moves is evaluated from its blended rows, the others from
// their vertices: both equal the embedding on the posed mesh, with and without the alternation's
// unposed offsets, and their Jacobians match central differences.
TEST(PoseStep, StillMarkersMatchTheirVertices) {
  Puppet p = MakeTestPuppet();
  // The first half of the vertices moved by the head alone.
  for (int v = 0; v < p.num_vertices() / 2; ++v) p.lbs_weights.row(v) << 1, 0, 0, 0;
  Random rng(17);
  std::vector<MarkerEmbedding> markers(p.faces.rows());
  for (int k = 0; k < int(markers.size()); ++k) {
    markers[k].vertices = p.faces.row(k).transpose();
    markers[k].weights = Eigen::Vector3d(0.2, 0.5, 0.3);
    markers[k].offset_mm = Eigen::Vector3d(0.1, -0.2, 0.03 * k);
  }
  const PoseStepModel model = MakePoseStepModel(p, {}, markers, 0.05);
  const int still = int(std::count(model.marker_still.begin(), model.marker_still.end(), 1));
  ASSERT_GT(still, 0);
  ASSERT_LT(still, int(markers.size()));
  EXPECT_LT(model.evaluated_rows.size(), model.rows.size());
  const PoseParameters theta = RandomTheta(&rng);
  const Eigen::VectorXd gamma = RandomGamma(p.num_strains(), &rng);
  const Eigen::VectorXd offsets = model.strain_basis * gamma;
  for (int with_offsets = 0; with_offsets < 2; ++with_offsets) {
    PoseFrameEvaluator evaluator(&model, with_offsets ? &offsets : nullptr);
    const Eigen::MatrixX3d V =
        p.EvaluateMesh(theta, with_offsets ? gamma : Eigen::VectorXd::Zero(p.num_strains()),
                       nullptr, StrainMapping::kLinear);
    const Eigen::VectorXd* value;
    const Eigen::MatrixXd* jacobian;
    evaluator.Evaluate(theta.data(), &value, &jacobian);
    for (int k = 0; k < int(markers.size()); ++k) {
      Eigen::Vector3d expected = markers[k].offset_mm;
      for (int i = 0; i < 3; ++i)
        expected += markers[k].weights[i] * V.row(markers[k].vertices[i]).transpose();
      Eigen::Vector3d x;
      Eigen::Matrix<double, 3, kNumPoseParameters> dx;
      evaluator.Marker(k, &x, &dx);
      EXPECT_LT((x - expected).norm(), 1e-9 * (1 + expected.norm())) << "marker " << k;
      const double h = 1e-6;
      for (int q = 0; q < kNumPoseParameters; ++q) {
        PoseParameters tp = theta, tm = theta;
        tp[q] += h;
        tm[q] -= h;
        PoseFrameEvaluator other(&model, with_offsets ? &offsets : nullptr);
        Eigen::Vector3d xp, xm;
        other.Evaluate(tp.data(), &value, nullptr);
        other.Marker(k, &xp, nullptr);
        other.Evaluate(tm.data(), &value, nullptr);
        other.Marker(k, &xm, nullptr);
        const Eigen::Vector3d fd = (xp - xm) / (2 * h);
        EXPECT_LT((fd - dx.col(q)).norm(), 1e-5 * (1 + fd.norm()))
            << "marker " << k << " column " << q;
      }
    }
  }
}

// Two pinhole cameras 250 mm in front of the test puppet's face, looking down −z of head space.
std::vector<Camera> TeethCameras() {
  std::vector<Camera> cams(2);
  for (int c = 0; c < 2; ++c) {
    Camera& cam = cams[c];
    cam.name = c == 0 ? "left" : "right";
    cam.model = CameraModel::kPinhole;
    cam.distortion.clear();
    cam.width = 720;
    cam.height = 1280;
    cam.fx = cam.fy = 1500;
    cam.cx = 360;
    cam.cy = 640;
    const Eigen::Matrix3d R = Eigen::Vector3d(1, -1, -1).asDiagonal();
    const Eigen::Vector3d centre(c == 0 ? 45 : -45, -60, 300);
    cam.cam_from_rig = Rigid3d(R, -R * centre);
  }
  return cams;
}

TEST(PoseStep, TeethCostMatchesFiniteDifferencesAndProjection) {
  const Puppet p = MakeTestPuppet();
  Random rng(17);
  const Eigen::Vector3d incisor(1.5, -45, 70);
  const Camera cam = TeethCameras()[0];
  const Rigid3d cam_from_head = cam.cam_from_rig;  // head_from_rig = identity
  for (int trial = 0; trial < 3; ++trial) {
    const PoseParameters theta = RandomTheta(&rng);
    std::unique_ptr<ceres::CostFunction> cost(
        MakeTeethCost(&p, cam, cam_from_head, incisor, Eigen::Vector2d(300, 700), 0.7));
    CheckCostJacobian(cost.get(), theta);
    // The residual is the jaw joint's transform of the incisor, projected.
    const PoseEvaluation pe = p.EvaluatePose(theta, false);
    const Rigid3d& jaw = pe.joint_from_rest[int(Joint::kJaw)];
    Eigen::Vector2d px;
    ASSERT_TRUE(cam.Project(jaw * incisor, &px));
    Eigen::Vector2d r;
    const double* params[1] = {theta.data()};
    ASSERT_TRUE(cost->Evaluate(params, r.data(), nullptr));
    EXPECT_LT((r - 0.7 * (px - Eigen::Vector2d(300, 700))).norm(), 1e-9);
  }
}

// With no markers and no targets, the lower incisor seen in two cameras sets the three jaw
// controls; without teeth terms the jaw stays at rest.
TEST(PoseStep, TeethLandmarksSetTheJaw) {
  Puppet p = MakeTestPuppet();
  p.incisor_mm[0] = Eigen::Vector3d(1.5, -38, 71);
  p.incisor_mm[1] = Eigen::Vector3d(1.5, -45, 70);
  const PoseStepModel model = MakePoseStepModel(p, {}, {}, 0.05);
  Random rng(19);
  const int n = 4;
  std::vector<PoseParameters> truth(n);
  LandmarkObservations lm;
  lm.cameras = TeethCameras();
  lm.head_from_rig.assign(n, Rigid3d());
  lm.head_valid.assign(n, true);
  for (size_t c = 0; c < lm.cameras.size(); ++c) {
    lm.pupils.push_back(Eigen::MatrixXd::Constant(n, 4, NAN));
    lm.teeth.push_back(Eigen::MatrixXd::Constant(n, 4, NAN));
  }
  for (int t = 0; t < n; ++t) {
    truth[t] = MakePoseParameters(
        Eigen::Vector3d(rng.Uniform(0.1, 0.6), rng.Uniform(-0.4, 0.4), rng.Uniform(-0.4, 0.4)),
        Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero());
    const Rigid3d jaw = p.EvaluatePose(truth[t], false).joint_from_rest[int(Joint::kJaw)];
    for (size_t c = 0; c < lm.cameras.size(); ++c) {
      Eigen::Vector2d px;
      ASSERT_TRUE(lm.cameras[c].Project(jaw * p.incisor_mm[1], &px));
      lm.teeth[c].row(t).segment<2>(2) = px.transpose();
      ASSERT_TRUE(lm.cameras[c].Project(p.incisor_mm[0], &px));
      lm.teeth[c].row(t).segment<2>(0) = px.transpose();  // the upper incisor: no pose information
    }
  }
  lm.Check(n);
  PoseStepOptions o;
  o.jaw_prior_weight = 0;
  o.jaw_acceleration_weight = o.jaw_protrusion_acceleration_weight = o.eye_acceleration_weight = 0;
  o.project_strains = false;
  const Eigen::MatrixXd targets(n, 0), markers(n, 0);
  const VisibilityMask visible(n, 0);
  const PoseWindowResult with =
      SolvePoseWindow(model, targets, markers, visible, 60, o, nullptr, nullptr, nullptr, &lm);
  double err_with = 0, err_without = 0;
  for (int t = 0; t < n; ++t)
    err_with = std::max(err_with,
                        (with.theta[t] - truth[t]).head<kNumJawControls>().cwiseAbs().maxCoeff());
  o.teeth_weight = 0;
  const PoseWindowResult without =
      SolvePoseWindow(model, targets, markers, visible, 60, o, nullptr, nullptr, nullptr, &lm);
  for (int t = 0; t < n; ++t)
    err_without = std::max(
        err_without, (without.theta[t] - truth[t]).head<kNumJawControls>().cwiseAbs().maxCoeff());
  EXPECT_LT(err_with, 1e-4);
  EXPECT_GT(err_without, 0.1);
  // A track file with fewer frames than the shot is an input error.
  lm.teeth[1].conservativeResize(n - 1, 4);
  EXPECT_THROW(lm.Check(n), InputError);
}

// One compressed block for a frame's markers under their Huber losses has the cost and the
// Gauss–Newton model Ceres forms from one block per marker with a HuberLoss each.
TEST(PoseStep, CompressedMarkerBlockMatchesOneBlockPerMarker) {
  const Puppet p = MakeTestPuppet();
  Random rng(13);
  const int M = 6;
  std::vector<MarkerEmbedding> markers(M);
  for (int k = 0; k < M; ++k) {
    markers[k].vertices = p.faces.row(2 * k + 1).transpose();
    markers[k].weights = Eigen::Vector3d(0.2, 0.5, 0.3);
    markers[k].offset_mm = Eigen::Vector3d(0.1 * k, -0.2, 0.3);
  }
  const PoseStepModel model = MakePoseStepModel(p, {}, markers, 0.05);
  PoseFrameEvaluator evaluator(&model);
  const PoseParameters theta = RandomTheta(&rng);
  const double w = 0.8, scale = 0.6;  // weighted residuals of 0.1-4 mm: both sides of the loss
  std::vector<int> ids;
  std::vector<Eigen::Vector3d> obs;
  const Eigen::MatrixX3d V = p.EvaluateMesh(theta, Eigen::VectorXd::Zero(p.num_strains()));
  for (int k = 0; k < M; ++k) {
    if (k == 2) continue;  // a missing marker
    Eigen::Vector3d x = markers[k].offset_mm;
    for (int i = 0; i < 3; ++i)
      x += markers[k].weights[i] * V.row(markers[k].vertices[i]).transpose();
    ids.push_back(k);
    obs.push_back(x + (0.1 + 0.8 * k) * Eigen::Vector3d(0.6, -0.48, 0.64));
  }
  double cost = 0;
  Eigen::Matrix<double, kNumPoseParameters, kNumPoseParameters> H =
      Eigen::Matrix<double, kNumPoseParameters, kNumPoseParameters>::Zero();
  Eigen::Matrix<double, kNumPoseParameters, 1> g =
      Eigen::Matrix<double, kNumPoseParameters, 1>::Zero();
  const ceres::HuberLoss loss(w * scale);
  const double* params[1] = {theta.data()};
  int outer = 0;
  for (size_t i = 0; i < ids.size(); ++i) {
    std::unique_ptr<ceres::CostFunction> one(
        MakePoseMarkerCost(&evaluator, &model, ids[i], obs[i], w));
    Eigen::Vector3d r;
    Eigen::Matrix<double, 3, kNumPoseParameters, Eigen::RowMajor> J;
    double* jacs[1] = {J.data()};
    ASSERT_TRUE(one->Evaluate(params, r.data(), jacs));
    double rho[3];
    loss.Evaluate(r.squaredNorm(), rho);
    outer += rho[1] < 1.0;
    cost += rho[0];
    // Ceres' corrector where ρ'' <= 0: √ρ' (r, J).
    H += rho[1] * J.transpose() * J;
    g += rho[1] * J.transpose() * r;
  }
  ASSERT_GT(outer, 0);
  ASSERT_LT(outer, int(ids.size()));
  std::unique_ptr<ceres::CostFunction> block(
      MakePoseMarkersCost(&evaluator, &model, ids, obs, w, w * scale));
  const int n = block->num_residuals();
  Eigen::VectorXd r(n), r_only(n);
  Eigen::Matrix<double, Eigen::Dynamic, kNumPoseParameters, Eigen::RowMajor> J(n,
                                                                               kNumPoseParameters);
  double* jacs[1] = {J.data()};
  ASSERT_TRUE(block->Evaluate(params, r.data(), jacs));
  ASSERT_TRUE(block->Evaluate(params, r_only.data(), nullptr));
  EXPECT_NEAR(r.squaredNorm(), cost, 1e-9 * (1 + cost));
  EXPECT_NEAR(r_only.squaredNorm(), cost, 1e-9 * (1 + cost));
  EXPECT_LT((J.transpose() * J - H).norm(), 1e-9 * (1 + H.norm()));
  EXPECT_LT((J.transpose() * r - g).norm(), 1e-9 * (1 + g.norm()));
}

// Markers at every vertex of the test puppet (weights (1, 0, 0), so a marker's blended row is its
// vertex's row exactly), with small head-space offsets.
std::vector<MarkerEmbedding> MarkersAtVertices(const Puppet& p) {
  std::vector<MarkerEmbedding> markers(p.num_vertices());
  for (int v = 0; v < p.num_vertices(); ++v) {
    const int f = std::min(v, int(p.faces.rows()) - 1);
    markers[v].vertices = Eigen::Vector3i(v, p.faces(f, 0) == v ? p.faces(f, 1) : p.faces(f, 0), p.faces(f, 2));
    markers[v].weights = Eigen::Vector3d(1, 0, 0);
    markers[v].offset_mm = Eigen::Vector3d(0.1, -0.2, 0.05 * (v % 3));
  }
  return markers;
}

// The markers' head-space positions (frames × 3M) on the puppet at each frame's θ and γ.
Eigen::MatrixXd MarkersOf(const Puppet& p, const std::vector<MarkerEmbedding>& markers,
                          const std::vector<PoseParameters>& theta, const std::vector<Eigen::VectorXd>& gamma) {
  const int M = int(markers.size());
  Eigen::MatrixXd observed(int(theta.size()), 3 * M);
  for (int t = 0; t < int(theta.size()); ++t) {
    const Eigen::MatrixX3d V = p.EvaluateMesh(theta[t], gamma[t]);
    for (int k = 0; k < M; ++k) observed.row(t).segment<3>(3 * k) = V.row(markers[k].vertices[0]) + markers[k].offset_mm.transpose();
  }
  return observed;
}

TEST(PoseStep, UnposedResidualIsTheStrainDisplacement) {
  // y(θ) of the posed linear model LBS(T + B_P(θ) + E γ, θ) is E γ on every row.
  const Puppet p = MakeTestPuppet();
  Random rng(21);
  std::vector<int> ids(p.num_vertices());
  for (int v = 0; v < p.num_vertices(); ++v) ids[v] = v;
  const PuppetRows rows = p.Rows(ids);
  const PoseParameters theta = RandomTheta(&rng);
  const Eigen::VectorXd gamma = RandomGamma(p.num_strains(), &rng);
  const Eigen::VectorXd posed = p.Evaluate(rows, theta, gamma, nullptr, StrainMapping::kLinear);
  Eigen::VectorXd y;
  UnposedPoseResidual(p, rows, theta, posed, &y, nullptr);
  const Eigen::VectorXd expected = rows.strain_basis * gamma;
  EXPECT_LT((y - expected).cwiseAbs().maxCoeff(), 1e-8 * (1 + expected.cwiseAbs().maxCoeff()));
}

TEST(PoseStep, ProjectedCostIsTheEliminatedLeastSquares) {
  Puppet p = MakeTestPuppet();
  // A third of the vertices moved by the head alone, so that both kinds of projection rows occur.
  for (int v = 0; v < p.num_vertices(); v += 3) p.lbs_weights.row(v) << 1, 0, 0, 0;
  Random rng(12);
  std::vector<int> solve_ids;
  for (int v = 0; v < p.num_vertices(); v += 2) solve_ids.push_back(v);
  const PoseStepModel model = MakePoseStepModel(p, solve_ids, MarkersAtVertices(p), 0.05);
  const int R = model.projection_rows.size(), S = p.num_strains();
  ASSERT_EQ(R, int(model.target_rows.size() + model.markers.size()));
  // Both kinds of rows: summed once per frame (head only) and evaluated per θ.
  EXPECT_GT(model.projection_still.size(), 0u);
  EXPECT_GT(model.projection_moving.size(), 0u);
  EXPECT_EQ(model.projection_still.size() + model.projection_moving.size(), size_t(R));
  const Eigen::VectorXd posed = Eigen::VectorXd::Random(3 * R) * 20.0 + model.projection_rows.neutral;
  Eigen::VectorXd w(R);
  for (int k = 0; k < R; ++k) w[k] = k % 4 == 0 ? 0.0 : 0.3 + 0.1 * (k % 3);  // some rows missing
  const double ridge = 0.02;
  const Eigen::MatrixXd& E = model.projection_rows.strain_basis;
  Eigen::VectorXd w3(3 * R);
  for (int k = 0; k < R; ++k) w3.segment<3>(3 * k).setConstant(w[k]);
  Eigen::MatrixXd K = E.transpose() * w3.cwiseAbs2().asDiagonal() * E;
  K.diagonal().array() += ridge;
  std::unique_ptr<ceres::CostFunction> cost(MakeProjectedPoseCost(&model, posed, w, K, ridge));
  const PoseParameters theta = RandomTheta(&rng);
  // The full residual r = [W(y − E g*); √ρ g*] and its exact Jacobian (E is constant), built
  // densely with a direct least-squares solve.
  Eigen::VectorXd y;
  Eigen::MatrixXd Jy;
  UnposedPoseResidual(p, model.projection_rows, theta, posed, &y, &Jy);
  Eigen::MatrixXd A(3 * R + S, S);
  A << w3.asDiagonal() * E, std::sqrt(ridge) * Eigen::MatrixXd::Identity(S, S);
  Eigen::VectorXd b(3 * R + S);
  b << w3.cwiseProduct(y), Eigen::VectorXd::Zero(S);
  const auto qr = A.colPivHouseholderQr();
  const Eigen::VectorXd g = qr.solve(b);
  const Eigen::VectorXd r_full = b - A * g;
  Eigen::MatrixXd db(3 * R + S, kNumPoseParameters);
  db << w3.asDiagonal() * Jy, Eigen::MatrixXd::Zero(S, kNumPoseParameters);
  const Eigen::MatrixXd J_full = db - A * qr.solve(db);
  // The block's compressed residual: the same cost, and the same Gauss–Newton model (JᵀJ, Jᵀr).
  const int n = cost->num_residuals();
  EXPECT_EQ(n, kNumPoseParameters + 1);
  Eigen::VectorXd r(n), r_only(n);
  Eigen::Matrix<double, Eigen::Dynamic, kNumPoseParameters, Eigen::RowMajor> J(n,
                                                                               kNumPoseParameters);
  const double* params[1] = {theta.data()};
  double* jacs[1] = {J.data()};
  ASSERT_TRUE(cost->Evaluate(params, r.data(), jacs));
  ASSERT_TRUE(cost->Evaluate(params, r_only.data(), nullptr));
  const double expected = r_full.squaredNorm();
  EXPECT_NEAR(r.squaredNorm(), expected, 1e-8 * (1 + expected));
  EXPECT_NEAR(r_only.squaredNorm(), expected, 1e-8 * (1 + expected));
  const Eigen::MatrixXd H_full = J_full.transpose() * J_full;
  const Eigen::VectorXd g_full = J_full.transpose() * r_full;
  EXPECT_LT((J.transpose() * J - H_full).norm(), 1e-8 * (1 + H_full.norm()));
  EXPECT_LT((J.transpose() * r - g_full).norm(), 1e-8 * (1 + g_full.norm()));
  // And Jᵀr is half the gradient of the cost (finite differences of ‖r‖²).
  const double h = 1e-6;
  for (int q = 0; q < kNumPoseParameters; ++q) {
    PoseParameters tp = theta, tm = theta;
    tp[q] += h;
    tm[q] -= h;
    Eigen::VectorXd rp(n), rm(n);
    const double* pp[1] = {tp.data()};
    const double* pm[1] = {tm.data()};
    ASSERT_TRUE(cost->Evaluate(pp, rp.data(), nullptr));
    ASSERT_TRUE(cost->Evaluate(pm, rm.data(), nullptr));
    const double fd = (rp.squaredNorm() - rm.squaredNorm()) / (4 * h);
    EXPECT_NEAR(fd, g_full[q], 1e-5 * (1 + std::abs(fd))) << "parameter " << q;
  }
}

TEST(PoseStep, ProjectedPoseIsNotBiasedByStrains) {
  // Markers of the linear model (AE' = identity) with strains active: the projected pose step
  // recovers θ; the pose step at γ = 0 reads the strains as pose.
  const Puppet p = LinearTestPuppet();
  Random rng(31);
  const std::vector<MarkerEmbedding> markers = MarkersAtVertices(p);
  const PoseStepModel model = MakePoseStepModel(p, {}, markers, 0.05);
  const int n = 4, M = int(markers.size());
  std::vector<PoseParameters> truth(n);
  std::vector<Eigen::VectorXd> gamma(n);
  for (int t = 0; t < n; ++t) {
    truth[t] = RandomTheta(&rng);
    truth[t][kThetaJaw] = std::clamp(truth[t][kThetaJaw], 0.1, 0.9);
    gamma[t] = RandomGamma(p.num_strains(), &rng);
  }
  const Eigen::MatrixXd observed = MarkersOf(p, markers, truth, gamma);
  const Eigen::MatrixXd no_targets(n, 0);
  const VisibilityMask visible = VisibilityMask::Constant(n, M, true);
  PoseStepOptions o;
  o.target_weight = 0.0;
  o.jaw_prior_weight = 0.0;
  o.jaw_acceleration_weight = o.jaw_protrusion_acceleration_weight = o.eye_acceleration_weight = 0.0;
  o.max_iterations = 100;
  o.projected_max_iterations =
      0;  // from the rest pose, run to convergence (not the production cap)
  double error[2] = {0, 0};
  for (int projected = 0; projected < 2; ++projected) {
    o.project_strains = projected == 1;
    const PoseWindowResult r = SolvePoseWindow(model, no_targets, observed, visible, 60.0, o);
    for (int t = 0; t < n; ++t) error[projected] = std::max(error[projected], (r.theta[t] - truth[t]).cwiseAbs().maxCoeff());
  }
  std::printf("max |θ error|: projected %.2e, at γ = 0 %.2e\n", error[1], error[0]);
  EXPECT_LT(error[1], 1e-4) << "projected";
  EXPECT_GT(error[0], 100 * error[1]) << "at γ = 0";
}

TEST(PoseStep, FastJawClosureIsNotRounded) {
  // Speech: the jaw opens and shuts in 14 frames and stops hard at closure (a V in the opening,
  // the condyles' slide a V in protrusion). Exact markers see every frame, so the default
  // acceleration weights must leave the V's alone; the earlier 50 per unit of every control
  // rounded them off (ICT world: closed frames solved 0.14 rad open, protrusion flattened).
  const Puppet p = LinearTestPuppet();
  const std::vector<MarkerEmbedding> markers = MarkersAtVertices(p);
  const PoseStepModel model = MakePoseStepModel(p, {}, markers, 0.05);
  const int n = 42, M = int(markers.size());
  std::vector<PoseParameters> truth(n, PoseParameters::Zero());
  for (int t = 0; t < n; ++t) {
    const double s = std::abs(std::sin(M_PI * t / 14.0));
    truth[t][kThetaJaw] = 0.5 * s;
    truth[t][kThetaJaw + 2] = -0.6 * s;
  }
  const Eigen::MatrixXd observed =
      MarkersOf(p, markers, truth, std::vector<Eigen::VectorXd>(n, Eigen::VectorXd::Zero(p.num_strains())));
  const Eigen::MatrixXd no_targets(n, 0);
  const VisibilityMask visible = VisibilityMask::Constant(n, M, true);
  auto worst = [&](const PoseStepOptions& o) {
    const PoseWindowResult r = SolvePoseWindow(model, no_targets, observed, visible, 60.0, o);
    double e = 0;
    for (int t = 0; t < n; ++t) e = std::max(e, (r.theta[t] - truth[t]).head<3>().cwiseAbs().maxCoeff());
    return e;
  };
  PoseStepOptions o;
  o.jaw_prior_weight = 0.0;  // the test puppet has no jaw coupling
  o.project_strains = false;
  o.max_iterations = 100;
  const double now = worst(o);
  o.jaw_acceleration_weight = o.jaw_protrusion_acceleration_weight = 50.0;
  const double before = worst(o);
  std::printf("max |jaw control error|: defaults %.4f, 50 on every control %.4f\n", now, before);
  // The test puppet's jaw moves its skin only a few mm per unit of control, so some rounding is
  // left at the defaults; a fifth of the amplitude is the bound, the old weights miss by 0.4.
  EXPECT_LT(now, 0.1);
  EXPECT_GT(before, 4 * now);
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

// Every vertex of the puppet as strain-step rows, and a frame whose unposed target is y.
PuppetRows AllRows(const Puppet& p) {
  std::vector<int> ids;
  for (int v = 0; v < p.num_vertices(); ++v) ids.push_back(v);
  return p.Rows(ids);
}

StrainFrameData FrameOf(const PuppetRows& rows, const Eigen::VectorXd& y, const PoseParameters& theta) {
  StrainFrameData frame;
  frame.theta = theta;
  frame.b = rows.strain_basis.transpose() * y;
  frame.yy = y.squaredNorm();
  return frame;
}

// Central differences of StrainFrameCost in every strain against `grad`.
void ExpectStrainGradientMatchesFiniteDifferences(const Puppet& p, const Eigen::MatrixXd& G,
                                                  const StrainFrameData& frame, const StrainWeights& w,
                                                  const Eigen::VectorXd& gamma, const Eigen::VectorXd& grad) {
  const double h = 1e-6;
  for (int i = 0; i < int(gamma.size()); ++i) {
    Eigen::VectorXd gp = gamma, gm = gamma;
    gp[i] += h;
    gm[i] -= h;
    const double fd = (StrainFrameCost(p, G, frame, w, gp) - StrainFrameCost(p, G, frame, w, gm)) / (2 * h);
    EXPECT_NEAR(fd, grad[i], 1e-5 * (1 + std::abs(fd))) << i;
  }
}

TEST(StrainStep, GradientMatchesFiniteDifferences) {
  const Puppet p = MakeTestPuppet();
  Random rng(5);
  const int S = p.num_strains();
  const PuppetRows rows = AllRows(p);
  const Eigen::MatrixXd G = StrainGram(rows);
  const Eigen::VectorXd y = Eigen::VectorXd::Random(3 * rows.size()) * 3.0;
  const StrainFrameData frame = FrameOf(rows, y, RandomTheta(&rng));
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
  ExpectStrainGradientMatchesFiniteDifferences(p, G, frame, w, gamma, grad);
  // Without the Hessian the gradient comes from one backward pass (no Jacobian): the same.
  Eigen::VectorXd grad_only, projected;
  EXPECT_NEAR(StrainFrameCost(p, G, frame, w, gamma, &grad_only, nullptr, &projected), c,
              1e-12 * (1 + c));
  EXPECT_LT((projected - g).norm(), 1e-12 * (1 + g.norm()));
  EXPECT_LT((grad_only - grad).norm(), 1e-10 * (1 + grad.norm()));
  EXPECT_LT((StrainFrameGradient(p, G, frame, w, gamma, g) - grad).norm(),
            1e-10 * (1 + grad.norm()));
  EXPECT_EQ(H.rows(), S);
  EXPECT_LT((H - H.transpose()).norm(), 1e-9 * H.norm());
  // The partition-block Hessian equals the dense Gauss–Newton Hessian (the test puppet's regions
  // are interleaved in muscle order).
  Eigen::MatrixXd A;
  p.ProjectStrains(gamma, frame.theta, &A);
  const Eigen::MatrixXd AmI = A - Eigen::MatrixXd::Identity(S, S);
  Eigen::MatrixXd dense = 2.0 * (w.data * (A.transpose() * G * A) + w.autoencoder * (AmI.transpose() * AmI));
  dense.diagonal().array() += 2.0 * w.ridge;
  EXPECT_LT((H - dense).norm(), 1e-10 * (1 + dense.norm()));
  // In single precision: the same matrix to float rounding, exactly symmetric.
  Eigen::MatrixXd Hs;
  StrainFrameCost(p, G, frame, w, gamma, nullptr, &Hs, nullptr, true);
  EXPECT_EQ((Hs - Hs.transpose()).norm(), 0.0);
  EXPECT_LT((Hs - dense).norm(), 1e-5 * dense.norm());
  EXPECT_GT((Hs - dense).norm(), 0.0);
  // Through the autoencoders' latent layers (both partitions have one), with the gradient from
  // the backward pass: the double gradient, exactly.
  Puppet::StrainJacobianFactors factors;
  ASSERT_TRUE(p.ProjectStrainsJacobianFactors(gamma, frame.theta, &factors));
  Eigen::VectorXd grad_s;
  StrainFrameCost(p, G, frame, w, gamma, &grad_s, &Hs, nullptr, true);
  EXPECT_EQ(grad_s, StrainFrameGradient(p, G, frame, w, gamma, g));
  // A puppet with one partition's autoencoder missing takes the partition-block products.
  Puppet half = p;
  half.ae_upper = StrainAutoencoder();
  EXPECT_FALSE(half.ProjectStrainsJacobianFactors(gamma, frame.theta, &factors));
}

// The strain prior's term in the cost, gradient and Gauss–Newton matrix.
TEST(StrainStep, StrainPriorMatchesFiniteDifferences) {
  Puppet p = MakeTestPuppet();
  const int S = p.num_strains();
  Random rng(6);
  p.strain_prior.mean = RandomGamma(S, &rng);
  const Eigen::MatrixXd L = Eigen::MatrixXd::Random(S, S);
  p.strain_prior.covariance = L * L.transpose() / S;
  const StrainPriorTerm term = MakeStrainPriorTerm(p.strain_prior, 0.5, 0.01);
  ASSERT_EQ(term.precision.rows(), S);
  Eigen::MatrixXd C = p.strain_prior.covariance;
  C.diagonal().array() += 0.01 * C.diagonal().mean();
  EXPECT_LT((term.precision * C - Eigen::MatrixXd::Identity(S, S)).norm(), 1e-8);
  const PuppetRows rows = AllRows(p);
  const Eigen::MatrixXd G = StrainGram(rows);
  const Eigen::VectorXd y = Eigen::VectorXd::Random(3 * rows.size());
  const StrainFrameData frame = FrameOf(rows, y, RandomTheta(&rng));
  StrainWeights w, w0;
  w.data = w0.data = 0.1;
  w.autoencoder = w0.autoencoder = 1.0;
  term.Apply(2.0, &w);
  EXPECT_EQ(w.prior, 1.0);
  const Eigen::VectorXd gamma = RandomGamma(S, &rng);
  Eigen::VectorXd grad, grad0;
  Eigen::MatrixXd H, H0;
  const double c = StrainFrameCost(p, G, frame, w, gamma, &grad, &H);
  const double c0 = StrainFrameCost(p, G, frame, w0, gamma, &grad0, &H0);
  const Eigen::VectorXd d = gamma - p.strain_prior.mean;
  EXPECT_NEAR(c - c0, d.dot(term.precision * d), 1e-9 * (1 + c));
  EXPECT_LT((H - H0 - 2.0 * term.precision).norm(), 1e-9 * (1 + H.norm()));
  ExpectStrainGradientMatchesFiniteDifferences(p, G, frame, w, gamma, grad);
  EXPECT_LT((StrainFrameGradient(p, G, frame, w, gamma, p.ProjectStrains(gamma, frame.theta)) - grad).norm(),
            1e-10 * (1 + grad.norm()));
  // No prior without a puppet prior or without weight.
  EXPECT_EQ(MakeStrainPriorTerm(MakeTestPuppet().strain_prior, 0.5, 0.01).weight, 0.0);
  EXPECT_EQ(MakeStrainPriorTerm(p.strain_prior, 0.0, 0.01).weight, 0.0);
}

// The window's strain prior (FitWindowStrainPrior): frames whose strains are drawn from a
// narrow Gaussian of their own, seen through a noisy linear map, give back that Gaussian from a
// broad start, and the MAP strains under it are nearer the truth than under the start.
TEST(StrainStep, WindowPriorIsTheWindowsOwnGaussian) {
  const int S = 12, R = 30, n = 400, rank = 3;
  const double noise = 0.1;
  Random rng(21);
  Eigen::MatrixXd A(R, S), L(S, rank);
  for (int i = 0; i < R; ++i)
    for (int j = 0; j < S; ++j) A(i, j) = rng.Normal();
  for (int i = 0; i < S; ++i)
    for (int j = 0; j < rank; ++j) L(i, j) = 0.3 * rng.Normal();
  Eigen::VectorXd mu(S);
  for (int i = 0; i < S; ++i) mu[i] = 0.2 * rng.Normal();
  const Eigen::MatrixXd truth_cov = L * L.transpose();
  Eigen::MatrixXd gamma(n, S), b(n, S);
  for (int t = 0; t < n; ++t) {
    Eigen::VectorXd z(rank), e(R);
    for (int j = 0; j < rank; ++j) z[j] = rng.Normal();
    for (int i = 0; i < R; ++i) e[i] = noise * rng.Normal();
    gamma.row(t) = (mu + L * z).transpose();
    b.row(t) = (A.transpose() * (A * gamma.row(t).transpose() + e)).transpose();
  }
  const Eigen::MatrixXd gram = A.transpose() * A;
  StrainPrior start{Eigen::VectorXd::Zero(S), Eigen::MatrixXd::Identity(S, S)};
  const StrainPrior fitted = FitWindowStrainPrior(b, gram, {}, noise, start, 1e-6, 30);
  EXPECT_LT((fitted.mean - mu).norm(), 0.1 * mu.norm());
  EXPECT_LT((fitted.covariance - truth_cov).norm(), 0.2 * truth_cov.norm());
  // The MAP strains, (G/σ² + P)⁻¹(b/σ² + Pμ), under the fitted prior and under the start.
  auto map_error = [&](const StrainPrior& prior) {
    const Eigen::MatrixXd P = prior.covariance.inverse();
    const Eigen::MatrixXd H = gram / (noise * noise) + P;
    double sum = 0;
    for (int t = 0; t < n; ++t) {
      const Eigen::VectorXd g =
          H.ldlt().solve(b.row(t).transpose() / (noise * noise) + P * prior.mean);
      sum += (g - gamma.row(t).transpose()).norm();
    }
    return sum / n;
  };
  const double fitted_error = map_error(fitted), start_error = map_error(start);
  EXPECT_LT(fitted_error, 0.5 * start_error) << fitted_error << " " << start_error;
  // A fifth of each frame's rows missing: EM imputes them, and the prior is as good.
  Eigen::MatrixXd b_seen(n, S);
  std::vector<Eigen::MatrixXd> missing(n);
  for (int t = 0; t < n; ++t) {
    Eigen::VectorXd y = A * gamma.row(t).transpose();
    for (int i = 0; i < R; ++i) y[i] += noise * rng.Normal();
    Eigen::MatrixXd As = A;
    missing[t] = Eigen::MatrixXd::Zero(S, S);
    for (int i = 0; i < R; ++i)
      if (rng.Uniform() < 0.2) {
        missing[t] += A.row(i).transpose() * A.row(i);
        As.row(i).setZero();
      }
    b_seen.row(t) = (As.transpose() * y).transpose();
  }
  const StrainPrior imputed = FitWindowStrainPrior(b_seen, gram, missing, noise, start, 1e-6, 30);
  EXPECT_LT((imputed.mean - mu).norm(), 0.1 * mu.norm());
  EXPECT_LT((imputed.covariance - truth_cov).norm(), 0.2 * truth_cov.norm());
  // No frames, no steps: the start, floored.
  const StrainPrior none = FitWindowStrainPrior(Eigen::MatrixXd(0, S), gram, {}, noise, start, 0.5, 10);
  EXPECT_EQ(none.mean, start.mean);
  EXPECT_TRUE(none.covariance.isApprox(1.5 * Eigen::MatrixXd::Identity(S, S)));
}

TEST(StrainStep, WindowRecoversStrainsOfTheLinearModel) {
  // Without autoencoders AE' is the identity: the window solve must recover γ used to build y.
  const Puppet p = LinearTestPuppet();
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

TEST(StrainStep, FramesUseTheirOwnGram) {
  // Each frame sees other rows (markers coming and going): with its own G_t = E_tᵀE_t and
  // b_t = E_tᵀy_t the window recovers γ, whatever the shared G says.
  const Puppet p = LinearTestPuppet();
  Random rng(9);
  const int S = p.num_strains(), n = 4;
  std::vector<int> ids;
  for (int v = 0; v < p.num_vertices(); ++v) ids.push_back(v);
  const PuppetRows rows = p.Rows(ids);
  std::vector<StrainFrameData> frames(n);
  Eigen::MatrixXd truth(n, S);
  for (int t = 0; t < n; ++t) {
    truth.row(t) = RandomGamma(S, &rng).cwiseMax(-0.29).cwiseMin(0.29).transpose();
    Eigen::MatrixXd Et = rows.strain_basis;
    for (int v = t; v < rows.size(); v += 3) Et.middleRows<3>(3 * v).setZero();  // rows unseen at t
    const Eigen::VectorXd y = Et * truth.row(t).transpose();
    frames[t].theta = RandomTheta(&rng);
    frames[t].b = Et.transpose() * y;
    frames[t].yy = y.squaredNorm();
    frames[t].gram = Et.transpose() * Et;
  }
  const Eigen::MatrixXd wrong = 7.0 * Eigen::MatrixXd::Identity(S, S);
  StrainWeights w;
  w.data = 1.0;
  w.autoencoder = 0.0;
  StrainStepOptions o;
  o.max_iterations = 30;
  const StrainWindowResult r = SolveStrainWindow(p, wrong, frames, w, p.training_ranges.strain_min,
                                                 p.training_ranges.strain_max, o);
  EXPECT_LT((r.gamma - truth).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_LT(r.cost, 1e-6);
}

TEST(StrainStep, BoundedNewtonStepHoldsStrainsPushedAgainstABound) {
  // min ½sᵀHs + gᵀs over s with γ + s in the box: a strain at its lower bound with a positive
  // gradient stays (s = 0) and the others take the Newton step of the reduced system; at its
  // lower bound with a negative gradient, or inside, a strain is free.
  Random rng(4);
  const int S = 6;
  const Eigen::MatrixXd R = Eigen::MatrixXd::Random(S, S);
  const Eigen::MatrixXd H = R.transpose() * R + Eigen::MatrixXd::Identity(S, S);
  const Eigen::VectorXd lower = Eigen::VectorXd::Constant(S, -1),
                        upper = Eigen::VectorXd::Constant(S, 1);
  Eigen::VectorXd gamma = Eigen::VectorXd::Zero(S), grad = Eigen::VectorXd::Random(S);
  gamma[1] = -1;  // at the lower bound, pushed outwards
  grad[1] = 0.5;
  gamma[3] = 1;  // at the upper bound, pulled inwards
  grad[3] = 0.5;
  gamma[4] = 1;  // at the upper bound, pushed outwards
  grad[4] = -0.5;
  const std::vector<int> free = FreeStrains(gamma, grad, lower, upper);
  EXPECT_EQ(free, std::vector<int>({0, 2, 3, 5}));
  const Eigen::VectorXd step = BoundedNewtonStep(H, grad, gamma, lower, upper);
  EXPECT_EQ(step[1], 0.0);
  EXPECT_EQ(step[4], 0.0);
  Eigen::MatrixXd Hf(4, 4);
  Eigen::VectorXd gf(4);
  for (int i = 0; i < 4; ++i) {
    gf[i] = grad[free[i]];
    for (int j = 0; j < 4; ++j) Hf(i, j) = H(free[i], free[j]);
  }
  const Eigen::VectorXd expected = Hf.llt().solve(-gf);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(step[free[i]], expected[i], 1e-12) << free[i];
}

TEST(StrainStep, ReusedHessiansReachTheSameMinimum) {
  // Sweeps that reuse a frame's factored Gauss–Newton matrix (hessian_interval > 1) descend with
  // the exact gradient: run to convergence they reach the cost of a fresh matrix every sweep,
  // with the autoencoders' curvature and active bounds.
  const Puppet p = MakeTestPuppet();
  Random rng(13);
  const int S = p.num_strains(), n = 6;
  std::vector<int> ids;
  for (int v = 0; v < p.num_vertices(); ++v) ids.push_back(v);
  const PuppetRows rows = p.Rows(ids);
  const Eigen::MatrixXd G = StrainGram(rows);
  std::vector<StrainFrameData> frames(n);
  for (int t = 0; t < n; ++t) {
    frames[t].theta = RandomTheta(&rng);
    const Eigen::VectorXd y = rows.strain_basis * (1.5 * RandomGamma(S, &rng));
    frames[t].b = rows.strain_basis.transpose() * y;
    frames[t].yy = y.squaredNorm();
  }
  StrainWeights w;
  w.data = 0.1;
  w.autoencoder = 0.5;
  w.ridge = 1e-4;
  w.smoothness = 0.05;
  StrainStepOptions fresh, reused;
  fresh.max_iterations = reused.max_iterations = 200;
  fresh.function_tolerance = reused.function_tolerance = 1e-12;
  fresh.hessian_interval = 1;
  reused.hessian_interval = 3;
  const Eigen::VectorXd lower = p.training_ranges.strain_min, upper = p.training_ranges.strain_max;
  // Reuse is for windows started from earlier strains (the alternation's later rounds).
  StrainStepOptions first;
  first.max_iterations = 2;
  const Eigen::MatrixXd start = SolveStrainWindow(p, G, frames, w, lower, upper, first).gamma;
  const StrainWindowResult a = SolveStrainWindow(p, G, frames, w, lower, upper, fresh, &start);
  const StrainWindowResult b = SolveStrainWindow(p, G, frames, w, lower, upper, reused, &start);
  int at_bound = 0;
  for (int t = 0; t < n; ++t)
    for (int i = 0; i < S; ++i) at_bound += a.gamma(t, i) <= lower[i] || a.gamma(t, i) >= upper[i];
  EXPECT_GT(at_bound, 0);  // the bounds are active
  EXPECT_NEAR(a.cost, b.cost, 1e-6 * (1 + a.cost));
  EXPECT_LT((a.gamma - b.gamma).cwiseAbs().maxCoeff(), 1e-3);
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
  o.pose.projection_ridge = -1;
  EXPECT_INPUT_ERROR(o.Check(), "projection_ridge");
  o = SolveOptions();
  o.strain.marker_weight = std::nan("");
  EXPECT_INPUT_ERROR(o.Check(), "strain.marker_weight");
  o = SolveOptions();
  o.strain.hessian_interval = 0;
  EXPECT_INPUT_ERROR(o.Check(), "strain.hessian_interval");
  o = SolveOptions();
  o.strain.window_prior_iterations = -1;
  EXPECT_INPUT_ERROR(o.Check(), "strain.window_prior_iterations");
  o = SolveOptions();
  o.strain.window_prior_floor = -1e-4;
  EXPECT_INPUT_ERROR(o.Check(), "strain.window_prior_floor");
  o = SolveOptions();
  o.alternation_pose_iterations = 0;
  EXPECT_INPUT_ERROR(o.Check(), "alternation_pose_iterations");
  o = SolveOptions();
  o.pose_start_vertices = 0;
  EXPECT_INPUT_ERROR(o.Check(), "pose_start_vertices");
  o = SolveOptions();
  o.window.overlap = 200;
  EXPECT_THROW(o.Check(), InputError);
}

}  // namespace
}  // namespace sinew
