// Actor-to-character transfer (issue 25, docs/benchmarks.md "Character transfer").
//
//   character_bench --puppet DIR [--vertices N] [--frames F] [--batch B] [--threads T]
//                   [--pair DIR --build DIR [--max-frames K]]
//
// Speed: `sinew transfer`'s per-frame work, the character puppet's forward evaluation
// (PuppetBatchEvaluator), at N vertices (default 85,000, paper scale) for F frames (default 1,000)
// in batches of B. The cost depends on the puppet's sizes only (N, S = its strains, the 30 pose
// correctives, 4 joints), so the paper-scale puppet is the trained puppet DIR tiled to N vertices:
// vertex v takes the rows (LBS weights, correctives, strain basis) of vertex v mod n and the
// neutral of a synthetic face of N vertices; the frames are θ, γ drawn within its training ranges.
// It also checks the batch against Puppet::EvaluateMesh on the untiled puppet (max difference).
//
// Accuracy (with --pair and --build): `sinew character eval` on a `sinew synth character` output
// (PAIR/actor/puppet or --actor-puppet, PAIR/character, PAIR/holdout) and a character build.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "character/evaluate.h"
#include "character/transfer.h"
#include "core/file.h"
#include "core/random.h"
#include "model/puppet.h"
#include "synth/synth_face.h"

namespace sinew {
namespace {

double Seconds(std::chrono::steady_clock::time_point a) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count();
}

SolveAnimation RandomAnimation(const Puppet& p, int frames, uint64_t seed) {
  Random rng(seed);
  SolveAnimation a;
  a.theta.resize(frames);
  a.gamma.resize(frames, p.num_strains());
  const TrainingRanges& r = p.training_ranges;
  for (int f = 0; f < frames; ++f) {
    PoseParameters& t = a.theta[f];
    for (int k = 0; k < 3; ++k) t[k] = rng.Uniform(r.jaw_controls_min[k], r.jaw_controls_max[k]);
    for (int k = 0; k < 4; ++k) t[3 + k] = rng.Uniform(r.eye_min[k], r.eye_max[k]);
    for (int s = 0; s < p.num_strains(); ++s) a.gamma(f, s) = rng.Uniform(r.strain_min[s], r.strain_max[s]);
  }
  return a;
}

int Main(int argc, char** argv) {
  std::string puppet_dir, pair_dir, build_dir, actor_puppet;
  int vertices = 85000, frames = 1000, batch = 64, threads = 0, max_frames = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&] { return std::string(i + 1 < argc ? argv[++i] : ""); };
    if (a == "--puppet") puppet_dir = next();
    else if (a == "--vertices") vertices = std::atoi(next().c_str());
    else if (a == "--frames") frames = std::atoi(next().c_str());
    else if (a == "--batch") batch = std::atoi(next().c_str());
    else if (a == "--threads") threads = std::atoi(next().c_str());
    else if (a == "--pair") pair_dir = next();
    else if (a == "--build") build_dir = next();
    else if (a == "--actor-puppet") actor_puppet = next();
    else if (a == "--max-frames") max_frames = std::atoi(next().c_str());
    else {
      std::fprintf(stderr, "character_bench: unknown option %s\n", a.c_str());
      return 2;
    }
  }
  if (puppet_dir.empty()) {
    std::fprintf(stderr, "character_bench: --puppet DIR is required\n");
    return 2;
  }
  const Puppet small = ReadPuppet(puppet_dir);
  // Correctness of the batch on the puppet itself.
  {
    const SolveAnimation a = RandomAnimation(small, 16, 7);
    const PuppetBatchEvaluator ev(small);
    std::vector<float> out(size_t(16) * small.num_vertices() * 3);
    ev.Evaluate(a, 0, 16, out.data(), threads);
    double worst = 0;
    for (int f = 0; f < 16; ++f) {
      const Eigen::MatrixX3d ref =
          small.EvaluateMesh(a.theta[f], a.gamma.row(f).transpose(), nullptr, small.strain_mapping);
      for (int v = 0; v < ref.rows(); ++v)
        for (int c = 0; c < 3; ++c)
          worst = std::max(worst, std::abs(ref(v, c) - out[(size_t(f) * ref.rows() + v) * 3 + c]));
    }
    std::printf("batch vs EvaluateMesh on %s (%d vertices): max difference %.2e mm\n", puppet_dir.c_str(),
                small.num_vertices(), worst);
  }
  // The paper-scale puppet.
  synth::SynthFaceOptions fo;
  fo.vertices = vertices;
  const synth::SynthFace face(fo);
  Puppet big = small;
  const int N = face.actor().num_vertices(), n = small.num_vertices(), S = small.num_strains();
  big.neutral = face.actor().neutral.vertices;
  big.faces = face.actor().neutral.faces;
  big.face_mask.clear();
  big.lbs_weights.resize(N, kNumJoints);
  big.pose_correctives.resize(3 * N, kNumPoseFeatures);
  big.strain_basis.resize(3 * N, S);
  for (int v = 0; v < N; ++v) {
    const int u = v % n;
    big.lbs_weights.row(v) = small.lbs_weights.row(u);
    big.pose_correctives.middleRows<3>(3 * v) = small.pose_correctives.middleRows<3>(3 * u);
    big.strain_basis.middleRows<3>(3 * v) = small.strain_basis.middleRows<3>(3 * u);
  }
  const SolveAnimation anim = RandomAnimation(small, frames, 11);
  const auto build_start = std::chrono::steady_clock::now();
  const PuppetBatchEvaluator ev(big);
  const double setup_s = Seconds(build_start);
  std::vector<float> out(size_t(batch) * N * 3);
  ev.Evaluate(anim, 0, std::min(batch, frames), out.data(), threads);  // warm up
  const auto start = std::chrono::steady_clock::now();
  for (int f0 = 0; f0 < frames; f0 += batch) {
    const int count = std::min(batch, frames - f0);
    ev.Evaluate(anim, f0, count, out.data(), threads);
  }
  const double s = Seconds(start);
  std::printf("transfer at %d vertices, %d strains: %d frames in %.3f s = %.0f frames/s (batch %d, threads %d; "
              "setup %.2f s)\n",
              N, S, frames, s, frames / s, batch, threads, setup_s);

  if (!pair_dir.empty() && !build_dir.empty()) {
    CharacterEvalOptions o;
    o.actor_puppet_dir = actor_puppet.empty() ? JoinPath(pair_dir, "puppet") : actor_puppet;
    o.character_dir = build_dir;
    o.character_package = JoinPath(pair_dir, "character");
    o.holdout_dir = JoinPath(pair_dir, "holdout");
    o.max_frames = max_frames;
    o.threads = threads;
    const CharacterEvalSummary e = EvaluateCharacterTransfer(o);
    std::printf("accuracy on %d held-out frames (%d face, %d mouth vertices), actor fit %.3f mm:\n", e.frames,
                e.face_vertices, e.mouth_vertices, e.fit_mean_mm);
    for (const auto& [name, t] : {std::pair<const char*, TransferErrors>{"sinew", e.sinew},
                                  {"deformation transfer", e.deformation_transfer}}) {
      std::printf("  %-22s mean %.3f  max %.3f  mouth mean %.3f  mouth max %.3f mm\n", name, t.mean_mm, t.max_mm,
                  t.mouth_mean_mm, t.mouth_max_mm);
    }
    std::printf("  ratio (mean) %.3f\n", e.sinew.mean_mm / std::max(e.deformation_transfer.mean_mm, 1e-12));
  }
  return 0;
}

}  // namespace
}  // namespace sinew

int main(int argc, char** argv) { return sinew::Main(argc, argv); }
