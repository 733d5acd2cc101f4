#include "solver/pose_step.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <map>

#include "core/error.h"
#include "core/rigid.h"
#include "solver/solve.h"

namespace sinew {

PoseStepModel MakePoseStepModel(const Puppet& puppet, const std::vector<int>& solve_ids,
                                const std::vector<MarkerEmbedding>& markers, double min_weight) {
  PoseStepModel model;
  model.puppet = &puppet;
  std::map<int, int> row_of;  // vertex id -> row
  std::vector<int> ids;
  auto add = [&](int v) {
    auto it = row_of.find(v);
    if (it != row_of.end()) return it->second;
    const int r = int(ids.size());
    row_of[v] = r;
    ids.push_back(v);
    return r;
  };
  for (int c = 0; c < int(solve_ids.size()); ++c) {
    const int v = solve_ids[c];
    const double posed = puppet.lbs_weights.row(v).tail(kNumJoints - 1).sum();
    if (posed < min_weight) continue;
    model.target_rows.push_back(add(v));
    model.target_columns.push_back(c);
  }
  // The rows evaluated per θ come first: targets, then the vertices of moving markers.
  const int M = int(markers.size());
  auto head_only = [&](int v) {
    return puppet.lbs_weights.row(v).tail(kNumJoints - 1).cwiseAbs().maxCoeff() == 0;
  };
  model.marker_still.assign(M, 0);
  for (int k = 0; k < M; ++k) {
    const MarkerEmbedding& m = markers[k];
    model.marker_still[k] =
        head_only(m.vertices[0]) && head_only(m.vertices[1]) && head_only(m.vertices[2]);
    if (!model.marker_still[k])
      for (int i = 0; i < 3; ++i) add(m.vertices[i]);
  }
  const int evaluated = int(ids.size());
  for (const MarkerEmbedding& m : markers) {
    model.marker_rows.emplace_back(add(m.vertices[0]), add(m.vertices[1]), add(m.vertices[2]));
  }
  model.markers = markers;
  model.rows = puppet.Rows(ids);
  {
    const int K = int(model.rows.pose_correctives.cols());
    model.still_marker_neutral = Eigen::VectorXd::Zero(3 * M);
    model.still_marker_correctives = Eigen::MatrixXd::Zero(3 * M, K);
    for (int k = 0; k < M; ++k) {
      if (!model.marker_still[k]) continue;
      for (int i = 0; i < 3; ++i) {
        const int r = model.marker_rows[k][i];
        model.still_marker_neutral.segment<3>(3 * k) +=
            markers[k].weights[i] * model.rows.neutral.segment<3>(3 * r);
        model.still_marker_correctives.middleRows<3>(3 * k) +=
            markers[k].weights[i] * model.rows.pose_correctives.middleRows<3>(3 * r);
      }
    }
    PuppetRows& er = model.evaluated_rows;
    er.vertex_ids.assign(ids.begin(), ids.begin() + evaluated);
    er.neutral = model.rows.neutral.head(3 * evaluated);
    er.lbs_weights = model.rows.lbs_weights.topRows(evaluated);
    er.pose_correctives = model.rows.pose_correctives.topRows(3 * evaluated);
    er.strain_basis.resize(3 * evaluated, 0);
  }
  const int nt = int(model.target_rows.size()), S = puppet.num_strains();
  if (S > 0) {
    PuppetRows& pr = model.projection_rows;
    const int R = nt + M;
    pr.vertex_ids.assign(R, -1);
    pr.neutral.setZero(3 * R);
    pr.lbs_weights.setZero(R, model.rows.lbs_weights.cols());
    pr.pose_correctives.setZero(3 * R, model.rows.pose_correctives.cols());
    pr.strain_basis.setZero(3 * R, S);
    auto blend = [&](int to, int row, double w) {
      pr.neutral.segment<3>(3 * to) += w * model.rows.neutral.segment<3>(3 * row);
      pr.lbs_weights.row(to) += w * model.rows.lbs_weights.row(row);
      pr.pose_correctives.middleRows<3>(3 * to) += w * model.rows.pose_correctives.middleRows<3>(3 * row);
      pr.strain_basis.middleRows<3>(3 * to) += w * model.rows.strain_basis.middleRows<3>(3 * row);
    };
    for (int k = 0; k < nt; ++k) {
      pr.vertex_ids[k] = ids[model.target_rows[k]];
      blend(k, model.target_rows[k], 1.0);
    }
    for (int k = 0; k < M; ++k)
      for (int i = 0; i < 3; ++i) blend(nt + k, model.marker_rows[k][i], markers[k].weights[i]);
    model.projection_target_gram = pr.strain_basis.topRows(3 * nt).transpose() * pr.strain_basis.topRows(3 * nt);
    model.projection_marker_gram = pr.strain_basis.bottomRows(3 * M).transpose() * pr.strain_basis.bottomRows(3 * M);
    const int K = int(pr.pose_correctives.cols());
    for (int g = 0; g < 2; ++g) {
      model.still_ep[g] = Eigen::MatrixXd::Zero(S, K);
      model.still_pp[g] = Eigen::MatrixXd::Zero(K, K);
    }
    for (int r = 0; r < R; ++r) {
      if (pr.lbs_weights.row(r).tail(pr.lbs_weights.cols() - 1).cwiseAbs().maxCoeff() > 0) {
        model.projection_moving.push_back(r);
        continue;
      }
      model.projection_still.push_back(r);
      const auto Er = pr.strain_basis.middleRows<3>(3 * r);
      const auto Pr = pr.pose_correctives.middleRows<3>(3 * r);
      const int g = r < nt ? 0 : 1;
      model.still_ep[g].noalias() += Er.transpose() * Pr;
      model.still_pp[g].noalias() += Pr.transpose() * Pr;
    }
    PuppetRows& mv = model.projection_moving_rows;
    const int Rm = int(model.projection_moving.size());
    mv.vertex_ids.resize(Rm);
    mv.neutral.resize(3 * Rm);
    mv.lbs_weights.resize(Rm, pr.lbs_weights.cols());
    mv.pose_correctives.resize(3 * Rm, K);
    mv.strain_basis.resize(3 * Rm, S);
    for (int i = 0; i < Rm; ++i) {
      const int r = model.projection_moving[i];
      mv.vertex_ids[i] = pr.vertex_ids[r];
      mv.neutral.segment<3>(3 * i) = pr.neutral.segment<3>(3 * r);
      mv.lbs_weights.row(i) = pr.lbs_weights.row(r);
      mv.pose_correctives.middleRows<3>(3 * i) = pr.pose_correctives.middleRows<3>(3 * r);
      mv.strain_basis.middleRows<3>(3 * i) = pr.strain_basis.middleRows<3>(3 * r);
    }
  }
  model.strain_basis = std::move(model.rows.strain_basis);
  model.rows.strain_basis.resize(3 * model.rows.size(), 0);
  auto pose = std::make_shared<Puppet>();
  pose->name = puppet.name;
  pose->joint_rest_positions = puppet.joint_rest_positions;
  pose->jaw_controls = puppet.jaw_controls;
  pose->eye_yaw = puppet.eye_yaw;
  pose->eye_pitch = puppet.eye_pitch;
  pose->rest_jaw_controls = puppet.rest_jaw_controls;
  pose->jaw_rbf = puppet.jaw_rbf;
  model.pose_puppet = std::move(pose);
  return model;
}

PoseFrameEvaluator::PoseFrameEvaluator(const PoseStepModel* model,
                                       const Eigen::VectorXd* unposed_offset)
    : model_(model), offset_(unposed_offset) {
  const int M = int(model->markers.size());
  any_still_ = std::find(model->marker_still.begin(), model->marker_still.end(), 1) !=
               model->marker_still.end();
  if (!any_still_) return;
  still_offset_ = model->still_marker_neutral;
  for (int k = 0; k < M; ++k) {
    if (!model->marker_still[k]) continue;
    still_offset_.segment<3>(3 * k) += model->markers[k].offset_mm;
    if (offset_ == nullptr) continue;
    for (int i = 0; i < 3; ++i)
      still_offset_.segment<3>(3 * k) +=
          model->markers[k].weights[i] * offset_->segment<3>(3 * model->marker_rows[k][i]);
  }
}

void PoseFrameEvaluator::Evaluate(const double* theta, const Eigen::VectorXd** value,
                                  const Eigen::MatrixXd** jacobian) {
  const Eigen::Map<const PoseParameters> t(theta);
  const bool want = jacobian != nullptr;
  if (!valid_ || t != theta_ || (want && !jacobian_valid_)) {
    theta_ = t;
    const PoseStepModel& model = *model_;
    PoseEvaluation pe;
    if (any_still_ || offset_ != nullptr) {
      pe = model.pose_puppet->EvaluatePose(theta_, want);
      d_features_ = pe.features - IdentityPoseFeatures();
      if (want) features_jacobian_ = pe.d_features;
    }
    PuppetJacobians j;
    value_ = model.pose_puppet->Evaluate(model.evaluated_rows, theta_, Eigen::VectorXd(),
                                         want ? &j : nullptr, StrainMapping::kLinear);
    if (want) jacobian_ = std::move(j.d_theta);
    if (offset_ != nullptr) {
      // + A(θ) d and ∂A/∂θ d, A = I + Σ_j w_j (R_j − I).
      const Eigen::MatrixXd& W = model.evaluated_rows.lbs_weights;
      const int m = model.evaluated_rows.size();
      for (int v = 0; v < m; ++v) {
        const Eigen::Vector3d d = offset_->segment<3>(3 * v);
        Eigen::Vector3d ad = d;
        Eigen::Matrix<double, 3, kNumPoseParameters> dad = Eigen::Matrix<double, 3, kNumPoseParameters>::Zero();
        for (int jj = 0; jj < kNumJoints; ++jj) {
          const double w = W(v, jj);
          if (w == 0.0) continue;
          ad += w * (pe.joint_from_rest[jj].rotation - Eigen::Matrix3d::Identity()) * d;
          if (!want) continue;
          for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) dad.row(r) += (w * d[c]) * pe.d_transform[jj].row(4 * r + c);
        }
        value_.segment<3>(3 * v) += ad;
        if (want) jacobian_.block<3, kNumPoseParameters>(3 * v, 0) += dad;
      }
    }
    valid_ = true;
    jacobian_valid_ = want;
  }
  *value = &value_;
  if (want) *jacobian = &jacobian_;
}

