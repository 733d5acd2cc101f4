#pragma once
// Deformation transfer (Sumner & Popović 2004), the baseline of actor-to-character transfer
// (issue 25, docs/character.md): the actor's per-triangle deformation gradients applied to the
// character's neutral, with the two meshes sharing a topology.
//
// Per triangle (i, j, k) a fourth vertex v4 = v1 + (e1 × e2) / sqrt(|e1 × e2|) along the normal
// makes the frame V = [e1, e2, v4 − v1] invertible; the actor's gradient is S = Ṽ V⁻¹ (deformed
// against rest). The character's deformed vertices x (and one free fourth vertex per triangle)
// minimise Σ_t a_t ‖X̃_t W_t⁻¹ − S_t‖²_F (W_t the character's rest frame, a_t its area) plus
// anchor_weight · Σ_a ‖x_a − (c_a + d_a)‖², d_a the actor's displacement at the anchor vertices,
// which fix the translation. The system separates by coordinate; its normal matrix is the same
// for every frame and every coordinate: factored once (Eigen SimplicialLDLT), solved per frame.

#include <Eigen/Core>
#include <Eigen/SparseCholesky>
#include <memory>
#include <vector>

#include "core/mesh.h"

namespace sinew {

struct DeformationTransferOptions {
  // Vertices whose displacement is the actor's (the translation); empty: the highest vertex (+Y).
  std::vector<int> anchors;
  // Weight of the anchor rows relative to the mean triangle area (mm²).
  double anchor_weight = 1.0;
  void Check() const;  // throws InputError naming the bad field
};

class DeformationTransfer {
 public:
  // actor_rest, character_rest: N x 3 with `faces` (#F x 3). Degenerate triangles (zero area on
  // either mesh) take no part. Throws InputError on mismatched sizes or a singular system.
  DeformationTransfer(const Eigen::MatrixX3d& actor_rest,
                      const Eigen::MatrixX3d& character_rest,
                      const FaceMatrix& faces,
                      const DeformationTransferOptions& options = DeformationTransferOptions());
  ~DeformationTransfer();

  // The character's mesh for a deformed actor mesh (N x 3).
  Eigen::MatrixX3d Transfer(const Eigen::MatrixX3d& actor_deformed) const;
  int num_vertices() const { return int(actor_rest_.rows()); }

 private:
  struct Solver;
  Eigen::MatrixX3d actor_rest_, character_rest_;
  FaceMatrix faces_;
  std::vector<int> triangles_;            // used triangles
  std::vector<Eigen::Matrix3d> actor_inverse_;  // V⁻¹ of the actor's rest frames
  std::vector<int> anchors_;
  double anchor_sqrt_weight_ = 1.0;
  std::unique_ptr<Solver> solver_;
};

}  // namespace sinew
