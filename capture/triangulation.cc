#include "capture/triangulation.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "core/parallel.h"
#include "core/progress.h"

namespace sinew {

void TriangulationOptions::Check() const {
  const auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (!positive(huber_px)) {
    SINEW_THROW_INPUT() << "TriangulationOptions.huber_px: expected a positive number, got "
                        << huber_px;
  }
  if (!positive(max_reprojection_px)) {
    SINEW_THROW_INPUT() << "TriangulationOptions.max_reprojection_px: expected a positive number, "
                           "got "
                        << max_reprojection_px;
  }
  if (min_views < 2) {
    SINEW_THROW_INPUT() << "TriangulationOptions.min_views: expected at least 2, got " << min_views;
  }
  if (max_iterations < 1) {
    SINEW_THROW_INPUT() << "TriangulationOptions.max_iterations: expected at least 1, got "
                        << max_iterations;
  }
  if (threads < 0) {
    SINEW_THROW_INPUT() << "TriangulationOptions.threads: expected >= 0 (0 = all cores), got "
                        << threads;
  }
}

ReprojectionResidual::ReprojectionResidual(const Camera& camera, const Eigen::Vector2d& observed)
    : model(camera.model), cam_from_rig(camera.cam_from_rig), observed_px(observed) {
  const std::vector<double> k = camera.Intrinsics();
  SINEW_CHECK_LE(int(k.size()), 12);
  num_intrinsics = int(k.size());
  std::fill(intrinsics, intrinsics + 12, 0.0);
  std::copy(k.begin(), k.end(), intrinsics);
}

ceres::CostFunction* ReprojectionResidual::Create(const Camera& camera,
                                                  const Eigen::Vector2d& observed_px) {
  return new ceres::AutoDiffCostFunction<ReprojectionResidual, 2, 3>(
      new ReprojectionResidual(camera, observed_px));
}

namespace {

// Reprojection error in pixels; +inf when the point is not in front of the camera.
double ReprojectionErrorPx(const Camera& camera,
                           const Eigen::Vector2d& observed,
                           const Eigen::Vector3d& point) {
  Eigen::Vector2d pixel;
  if (!point.allFinite() || !camera.Project(point, &pixel)) {
    return std::numeric_limits<double>::infinity();
  }
  return (pixel - observed).norm();
}

// Huber-robust refinement of one point over the given views. Returns false if Ceres could not
// evaluate or produced a non-finite point (the point is then left at its start value).
bool RefinePoint(const std::vector<const Camera*>& cameras,
                 const std::vector<Eigen::Vector2d>& pixels,
                 const std::vector<int>& views,
                 const TriangulationOptions& options,
                 Eigen::Vector3d* point) {
  double x[3] = {point->x(), point->y(), point->z()};
  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  for (int v : views) {
    problem.AddResidualBlock(ReprojectionResidual::Create(*cameras[v], pixels[v]),
                             new ceres::HuberLoss(options.huber_px), x);
  }
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::DENSE_QR;
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.num_threads = 1;
  solver_options.logging_type = ceres::SILENT;
  solver_options.minimizer_progress_to_stdout = false;
  solver_options.function_tolerance = 1e-12;
  solver_options.gradient_tolerance = 1e-14;
  solver_options.parameter_tolerance = 1e-12;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);
  const Eigen::Vector3d refined(x[0], x[1], x[2]);
  if (summary.termination_type == ceres::FAILURE || !refined.allFinite()) return false;
  *point = refined;
  return true;
}

}  // namespace

bool TriangulateDlt(const std::vector<const Camera*>& cameras,
                    const std::vector<Eigen::Vector2d>& pixels,
                    Eigen::Vector3d* point) {
  SINEW_CHECK_EQ(cameras.size(), pixels.size());
  const int n = int(cameras.size());
  if (n < 2) return false;
  // Condition the system: rig origin at the centroid of the camera centres, unit = their mean
  // distance from it (at least 1 mm), so the homogeneous coordinate is of order one.
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Camera* c : cameras) centroid += c->Center();
  centroid /= n;
  double scale = 0;
  for (const Camera* c : cameras) scale += (c->Center() - centroid).norm();
  scale = std::max(scale / n, 1.0);
  Eigen::Matrix4d normalise = Eigen::Matrix4d::Identity();  // x_in_rig = normalise * x_norm
  normalise.topLeftCorner<3, 3>() *= scale;
  normalise.topRightCorner<3, 1>() = centroid;

  Eigen::MatrixXd A(2 * n, 4);
  for (int i = 0; i < n; ++i) {
    const Camera& camera = *cameras[i];
    const Eigen::Vector2d distorted((pixels[i].x() - camera.cx) / camera.fx,
                                    (pixels[i].y() - camera.cy) / camera.fy);
    const Eigen::Vector2d u =
        UndistortNormalized(camera.model, camera.distortion.data(), distorted);
    const Eigen::Matrix<double, 3, 4> P = camera.cam_from_rig.Matrix3x4() * normalise;
    A.row(2 * i) = u.x() * P.row(2) - P.row(0);
    A.row(2 * i + 1) = u.y() * P.row(2) - P.row(1);
    for (int r = 2 * i; r < 2 * i + 2; ++r) {
      const double norm = A.row(r).norm();
      if (norm > 0) A.row(r) /= norm;
    }
  }
  if (!A.allFinite()) return false;
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  const Eigen::Vector4d h = svd.matrixV().col(3);
  if (!(std::abs(h[3]) > 1e-12 * h.head<3>().norm())) return false;
  const Eigen::Vector4d x = normalise * (h / h[3]);
  *point = x.head<3>();
  return point->allFinite();
}

