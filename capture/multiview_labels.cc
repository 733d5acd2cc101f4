#include "capture/multiview_labels.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "capture/triangulation.h"
#include "core/error.h"
#include "core/parallel.h"

namespace sinew {
void MultiViewLabelOptions::Check() const {
  const auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (!positive(agree_px)) {
    SINEW_THROW_INPUT() << "MultiViewLabelOptions.agree_px: expected a positive number, got "
                        << agree_px;
  }
  if (min_views < 2) {
    SINEW_THROW_INPUT() << "MultiViewLabelOptions.min_views: expected at least 2, got "
                        << min_views;
  }
  if (!positive(take_px)) {
    SINEW_THROW_INPUT() << "MultiViewLabelOptions.take_px: expected a positive number, got "
                        << take_px;
  }
  if (!(std::isfinite(min_facing) && min_facing >= -1 && min_facing <= 1)) {
    SINEW_THROW_INPUT() << "MultiViewLabelOptions.min_facing: expected a cosine in [-1, 1], got "
                        << min_facing;
  }
  if (!(std::isfinite(image_margin_px) && image_margin_px >= 0)) {
    SINEW_THROW_INPUT() << "MultiViewLabelOptions.image_margin_px: expected >= 0, got "
                        << image_margin_px;
  }
  if (threads < 0) {
    SINEW_THROW_INPUT() << "MultiViewLabelOptions.threads: expected >= 0 (0 = all cores), got "
                        << threads;
  }
  if (!positive(dot_radius_mm)) {
    SINEW_THROW_INPUT() << "MultiViewLabelOptions.dot_radius_mm: expected a positive number, got "
                        << dot_radius_mm;
  }
  if (!(min_ink > 0 && min_ink <= 1)) {
    SINEW_THROW_INPUT() << "MultiViewLabelOptions.min_ink: expected a fraction in (0, 1], got "
                        << min_ink;
  }
  if (!(max_ring_ink >= 0 && max_ring_ink <= 1)) {
    SINEW_THROW_INPUT() << "MultiViewLabelOptions.max_ring_ink: expected a fraction in [0, 1], got "
                        << max_ring_ink;
  }
  if (!positive(max_dot_radius_px)) {
    SINEW_THROW_INPUT()
        << "MultiViewLabelOptions.max_dot_radius_px: expected a positive number, got "
        << max_dot_radius_px;
  }
  if (!positive(min_contrast)) {
    SINEW_THROW_INPUT() << "MultiViewLabelOptions.min_contrast: expected a positive number, got "
                        << min_contrast;
  }
}

bool MeasureDotAt(const MultiViewLabelOptions& options,
                  const cv::Mat& gray,
                  const cv::Mat& background_in,
                  const std::vector<Eigen::Vector2d>& outline,
                  Eigen::Vector2d* center_px,
                  const std::vector<Dot>& other_dots) {
  if (outline.size() < 3) return false;
  double x0 = 1e18, y0 = 1e18, x1 = -1e18, y1 = -1e18;
  for (const Eigen::Vector2d& p : outline) {
    if (!p.allFinite()) return false;
    x0 = std::min(x0, p.x());
    y0 = std::min(y0, p.y());
    x1 = std::max(x1, p.x());
    y1 = std::max(y1, p.y());
  }
  // The outline must lie inside the image (its ring may be cut by the border).
  if (x0 < 0 || y0 < 0 || x1 > gray.cols - 1 || y1 > gray.rows - 1) return false;
  const int pad = 3;
  const cv::Rect window =
      cv::Rect(int(std::floor(x0)) - pad, int(std::floor(y0)) - pad,
               int(std::ceil(x1 - x0)) + 2 * pad + 2, int(std::ceil(y1 - y0)) + 2 * pad + 2) &
      cv::Rect(0, 0, gray.cols, gray.rows);
  // Without a background, the closing of the plate (as DetectDots) computed around the window
  // only: the closing is local, so this equals the full plate's closing there.
  cv::Mat background = background_in;  // indexed from `origin`
  cv::Point origin(0, 0);
  if (background.empty()) {
    // Dilation then erosion: each reaches in by the half width.
    const int m = 2 * DotBackgroundHalfWidth(options.max_dot_radius_px);
    const cv::Rect around = cv::Rect(window.x - m, window.y - m, window.width + 2 * m,
                                     window.height + 2 * m) &
                            cv::Rect(0, 0, gray.cols, gray.rows);
    background = DotBackground(gray(around), options.max_dot_radius_px);
    origin = around.tl();
  }
  // Outline mask at 4x, so thin outlines keep their area; then per pixel the covered fraction.
  constexpr int kUp = 4;
  std::vector<cv::Point> poly;
  for (const Eigen::Vector2d& p : outline) {
    poly.emplace_back(int(std::lround((p.x() + 0.5 - window.x) * kUp)),
                      int(std::lround((p.y() + 0.5 - window.y) * kUp)));
  }
  cv::Mat fine(window.height * kUp, window.width * kUp, CV_8U, cv::Scalar(0));
  cv::fillPoly(fine, std::vector<std::vector<cv::Point>>{poly}, cv::Scalar(255));
  cv::Mat inside;
  cv::resize(fine, inside, window.size(), 0, 0, cv::INTER_AREA);  // 0..255 coverage of the outline
  cv::Mat ring_fine;
  cv::dilate(
      fine, ring_fine,
      cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * kUp * 2 + 1, 2 * kUp * 2 + 1)));
  // Other dots are not part of the surroundings: their discs are left out of the ring.
  cv::Mat ring_only = ring_fine - fine;
  for (const Dot& d : other_dots) {
    const Eigen::Vector2d c = (d.center_px + Eigen::Vector2d(0.5 - window.x, 0.5 - window.y)) * kUp;
    const double r = (d.radius_px + 1.0) * kUp;
    if (c.x() + r < 0 || c.y() + r < 0 || c.x() - r > ring_only.cols || c.y() - r > ring_only.rows)
      continue;
    cv::circle(ring_only, cv::Point(int(std::lround(c.x())), int(std::lround(c.y()))),
               int(std::lround(r)), cv::Scalar(0), cv::FILLED);
  }
  cv::Mat ring;
  cv::resize(ring_only, ring, window.size(), 0, 0, cv::INTER_AREA);
  // Ink level: the darkest tenth of the outline's pixels.
  std::vector<float> values;
  for (int y = 0; y < window.height; ++y) {
    for (int x = 0; x < window.width; ++x) {
      if (inside.at<uint8_t>(y, x) > 127)
        values.push_back(gray.at<float>(window.y + y, window.x + x));
    }
  }
  if (values.empty()) {
    // An outline thinner than a pixel: its most covered pixels.
    for (int y = 0; y < window.height; ++y) {
      for (int x = 0; x < window.width; ++x) {
        if (inside.at<uint8_t>(y, x) > 0)
          values.push_back(gray.at<float>(window.y + y, window.x + x));
      }
    }
  }
  if (values.empty()) return false;
  const size_t tenth = values.size() / 10;
  std::nth_element(values.begin(), values.begin() + tenth, values.end());
  const double level = values[tenth];
  double area = 0, ink = 0, sx = 0, sy = 0, ring_area = 0, ring_ink = 0, contrast = 0;
  for (int y = 0; y < window.height; ++y) {
    for (int x = 0; x < window.width; ++x) {
      const int gx = window.x + x, gy = window.y + y;
      const double b = background.at<float>(gy - origin.y, gx - origin.x);
      const double cov =
          std::clamp((b - gray.at<float>(gy, gx)) / std::max(1e-6, b - level), 0.0, 1.0);
      const double w_in = inside.at<uint8_t>(y, x) / 255.0, w_ring = ring.at<uint8_t>(y, x) / 255.0;
      area += w_in;
      ink += w_in * cov;
      sx += w_in * cov * gx;
      sy += w_in * cov * gy;
      contrast += w_in * (b - level);
      ring_area += w_ring;
      ring_ink += w_ring * cov;
    }
  }
  if (area <= 0 || ink <= 0) return false;
  if (contrast / area < options.min_contrast) return false;
  if (ink < options.min_ink * area) return false;
  if (ring_area > 0 && ring_ink > options.max_ring_ink * ring_area) return false;
  *center_px = Eigen::Vector2d(sx / ink, sy / ink);
  return true;
}

