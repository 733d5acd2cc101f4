#include "solver/fit_mesh.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <limits>

#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "core/random.h"
#include "tests/testing/test_puppet.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

using testing::MakeTestPuppet;
using testing::RandomGamma;
using testing::RandomTheta;

constexpr int kCols = 8, kRows = 6;  // a grid of 48 vertices

// The test puppet on a proper grid topology (the stock puppet's strip of faces is not a manifold,
// so it cannot round-trip through an OBJ file).
Puppet GridPuppet(bool autoencoder = true, uint64_t seed = 3) {
  Puppet p = MakeTestPuppet(kCols * kRows, 4, 3, seed);
  p.faces.resize(2 * (kCols - 1) * (kRows - 1), 3);
  int f = 0;
  for (int r = 0; r + 1 < kRows; ++r)
    for (int c = 0; c + 1 < kCols; ++c) {
      const int i = r * kCols + c;
      p.faces.row(f++) << i, i + 1, i + kCols;
      p.faces.row(f++) << i + 1, i + kCols + 1, i + kCols;
    }
  if (!autoencoder) {
    p.ae_lower = StrainAutoencoder();
    p.ae_upper = StrainAutoencoder();
  }
  return p;
}

// A truth inside the bounds (strains ±0.3, jaw and eyes in their ranges).
void RandomTruth(const Puppet& p, Random* rng, PoseParameters* theta, Eigen::VectorXd* gamma) {
  *theta = RandomTheta(rng);
  *gamma = RandomGamma(p.num_strains(), rng).cwiseMax(-0.25).cwiseMin(0.25);
}

// The rig mesh of a random truth (RandomTruth).
Eigen::MatrixX3d RandomTarget(const Puppet& p, Random* rng) {
  PoseParameters theta;
  Eigen::VectorXd gamma;
  RandomTruth(p, rng, &theta, &gamma);
  return p.EvaluateMesh(theta, gamma);
}

// Poses as faces make them (jaw open, small lateral and protrusion): from rest alone the
// projected pose step lands in a wrong basin of the random jaw proxy in several of these, the
// second start (opening and eyes first) finds the truth in all.
TEST(FitMesh, TwoStartsFindMostlyOpeningJaws) {
  int rest_failures = 0;
  for (uint64_t seed : {2, 3, 4}) {
    const Puppet p = GridPuppet(false, seed);
    FitMeshOptions both, rest;
    rest.projected_open_first_iterations = 0;
    const FitMeshModel model = MakeFitMeshModel(p, both);
    Random rng(seed);
    for (int trial = 0; trial < 10; ++trial) {
      PoseParameters theta;
      Eigen::VectorXd gamma;
      RandomTruth(p, &rng, &theta, &gamma);
      theta[kThetaJaw + 1] *= 0.2;
      theta[kThetaJaw + 2] *= 0.2;
      const Eigen::MatrixX3d target = p.EvaluateMesh(theta, gamma);
      const FitMeshResult a = FitMesh(model, target, both), b = FitMesh(model, target, rest);
      EXPECT_LT(FaceMaskError(p, a.theta, a.gamma, target).mean_mm, 1e-3)
          << "seed " << seed << " trial " << trial;
      rest_failures += FaceMaskError(p, b.theta, b.gamma, target).mean_mm > 1e-3;
    }
  }
  EXPECT_GE(rest_failures, 3);  // what the second start is for
}

// The two pose starts side by side and the strain step's blocks on two threads give the fit of
// one thread, bit for bit, cold and warm, with and without autoencoders.
TEST(FitMesh, SameFitWithOneOrTwoThreads) {
  for (bool autoencoder : {false, true}) {
    const Puppet p = GridPuppet(autoencoder, 5);
    FitMeshOptions one, two;
    one.threads = 1;
    two.threads = 2;
    const FitMeshModel model = MakeFitMeshModel(p, one);
    Random rng(8);
    for (int trial = 0; trial < 4; ++trial) {
      const Eigen::MatrixX3d target = RandomTarget(p, &rng);
      const FitMeshResult a = FitMesh(model, target, one), b = FitMesh(model, target, two);
      EXPECT_EQ(a.theta, b.theta) << "trial " << trial;
      EXPECT_EQ(a.gamma, b.gamma) << "trial " << trial;
      EXPECT_EQ(a.pose_iterations, b.pose_iterations);
      EXPECT_EQ(a.strain_iterations, b.strain_iterations);
      const FitMeshStart start{a.theta, a.gamma};
      const Eigen::MatrixX3d moved = target.array() + 0.05;
      const FitMeshResult wa = FitMesh(model, moved, one, &start),
                          wb = FitMesh(model, moved, two, &start);
      EXPECT_EQ(wa.theta, wb.theta) << "trial " << trial;
      EXPECT_EQ(wa.gamma, wb.gamma) << "trial " << trial;
    }
  }
  FitMeshOptions bad;
  bad.threads = -1;
  EXPECT_THROW(bad.Check(), InputError);
}