bool TriangulatePoint(const std::vector<const Camera*>& cameras,
                      const std::vector<Eigen::Vector2d>& pixels,
                      const TriangulationOptions& options,
                      Eigen::Vector3d* point,
                      std::vector<bool>* inlier,
                      double* rms_px) {
  SINEW_CHECK_EQ(cameras.size(), pixels.size());
  const int n = int(cameras.size());
  if (inlier) inlier->assign(n, false);
  if (rms_px) *rms_px = -1;
  const int min_views = std::max(2, options.min_views);
  if (n < min_views) return false;

  std::vector<int> active(n);
  for (int i = 0; i < n; ++i) active[i] = i;
  while (int(active.size()) >= min_views) {
    std::vector<const Camera*> sub_cameras;
    std::vector<Eigen::Vector2d> sub_pixels;
    for (int v : active) {
      sub_cameras.push_back(cameras[v]);
      sub_pixels.push_back(pixels[v]);
    }
    Eigen::Vector3d x;
    if (!TriangulateDlt(sub_cameras, sub_pixels, &x)) return false;
    // Refine only from a start every active view can project; otherwise drop the worst view.
    bool projectable = true;
    for (int v : active) {
      if (!std::isfinite(ReprojectionErrorPx(*cameras[v], pixels[v], x))) projectable = false;
    }
    if (projectable) RefinePoint(cameras, pixels, active, options, &x);
    *point = x;

    int worst = 0;
    double worst_error = -1, sum_squared = 0;
    for (int k = 0; k < int(active.size()); ++k) {
      const double e = ReprojectionErrorPx(*cameras[active[k]], pixels[active[k]], x);
      sum_squared += e * e;
      if (!(e <= worst_error)) {  // NaN/inf count as worst
        worst_error = e;
        worst = k;
      }
    }
    if (worst_error <= options.max_reprojection_px) {
      if (inlier) {
        for (int v : active) (*inlier)[v] = true;
      }
      if (rms_px) *rms_px = std::sqrt(sum_squared / active.size());
      return true;
    }
    if (int(active.size()) == min_views) return false;
    active.erase(active.begin() + worst);
  }
  return false;
}

