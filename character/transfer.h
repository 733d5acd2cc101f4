#pragma once
// `sinew transfer` (issue 25, docs/character.md): an actor's solve onto a character puppet built by
// `sinew character build`. Both puppets share the strain space (muscle names, jaw controls, eye
// angles), so the actor's curves drive the character unchanged: M_c(θ_t, γ_t) per frame.
//
// The per-frame work is the character's forward evaluation, run in batches of frames as one
// float32 product of the stacked basis [P | E] (3N x (30 + S)) with the frames' coefficients
// [R(θ) − R(θ*); AE'(γ, θ) or γ] ((30 + S) x B), by row blocks on the threads, each block then
// skinned in place.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "export/gltf.h"
#include "model/puppet.h"

namespace sinew {

// Batched M(θ, γ) of a puppet on the full mesh, float32 (the puppet's strain mapping).
class PuppetBatchEvaluator {
 public:
  explicit PuppetBatchEvaluator(const Puppet& puppet);
  // Frames [first, first + count) of `animation` into `out` (count x N x 3 floats, C order).
  // Throws InputError when the animation's strains do not match the puppet.
  void Evaluate(const SolveAnimation& animation, int first, int count, float* out, int threads) const;
  int num_vertices() const { return int(neutral_.size() / 3); }

 private:
  const Puppet& puppet_;
  Eigen::MatrixXf basis_;   // 3N x (30 + S)
  Eigen::VectorXf neutral_;  // 3N
  Eigen::MatrixXf weights_;  // N x 4
  std::vector<char> head_only_;
};

struct TransferOptions {
  std::string character_dir;  // a `sinew character build` output (puppet/, actor/)
  std::string curves_path;    // the actor's curves.json, or a solve folder holding it
  std::string out_dir;        // receives curves.json, meshes.npy, animation.glb, meshes/ (OBJ)
  bool write_meshes = true;   // meshes.npy (F x N x 3 float32)
  bool write_gltf = true;     // animation.glb with the character's teeth and eyes
  int obj_every = 0;          // every k-th frame as meshes/%06d.obj (0: none)
  int batch_frames = 64;
  int threads = 0;
  void Check() const;  // throws InputError naming the bad field
};

struct TransferSummary {
  int frames = 0, vertices = 0;
  double evaluate_seconds = 0, seconds = 0;
  double fps() const { return evaluate_seconds > 0 ? frames / evaluate_seconds : 0; }
};

TransferSummary RunTransfer(const TransferOptions& options);

}  // namespace sinew