TEST(FitMesh, RecoversKnownPoseAndStrains) {
  // Without autoencoders AE' is the identity: the fit must give back the truth itself.
  const Puppet p = GridPuppet(false);
  const FitMeshOptions options;
  const FitMeshModel model = MakeFitMeshModel(p, options);
  EXPECT_EQ(int(model.fit_ids.size()), p.num_vertices());
  EXPECT_GT(model.pose_ids.size(), 0u);
  Random rng(21);
  for (int trial = 0; trial < 4; ++trial) {
    PoseParameters theta;
    Eigen::VectorXd gamma;
    RandomTruth(p, &rng, &theta, &gamma);
    const Eigen::MatrixX3d target = p.EvaluateMesh(theta, gamma);
    const FitMeshResult r = FitMesh(model, target, options);
    const MeshError e = FaceMaskError(p, r.theta, r.gamma, target);
    EXPECT_EQ(e.vertices, p.num_vertices());
    EXPECT_LT(e.mean_mm, 1e-3) << "trial " << trial;
    EXPECT_LT(e.max_mm, 5e-3) << "trial " << trial;
    EXPECT_NEAR(r.fit_error_mean_mm, e.mean_mm, 1e-9);  // all vertices are fit vertices here
    EXPECT_LT((r.theta - theta).cwiseAbs().maxCoeff(), 1e-3) << "trial " << trial << ": " << r.theta.transpose()
                                                             << " vs " << theta.transpose();
    EXPECT_LT((r.gamma - gamma).cwiseAbs().maxCoeff(), 1e-3) << "trial " << trial;
    EXPECT_GE(r.rounds, 1);
    EXPECT_GT(r.iterations(), 0);
  }
}