void PoseFrameEvaluator::Marker(int k,
                                Eigen::Vector3d* x,
                                Eigen::Matrix<double, 3, kNumPoseParameters>* dx) const {
  SINEW_CHECK(valid_ && (dx == nullptr || jacobian_valid_))
      << "PoseFrameEvaluator::Marker before Evaluate";
  const PoseStepModel& model = *model_;
  if (model.marker_still[k]) {
    const auto P = model.still_marker_correctives.middleRows<3>(3 * k);
    *x = still_offset_.segment<3>(3 * k);
    x->noalias() += P * d_features_;
    if (dx != nullptr) dx->noalias() = P * features_jacobian_;
    return;
  }
  const MarkerEmbedding& me = model.markers[k];
  const Eigen::Vector3i& rows = model.marker_rows[k];
  *x = me.offset_mm;
  for (int i = 0; i < 3; ++i) *x += me.weights[i] * value_.segment<3>(3 * rows[i]);
  if (dx == nullptr) return;
  dx->setZero();
  for (int i = 0; i < 3; ++i)
    *dx += me.weights[i] * jacobian_.block<3, kNumPoseParameters>(3 * rows[i], 0);
}

PuppetRows MarkerProjectionRows(const PoseStepModel& model) {
  const PuppetRows& pr = model.projection_rows;
  const int M = int(model.markers.size()), R = pr.size(), first = R - M;
  PuppetRows rows;
  if (R == 0) return rows;
  rows.vertex_ids.assign(pr.vertex_ids.begin() + first, pr.vertex_ids.end());
  rows.neutral = pr.neutral.tail(3 * M);
  rows.lbs_weights = pr.lbs_weights.bottomRows(M);
  rows.pose_correctives = pr.pose_correctives.bottomRows(3 * M);
  rows.strain_basis = pr.strain_basis.bottomRows(3 * M);
  return rows;
}

namespace {

// UnposedPoseResidual with the pose evaluated (with derivatives) by the caller.
void UnposedPoseResidualAt(const PoseEvaluation& pe,
                           const PuppetRows& rows,
                           const Eigen::VectorXd& posed,
                           Eigen::VectorXd* y,
                           Eigen::MatrixXd* jacobian);

}  // namespace

void UnposedPoseResidual(const Puppet& puppet, const PuppetRows& rows, const PoseParameters& theta,
                         const Eigen::VectorXd& posed, Eigen::VectorXd* y, Eigen::MatrixXd* jacobian) {
  SINEW_CHECK_EQ(posed.size(), 3 * long(rows.size()));
  if (jacobian == nullptr) {
    *y = puppet.UnposedStrainTarget(rows, theta, posed);
    return;
  }
  UnposedPoseResidualAt(puppet.EvaluatePose(theta, true), rows, posed, y, jacobian);
}