Tracks3d Triangulate(const TriangulationOptions& options,
                     const Calibration& calibration,
                     const std::vector<Tracks2d>& tracks,
                     TriangulationSummary* summary,
                     const std::vector<std::string>& marker_order) {
  options.Check();
  calibration.Check();
  if (tracks.empty()) SINEW_THROW_INPUT() << "Triangulate: no 2D tracks given";

  // Cameras, frame span and rate.
  std::vector<const Camera*> cameras;
  int first_frame = std::numeric_limits<int>::max();
  int end_frame = std::numeric_limits<int>::min();
  for (size_t c = 0; c < tracks.size(); ++c) {
    const Tracks2d& t = tracks[c];
    for (size_t d = 0; d < c; ++d) {
      if (tracks[d].camera == t.camera) {
        SINEW_THROW_INPUT() << "Triangulate: tracks[" << c << "] and tracks[" << d
                            << "] are both from camera '" << t.camera << "'";
      }
    }
    cameras.push_back(&calibration.Get(t.camera));
    if (t.x_px.rows() != t.y_px.rows() || t.x_px.rows() != t.weight.rows() ||
        t.x_px.cols() != t.num_markers() || t.y_px.cols() != t.num_markers() ||
        t.weight.cols() != t.num_markers()) {
      SINEW_THROW_INPUT() << "Triangulate: tracks of camera '" << t.camera
                          << "' have inconsistent matrix sizes";
    }
    if (!(std::abs(t.fps - tracks[0].fps) <= 1e-9 * std::abs(tracks[0].fps))) {
      SINEW_THROW_INPUT() << "Triangulate: camera '" << t.camera << "' tracks are at " << t.fps
                          << " fps, camera '" << tracks[0].camera << "' at " << tracks[0].fps;
    }
    if (t.num_frames() > 0) {
      first_frame = std::min(first_frame, t.first_frame);
      end_frame = std::max(end_frame, t.first_frame + t.num_frames());
    }
  }
  if (end_frame < first_frame) {  // no frames anywhere
    first_frame = tracks[0].first_frame;
    end_frame = first_frame;
  }

  // Output markers and, per camera, the output index of each of its markers (-1: ignored).
  std::vector<std::string> markers = marker_order;
  std::map<std::string, int> marker_index;
  for (size_t m = 0; m < markers.size(); ++m) {
    if (!marker_index.emplace(markers[m], int(m)).second) {
      SINEW_THROW_INPUT() << "Triangulate: marker '" << markers[m]
                          << "' appears twice in the marker order";
    }
  }
  const bool explicit_order = !marker_order.empty();
  std::vector<std::vector<int>> to_output(tracks.size());
  for (size_t c = 0; c < tracks.size(); ++c) {
    for (const std::string& name : tracks[c].markers) {
      auto it = marker_index.find(name);
      if (it == marker_index.end() && !explicit_order) {
        it = marker_index.emplace(name, int(markers.size())).first;
        markers.push_back(name);
      }
      to_output[c].push_back(it == marker_index.end() ? -1 : it->second);
    }
  }

  const int num_frames = end_frame - first_frame;
  const int num_markers = int(markers.size());
  Tracks3d out;
  out.fps = tracks[0].fps;
  out.first_frame = first_frame;
  out.Resize(num_frames, markers);

  // Per-frame tallies, reduced in frame order afterwards so the summary is deterministic.
  struct FrameTally {
    int triangulated = 0, failed = 0, too_few = 0, used = 0, rejected = 0, ignored = 0;
    std::vector<RejectedView> rejected_views;
  };
  std::vector<FrameTally> tallies(num_frames);
  const int min_views = std::max(2, options.min_views);
  Progress progress("triangulate", num_frames, "frames");
  ParallelFor(0, num_frames, options.threads, [&](int f) {
    const int frame = first_frame + f;
    FrameTally& tally = tallies[f];
    // Observations of each output marker in this frame: (camera index, pixel).
    std::vector<std::vector<std::pair<int, Eigen::Vector2d>>> observations(num_markers);
    for (size_t c = 0; c < tracks.size(); ++c) {
      const Tracks2d& t = tracks[c];
      const int row = frame - t.first_frame;
      if (row < 0 || row >= t.num_frames()) continue;
      for (int m = 0; m < t.num_markers(); ++m) {
        if (!(t.weight(row, m) > 0)) continue;
        const Eigen::Vector2d pixel(t.x_px(row, m), t.y_px(row, m));
        if (!pixel.allFinite()) continue;
        if (to_output[c][m] < 0) {
          ++tally.ignored;
          continue;
        }
        observations[to_output[c][m]].emplace_back(int(c), pixel);
      }
    }
    for (int m = 0; m < num_markers; ++m) {
      const auto& obs = observations[m];
      if (obs.empty()) continue;
      if (int(obs.size()) < min_views) {
        ++tally.failed;
        ++tally.too_few;
        continue;
      }
      std::vector<const Camera*> views;
      std::vector<Eigen::Vector2d> pixels;
      for (const auto& [c, pixel] : obs) {
        views.push_back(cameras[c]);
        pixels.push_back(pixel);
      }
      Eigen::Vector3d point;
      std::vector<bool> inlier;
      double rms = -1;
      if (!TriangulatePoint(views, pixels, options, &point, &inlier, &rms)) {
        ++tally.failed;
        continue;
      }
      out.Set(f, m, point, rms);
      ++tally.triangulated;
      for (size_t k = 0; k < obs.size(); ++k) {
        if (inlier[k]) {
          ++tally.used;
          continue;
        }
        ++tally.rejected;
        RejectedView r;
        r.frame = frame;
        r.marker = markers[m];
        r.camera = views[k]->name;
        r.error_px = ReprojectionErrorPx(*views[k], pixels[k], point);
        tally.rejected_views.push_back(std::move(r));
      }
    }
    progress.Advance();
  });
  progress.Finish();

  if (summary) {
    *summary = TriangulationSummary();
    summary->num_frames = num_frames;
    summary->num_markers = num_markers;
    for (FrameTally& t : tallies) {
      summary->points_triangulated += t.triangulated;
      summary->points_failed += t.failed;
      summary->points_too_few_views += t.too_few;
      summary->views_used += t.used;
      summary->views_rejected += t.rejected;
      summary->observations_ignored += t.ignored;
      for (RejectedView& r : t.rejected_views) summary->rejected.push_back(std::move(r));
    }
    std::vector<double> rms;
    rms.reserve(summary->points_triangulated);
    for (int f = 0; f < num_frames; ++f) {
      for (int m = 0; m < num_markers; ++m) {
        if (out.residual(f, m) >= 0) rms.push_back(out.residual(f, m));
      }
    }
    if (!rms.empty()) {
      double sum = 0;
      for (double r : rms) sum += r;
      summary->mean_reprojection_px = sum / rms.size();
      const size_t mid = rms.size() / 2;
      std::nth_element(rms.begin(), rms.begin() + mid, rms.end());
      double median = rms[mid];
      if (rms.size() % 2 == 0) {
        median = 0.5 * (median + *std::max_element(rms.begin(), rms.begin() + mid));
      }
      summary->median_reprojection_px = median;
    }
  }
  return out;
}

}  // namespace sinew
