#include "model/lbs.h"

#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"
#include "core/random.h"
#include "model/pose_features.h"

namespace sinew {
namespace {

Eigen::MatrixX3d RandomMesh(int n, Random* random) {
  Eigen::MatrixX3d m(n, 3);
  for (int i = 0; i < n; ++i) {
    m.row(i) << random->Uniform(-70, 70), random->Uniform(-90, 60), random->Uniform(0, 100);
  }
  return m;
}

// Rows on the simplex; each vertex uses a random subset of 1..3 joints (head always allowed).
Eigen::MatrixXd RandomWeights(int n, Random* random) {
  Eigen::MatrixXd w = Eigen::MatrixXd::Zero(n, kNumLbsJoints);
  for (int v = 0; v < n; ++v) {
    double sum = 0.0;
    for (int j = 0; j < kNumLbsJoints; ++j) {
      if (j == 0 || random->Bernoulli(0.5)) {
        w(v, j) = random->Uniform(0.05, 1.0);
        sum += w(v, j);
      }
    }
    w.row(v) /= sum;
  }
  return w;
}

Rigid3d RandomTransform(double angle, double shift_mm, Random* random) {
  const Eigen::Vector3d aa(random->Normal(0, angle), random->Normal(0, angle),
                           random->Normal(0, angle));
  const Eigen::Vector3d t(random->Normal(0, shift_mm), random->Normal(0, shift_mm),
                          random->Normal(0, shift_mm));
  return Rigid3d::FromAxisAngle(aa, t);
}

std::vector<Rigid3d> RandomPose(Random* random) {
  return {Rigid3d(), RandomTransform(0.2, 2.0, random), RandomTransform(0.3, 0.5, random),
          RandomTransform(0.3, 0.5, random)};
}

TEST(Lbs, Nominal) {
  Random random(1);
  const Eigen::MatrixX3d rest = RandomMesh(20, &random);
  const Eigen::MatrixXd w = RandomWeights(20, &random);
  const std::vector<Rigid3d> pose = RandomPose(&random);
  const Eigen::MatrixX3d posed = Skin(rest, w, pose);
  for (int v = 0; v < 20; ++v) {
    Eigen::Vector3d expected = Eigen::Vector3d::Zero();
    for (int j = 0; j < kNumLbsJoints; ++j)
      expected += w(v, j) * (pose[j] * rest.row(v).transpose());
    EXPECT_LT((posed.row(v).transpose() - expected).norm(), 1e-10);
  }
  EXPECT_STREQ(LbsJointName(kLbsEyeRight), "eye_right");
}

TEST(Lbs, RestTransformsGiveRestMeshExactly) {
  Random random(2);
  const Eigen::MatrixX3d rest = RandomMesh(50, &random);
  Eigen::MatrixXd w = RandomWeights(50, &random);
  w.row(0) << 0.1, 0.2, 0.3, 0.4;  // a sum that does not round to exactly 1
  const std::vector<Rigid3d> identity(kNumLbsJoints);
  EXPECT_EQ(Skin(rest, w, identity), rest);
  const Eigen::SparseMatrix<double, Eigen::RowMajor> sparse = w.sparseView();
  EXPECT_EQ(Skin(rest, sparse, identity), rest);
  const std::vector<int> ids = {3, 7, 0, 49};
  const Eigen::MatrixX3d sub = SkinSubset(rest, w, identity, ids);
  for (size_t i = 0; i < ids.size(); ++i) EXPECT_EQ(sub.row(i), rest.row(ids[i]));
  EXPECT_EQ(Unpose(rest, w, identity), rest);
}

TEST(Lbs, SparseAndSubsetMatchDense) {
  Random random(3);
  const Eigen::MatrixX3d rest = RandomMesh(40, &random);
  const Eigen::MatrixXd w = RandomWeights(40, &random);
  const std::vector<Rigid3d> pose = RandomPose(&random);
  const Eigen::MatrixX3d dense = Skin(rest, w, pose);
  const Eigen::SparseMatrix<double, Eigen::RowMajor> sparse = w.sparseView();
  EXPECT_LT((Skin(rest, sparse, pose) - dense).norm(), 1e-10);
  const std::vector<int> ids = {5, 1, 39, 5};
  const Eigen::MatrixX3d sub = SkinSubset(rest, w, pose, ids);
  for (size_t i = 0; i < ids.size(); ++i) EXPECT_LT((sub.row(i) - dense.row(ids[i])).norm(), 1e-10);
}

TEST(Lbs, SkinVertexJetMatchesSkin) {
  using Jet = ceres::Jet<double, 3>;
  Random random(4);
  const Eigen::MatrixX3d rest = RandomMesh(10, &random);
  const Eigen::MatrixXd w = RandomWeights(10, &random);
  const std::vector<Rigid3d> pose = RandomPose(&random);
  const Eigen::MatrixX3d posed = Skin(rest, w, pose);
  std::vector<Eigen::Matrix<Jet, 3, 4>> transforms;
  for (const Rigid3d& t : pose) transforms.push_back(t.Matrix3x4().cast<Jet>());
  for (int v = 0; v < 10; ++v) {
    Eigen::Matrix<Jet, 3, 1> x;
    for (int k = 0; k < 3; ++k) x[k] = Jet(rest(v, k), k);
    const Eigen::Matrix<Jet, 3, 1> out = SkinVertex<Jet>(x, w, v, transforms.data());
    // Value matches; derivative w.r.t. the rest position is the blended matrix A_v.
    Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
    for (int j = 0; j < kNumLbsJoints; ++j) a += w(v, j) * pose[j].rotation;
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(out[k].a, posed(v, k), 1e-10);
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(out[k].v[c], a(k, c), 1e-12);
    }
  }
}

TEST(Lbs, UnposeInvertsSkin) {
  Random random(5);
  const Eigen::MatrixX3d rest = RandomMesh(100, &random);
  const Eigen::MatrixXd w = RandomWeights(100, &random);
  for (int trial = 0; trial < 5; ++trial) {
    const std::vector<Rigid3d> pose = RandomPose(&random);
    const Eigen::MatrixX3d unposed = Unpose(Skin(rest, w, pose), w, pose);
    EXPECT_LT((unposed - rest).cwiseAbs().maxCoeff(), 1e-9);
  }
}

TEST(Lbs, SimplexQpSatisfiesKkt) {
  Random random(6);
  for (int trial = 0; trial < 50; ++trial) {
    Eigen::MatrixXd a(6, 4);
    for (int i = 0; i < a.size(); ++i) a.data()[i] = random.Normal();
    const Eigen::MatrixXd g = a.transpose() * a + 1e-3 * Eigen::MatrixXd::Identity(4, 4);
    Eigen::VectorXd h(4);
    for (int i = 0; i < 4; ++i) h[i] = random.Normal();
    std::vector<bool> allowed = {true, random.Bernoulli(0.7), true, random.Bernoulli(0.7)};
    const Eigen::VectorXd w = SolveSimplexQp(g, h, allowed);
    EXPECT_NEAR(w.sum(), 1.0, 1e-12);
    EXPECT_GE(w.minCoeff(), 0.0);
    // KKT: the gradient 2(G w − h) equals ν on the support and is ≥ ν on allowed zeros.
    const Eigen::VectorXd grad = 2.0 * (g * w - h);
    double nu = 0.0;
    int support = 0;
    for (int j = 0; j < 4; ++j) {
      if (!allowed[j]) {
        EXPECT_EQ(w[j], 0.0);
      }
      if (w[j] > 1e-9) {
        nu += grad[j];
        ++support;
      }
    }
    nu /= support;
    for (int j = 0; j < 4; ++j) {
      if (!allowed[j]) continue;
      if (w[j] > 1e-9) {
        EXPECT_NEAR(grad[j], nu, 1e-8);
      } else {
        EXPECT_GE(grad[j], nu - 1e-8);
      }
    }
  }
}

// Frames posed with known weights; the fit must recover them.
void MakeTrainingFrames(const Eigen::MatrixX3d& rest,
                        const Eigen::MatrixXd& w,
                        int num_frames,
                        double noise_mm,
                        Random* random,
                        std::vector<Eigen::MatrixX3d>* frames,
                        std::vector<std::vector<Rigid3d>>* poses) {
  for (int t = 0; t < num_frames; ++t) {
    poses->push_back(RandomPose(random));
    Eigen::MatrixX3d f = Skin(rest, w, poses->back());
    for (int i = 0; i < f.size(); ++i) f.data()[i] += noise_mm * random->Normal();
    frames->push_back(f);
  }
}

TEST(Lbs, FitRecoversKnownWeights) {
  Random random(7);
  const int n = 300;
  const Eigen::MatrixX3d rest = RandomMesh(n, &random);
  const Eigen::MatrixXd truth = RandomWeights(n, &random);
  std::vector<Eigen::MatrixX3d> frames;
  std::vector<std::vector<Rigid3d>> poses;
  MakeTrainingFrames(rest, truth, 25, 0.0, &random, &frames, &poses);
  // Half of the vertices get an exact candidate mask (their true support), half get all joints.
  LbsCandidateMask mask = LbsCandidateMask::Constant(n, kNumLbsJoints, true);
  for (int v = 0; v < n; v += 2) {
    for (int j = 0; j < kNumLbsJoints; ++j) mask(v, j) = truth(v, j) > 0.0;
  }
  LbsFitOptions options;
  const Eigen::MatrixXd fitted = FitLbsWeights(options, rest, frames, poses, mask);
  ASSERT_EQ(fitted.rows(), n);
  ASSERT_EQ(fitted.cols(), kNumLbsJoints);
  EXPECT_LT((fitted - truth).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_GE(fitted.minCoeff(), 0.0);
  EXPECT_LT((fitted.rowwise().sum().array() - 1.0).abs().maxCoeff(), 1e-12);
  // Threads do not change the result.
  options.num_threads = 1;
  EXPECT_EQ(FitLbsWeights(options, rest, frames, poses, mask), fitted);
  // Reconstruction through the fitted weights.
  EXPECT_LT((Skin(rest, fitted, poses[3]) - frames[3]).cwiseAbs().maxCoeff(), 1e-5);
}

TEST(Lbs, SmoothingReducesRoughnessOfNoisyFit) {
  // A 20 x 20 grid with smoothly varying true weights and noisy frames.
  Random random(8);
  const int side = 20, n = side * side;
  Eigen::MatrixX3d rest(n, 3);
  Eigen::MatrixXd truth(n, kNumLbsJoints);
  for (int i = 0; i < side; ++i) {
    for (int j = 0; j < side; ++j) {
      const int v = i * side + j;
      rest.row(v) << 5.0 * i - 50, 5.0 * j - 50, 20.0;
      const double s = i / (side - 1.0);
      truth.row(v) << 1.0 - s, s * 0.7, s * 0.2, s * 0.1;
    }
  }
  Eigen::MatrixX3i faces(2 * (side - 1) * (side - 1), 3);
  int f = 0;
  for (int i = 0; i + 1 < side; ++i) {
    for (int j = 0; j + 1 < side; ++j) {
      const int v = i * side + j;
      faces.row(f++) << v, v + 1, v + side;
      faces.row(f++) << v + 1, v + side + 1, v + side;
    }
  }
  std::vector<Eigen::MatrixX3d> frames;
  std::vector<std::vector<Rigid3d>> poses;
  MakeTrainingFrames(rest, truth, 20, 0.5, &random, &frames, &poses);
  auto roughness = [&](const Eigen::MatrixXd& w) {
    double e = 0.0;
    for (int r = 0; r < faces.rows(); ++r) {
      for (int k = 0; k < 3; ++k)
        e += (w.row(faces(r, k)) - w.row(faces(r, (k + 1) % 3))).squaredNorm();
    }
    return e;
  };
  LbsFitOptions options;
  const Eigen::MatrixXd plain = FitLbsWeights(options, rest, frames, poses, LbsCandidateMask());
  options.smoothing_weight = 0.05;
  const Eigen::MatrixXd smooth =
      FitLbsWeights(options, rest, frames, poses, LbsCandidateMask(), faces);
  // Smoothing removes most of the noise-induced roughness (truth ≈ 6.2, plain ≈ 8.0, smoothed
  // ≈ 6.4) and brings the weights closer to the truth (error 0.42 → 0.26).
  EXPECT_LT(roughness(smooth) - roughness(truth), 0.5 * (roughness(plain) - roughness(truth)));
  EXPECT_LT((smooth - truth).norm(), 0.75 * (plain - truth).norm());
  EXPECT_GE(smooth.minCoeff(), 0.0);
  EXPECT_LT((smooth.rowwise().sum().array() - 1.0).abs().maxCoeff(), 1e-12);
  options.num_threads = 1;
  EXPECT_EQ(FitLbsWeights(options, rest, frames, poses, LbsCandidateMask(), faces), smooth);
}

TEST(Lbs, BadInputsThrow) {
  Random random(9);
  const Eigen::MatrixX3d rest = RandomMesh(10, &random);
  const Eigen::MatrixXd w = RandomWeights(10, &random);
  const std::vector<Rigid3d> pose = RandomPose(&random);
  EXPECT_THROW(Skin(rest, w.topRows(9), pose), InputError);
  EXPECT_THROW(Skin(rest, w, std::vector<Rigid3d>(3)), InputError);
  EXPECT_THROW(SkinSubset(rest, w, pose, {0, 10}), InputError);
  // Two joints rotating by ±90° blended 50/50 about the same axis: A_v is singular.
  Eigen::MatrixXd half = Eigen::MatrixXd::Zero(10, 4);
  half.col(1).setConstant(0.5);
  half.col(2).setConstant(0.5);
  std::vector<Rigid3d> opposed(4);
  opposed[1] = Rigid3d::FromAxisAngle(Eigen::Vector3d(M_PI, 0, 0), Eigen::Vector3d::Zero());
  EXPECT_THROW(Unpose(rest, half, opposed), InputError);

  std::vector<Eigen::MatrixX3d> frames;
  std::vector<std::vector<Rigid3d>> poses;
  MakeTrainingFrames(rest, w, 3, 0.0, &random, &frames, &poses);
  LbsFitOptions options;
  EXPECT_THROW(FitLbsWeights(options, rest, {}, {}, LbsCandidateMask()), InputError);
  EXPECT_THROW(FitLbsWeights(options, rest, frames, {poses[0]}, LbsCandidateMask()), InputError);
  LbsCandidateMask none = LbsCandidateMask::Constant(10, 4, true);
  none.row(4).setConstant(false);
  EXPECT_THROW(FitLbsWeights(options, rest, frames, poses, none), InputError);
  EXPECT_THROW(FitLbsWeights(options, rest, frames, poses, LbsCandidateMask::Constant(9, 4, true)),
               InputError);
  std::vector<Eigen::MatrixX3d> nan_frames = frames;
  nan_frames[1](2, 1) = std::nan("");
  EXPECT_THROW(FitLbsWeights(options, rest, nan_frames, poses, LbsCandidateMask()), InputError);
  options.smoothing_weight = 1.0;  // smoothing without faces
  EXPECT_THROW(FitLbsWeights(options, rest, frames, poses, LbsCandidateMask()), InputError);
  options.frame_stride = 0;
  EXPECT_THROW(options.Check(), InputError);
}

TEST(PoseFeatures, RestPoseGivesZeroCorrectives) {
  Random random(10);
  const PoseFeatureVector rest = IdentityPoseFeatures();
  const double zero2[2] = {0.0, 0.0};
  const double zero6[6] = {0, 0, 0, 0, 0, 0};
  PoseFeatureVector f;
  PoseFeaturesFromPose(zero2, zero2, zero6, f.data());
  EXPECT_EQ(f, rest);
  Eigen::MatrixXd p(3 * 25, kNumPoseFeatures);
  for (int i = 0; i < p.size(); ++i) p.data()[i] = random.Normal();
  EXPECT_EQ(PoseBlendshapeOffsets(p, f.data(), rest).norm(), 0.0);
  EXPECT_EQ(PoseBlendshapeOffsets(p, f.data(), rest, {3, 9}).norm(), 0.0);
  // A non-identity rest pose θ*: its own features give zero too.
  const Rigid3d el = RandomTransform(0.1, 0, &random), er = RandomTransform(0.1, 0, &random),
                jaw = RandomTransform(0.1, 1.0, &random);
  const PoseFeatureVector rest2 = PoseFeaturesFromRigid(el, er, jaw);
  EXPECT_EQ(PoseBlendshapeOffsets(p, rest2.data(), rest2).norm(), 0.0);
}

TEST(PoseFeatures, LayoutAndOffsets) {
  Random random(11);
  const Rigid3d el = RandomTransform(0.3, 0, &random), er = RandomTransform(0.3, 0, &random),
                jaw = RandomTransform(0.3, 2.0, &random);
  const PoseFeatureVector f = PoseFeaturesFromRigid(el, er, jaw);
  EXPECT_EQ(f[kPoseFeatureEyeLeft + 1], el.rotation(0, 1));
  EXPECT_EQ(f[kPoseFeatureEyeRight + 5], er.rotation(1, 2));
  EXPECT_EQ(f[kPoseFeatureJaw + 4 * 2 + 1], jaw.rotation(2, 1));
  EXPECT_EQ(f[kPoseFeatureJaw + 4 * 1 + 3], jaw.translation[1]);
  Eigen::MatrixXd p(3 * 6, kNumPoseFeatures);
  for (int i = 0; i < p.size(); ++i) p.data()[i] = random.Normal();
  const Eigen::VectorXd full = PoseBlendshapeOffsets(p, f.data(), IdentityPoseFeatures());
  EXPECT_LT((full - p * (f - IdentityPoseFeatures())).norm(), 1e-12);
  const Eigen::VectorXd sub = PoseBlendshapeOffsets(p, f.data(), IdentityPoseFeatures(), {4, 1});
  EXPECT_LT((sub.segment<3>(0) - full.segment<3>(12)).norm(), 1e-12);
  EXPECT_LT((sub.segment<3>(3) - full.segment<3>(3)).norm(), 1e-12);
  EXPECT_THROW(PoseBlendshapeOffsets(Eigen::MatrixXd(6, 29), f.data(), IdentityPoseFeatures()),
               InputError);
}

TEST(PoseFeatures, JetMatchesDouble) {
  using Jet = ceres::Jet<double, 10>;
  Random random(12);
  double pose[10];
  for (double& v : pose) v = random.Normal(0, 0.2);
  Jet pose_jet[10];
  for (int k = 0; k < 10; ++k) pose_jet[k] = Jet(pose[k], k);
  PoseFeatureVector f;
  PoseFeaturesFromPose(pose, pose + 2, pose + 4, f.data());
  Jet fj[kNumPoseFeatures];
  PoseFeaturesFromPose(pose_jet, pose_jet + 2, pose_jet + 4, fj);
  for (int k = 0; k < kNumPoseFeatures; ++k) EXPECT_NEAR(fj[k].a, f[k], 1e-14);
  // d(jaw translation entry)/d(jaw6 translation) = 1.
  EXPECT_EQ(fj[kPoseFeatureJaw + 3].v[7], 1.0);
  Eigen::MatrixXd p(3 * 4, kNumPoseFeatures);
  for (int i = 0; i < p.size(); ++i) p.data()[i] = random.Normal();
  const Eigen::VectorXd bp = PoseBlendshapeOffsets(p, f.data(), IdentityPoseFeatures());
  const auto bpj = PoseBlendshapeOffsets(p, fj, IdentityPoseFeatures());
  for (int i = 0; i < bp.size(); ++i) EXPECT_NEAR(bpj[i].a, bp[i], 1e-12);
}

}  // namespace
}  // namespace sinew