MultiViewLabelSummary LabelAcrossViews(const MultiViewLabelOptions& options,
                                       const Calibration& calibration,
                                       const MarkerPrior& prior,
                                       const Rigid3d& head_from_rig,
                                       const std::vector<std::vector<std::vector<Dot>>>& detections,
                                       std::vector<Tracks2d>* tracks_in,
                                       const std::vector<PlateLoader>& plates) {
  options.Check();
  std::vector<Tracks2d>& tracks = *tracks_in;
  const int C = int(tracks.size());
  const int M = int(prior.names.size());
  if (int(detections.size()) != C) {
    SINEW_THROW_INPUT() << "LabelAcrossViews: " << C << " cameras of tracks but "
                        << detections.size() << " of detections";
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
      SINEW_THROW_INPUT() << "LabelAcrossViews: camera '" << t.camera
                          << "': " << detections[c].size() << " frames of detections for " << F
                          << " frames of tracks";
    }
    cameras.push_back(&calibration.Get(t.camera));
  }
  // Facing per camera and marker (neutral normals, the rig at head_from_rig).
  std::vector<std::vector<bool>> facing(C, std::vector<bool>(M, true));
  if (prior.normal_in_head.rows() == M) {
    for (int c = 0; c < C; ++c) {
      const Eigen::Vector3d centre_in_head = head_from_rig * cameras[c]->Center();
      for (int m = 0; m < M; ++m) {
        const Eigen::Vector3d x = prior.position_in_head.row(m).transpose();
        facing[c][m] = prior.normal_in_head.row(m).dot((centre_in_head - x).normalized()) >=
                       options.min_facing;
      }
    }
  }
  const bool measure =
      options.measure_missing && !plates.empty() && prior.normal_in_head.rows() == M;
  if (!plates.empty() && int(plates.size()) != C) {
    SINEW_THROW_INPUT() << "LabelAcrossViews: " << C << " cameras of tracks but " << plates.size()
                        << " plate loaders";
  }
  TriangulationOptions tri;
  tri.max_reprojection_px = options.agree_px;
  tri.min_views = options.min_views;
  tri.temporal_gate_px = 0;
  std::vector<MultiViewLabelSummary> per_frame(F);
  ParallelFor(0, F, options.threads, [&](int f) {
    MultiViewLabelSummary& s = per_frame[f];
    // Plates of this frame, loaded when first needed (MeasureDotAt closes them locally).
    std::vector<cv::Mat> gray(C);
    const auto plate = [&](int c) {
      if (gray[c].empty()) gray[c] = PlateGray(plates[c](tracks[c].first_frame + f));
    };
    // Detection taken by each marker per camera on this frame (by position).
    std::vector<std::vector<int>> owner(C);
    // The detection nearest p; with `free_for` >= 0 only those no other marker holds.
    const auto nearest = [&](int c, const Eigen::Vector2d& p, double* distance, int free_for = -1) {
      int best = -1;
      double d_best = std::numeric_limits<double>::infinity();
      const std::vector<Dot>& dots = detections[c][f];
      for (size_t j = 0; j < dots.size(); ++j) {
        if (free_for >= 0 && owner[c][j] >= 0 && owner[c][j] != free_for) continue;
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
    // Two sweeps: a detection another marker held wrongly is free for its marker in the second.
    for (int sweep = 0; sweep < 2; ++sweep) {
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
        s.points += sweep == 0;
        std::vector<bool> agrees(C, false);
        for (size_t k = 0; k < views.size(); ++k) agrees[view_camera[k]] = inlier[k];
        for (int c = 0; c < C; ++c) {
          if (agrees[c] || !facing[c][m]) continue;
          Eigen::Vector2d p;
          if (!cameras[c]->Project(point, &p) || !cameras[c]->InImage(p, options.image_margin_px))
            continue;
          // The nearest detection no other marker holds (a blob and its pieces overlap: another
          // marker may hold the whole while this one's piece is free).
          double d;
          const int j = nearest(c, p, &d, m);
          const bool had = tracks[c].Valid(f, m);
          if (j >= 0 && d <= options.take_px) {
            // Free the detection this marker held, take the one at the projection.
            for (int& o : owner[c]) {
              if (o == m) o = -1;
            }
            owner[c][j] = m;
            tracks[c].x_px(f, m) = detections[c][f][j].center_px.x();
            tracks[c].y_px(f, m) = detections[c][f][j].center_px.y();
            tracks[c].weight(f, m) = 1.0;
            ++(had ? s.replaced : s.added);
          } else if (measure && !had && (j < 0 || d > options.take_px)) {
            // No detection there: measure the dot inside its predicted outline.
            const Eigen::Vector3d n =
                (head_from_rig.rotation.transpose() * prior.normal_in_head.row(m).transpose())
                    .normalized();
            Eigen::Vector3d u = n.cross(Eigen::Vector3d::UnitX());
            if (u.norm() < 0.1) u = n.cross(Eigen::Vector3d::UnitY());
            u.normalize();
            const Eigen::Vector3d v = n.cross(u);
            std::vector<Eigen::Vector2d> outline;
            for (int k = 0; k < 24; ++k) {
              const double t = 2 * M_PI * k / 24;
              Eigen::Vector2d q;
              if (!cameras[c]->Project(
                      point + options.dot_radius_mm * (std::cos(t) * u + std::sin(t) * v), &q))
                break;
              outline.push_back(q);
            }
            if (outline.size() < 24) continue;
            plate(c);
            Eigen::Vector2d centre;
            // Not the dot's surroundings: other detections of about a dot's size (not a merged
            // blob or an eye), and the other pieces of a blob cut at a neck next to it (an eye
            // corner the dot touches).
            const double dot_px = options.dot_radius_mm * cameras[c]->fx /
                                  std::max(1.0, (cameras[c]->cam_from_rig * point).z());
            std::vector<Dot> near_dots;
            for (const Dot& dd : detections[c][f]) {
              if ((dd.center_px - p).norm() >= 4 * dot_px + dd.radius_px) continue;
              const bool dot_sized = !dd.piece && dd.radius_px <= 1.3 * dot_px;
              const bool other_piece = dd.piece && (dd.center_px - p).norm() > dd.radius_px;
              if (dot_sized || other_piece) near_dots.push_back(dd);
            }
            if (!MeasureDotAt(options, gray[c], cv::Mat(), outline, &centre, near_dots))
              continue;
            if ((centre - p).norm() > options.take_px) continue;
            tracks[c].x_px(f, m) = centre.x();
            tracks[c].y_px(f, m) = centre.y();
            tracks[c].weight(f, m) = 1.0;
            ++s.measured;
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
    }
  });
  for (const MultiViewLabelSummary& s : per_frame) {
    total.points += s.points;
    total.added += s.added;
    total.replaced += s.replaced;
    total.removed += s.removed;
    total.measured += s.measured;
  }
  return total;
}

}  // namespace sinew
