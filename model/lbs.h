#pragma once
// Linear blend skinning W(T_P, J, θ, 𝒲) (§5, [Loper et al. 2015]) over the joints
// {head, jaw, eye_left, eye_right}, in head space, and LBS weight fitting (§6, DESIGN §5.4 step 1).
//
// Every joint transform is joint_from_rest: a rigid motion of rest-pose head-space points,
// x' = R_j x + t_j (identity at the rest pose; the head joint is the identity in head space).
// A vertex with weights w (#J, on the simplex) is skinned as
//
//   x' = x + Σ_j w_j ((R_j − I) x + t_j)        (= Σ_j w_j (R_j x + t_j) since Σ_j w_j = 1)
//
// The displacement form makes rest transforms reproduce the rest mesh bit-exactly whatever the
// rounding of the weights' sum, and gives a vertex whose weights sum to less than 1 the missing
// share on the rest (head) frame.

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <vector>

#include "core/rigid.h"

namespace sinew {

// Joint order of LBS weight columns and transform vectors.
constexpr int kLbsHead = 0;
constexpr int kLbsJaw = 1;
constexpr int kLbsEyeLeft = 2;
constexpr int kLbsEyeRight = 3;
constexpr int kNumLbsJoints = 4;
// "head", "jaw", "eye_left", "eye_right".
const char* LbsJointName(int joint);

// rest #V x 3, weights #V x J, joint_from_rest J. Returns the posed #V x 3.
// Throws InputError on mismatched sizes.
Eigen::MatrixX3d Skin(const Eigen::MatrixX3d& rest,
                      const Eigen::MatrixXd& weights,
                      const std::vector<Rigid3d>& joint_from_rest);
Eigen::MatrixX3d Skin(const Eigen::MatrixX3d& rest,
                      const Eigen::SparseMatrix<double, Eigen::RowMajor>& weights,
                      const std::vector<Rigid3d>& joint_from_rest);
// Only the vertices `vertex_ids` (indices into rest/weights rows); returns |ids| x 3.
Eigen::MatrixX3d SkinSubset(const Eigen::MatrixX3d& rest,
                            const Eigen::MatrixXd& weights,
                            const std::vector<Rigid3d>& joint_from_rest,
                            const std::vector<int>& vertex_ids);

// Inverse LBS per vertex: x = A_v⁻¹ (x' − b_v) with A_v = I + Σ_j w_j (R_j − I), b_v = Σ_j w_j t_j.
// posed #V x 3. Throws InputError if a blended A_v is singular.
Eigen::MatrixX3d Unpose(const Eigen::MatrixX3d& posed,
                        const Eigen::MatrixXd& weights,
                        const std::vector<Rigid3d>& joint_from_rest);

// One vertex, any scalar type (ceres::Jet for Jacobians w.r.t. the transforms or the position).
// joint_from_rest: J matrices [R | t]; weights: row `vertex` of a #V x J matrix.
template <typename T>
Eigen::Matrix<T, 3, 1> SkinVertex(const Eigen::Matrix<T, 3, 1>& rest_vertex,
                                  const Eigen::MatrixXd& weights,
                                  int vertex,
                                  const Eigen::Matrix<T, 3, 4>* joint_from_rest) {
  Eigen::Matrix<T, 3, 1> out = rest_vertex;
  for (int j = 0; j < weights.cols(); ++j) {
    const double w = weights(vertex, j);
    if (w == 0.0) continue;
    const Eigen::Matrix<T, 3, 4>& m = joint_from_rest[j];
    out += w * (m.template leftCols<3>() * rest_vertex + m.col(3) - rest_vertex);
  }
  return out;
}

struct LbsFitOptions {
  // Tikhonov term ridge × (trace(G_v) / J) × ‖w‖² on each vertex's normal matrix G_v, so a vertex
  // the training frames never move (or two joints that always move together) still gets a unique
  // answer (the weight is spread evenly over the indistinguishable joints).
  double ridge = 1e-9;
  // Optional mesh-Laplacian smoothing: adds smoothing_weight × ḡ × Σ_(u,v)∈edges ‖w_u − w_v‖²,
  // ḡ = mean over vertices of trace(G_v) / J, minimised by `smoothing_iterations` damped Jacobi
  // sweeps (each vertex re-solved against its neighbours' previous weights and averaged with its
  // own previous weights, so the result does not depend on the thread count). 0: off (faces are
  // then not needed).
  double smoothing_weight = 0.0;
  int smoothing_iterations = 20;
  // Use every frame_stride-th frame (1: all).
  int frame_stride = 1;
  // Threads (0: all cores). The result does not depend on it.
  int num_threads = 0;

  void Check() const;  // Throws InputError naming the bad field.
};

// #V x J, true where joint j may influence vertex v; an empty mask allows every joint.
using LbsCandidateMask = Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic>;

// Per-vertex weights minimising Σ_t ‖v_t − LBS(x, θ_t)‖² on the simplex (w ≥ 0, Σ w = 1, zero
// outside the candidates). frames: F posed #V x 3 meshes; joint_from_rest_per_frame: F vectors
// of J transforms; faces #F x 3 (only for smoothing). Each vertex is a small convex QP solved
// exactly by enumerating the supports of its ≤ 8 candidate weights (KKT system per support).
// Throws InputError on mismatched sizes, non-finite input or a vertex without candidates.
Eigen::MatrixXd FitLbsWeights(const LbsFitOptions& options,
                              const Eigen::MatrixX3d& rest,
                              const std::vector<Eigen::MatrixX3d>& frames,
                              const std::vector<std::vector<Rigid3d>>& joint_from_rest_per_frame,
                              const LbsCandidateMask& candidates,
                              const Eigen::MatrixX3i& faces = Eigen::MatrixX3i());

// min wᵀ G w − 2 hᵀ w over the simplex restricted to `allowed` (size m ≤ 8, G positive
// definite on the allowed block). Exposed for tests.
Eigen::VectorXd SolveSimplexQp(const Eigen::MatrixXd& G,
                               const Eigen::VectorXd& h,
                               const std::vector<bool>& allowed);

}  // namespace sinew