namespace {

void UnposedPoseResidualAt(const PoseEvaluation& pe,
                           const PuppetRows& rows,
                           const Eigen::VectorXd& posed,
                           Eigen::VectorXd* y,
                           Eigen::MatrixXd* jacobian) {
  const int m = rows.size();
  const bool want = true;
  *y = -(rows.neutral + rows.pose_correctives * (pe.features - IdentityPoseFeatures()));
  if (want) *jacobian = -PoseFeatureJacobianProduct(rows.pose_correctives, pe.d_features);
  for (int v = 0; v < m; ++v) {
    Eigen::Matrix3d A = Eigen::Matrix3d::Identity();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    for (int j = 0; j < kNumJoints; ++j) {
      const double w = rows.lbs_weights(v, j);
      if (w == 0.0) continue;
      A += w * (pe.joint_from_rest[j].rotation - Eigen::Matrix3d::Identity());
      b += w * pe.joint_from_rest[j].translation;
    }
    const Eigen::PartialPivLU<Eigen::Matrix3d> lu(A);
    const Eigen::Vector3d u = lu.solve(posed.segment<3>(3 * v) - b);
    y->segment<3>(3 * v) += u;
    if (!want) continue;
    Eigen::Matrix<double, 3, kNumPoseParameters> D = Eigen::Matrix<double, 3, kNumPoseParameters>::Zero();
    for (int j = 0; j < kNumJoints; ++j) {
      const double w = rows.lbs_weights(v, j);
      if (w == 0.0) continue;
      const auto& d = pe.d_transform[j];
      for (int r = 0; r < 3; ++r)
        D.row(r) += w * (u[0] * d.row(4 * r) + u[1] * d.row(4 * r + 1) + u[2] * d.row(4 * r + 2) + d.row(4 * r + 3));
    }
    jacobian->middleRows<3>(3 * v) -= lu.solve(D);
  }
}

// The 8 residuals r' and their 8 x 7 Jacobian J' (row-major) of a compressed block whose full
// residual has squared norm cost2, Jᵀr = grad and JᵀJ = H: J' = Λ^½Vᵀ (H = VΛVᵀ),
// r'₁…₇ = Λ^-½Vᵀ grad and r'₈ = (cost2 − ‖r'₁…₇‖²)^½ with a zero Jacobian row, so that
// ‖r'‖² = cost2, J'ᵀr' = grad and J'ᵀJ' = H.
void WriteCompressedBlock(double cost2,
                          const Eigen::Matrix<double, kNumPoseParameters, 1>& grad,
                          const Eigen::Matrix<double, kNumPoseParameters, kNumPoseParameters>& H,
                          double* residuals,
                          double* jacobian) {
  constexpr int kResiduals = kNumPoseParameters + 1;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, kNumPoseParameters, kNumPoseParameters>>
      eig(H);
  const auto& lambda = eig.eigenvalues();
  const auto& V = eig.eigenvectors();
  const double floor = 1e-14 * std::max(1e-300, lambda.cwiseAbs().maxCoeff());
  Eigen::Map<Eigen::Matrix<double, kResiduals, 1>> r(residuals);
  Eigen::Map<Eigen::Matrix<double, kResiduals, kNumPoseParameters, Eigen::RowMajor>> Jr(jacobian);
  r.setZero();
  Jr.setZero();
  double explained = 0;
  for (int i = 0; i < kNumPoseParameters; ++i) {
    if (!(lambda[i] > floor)) continue;
    const double s = std::sqrt(lambda[i]);
    Jr.row(i) = s * V.col(i).transpose();
    r[i] = V.col(i).dot(grad) / s;
    explained += r[i] * r[i];
  }
  r[kNumPoseParameters] = std::sqrt(std::max(0.0, cost2 - explained));
}

// The projected data cost in compressed form: with r the full residual [W(y − E g*); √ρ g*]
// (3R + S rows) and J its Jacobian, Gauss–Newton needs only ‖r‖², Jᵀr and JᵀJ, and these have
// closed forms that never build r or J:
//   ‖r‖² = yᵀW²y − bᵀK⁻¹b,  b = EᵀW²y;
//   Jᵀr = J_yᵀW²y − Cᵀg*,  JᵀJ = J_yᵀW²J_y − CᵀK⁻¹C,  C = EᵀW²J_y  (J_y = ∂y/∂θ).
// The block hands Ceres 8 residuals r' with J' = Λ^½Vᵀ (JᵀJ = VΛVᵀ), r'₁…₇ = Λ^-½Vᵀ(Jᵀr) and
// r'₈ = (‖r‖² − ‖r'₁…₇‖²)^½ with a zero Jacobian row: ‖r'‖² = ‖r‖², J'ᵀr' = Jᵀr and J'ᵀJ' = JᵀJ,
// so every Gauss–Newton and Levenberg–Marquardt step, and every cost Ceres compares, is the one
// of the full residual. J' is not the derivative of r' (only its Gauss–Newton model is exact).
class ProjectedPoseCost : public ceres::CostFunction {
 public:
  static constexpr int kResiduals = kNumPoseParameters + 1;
  // The still rows (PoseStepModel::projection_still) are summed here, once per frame, with
  // d_r = x_r − T_r (their residual is d_r − P_r δf, δf = R(θ) − R*):
  //   c = Σ w_r² E_rᵀd_r,  B = Σ w_r² E_rᵀP_r,  p = Σ w_r² P_rᵀd_r,  Q = Σ w_r² P_rᵀP_r,
  //   s = Σ w_r² ‖d_r‖²;
  // B and Q from the model's unweighted sums per group (targets, markers) at the group's weight,
  // corrected row by row where a row's weight differs (a missing marker: 0).
  ProjectedPoseCost(const PoseStepModel* m,
                    const Eigen::VectorXd& posed,
                    const Eigen::VectorXd& w,
                    const Eigen::MatrixXd& gram,
                    double ridge)
      : m_(m), llt_(gram) {
    SINEW_CHECK(llt_.info() == Eigen::Success) << "pose step: the strain projection cannot be factored";
    (void)ridge;  // in `gram` already
    const PuppetRows& pr = m->projection_rows;
    const int S = int(pr.strain_basis.cols()), K = int(pr.pose_correctives.cols());
    const int nt = int(m->target_rows.size());
    double group_w[2] = {0, 0};
    for (int r = 0; r < int(w.size()); ++r)
      group_w[r < nt ? 0 : 1] = std::max(group_w[r < nt ? 0 : 1], w[r]);
    still_b_ = Eigen::MatrixXd::Zero(S, K);
    still_q_ = Eigen::MatrixXd::Zero(K, K);
    for (int g = 0; g < 2; ++g) {
      if (group_w[g] == 0.0 || m->still_ep[g].size() == 0) continue;
      still_b_ += (group_w[g] * group_w[g]) * m->still_ep[g];
      still_q_ += (group_w[g] * group_w[g]) * m->still_pp[g];
    }
    still_c_ = Eigen::VectorXd::Zero(S);
    still_p_ = Eigen::VectorXd::Zero(K);
    still_s_ = 0;
    for (int r : m->projection_still) {
      const double w2 = w[r] * w[r];
      const double gw = group_w[r < nt ? 0 : 1];
      const auto Er = pr.strain_basis.middleRows<3>(3 * r);
      const auto Pr = pr.pose_correctives.middleRows<3>(3 * r);
      if (w2 != gw * gw) {
        const double dw = w2 - gw * gw;
        still_b_.noalias() += dw * (Er.transpose() * Pr);
        still_q_.noalias() += dw * (Pr.transpose() * Pr);
      }
      if (w2 == 0.0) continue;
      const Eigen::Vector3d d = posed.segment<3>(3 * r) - pr.neutral.segment<3>(3 * r);
      still_c_.noalias() += w2 * (Er.transpose() * d);
      still_p_.noalias() += w2 * (Pr.transpose() * d);
      still_s_ += w2 * d.squaredNorm();
    }
    const int Rm = int(m->projection_moving.size());
    posed_.resize(3 * Rm);
    w3_squared_.resize(3 * Rm);
    for (int i = 0; i < Rm; ++i) {
      const int r = m->projection_moving[i];
      posed_.segment<3>(3 * i) = posed.segment<3>(3 * r);
      w3_squared_.segment<3>(3 * i).setConstant(w[r] * w[r]);
    }
    set_num_residuals(kResiduals);
    mutable_parameter_block_sizes()->push_back(kNumPoseParameters);
  }
  bool Evaluate(double const* const* p, double* residuals, double** jacobians) const override {
    const PuppetRows& mv = m_->projection_moving_rows;
    const Eigen::MatrixXd& E = mv.strain_basis;
    const bool want = jacobians != nullptr && jacobians[0] != nullptr;
    const Eigen::Map<const PoseParameters> theta(p[0]);
    const PoseEvaluation pe = m_->puppet->EvaluatePose(theta, want);
    const Eigen::VectorXd df = pe.features - IdentityPoseFeatures();
    Eigen::VectorXd y;
    Eigen::MatrixXd Jy;
    if (want) {
      UnposedPoseResidualAt(pe, mv, posed_, &y, &Jy);
    } else {
      y = m_->puppet->UnposedStrainTarget(mv, theta, posed_);
    }
    const Eigen::VectorXd w2y = w3_squared_.cwiseProduct(y);
    const Eigen::VectorXd qdf = still_q_ * df;
    Eigen::VectorXd b = still_c_ - still_b_ * df;
    b.noalias() += E.transpose() * w2y;
    const Eigen::VectorXd g = llt_.solve(b);
    const double yy = still_s_ - 2.0 * df.dot(still_p_) + df.dot(qdf) + y.dot(w2y);
    const double cost2 = std::max(0.0, yy - b.dot(g));
    Eigen::Map<Eigen::Matrix<double, kResiduals, 1>> r(residuals);
    r.setZero();
    if (!want) {
      r[kNumPoseParameters] = std::sqrt(cost2);
      return true;
    }
    const auto& Df = pe.d_features;
    const Eigen::MatrixXd w2J = w3_squared_.asDiagonal() * Jy;
    Eigen::MatrixXd C = -(still_b_ * Df);  // S x 7
    C.noalias() += E.transpose() * w2J;
    Eigen::Matrix<double, kNumPoseParameters, 1> grad = -(Df.transpose() * (still_p_ - qdf));
    grad.noalias() += Jy.transpose() * w2y;
    grad.noalias() -= C.transpose() * g;
    Eigen::Matrix<double, kNumPoseParameters, kNumPoseParameters> H =
        Df.transpose() * still_q_ * Df;
    H.noalias() += Jy.transpose() * w2J;
    H.noalias() -= C.transpose() * llt_.solve(C);
    H = 0.5 * (H + H.transpose()).eval();
    WriteCompressedBlock(cost2, grad, H, residuals, jacobians[0]);
    return true;
  }

