#pragma once
// Pose step (DESIGN §5.6, paper §B.2): per window, jaw controls c_t (bounded by the training
// range) and eye angles, with strains fixed at 0. Residuals: pseudo-inverse target positions on
// pose-sensitive solve vertices, markers directly under a Huber loss, and temporal acceleration
// (jaw; eyes small or zero). Ceres, SPARSE_NORMAL_CHOLESKY over the window, one thread (windows
// run in parallel), so the result never depends on the thread count.
//
// Jacobians are analytic: every residual of a frame reads one cached Puppet::Evaluate of the
// pose rows (value and ∂/∂θ), recomputed only when θ changes.

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <ceres/ceres.h>
#include <map>
#include <memory>
#include <vector>

#include "calibration/camera.h"
#include "model/puppet.h"
#include "solver/pseudo_inverse.h"

namespace sinew {

struct PoseStepOptions;

// The rows the pose step evaluates: pose-sensitive solve vertices (targets) and every marker's
// triangle vertices.
struct PoseStepModel {
  const Puppet* puppet = nullptr;
  // The pose part of `puppet` without strains (S = 0): with γ fixed at 0 the strain Jacobian
  // (3m × S, the dominant cost of Puppet::Evaluate) is never needed.
  std::shared_ptr<const Puppet> pose_puppet;
  PuppetRows rows;                  // the union of the rows below
  std::vector<int> target_rows;     // rows (into `rows`) with a target residual
  std::vector<int> target_columns;  // matching vertex index into the solve-vertex targets
  // Per marker: rows of its three vertices, and its embedding (barycentrics, offset).
  std::vector<Eigen::Vector3i> marker_rows;
  std::vector<MarkerEmbedding> markers;
  // Markers whose three vertices only the head moves (no LBS weight on the jaw or the eyes; in
  // head space A = I, b = 0): at θ such a marker is Σ_i b_i (T + P(R(θ) − R*))_{v_i} + o, one
  // blended 3 × 30 row block instead of three vertices (on the demo layout 212 of 340 markers).
  // `still_marker_neutral` (3M) and `still_marker_correctives` (3M × 30) hold Σ_i b_i T_{v_i} and
  // Σ_i b_i P_{v_i} of those markers (0 for the others).
  std::vector<char> marker_still;
  Eigen::VectorXd still_marker_neutral;
  Eigen::MatrixXd still_marker_correctives;
  // The rows a PoseFrameEvaluator evaluates per θ: the first `evaluated_rows.size()` rows of
  // `rows` (the target rows and the vertices of markers that are not still), without E.
  PuppetRows evaluated_rows;
  // E on `rows` (3m × S): the unposed strain displacement E·AE'(γ_t, θ_t) held fixed while the
  // pose is solved again (alternation, DESIGN §5.7).
  Eigen::MatrixXd strain_basis;
  // The projected pose step (PoseStepOptions::project_strains), built when the puppet has
  // strains: one row per target vertex (target_rows order), then one per marker, blended from
  // its triangle (Σ_i b_i of T, B_P, W and E: LBS is linear in the weights, so this is the
  // marker's own skinning up to second order in the weights' variation across the triangle);
  // and the Gram matrices EᵀE of the target rows and of all marker rows.
  PuppetRows projection_rows;
  Eigen::MatrixXd projection_target_gram, projection_marker_gram;
  // The projection rows that only the head moves (no LBS weight on the jaw or the eyes; in head
  // space A = I, b = 0) and the others. A still row's unposed residual x − T − P(R(θ) − R*) is
  // linear in the 30 pose features, so the projected cost sums those rows once per frame into
  // feature-sized products and evaluates only the moving rows per θ (on the demo layout 212 of
  // the 340 markers are still). `still_ep` and `still_pp`: Σ E_rᵀP_r (S × 30) and Σ P_rᵀP_r
  // (30 × 30) over the still target rows [0] and the still marker rows [1], unweighted.
  std::vector<int> projection_still, projection_moving;
  PuppetRows projection_moving_rows;
  Eigen::MatrixXd still_ep[2], still_pp[2];
};

// Builds the model: `solve_ids` are the solve vertices (targets are given at these), `markers`
// the embeddings; pose-sensitive vertices are those with jaw + eye LBS weight >= min_weight.
PoseStepModel MakePoseStepModel(const Puppet& puppet, const std::vector<int>& solve_ids,
                                const std::vector<MarkerEmbedding>& markers, double min_weight);

// The marker rows of the projection (the last #markers rows of model.projection_rows).
PuppetRows MarkerProjectionRows(const PoseStepModel& model);

// The unposed pose residual of `rows` at θ against posed positions x (3m, head space):
// y(θ) = A(θ)⁻¹(x − b(θ)) − T − B_P(θ), the displacement the strains would have to supply
// (A, b: the vertices' LBS blend), and on request ∂y/∂θ (3m × 7), with
// ∂(A⁻¹(x − b)) = −A⁻¹(∂A u + ∂b), u = A⁻¹(x − b).
void UnposedPoseResidual(const Puppet& puppet, const PuppetRows& rows, const PoseParameters& theta,
                         const Eigen::VectorXd& posed, Eigen::VectorXd* y, Eigen::MatrixXd* jacobian);

// M(θ, 0) (pose_puppet) on the model's rows with ∂/∂θ, cached on the last θ (exact comparison). Not thread
// safe: one per frame, used by one Ceres problem solved on one thread. With an unposed offset d
// (3m, e.g. the strain displacement E·g of a previous strain step) it evaluates
// LBS(T + B_P(θ) + d, θ) = M(θ, 0) + A(θ) d, with ∂/∂θ including ∂A/∂θ d (d itself held fixed).
class PoseFrameEvaluator {
 public:
  explicit PoseFrameEvaluator(const PoseStepModel* model,
                              const Eigen::VectorXd* unposed_offset = nullptr);
  // Value and, unless `jacobian` is null, Jacobian (× 7) at θ of model->evaluated_rows, indexed
  // like model->rows (3 per row). Both are kept for the next call at the same θ; a value alone
  // (Ceres trying a step) skips the Jacobian's cost.
  void Evaluate(const double* theta, const Eigen::VectorXd** value, const Eigen::MatrixXd** jacobian);
  // Marker k (Σ_i b_i M(θ)_{v_i} + o) and its Jacobian (when `dx` is set; the last Evaluate must
  // have computed the Jacobian) at the θ of the last Evaluate: a still marker from its blended
  // rows (PoseStepModel::marker_still), the others from the evaluated vertices.
  void Marker(int k, Eigen::Vector3d* x, Eigen::Matrix<double, 3, kNumPoseParameters>* dx) const;

