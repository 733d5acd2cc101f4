#include "synth/face_surface.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace sinew::synth {
namespace {

double Gauss2(double dx, double dy, double sx, double sy) {
  return std::exp(-0.5 * (dx * dx / (sx * sx) + dy * dy / (sy * sy)));
}
// Width of the fade of the lid shell pull where the normal ray grazes the shell (fraction of r²).
constexpr double kShellGrazeFade = 0.05;

double Smoothstep(double e0, double e1, double x) {
  const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

}  // namespace

FaceShape FaceShapeVariant(const std::string& name) {
  FaceShape s;
  if (name == "template") return s;
  if (name == "B") {
    s.half_width_mm = 68.0;
    s.half_height_mm = 116.0;
    s.depth_mm = 90.0;
    s.nose_scale = 1.3;
    s.eye_spacing_mm = 30.0;
    s.eye_height_mm = 30.5;
    s.mouth_height_mm = -38.5;
    s.mouth_half_width_mm = 21.5;
    s.chin_scale = 1.25;
    return s;
  }
  SINEW_THROW_INPUT() << "--variant: expected template or B, got '" << name << "'";
}

FaceSurface::FaceSurface(const FaceShape& shape) : shape_(shape) {
  for (int side = 0; side < 2; ++side) {
    const Eigen::Vector2d c = EyeCenterXY(side);
    double u = 0, v = 0;
    Invert(c.x(), c.y(), &u, &v);
    // The cornea apex sits just behind the socket surface at the opening centre.
    eyeball_center_[side] = UnwrappedPoint(u, v) - Eigen::Vector3d(0, 0, shape_.eyeball_radius_mm + 0.8);
  }
}

void FaceSurface::Base(double u, double v, Eigen::Vector3d* point, Eigen::Vector3d* normal) const {
  const double phi = u * shape_.max_azimuth;
  const double psi = v >= 0 ? v * shape_.max_elevation : -v * shape_.min_elevation;
  const double a = shape_.half_width_mm, b = shape_.half_height_mm, c = shape_.depth_mm;
  const Eigen::Vector3d p(a * std::sin(phi) * std::cos(psi), b * std::sin(psi),
                          c * std::cos(phi) * std::cos(psi));
  if (point) *point = p;
  if (normal) {
    *normal = Eigen::Vector3d(p.x() / (a * a), p.y() / (b * b), p.z() / (c * c)).normalized();
  }
}

double FaceSurface::Displacement(double x, double y) const {
  const FaceShape& s = shape_;
  const double ax = std::abs(x);
  double h = 0.0;
  // Nose: a ridge from the bridge to the tip, widening and rising towards the tip.
  {
    const double bridge = s.eye_height_mm, tip = -8.0;
    const double t = std::clamp((bridge - y) / (bridge - tip), 0.0, 1.0);
    const double height = (4.0 + 15.0 * std::pow(t, 1.6)) * s.nose_scale;
    const double sigma_x = 4.5 + 3.5 * t;
    double envelope = 1.0;
    if (y > bridge) envelope = std::exp(-0.5 * (y - bridge) * (y - bridge) / 64.0);
    if (y < tip) envelope = std::exp(-0.5 * (y - tip) * (y - tip) / 12.0);
    h += height * envelope * std::exp(-0.5 * x * x / (sigma_x * sigma_x));
    // Tip bulb and alae (nostril wings).
    h += 4.0 * s.nose_scale * Gauss2(x, y - (tip + 3.0), 6.5, 5.0);
    h += 6.0 * s.nose_scale * Gauss2(ax - 13.0, y + 7.0, 5.0, 4.5);
  }
  // Eye sockets.
  h -= 9.0 * Gauss2(ax - s.eye_spacing_mm, y - s.eye_height_mm, 15.0, 10.0);
  // Brow ridge.
  h += 5.0 * Gauss2(0, y - (s.eye_height_mm + 16.0), 1, 5.0) * Smoothstep(4.0, 14.0, ax) *
       (1.0 - Smoothstep(48.0, 62.0, ax));
  // Cheekbones and cheek hollows.
  h += 7.0 * Gauss2(ax - 45.0, y - 6.0, 14.0, 11.0);
  h -= 2.5 * Gauss2(ax - 40.0, y + 22.0, 10.0, 10.0);
  // Lips (upper and lower) with a philtrum groove, and the mentolabial sulcus.
  const double m = s.mouth_height_mm;
  h += 7.0 * Gauss2(x, y - (m + 5.0), 19.0, 5.0);
  h += 6.0 * Gauss2(x, y - (m - 6.0), 17.0, 5.0);
  h -= 1.2 * Gauss2(x, y - (m + 12.0), 3.0, 5.0);
  h -= 2.0 * Gauss2(x, y - (m - 17.0), 16.0, 4.0);
  // Chin.
  h += 8.0 * s.chin_scale * Gauss2(x, y - (m - 37.0), 18.0, 10.0);
  return h;
}

Eigen::Vector3d FaceSurface::UnwrappedPoint(double u, double v) const {
  Eigen::Vector3d p, n;
  Base(u, v, &p, &n);
  return p + Displacement(p.x(), p.y()) * n;
}

Eigen::Vector3d FaceSurface::Point(double u, double v) const {
  Eigen::Vector3d p, n;
  Base(u, v, &p, &n);
  double h = Displacement(p.x(), p.y());
  // Around the eye openings the lids blend onto a shell just outside the eyeball, so the lid
  // margins rest on the globe (no gap to see through at the corners).
  int side;
  const double rho = EyeOpeningRadius(p.x(), p.y(), &side);
  const double w = rho < 1.0 ? 1.0 : std::exp(-std::pow((rho - 1.0) / 0.55, 2));
  if (w > 1e-4) {
    const Eigen::Vector3d b = p - eyeball_center_[side];
    const double r = shape_.eyeball_radius_mm + 0.6;
    const double bn = b.dot(n);
    const double disc = bn * bn - b.squaredNorm() + r * r;
    if (disc > 0) {
      const double h_shell = -bn + std::sqrt(disc);
      // Only pull the skin back onto the shell, never push it out. The pull fades out where the
      // normal ray grazes the shell (disc → 0): switching it off abruptly there tore the surface
      // apart by millimetres beside a narrower face's outer eye corner (a crack that the slide
      // over the skull then turned into a 30 mm excursion of the vertex on it).
      const double graze = Smoothstep(0.0, kShellGrazeFade * r * r, disc);
      if (h_shell < h) h = h + graze * w * (h_shell - h);
    }
  }
  return p + h * n;
}

bool FaceSurface::Invert(double x, double y, double* u, double* v) const {
  const double b = shape_.half_height_mm;
  if (std::abs(y) >= b) return false;
  const double psi = std::asin(y / b);
  const double r = shape_.half_width_mm * std::cos(psi);
  if (std::abs(x) >= r) return false;
  const double phi = std::asin(x / r);
  *u = phi / shape_.max_azimuth;
  *v = psi >= 0 ? psi / shape_.max_elevation : -psi / shape_.min_elevation;
  return std::abs(*u) <= 1 && *v >= -1 && *v <= 1;
}

Eigen::Vector2d FaceSurface::EyeCenterXY(int side) const {
  return Eigen::Vector2d(side == 0 ? shape_.eye_spacing_mm : -shape_.eye_spacing_mm,
                         shape_.eye_height_mm);
}

double FaceSurface::EyeOpeningRadius(double x, double y, int* side) const {
  const int s = x >= 0 ? 0 : 1;
  if (side) *side = s;
  const Eigen::Vector2d c = EyeCenterXY(s);
  const double dx = (x - c.x()) / kEyeOpeningHalfWidth;
  // Almond: the outer corner sits a little higher; the upper lid arcs more than the lower.
  const double lateral = (s == 0 ? dx : -dx);
  double dy = (y - c.y() - 1.2 * lateral) / kEyeOpeningHalfHeight;
  if (dy < 0) dy *= 1.25;
  return std::sqrt(dx * dx + dy * dy);
}

}  // namespace sinew::synth
