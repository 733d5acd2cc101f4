#include "review/draw.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace sinew {
namespace {

constexpr double kPi = 3.14159265358979323846;

void CheckImage(const cv::Mat* image) {
  SINEW_CHECK(image != nullptr);
  SINEW_CHECK(image->type() == CV_32FC3)
      << "overlays draw on CV_32FC3 plates, got type " << image->type();
}

// floor / ceil of `value` clamped to [lo, hi] before the conversion (values may be huge).
int ClampedFloor(double value, int lo, int hi) {
  return static_cast<int>(
      std::clamp(std::floor(value), static_cast<double>(lo), static_cast<double>(hi)));
}
int ClampedCeil(double value, int lo, int hi) {
  return static_cast<int>(
      std::clamp(std::ceil(value), static_cast<double>(lo), static_cast<double>(hi)));
}

// Coverage in [0, 1] over a clipped pixel rectangle of the image; composited once at the end.
class Coverage {
 public:
  Coverage(const cv::Mat& image, double min_x, double min_y, double max_x, double max_y) {
    const int x0 = ClampedFloor(min_x, 0, image.cols), x1 = ClampedCeil(max_x, 0, image.cols);
    const int y0 = ClampedFloor(min_y, 0, image.rows), y1 = ClampedCeil(max_y, 0, image.rows);
    rect_ = cv::Rect(x0, y0, std::max(0, x1 - x0), std::max(0, y1 - y0));
    values_ = cv::Mat1f(rect_.height, rect_.width, 0.0f);
  }
  bool empty() const { return rect_.area() == 0; }

  // Capsule a -> b of half-width `half`; `scale` < 1 for hairlines.
  void AddSegment(const Eigen::Vector2d& a, const Eigen::Vector2d& b, double half, double scale) {
    const double pad = half + 1.0;
    const Eigen::Vector2d d = b - a;
    const double length2 = d.squaredNorm();
    ForPixels(
        std::min(a.x(), b.x()) - pad, std::min(a.y(), b.y()) - pad, std::max(a.x(), b.x()) + pad,
        std::max(a.y(), b.y()) + pad, [&](const Eigen::Vector2d& p) {
          const double t = length2 > 0.0 ? std::clamp((p - a).dot(d) / length2, 0.0, 1.0) : 0.0;
          const double distance = (p - (a + t * d)).norm();
          return std::clamp(half + 0.5 - distance, 0.0, 1.0) * scale;
        });
  }

  void AddDisc(const Eigen::Vector2d& centre, double radius) {
    const double pad = radius + 1.0;
    ForPixels(centre.x() - pad, centre.y() - pad, centre.x() + pad, centre.y() + pad,
              [&](const Eigen::Vector2d& p) {
                return std::clamp(radius + 0.5 - (p - centre).norm(), 0.0, 1.0);
              });
  }

  void Composite(cv::Mat* image, const Eigen::Vector3f& color, double opacity) const {
    const float alpha_scale = static_cast<float>(std::clamp(opacity, 0.0, 1.0));
    for (int y = 0; y < rect_.height; ++y) {
      const float* coverage = values_.ptr<float>(y);
      cv::Vec3f* row = image->ptr<cv::Vec3f>(rect_.y + y) + rect_.x;
      for (int x = 0; x < rect_.width; ++x) {
        const float alpha = coverage[x] * alpha_scale;
        if (alpha <= 0.0f) continue;
        for (int c = 0; c < 3; ++c) row[x][c] = row[x][c] * (1.0f - alpha) + color[c] * alpha;
      }
    }
  }

  cv::Rect rect() const { return rect_; }
  cv::Mat1f& values() { return values_; }

 private:
  template <typename F>
  void ForPixels(double min_x, double min_y, double max_x, double max_y, F coverage_at) {
    const int x0 = ClampedFloor(min_x, rect_.x, rect_.x + rect_.width);
    const int x1 = ClampedCeil(max_x, rect_.x, rect_.x + rect_.width);
    const int y0 = ClampedFloor(min_y, rect_.y, rect_.y + rect_.height);
    const int y1 = ClampedCeil(max_y, rect_.y, rect_.y + rect_.height);
    for (int y = y0; y < y1; ++y) {
      float* row = values_.ptr<float>(y - rect_.y);
      for (int x = x0; x < x1; ++x) {
        const float value = static_cast<float>(coverage_at(Eigen::Vector2d(x + 0.5, y + 0.5)));
        float& stored = row[x - rect_.x];
        stored = std::max(stored, value);
      }
    }
  }

