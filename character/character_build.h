#pragma once
// `sinew character build` (paper §7.3, supplement §C; issue 25, docs/character.md): a character
// puppet from an actor's package, dataset and puppet and a character's neutral (with teeth, eyes,
// landmarks and region weight maps), sharing the actor's strain space.
//
//   1. Correspondence at cage resolution (Orvalho et al. 2008): RBF warps (character/rbf_warp.h)
//      from the actor's neutral to the character's through cage points (a farthest-point sample of
//      the neutral, the 68 landmarks and the teeth), one over the whole head and one per region
//      of the weight maps (eyes, mouth); vertex v's warp is their blend by its map weights.
//   2. The jaw rig fitted to the character: the pivot through the warp, or (pivot_from_guides),
//      with guide pairs whose jaw turns, fitted to them: the character's jaw-driven skin (the actor puppet's jaw
//      weight ≥ 0.95) in such a guide is R (x − p) + p + t of its neutral, least squares in p with
//      a small pull to the warp's pivot (the hinge axis leaves p free along it); the eye centres
//      from the character's eyeballs when it has them, else through the warp.
//   3. Shape transfer of each actor scan: unpose it with the actor puppet's skinning weights and
//      the frame's joint transforms (W⁻¹(V)), carry its displacement through the warp
//      (C + f(U) − f(T)), add the guide shapes' correction, re-pose with the same jaw and eye
//      rotations about the character's joints: the mandible and inner mouth stay rigid.
//   4. Guide shapes (§7.3.1, §C): an unposed actor scan's displacement, on the mouth map, as a
//      least-squares combination w of the actor guides' displacements; the character's shape gets
//      Σ w_k R_k, R_k = (unposed character guide) − (shape transfer of the actor guide), on the
//      mouth map.
//   5. The character's puppet trained (model/training.h) on the transferred dataset with the
//      actor's strains of each scan (TrainOptions::given_strains): by default the strains the
//      actor's puppet fits to the scan (solver/fit_mesh.h), so the character's strain basis maps
//      the actor rig's coordinates, one solve of E and no refinement; or the actor's curves
//      measured on the scan. The actor's autoencoders are kept unchanged
//      (TrainOptions::autoencoder_puppet_dir, paper Fig. S4).
// The character must share the actor's topology (character.json "topology": "actor").

#include <Eigen/Core>
#include <string>
#include <vector>

#include "character/rbf_warp.h"
#include "core/json.h"
#include "model/actor.h"
#include "model/character_package.h"
#include "model/dataset.h"
#include "model/puppet.h"
#include "model/training.h"

namespace sinew {

// Weight maps "eyes" and "mouth" (N each, in [0, 1]) from 68 landmarks (Multi-PIE order): Gaussian
// falloffs about the eye contours (36-47) and the mouth (48-67) scaled by their widths.
void LandmarkWeightMaps(const Eigen::MatrixX3d& V,
                        const std::vector<int>& landmarks,
                        Eigen::VectorXd* eyes,
                        Eigen::VectorXd* mouth);

struct ShapeTransferOptions {
  // Cage points over the whole head (farthest-point sample, besides landmarks and teeth) and per
  // region of the weight maps.
  int cage_points = 250;
  int region_cage_points = 150;
  // Region warps (eyes, mouth) blended by the weight maps; false: the whole-head warp alone.
  bool use_regions = true;
  // Guide-shape correction (when guides are given).
  bool use_guides = true;
  // Fit the jaw pivot to the guides whose jaw turns (step 2), not only through the warp: shape
  // transfer 0.032 → 0.027 mm on the synthetic pair, 0.312 → 0.343 mm on the ICT pair, whose
  // jaw-driven skin carries sculpted detail (docs/decisions.md).
  bool pivot_from_guides = false;
  // Ridge of the guide weights, relative to the mean diagonal of the guides' Gram matrix.
  double guide_ridge = 1e-2;
  // Carry displacements through the warp's Jacobian at the neutral, J(T) (U − T), instead of
  // f(U) − f(T): 9 multiply-adds a vertex instead of a kernel sum over the cage (docs/character.md).
  bool linear_warp = false;
  // Kernel diagonal of the warps (mm).
  double regularisation_mm = 1e-4;
  // Proportions: the warp's local stretch (singular values of ∂f/∂x on the face, against the
  // median size change). Above `distortion_warn` a warning with the figure; above
  // `distortion_limit`, or a fold (det ≤ 0), an InputError.
  double distortion_warn = 1.6;
  double distortion_limit = 2.5;
  int threads = 0;
  void Check() const;  // throws InputError naming the bad field
};

// How far the character is from the actor's proportions.
struct WarpDistortion {
  double median_scale = 1.0;    // median det(∂f/∂x)^(1/3) over the face
  double max_stretch = 1.0;     // max σ_max / median_scale
  double max_squash = 1.0;      // max median_scale / σ_min
  double min_det = 1.0;         // smallest det(∂f/∂x)
  int worst_vertex = -1;
  double worst() const { return max_stretch > max_squash ? max_stretch : max_squash; }
};

class ShapeTransfer {
 public:
  // Throws InputError (naming `character_name`) when the topologies differ, the warps cannot be
  // fitted, or the character is too far outside the actor's proportions.
  ShapeTransfer(const ShapeTransferOptions& options,
                const Actor& actor,
                const Puppet& actor_puppet,
                const CharacterPackage& character,
                const std::vector<GuidePair>& guides,
                const std::string& character_name);