 private:
  const PoseStepModel* m_;
  Eigen::VectorXd posed_, w3_squared_;  // the moving rows' observations and W² per coordinate
  Eigen::VectorXd still_c_, still_p_;
  Eigen::MatrixXd still_b_, still_q_;
  double still_s_ = 0;
  Eigen::LLT<Eigen::MatrixXd> llt_;
};

class PoseTargetCost : public ceres::CostFunction {
 public:
  PoseTargetCost(PoseFrameEvaluator* e, const PoseStepModel* m, Eigen::VectorXd target, double w)
      : e_(e), m_(m), target_(std::move(target)), w_(w) {
    set_num_residuals(3 * int(m->target_rows.size()));
    mutable_parameter_block_sizes()->push_back(kNumPoseParameters);
  }
  bool Evaluate(double const* const* p, double* residuals, double** jacobians) const override {
    const Eigen::VectorXd* v;
    const Eigen::MatrixXd* J = nullptr;
    e_->Evaluate(p[0], &v, jacobians && jacobians[0] ? &J : nullptr);
    const int n = int(m_->target_rows.size());
    for (int k = 0; k < n; ++k) {
      const int r = m_->target_rows[k];
      for (int d = 0; d < 3; ++d) residuals[3 * k + d] = w_ * ((*v)[3 * r + d] - target_[3 * k + d]);
      if (jacobians && jacobians[0]) {
        for (int d = 0; d < 3; ++d)
          for (int q = 0; q < kNumPoseParameters; ++q)
            jacobians[0][(3 * k + d) * kNumPoseParameters + q] = w_ * (*J)(3 * r + d, q);
      }
    }
    return true;
  }

 private:
  PoseFrameEvaluator* e_;
  const PoseStepModel* m_;
  Eigen::VectorXd target_;  // 3 · #target_rows
  double w_;
};

class PoseMarkerCost : public ceres::SizedCostFunction<3, kNumPoseParameters> {
 public:
  PoseMarkerCost(PoseFrameEvaluator* e, const PoseStepModel* m, int marker, Eigen::Vector3d obs, double w)
      : e_(e), m_(m), k_(marker), obs_(obs), w_(w) {}
  bool Evaluate(double const* const* p, double* residuals, double** jacobians) const override {
    const bool want = jacobians != nullptr && jacobians[0] != nullptr;
    const Eigen::VectorXd* v;
    const Eigen::MatrixXd* J = nullptr;
    e_->Evaluate(p[0], &v, want ? &J : nullptr);
    Eigen::Vector3d x;
    Eigen::Matrix<double, 3, kNumPoseParameters> dx;
    e_->Marker(k_, &x, want ? &dx : nullptr);
    Eigen::Map<Eigen::Vector3d> r(residuals);
    r = w_ * (x - obs_);
    if (want) {
      Eigen::Map<Eigen::Matrix<double, 3, kNumPoseParameters, Eigen::RowMajor>> J0(jacobians[0]);
      J0 = w_ * dx;
    }
    return true;
  }

