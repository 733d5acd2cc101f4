#include "synth/character_morph.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace sinew::synth {

bool CharacterMorph::IsIdentity() const {
  return eye_scale == 1.0 && mouth_width_scale == 1.0 && jaw_length_mm == 0.0 && head_width_scale == 1.0;
}

Eigen::Vector3d CharacterMorph::Apply(const Eigen::Vector3d& p_in) const {
  if (IsIdentity()) return p_in;
  Eigen::Vector3d p = p_in;
  if (eye_scale != 1.0) {
    Eigen::Vector3d q = p;
    for (int s = 0; s < 2; ++s) {
      const Eigen::Vector3d d = p - eye_centre[s];
      q += (eye_scale - 1.0) * std::exp(-0.5 * d.squaredNorm() / (eye_sigma_mm * eye_sigma_mm)) * d;
    }
    p = q;
  }
  if (mouth_width_scale != 1.0) {
    const double dx = p.x() - mouth_centre.x(), dy = p.y() - mouth_centre.y();
    const double g = std::exp(-0.5 * (dx * dx / (4 * mouth_sigma_mm * mouth_sigma_mm) + dy * dy / (mouth_sigma_mm * mouth_sigma_mm)));
    p.x() += (mouth_width_scale - 1.0) * g * dx;
  }
  if (jaw_length_mm != 0.0) {
    const double t = std::clamp((mouth_centre.y() - p.y()) / jaw_ramp_mm, 0.0, 1.0);
    p.y() -= jaw_length_mm * t * t * (3 - 2 * t);
  }
  p.x() *= head_width_scale;
  return p;
}

Eigen::Matrix3d CharacterMorph::Jacobian(const Eigen::Vector3d& p) const {
  if (IsIdentity()) return Eigen::Matrix3d::Identity();
  const double h = 1e-3;
  Eigen::Matrix3d J;
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d e = h * Eigen::Vector3d::Unit(k);
    J.col(k) = (Apply(p + e) - Apply(p - e)) / (2 * h);
  }
  return J;
}

double CharacterMorph::LocalScale(const Eigen::Vector3d& p) const {
  if (IsIdentity()) return 1.0;
  return std::cbrt(std::max(Jacobian(p).determinant(), 1e-12));
}

void CharacterMorph::Check() const {
  auto positive = [](double v, const char* field) {
    if (!(v > 0 && std::isfinite(v))) SINEW_THROW_INPUT() << "character morph: " << field << " must be > 0, got " << v;
  };
  positive(eye_scale, "eye_scale");
  positive(eye_sigma_mm, "eye_sigma_mm");
  positive(mouth_width_scale, "mouth_width_scale");
  positive(mouth_sigma_mm, "mouth_sigma_mm");
  positive(jaw_ramp_mm, "jaw_ramp_mm");
  positive(head_width_scale, "head_width_scale");
  if (!std::isfinite(jaw_length_mm)) SINEW_THROW_INPUT() << "character morph: jaw_length_mm must be finite";
}

CharacterMorph CharacterMorphPreset(const std::string& name) {
  CharacterMorph m;
  if (name == "identity") return m;
  if (name == "stylised") {
    m.eye_scale = 1.3;
    m.mouth_width_scale = 1.25;
    m.jaw_length_mm = 8.0;
    m.head_width_scale = 1.06;
    return m;
  }
  if (name == "extreme") {
    m.eye_scale = 2.6;
    m.mouth_width_scale = 2.2;
    m.jaw_length_mm = 40.0;
    m.head_width_scale = 1.5;
    return m;
  }
  SINEW_THROW_INPUT() << "--morph: expected identity, stylised or extreme, got '" << name << "'";
}

}  // namespace sinew::synth
