#pragma once
// glTF 2.0 binary export of a solve (DESIGN §4 "Solve": animation.glb), so that any glTF viewer
// replays the puppet M(θ_t, γ_t) = LBS(T + B_P(θ_t) + E · AE'(γ_t, θ_t), θ_t) frame by frame:
//
//   - the skin mesh (node "skin"): POSITION = T, NORMAL of T, JOINTS_0/WEIGHTS_0 = W (the head
//     joint takes 1 − Σ of the other weights, as sinew's displacement-form LBS does), and
//     30 + S morph targets: the pose correctives P (targets "corrective/<joint>/R<r><c>",
//     "corrective/jaw/t<r>") followed by the strain basis E (targets "strain/<muscle>");
//   - a skin over the joints head, jaw, eye_left, eye_right (Joint order): "head" is the root
//     and never moves; jaw and eyes are its children, their rest translation is the pivot
//     (jaw) or eye centre, and inverseBindMatrix_j = translate(−pivot_j), so
//     global_j(t) · inverseBindMatrix_j = joint_from_rest_j(θ_t) exactly (model/lbs.h);
//   - rigid parts (teeth, eyes) as mesh nodes "parts/<name>" parented to their joint with the
//     local transform translate(−pivot_j): they move by PartTransform(part, θ_t);
//   - one animation ("solve") keyed at every frame, time (f − first_frame) / fps seconds: jaw
//     rotation + translation, eye rotations, and the skin node's morph weights
//     [R(θ_t) − R(θ*) (translation entries in metres), AE'(γ_t, θ_t)].
//
// glTF's morph-then-skin semantics are exactly sinew's evaluation order, so at the key times a
// conforming viewer reproduces sinew's meshes to float precision.
//
// Units and axes: glTF is metres, sinew millimetres: every position, delta and translation is
// written in metres (sinew × 0.001). Axes need no change: sinew's head space (+X towards the
// actor's left, +Y up, +Z out of the face) is glTF's convention (+Y up, the asset's front
// faces +Z, right-handed). Names and units are recorded in extras (see docs/export.md).

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/json.h"
#include "export/curves.h"
#include "model/actor.h"
#include "model/puppet.h"

namespace sinew {

enum class GltfInterpolation { kLinear, kStep };
const char* ToString(GltfInterpolation interpolation);  // "LINEAR", "STEP" (the glTF keywords)
// Accepts "linear"/"LINEAR", "step"/"STEP"; throws InputError otherwise.
GltfInterpolation GltfInterpolationFromString(const std::string& name);

struct GltfExportOptions {
  // Sampler interpolation between frames. Both replay the solve exactly at the frame times;
  // LINEAR (slerp for rotations) plays smoothly at other rates, STEP holds each frame.
  GltfInterpolation interpolation = GltfInterpolation::kLinear;
  // glTF animation name.
  std::string animation_name = "solve";

  void Check() const;  // Throws InputError naming the bad field.
};

// A solve's per-frame parameters, as `sinew solve` writes them to curves.json.
struct SolveAnimation {
  double fps = 60;            // > 0
  int first_frame = 0;        // frame number of row 0
  std::vector<PoseParameters> theta;  // F
  Eigen::MatrixXd gamma;              // F × S
  int num_frames() const { return int(theta.size()); }
};

// θ_t and γ_t from curves holding the channels SolveChannels(puppet) (any order; other channels
// are ignored). Throws InputError naming `where` and the first missing channel.
SolveAnimation SolveAnimationFromCurves(const Puppet& puppet, const Curves& curves, const std::string& where);

// Morph target names in glTF order: 30 correctives (pose-feature order of
// model/pose_features.h: "corrective/eye_left/R00" … "corrective/eye_right/R22",
// "corrective/jaw/R00" "R01" "R02" "t0" "R10" … "t2"), then "strain/<muscle>" (S, muscle order).
std::vector<std::string> GltfMorphTargetNames(const Puppet& puppet);

// Morph weights of one frame, in GltfMorphTargetNames order: R(θ) − R(θ*) with the three jaw
// translation entries in metres, then AE'(γ, θ).
Eigen::VectorXd GltfMorphWeights(const Puppet& puppet, const PoseParameters& theta, const Eigen::VectorXd& gamma);

// The .glb bytes. `parts` may be empty (a puppet carries no rigid parts: they come from the
// actor); each part's mesh is in head space (mm) at rest and follows part.joint. `provenance`
// (an object) is copied into asset.extras.sinew.provenance. Throws InputError on inconsistent
// sizes, non-finite values, an empty animation or a bad part.
std::string SerializeGltf(const Puppet& puppet,
                          const std::vector<RigidPart>& parts,
                          const SolveAnimation& animation,
                          const GltfExportOptions& options = GltfExportOptions(),
                          const Json& provenance = Json::object());
// Writes SerializeGltf(...) to `path` atomically.
void WriteGltf(const std::string& path,
               const Puppet& puppet,
               const std::vector<RigidPart>& parts,
               const SolveAnimation& animation,
               const GltfExportOptions& options = GltfExportOptions(),
               const Json& provenance = Json::object());

}  // namespace sinew