 private:
  PoseFrameEvaluator* e_;
  const PoseStepModel* m_;
  int k_;
  Eigen::Vector3d obs_;
  double w_;
};

// All visible markers of one frame under their Huber loss, compressed like ProjectedPoseCost:
// per marker k the weighted residual r_k = w (Σ_i b_i M(θ)_{v_i} + o − m) and its Jacobian J_k,
// corrected for the loss as Ceres corrects a residual block (HuberLoss(a), a = w · scale: within
// a, r̃ = r; beyond, where ρ'' < 0, Ceres takes r̃ = √ρ' r and J̃ = √ρ' J). The block returns 8
// residuals whose Gauss–Newton model is Σ_k of the corrected blocks' (J'ᵀJ' = Σ J̃ᵀJ̃,
// J'ᵀr' = Σ J̃ᵀr̃) and whose squared norm is Σ_k ρ(‖r_k‖²): the cost Ceres would compute with one
// block per marker, at a single block's overhead per frame.
class PoseMarkersCost : public ceres::CostFunction {
 public:
  static constexpr int kResiduals = kNumPoseParameters + 1;
  PoseMarkersCost(PoseFrameEvaluator* e,
                  const PoseStepModel* m,
                  std::vector<int> markers,
                  std::vector<Eigen::Vector3d> observed,
                  double w,
                  double loss_scale)
      : e_(e),
        m_(m),
        markers_(std::move(markers)),
        obs_(std::move(observed)),
        w_(w),
        a2_(loss_scale * loss_scale) {
    set_num_residuals(kResiduals);
    mutable_parameter_block_sizes()->push_back(kNumPoseParameters);
  }
  bool Evaluate(double const* const* p, double* residuals, double** jacobians) const override {
    const bool want = jacobians != nullptr && jacobians[0] != nullptr;
    const Eigen::VectorXd* v;
    const Eigen::MatrixXd* J = nullptr;
    e_->Evaluate(p[0], &v, want ? &J : nullptr);
    double cost2 = 0;
    Eigen::Matrix<double, kNumPoseParameters, 1> grad =
        Eigen::Matrix<double, kNumPoseParameters, 1>::Zero();
    Eigen::Matrix<double, kNumPoseParameters, kNumPoseParameters> H =
        Eigen::Matrix<double, kNumPoseParameters, kNumPoseParameters>::Zero();
    Eigen::Vector3d x;
    Eigen::Matrix<double, 3, kNumPoseParameters> dx;
    for (size_t i = 0; i < markers_.size(); ++i) {
      e_->Marker(markers_[i], &x, want ? &dx : nullptr);
      const Eigen::Vector3d r = w_ * (x - obs_[i]);
      const double s = r.squaredNorm();
      const bool outer = s > a2_;
      cost2 += outer ? 2.0 * std::sqrt(a2_ * s) - a2_ : s;
      if (!want) continue;
      // ρ'(s) = a / √s beyond a: the corrected block is √ρ' (r, J).
      const double rho1 = outer ? std::sqrt(a2_ / s) : 1.0;
      grad.noalias() += (rho1 * w_ * w_) * (dx.transpose() * (x - obs_[i]));
      H.noalias() += (rho1 * w_ * w_) * (dx.transpose() * dx);
    }
    Eigen::Map<Eigen::Matrix<double, kResiduals, 1>> out(residuals);
    out.setZero();
    if (!want) {
      out[kNumPoseParameters] = std::sqrt(cost2);
      return true;
    }
    WriteCompressedBlock(cost2, grad, H, residuals, jacobians[0]);
    return true;
  }

 private:
  PoseFrameEvaluator* e_;
  const PoseStepModel* m_;
  std::vector<int> markers_;
  std::vector<Eigen::Vector3d> obs_;
  double w_, a2_;
};

class PoseAccelerationCost
    : public ceres::SizedCostFunction<kNumPoseParameters, kNumPoseParameters, kNumPoseParameters, kNumPoseParameters> {
 public:
  explicit PoseAccelerationCost(const PoseParameters& w) : w_(w) {}
  bool Evaluate(double const* const* p, double* residuals, double** jacobians) const override {
    const double coef[3] = {1.0, -2.0, 1.0};
    for (int q = 0; q < kNumPoseParameters; ++q) {
      residuals[q] = w_[q] * (p[0][q] - 2.0 * p[1][q] + p[2][q]);
    }
    if (jacobians) {
      for (int b = 0; b < 3; ++b) {
        if (!jacobians[b]) continue;
        Eigen::Map<Eigen::Matrix<double, kNumPoseParameters, kNumPoseParameters, Eigen::RowMajor>> J(jacobians[b]);
        J.setZero();
        for (int q = 0; q < kNumPoseParameters; ++q) J(q, q) = coef[b] * w_[q];
      }
    }
    return true;
  }

 private:
  PoseParameters w_;
};

// sqrt(w) · eye angles (4 residuals).
class EyePriorCost : public ceres::SizedCostFunction<4, kNumPoseParameters> {
 public:
  explicit EyePriorCost(double w) : w_(w) {}
  bool Evaluate(double const* const* p, double* residuals, double** jacobians) const override {
    for (int q = 0; q < 4; ++q) residuals[q] = w_ * p[0][kThetaEyeLeft + q];
    if (jacobians && jacobians[0]) {
      Eigen::Map<Eigen::Matrix<double, 4, kNumPoseParameters, Eigen::RowMajor>> J(jacobians[0]);
      J.setZero();
      for (int q = 0; q < 4; ++q) J(q, kThetaEyeLeft + q) = w_;
    }
    return true;
  }

 private:
  double w_;
};

ceres::CostFunction* MakeEyePriorCost(double w) { return new EyePriorCost(w); }

// sqrt(w) · (c − c*) for the lateral and protrusion controls (2 residuals).
// w_q (c_{1+q} − m_q(c_0)): the lateral and protrusion controls about what the training poses
// show at this opening (Puppet::CoupledJaw).
class JawPriorCost : public ceres::SizedCostFunction<2, kNumPoseParameters> {
 public:
  JawPriorCost(const Eigen::Vector2d& w, const Puppet* puppet) : w_(w), puppet_(puppet) {}
  bool Evaluate(double const* const* p, double* residuals, double** jacobians) const override {
    Eigen::Vector2d d_open;
    const Eigen::Vector2d m = puppet_->CoupledJaw(p[0][kThetaJaw], &d_open);
    for (int q = 0; q < 2; ++q) residuals[q] = w_[q] * (p[0][kThetaJaw + 1 + q] - m[q]);
    if (jacobians && jacobians[0]) {
      Eigen::Map<Eigen::Matrix<double, 2, kNumPoseParameters, Eigen::RowMajor>> J(jacobians[0]);
      J.setZero();
      for (int q = 0; q < 2; ++q) {
        J(q, kThetaJaw + 1 + q) = w_[q];
        J(q, kThetaJaw) = -w_[q] * d_open[q];
      }
    }
    return true;
  }

