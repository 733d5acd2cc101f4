#pragma once
// Anti-aliased overlay drawing on linear float plates (CV_32FC3, channels R, G, B; see
// review/image_io.h). Coordinates are continuous pixels in the rasteriser's convention: pixel
// (x, y) covers [x, x+1) x [y, y+1), so its centre is (x + 0.5, y + 0.5). Each call composites
// once (coverage is the max over its pieces), so polyline joints and dash ends do not darken.
// OpenCV's own LINE_AA only anti-aliases 8-bit images, hence these.

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace sinew {

struct StrokeStyle {
  // Linear RGB.
  Eigen::Vector3f color = Eigen::Vector3f(1.0f, 1.0f, 1.0f);
  // Stroke width in pixels; widths under 1 px draw a 1 px stroke at reduced opacity.
  double width_px = 1.0;
  // 0 (invisible) to 1 (opaque).
  double opacity = 1.0;
  // Dash pattern along the stroke, in pixels: on, off, on, off, ...; empty draws a solid stroke.
  std::vector<double> dash_px;
};

// A straight segment a -> b (round caps).
void DrawLine(cv::Mat* image,
              const Eigen::Vector2d& a,
              const Eigen::Vector2d& b,
              const StrokeStyle& style);
// Connected segments through `points`; `closed` adds the segment back to the first point. The
// dash pattern runs continuously along the whole polyline.
void DrawPolyline(cv::Mat* image,
                  const std::vector<Eigen::Vector2d>& points,
                  bool closed,
                  const StrokeStyle& style);
// Circle outline of radius_px around centre.
void DrawCircle(cv::Mat* image,
                const Eigen::Vector2d& centre,
                double radius_px,
                const StrokeStyle& style);
// Ellipse outline with semi-axes (a along the rotated x axis, b along the rotated y axis),
// rotated by angle_rad (from +x towards +y, i.e. clockwise on the displayed image).
void DrawEllipse(cv::Mat* image,
                 const Eigen::Vector2d& centre,
                 const Eigen::Vector2d& semi_axes_px,
                 double angle_rad,
                 const StrokeStyle& style);
// Filled disc with an anti-aliased rim.
void FillDisc(cv::Mat* image,
              const Eigen::Vector2d& centre,
              double radius_px,
              const Eigen::Vector3f& color,
              double opacity = 1.0);

struct TextStyle {
  // Linear RGB.
  Eigen::Vector3f color = Eigen::Vector3f(1.0f, 1.0f, 1.0f);
  // cv::putText font scale (FONT_HERSHEY_SIMPLEX); 0.5 is about 11 px tall capitals.
  double font_scale = 0.5;
  // Stroke thickness in pixels.
  int thickness = 1;
  double opacity = 1.0;
};
// Text with its baseline's left end at origin_px (cv::putText semantics), anti-aliased.
void DrawText(cv::Mat* image,
              const std::string& text,
              const Eigen::Vector2d& origin_px,
              const TextStyle& style);

}  // namespace sinew
