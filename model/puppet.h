#pragma once
// The trained face model ("puppet", paper §5, DESIGN §4, §5.2) and its evaluation
//
//   M(θ, γ) = LBS(T + B_P(θ) + E · AE'(γ, θ), θ)
//
// θ = [c (3 jaw controls: open, lateral, protrusion), eye_left (yaw, pitch), eye_right (yaw,
// pitch)] (7, `kNumPoseParameters`). The jaw transform is the RBF proxy χ (§5.5), taken relative
// to the rest controls c* so that the rest pose θ* = [c*, 0, 0, 0, 0] gives the identity exactly:
// jaw6(c) = χ(c) − χ(c*) = [axis-angle (rad), translation (mm)] about the jaw pivot
// (x' = R (x − pivot) + pivot + t). Eyes rotate about their centres by YawPitchToRotation.
// B_P = P (R(θ) − R(θ*)) with the 30 pose features of model/pose_features.h. AE'(γ, θ) =
// AE(γ, θ) − AE(0, θ) per partition (lower muscles conditioned on c, upper on the four eye
// angles), scattered back into muscle order, so AE'(0, θ) = 0 exactly and M(θ*, 0) = T exactly.
//
// Every evaluation runs on a vertex subset through `PuppetRows` (row blocks of T, W, P, E) or on
// the full mesh, with analytic Jacobians w.r.t. θ (7) and γ (S): the chain rule through LBS,
// the features (rotations differentiated with ceres::Jet), ∂χ/∂c (closed form, JawRbf) and
// ∂AE'/∂γ, ∂AE'/∂θ (closed form, StrainAutoencoder). Stacked vectors are 3m (x0 y0 z0 x1 …).

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "core/mesh.h"
#include "core/rigid.h"
#include "model/actor.h"
#include "model/autoencoder.h"
#include "model/dataset.h"
#include "model/jaw_rbf.h"
#include "model/muscles.h"
#include "model/pose_features.h"

