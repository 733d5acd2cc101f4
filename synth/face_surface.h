#pragma once
// The synthetic actor's analytic head front (DESIGN §6): a base ellipsoid parameterised by
// (u, v) ∈ [-1, 1]², displaced along its normal by facial features (nose, brows, cheekbones,
// lips, chin, eye sockets). Head space: +Y up, +Z out of the face, +X towards the actor's left.

#include <Eigen/Core>
#include <string>

namespace sinew::synth {

struct FaceShape {
  // Base ellipsoid semi-axes (mm): half width, half height, depth.
  double half_width_mm = 72.0;
  double half_height_mm = 110.0;
  double depth_mm = 95.0;
  // Parameter ranges: azimuth ±max_azimuth, elevation [min_elevation, max_elevation] (radians).
  double max_azimuth = 1.45;
  double min_elevation = -1.2;
  double max_elevation = 1.05;
  // Feature proportions: 1 for the template face; the second-face option varies them.
  double nose_scale = 1.0;
  double eye_spacing_mm = 32.0;   // eye centre distance from the midline
  double eye_height_mm = 28.0;    // eye centre height
  double mouth_height_mm = -35.5; // mouth line height
  double mouth_half_width_mm = 24.0;
  double chin_scale = 1.0;
  double eyeball_radius_mm = 12.0;
};

// Named proportion presets: "template" (the defaults above, the face data/template/ comes from)
// and "B", a second face for the bring-your-own-actor check (docs/actor.md): narrower, longer,
// larger nose and chin, closer and higher eyes, lower and narrower mouth. Throws InputError.
FaceShape FaceShapeVariant(const std::string& name);

// Eye opening (almond) semi-axes, mm.
constexpr double kEyeOpeningHalfWidth = 11.5;
constexpr double kEyeOpeningHalfHeight = 5.0;

class FaceSurface {
 public:
  explicit FaceSurface(const FaceShape& shape = FaceShape());
  const FaceShape& shape() const { return shape_; }

  // Base ellipsoid point and outward unit normal at (u, v).
  void Base(double u, double v, Eigen::Vector3d* point, Eigen::Vector3d* normal) const;
  // Feature displacement (mm, along the base normal) at base coordinates (x, y).
  double Displacement(double x, double y) const;
  // Skin point S(u, v).
  Eigen::Vector3d Point(double u, double v) const;
  // Parameters of the base point with front coordinates (x, y); false outside the domain.
  bool Invert(double x, double y, double* u, double* v) const;

  // Eye opening test in base (x, y): < 1 inside the almond of either eye.
  double EyeOpeningRadius(double x, double y, int* side = nullptr) const;
  Eigen::Vector2d EyeCenterXY(int side) const;  // side 0 = left (+X), 1 = right (-X)
  // Eyeball centre in head space; the lids wrap onto the eyeball around the opening.
  const Eigen::Vector3d& EyeballCenter(int side) const { return eyeball_center_[side]; }

 private:
  // Skin point before the lids wrap onto the eyeballs.
  Eigen::Vector3d UnwrappedPoint(double u, double v) const;

  FaceShape shape_;
  Eigen::Vector3d eyeball_center_[2];
};

}  // namespace sinew::synth