  // The character's joint rest positions (Joint order; head space, mm).
  const std::vector<Eigen::Vector3d>& character_joints() const { return character_joints_; }
  const WarpDistortion& distortion() const { return distortion_; }
  // Weight map columns (N): eyes, mouth (the character's, or from its landmarks).
  const Eigen::VectorXd& eyes_map() const { return eyes_map_; }
  const Eigen::VectorXd& mouth_map() const { return mouth_map_; }
  int num_guides() const { return int(guide_residuals_.size()); }

  // The character's posed mesh (N x 3) for an actor scan (N x 3) and its pose.
  Eigen::MatrixX3d Transfer(const Eigen::MatrixX3d& actor_mesh, const FramePose& pose, bool guides = true) const;
  // The same pose about the character's joints (jaw transform and eyes as given; they are
  // relative rotations and translations).
  std::vector<Rigid3d> CharacterTransforms(const FramePose& pose) const;
  // A character part (teeth, eyes) for a part missing from the character: the actor's through the
  // whole-head warp.
  TriMesh WarpMesh(const TriMesh& actor_mesh) const;
  Json Report() const;

 private:
  Eigen::MatrixX3d Unpose(const Eigen::MatrixX3d& V, const std::vector<Rigid3d>& t) const;
  Eigen::MatrixX3d Repose(const Eigen::MatrixX3d& U, const std::vector<Rigid3d>& t) const;
  // C + Σ_r b_r (f_r(U) − f_r(T)) on the unposed meshes.
  Eigen::MatrixX3d TransferUnposed(const Eigen::MatrixX3d& U) const;

  ShapeTransferOptions options_;
  Eigen::MatrixX3d actor_neutral_, character_neutral_;
  Eigen::MatrixXd lbs_weights_;  // N x 4, the actor puppet's
  std::vector<Eigen::Vector3d> actor_joints_, character_joints_;
  RbfWarp global_, eyes_, mouth_;
  bool has_regions_ = false;
  Eigen::VectorXd eyes_map_, mouth_map_;
  Eigen::MatrixXd blend_;              // N x 3: global, eyes, mouth
  Eigen::MatrixX3d warped_neutral_[3];  // f_r(T)
  std::vector<Eigen::Matrix3d> jacobian_;  // blended ∂f/∂x at T (linear_warp)
  std::vector<Eigen::MatrixX3d> guide_deltas_, guide_residuals_;  // unposed actor deltas, R_k
  Eigen::MatrixXd guide_solve_;        // K x K: (H + λI)⁻¹
  std::vector<int> guide_rows_;        // vertices with mouth weight (the guide fit)
  WarpDistortion distortion_;
  int cage_size_[3] = {0, 0, 0};
  std::string pivot_source_ = "warp";
  Eigen::Vector3d warp_pivot_ = Eigen::Vector3d::Zero();
};

struct CharacterBuildOptions {
  std::string actor_dir;      // actor package
  std::string dataset_dir;    // the actor's dataset
  std::string puppet_dir;     // the actor's puppet
  std::string character_dir;  // character package (character.json)
  std::string guides_dir;     // guide pairs (guides.json); "" for none
  std::string out_dir;        // receives puppet/, actor/, build_report.json (and dataset/ if kept)
  bool keep_dataset = false;  // keep the transferred dataset in out_dir/dataset
  // The actor's strains of each scan: "fitted" (the actor puppet's fit) or "measured" (its curves).
  std::string strains = "measured";
  // Strain-basis solves of the character's training (1: E against the actor's strains exactly).
  int strain_alternations = 10;
  ShapeTransferOptions transfer;
  // Training of the character (actor_dir, dataset_dir, the strain and autoencoder sources are set
  // by the build).
  TrainOptions train;
  void Check() const;  // throws InputError naming the bad field
};

struct CharacterBuildSummary {
  int vertices = 0, frames = 0, clips = 0, guides = 0;
  WarpDistortion distortion;
  double transfer_seconds = 0, train_seconds = 0, seconds = 0;
  bool warned = false;
  std::string puppet_hash;
};

CharacterBuildSummary RunCharacterBuild(const CharacterBuildOptions& options);

}  // namespace sinew