namespace sinew {

constexpr int kNumPoseParameters = 7;
// Offsets into θ.
constexpr int kThetaJaw = 0;       // 3 jaw controls
constexpr int kThetaEyeLeft = 3;   // yaw, pitch (rad)
constexpr int kThetaEyeRight = 5;  // yaw, pitch (rad)
using PoseParameters = Eigen::Matrix<double, kNumPoseParameters, 1>;

PoseParameters MakePoseParameters(const Eigen::Vector3d& jaw_controls,
                                  const Eigen::Vector2d& eye_left,
                                  const Eigen::Vector2d& eye_right);
// θ of a dataset frame (its jaw controls and eye angles).
PoseParameters PoseParametersFromFrame(const FramePose& pose);

// How γ reaches the strain basis: through AE' (the rig, §5.4) or directly (E alone, for
// comparisons and for a puppet without autoencoders).
enum class StrainMapping { kAutoencoder, kLinear };

// The marker-to-mesh prior of DESIGN §5.5: training meshes X ≈ mean + basis c, c ~ N(0, diag(variances)).
struct PcaPrior {
  Eigen::VectorXd mean;       // 3N, head space (mm)
  Eigen::MatrixXd basis;      // 3N x r, orthonormal columns
  Eigen::VectorXd variances;  // r, mm², descending
  int rank() const { return int(variances.size()); }
};

// The strains of the training frames as a Gaussian, γ ~ N(mean, covariance): the refined strains
// of §5.3, which the strain basis was fitted with. The strain step's MAP prior (docs/solver.md,
// "The strain prior"); empty for a puppet trained without it.
struct StrainPrior {
  Eigen::VectorXd mean;        // S
  Eigen::MatrixXd covariance;  // S x S
  bool empty() const { return mean.size() == 0; }
};

// Ranges seen in training (for solver bounds and plausibility).
struct TrainingRanges {
  Eigen::VectorXd strain_min, strain_max;  // S
  Eigen::Vector3d jaw_controls_min = Eigen::Vector3d::Zero(), jaw_controls_max = Eigen::Vector3d::Zero();
  // [yaw_l, pitch_l, yaw_r, pitch_r], rad.
  Eigen::Vector4d eye_min = Eigen::Vector4d::Zero(), eye_max = Eigen::Vector4d::Zero();
};

struct PuppetMuscle {
  std::string name;
  MuscleRegion region = MuscleRegion::kLower;
  MuscleSide side = MuscleSide::kCenter;
  std::string mirror;  // "" if none
};

// Joint transforms at θ and, on request, their derivatives.
struct PoseEvaluation {
  PoseParameters theta = PoseParameters::Zero();
  Eigen::Matrix<double, 6, 1> jaw6 = Eigen::Matrix<double, 6, 1>::Zero();  // χ(c) − χ(c*)
  std::vector<Rigid3d> joint_from_rest = std::vector<Rigid3d>(kNumJoints);  // Joint order
  PoseFeatureVector features = PoseFeatureVector::Zero();                   // R(θ)
  bool has_derivatives = false;
  // ∂[R_j | t_j] (row-major 3x4 as 12) / ∂θ per joint, and ∂R(θ)/∂θ.
  std::vector<Eigen::Matrix<double, 12, kNumPoseParameters>> d_transform =
      std::vector<Eigen::Matrix<double, 12, kNumPoseParameters>>(kNumJoints,
          Eigen::Matrix<double, 12, kNumPoseParameters>::Zero());
  Eigen::Matrix<double, kNumPoseFeatures, kNumPoseParameters> d_features =
      Eigen::Matrix<double, kNumPoseFeatures, kNumPoseParameters>::Zero();
};

// P ∂R(θ)/∂θ (P: rows x 30 pose correctives, D: PoseEvaluation::d_features) without D's zeros:
// each feature depends on one joint, so θ's columns sharing a range of non-zero feature rows are
// one product with that slice of P (about a third of the dense product's multiply-adds).
Eigen::MatrixXd PoseFeatureJacobianProduct(
    const Eigen::Ref<const Eigen::MatrixXd>& P,
    const Eigen::Matrix<double, kNumPoseFeatures, kNumPoseParameters>& D);

// Row blocks of the model for a vertex subset (markers, solve vertices), precomputed once.
struct PuppetRows {
  std::vector<int> vertex_ids;       // m ids into the full mesh
  Eigen::VectorXd neutral;           // 3m, T
  Eigen::MatrixXd lbs_weights;       // m x 4, W
  Eigen::MatrixXd pose_correctives;  // 3m x 30, P
  Eigen::MatrixXd strain_basis;      // 3m x S, E
  int size() const { return int(vertex_ids.size()); }
};

// ∂M/∂θ (3m x 7) and ∂M/∂γ (3m x S).
struct PuppetJacobians {
  Eigen::MatrixXd d_theta;
  Eigen::MatrixXd d_gamma;
};

class Puppet {
 public:
  // ---- Data (public: the trainer fills it, the reader validates it). ----
  std::string name = "actor";
  Eigen::MatrixX3d neutral;  // N x 3, T (mm, head space)
  FaceMatrix faces;          // skin topology
  std::vector<int> face_mask;
  std::vector<PuppetMuscle> muscles;  // S, strain order
  std::vector<Eigen::Vector3d> joint_rest_positions = std::vector<Eigen::Vector3d>(kNumJoints, Eigen::Vector3d::Zero());
  std::vector<ControlRange> jaw_controls;  // 3
  ControlRange eye_yaw{"yaw", -0.6, 0.6}, eye_pitch{"pitch", -0.5, 0.4};
  Eigen::Vector3d rest_jaw_controls = Eigen::Vector3d::Zero();  // c*
  // The lateral and protrusion controls the training poses show at each opening o, as
  // quadratics a + b·o + c·o² (rows lateral, protrusion; columns a, b, c): a jaw's condyles slide
  // forward as it opens, so "no protrusion" is not the rest value once the mouth is open. The pose
  // step's jaw prior is centred here. Zero with a = c* when unknown (puppet.json "jaw_coupling").
  Eigen::Matrix<double, 2, 3> jaw_coupling = Eigen::Matrix<double, 2, 3>::Zero();
  // The coupled lateral and protrusion at opening `open`, and their derivative in it.
  Eigen::Vector2d CoupledJaw(double open, Eigen::Vector2d* d_open = nullptr) const;
  // Distance (mm) from each eye's centre to its pupil centre along the gaze (+Z at rest), for the
  // pose step's 2D pupil terms; 0 when unknown (then pupil tracks are not used). [left, right].
  double pupil_distance_mm[2] = {0.0, 0.0};
  // Rest incisor points (head space, mm; IncisorPoint of the actor's teeth parts) [upper, lower],
  // for the pose step's 2D teeth terms: the lower one moves with the jaw joint. NaN when unknown
  // (then teeth tracks are not used).
  Eigen::Vector3d incisor_mm[2] = {Eigen::Vector3d::Constant(std::nan("")),
                                   Eigen::Vector3d::Constant(std::nan(""))};
  bool has_incisor(int i) const { return incisor_mm[i].allFinite(); }
  TrainingRanges training_ranges;
  Eigen::MatrixXd lbs_weights;       // N x 4
  Eigen::MatrixXd pose_correctives;  // 3N x 30
  Eigen::MatrixXd strain_basis;      // 3N x S
  StrainAutoencoder ae_lower, ae_upper;  // may be empty: AE' is then the identity
  // How the rig's γ reaches E: g = γ (kLinear) or g = AE'(γ, θ) (kAutoencoder, paper §5.4).
  // With kLinear, AE' is the identity everywhere (ProjectStrains and its derivatives) and the
  // autoencoders stay in the puppet, unused by M(θ, γ). puppet.json "strain_mapping"; a puppet
  // without the entry maps through its autoencoders. docs/model.md, "Strain mapping".
  StrainMapping strain_mapping = StrainMapping::kAutoencoder;
  // The autoencoder of a partition that M(θ, γ) applies, or null (identity).
  const StrainAutoencoder* MappingAutoencoder(MuscleRegion region) const;
  JawRbf jaw_rbf;
  PcaPrior prior;
  StrainPrior strain_prior;
  Eigen::MatrixXd facs_shapes;  // 3N x K head-space delta shapes V − T of training frames (§5.9)
  std::string content_hash;     // set by WritePuppet / ReadPuppet

