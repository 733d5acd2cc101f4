#include "model/lbs.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "core/parallel.h"

namespace sinew {

const char* LbsJointName(int joint) {
  switch (joint) {
    case kLbsHead:
      return "head";
    case kLbsJaw:
      return "jaw";
    case kLbsEyeLeft:
      return "eye_left";
    case kLbsEyeRight:
      return "eye_right";
    default:
      return "unknown";
  }
}

namespace {

void CheckSkinInputs(int64_t rest_rows,
                     int64_t weight_rows,
                     int64_t weight_cols,
                     size_t num_transforms) {
  if (weight_rows != rest_rows) {
    SINEW_THROW_INPUT() << "LBS: " << rest_rows << " vertices but " << weight_rows
                        << " weight rows";
  }
  if (static_cast<size_t>(weight_cols) != num_transforms) {
    SINEW_THROW_INPUT() << "LBS: " << weight_cols << " weight columns but " << num_transforms
                        << " joint transforms";
  }
}

}  // namespace

Eigen::MatrixX3d Skin(const Eigen::MatrixX3d& rest,
                      const Eigen::MatrixXd& weights,
                      const std::vector<Rigid3d>& joint_from_rest) {
  CheckSkinInputs(rest.rows(), weights.rows(), weights.cols(), joint_from_rest.size());
  Eigen::MatrixX3d out = rest;
  for (int j = 0; j < weights.cols(); ++j) {
    const Rigid3d& t = joint_from_rest[j];
    const Eigen::Matrix3d r_minus_i = t.rotation - Eigen::Matrix3d::Identity();
    if (r_minus_i.isZero(0.0) && t.translation.isZero(0.0)) continue;  // rest: adds exactly 0
    Eigen::MatrixX3d d = rest * r_minus_i.transpose();
    d.rowwise() += t.translation.transpose();
    out += weights.col(j).asDiagonal() * d;
  }
  return out;
}

Eigen::MatrixX3d Skin(const Eigen::MatrixX3d& rest,
                      const Eigen::SparseMatrix<double, Eigen::RowMajor>& weights,
                      const std::vector<Rigid3d>& joint_from_rest) {
  CheckSkinInputs(rest.rows(), weights.rows(), weights.cols(), joint_from_rest.size());
  std::vector<Eigen::Matrix3d> r_minus_i(joint_from_rest.size());
  for (size_t j = 0; j < joint_from_rest.size(); ++j) {
    r_minus_i[j] = joint_from_rest[j].rotation - Eigen::Matrix3d::Identity();
  }
  Eigen::MatrixX3d out = rest;
  for (int v = 0; v < weights.outerSize(); ++v) {
    const Eigen::Vector3d x = rest.row(v).transpose();
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(weights, v); it; ++it) {
      d += it.value() * (r_minus_i[it.col()] * x + joint_from_rest[it.col()].translation);
    }
    out.row(v) += d.transpose();
  }
  return out;
}

Eigen::MatrixX3d SkinSubset(const Eigen::MatrixX3d& rest,
                            const Eigen::MatrixXd& weights,
                            const std::vector<Rigid3d>& joint_from_rest,
                            const std::vector<int>& vertex_ids) {
  CheckSkinInputs(rest.rows(), weights.rows(), weights.cols(), joint_from_rest.size());
  Eigen::MatrixX3d sub_rest(vertex_ids.size(), 3);
  Eigen::MatrixXd sub_weights(vertex_ids.size(), weights.cols());
  for (size_t i = 0; i < vertex_ids.size(); ++i) {
    const int v = vertex_ids[i];
    if (v < 0 || v >= rest.rows()) {
      SINEW_THROW_INPUT() << "LBS: vertex id " << v << " out of range [0, " << rest.rows() << ")";
    }
    sub_rest.row(i) = rest.row(v);
    sub_weights.row(i) = weights.row(v);
  }
  return Skin(sub_rest, sub_weights, joint_from_rest);
}

Eigen::MatrixX3d Unpose(const Eigen::MatrixX3d& posed,
                        const Eigen::MatrixXd& weights,
                        const std::vector<Rigid3d>& joint_from_rest) {
  CheckSkinInputs(posed.rows(), weights.rows(), weights.cols(), joint_from_rest.size());
  const int num_joints = static_cast<int>(weights.cols());
  Eigen::MatrixX3d out(posed.rows(), 3);
  for (int v = 0; v < posed.rows(); ++v) {
    Eigen::Matrix3d a = Eigen::Matrix3d::Identity();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    for (int j = 0; j < num_joints; ++j) {
      const double w = weights(v, j);
      if (w == 0.0) continue;
      a += w * (joint_from_rest[j].rotation - Eigen::Matrix3d::Identity());
      b += w * joint_from_rest[j].translation;
    }
    const Eigen::PartialPivLU<Eigen::Matrix3d> lu(a);
    if (!(std::abs(lu.determinant()) > 1e-12)) {
      SINEW_THROW_INPUT() << "LBS unpose: blended transform of vertex " << v
                          << " is singular (weights blend opposing rotations)";
    }
    out.row(v) = lu.solve(posed.row(v).transpose() - b).transpose();
  }
  return out;
}

