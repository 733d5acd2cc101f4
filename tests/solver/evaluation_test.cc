#include "solver/evaluation.h"

#include <gtest/gtest.h>

#include <limits>

#include "core/random.h"
#include "tests/testing/test_puppet.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

std::vector<Eigen::MatrixX3d> Sequence(int F, int N, const std::function<Eigen::RowVector3d(int f, int v)>& x) {
  std::vector<Eigen::MatrixX3d> s(F, Eigen::MatrixX3d(N, 3));
  for (int f = 0; f < F; ++f)
    for (int v = 0; v < N; ++v) s[f].row(v) = x(f, v);
  return s;
}

TEST(Evaluation, VertexErrorsOnTheMaskOnly) {
  const auto truth = Sequence(5, 4, [](int f, int v) { return Eigen::RowVector3d(f, v, 1); });
  auto solved = truth;
  for (int f = 0; f < 5; ++f) {
    solved[f].row(1) += Eigen::RowVector3d(0.3, 0.4, 0);  // 0.5 mm
    solved[f].row(2) += Eigen::RowVector3d(0, 0, f == 3 ? 2.0 : 0.0);
    solved[f].row(0) += Eigen::RowVector3d(100, 0, 0);  // outside the mask
  }
  const std::vector<int> mask = {1, 2};
  const VertexErrorStats s = MeshVertexErrors(solved, truth, mask);
  EXPECT_EQ(s.count, 10);
  EXPECT_NEAR(s.mean_mm(), (5 * 0.5 + 2.0) / 10, 1e-12);
  EXPECT_NEAR(s.max_mm, 2.0, 1e-12);
  const SolveEvaluation e = EvaluateSolve(solved, truth, mask);
  EXPECT_NEAR(e.solve.mean_mm(), s.mean_mm(), 1e-12);
  EXPECT_NEAR(e.frame_mean_mm[3], (0.5 + 2.0) / 2, 1e-12);
  EXPECT_NEAR(e.frame_mean_mm[0], 0.25, 1e-12);
  EXPECT_FALSE(e.has_targets);
  EXPECT_FALSE(e.has_seams);
  const Json j = e.ToJson();
  EXPECT_EQ(j["frames"], 5);
  EXPECT_NEAR(j["solve_vertex_error"]["max_mm"].get<double>(), 2.0, 1e-12);
}

TEST(Evaluation, AccelerationOfKnownMotion) {
  // x = a t² moves with constant acceleration 2a per frame²; linear motion has none.
  const auto quad = Sequence(10, 3, [](int f, int) { return Eigen::RowVector3d(0.1 * f * f, 0, 0); });
  const auto lin = Sequence(10, 3, [](int f, int v) { return Eigen::RowVector3d(v, 0.7 * f, 0); });
  const std::vector<int> mask = {0, 1, 2};
  EXPECT_NEAR(MeanVertexAcceleration(quad, mask), 0.2, 1e-12);
  EXPECT_NEAR(MeanVertexAcceleration(lin, mask), 0.0, 1e-12);
  const std::vector<double> a = FrameAccelerations(quad, mask);
  EXPECT_EQ(a.front(), 0.0);
  EXPECT_EQ(a.back(), 0.0);
  EXPECT_NEAR(a[4], 0.2, 1e-12);
  EXPECT_EQ(MeanVertexAcceleration(std::vector<Eigen::MatrixX3d>(quad.begin(), quad.begin() + 2), mask), 0.0);
  const SolveEvaluation e = EvaluateSolve(quad, lin, mask);
  EXPECT_NEAR(e.jitter_solve, 0.2, 1e-12);
  EXPECT_NEAR(e.jitter_truth, 0.0, 1e-12);
}

