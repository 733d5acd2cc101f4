#include "solver/evaluation.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "core/parallel.h"

namespace sinew {
namespace {

void CheckSequences(const std::vector<Eigen::MatrixX3d>& a, const std::vector<Eigen::MatrixX3d>& b,
                    const std::vector<int>& mask) {
  if (a.size() != b.size())
    SINEW_THROW_INPUT() << "evaluation: " << a.size() << " solved frames against " << b.size() << " truth frames";
  for (size_t t = 0; t < a.size(); ++t)
    if (a[t].rows() != b[t].rows())
      SINEW_THROW_INPUT() << "evaluation: frame " << t << " has " << a[t].rows() << " solved vertices, truth "
                          << b[t].rows();
  const long N = a.empty() ? 0 : a[0].rows();
  for (int v : mask)
    if (v < 0 || v >= N) SINEW_THROW_INPUT() << "evaluation: face-mask vertex " << v << " outside the " << N << " vertices";
}

Json StatsJson(const VertexErrorStats& s) {
  return {{"mean_mm", s.mean_mm()}, {"max_mm", s.max_mm}, {"samples", s.count}};
}

}  // namespace

VertexErrorStats MeshVertexErrors(const std::vector<Eigen::MatrixX3d>& solved, const std::vector<Eigen::MatrixX3d>& truth,
                                  const std::vector<int>& face_mask) {
  CheckSequences(solved, truth, face_mask);
  VertexErrorStats s;
  for (size_t t = 0; t < solved.size(); ++t)
    for (int v : face_mask) s.Add((solved[t].row(v) - truth[t].row(v)).norm());
  return s;
}

std::vector<double> FrameAccelerations(const std::vector<Eigen::MatrixX3d>& meshes, const std::vector<int>& face_mask) {
  std::vector<double> a(meshes.size(), 0.0);
  if (face_mask.empty()) return a;
  for (size_t t = 1; t + 1 < meshes.size(); ++t) {
    double s = 0;
    for (int v : face_mask) s += (meshes[t + 1].row(v) - 2.0 * meshes[t].row(v) + meshes[t - 1].row(v)).norm();
    a[t] = s / double(face_mask.size());
  }
  return a;
}

double MeanVertexAcceleration(const std::vector<Eigen::MatrixX3d>& meshes, const std::vector<int>& face_mask) {
  if (meshes.size() < 3) return 0.0;
  const std::vector<double> a = FrameAccelerations(meshes, face_mask);
  double s = 0;
  for (size_t t = 1; t + 1 < a.size(); ++t) s += a[t];
  return s / double(a.size() - 2);
}

VertexErrorStats TargetVertexErrors(const Puppet& puppet,
                                    const SolveMarkers& raw_markers,
                                    const std::vector<Eigen::MatrixX3d>& truth,
                                    const std::vector<int>& face_mask,
                                    int marker_row_offset,
                                    const MarkerFilterOptions& filter,
                                    const PseudoInverseOptions& options) {
  SolveMarkers markers = raw_markers;
  FilterMarkerTracks(filter, markers.fps, &markers.visible, &markers.xyz);
  const PseudoInverse pinv = MakePseudoInverse(puppet, markers, options);
  const PseudoInverseResult c = pinv.Solve(markers.xyz, markers.visible);
  const Eigen::MatrixXd targets = pinv.TargetsAt(c.coefficients, face_mask);
  VertexErrorStats s;
  for (int t = 0; t < int(truth.size()); ++t) {
    const int row = t + marker_row_offset;
    if (row < 0 || row >= markers.num_frames()) continue;
    for (size_t i = 0; i < face_mask.size(); ++i)
      s.Add((targets.row(row).segment<3>(3 * i).transpose() - truth[t].row(face_mask[i]).transpose()).norm());
  }
  return s;
}

VertexErrorStats RigFloorErrors(const Puppet& puppet,
                                const std::vector<PoseParameters>& theta,
                                const std::vector<Eigen::MatrixX3d>& truth,
                                const std::vector<int>& face_mask,
                                int threads) {
  if (theta.size() != truth.size())
    SINEW_THROW_INPUT() << "rig floor: " << theta.size() << " poses against " << truth.size()
                        << " truth frames";
  for (size_t t = 0; t < truth.size(); ++t)
    if (truth[t].rows() != puppet.num_vertices())
      SINEW_THROW_INPUT() << "rig floor: truth frame " << t << " has " << truth[t].rows()
                          << " vertices, the puppet " << puppet.num_vertices();
  const PuppetRows rows = puppet.Rows(face_mask);
  const int m = rows.size(), S = puppet.num_strains();
  std::vector<VertexErrorStats> per_frame(truth.size());
  ParallelFor(0, int(truth.size()), threads, [&](int t) {
    PuppetJacobians j;
    const Eigen::VectorXd base =
        puppet.Evaluate(rows, theta[t], Eigen::VectorXd::Zero(S), &j, StrainMapping::kLinear);
    Eigen::VectorXd x(3 * m);
    for (int i = 0; i < m; ++i) x.segment<3>(3 * i) = truth[t].row(rows.vertex_ids[i]).transpose();
    Eigen::MatrixXd H = j.d_gamma.transpose() * j.d_gamma;
    H.diagonal().array() += 1e-12 * (1.0 + H.diagonal().maxCoeff());
    const Eigen::VectorXd g = H.ldlt().solve(j.d_gamma.transpose() * (x - base));
    const Eigen::VectorXd e = base + j.d_gamma * g - x;
    for (int i = 0; i < m; ++i) per_frame[t].Add(e.segment<3>(3 * i).norm());
  });
  VertexErrorStats s;
  for (const VertexErrorStats& f : per_frame) s.Merge(f);
  return s;
}

Json SeamReport::ToJson() const {
  return {{"blend_frames", blend_frames},
          {"other_frames", other_frames},
          {"max_acceleration_blend", max_acceleration_blend},
          {"max_acceleration_other", max_acceleration_other},
          {"mean_acceleration_blend", mean_acceleration_blend},
          {"mean_acceleration_other", mean_acceleration_other},
          {"truth_max_acceleration_blend", truth_max_acceleration_blend}};
}

SeamReport EvaluateSeams(const std::vector<Eigen::MatrixX3d>& solved, const std::vector<Eigen::MatrixX3d>& truth,
                         const std::vector<int>& face_mask, const std::vector<Window>& windows) {
  CheckSequences(solved, truth, face_mask);
  const int F = int(solved.size());
  std::vector<int> cover(F, 0);
  for (const Window& w : windows)
    for (int t = std::max(0, w.begin); t < std::min(F, w.end); ++t) ++cover[t];
  const std::vector<double> as = FrameAccelerations(solved, face_mask), at = FrameAccelerations(truth, face_mask);
  SeamReport r;
  double sum_blend = 0, sum_other = 0;
  for (int t = 1; t + 1 < F; ++t) {
    if (cover[t] >= 2) {
      ++r.blend_frames;
      sum_blend += as[t];
      r.max_acceleration_blend = std::max(r.max_acceleration_blend, as[t]);
      r.truth_max_acceleration_blend = std::max(r.truth_max_acceleration_blend, at[t]);
    } else {
      ++r.other_frames;
      sum_other += as[t];
      r.max_acceleration_other = std::max(r.max_acceleration_other, as[t]);
    }
  }
  r.mean_acceleration_blend = r.blend_frames ? sum_blend / r.blend_frames : 0.0;
  r.mean_acceleration_other = r.other_frames ? sum_other / r.other_frames : 0.0;
  return r;
}

Json SolveEvaluation::ToJson() const {
  Json j;
  j["frames"] = frames;
  j["face_mask_vertices"] = face_mask_vertices;
  j["solve_vertex_error"] = StatsJson(solve);
  if (has_targets) j["target_vertex_error"] = StatsJson(targets);
  j["jitter_mm_per_frame2"] = {{"solve", jitter_solve}, {"truth", jitter_truth}};
  if (has_seams) j["seams"] = seams.ToJson();
  return j;
}

SolveEvaluation EvaluateSolve(const std::vector<Eigen::MatrixX3d>& solved, const std::vector<Eigen::MatrixX3d>& truth,
                              const std::vector<int>& face_mask, const EvaluateSolveOptions& options) {
  CheckSequences(solved, truth, face_mask);
  SolveEvaluation e;
  e.frames = int(solved.size());
  e.face_mask_vertices = int(face_mask.size());
  e.frame_mean_mm.assign(solved.size(), 0.0);
  for (size_t t = 0; t < solved.size(); ++t) {
    VertexErrorStats f;
    for (int v : face_mask) f.Add((solved[t].row(v) - truth[t].row(v)).norm());
    e.frame_mean_mm[t] = f.mean_mm();
    e.solve.Merge(f);
  }
  if (options.puppet && options.markers) {
    e.has_targets = true;
    e.targets = TargetVertexErrors(*options.puppet, *options.markers, truth, face_mask,
                                   options.marker_row_offset, options.marker_filter,
                                   options.pseudo_inverse);
  }
  e.jitter_solve = MeanVertexAcceleration(solved, face_mask);
  e.jitter_truth = MeanVertexAcceleration(truth, face_mask);
  if (options.windows.size() >= 2) {
    e.has_seams = true;
    e.seams = EvaluateSeams(solved, truth, face_mask, options.windows);
  }
  return e;
}

}  // namespace sinew