void LbsFitOptions::Check() const {
  if (!(ridge >= 0.0) || !std::isfinite(ridge))
    SINEW_THROW_INPUT() << "LBS fit: ridge must be >= 0";
  if (!(smoothing_weight >= 0.0) || !std::isfinite(smoothing_weight)) {
    SINEW_THROW_INPUT() << "LBS fit: smoothing_weight must be >= 0";
  }
  if (smoothing_iterations < 0) SINEW_THROW_INPUT() << "LBS fit: smoothing_iterations must be >= 0";
  if (frame_stride < 1) SINEW_THROW_INPUT() << "LBS fit: frame_stride must be >= 1";
  if (num_threads < 0) SINEW_THROW_INPUT() << "LBS fit: num_threads must be >= 0";
}

Eigen::VectorXd SolveSimplexQp(const Eigen::MatrixXd& G,
                               const Eigen::VectorXd& h,
                               const std::vector<bool>& allowed) {
  const int m = static_cast<int>(h.size());
  SINEW_CHECK(m >= 1 && m <= 8) << "simplex QP size " << m;
  SINEW_CHECK(G.rows() == m && G.cols() == m && static_cast<int>(allowed.size()) == m);
  Eigen::VectorXd best = Eigen::VectorXd::Zero(m);
  double best_value = std::numeric_limits<double>::infinity();
  int allowed_mask = 0;
  for (int j = 0; j < m; ++j) {
    if (allowed[j]) allowed_mask |= 1 << j;
  }
  SINEW_CHECK(allowed_mask != 0) << "no allowed weights";
  // The optimum's support S gives the equality-constrained minimiser over S; try every S.
  for (int support = 1; support < (1 << m); ++support) {
    if ((support & ~allowed_mask) != 0) continue;
    std::vector<int> idx;
    for (int j = 0; j < m; ++j) {
      if (support & (1 << j)) idx.push_back(j);
    }
    const int s = static_cast<int>(idx.size());
    // KKT: [2 G_S 1; 1ᵀ 0] [w; ν] = [2 h_S; 1].
    Eigen::MatrixXd kkt = Eigen::MatrixXd::Zero(s + 1, s + 1);
    Eigen::VectorXd rhs(s + 1);
    for (int a = 0; a < s; ++a) {
      for (int b = 0; b < s; ++b) kkt(a, b) = 2.0 * G(idx[a], idx[b]);
      kkt(a, s) = kkt(s, a) = 1.0;
      rhs[a] = 2.0 * h[idx[a]];
    }
    rhs[s] = 1.0;
    const Eigen::FullPivLU<Eigen::MatrixXd> lu(kkt);
    if (!lu.isInvertible()) continue;
    const Eigen::VectorXd sol = lu.solve(rhs);
    Eigen::VectorXd w = Eigen::VectorXd::Zero(m);
    bool feasible = true;
    for (int a = 0; a < s; ++a) {
      if (!(sol[a] >= -1e-12)) feasible = false;
      w[idx[a]] = std::max(0.0, sol[a]);
    }
    if (!feasible) continue;
    w /= w.sum();
    const double value = w.dot(G * w) - 2.0 * h.dot(w);
    if (value < best_value) {
      best_value = value;
      best = w;
    }
  }
  if (!std::isfinite(best_value)) {  // no invertible support (G degenerate): first allowed joint
    for (int j = 0; j < m; ++j) {
      if (allowed[j]) {
        best[j] = 1.0;
        break;
      }
    }
  }
  return best;
}

