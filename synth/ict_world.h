#pragma once
// The real-face world (issue 23, docs/synth.md "The ICT world"): a ground truth built on the
// scanned ICT-FaceKit head (../shared/data/ict). A person is mixed from ICT's identity modes; a
// frame drives ICT's 53 sculpted expression shapes through physics of sinew's own that no rig is
// trained on linearly:
//   - saturating responses (tanh) of each shape's activation;
//   - a tissue limit: a vertex's combined displacement saturates at a little more than the
//     largest any single shape gives it;
//   - volume preservation: skin that the expression compresses bulges along its normal;
//   - skin sliding over the skull: on the forehead and scalp the motion normal to the bone is
//     damped;
//   - a rigid jaw about the hinge of ICT's jawOpen (found from its lower teeth), with lateral
//     and protrusion rotations and the condyles sliding forward on wide opening; the skin follows
//     with per-vertex weights by screw interpolation (not a blend of matrices), plus the sculpted
//     jawOpen detail scaled with the opening;
//   - lip contact: the lower lip cannot rise through the upper;
//   - eyeballs that rotate about their sclera's centre, with the lids following the gaze through
//     ICT's eyeLook shapes and blinks through eyeBlink.
// It is delivered as a studio would: the whole head as one OBJ in centimetres with a parts file
// and landmark ids, a jaw-open shape, per-clip skin meshes and poses (jaw as matrices, eyes as
// rotations); held-out shots as labelled C3D markers with a name map. sinew reads them through
// `actor import`, `dataset import` and `shot import`.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "core/mesh.h"
#include "core/rigid.h"
#include "model/dataset.h"
#include "synth/character_morph.h"

namespace sinew::synth {

struct IctWorldOptions {
  std::string ict_dir;  // ICT-FaceKit files (generic_neutral_mesh.obj, *_deltas.npy, ...)
  // The person: identity modes 0..identity_modes-1 with weights uniform in ±identity_range,
  // from this seed (0: the generic head).
  uint64_t person_seed = 1;
  int identity_modes = 10;
  double identity_range = 1.5;
  // A character's stylising morph of the person (identity: none), anchored at the person's eye
  // centres and mouth landmarks: the head is Φ(neutral) and each sculpted expression shape
  // δ becomes Φ(x + δ) − Φ(x), before anything else is derived (the jaw hinge from the morphed
  // lower teeth, jaw weights, tissue limits, lip contact, eyeballs), so the physics runs on the
  // character's anatomy. Not part of world.json.
  CharacterMorph morph;
  void Check() const;  // throws InputError naming the bad field
};

// One frame: activations in [0, 1] per ICT expression (jaw and gaze shapes are driven by the
// rigs below and ignored here), the jaw (open angle rad, lateral rad, protrusion mm) and eyes.
struct IctState {
  Eigen::VectorXd activation;
  Eigen::Vector3d jaw = Eigen::Vector3d::Zero();
  Eigen::Vector2d eye_left = Eigen::Vector2d::Zero(), eye_right = Eigen::Vector2d::Zero();  // yaw, pitch
};

class IctWorld {
 public:
  explicit IctWorld(const IctWorldOptions& options);

  const IctWorldOptions& options() const { return options_; }
  int num_vertices() const { return int(neutral_.rows()); }  // the whole head (26,719)
  int num_skin_vertices() const { return kSkinVertices; }
  const TriMesh& neutral_mesh() const { return mesh_; }      // the person at rest, mm
  const std::vector<std::string>& expression_names() const { return names_; }
  int Expression(const std::string& name) const;  // -1 if absent
  IctState Neutral() const;
  // Expressions the jaw and gaze rigs drive (excluded from free activation).
  bool IsRigDriven(int expression) const;

  // The whole head for a state (#V x 3, head space, mm).
  Eigen::MatrixX3d Evaluate(const IctState& state) const;
  // head_from_jaw for the jaw controls (x' = R x + T).
  Rigid3d JawTransform(const Eigen::Vector3d& jaw) const;
  Eigen::Matrix3d EyeRotation(const Eigen::Vector2d& yaw_pitch) const;
  const Eigen::Vector3d& hinge_point() const { return hinge_point_; }
  double reference_open_rad() const { return reference_open_; }

  static constexpr int kSkinVertices = 14062;  // ICT's face, head, neck, mouth and eye sockets

 private:
  IctWorldOptions options_;
  Eigen::MatrixX3d neutral_;             // mm
  TriMesh mesh_;
  std::vector<std::string> names_;
  std::vector<Eigen::MatrixX3d> deltas_;  // mm
  Eigen::VectorXd limit_mm_;              // tissue limit per vertex
  Eigen::VectorXd jaw_weight_, skull_weight_;
  Eigen::MatrixX3d jaw_detail_;           // jawOpen minus its rigid part, per unit opening
  Eigen::MatrixX3d skin_normals_;
  std::vector<std::vector<int>> neighbours_;  // skin graph
  std::vector<std::pair<int, int>> lip_pairs_;  // (upper, lower) inner-lip vertices in contact at rest
  Eigen::Vector3d hinge_point_ = Eigen::Vector3d::Zero(), eye_centre_[2];
  double reference_open_ = 0.44;
  int jaw_open_ = -1, look_[2][4];  // eyeLook Up, Down, In, Out per eye (L, R)
  int blink_[2] = {-1, -1};
};

struct IctClip {
  std::string name, kind;
  std::vector<IctState> frames;
};
// Dataset clips for about total_frames: range of motion (each shape alone, jaw and gaze
// sweeps), speech-like jaw and lip motion, emotions (named mixes), deterministic for the seed.
std::vector<IctClip> GenerateIctDataset(const IctWorld& world, int total_frames, uint64_t seed);
// A held-out performance: shapes the dataset never combines, co-activated with speech and gaze
// at other rates.
std::vector<IctState> GenerateIctPerformance(const IctWorld& world, int frames, uint64_t seed);

struct IctActorOptions {
  IctWorldOptions world;
  std::string out_dir;     // receives delivery/ and world.json
  int frames = 3000;       // dataset frames
  uint64_t seed = 11;      // of the clips
  int threads = 0;
  void Check() const;
};
// Writes out_dir/delivery/{head.obj, head_parts.json, landmarks.json, jaw_open.obj, poses.json,
// clips/<clip>/meshes.npy} and out_dir/world.json (what `synth shot --face ict` rebuilds from).
void RunIctActor(const IctActorOptions& options);
// The world a RunIctActor out_dir was made with (its world.json).
IctWorldOptions ReadIctWorld(const std::string& world_dir);

struct IctShotOptions {
  std::string world_dir;   // a RunIctActor out_dir
  std::string markers_path;  // markers.json of the imported actor (embedded on the skin)
  std::string out_dir;     // receives delivery/{markers.c3d, name_map.json} and truth/
  int frames = 400;
  uint64_t seed = 21;
  double noise_mm = 0.2;   // Gaussian, per coordinate
  double dropout = 0.0;    // fraction of samples missing (in bursts)
  double outliers = 0.0;   // fraction displaced by 3-10 mm
  double swaps = 0.0;      // fraction carrying a neighbour's label
  int threads = 0;
  void Check() const;
};
// Truth (truth/meshes.npy of the skin, truth/poses.json) and the labelled markers a studio's
// system would deliver: delivery/markers.c3d (labels ICT_<name>, centimetres) and
// delivery/name_map.json.
void RunIctShot(const IctShotOptions& options);

}  // namespace sinew::synth