  cv::Rect rect_;
  cv::Mat1f values_;
};

// Position within a dash pattern (on, off, on, ...), advanced along the stroke.
class DashState {
 public:
  explicit DashState(const std::vector<double>& pattern) : pattern_(pattern) {
    for (double& length : pattern_) length = std::max(length, 0.0);
    for (double length : pattern_) total_ += length;
    if (total_ > 0.0) left_ = pattern_[0];
  }
  bool dashed() const { return total_ > 0.0; }
  bool on() const { return index_ % 2 == 0; }
  // Length until the state changes (> 0).
  double Left() {
    while (left_ <= 0.0) {
      index_ = (index_ + 1) % pattern_.size();
      left_ = pattern_[index_];
    }
    return left_;
  }
  void Advance(double distance) {
    if (distance > total_) distance = std::fmod(distance, total_) + total_;  // same phase
    while (distance > 0.0) {
      const double step = std::min(distance, Left());
      left_ -= step;
      distance -= step;
    }
  }

 private:
  std::vector<double> pattern_;
  double total_ = 0.0, left_ = 0.0;
  size_t index_ = 0;
};

// Parameter range [t0, t1] of a -> b inside `rect` (Liang-Barsky); false when it misses.
bool ClipSegment(const Eigen::Vector2d& a,
                 const Eigen::Vector2d& b,
                 const Eigen::AlignedBox2d& rect,
                 double* t0,
                 double* t1) {
  *t0 = 0.0;
  *t1 = 1.0;
  const Eigen::Vector2d d = b - a;
  for (int axis = 0; axis < 2; ++axis) {
    if (d[axis] == 0.0) {
      if (a[axis] < rect.min()[axis] || a[axis] > rect.max()[axis]) return false;
      continue;
    }
    double ta = (rect.min()[axis] - a[axis]) / d[axis];
    double tb = (rect.max()[axis] - a[axis]) / d[axis];
    if (ta > tb) std::swap(ta, tb);
    *t0 = std::max(*t0, ta);
    *t1 = std::min(*t1, tb);
    if (*t0 > *t1) return false;
  }
  return true;
}

// Adds the stroked (optionally dashed) polyline to `coverage`.
void StrokePolyline(const std::vector<Eigen::Vector2d>& points,
                    bool closed,
                    const StrokeStyle& style,
                    Coverage* coverage) {
  const double half = std::max(style.width_px, 1.0) / 2.0;
  const double scale = std::clamp(style.width_px, 0.0, 1.0);
  const int n = static_cast<int>(points.size());
  if (n == 1) {
    coverage->AddSegment(points[0], points[0], half, scale);
    return;
  }
  // Only the part of a segment near the drawn region matters (points may be far off-screen).
  const cv::Rect r = coverage->rect();
  const double pad = half + 2.0;
  const Eigen::AlignedBox2d region(Eigen::Vector2d(r.x - pad, r.y - pad),
                                   Eigen::Vector2d(r.x + r.width + pad, r.y + r.height + pad));
  DashState dash(style.dash_px);
  const int segments = closed ? n : n - 1;
  for (int s = 0; s < segments; ++s) {
    const Eigen::Vector2d& a = points[s];
    const Eigen::Vector2d& b = points[(s + 1) % n];
    const double length = (b - a).norm();
    double t0 = 0.0, t1 = 0.0;
    const bool visible = ClipSegment(a, b, region, &t0, &t1);
    if (!dash.dashed()) {
      if (visible) coverage->AddSegment(a + t0 * (b - a), a + t1 * (b - a), half, scale);
      continue;
    }
    if (!visible) {
      dash.Advance(length);
      continue;
    }
    dash.Advance(t0 * length);
    double at = t0 * length;
    const double end = t1 * length;
    while (at < end) {
      const double step = std::min(dash.Left(), end - at);
      if (dash.on()) {
        coverage->AddSegment(a + (b - a) * (at / length), a + (b - a) * ((at + step) / length),
                             half, scale);
      }
      at += step;
      dash.Advance(step);
    }
    dash.Advance(length - end);
  }
}

std::vector<Eigen::Vector2d> EllipsePoints(const Eigen::Vector2d& centre,
                                           const Eigen::Vector2d& semi_axes,
                                           double angle_rad) {
  const double a = std::abs(semi_axes.x()), b = std::abs(semi_axes.y());
  // Ramanujan's perimeter; about one vertex per 2 px keeps the chord error far below a pixel.
  const double perimeter = kPi * (3 * (a + b) - std::sqrt((3 * a + b) * (a + 3 * b)));
  const int count = std::clamp(static_cast<int>(std::ceil(perimeter / 2.0)), 16, 2048);
  const double c = std::cos(angle_rad), s = std::sin(angle_rad);
  std::vector<Eigen::Vector2d> points(count);
  for (int i = 0; i < count; ++i) {
    const double t = 2.0 * kPi * i / count;
    const double x = a * std::cos(t), y = b * std::sin(t);
    points[i] = centre + Eigen::Vector2d(c * x - s * y, s * x + c * y);
  }
  return points;
}

Coverage CoverageFor(const cv::Mat& image, const std::vector<Eigen::Vector2d>& points, double pad) {
  double min_x = HUGE_VAL, min_y = HUGE_VAL, max_x = -HUGE_VAL, max_y = -HUGE_VAL;
  for (const Eigen::Vector2d& p : points) {
    min_x = std::min(min_x, p.x());
    min_y = std::min(min_y, p.y());
    max_x = std::max(max_x, p.x());
    max_y = std::max(max_y, p.y());
  }
  return Coverage(image, min_x - pad, min_y - pad, max_x + pad, max_y + pad);
}

bool AllFinite(const std::vector<Eigen::Vector2d>& points) {
  for (const Eigen::Vector2d& p : points) {
    if (!p.allFinite()) return false;
  }
  return true;
}

}  // namespace

