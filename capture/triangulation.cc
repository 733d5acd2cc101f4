#include "capture/triangulation.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <tuple>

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
  if (!(std::isfinite(temporal_gate_px) && temporal_gate_px >= 0)) {
    SINEW_THROW_INPUT() << "TriangulationOptions.temporal_gate_px: expected >= 0 (0 = off), got "
                        << temporal_gate_px;
  }
  if (temporal_max_frames < 1) {
    SINEW_THROW_INPUT() << "TriangulationOptions.temporal_max_frames: expected at least 1, got "
                        << temporal_max_frames;
  }
}

namespace {

double Median(std::vector<double>* a) {
  const size_t mid = a->size() / 2;
  std::nth_element(a->begin(), a->begin() + mid, a->end());
  double m = (*a)[mid];
  if (a->size() % 2 == 0) m = 0.5 * (m + *std::max_element(a->begin(), a->begin() + mid));
  return m;
}

}  // namespace

std::vector<double> ScreenTrackJumps(const std::vector<Eigen::Vector2d>& px,
                                     const std::vector<bool>& valid,
                                     double gate_px,
                                     int max_frames) {
  SINEW_CHECK_EQ(px.size(), valid.size());
  const int n = int(px.size());
  std::vector<double> flagged(n, 0.0);
  if (!(gate_px > 0)) return flagged;
  constexpr int kHalf = 5;     // velocities either side in the reference median
  constexpr int kMaxHalf = 8;  // ... widened up to this to find clean ones
  // A jump never undone marks its run's end rows only up to this many (an outlier on a run's first
  // or last rows); longer would take good rows after a real but unpaired jump.
  constexpr int kUnpairedMaxRows = 2;
  for (int s = 0; s < n;) {
    if (!valid[s] || !px[s].allFinite()) {
      ++s;
      continue;
    }
    int e = s + 1;
    while (e < n && valid[e] && px[e].allFinite()) ++e;
    const int len = e - s;
    if (len >= 4) {
      // v[k] = px[s+k] - px[s+k-1], k in [1, len); jump[k] its difference to the reference.
      std::vector<Eigen::Vector2d> v(len, Eigen::Vector2d::Zero());
      for (int k = 1; k < len; ++k) v[k] = px[s + k] - px[s + k - 1];
      // Two passes: the second takes its reference velocities only from velocities the first
      // found no jump in, between rows it left in the same state (both kept, or both in one
      // marked stretch, whose offset cancels), so a burst of outliers does not bias the
      // reference of the rows around it.
      std::vector<double> pass(len, 0.0);
      std::vector<int> stretch(len, 0);  // 0: kept; else the id of the marked stretch
      std::vector<bool> is_step(len, false);
      for (int iteration = 0; iteration < 2; ++iteration) {
        const std::vector<int> previous = stretch;
        const std::vector<bool> was_step = is_step;
        std::fill(is_step.begin(), is_step.end(), false);
        std::fill(pass.begin(), pass.end(), 0.0);
        std::fill(stretch.begin(), stretch.end(), 0);
        int stretches = 0;
        std::vector<Eigen::Vector2d> jump(len, Eigen::Vector2d::Zero());
        std::vector<int> steps;
        std::vector<double> xs, ys;
        std::vector<int> js;
        for (int k = 1; k < len; ++k) {
          // Reference velocities the previous pass trusts (the window widened up to kMaxHalf
          // rows until at least two are found), else all in the narrow window.
          bool clean = false;
          for (int half = kHalf; half <= kMaxHalf + 1; ++half) {
            clean = iteration > 0 && half <= kMaxHalf;
            const int h = clean ? half : kHalf;
            xs.clear();
            ys.clear();
            js.clear();
            for (int j = std::max(1, k - h); j <= std::min(len - 1, k + h); ++j) {
              if (j == k || (clean && (was_step[j] || previous[j] != previous[j - 1]))) continue;
              xs.push_back(v[j].x());
              ys.push_back(v[j].y());
              js.push_back(j - k);
            }
            if (xs.size() >= 2 || iteration == 0) break;
          }
          if (xs.size() < 2) continue;
          Eigen::Vector2d reference;
          if (clean && xs.size() >= 4) {
            // Trusted velocities only: a quadratic (a line under 6) through them, since the
            // window may be one-sided next to a marked stretch, where a median would lag
            // behind an accelerating track.
            const int terms = xs.size() >= 6 ? 3 : 2;
            Eigen::MatrixXd a(xs.size(), terms);
            Eigen::MatrixXd b(xs.size(), 2);
            for (size_t i = 0; i < xs.size(); ++i) {
              const double t = js[i];
              a(i, 0) = 1.0;
              a(i, 1) = t;
              if (terms == 3) a(i, 2) = t * t;
              b.row(i) << xs[i], ys[i];
            }
            reference = (a.transpose() * a).ldlt().solve(a.transpose() * b).row(0).transpose();
          } else {
            reference = Eigen::Vector2d(Median(&xs), Median(&ys));
          }
          jump[k] = v[k] - reference;
          if (jump[k].norm() > gate_px) {
            steps.push_back(k);
            is_step[k] = true;
          }
        }
        const auto mark = [&](int from, int to, double size) {  // rows [s+from, s+to)
          ++stretches;
          for (int k = from; k < to; ++k) {
            pass[k] = std::max(pass[k], size);
            stretch[k] = stretches;
          }
        };
        // A jump and the first later jump that brings the track back (the sum of the jumps from
        // the one to the other within max(gate, 15% of the first)): the rows between
        // are off the track (an outlier burst, a label swap).
        std::vector<bool> paired(steps.size(), false);
        for (size_t i = 0; i < steps.size(); ++i) {
          if (paired[i]) continue;
          const int a = steps[i];
          double size = jump[a].norm();
          const double tolerance = std::max(gate_px, 0.15 * size);
          Eigen::Vector2d sum = jump[a];
          for (size_t j = i + 1; j < steps.size() && steps[j] - a <= max_frames; ++j) {
            for (int k = steps[j - 1] + 1; k <= steps[j]; ++k) sum += jump[k];
            size = std::max(size, jump[steps[j]].norm());
            if (sum.norm() <= tolerance) {
              for (size_t k = i; k <= j; ++k) paired[k] = true;
              mark(a, steps[j], size);
              break;
            }
          }
        }
        // A jump never undone: the shorter side of the run, when that is a row or two.
        for (size_t i = 0; i < steps.size(); ++i) {
          if (paired[i]) continue;
          const int a = steps[i];
          if (std::min(a, len - a) > kUnpairedMaxRows) continue;
          if (a <= len - a) {
            mark(0, a, jump[a].norm());
          } else {
            mark(a, len, jump[a].norm());
          }
        }
      }
      for (int k = 0; k < len; ++k) flagged[s + k] = pass[k];
    }
    s = e;
  }
  return flagged;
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

  // Solves the views in `views` (DLT, then Huber refinement from a start they can all project);
  // returns false when the DLT fails. `errors` receives each view's reprojection error.
  const auto solve = [&](const std::vector<int>& views, Eigen::Vector3d* x,
                         std::vector<double>* errors) {
    std::vector<const Camera*> sub_cameras;
    std::vector<Eigen::Vector2d> sub_pixels;
    for (int v : views) {
      sub_cameras.push_back(cameras[v]);
      sub_pixels.push_back(pixels[v]);
    }
    if (!TriangulateDlt(sub_cameras, sub_pixels, x)) return false;
    bool projectable = true;
    for (int v : views) {
      if (!std::isfinite(ReprojectionErrorPx(*cameras[v], pixels[v], *x))) projectable = false;
    }
    if (projectable) RefinePoint(cameras, pixels, views, options, x);
    errors->clear();
    for (int v : views) errors->push_back(ReprojectionErrorPx(*cameras[v], pixels[v], *x));
    return true;
  };
  const auto worst_of = [](const std::vector<double>& errors) {
    int worst = 0;
    double worst_error = -1;
    for (int k = 0; k < int(errors.size()); ++k) {
      if (!(errors[k] <= worst_error)) {  // NaN/inf count as worst
        worst_error = errors[k];
        worst = k;
      }
    }
    return std::make_pair(worst, worst_error);
  };
  const auto rms_of = [](const std::vector<double>& errors) {
    double sum = 0;
    for (double e : errors) sum += e * e;
    return std::sqrt(sum / errors.size());
  };

  std::vector<int> active(n);
  for (int i = 0; i < n; ++i) active[i] = i;
  Eigen::Vector3d x;
  std::vector<double> errors;
  if (!solve(active, &x, &errors)) return false;
  while (true) {
    *point = x;
    const auto [worst, worst_error] = worst_of(errors);
    if (worst_error <= options.max_reprojection_px) {
      if (inlier) {
        for (int v : active) (*inlier)[v] = true;
      }
      if (rms_px) *rms_px = rms_of(errors);
      return true;
    }
    if (int(active.size()) <= min_views) return false;
    // Drop one view. The worst view of the joint solution is not always the bad one (an outlier
    // displaced along one pair's epipolar line drags the point so that a good view looks worst),
    // so each view is tried: the subset whose solution has every view within the threshold with
    // the smallest RMS wins, else the one with the smallest worst error. Past 6 views, the worst.
    std::vector<int> best_views;
    Eigen::Vector3d best_x = Eigen::Vector3d::Zero();
    std::vector<double> best_errors;
    bool best_ok = false;
    double best_score = std::numeric_limits<double>::infinity();
    const int tries = active.size() <= 6 ? int(active.size()) : 1;
    for (int t = 0; t < tries; ++t) {
      const int drop = tries == 1 ? worst : t;
      std::vector<int> views = active;
      views.erase(views.begin() + drop);
      Eigen::Vector3d y;
      std::vector<double> e;
      if (!solve(views, &y, &e)) continue;
      const double max_error = worst_of(e).second;
      const bool ok = max_error <= options.max_reprojection_px;
      const double score = ok ? rms_of(e) : max_error;
      if ((ok && !best_ok) || (ok == best_ok && score < best_score)) {
        best_ok = ok;
        best_score = score;
        best_views = views;
        best_x = y;
        best_errors = e;
      }
    }
    if (best_views.empty()) return false;
    active = best_views;
    x = best_x;
    errors = best_errors;
  }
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

  // Temporal screen, per camera and marker: screened[c](row, m) > 0 leaves that sample out.
  std::vector<Eigen::MatrixXd> screened(tracks.size());
  if (options.temporal_gate_px > 0) {
    for (size_t c = 0; c < tracks.size(); ++c) {
      const Tracks2d& t = tracks[c];
      screened[c].setZero(t.num_frames(), t.num_markers());
      std::vector<Eigen::Vector2d> px(t.num_frames());
      std::vector<bool> valid(t.num_frames());
      for (int m = 0; m < t.num_markers(); ++m) {
        if (to_output[c][m] < 0) continue;
        for (int f = 0; f < t.num_frames(); ++f) {
          valid[f] = t.weight(f, m) > 0;
          px[f] = Eigen::Vector2d(t.x_px(f, m), t.y_px(f, m));
        }
        const std::vector<double> flags =
            ScreenTrackJumps(px, valid, options.temporal_gate_px, options.temporal_max_frames);
        for (int f = 0; f < t.num_frames(); ++f) screened[c](f, m) = flags[f];
      }
    }
  }

  Tracks3d out;
  out.fps = tracks[0].fps;
  out.first_frame = first_frame;
  out.Resize(num_frames, markers);

  // Per-frame tallies, reduced in frame order afterwards so the summary is deterministic.
  struct FrameTally {
    int triangulated = 0, failed = 0, too_few = 0, used = 0, rejected = 0, ignored = 0,
        screened = 0;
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
    std::vector<std::vector<RejectedView>> screened_views(num_markers);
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
        if (screened[c].size() > 0 && screened[c](row, m) > 0) {
          ++tally.screened;
          RejectedView r;
          r.frame = frame;
          r.marker = markers[to_output[c][m]];
          r.camera = t.camera;
          r.error_px = screened[c](row, m);
          r.reason = RejectedView::Reason::kTemporal;
          screened_views[to_output[c][m]].push_back(std::move(r));
          continue;
        }
        observations[to_output[c][m]].emplace_back(int(c), pixel);
      }
    }
    for (int m = 0; m < num_markers; ++m) {
      const bool any_screened = !screened_views[m].empty();
      for (RejectedView& r : screened_views[m]) tally.rejected_views.push_back(std::move(r));
      const auto& obs = observations[m];
      if (obs.empty()) {
        tally.failed += any_screened;
        continue;
      }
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
      summary->views_screened += t.screened;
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

Eigen::Matrix3d TriangulationInformation(const std::vector<const Camera*>& cameras,
                                         const Eigen::Vector3d& point,
                                         double noise_px) {
  SINEW_CHECK(noise_px > 0);
  Eigen::Matrix3d information = Eigen::Matrix3d::Zero();
  for (const Camera* camera : cameras) {
    const ReprojectionResidual residual(*camera, Eigen::Vector2d::Zero());
    using Jet = ceres::Jet<double, 3>;
    Jet x[3], r[2];
    for (int k = 0; k < 3; ++k) x[k] = Jet(point[k], k);
    if (!residual(x, r)) continue;
    Eigen::Matrix<double, 2, 3> J;
    for (int i = 0; i < 2; ++i) J.row(i) = r[i].v.transpose();
    if (J.allFinite()) information += J.transpose() * J;
  }
  return information / (noise_px * noise_px);
}

std::vector<std::vector<Eigen::Matrix3d>> TriangulationInformation(
    const Calibration& calibration,
    const std::vector<Tracks2d>& tracks,
    const TriangulationSummary& summary,
    const Tracks3d& markers,
    const std::vector<std::string>& marker_names,
    double noise_px) {
  const int num_frames = markers.num_frames();
  std::vector<std::vector<Eigen::Matrix3d>> out(
      num_frames, std::vector<Eigen::Matrix3d>(marker_names.size(), Eigen::Matrix3d::Zero()));
  std::vector<int> columns;
  for (const std::string& name : marker_names) {
    const int m = markers.MarkerIndex(name);
    if (m < 0) SINEW_THROW_INPUT() << "TriangulationInformation: unknown marker '" << name << "'";
    columns.push_back(m);
  }
  // Per camera, each requested marker's column in that camera's tracks (-1: not tracked there).
  std::vector<const Camera*> cameras;
  std::vector<std::vector<int>> camera_columns;
  for (const Tracks2d& t : tracks) {
    cameras.push_back(&calibration.Get(t.camera));
    camera_columns.emplace_back();
    for (const std::string& name : marker_names)
      camera_columns.back().push_back(t.MarkerIndex(name));
  }
  std::set<std::tuple<int, std::string, std::string>> rejected;
  for (const RejectedView& r : summary.rejected) rejected.insert({r.frame, r.marker, r.camera});
  for (int f = 0; f < num_frames; ++f) {
    const int frame = markers.first_frame + f;
    for (size_t i = 0; i < marker_names.size(); ++i) {
      if (!markers.Valid(f, columns[i])) continue;
      std::vector<const Camera*> views;
      for (size_t c = 0; c < tracks.size(); ++c) {
        const int row = frame - tracks[c].first_frame, m = camera_columns[c][i];
        if (m < 0 || row < 0 || row >= tracks[c].num_frames() || !tracks[c].Valid(row, m)) continue;
        if (rejected.count({frame, marker_names[i], tracks[c].camera})) continue;
        views.push_back(cameras[c]);
      }
      out[f][i] = TriangulationInformation(views, markers.Position(f, columns[i]), noise_px);
    }
  }
  return out;
}

}  // namespace sinew