Eigen::MatrixXd FitLbsWeights(const LbsFitOptions& options,
                              const Eigen::MatrixX3d& rest,
                              const std::vector<Eigen::MatrixX3d>& frames,
                              const std::vector<std::vector<Rigid3d>>& joint_from_rest_per_frame,
                              const LbsCandidateMask& candidates,
                              const Eigen::MatrixX3i& faces) {
  options.Check();
  const int num_vertices = static_cast<int>(rest.rows());
  const int num_frames = static_cast<int>(frames.size());
  if (num_frames == 0) SINEW_THROW_INPUT() << "LBS fit: no frames";
  if (joint_from_rest_per_frame.size() != frames.size()) {
    SINEW_THROW_INPUT() << "LBS fit: " << num_frames << " frames but "
                        << joint_from_rest_per_frame.size() << " transform sets";
  }
  const int num_joints = static_cast<int>(joint_from_rest_per_frame[0].size());
  if (num_joints < 1 || num_joints > 8) {
    SINEW_THROW_INPUT() << "LBS fit: expected 1 to 8 joints, got " << num_joints;
  }
  if (!rest.allFinite()) SINEW_THROW_INPUT() << "LBS fit: non-finite rest mesh";
  for (int t = 0; t < num_frames; ++t) {
    if (frames[t].rows() != num_vertices) {
      SINEW_THROW_INPUT() << "LBS fit: frame " << t << " has " << frames[t].rows()
                          << " vertices, expected " << num_vertices;
    }
    if (!frames[t].allFinite()) SINEW_THROW_INPUT() << "LBS fit: non-finite vertex in frame " << t;
    if (static_cast<int>(joint_from_rest_per_frame[t].size()) != num_joints) {
      SINEW_THROW_INPUT() << "LBS fit: frame " << t << " has "
                          << joint_from_rest_per_frame[t].size() << " transforms, expected "
                          << num_joints;
    }
  }
  const bool all_candidates = candidates.size() == 0;
  if (!all_candidates && (candidates.rows() != num_vertices || candidates.cols() != num_joints)) {
    SINEW_THROW_INPUT() << "LBS fit: candidate mask must be " << num_vertices << " x " << num_joints
                        << ", got " << candidates.rows() << " x " << candidates.cols();
  }
  std::vector<int> used_frames;
  for (int t = 0; t < num_frames; t += options.frame_stride) used_frames.push_back(t);

  // Normal equations per vertex: G_jk = Σ_t d_jt · d_kt, h_j = Σ_t d_jt · r_t with
  // d_jt = (R_jt − I) x + t_jt and r_t = v_t − x.
  std::vector<Eigen::MatrixXd> gram(num_vertices);
  std::vector<Eigen::VectorXd> rhs(num_vertices);
  std::vector<std::vector<bool>> allowed(num_vertices, std::vector<bool>(num_joints, true));
  for (int v = 0; v < num_vertices; ++v) {
    if (!all_candidates) {
      bool any = false;
      for (int j = 0; j < num_joints; ++j) {
        allowed[v][j] = candidates(v, j);
        any = any || allowed[v][j];
      }
      if (!any) SINEW_THROW_INPUT() << "LBS fit: vertex " << v << " has no candidate joint";
    }
  }
  ParallelFor(0, num_vertices, options.num_threads, [&](int v) {
    const Eigen::Vector3d x = rest.row(v).transpose();
    Eigen::MatrixXd g = Eigen::MatrixXd::Zero(num_joints, num_joints);
    Eigen::VectorXd h = Eigen::VectorXd::Zero(num_joints);
    Eigen::Matrix<double, 3, Eigen::Dynamic> d(3, num_joints);
    for (int t : used_frames) {
      for (int j = 0; j < num_joints; ++j) {
        const Rigid3d& tr = joint_from_rest_per_frame[t][j];
        d.col(j) = tr.rotation * x + tr.translation - x;
      }
      const Eigen::Vector3d r = frames[t].row(v).transpose() - x;
      g.noalias() += d.transpose() * d;
      h.noalias() += d.transpose() * r;
    }
    gram[v] = g;
    rhs[v] = h;
  });
  // Ridge and the smoothing scale ḡ.
  double mean_trace = 0.0;
  for (int v = 0; v < num_vertices; ++v) mean_trace += gram[v].trace() / num_joints;
  mean_trace /= std::max(1, num_vertices);
  for (int v = 0; v < num_vertices; ++v) {
    const double scale = std::max(gram[v].trace() / num_joints, 1e-12 * mean_trace + 1e-300);
    gram[v].diagonal().array() += options.ridge * scale;
  }

  Eigen::MatrixXd weights(num_vertices, num_joints);
  ParallelFor(0, num_vertices, options.num_threads, [&](int v) {
    weights.row(v) = SolveSimplexQp(gram[v], rhs[v], allowed[v]).transpose();
  });

  if (options.smoothing_weight > 0.0 && options.smoothing_iterations > 0) {
    if (faces.rows() == 0) SINEW_THROW_INPUT() << "LBS fit: smoothing needs the mesh faces";
    std::vector<std::vector<int>> neighbours(num_vertices);
    for (int f = 0; f < faces.rows(); ++f) {
      for (int k = 0; k < 3; ++k) {
        const int a = faces(f, k), b = faces(f, (k + 1) % 3);
        if (a < 0 || a >= num_vertices || b < 0 || b >= num_vertices) {
          SINEW_THROW_INPUT() << "LBS fit: face " << f << " has a vertex id out of range";
        }
        neighbours[a].push_back(b);
        neighbours[b].push_back(a);
      }
    }
    for (auto& n : neighbours) {
      std::sort(n.begin(), n.end());
      n.erase(std::unique(n.begin(), n.end()), n.end());
    }
    const double mu = options.smoothing_weight * mean_trace;
    for (int it = 0; it < options.smoothing_iterations; ++it) {
      const Eigen::MatrixXd previous = weights;
      ParallelFor(0, num_vertices, options.num_threads, [&](int v) {
        Eigen::MatrixXd g = gram[v];
        Eigen::VectorXd h = rhs[v];
        g.diagonal().array() += mu * static_cast<double>(neighbours[v].size());
        for (int u : neighbours[v]) h += mu * previous.row(u).transpose();
        // Damped (ω = 1/2) so the bipartite checkerboard mode of plain Jacobi decays; a convex
        // combination of simplex points stays on the simplex.
        weights.row(v) = 0.5 * (previous.row(v) + SolveSimplexQp(g, h, allowed[v]).transpose());
      });
    }
  }
  return weights;
}

}  // namespace sinew
