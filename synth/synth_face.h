#pragma once
// The synthetic actor (DESIGN §6): geometry, embedded muscle curves and markers, and its own
// ground-truth face physics, deliberately unlike the model sinew learns (nonlinear jaw rig with
// condyle translation, saturating vector muscles and sphincters applied in sequence, skin sliding
// over the skull, a volume-preserving bulge, screw-interpolated jaw skinning with thinning).

#include <cstdint>
#include <string>
#include <vector>

#include "core/mesh.h"
#include "core/rigid.h"
#include "model/actor.h"
#include "model/dataset.h"
#include "synth/character_morph.h"
#include "synth/face_surface.h"

namespace sinew::synth {

struct SynthFaceOptions {
  // Approximate skin vertex count (~2,000 to 85,000+).
  int vertices = 3000;
  // Number of muscle curves (fibres first, then orthogonal volume curves).
  int muscles = 178;
  // Number of painted markers (includes the stable ones).
  int markers = 340;
  uint64_t seed = 1;
  // Face proportions; a "second face" varies these.
  FaceShape shape;
  // Triangulation pattern of grid cells: 0 alternating diagonals, 1 all one way, 2 random.
  int triangulation = 0;
  // A character's stylising morph of this face's anatomy (identity: the actor). Its anchors are
  // set from the face (eye centres, mouth centre); the physics runs on the morphed skull,
  // attachments, pivot and eyes, with muscle amplitudes scaled by the morph's local size change.
  // The grid, and so the vertex topology, is the unmorphed face's.
  CharacterMorph morph;
  void Check() const;  // throws InputError naming the bad field
};

// One frame of the ground-truth face: controls, eye angles and actuator activations in [0, 1].
struct FaceState {
  Eigen::Vector3d jaw = Eigen::Vector3d::Zero();  // open, lateral, protrusion
  Eigen::Vector2d eye_left = Eigen::Vector2d::Zero();   // yaw, pitch (rad)
  Eigen::Vector2d eye_right = Eigen::Vector2d::Zero();
  Eigen::VectorXd activation;  // one per actuator
};

enum class ActuatorType { kLinear, kSphincter, kLidClose, kLidRaise };

struct Actuator {
  std::string name;
  ActuatorType type = ActuatorType::kLinear;
  MuscleRegion region = MuscleRegion::kLower;
  MuscleSide side = MuscleSide::kCenter;
  std::string mirror;             // name of the other side's actuator
  Eigen::Vector2d attachment_xy;  // base coordinates (linear) or centre (sphincter)
  Eigen::Vector2d insertion_xy;   // linear: skin insertion; sphincter: semi-axes
  double attachment_depth_mm = 12.0;
  double width_mm = 8.0;          // lateral falloff (linear) or ring width (sphincter, relative)
  double amplitude_mm = 5.0;      // displacement at full activation
  double protrusion_mm = 0.0;     // sphincters: forward push (pucker)
  int fibres = 1;                 // muscle curves along this actuator
  double fibre_spread_mm = 4.0;   // spacing of parallel fibres
  // Precomputed support: vertex ids and falloff weights at rest.
  std::vector<int> support;
  std::vector<double> weight;
};

class SynthFace {
 public:
  explicit SynthFace(const SynthFaceOptions& options);

  const SynthFaceOptions& options() const { return options_; }
  const FaceSurface& surface() const { return surface_; }
  // The actor package (neutral, parts, joints, ranges, muscles, markers, landmarks, mask).
  const Actor& actor() const { return actor_; }
  const std::vector<Actuator>& actuators() const { return actuators_; }
  int num_actuators() const { return int(actuators_.size()); }
  int ActuatorIndex(const std::string& name) const;  // -1 if absent
  FaceState NeutralState() const;

  // Ground truth: skin vertices (#V x 3, head space) for a state.
  Eigen::MatrixX3d Evaluate(const FaceState& state) const;
  // The nonlinear jaw rig: controls -> head_from_jaw (x' = R (x - pivot) + pivot + t).
  Rigid3d JawTransform(const Eigen::Vector3d& controls) const;
  // Controls clamped to the Posselt-like envelope.
  Eigen::Vector3d ClampJaw(const Eigen::Vector3d& controls) const;
  // Rigid transform of each joint for a state, as x' = T x in head space (Joint order).
  std::vector<Rigid3d> JointTransforms(const FaceState& state) const;
  // The pose record written to poses.json.
  FramePose Pose(const FaceState& state) const;
  // The incisor tip (lower central incisors' edge) in head space for a jaw state.
  Eigen::Vector3d IncisorTip(const Eigen::Vector3d& controls) const;
  // Whether vertex v belongs to the lower lip side of the mouth slit.
  bool IsLowerLip(int v) const { return lower_lip_[v]; }
  // The morph with its anchors, and the jaw pivot (head space, mm) after it.
  const CharacterMorph& morph() const { return morph_; }
  const Eigen::Vector3d& jaw_pivot() const { return jaw_pivot_; }

 private:
  void BuildMesh();
  void BuildParts();
  void BuildActuators();
  void BuildMuscles();
  void BuildMarkers();
  void BuildLandmarks();
  // Locates a base-coordinate point on the skin; `lower_side` picks the lower-lip copy at the
  // mouth slit. Returns false inside a hole or off the grid.
  bool Locate(double x, double y, bool lower_side, SurfacePoint* point) const;
  int NearestVertex(double x, double y, bool lower_side) const;

  // The morphed skin point S(u, v).
  Eigen::Vector3d Point(double u, double v) const { return morph_.Apply(surface_.Point(u, v)); }

  SynthFaceOptions options_;
  FaceSurface surface_;
  CharacterMorph morph_;
  Eigen::Vector3d jaw_pivot_;
  double eye_follow_scale_[2] = {1.0, 1.0};   // lid follow (mm per rad) relative to the actor's
  std::vector<Eigen::Vector2d> centre_xy_;    // per actuator: sphincter/lid centre after the morph
  Actor actor_;
  std::vector<Actuator> actuators_;

  // Grid.
  int nu_ = 0, nv_ = 0, mouth_row_ = 0;
  std::vector<double> grid_u_, grid_v_;
  std::vector<int> grid_vertex_;        // (row * nu + col) -> vertex id or -1
  std::vector<int> grid_lower_vertex_;  // lower-lip copy of a slit vertex or -1
  std::vector<int> cell_faces_;         // (row * (nu-1) + col) * 2 + k -> face id or -1

  // Per vertex (rest).
  std::vector<Eigen::Vector2d> uv_;
  std::vector<bool> lower_lip_;
  Eigen::MatrixX3d rest_, normal_, tangent_u_, tangent_v_, suu_, suv_, svv_;
  std::vector<Eigen::Matrix<double, 2, 3>> tangent_pinv_;
  Eigen::VectorXd rest_area_, jaw_weight_, lid_upper_[2], lid_lower_[2], thin_weight_;
};

}  // namespace sinew::synth