 private:
  Eigen::Vector2d w_;
  const Puppet* puppet_;
};

constexpr size_t kMaxIntrinsics = 16;  // 4 + the longest distortion (OpenCV rational, 8)

struct PupilResidual {
  CameraModel model;
  std::vector<double> intrinsics;
  Eigen::Matrix3d R;  // cam_from_head
  Eigen::Vector3d t;
  Eigen::Vector3d centre;
  double distance;
  int eye;
  Eigen::Vector2d observed;
  double weight;
  template <typename T>
  bool operator()(const T* theta, T* residual) const {
    const T& yaw = theta[kThetaEyeLeft + 2 * eye];
    const T& pitch = theta[kThetaEyeLeft + 2 * eye + 1];
    const Eigen::Matrix<T, 3, 3> Re = YawPitchToRotation(yaw, pitch);
    const Eigen::Matrix<T, 3, 1> p_head = centre.cast<T>() + Re.col(2) * T(distance);
    const Eigen::Matrix<T, 3, 1> p_cam = R.cast<T>() * p_head + t.cast<T>();
    T intr[kMaxIntrinsics];  // no allocation on this hot path
    for (size_t i = 0; i < intrinsics.size(); ++i) intr[i] = T(intrinsics[i]);
    T px[2];
    if (!ProjectPoint(model, intr, p_cam.data(), px)) return false;
    residual[0] = T(weight) * (px[0] - T(observed[0]));
    residual[1] = T(weight) * (px[1] - T(observed[1]));
    return true;
  }
};

// The lower incisor in one camera. x(θ) = R_jaw(θ) x₀ + t_jaw(θ) and ∂x/∂θ from
// Puppet::EvaluatePose (d_transform rows 4r + c); the projection's 2 × 3 derivative by Jets.
class TeethCost : public ceres::SizedCostFunction<2, kNumPoseParameters> {
 public:
  TeethCost(const Puppet* puppet,
            const Camera& camera,
            const Rigid3d& cam_from_head,
            const Eigen::Vector3d& rest,
            const Eigen::Vector2d& observed,
            double weight)
      : puppet_(puppet),
        model_(camera.model),
        intrinsics_(camera.Intrinsics()),
        cam_from_head_(cam_from_head),
        rest_(rest),
        observed_(observed),
        weight_(weight) {}
  bool Evaluate(double const* const* p, double* residuals, double** jacobians) const override {
    const bool want = jacobians != nullptr && jacobians[0] != nullptr;
    const PoseEvaluation pe = puppet_->EvaluatePose(Eigen::Map<const PoseParameters>(p[0]), want);
    const Rigid3d& jaw = pe.joint_from_rest[int(Joint::kJaw)];
    const Eigen::Vector3d x = jaw.rotation * rest_ + jaw.translation;
    using Jet3 = ceres::Jet<double, 3>;
    Eigen::Matrix<Jet3, 3, 1> xj;
    for (int r = 0; r < 3; ++r) xj[r] = Jet3(x[r], r);
    const Eigen::Matrix<Jet3, 3, 1> pc =
        cam_from_head_.rotation.cast<Jet3>() * xj + cam_from_head_.translation.cast<Jet3>();
    Jet3 intr[kMaxIntrinsics];
    for (size_t i = 0; i < intrinsics_.size(); ++i) intr[i] = Jet3(intrinsics_[i]);
    Jet3 px[2];
    if (!ProjectPoint(model_, intr, pc.data(), px)) return false;
    for (int r = 0; r < 2; ++r) residuals[r] = weight_ * (px[r].a - observed_[r]);
    if (want) {
      Eigen::Matrix<double, 3, kNumPoseParameters> dx;
      const auto& d = pe.d_transform[int(Joint::kJaw)];
      for (int r = 0; r < 3; ++r)
        dx.row(r) = rest_[0] * d.row(4 * r) + rest_[1] * d.row(4 * r + 1) +
                    rest_[2] * d.row(4 * r + 2) + d.row(4 * r + 3);
      Eigen::Matrix<double, 2, 3> dpx;
      for (int r = 0; r < 2; ++r) dpx.row(r) = px[r].v.transpose();
      Eigen::Map<Eigen::Matrix<double, 2, kNumPoseParameters, Eigen::RowMajor>> J(jacobians[0]);
      J = weight_ * dpx * dx;
    }
    return true;
  }

 private:
  const Puppet* puppet_;
  CameraModel model_;
  std::vector<double> intrinsics_;
  Rigid3d cam_from_head_;
  Eigen::Vector3d rest_;
  Eigen::Vector2d observed_;
  double weight_;
};

}  // namespace

void LandmarkObservations::Check(int num_frames) const {
  if (pupils.size() != cameras.size())
    SINEW_THROW_INPUT() << "landmarks: " << pupils.size() << " pupil tracks for " << cameras.size()
                        << " cameras";
  if (!teeth.empty() && teeth.size() != cameras.size())
    SINEW_THROW_INPUT() << "landmarks: " << teeth.size() << " teeth tracks for " << cameras.size()
                        << " cameras";
  for (const auto* tracks : {&pupils, &teeth})
    for (const Eigen::MatrixXd& p : *tracks)
      if (p.rows() != num_frames || p.cols() != 4)
        SINEW_THROW_INPUT() << "landmarks: expected " << num_frames
                            << " x 4 pixels per camera, got " << p.rows() << " x " << p.cols();
  if (int(head_from_rig.size()) != num_frames || int(head_valid.size()) != num_frames)
    SINEW_THROW_INPUT() << "landmarks: expected head_from_rig for " << num_frames << " frames, got "
                        << head_from_rig.size();
}

ceres::CostFunction* MakePupilCost(const Camera& camera, const Rigid3d& cam_from_head, const Eigen::Vector3d& eye_centre,
                                   double pupil_distance_mm, int eye, const Eigen::Vector2d& observed, double weight) {
  SINEW_CHECK(camera.Intrinsics().size() <= kMaxIntrinsics);
  auto* r = new PupilResidual{camera.model, camera.Intrinsics(), cam_from_head.rotation, cam_from_head.translation,
                              eye_centre, pupil_distance_mm, eye, observed, weight};
  return new ceres::AutoDiffCostFunction<PupilResidual, 2, kNumPoseParameters>(r);
}

