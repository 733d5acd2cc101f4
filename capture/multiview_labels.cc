#include "capture/multiview_labels.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "capture/triangulation.h"
#include "core/error.h"
#include "core/parallel.h"

namespace sinew {

void MultiViewLabelOptions::Check() const {
  const auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (!positive(agree_px)) {
    SINEW_THROW_INPUT() << "MultiViewLabelOptions.agree_px: expected a positive number, got " << agree_px;
  }
  if (min_views < 2) {
    SINEW_THROW_INPUT() << "MultiViewLabelOptions.min_views: expected at least 2, got " << min_views;
  }
  if (!positive(take_px)) {
    SINEW_THROW_INPUT() << "MultiViewLabelOptions.take_px: expected a positive number, got " << take_px;
  }
  if (!(std::isfinite(min_facing) && min_facing >= -1 && min_facing <= 1)) {
    SINEW_THROW_INPUT() << "MultiViewLabelOptions.min_facing: expected a cosine in [-1, 1], got " << min_facing;
  }
  if (!(std::isfinite(image_margin_px) && image_margin_px >= 0)) {
    SINEW_THROW_INPUT() << "MultiViewLabelOptions.image_margin_px: expected >= 0, got " << image_margin_px;
  }
  if (threads < 0) {
    SINEW_THROW_INPUT() << "MultiViewLabelOptions.threads: expected >= 0 (0 = all cores), got " << threads;
  }
}

MultiViewLabelSummary LabelAcrossViews(const MultiViewLabelOptions& options,
                                       const Calibration& calibration,
                                       const MarkerPrior& prior,
                                       const Rigid3d& head_from_rig,
                                       const std::vector<std::vector<std::vector<Dot>>>& detections,
                                       std::vector<Tracks2d>* tracks_in) {
  options.Check();
  std::vector<Tracks2d>& tracks = *tracks_in;
  const int C = int(tracks.size());
  const int M = int(prior.names.size());
  if (int(detections.size()) != C) {
    SINEW_THROW_INPUT() << "LabelAcrossViews: " << C << " cameras of tracks but " << detections.size()
                        << " of detections";
  }
  MultiViewLabelSummary total;
  if (C < 2) return total;
  const int F = tracks[0].num_frames();
  std::vector<const Camera*> cameras;
  for (int c = 0; c < C; ++c) {
    const Tracks2d& t = tracks[c];
    if (t.markers != prior.names || t.num_frames() != F || t.first_frame != tracks[0].first_frame) {
      SINEW_THROW_INPUT() << "LabelAcrossViews: tracks of camera '" << t.camera
                          << "' do not share the first camera's frames and markers";
    }
    if (int(detections[c].size()) != F) {
      SINEW_THROW_INPUT() << "LabelAcrossViews: camera '" << t.camera << "': " << detections[c].size()
                          << " frames of detections for " << F << " frames of tracks";
    }
    cameras.push_back(&calibration.Get(t.camera));
  }
  // Facing per camera and marker (neutral normals, the rig at head_from_rig).
  const Rigid3d rig_from_head = head_from_rig.Inverse();
  std::vector<std::vector<bool>> facing(C, std::vector<bool>(M, true));
  if (prior.normal_in_head.rows() == M) {
    for (int c = 0; c < C; ++c) {
      const Eigen::Vector3d centre_in_head = head_from_rig * cameras[c]->Center();
      for (int m = 0; m < M; ++m) {
        const Eigen::Vector3d x = prior.position_in_head.row(m).transpose();
        facing[c][m] = prior.normal_in_head.row(m).dot((centre_in_head - x).normalized()) >= options.min_facing;
      }
    }
  }
  (void)rig_from_head;
  TriangulationOptions tri;
  tri.max_reprojection_px = options.agree_px;
  tri.min_views = options.min_views;
  tri.temporal_gate_px = 0;
  std::vector<MultiViewLabelSummary> per_frame(F);
  ParallelFor(0, F, options.threads, [&](int f) {
    MultiViewLabelSummary& s = per_frame[f];
    // Detection taken by each marker per camera on this frame (by position).
    std::vector<std::vector<int>> owner(C);
    const auto nearest = [&](int c, const Eigen::Vector2d& p, double* distance) {
      int best = -1;
      double d_best = std::numeric_limits<double>::infinity();
      const std::vector<Dot>& dots = detections[c][f];
      for (size_t j = 0; j < dots.size(); ++j) {
        const double d = (dots[j].center_px - p).norm();
        if (d < d_best) {
          d_best = d;
          best = int(j);
        }
      }
      *distance = d_best;
      return best;
    };
    for (int c = 0; c < C; ++c) {
      owner[c].assign(detections[c][f].size(), -1);
      for (int m = 0; m < M; ++m) {
        if (!tracks[c].Valid(f, m)) continue;
        double d;
        const int j = nearest(c, Eigen::Vector2d(tracks[c].x_px(f, m), tracks[c].y_px(f, m)), &d);
        if (j >= 0 && d < 1e-6) owner[c][j] = m;
      }
    }
    for (int m = 0; m < M; ++m) {
      std::vector<const Camera*> views;
      std::vector<Eigen::Vector2d> pixels;
      std::vector<int> view_camera;
      for (int c = 0; c < C; ++c) {
        if (!tracks[c].Valid(f, m)) continue;
        views.push_back(cameras[c]);
        pixels.emplace_back(tracks[c].x_px(f, m), tracks[c].y_px(f, m));
        view_camera.push_back(c);
      }
      if (int(views.size()) < options.min_views) continue;
      Eigen::Vector3d point;
      std::vector<bool> inlier;
      if (!TriangulatePoint(views, pixels, tri, &point, &inlier)) continue;
      int agreeing = 0;
      for (bool b : inlier) agreeing += b;
      if (agreeing < options.min_views) continue;
      ++s.points;
      std::vector<bool> agrees(C, false);
      for (size_t k = 0; k < views.size(); ++k) agrees[view_camera[k]] = inlier[k];
      for (int c = 0; c < C; ++c) {
        if (agrees[c] || !facing[c][m]) continue;
        Eigen::Vector2d p;
        if (!cameras[c]->Project(point, &p) || !cameras[c]->InImage(p, options.image_margin_px)) continue;
        double d;
        const int j = nearest(c, p, &d);
        const bool had = tracks[c].Valid(f, m);
        if (j >= 0 && d <= options.take_px && owner[c][j] < 0) {
          // Free the detection this marker held, take the one at the projection.
          for (int& o : owner[c]) {
            if (o == m) o = -1;
          }
          owner[c][j] = m;
          tracks[c].x_px(f, m) = detections[c][f][j].center_px.x();
          tracks[c].y_px(f, m) = detections[c][f][j].center_px.y();
          tracks[c].weight(f, m) = 1.0;
          ++(had ? s.replaced : s.added);
        } else if (had && options.remove_contradicted && (j < 0 || d > options.take_px)) {
          for (int& o : owner[c]) {
            if (o == m) o = -1;
          }
          tracks[c].x_px(f, m) = 0;
          tracks[c].y_px(f, m) = 0;
          tracks[c].weight(f, m) = 0;
          ++s.removed;
        }
      }
    }
  });
  for (const MultiViewLabelSummary& s : per_frame) {
    total.points += s.points;
    total.added += s.added;
    total.replaced += s.replaced;
    total.removed += s.removed;
  }
  return total;
}

}  // namespace sinew
