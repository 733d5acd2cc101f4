#pragma once
// A stylising morph of a face's anatomy (issue 25, docs/character.md): the smooth space warp Φ
// that turns an actor's head into a character's — larger eyes, a wider mouth, a longer jaw,
// a wider head. The synthetic face and the ICT world build a character by running their own
// expression physics on Φ of their anatomy (skull, attachments, pivots, sculpted deltas), so a
// character's ground truth is the same physics on other anatomy, not the actor's motion copied.
//
//   Φ = head width ∘ jaw ∘ mouth ∘ eyes, applied in that order (eyes first), head space (mm):
//   eyes:  p += (eye_scale − 1) g_e(p) (p − c_e),       g_e = exp(−½ |p − c_e|² / σ_e²)
//   mouth: p.x += (mouth_width_scale − 1) g_m(p) (p.x − c_m.x),
//          g_m = exp(−½ ((p.x − c_m.x)² / (2σ_m)² + (p.y − c_m.y)² / σ_m²))
//   jaw:   p.y −= jaw_length_mm · smoothstep(0, jaw_ramp_mm, c_m.y − p.y)
//   head:  p.x *= head_width_scale
// The identity (all scales 1, jaw 0) returns its input bit for bit.

#include <Eigen/Core>
#include <string>

namespace sinew::synth {

struct CharacterMorph {
  double eye_scale = 1.0;           // eye regions about each eye centre
  double eye_sigma_mm = 22.0;
  double mouth_width_scale = 1.0;   // x about the mouth centre
  double mouth_sigma_mm = 22.0;
  double jaw_length_mm = 0.0;       // skin below the mouth moves down by up to this
  double jaw_ramp_mm = 45.0;
  double head_width_scale = 1.0;
  // Anatomy it acts on (head space, mm): eye centres (left +X, right), the mouth centre.
  Eigen::Vector3d eye_centre[2] = {Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  Eigen::Vector3d mouth_centre = Eigen::Vector3d::Zero();

  bool IsIdentity() const;
  Eigen::Vector3d Apply(const Eigen::Vector3d& p) const;
  // ∂Φ/∂p (central differences, 1e-3 mm).
  Eigen::Matrix3d Jacobian(const Eigen::Vector3d& p) const;
  // Local size change, det(∂Φ/∂p)^(1/3).
  double LocalScale(const Eigen::Vector3d& p) const;
  void Check() const;  // throws InputError naming the bad field
};

// Named presets: "identity", "stylised" (eyes ×1.3, mouth ×1.25 wide, jaw 8 mm longer, head ×1.06
// wide), "extreme" (far outside a human's proportions: eyes ×2.6, mouth ×2.2, jaw 40 mm). Anchors
// are left at zero for the face to set. Throws InputError.
CharacterMorph CharacterMorphPreset(const std::string& name);

}  // namespace sinew::synth