TEST(Evaluation, SeamsShowAStepInTheBlendRegion) {
  const std::vector<Window> windows = {{0, 0, 20}, {1, 12, 40}};  // frames 12 … 19 blend
  const std::vector<int> mask = {0, 1};
  const auto truth = Sequence(40, 2, [](int f, int) { return Eigen::RowVector3d(0.5 * f, 0, 0); });
  const SeamReport smooth = EvaluateSeams(truth, truth, mask, windows);
  EXPECT_EQ(smooth.blend_frames, 8);
  EXPECT_EQ(smooth.other_frames, 38 - 8);
  EXPECT_NEAR(smooth.max_acceleration_blend, 0.0, 1e-12);
  auto stepped = truth;
  for (int f = 16; f < 40; ++f) stepped[f].array() += 1.0;  // a 1 mm step (per axis) at frame 16
  const SeamReport step = EvaluateSeams(stepped, truth, mask, windows);
  EXPECT_NEAR(step.max_acceleration_blend, std::sqrt(3.0), 1e-9);
  EXPECT_NEAR(step.max_acceleration_other, 0.0, 1e-12);
  EXPECT_NEAR(step.truth_max_acceleration_blend, 0.0, 1e-12);
  EvaluateSolveOptions o;
  o.windows = windows;
  const SolveEvaluation e = EvaluateSolve(stepped, truth, mask, o);
  ASSERT_TRUE(e.has_seams);
  EXPECT_TRUE(e.ToJson().contains("seams"));
}

TEST(Evaluation, TargetsAloneRecoverAModelMesh) {
  // Truth inside the prior's span and markers on it: the pseudo-inverse targets reproduce it.
  const Puppet p = testing::MakeTestPuppet();
  const int N = p.num_vertices(), F = 6;
  Random rng(5);
  std::vector<Eigen::MatrixX3d> truth(F, Eigen::MatrixX3d(N, 3));
  SolveMarkers m;
  for (int k = 0; k < 10; ++k) {
    MarkerEmbedding e;
    e.vertices << 3 * k, 3 * k + 1, 3 * k + 2;
    m.embeddings.push_back(e);
    m.names.push_back("m" + std::to_string(k));
  }
  m.xyz.resize(F, 30);
  m.visible = VisibilityMask::Constant(F, 10, true);
  for (int f = 0; f < F; ++f) {
    Eigen::Vector4d c(rng.Normal(0, 2), rng.Normal(0, 1.7), rng.Normal(0, 1.4), rng.Normal(0, 1));
    const Eigen::VectorXd x = p.prior.mean + p.prior.basis * c;
    for (int v = 0; v < N; ++v) truth[f].row(v) = x.segment<3>(3 * v).transpose();
    for (int k = 0; k < 10; ++k) {
      Eigen::Vector3d q = Eigen::Vector3d::Zero();
      for (int i = 0; i < 3; ++i) q += m.embeddings[k].weights[i] * truth[f].row(m.embeddings[k].vertices[i]).transpose();
      m.xyz.row(f).segment<3>(3 * k) = q.transpose();
    }
  }
  PseudoInverseOptions pio;
  pio.noise_mm = 1e-4;
  pio.threads = 1;
  MarkerFilterOptions no_filter;  // the frames' coefficients are independent, not smooth in time
  no_filter.half_width_frames = 0;
  const VertexErrorStats t = TargetVertexErrors(p, m, truth, p.face_mask, 0, no_filter, pio);
  EXPECT_EQ(t.count, long(F) * N);
  EXPECT_LT(t.max_mm, 1e-5);
  // With an offset of 2 rows the first 4 frames compare to other frames' targets: large errors,
  // and the 2 frames past the markers are skipped.
  const VertexErrorStats shifted = TargetVertexErrors(p, m, truth, p.face_mask, 2, no_filter, pio);
  EXPECT_EQ(shifted.count, long(F - 2) * N);
  EXPECT_GT(shifted.mean_mm(), 0.1);
  EvaluateSolveOptions o;
  o.puppet = &p;
  o.markers = &m;
  o.pseudo_inverse = pio;
  o.marker_filter = no_filter;
  const SolveEvaluation e = EvaluateSolve(truth, truth, p.face_mask, o);
  ASSERT_TRUE(e.has_targets);
  EXPECT_LT(e.targets.max_mm, 1e-5);
  // With the solve's default filter the same call reads the filtered markers: these random
  // per-frame coefficients are not smooth, so the targets move off the truth.
  o.marker_filter = MarkerFilterOptions();
  EXPECT_GT(EvaluateSolve(truth, truth, p.face_mask, o).targets.mean_mm(), 1e-3);
  EXPECT_EQ(e.solve.max_mm, 0.0);
}