void DrawPolyline(cv::Mat* image,
                  const std::vector<Eigen::Vector2d>& points,
                  bool closed,
                  const StrokeStyle& style) {
  CheckImage(image);
  if (points.empty() || !AllFinite(points) || !(style.opacity > 0.0)) return;
  Coverage coverage = CoverageFor(*image, points, std::max(style.width_px, 1.0) / 2.0 + 1.0);
  if (coverage.empty()) return;
  StrokePolyline(points, closed, style, &coverage);
  coverage.Composite(image, style.color, style.opacity);
}

void DrawLine(cv::Mat* image,
              const Eigen::Vector2d& a,
              const Eigen::Vector2d& b,
              const StrokeStyle& style) {
  DrawPolyline(image, {a, b}, false, style);
}

void DrawCircle(cv::Mat* image,
                const Eigen::Vector2d& centre,
                double radius_px,
                const StrokeStyle& style) {
  DrawEllipse(image, centre, Eigen::Vector2d(radius_px, radius_px), 0.0, style);
}

void DrawEllipse(cv::Mat* image,
                 const Eigen::Vector2d& centre,
                 const Eigen::Vector2d& semi_axes_px,
                 double angle_rad,
                 const StrokeStyle& style) {
  CheckImage(image);
  if (!centre.allFinite() || !semi_axes_px.allFinite() || !std::isfinite(angle_rad)) return;
  DrawPolyline(image, EllipsePoints(centre, semi_axes_px, angle_rad), true, style);
}

void FillDisc(cv::Mat* image,
              const Eigen::Vector2d& centre,
              double radius_px,
              const Eigen::Vector3f& color,
              double opacity) {
  CheckImage(image);
  if (!centre.allFinite() || !(radius_px > 0.0) || !std::isfinite(radius_px)) return;
  Coverage coverage(*image, centre.x() - radius_px - 1.0, centre.y() - radius_px - 1.0,
                    centre.x() + radius_px + 1.0, centre.y() + radius_px + 1.0);
  if (coverage.empty()) return;
  coverage.AddDisc(centre, radius_px);
  coverage.Composite(image, color, opacity);
}

void DrawText(cv::Mat* image,
              const std::string& text,
              const Eigen::Vector2d& origin_px,
              const TextStyle& style) {
  CheckImage(image);
  if (text.empty() || !origin_px.allFinite()) return;
  int baseline = 0;
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  const int thickness = std::max(1, style.thickness);
  const cv::Size size = cv::getTextSize(text, font, style.font_scale, thickness, &baseline);
  const double pad = thickness + 2.0;
  Coverage coverage(*image, origin_px.x() - pad, origin_px.y() - size.height - pad,
                    origin_px.x() + size.width + pad, origin_px.y() + baseline + pad);
  if (coverage.empty()) return;
  // OpenCV anti-aliases 8-bit images only: render a mask, use it as coverage.
  const cv::Rect rect = coverage.rect();
  cv::Mat1b mask(rect.height, rect.width, uchar{0});
  const cv::Point origin(static_cast<int>(std::lround(origin_px.x())) - rect.x,
                         static_cast<int>(std::lround(origin_px.y())) - rect.y);
  cv::putText(mask, text, origin, font, style.font_scale, cv::Scalar(255), thickness, cv::LINE_AA);
  mask.convertTo(coverage.values(), CV_32F, 1.0 / 255.0);
  coverage.Composite(image, style.color, style.opacity);
}

}  // namespace sinew