TEST(FitMesh, ProjectedPoseStepNeedsNoAlternation) {
  // The shot solve's pose step at γ = 0 reads expression as pose; one round of it leaves a large
  // error that alternations only remove by a factor of about 10 each. With the strains
  // eliminated from the pose step, one round is exact.
  const Puppet p = GridPuppet(false);
  Random rng(2);
  PoseParameters theta;
  Eigen::VectorXd gamma;
  RandomTruth(p, &rng, &theta, &gamma);
  const Eigen::MatrixX3d target = p.EvaluateMesh(theta, gamma);
  FitMeshOptions projected, fixed;
  projected.alternations = fixed.alternations = 0;
  fixed.projected_pose_step = false;
  const FitMeshModel model = MakeFitMeshModel(p, projected);
  const FitMeshResult a = FitMesh(model, target, projected);
  const FitMeshResult b = FitMesh(model, target, fixed);
  EXPECT_EQ(a.rounds, 1);
  EXPECT_LT(FaceMaskError(p, a.theta, a.gamma, target).mean_mm, 1e-4);
  EXPECT_LT((a.theta - theta).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_GT(FaceMaskError(p, b.theta, b.gamma, target).mean_mm, 1e-2);
  // Alternating from the γ = 0 pose converges too, only slower.
  fixed.alternations = 20;
  fixed.pose_tolerance = 1e-8;
  const FitMeshResult c = FitMesh(model, target, fixed);
  EXPECT_LT(FaceMaskError(p, c.theta, c.gamma, target).mean_mm, 1e-4);
  EXPECT_GT(c.rounds, 3);
}

TEST(FitMesh, ProjectedPoseGradientMatchesFiniteDifferences) {
  const Puppet p = GridPuppet(true);
  const FitMeshOptions options;
  const FitMeshModel model = MakeFitMeshModel(p, options);
  Random rng(31);
  PoseParameters theta;
  Eigen::VectorXd gamma;
  RandomTruth(p, &rng, &theta, &gamma);
  const Eigen::MatrixX3d target = p.EvaluateMesh(theta, gamma);
  Eigen::VectorXd posed(3 * model.pose_ids.size());
  for (size_t i = 0; i < model.pose_ids.size(); ++i) posed.segment<3>(3 * i) = target.row(model.pose_ids[i]).transpose();
  for (int trial = 0; trial < 3; ++trial) {
    const PoseParameters at = RandomTheta(&rng);
    Eigen::VectorXd grad;
    const double f = ProjectedPoseCost(model, at, posed, &grad);
    EXPECT_GT(f, 0.0);
    const double h = 1e-6;
    for (int q = 0; q < kNumPoseParameters; ++q) {
      PoseParameters tp = at, tm = at;
      tp[q] += h;
      tm[q] -= h;
      const double fd = (ProjectedPoseCost(model, tp, posed) - ProjectedPoseCost(model, tm, posed)) / (2 * h);
      EXPECT_NEAR(grad[q], fd, 1e-5 * (1 + std::abs(fd))) << "trial " << trial << " parameter " << q;
    }
  }
  // At the truth the cost vanishes (the strain displacement is in the span of E).
  EXPECT_LT(ProjectedPoseCost(model, theta, posed), 1e-6);
}

TEST(FitMesh, FitsTheAutoencoderRigToNearZeroError) {
  // With the rig's AE', γ itself is not identifiable (the AE has a bottleneck), but the mesh,
  // the pose and the projected strains AE'(γ, θ) are. Without the AE prior the fit reaches the
  // target; with it (the default) it stays close.
  const Puppet p = GridPuppet(true);
  FitMeshOptions options;
  options.strain.autoencoder_weight = 0.0;
  options.strain.max_iterations = 30;
  options.alternations = 10;
  const FitMeshModel model = MakeFitMeshModel(p, options);
  Random rng(5);
  for (int trial = 0; trial < 3; ++trial) {
    PoseParameters theta;
    Eigen::VectorXd gamma;
    RandomTruth(p, &rng, &theta, &gamma);
    const Eigen::MatrixX3d target = p.EvaluateMesh(theta, gamma);
    const FitMeshResult r = FitMesh(model, target, options);
    const MeshError e = FaceMaskError(p, r.theta, r.gamma, target);
    EXPECT_LT(e.mean_mm, 1e-2) << "trial " << trial;
    EXPECT_LT((r.theta - theta).cwiseAbs().maxCoeff(), 1e-2) << "trial " << trial;
    const Eigen::VectorXd g = p.ProjectStrains(r.gamma, r.theta), g_truth = p.ProjectStrains(gamma, theta);
    EXPECT_LT((g - g_truth).cwiseAbs().maxCoeff(), 1e-2) << "trial " << trial;
    EXPECT_TRUE((r.gamma.array() >= -0.3 - 1e-12).all() && (r.gamma.array() <= 0.3 + 1e-12).all());
  }
}

TEST(FitMesh, BlockStrainSolverFollowsTheWindowSolver) {
  // The block-assembled Hessian is the strain step's own (same cost, same steps): both solvers
  // take the same path to the same fit, with the AE prior on and off, with the double block
  // assembly and with the float matrices through the latent layers (the default).
  const Puppet p = GridPuppet(true);
  Random rng(17);
  for (const auto& [ae_weight, single] :
       {std::pair{0.1, true}, std::pair{0.0, true}, std::pair{0.1, false}, std::pair{0.0, false}}) {
    FitMeshOptions block, window;
    EXPECT_TRUE(block.strain.single_precision_hessian);
    block.strain.single_precision_hessian = window.strain.single_precision_hessian = single;
    block.strain.autoencoder_weight = window.strain.autoencoder_weight = ae_weight;
    window.block_strain_solver = false;
    block.strain_precision_mm = 0;  // the window solver has only the relative tolerance
    const FitMeshModel model = MakeFitMeshModel(p, block);
    PoseParameters theta;
    Eigen::VectorXd gamma;
    RandomTruth(p, &rng, &theta, &gamma);
    const Eigen::MatrixX3d target = p.EvaluateMesh(theta, gamma);
    const FitMeshResult a = FitMesh(model, target, block);
    const FitMeshResult b = FitMesh(model, target, window);
    EXPECT_EQ(a.strain_iterations, b.strain_iterations) << ae_weight;
    EXPECT_EQ(a.rounds, b.rounds) << ae_weight;
    EXPECT_LT((a.gamma - b.gamma).cwiseAbs().maxCoeff(), 1e-6) << ae_weight;
    EXPECT_LT((a.theta - b.theta).cwiseAbs().maxCoeff(), 1e-6) << ae_weight;
    EXPECT_NEAR(a.strain_cost, b.strain_cost, 1e-9 * (1 + b.strain_cost)) << ae_weight;
    // A ridge other than the model's: the fit factors its own G + ρI and still agrees.
    block.strain.ridge_weight = window.strain.ridge_weight = 1e-2;
    const FitMeshResult c = FitMesh(model, target, block);
    const FitMeshResult d = FitMesh(model, target, window);
    EXPECT_LT((c.gamma - d.gamma).cwiseAbs().maxCoeff(), 1e-6) << ae_weight;
  }
}

TEST(FitMesh, RestMeshGivesRestPose) {
  const Puppet p = GridPuppet(true);
  const FitMeshOptions options;
  const FitMeshModel model = MakeFitMeshModel(p, options);
  const FitMeshResult r = FitMesh(model, p.neutral, options);
  const MeshError e = FaceMaskError(p, r.theta, r.gamma, p.neutral);
  EXPECT_LT(e.max_mm, 1e-6);
  EXPECT_LT((r.theta - MakePoseParameters(p.rest_jaw_controls, Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()))
                .cwiseAbs()
                .maxCoeff(),
            1e-6);
  EXPECT_LT(r.gamma.cwiseAbs().maxCoeff(), 1e-6);
}

TEST(FitMesh, WarmStartConvergesInFewerIterations) {
  const Puppet p = GridPuppet(false);
  const FitMeshOptions options;
  const FitMeshModel model = MakeFitMeshModel(p, options);
  Random rng(8);
  PoseParameters theta;
  Eigen::VectorXd gamma;
  RandomTruth(p, &rng, &theta, &gamma);
  const Eigen::MatrixX3d target = p.EvaluateMesh(theta, gamma);
  const FitMeshResult first = FitMesh(model, target, options);
  // An animator drags one region of the face a little: a nearby rig state.
  PoseParameters theta2 = theta;
  theta2[kThetaJaw] += 0.02;
  Eigen::VectorXd gamma2 = gamma;
  gamma2[2] += 0.03;
  const Eigen::MatrixX3d edited = p.EvaluateMesh(theta2, gamma2);
  const FitMeshResult cold = FitMesh(model, edited, options);
  const FitMeshStart start{first.theta, first.gamma};
  const FitMeshResult warm = FitMesh(model, edited, options, &start);
  EXPECT_LT(warm.iterations(), cold.iterations());
  const MeshError e_cold = FaceMaskError(p, cold.theta, cold.gamma, edited);
  const MeshError e_warm = FaceMaskError(p, warm.theta, warm.gamma, edited);
  EXPECT_LT(e_warm.mean_mm, 1e-3);
  EXPECT_LT(e_cold.mean_mm, 1e-3);
  EXPECT_LT((warm.gamma - gamma2).cwiseAbs().maxCoeff(), 1e-3);
  // Restarting from the solution of the same target: one round, and nothing moves.
  const FitMeshStart same{warm.theta, warm.gamma};
  const FitMeshResult again = FitMesh(model, edited, options, &same);
  EXPECT_EQ(again.rounds, 1);
  EXPECT_LE(again.iterations(), warm.iterations());
  EXPECT_LT((again.theta - warm.theta).cwiseAbs().maxCoeff(), 1e-5);
}

TEST(FitMesh, SubsetOfFitVertices) {
  // Fewer fit vertices than the mask: the fit still recovers an exact rig mesh everywhere.
  const Puppet p = GridPuppet(false);
  FitMeshOptions options;
  options.max_fit_vertices = 30;
  options.max_pose_vertices = 12;
  const FitMeshModel model = MakeFitMeshModel(p, options);
  EXPECT_EQ(model.fit_ids.size(), 30u);
  EXPECT_LE(model.pose_ids.size(), 12u);
  for (int v : model.pose_ids) EXPECT_TRUE(std::binary_search(model.fit_ids.begin(), model.fit_ids.end(), v));
  Random rng(2);
  PoseParameters theta;
  Eigen::VectorXd gamma;
  RandomTruth(p, &rng, &theta, &gamma);
  const Eigen::MatrixX3d target = p.EvaluateMesh(theta, gamma);
  const FitMeshResult r = FitMesh(model, target, options);
  EXPECT_LT(FaceMaskError(p, r.theta, r.gamma, target).mean_mm, 1e-3);
}

TEST(FitMesh, RejectsBadInput) {
  const Puppet p = GridPuppet(true);
  const FitMeshOptions options;
  const FitMeshModel model = MakeFitMeshModel(p, options);
  EXPECT_INPUT_ERROR(FitMesh(model, Eigen::MatrixX3d::Zero(p.num_vertices() - 1, 3), options), "vertices");
  Eigen::MatrixX3d nan = p.neutral;
  nan(7, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_INPUT_ERROR(FitMesh(model, nan, options), "vertex 7 is not finite");
  FitMeshStart bad{PoseParameters::Zero(), Eigen::VectorXd::Zero(p.num_strains() + 1)};
  EXPECT_INPUT_ERROR(FitMesh(model, p.neutral, options, &bad), "strains");
  FitMeshOptions o = options;
  o.max_fit_vertices = -1;
  EXPECT_INPUT_ERROR(MakeFitMeshModel(p, o), "max_fit_vertices");
  o = options;
  o.alternations = -2;
  EXPECT_INPUT_ERROR(o.Check(), "alternations");
}

TEST(FitMesh, TopologyCheck) {
  const Puppet p = GridPuppet(true);
  TriMesh mesh{p.neutral, p.faces};
  CheckPuppetTopology(p, mesh, "m.obj");
  // The same triangle with another first vertex is the same face.
  std::swap(mesh.faces(3, 0), mesh.faces(3, 1));
  std::swap(mesh.faces(3, 1), mesh.faces(3, 2));
  CheckPuppetTopology(p, mesh, "m.obj");
  TriMesh flipped{p.neutral, p.faces};
  std::swap(flipped.faces(4, 0), flipped.faces(4, 1));
  EXPECT_INPUT_ERROR(CheckPuppetTopology(p, flipped, "m.obj"), "m.obj: face 4");
  TriMesh fewer{p.neutral.topRows(p.num_vertices() - 2), p.faces.topRows(3)};
  EXPECT_INPUT_ERROR(CheckPuppetTopology(p, fewer, "m.obj"), "vertices, expected the puppet's");
  TriMesh faces{p.neutral, p.faces.topRows(5)};
  EXPECT_INPUT_ERROR(CheckPuppetTopology(p, faces, "m.obj"), "faces, expected the puppet's");
  TriMesh nan{p.neutral, p.faces};
  nan.vertices(2, 2) = std::numeric_limits<double>::infinity();
  EXPECT_INPUT_ERROR(CheckPuppetTopology(p, nan, "m.obj"), "vertex 2 is not finite");
}

TEST(FitMesh, JsonRoundTrip) {
  const Puppet p = GridPuppet(true);
  const FitMeshOptions options;
  const FitMeshModel model = MakeFitMeshModel(p, options);
  Random rng(4);
  FitMeshResult r;
  r.theta = RandomTheta(&rng);
  r.gamma = RandomGamma(p.num_strains(), &rng);
  const Json j = FitMeshToJson(p, model, r, MeshError{0.1, 0.2, 48});
  EXPECT_EQ(j["format"], "sinew.fit");
  EXPECT_EQ(j["version"], 1);
  EXPECT_EQ(j["strains"].size(), size_t(p.num_strains()));
  EXPECT_DOUBLE_EQ(j["error_mm"]["max"].get<double>(), 0.2);
  testing::TempDir tmp;
  WriteJson(tmp.File("fit.json"), j);
  const FitMeshStart s = ReadFitMeshStart(tmp.File("fit.json"), p);
  EXPECT_EQ(s.theta, r.theta);  // JSON doubles round-trip exactly
  EXPECT_EQ(s.gamma, r.gamma);

  Json missing = j;
  missing["strains"].erase("m2");
  WriteJson(tmp.File("missing.json"), missing);
  EXPECT_INPUT_ERROR(ReadFitMeshStart(tmp.File("missing.json"), p), "strains.m2");
  Json unknown = j;
  unknown["strains"]["zygomaticus"] = 0.1;
  WriteJson(tmp.File("unknown.json"), unknown);
  EXPECT_INPUT_ERROR(ReadFitMeshStart(tmp.File("unknown.json"), p), "strains.zygomaticus");
  Json eye = j;
  eye["eye_left"].erase("pitch");
  WriteJson(tmp.File("eye.json"), eye);
  EXPECT_INPUT_ERROR(ReadFitMeshStart(tmp.File("eye.json"), p), "eye_left.pitch");
  Json other = j;
  other["format"] = "sinew.curves";
  WriteJson(tmp.File("other.json"), other);
  EXPECT_INPUT_ERROR(ReadFitMeshStart(tmp.File("other.json"), p), "sinew.fit");
}

// An OBJ written by hand (full precision; 1-based faces).
void WriteObj(const std::string& path, const Eigen::MatrixX3d& V, const FaceMatrix& F) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  ASSERT_NE(f, nullptr);
  for (int v = 0; v < V.rows(); ++v) std::fprintf(f, "v %.17g %.17g %.17g\n", V(v, 0), V(v, 1), V(v, 2));
  for (int k = 0; k < F.rows(); ++k) std::fprintf(f, "f %d %d %d\n", F(k, 0) + 1, F(k, 1) + 1, F(k, 2) + 1);
  std::fclose(f);
}

TEST(FitMeshCommand, FitsAMeshAndRejectsBadInput) {
  testing::TempDir tmp;
  {
    Puppet p = GridPuppet(false);
    WritePuppet(tmp.File("puppet"), &p);
  }
  const Puppet p = ReadPuppet(tmp.File("puppet"));  // the stored (float32) puppet is the truth
  Random rng(13);
  PoseParameters theta;
  Eigen::VectorXd gamma;
  RandomTruth(p, &rng, &theta, &gamma);
  WriteObj(tmp.File("target.obj"), p.EvaluateMesh(theta, gamma), p.faces);
  const std::string bin = testing::SinewBinary() + " -q fit-mesh --puppet " + tmp.File("puppet");
  std::string out;
  ASSERT_EQ(testing::RunCommand(bin + " --mesh " + tmp.File("target.obj") + " --out " + tmp.File("fit.json"), &out), 0)
      << out;
  const Json j = ReadJsonFormat(tmp.File("fit.json"), "sinew.fit", 1);
  EXPECT_LT(j["error_mm"]["mean"].get<double>(), 1e-3);
  EXPECT_EQ(j["error_mm"]["vertices"].get<int>(), p.num_vertices());
  EXPECT_NEAR(j["jaw_controls"]["open"].get<double>(), theta[kThetaJaw], 1e-3);
  EXPECT_NEAR(j["eye_right"]["pitch"].get<double>(), theta[kThetaEyeRight + 1], 1e-3);
  for (int i = 0; i < p.num_strains(); ++i)
    EXPECT_NEAR(j["strains"][p.muscles[i].name].get<double>(), gamma[i], 1e-3) << p.muscles[i].name;
  EXPECT_GT(j["iterations"]["total"].get<int>(), 0);
  EXPECT_GE(j["time_s"]["fit"].get<double>(), 0.0);
  // Warm start from its own result: one round; printed to stdout without --out.
  ASSERT_EQ(testing::RunCommand(bin + " --mesh " + tmp.File("target.obj") + " --init " + tmp.File("fit.json"), &out), 0)
      << out;
  EXPECT_NE(out.find("\"sinew.fit\""), std::string::npos);

  // Bad inputs: exit 2, a message naming the file, nothing written.
  const Eigen::MatrixX3d V = p.neutral;
  WriteObj(tmp.File("small.obj"), V.topRows(p.num_vertices() - kCols), p.faces.topRows(2 * (kCols - 1) * (kRows - 2)));
  FaceMatrix other = p.faces;
  std::swap(other(0, 1), other(0, 2));
  WriteObj(tmp.File("other.obj"), V, other);
  Eigen::MatrixX3d nan = V;
  nan(5, 0) = std::numeric_limits<double>::quiet_NaN();
  WriteObj(tmp.File("nan.obj"), nan, p.faces);
  for (const char* bad : {"small.obj", "other.obj", "nan.obj", "missing.obj"}) {
    const int rc = testing::RunCommand(bin + " --mesh " + tmp.File(bad) + " --out " + tmp.File("bad.json"), &out);
    EXPECT_EQ(rc, 2) << bad << ": " << out;
    EXPECT_NE(out.find(bad), std::string::npos) << out;
    EXPECT_FALSE(FileExists(tmp.File("bad.json"))) << bad;
  }
  // A start for another puppet (unknown muscle).
  Json j2 = j;
  j2["strains"]["zygomaticus"] = 0.0;
  WriteJson(tmp.File("init.json"), j2);
  EXPECT_EQ(testing::RunCommand(bin + " --mesh " + tmp.File("target.obj") + " --init " + tmp.File("init.json") +
                                    " --out " + tmp.File("bad.json"),
                                &out),
            2)
      << out;
  EXPECT_NE(out.find("zygomaticus"), std::string::npos) << out;
  EXPECT_FALSE(FileExists(tmp.File("bad.json")));
}

}  // namespace
}  // namespace sinew