TEST(Evaluation, RigFloorIsTheLeastSquaresStrainFit) {
  // Truth made by the rig with a strain displacement g at known poses: the floor recovers it
  // exactly. Truth moved off the rig's span: the floor is the least-squares residual, no larger
  // than the rig's error with the autoencoders and any strains.
  const Puppet p = testing::MakeTestPuppet();
  const int N = p.num_vertices(), S = p.num_strains(), F = 4;
  Random rng(11);
  std::vector<PoseParameters> theta(F);
  std::vector<Eigen::MatrixX3d> exact(F), off(F);
  for (int f = 0; f < F; ++f) {
    theta[f] << rng.Uniform(0, 0.8), rng.Uniform(-0.5, 0.5), rng.Uniform(-0.5, 0.5),
        rng.Uniform(-0.2, 0.2), rng.Uniform(-0.2, 0.2), rng.Uniform(-0.2, 0.2),
        rng.Uniform(-0.2, 0.2);
    Eigen::VectorXd g(S);
    for (int i = 0; i < S; ++i) g[i] = rng.Normal(0, 0.2);
    exact[f] = p.EvaluateMesh(theta[f], g, nullptr, StrainMapping::kLinear);
    off[f] = exact[f];
    for (int v = 0; v < N; ++v)
      for (int k = 0; k < 3; ++k) off[f](v, k) += rng.Normal(0, 0.5);
  }
  const VertexErrorStats e = RigFloorErrors(p, theta, exact, p.face_mask, 2);
  EXPECT_EQ(e.count, long(F) * N);
  EXPECT_LT(e.max_mm, 1e-6);
  const VertexErrorStats o = RigFloorErrors(p, theta, off, p.face_mask, 1);
  EXPECT_GT(o.mean_mm(), 0.1);
  EXPECT_EQ(RigFloorErrors(p, theta, off, p.face_mask, 2).sum_mm,
            o.sum_mm);  // threads do not matter
  // The same least squares by hand: its residual norms sum to the floor's, and its squared
  // residual is below that of the rig through its autoencoders at random strains.
  const PuppetRows rows = p.Rows(p.face_mask);
  double sq_floor = 0, sum_floor = 0;
  for (int f = 0; f < F; ++f) {
    PuppetJacobians j;
    const Eigen::VectorXd base =
        p.Evaluate(rows, theta[f], Eigen::VectorXd::Zero(S), &j, StrainMapping::kLinear);
    Eigen::VectorXd x(3 * N);
    for (int v = 0; v < N; ++v) x.segment<3>(3 * v) = off[f].row(v).transpose();
    const Eigen::VectorXd g =
        (j.d_gamma.transpose() * j.d_gamma).ldlt().solve(j.d_gamma.transpose() * (x - base));
    const Eigen::VectorXd r = base + j.d_gamma * g - x;
    sq_floor += r.squaredNorm();
    for (int v = 0; v < N; ++v) sum_floor += r.segment<3>(3 * v).norm();
  }
  EXPECT_NEAR(o.sum_mm, sum_floor, 1e-9 * sum_floor);
  for (int trial = 0; trial < 5; ++trial) {
    double sq_rig = 0;
    for (int f = 0; f < F; ++f) {
      Eigen::VectorXd gamma(S);
      for (int i = 0; i < S; ++i) gamma[i] = rng.Normal(0, 0.2);
      sq_rig += (p.EvaluateMesh(theta[f], gamma) - off[f]).squaredNorm();
    }
    EXPECT_LE(sq_floor, sq_rig);
  }
  EXPECT_THROW(RigFloorErrors(p, {theta[0]}, off, p.face_mask), InputError);
  std::vector<Eigen::MatrixX3d> small = off;
  small[1] = off[1].topRows(N - 1);
  EXPECT_THROW(RigFloorErrors(p, theta, small, p.face_mask), InputError);
}

TEST(Evaluation, BadInput) {
  const auto a = Sequence(5, 4, [](int f, int v) { return Eigen::RowVector3d(f, v, 0); });
  const auto b = Sequence(4, 4, [](int f, int v) { return Eigen::RowVector3d(f, v, 0); });
  const auto c = Sequence(5, 3, [](int f, int v) { return Eigen::RowVector3d(f, v, 0); });
  EXPECT_INPUT_ERROR(MeshVertexErrors(a, b, {0}), "5 solved frames against 4 truth frames");
  EXPECT_INPUT_ERROR(EvaluateSolve(a, c, {0}), "solved vertices");
  EXPECT_INPUT_ERROR(EvaluateSolve(a, a, {4}), "face-mask vertex 4");
}

}  // namespace
}  // namespace sinew