  int num_vertices() const { return int(neutral.rows()); }
  int num_strains() const { return int(muscles.size()); }
  // Muscle indices of each partition, in muscle order (computed from `muscles`).
  std::vector<int> PartitionIndices(MuscleRegion region) const;
  // Throws InputError naming the field when sizes are inconsistent or values non-finite.
  void Validate(const std::string& name) const;

  // ---- Evaluation. ----
  // Joint transforms (joint_from_rest, head = identity) at θ; derivatives on request.
  PoseEvaluation EvaluatePose(const PoseParameters& theta, bool derivatives = false) const;
  std::vector<Rigid3d> JointTransforms(const PoseParameters& theta) const;
  // The rigid motion of a part (teeth_lower: jaw, eyes: their rotation, others: identity).
  Rigid3d PartTransform(const RigidPart& part, const PoseParameters& theta) const;
  // The jaw transform χ(c) − χ(c*) as [axis-angle, translation] about the pivot.
  Eigen::Matrix<double, 6, 1> JawTransform6(const Eigen::Vector3d& controls) const;

  // AE'(γ, θ) in muscle order (S); optional ∂/∂γ (S x S) and ∂/∂θ (S x 7).
  Eigen::VectorXd ProjectStrains(const Eigen::VectorXd& gamma,
                                 const PoseParameters& theta,
                                 Eigen::MatrixXd* d_gamma = nullptr,
                                 Eigen::MatrixXd* d_theta = nullptr) const;

  // ∂AE'(γ, θ)/∂γ by partition, in float factors through each autoencoder's latent layer: the
  // block on ids[p] (PartitionIndices of the lower, upper partition) is left[p] · right[p]
  // (StrainAutoencoder::JacobianGammaFactors). Between partitions the Jacobian is 0. False, and
  // nothing written, unless both partitions have an autoencoder and together hold every strain.
  struct StrainJacobianFactors {
    std::array<std::vector<int>, 2> ids;
    std::array<Eigen::MatrixXf, 2> left, right;
  };
  bool ProjectStrainsJacobianFactors(const Eigen::VectorXd& gamma,
                                     const PoseParameters& theta,
                                     StrainJacobianFactors* factors) const;

  // vᵀ ∂AE'(γ, θ)/∂γ (S) for a vector v (S), without the S × S Jacobian
  // (StrainAutoencoder::VectorJacobianGamma per partition).
  Eigen::VectorXd ProjectStrainsVjp(const Eigen::VectorXd& gamma,
                                    const PoseParameters& theta,
                                    const Eigen::VectorXd& v) const;

  PuppetRows Rows(const std::vector<int>& vertex_ids) const;
  // M(θ, γ) on the rows, 3m stacked; Jacobians when `jacobians` is non-null.
  Eigen::VectorXd Evaluate(const PuppetRows& rows,
                           const PoseParameters& theta,
                           const Eigen::VectorXd& gamma,
                           PuppetJacobians* jacobians = nullptr,
                           StrainMapping mapping = StrainMapping::kAutoencoder) const;
  // M(θ, γ) on the full mesh (no row copies), N x 3; Jacobians (3N rows) on request.
  Eigen::MatrixX3d EvaluateMesh(const PoseParameters& theta,
                                const Eigen::VectorXd& gamma,
                                PuppetJacobians* jacobians = nullptr,
                                StrainMapping mapping = StrainMapping::kAutoencoder) const;

  // ---- The unposed strain path (DESIGN §5.7). ----
  // T + B_P(θ) + E · g on the rows, g = AE'(γ, θ) or γ (3m).
  Eigen::VectorXd EvaluateUnposed(const PuppetRows& rows,
                                  const PoseParameters& theta,
                                  const Eigen::VectorXd& gamma,
                                  StrainMapping mapping = StrainMapping::kAutoencoder) const;
  // Inverse skinning of posed rows (3m) at θ minus T + B_P(θ): the target y of E g ≈ y.
  Eigen::VectorXd UnposedStrainTarget(const PuppetRows& rows,
                                      const PoseParameters& theta,
                                      const Eigen::VectorXd& posed) const;
};

// G = EᵀE (S x S) of the rows; with b = Eᵀ y the strain cost is gᵀ G g − 2 gᵀ b + yᵀ y.
Eigen::MatrixXd StrainGram(const PuppetRows& rows);

// ---- Files (DESIGN §4): puppet.json (format "sinew.puppet", version 1) plus NPY arrays. ----
// Writes into `dir` (created); large arrays float32 (the neutral float64 so M(θ*, 0) stays
// exact); sets puppet->content_hash. Existing files of the same name are replaced.
void WritePuppet(const std::string& dir, Puppet* puppet);
// Reads and validates format/version, shapes, finiteness and the content hash; throws
// InputError naming the file.
Puppet ReadPuppet(const std::string& dir);

}  // namespace sinew
