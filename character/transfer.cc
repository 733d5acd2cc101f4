#include "character/transfer.h"

#include <chrono>
#include <cstdio>

#include "core/error.h"
#include "core/file.h"
#include "core/mesh.h"
#include "core/parallel.h"
#include "export/curves.h"
#include "model/actor.h"
#include "model/dataset.h"

namespace sinew {
namespace {
using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
}  // namespace

PuppetBatchEvaluator::PuppetBatchEvaluator(const Puppet& puppet) : puppet_(puppet) {
  const int n = puppet.num_vertices(), s = puppet.num_strains();
  // [T | P | E]: the neutral as the first column (its coefficient is 1), so one product gives the
  // unposed mesh.
  basis_.resize(3 * n, 1 + kNumPoseFeatures + s);
  neutral_.resize(3 * n);
  for (int v = 0; v < n; ++v) neutral_.segment<3>(3 * v) = puppet.neutral.row(v).transpose().cast<float>();
  basis_.col(0) = neutral_;
  basis_.middleCols(1, kNumPoseFeatures) = puppet.pose_correctives.cast<float>();
  if (s > 0) basis_.rightCols(s) = puppet.strain_basis.cast<float>();
  weights_ = puppet.lbs_weights.cast<float>();
  head_only_.resize(n);
  for (int v = 0; v < n; ++v) head_only_[v] = puppet.lbs_weights(v, 0) == 1.0;
}

void PuppetBatchEvaluator::Evaluate(const SolveAnimation& animation, int first, int count, float* out,
                                    int threads) const {
  const int n = num_vertices(), s = puppet_.num_strains();
  if (animation.gamma.cols() != s || first < 0 || first + count > animation.num_frames()) {
    SINEW_THROW_INPUT() << "transfer: frames [" << first << ", " << first + count << ") of an animation of "
                        << animation.num_frames() << " frames with " << animation.gamma.cols()
                        << " strains (the puppet has " << s << ")";
  }
  // Coefficients and joint transforms per frame.
  Eigen::MatrixXf coeffs(1 + kNumPoseFeatures + s, count);
  coeffs.row(0).setOnes();
  std::vector<Eigen::Matrix<float, 3, 4>> joints(size_t(count) * kNumJoints);
  const PoseFeatureVector identity = IdentityPoseFeatures();
  for (int f = 0; f < count; ++f) {
    const PoseParameters& theta = animation.theta[first + f];
    const Eigen::VectorXd gamma = animation.gamma.row(first + f).transpose();
    const PoseEvaluation pe = puppet_.EvaluatePose(theta, false);
    coeffs.col(f).segment(1, kNumPoseFeatures) = (pe.features - identity).cast<float>();
    if (s > 0) {
      const Eigen::VectorXd g = puppet_.strain_mapping == StrainMapping::kAutoencoder ? puppet_.ProjectStrains(gamma, theta) : gamma;
      coeffs.col(f).tail(s) = g.cast<float>();
    }
    for (int j = 0; j < kNumJoints; ++j) {
      Eigen::Matrix<float, 3, 4>& m = joints[size_t(f) * kNumJoints + j];
      m.leftCols<3>() = (pe.joint_from_rest[j].rotation - Eigen::Matrix3d::Identity()).cast<float>();
      m.col(3) = pe.joint_from_rest[j].translation.cast<float>();
    }
  }
  // Row blocks of whole vertices: the product straight into the output (column f of the 3N x B
  // result is frame f), then the skinning in place.
  Eigen::Map<Eigen::MatrixXf> X(out, 3 * n, count);
  // Blocks of kBlockVertices, so that a block's result is still in cache when it is skinned.
  constexpr int kBlockVertices = 512;
  const int workers = threads > 0 ? threads : DefaultThreadCount();
  const int blocks = (n + kBlockVertices - 1) / kBlockVertices;
  ParallelFor(0, blocks, workers, [&](int b) {
    const int v0 = b * kBlockVertices, v1 = std::min(n, v0 + kBlockVertices);
    auto rows = X.middleRows(3 * v0, 3 * (v1 - v0));
    rows.noalias() = basis_.middleRows(3 * v0, 3 * (v1 - v0)) * coeffs;
    for (int f = 0; f < count; ++f) {
      const Eigen::Matrix<float, 3, 4>* jt = &joints[size_t(f) * kNumJoints];
      for (int v = v0; v < v1; ++v) {
        if (head_only_[v]) continue;
        float* p = out + (size_t(f) * n + v) * 3;
        const Eigen::Vector3f x(p[0], p[1], p[2]);
        Eigen::Vector3f y = x;
        for (int j = 0; j < kNumJoints; ++j) {
          const float w = weights_(v, j);
          if (w != 0.0f) y += w * (jt[j].leftCols<3>() * x + jt[j].col(3));
        }
        p[0] = y[0];
        p[1] = y[1];
        p[2] = y[2];
      }
    }
  });
}

void TransferOptions::Check() const {
  if (character_dir.empty()) SINEW_THROW_INPUT() << "--character: a character build directory is required";
  if (curves_path.empty()) SINEW_THROW_INPUT() << "--curves: the actor's curves.json or solve folder is required";
  if (out_dir.empty()) SINEW_THROW_INPUT() << "--out: an output directory is required";
  if (obj_every < 0) SINEW_THROW_INPUT() << "--obj-every: expected >= 0, got " << obj_every;
  if (batch_frames < 1) SINEW_THROW_INPUT() << "--batch-frames: expected >= 1, got " << batch_frames;
  if (threads < 0) SINEW_THROW_INPUT() << "--threads: expected >= 0, got " << threads;
}

TransferSummary RunTransfer(const TransferOptions& options) {
  options.Check();
  const auto start = Clock::now();
  const std::string puppet_dir = JoinPath(options.character_dir, "puppet");
  if (!FileExists(JoinPath(puppet_dir, "puppet.json"))) {
    SINEW_THROW_INPUT() << options.character_dir << ": no puppet/puppet.json (expected a `sinew character build` output)";
  }
  const Puppet puppet = ReadPuppet(puppet_dir);
  const std::string curves_path =
      IsDirectory(options.curves_path) ? JoinPath(options.curves_path, "curves.json") : options.curves_path;
  if (!FileExists(curves_path)) SINEW_THROW_INPUT() << curves_path << ": missing (the actor's solve curves)";
  Curves curves = ReadCurvesJson(curves_path);
  const SolveAnimation animation = SolveAnimationFromCurves(puppet, curves, curves_path);
  std::vector<RigidPart> parts;
  const std::string actor_dir = JoinPath(options.character_dir, "actor");
  if (options.write_gltf && FileExists(JoinPath(actor_dir, "actor.json"))) parts = ReadActor(actor_dir).parts;

  const PuppetBatchEvaluator evaluator(puppet);
  TransferSummary summary;
  summary.frames = animation.num_frames();
  summary.vertices = puppet.num_vertices();
  ClipMeshes meshes;
  meshes.num_frames = summary.frames;
  meshes.num_vertices = summary.vertices;
  meshes.data.resize(size_t(summary.frames) * summary.vertices * 3);
  const auto evaluate_start = Clock::now();
  for (int f0 = 0; f0 < summary.frames; f0 += options.batch_frames) {
    const int count = std::min(options.batch_frames, summary.frames - f0);
    evaluator.Evaluate(animation, f0, count, meshes.data.data() + size_t(f0) * summary.vertices * 3, options.threads);
  }
  summary.evaluate_seconds = SecondsSince(evaluate_start);

  StagedDirectory out(options.out_dir);
  curves.provenance["transfer"] = {{"character_puppet_hash", puppet.content_hash}, {"actor_curves", curves_path}};
  WriteCurvesJson(JoinPath(out.path(), "curves.json"), curves);
  if (options.write_meshes) WriteClipMeshes(JoinPath(out.path(), "meshes.npy"), meshes);
  if (options.write_gltf) {
    WriteGltf(JoinPath(out.path(), "animation.glb"), puppet, parts, animation, GltfExportOptions(), curves.provenance);
  }
  if (options.obj_every > 0) {
    MakeDirectories(JoinPath(out.path(), "meshes"));
    TriMesh m;
    m.faces = puppet.faces;
    for (int f = 0; f < summary.frames; f += options.obj_every) {
      m.vertices = meshes.Frame(f);
      char name[32];
      std::snprintf(name, sizeof(name), "%06d.obj", animation.first_frame + f);
      WriteMesh(JoinPath(out.path(), "meshes", name), m);
    }
  }
  out.Commit();
  summary.seconds = SecondsSince(start);
  return summary;
}

}  // namespace sinew