 private:
  const PoseStepModel* model_;
  const Eigen::VectorXd* offset_;
  bool valid_ = false;           // value_ is at theta_
  bool jacobian_valid_ = false;  // and jacobian_
  PoseParameters theta_;
  Eigen::VectorXd value_;
  Eigen::MatrixXd jacobian_;
  bool any_still_ = false;             // some marker is still
  Eigen::VectorXd still_offset_;       // per still marker, 3M: Σ_i b_i (T + d)_{v_i} + o
  PoseFeatureVector d_features_;       // R(θ) − R*
  Eigen::MatrixXd features_jacobian_;  // ∂R/∂θ (30 × 7)
};

// w (M(θ)_v − target_v) over the target rows (3·#target_rows residuals, one θ block of 7).
// `target` is 3·#target_rows, in target_rows order.
ceres::CostFunction* MakePoseTargetCost(PoseFrameEvaluator* evaluator, const PoseStepModel* model,
                                        Eigen::VectorXd target, double weight);
// The projected data cost of one frame (variable projection): the strains are eliminated rather
// than held at 0. With y(θ) the unposed residual of the projection rows (UnposedPoseResidual;
// `posed` holds each row's observation: the target, or the marker minus its offset), W the
// per-row weights (`row_weights`, 0 for a missing marker), K = EᵀW²E + ρI (`gram`, factored) and
// g*(θ) = K⁻¹EᵀW²y(θ), the residual is [W(y − E g*); √ρ g*], whose squared norm is
// min_g ‖W(y − E g)‖² + ρ‖g‖²: the pose is judged by what no strain combination explains, so an
// expression is not read as pose. E is constant, so the Jacobian [W(I − E K⁻¹EᵀW²) ∂y;
// √ρ K⁻¹EᵀW² ∂y] is exact. The block does not return that 3R + S residual but 8 numbers with
// the same squared norm and the same Gauss–Newton model (JᵀJ, Jᵀr, from closed forms that never
// build the long residual); their Jacobian is not their derivative (pose_step.cc,
// ProjectedPoseCost). `ridge` is in `gram` already.
ceres::CostFunction* MakeProjectedPoseCost(const PoseStepModel* model, Eigen::VectorXd posed,
                                           Eigen::VectorXd row_weights, const Eigen::MatrixXd& gram, double ridge);
// w (Σ_i b_i M(θ)_{v_i} + o − m) for one marker (3 residuals). SolvePoseWindow puts all of a
// frame's markers, each under its Huber loss, in one compressed block of 8 residuals with the
// same cost and Gauss–Newton model as one block per marker (pose_step.cc, PoseMarkersCost).
ceres::CostFunction* MakePoseMarkerCost(PoseFrameEvaluator* evaluator, const PoseStepModel* model,
                                        int marker, Eigen::Vector3d observed, double weight);
// The markers `markers` (observations `observed`) of one frame, each w (Σ_i b_i M(θ)_{v_i} + o − m)
// under HuberLoss(loss_scale), in one compressed block (8 residuals, no loss function of its own).
ceres::CostFunction* MakePoseMarkersCost(PoseFrameEvaluator* evaluator,
                                         const PoseStepModel* model,
                                         std::vector<int> markers,
                                         std::vector<Eigen::Vector3d> observed,
                                         double weight,
                                         double loss_scale);
// weights ⊙ (θ_{t−1} − 2θ_t + θ_{t+1}) (7 residuals, three θ blocks).
ceres::CostFunction* MakePoseAccelerationCost(const PoseParameters& weights);

// 2D landmarks for the pose step (DESIGN §5.6 (c), (d)): pupil centres and incisor points
// tracked in the plates (pupils2d/, teeth2d/), reprojected through the cameras from head space
// with the stabilisation. Rows are shot-relative frames (0 … F−1).
struct LandmarkObservations {
  std::vector<Camera> cameras;
  // Per camera: F × 4 (x_left, y_left, x_right, y_right) pupil pixels, NaN where not observed.
  std::vector<Eigen::MatrixXd> pupils;
  // Per camera: F × 4 (x_upper, y_upper, x_lower, y_lower) incisor pixels, NaN where not
  // observed; empty when the shot has no teeth tracks. Only the lower incisor carries the pose
  // (the upper teeth are rigid with the head).
  std::vector<Eigen::MatrixXd> teeth;
  std::vector<Rigid3d> head_from_rig;  // F; x_in_head = head_from_rig * x_in_rig
  std::vector<bool> head_valid;        // F; frames whose stabilisation failed carry no 2D terms
  int num_frames() const { return int(head_from_rig.size()); }
  // Throws InputError on inconsistent sizes.
  void Check(int num_frames) const;
};

// w (π_c(cam_from_head · (e + R(yaw, pitch) (0, 0, d))) − observed) for one eye and camera (2
// residuals, one θ block; autodiff through the one templated projection, distortion included).
ceres::CostFunction* MakePupilCost(const Camera& camera, const Rigid3d& cam_from_head, const Eigen::Vector3d& eye_centre,
                                   double pupil_distance_mm, int eye, const Eigen::Vector2d& observed, double weight);

// w (π_c(cam_from_head · J(θ) x) − observed) for the lower incisor x (rest, head space) carried by
// the jaw joint's transform J(θ) (the jaw RBF, Puppet::EvaluatePose) in one camera (2 residuals,
// one θ block; the projection's derivative by Jets, the joint's in closed form).
ceres::CostFunction* MakeTeethCost(const Puppet* puppet,
                                   const Camera& camera,
                                   const Rigid3d& cam_from_head,
                                   const Eigen::Vector3d& incisor_rest,
                                   const Eigen::Vector2d& observed,
                                   double weight);

struct PoseWindowResult {
  std::vector<PoseParameters> theta;
  int iterations = 0;
  double cost = 0;
};

// One window: `targets` n × 3·#solve_ids (stacked solve-vertex targets), `markers` n × 3M,
// `visible` n × M. Started from `initial` (n poses) when given, else from the rest pose;
// `unposed_offsets` (n vectors of 3m, model rows) are held-fixed strain displacements.
// `jaw_keys` (window-relative frame → jaw controls) are hard constraints: those frames' jaw
// controls are set to the key and held constant (eyes stay free). `landmarks` (rows first_row …
// first_row + n − 1 are this window) add the 2D pupil terms when the puppet knows its pupils and
// the lower-incisor terms when it knows its incisors.
PoseWindowResult SolvePoseWindow(const PoseStepModel& model,
                                 const Eigen::MatrixXd& targets,
                                 const Eigen::MatrixXd& markers,
                                 const VisibilityMask& visible,
                                 double fps,
                                 const PoseStepOptions& options,
                                 const std::vector<PoseParameters>* initial = nullptr,
                                 const std::vector<Eigen::VectorXd>* unposed_offsets = nullptr,
                                 const std::map<int, Eigen::Vector3d>* jaw_keys = nullptr,
                                 const LandmarkObservations* landmarks = nullptr,
                                 int first_row = 0);

}  // namespace sinew