ceres::CostFunction* MakeTeethCost(const Puppet* puppet,
                                   const Camera& camera,
                                   const Rigid3d& cam_from_head,
                                   const Eigen::Vector3d& incisor_rest,
                                   const Eigen::Vector2d& observed,
                                   double weight) {
  SINEW_CHECK(camera.Intrinsics().size() <= kMaxIntrinsics);
  return new TeethCost(puppet, camera, cam_from_head, incisor_rest, observed, weight);
}

ceres::CostFunction* MakePoseTargetCost(PoseFrameEvaluator* evaluator, const PoseStepModel* model,
                                        Eigen::VectorXd target, double weight) {
  return new PoseTargetCost(evaluator, model, std::move(target), weight);
}
ceres::CostFunction* MakeProjectedPoseCost(const PoseStepModel* model, Eigen::VectorXd posed,
                                           Eigen::VectorXd row_weights, const Eigen::MatrixXd& gram, double ridge) {
  SINEW_CHECK(model->projection_rows.size() > 0) << "pose step: the model has no strain projection";
  SINEW_CHECK_EQ(posed.size(), 3 * long(model->projection_rows.size()));
  SINEW_CHECK_EQ(row_weights.size(), long(model->projection_rows.size()));
  return new ProjectedPoseCost(model, std::move(posed), std::move(row_weights), gram, ridge);
}
ceres::CostFunction* MakePoseMarkerCost(PoseFrameEvaluator* evaluator, const PoseStepModel* model,
                                        int marker, Eigen::Vector3d observed, double weight) {
  return new PoseMarkerCost(evaluator, model, marker, observed, weight);
}
ceres::CostFunction* MakePoseMarkersCost(PoseFrameEvaluator* evaluator,
                                         const PoseStepModel* model,
                                         std::vector<int> markers,
                                         std::vector<Eigen::Vector3d> observed,
                                         double weight,
                                         double loss_scale) {
  SINEW_CHECK_EQ(markers.size(), observed.size());
  return new PoseMarkersCost(evaluator, model, std::move(markers), std::move(observed), weight,
                             loss_scale);
}
ceres::CostFunction* MakePoseAccelerationCost(const PoseParameters& weights) {
  return new PoseAccelerationCost(weights);
}

