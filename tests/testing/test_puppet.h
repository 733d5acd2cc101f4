#pragma once
// A small random puppet for model and solver tests (header-only: those test binaries link
// sinew_model, the shared testing library does not).

#include "core/random.h"
#include "model/puppet.h"

namespace sinew::testing {

// A small puppet with random (but plausible-scale) blocks, a random AE per partition and a
// jaw RBF whose χ(0) is not 0, so the rest shift is exercised.
inline Puppet MakeTestPuppet(int N = 30, int lower = 4, int upper = 3, uint64_t seed = 3) {
  Random rng(seed);
  Puppet p;
  p.neutral.resize(N, 3);
  for (int v = 0; v < N; ++v) p.neutral.row(v) << rng.Uniform(-50, 50), rng.Uniform(-60, 40), rng.Uniform(40, 80);
  p.faces.resize(N - 2, 3);
  for (int f = 0; f < N - 2; ++f) p.faces.row(f) << f, f + 1, f + 2;
  for (int v = 0; v < N; ++v) p.face_mask.push_back(v);
  for (int i = 0; i < lower + upper; ++i) {
    PuppetMuscle m;
    m.name = "m" + std::to_string(i);
    m.region = i < lower ? MuscleRegion::kLower : MuscleRegion::kUpper;
    p.muscles.push_back(m);
  }
  const int S = lower + upper;
  // Interleave regions so the scatter back into muscle order is tested.
  std::swap(p.muscles[1], p.muscles[S - 1]);
  p.joint_rest_positions = {Eigen::Vector3d::Zero(), Eigen::Vector3d(0, -20, -60),
                            Eigen::Vector3d(32, 30, 40), Eigen::Vector3d(-32, 30, 40)};
  p.jaw_controls = {{"open", -0.1, 1.0}, {"lateral", -1, 1}, {"protrusion", -1, 1}};
  p.training_ranges.strain_min = Eigen::VectorXd::Constant(S, -0.3);
  p.training_ranges.strain_max = Eigen::VectorXd::Constant(S, 0.3);
  p.lbs_weights.resize(N, 4);
  for (int v = 0; v < N; ++v) {
    Eigen::Vector4d w(rng.Uniform(0.1, 1), rng.Uniform(0, 1), v % 3 == 0 ? rng.Uniform(0, 1) : 0.0,
                      v % 5 == 0 ? rng.Uniform(0, 1) : 0.0);
    p.lbs_weights.row(v) = (w / w.sum()).transpose();
  }
  p.pose_correctives.resize(3 * N, kNumPoseFeatures);
  p.strain_basis.resize(3 * N, S);
  for (int i = 0; i < 3 * N; ++i) {
    for (int k = 0; k < kNumPoseFeatures; ++k) p.pose_correctives(i, k) = rng.Normal(0, 2.0);
    for (int k = 0; k < S; ++k) p.strain_basis(i, k) = rng.Normal(0, 5.0);
  }
  p.ae_lower = StrainAutoencoder::Initialize(AutoencoderLayout(), lower, 3, seed + 1);
  p.ae_upper = StrainAutoencoder::Initialize(AutoencoderLayout(), upper, 4, seed + 2);
  const int M = 6;
  Eigen::MatrixX3d centres(M, 3);
  Eigen::VectorXd sigmas(M);
  Eigen::MatrixXd weights(M, 6);
  for (int i = 0; i < M; ++i) {
    centres.row(i) << rng.Uniform(0, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1);
    sigmas[i] = rng.Uniform(0.5, 2.0);
    weights.row(i) << rng.Normal(0, 0.2), rng.Normal(0, 0.05), rng.Normal(0, 0.05), rng.Normal(0, 1),
        rng.Normal(0, 1), rng.Normal(0, 2);
  }
  p.jaw_rbf = JawRbf(centres, sigmas, weights, Eigen::Vector3d(1.1, 2, 2));
  p.prior.mean = Eigen::VectorXd::Random(3 * N);
  p.prior.basis = Eigen::MatrixXd::Random(3 * N, 4);
  p.prior.variances = Eigen::Vector4d(4, 3, 2, 1);
  p.facs_shapes = Eigen::MatrixXd::Random(3 * N, 5);
  return p;
}

inline PoseParameters RandomTheta(Random* rng) {
  PoseParameters t;
  t << rng->Uniform(0, 1), rng->Uniform(-1, 1), rng->Uniform(-1, 1), rng->Uniform(-0.5, 0.5),
      rng->Uniform(-0.4, 0.3), rng->Uniform(-0.5, 0.5), rng->Uniform(-0.4, 0.3);
  return t;
}

inline Eigen::VectorXd RandomGamma(int S, Random* rng) {
  Eigen::VectorXd g(S);
  for (int i = 0; i < S; ++i) g[i] = rng->Normal(0, 0.15);
  return g;
}

}  // namespace sinew::testing