PoseWindowResult SolvePoseWindow(const PoseStepModel& model,
                                 const Eigen::MatrixXd& targets,
                                 const Eigen::MatrixXd& markers,
                                 const VisibilityMask& visible,
                                 double fps,
                                 const PoseStepOptions& options,
                                 const std::vector<PoseParameters>* initial,
                                 const std::vector<Eigen::VectorXd>* unposed_offsets,
                                 const std::map<int, Eigen::Vector3d>* jaw_keys,
                                 const LandmarkObservations* landmarks,
                                 int first_row) {
  const Puppet& puppet = *model.puppet;
  const int n = int(targets.rows());
  const int M = int(model.markers.size());
  PoseWindowResult result;
  std::vector<PoseParameters> theta(n, MakePoseParameters(puppet.rest_jaw_controls, Eigen::Vector2d::Zero(),
                                                          Eigen::Vector2d::Zero()));
  if (initial != nullptr) {
    SINEW_CHECK(int(initial->size()) == n);
    theta = *initial;
  }
  if (unposed_offsets != nullptr) SINEW_CHECK(int(unposed_offsets->size()) == n);
  if (jaw_keys != nullptr)
    for (const auto& [t, c] : *jaw_keys)
      if (t >= 0 && t < n) theta[t].segment<kNumJawControls>(kThetaJaw) = c;
  std::vector<std::unique_ptr<PoseFrameEvaluator>> evaluators;
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  po.loss_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(po);

  const int nt = int(model.target_rows.size());
  // Strains eliminated (first round) or held (offsets given, or no projection).
  const bool project = options.project_strains && unposed_offsets == nullptr && model.projection_rows.size() > 0;
  const double target_w = nt > 0 ? options.target_weight / std::sqrt(double(nt)) : 0.0;
  const double marker_w = M > 0 ? options.marker_weight / std::sqrt(double(M)) : 0.0;
  const TrainingRanges& tr = puppet.training_ranges;
  for (int t = 0; t < n; ++t) {
    double* p = theta[t].data();
    problem.AddParameterBlock(p, kNumPoseParameters);
    evaluators.push_back(std::make_unique<PoseFrameEvaluator>(&model, unposed_offsets ? &(*unposed_offsets)[t] : nullptr));
    PoseFrameEvaluator* e = evaluators.back().get();
    if (nt > 0) {
      Eigen::VectorXd target(3 * nt);
      for (int k = 0; k < nt; ++k) target.segment<3>(3 * k) = targets.row(t).segment<3>(3 * model.target_columns[k]).transpose();
      if (!project) problem.AddResidualBlock(MakePoseTargetCost(e, &model, std::move(target), target_w), nullptr, p);
    }
    if (project) {
      // Targets and visible markers (minus their head-space offsets) in one projection.
      const int R = model.projection_rows.size();
      Eigen::VectorXd posed = Eigen::VectorXd::Zero(3 * R), w = Eigen::VectorXd::Zero(R);
      for (int k = 0; k < nt; ++k) {
        posed.segment<3>(3 * k) = targets.row(t).segment<3>(3 * model.target_columns[k]).transpose();
        w[k] = target_w;
      }
      Eigen::MatrixXd K = (target_w * target_w) * model.projection_target_gram;
      if (marker_w > 0) {
        K += (marker_w * marker_w) * model.projection_marker_gram;
        std::vector<int> missing;
        for (int k = 0; k < M; ++k) {
          if (!visible(t, k)) {
            missing.push_back(k);
            continue;
          }
          posed.segment<3>(3 * (nt + k)) = markers.row(t).segment<3>(3 * k).transpose() - model.markers[k].offset_mm;
          w[nt + k] = marker_w;
        }
        if (!missing.empty()) {
          // Less the missing markers' rows, in one symmetric rank update (the cost factors K's
          // lower triangle; the upper is mirrored).
          const int S = int(K.rows());
          Eigen::MatrixXd Em(S, 3 * missing.size());
          for (size_t i = 0; i < missing.size(); ++i)
            Em.middleCols<3>(3 * i) =
                model.projection_rows.strain_basis.middleRows<3>(3 * (nt + missing[i])).transpose();
          K.selfadjointView<Eigen::Lower>().rankUpdate(Em, -(marker_w * marker_w));
          K.triangularView<Eigen::StrictlyUpper>() = K.transpose();
        }
      }
      const double ridge = options.projection_ridge * w.squaredNorm();
      K.diagonal().array() += ridge + 1e-12 * (1.0 + K.diagonal().cwiseAbs().maxCoeff());
      problem.AddResidualBlock(MakeProjectedPoseCost(&model, std::move(posed), std::move(w), K, ridge), nullptr, p);
    }
    if (!project && marker_w > 0) {
      // Huber on each marker's weighted residual (scale in the weighted units), one block per
      // frame.
      std::vector<int> ids;
      std::vector<Eigen::Vector3d> obs;
      for (int k = 0; k < M; ++k) {
        if (!visible(t, k)) continue;
        ids.push_back(k);
        obs.push_back(markers.row(t).segment<3>(3 * k).transpose());
      }
      if (!ids.empty())
        problem.AddResidualBlock(
            MakePoseMarkersCost(e, &model, std::move(ids), std::move(obs), marker_w,
                                marker_w * options.marker_loss_scale_mm),
            nullptr, p);
    }
    if (landmarks != nullptr && (options.pupil_weight > 0 || options.teeth_weight > 0) &&
        landmarks->head_valid[first_row + t]) {
      const int row = first_row + t;
      for (size_t c = 0; c < landmarks->cameras.size(); ++c) {
        const Rigid3d cam_from_head =
            landmarks->cameras[c].cam_from_rig * landmarks->head_from_rig[row].Inverse();
        for (int eye = 0; eye < 2 && options.pupil_weight > 0; ++eye) {
          if (!(puppet.pupil_distance_mm[eye] > 0)) continue;
          const Eigen::Vector2d obs = landmarks->pupils[c].row(row).segment<2>(2 * eye).transpose();
          if (!obs.allFinite()) continue;
          problem.AddResidualBlock(
              MakePupilCost(landmarks->cameras[c], cam_from_head,
                            puppet.joint_rest_positions[int(Joint::kEyeLeft) + eye],
                            puppet.pupil_distance_mm[eye], eye, obs, options.pupil_weight),
              new ceres::HuberLoss(options.pupil_weight * options.pupil_loss_scale_px), p);
        }
        if (options.teeth_weight > 0 && puppet.has_incisor(1) && c < landmarks->teeth.size()) {
          const Eigen::Vector2d obs = landmarks->teeth[c].row(row).segment<2>(2).transpose();
          if (obs.allFinite())
            problem.AddResidualBlock(
                MakeTeethCost(model.pose_puppet.get(), landmarks->cameras[c], cam_from_head,
                              puppet.incisor_mm[1], obs, options.teeth_weight),
                new ceres::HuberLoss(options.teeth_weight * options.teeth_loss_scale_px), p);
        }
      }
    }
    if (options.jaw_prior_weight > 0) {
      // A Gaussian prior with the spread seen in training, σ = (max − min) / 4 of each control.
      Eigen::Vector2d w;
      for (int q = 0; q < 2; ++q) {
        double range = tr.jaw_controls_max[1 + q] - tr.jaw_controls_min[1 + q];
        if (!(range > 0)) range = puppet.jaw_controls[1 + q].max - puppet.jaw_controls[1 + q].min;
        w[q] = std::sqrt(options.jaw_prior_weight) / std::max(1e-6, range / 4.0);
      }
      problem.AddResidualBlock(new JawPriorCost(w, &puppet), nullptr, p);
    }
    if (options.eye_prior_weight > 0) {
      problem.AddResidualBlock(MakeEyePriorCost(std::sqrt(options.eye_prior_weight)), nullptr, p);
    }
    for (int q = 0; q < kNumJawControls; ++q) {
      double lo = tr.jaw_controls_min[q], hi = tr.jaw_controls_max[q];
      if (!(hi > lo)) { lo = puppet.jaw_controls[q].min; hi = puppet.jaw_controls[q].max; }
      lo = std::min(lo, puppet.rest_jaw_controls[q]);
      hi = std::max(hi, puppet.rest_jaw_controls[q]);
      if (jaw_keys != nullptr && jaw_keys->count(t)) {  // a key may leave the training range
        lo = std::min(lo, jaw_keys->at(t)[q]);
        hi = std::max(hi, jaw_keys->at(t)[q]);
      }
      problem.SetParameterLowerBound(p, kThetaJaw + q, lo);
      problem.SetParameterUpperBound(p, kThetaJaw + q, hi);
    }
    for (int q = 0; q < 4; ++q) {
      double lo = tr.eye_min[q], hi = tr.eye_max[q];
      if (!(hi > lo)) {
        lo = q % 2 == 0 ? puppet.eye_yaw.min : puppet.eye_pitch.min;
        hi = q % 2 == 0 ? puppet.eye_yaw.max : puppet.eye_pitch.max;
      }
      lo = std::min(lo, 0.0);
      hi = std::max(hi, 0.0);
      problem.SetParameterLowerBound(p, kThetaEyeLeft + q, lo);
      problem.SetParameterUpperBound(p, kThetaEyeLeft + q, hi);
    }
  }
  if (jaw_keys != nullptr) {
    for (const auto& [t, c] : *jaw_keys) {
      if (t < 0 || t >= n) continue;
      problem.SetManifold(theta[t].data(), new ceres::SubsetManifold(kNumPoseParameters, {kThetaJaw, kThetaJaw + 1, kThetaJaw + 2}));
    }
  }
  const double rate = (fps / 60.0) * (fps / 60.0);
  PoseParameters acc_w;
  acc_w << Eigen::Vector2d::Constant(std::sqrt(options.jaw_acceleration_weight) * rate),
      std::sqrt(options.jaw_protrusion_acceleration_weight) * rate,
      Eigen::Vector4d::Constant(std::sqrt(options.eye_acceleration_weight) * rate);
  if (acc_w.maxCoeff() > 0) {
    for (int t = 1; t + 1 < n; ++t) {
      problem.AddResidualBlock(MakePoseAccelerationCost(acc_w), nullptr, theta[t - 1].data(), theta[t].data(),
                               theta[t + 1].data());
    }
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  so.max_num_iterations =
      project && options.projected_max_iterations > 0 ? options.projected_max_iterations : options.max_iterations;
  so.num_threads = 1;
  so.function_tolerance = options.function_tolerance;
  so.gradient_tolerance = 1e-12;
  so.parameter_tolerance = 1e-10;
  so.logging_type = ceres::SILENT;
  // A step that leaves the jaw or eye bounds is followed by a line search along its projection;
  // Ceres's default cubic interpolation evaluates every Jacobian of the window at each trial,
  // quadratic only the cost (demo shot: pose step 2.32 -> 1.95 s, 0.0387 -> 0.0386 mm).
  so.line_search_interpolation_type = ceres::QUADRATIC;
  so.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  result.theta = std::move(theta);
  result.iterations = int(summary.iterations.size());
  result.cost = summary.final_cost;
  return result;
}

}  // namespace sinew
