#include "model/puppet.h"

#include <ceres/jet.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>

#include "core/error.h"
#include "core/file.h"
#include "core/hash.h"
#include "core/json.h"
#include "core/npy.h"

namespace sinew {
namespace {

using Jet7 = ceres::Jet<double, kNumPoseParameters>;
constexpr char kPuppetFormat[] = "sinew.puppet";

Eigen::VectorXd Gather(const Eigen::VectorXd& v, const std::vector<int>& ids) {
  Eigen::VectorXd out(ids.size());
  for (size_t i = 0; i < ids.size(); ++i) out[i] = v[ids[i]];
  return out;
}

// One vertex block: x' = A x + b with A = I + Σ w_j (R_j − I), b = Σ w_j t_j.
void BlendedAffine(const PoseEvaluation& pe, const double* w, Eigen::Matrix3d* A, Eigen::Vector3d* b) {
  A->setIdentity();
  b->setZero();
  for (int j = 0; j < kNumJoints; ++j) {
    if (w[j] == 0.0) continue;
    *A += w[j] * (pe.joint_from_rest[j].rotation - Eigen::Matrix3d::Identity());
    *b += w[j] * pe.joint_from_rest[j].translation;
  }
}

// PoseFeatureJacobianProduct (puppet.h).
Eigen::MatrixXd PoseFeatureJacobianProductImpl(
    const Eigen::Ref<const Eigen::MatrixXd>& P,
    const Eigen::Matrix<double, kNumPoseFeatures, kNumPoseParameters>& D) {
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(P.rows(), kNumPoseParameters);
  // The range [lo, hi] of D's non-zero rows in column q (lo > hi when there are none).
  auto rows = [&D](int q, int* lo, int* hi) {
    *lo = kNumPoseFeatures;
    *hi = -1;
    for (int k = 0; k < kNumPoseFeatures; ++k)
      if (D(k, q) != 0.0) {
        *lo = std::min(*lo, k);
        *hi = std::max(*hi, k);
      }
  };
  int q = 0;
  while (q < kNumPoseParameters) {
    int lo, hi;
    rows(q, &lo, &hi);
    int q1 = q + 1;
    while (q1 < kNumPoseParameters) {
      int l, h;
      rows(q1, &l, &h);
      if (l != lo || h != hi) break;
      ++q1;
    }
    if (hi >= lo)
      out.middleCols(q, q1 - q).noalias() =
          P.middleCols(lo, hi - lo + 1) * D.block(lo, q, hi - lo + 1, q1 - q);
    q = q1;
  }
  return out;
}

// M(θ, γ) on row blocks (T 3m, W m x 4, P 3m x 30, E 3m x S) into out (3m).
void EvaluateBlock(const Puppet& puppet,
                   const Eigen::Ref<const Eigen::VectorXd>& T,
                   const Eigen::Ref<const Eigen::MatrixXd>& W,
                   const Eigen::Ref<const Eigen::MatrixXd>& P,
                   const Eigen::Ref<const Eigen::MatrixXd>& E,
                   const PoseParameters& theta,
                   const Eigen::VectorXd& gamma,
                   StrainMapping mapping,
                   Eigen::VectorXd* out,
                   PuppetJacobians* jac) {
  const int m = int(W.rows());
  const int S = puppet.num_strains();
  if (gamma.size() != S) {
    SINEW_THROW_INPUT() << "puppet: expected " << S << " strains, got " << gamma.size();
  }
  if (!theta.allFinite() || !gamma.allFinite()) SINEW_THROW_INPUT() << "puppet: non-finite θ or γ";
  const bool want = jac != nullptr;
  const PoseEvaluation pe = puppet.EvaluatePose(theta, want);
  Eigen::MatrixXd dg_dgamma, dg_dtheta;
  Eigen::VectorXd g;
  if (mapping == StrainMapping::kAutoencoder) {
    g = puppet.ProjectStrains(gamma, theta, want ? &dg_dgamma : nullptr, want ? &dg_dtheta : nullptr);
  } else {
    g = gamma;
    if (want) {
      dg_dgamma = Eigen::MatrixXd::Identity(S, S);
      dg_dtheta = Eigen::MatrixXd::Zero(S, kNumPoseParameters);
    }
  }
  const PoseFeatureVector df = pe.features - IdentityPoseFeatures();
  // §5.2: T_P = T + P (R(θ) − R(θ*)) + E AE'(γ, θ). Exactly T at θ*, γ = 0.
  Eigen::VectorXd x = T;
  x.noalias() += P * df;
  if (S > 0) x.noalias() += E * g;
  out->resize(3 * m);
  Eigen::MatrixXd x_theta, x_gamma;
  if (want) {
    x_theta = PoseFeatureJacobianProductImpl(P, pe.d_features);
    if (S > 0) x_theta.noalias() += E * dg_dtheta;
    x_gamma = S > 0 ? Eigen::MatrixXd(E * dg_dgamma) : Eigen::MatrixXd(3 * m, 0);
    jac->d_theta.resize(3 * m, kNumPoseParameters);
    jac->d_gamma.resize(3 * m, S);
  }
  for (int v = 0; v < m; ++v) {
    const Eigen::Vector3d xv = x.segment<3>(3 * v);
    Eigen::Vector3d posed = xv;
    double w[kNumJoints];
    for (int j = 0; j < kNumJoints; ++j) w[j] = W(v, j);
    for (int j = 0; j < kNumJoints; ++j) {
      if (w[j] == 0.0) continue;
      const Rigid3d& tr = pe.joint_from_rest[j];
      posed += w[j] * ((tr.rotation - Eigen::Matrix3d::Identity()) * xv + tr.translation);
    }
    out->segment<3>(3 * v) = posed;
    if (!want) continue;
    Eigen::Matrix3d A;
    Eigen::Vector3d b;
    BlendedAffine(pe, w, &A, &b);
    Eigen::Matrix<double, 3, kNumPoseParameters> dt = A * x_theta.middleRows<3>(3 * v);
    for (int j = 0; j < kNumJoints; ++j) {
      if (w[j] == 0.0) continue;
      const auto& d = pe.d_transform[j];
      for (int r = 0; r < 3; ++r) {
        dt.row(r) += w[j] * (d.row(4 * r) * xv[0] + d.row(4 * r + 1) * xv[1] +
                             d.row(4 * r + 2) * xv[2] + d.row(4 * r + 3));
      }
    }
    jac->d_theta.middleRows<3>(3 * v) = dt;
    if (S > 0) jac->d_gamma.middleRows(3 * v, 3) = A * x_gamma.middleRows(3 * v, 3);
  }
}

Eigen::VectorXd Stack(const Eigen::MatrixX3d& V) {
  Eigen::VectorXd s(3 * V.rows());
  for (int v = 0; v < V.rows(); ++v) s.segment<3>(3 * v) = V.row(v).transpose();
  return s;
}

// ---- Files. ----

// Hash of every array file of the puppet (names starting with a known stem), sorted by name.
std::string ContentHash(const std::string& dir, const std::vector<std::string>& stems) {
  std::vector<std::string> names;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    const std::string n = entry.path().filename().string();
    for (const std::string& s : stems) {
      if (n.rfind(s, 0) == 0 && (n.size() == s.size() || n[s.size()] == '.' || n[s.size()] == '_')) {
        names.push_back(n);
        break;
      }
    }
  }
  std::sort(names.begin(), names.end());
  uint64_t h = kFnv1a64Offset;
  for (const std::string& n : names) {
    h = Fnv1a64(n, h);
    h = Fnv1a64(ReadFileToString(JoinPath(dir, n)), h);
  }
  char buf[32];
  std::snprintf(buf, sizeof(buf), "fnv1a64:%016llx", static_cast<unsigned long long>(h));
  return buf;
}

NpyArray VectorToNpy(const Eigen::VectorXd& v, NpyDtype dtype) {
  return MakeNpy(dtype, {int64_t(v.size())}, v.data());
}

NpyArray IdsToNpy(const std::vector<int>& ids) {
  return MakeNpy({int64_t(ids.size())}, std::vector<int32_t>(ids.begin(), ids.end()));
}

Eigen::MatrixXd ReadMatrix(const std::string& path, int64_t rows, int64_t cols) {
  const NpyArray a = ReadNpy(path);
  CheckShape(a, {rows, cols}, path);
  CheckFinite(a, path);
  return NpyToMatrix(a, path, cols);
}

Eigen::VectorXd ReadVector(const std::string& path, int64_t size) {
  const NpyArray a = ReadNpy(path);
  CheckShape(a, {size}, path);
  CheckFinite(a, path);
  const std::vector<double> v = NpyToVector(a);
  return Eigen::Map<const Eigen::VectorXd>(v.data(), Eigen::Index(v.size()));
}

const std::vector<std::string>& ArrayStems() {
  static const std::vector<std::string> stems = {
      "neutral", "faces", "face_mask", "lbs_weights", "pose_correctives", "strain_basis",
      "ae_lower", "ae_upper", "jaw_rbf", "prior_mean", "prior_basis", "prior_variances",
      "facs_shapes", "strain_prior"};
  return stems;
}

Json RangeJson(const ControlRange& r) { return {{"name", r.name}, {"min", r.min}, {"max", r.max}}; }

ControlRange ReadRange(const JsonReader& r) {
  ControlRange c;
  c.name = r.String("name");
  c.min = r.Double("min");
  c.max = r.Double("max");
  if (!(c.min <= c.max)) r.Fail(r.where(), "min <= max");
  return c;
}

}  // namespace

Eigen::MatrixXd PoseFeatureJacobianProduct(
    const Eigen::Ref<const Eigen::MatrixXd>& P,
    const Eigen::Matrix<double, kNumPoseFeatures, kNumPoseParameters>& D) {
  return PoseFeatureJacobianProductImpl(P, D);
}

PoseParameters MakePoseParameters(const Eigen::Vector3d& jaw_controls,
                                  const Eigen::Vector2d& eye_left,
                                  const Eigen::Vector2d& eye_right) {
  PoseParameters t;
  t << jaw_controls, eye_left, eye_right;
  return t;
}

PoseParameters PoseParametersFromFrame(const FramePose& pose) {
  return MakePoseParameters(pose.jaw_controls, pose.eye_left, pose.eye_right);
}

std::vector<int> Puppet::PartitionIndices(MuscleRegion region) const {
  std::vector<int> ids;
  for (int i = 0; i < num_strains(); ++i) {
    if (muscles[i].region == region) ids.push_back(i);
  }
  return ids;
}

void Puppet::Validate(const std::string& where) const {
  const int N = num_vertices(), S = num_strains();
  auto fail = [&](const std::string& field, const std::string& expected) {
    SINEW_THROW_INPUT() << where << ": " << field << ": expected " << expected;
  };
  if (N < 1) fail("neutral", "at least one vertex");
  if (!neutral.allFinite()) fail("neutral", "finite values");
  for (int i = 0; i < faces.rows(); ++i) {
    for (int k = 0; k < 3; ++k) {
      if (faces(i, k) < 0 || faces(i, k) >= N) fail("faces", "vertex ids in [0, " + std::to_string(N) + ")");
    }
  }
  for (int v : face_mask) {
    if (v < 0 || v >= N) fail("face_mask", "vertex ids in range");
  }
  if (int(joint_rest_positions.size()) != kNumJoints) fail("joints", "4 joint rest positions");
  if (int(jaw_controls.size()) != kNumJawControls) fail("jaw_controls", "3 controls");
  auto check = [&](const Eigen::MatrixXd& m, int rows, int cols, const std::string& field) {
    if (m.rows() != rows || m.cols() != cols) {
      fail(field, std::to_string(rows) + " x " + std::to_string(cols) + ", got " +
                      std::to_string(m.rows()) + " x " + std::to_string(m.cols()));
    }
    if (!m.allFinite()) fail(field, "finite values");
  };
  check(lbs_weights, N, kNumJoints, "lbs_weights");
  check(pose_correctives, 3 * N, kNumPoseFeatures, "pose_correctives");
  check(strain_basis, 3 * N, S, "strain_basis");
  if (training_ranges.strain_min.size() != S || training_ranges.strain_max.size() != S) {
    fail("training_ranges", std::to_string(S) + " strain minima and maxima");
  }
  const int nl = int(PartitionIndices(MuscleRegion::kLower).size());
  const int nu = S - nl;
  if (!ae_lower.empty() && (ae_lower.input_size() != nl || ae_lower.conditioning_size() != 3)) {
    fail("ae_lower", "input size " + std::to_string(nl) + " and 3 conditioning inputs");
  }
  if (!ae_upper.empty() && (ae_upper.input_size() != nu || ae_upper.conditioning_size() != 4)) {
    fail("ae_upper", "input size " + std::to_string(nu) + " and 4 conditioning inputs");
  }
  if (prior.rank() > 0) {
    if (prior.mean.size() != 3 * N) fail("prior_mean", "3N values");
    check(prior.basis, 3 * N, prior.rank(), "prior_basis");
    if (!prior.variances.allFinite() || (prior.variances.array() < 0).any()) fail("prior_variances", "finite, >= 0");
  }
  if (!strain_prior.empty()) {
    if (strain_prior.mean.size() != S || !strain_prior.mean.allFinite()) fail("strain_prior_mean", "S finite values");
    check(strain_prior.covariance, S, S, "strain_prior_covariance");
  }
  if (facs_shapes.size() > 0 && facs_shapes.rows() != 3 * N) fail("facs_shapes", "3N rows");
  if (!facs_shapes.allFinite()) fail("facs_shapes", "finite values");
}

Eigen::Matrix<double, 6, 1> Puppet::JawTransform6(const Eigen::Vector3d& controls) const {
  Eigen::Matrix<double, 6, 1> out = Eigen::Matrix<double, 6, 1>::Zero();
  if (jaw_rbf.empty()) return out;
  Eigen::Matrix<double, 6, 1> rest;
  jaw_rbf.Evaluate(controls.data(), out.data());
  jaw_rbf.Evaluate(rest_jaw_controls.data(), rest.data());
  return out - rest;  // exactly 0 at c*
}

PoseEvaluation Puppet::EvaluatePose(const PoseParameters& theta, bool derivatives) const {
  PoseEvaluation pe;
  pe.theta = theta;
  pe.has_derivatives = derivatives;
  const Eigen::Vector3d c = theta.segment<3>(kThetaJaw);
  pe.jaw6 = JawTransform6(c);
  Eigen::Matrix<double, 6, 3> dchi = Eigen::Matrix<double, 6, 3>::Zero();
  if (derivatives && !jaw_rbf.empty()) dchi = jaw_rbf.Jacobian(c.data());
  // Rotations and features in Jets: the derivatives of AxisAngleToRotation and
  // YawPitchToRotation; ∂χ/∂c enters through the jaw Jets' seed (chain rule).
  Jet7 jaw[6];
  for (int r = 0; r < 6; ++r) {
    jaw[r] = Jet7(pe.jaw6[r]);
    for (int k = 0; k < 3; ++k) jaw[r].v[kThetaJaw + k] = dchi(r, k);
  }
  Jet7 th[kNumPoseParameters];
  for (int k = 0; k < kNumPoseParameters; ++k) th[k] = Jet7(theta[k], k);
  const Eigen::Matrix<Jet7, 3, 1> aa(jaw[0], jaw[1], jaw[2]);
  const Eigen::Matrix<Jet7, 3, 1> tj(jaw[3], jaw[4], jaw[5]);
  Eigen::Matrix<Jet7, 3, 3> R[kNumJoints];
  Eigen::Matrix<Jet7, 3, 1> t[kNumJoints];
  R[0].setIdentity();
  t[0].setZero();
  R[1] = AxisAngleToRotation<Jet7>(aa);
  {
    const Eigen::Matrix<Jet7, 3, 1> pivot = joint_rest_positions[int(Joint::kJaw)].cast<Jet7>();
    // x' = R (x − pivot) + pivot + t.
    t[1] = pivot + tj - R[1] * pivot;
  }
  for (int side = 0; side < 2; ++side) {
    const int j = side == 0 ? int(Joint::kEyeLeft) : int(Joint::kEyeRight);
    const int o = side == 0 ? kThetaEyeLeft : kThetaEyeRight;
    R[j] = YawPitchToRotation(th[o], th[o + 1]);
    const Eigen::Matrix<Jet7, 3, 1> centre = joint_rest_positions[j].cast<Jet7>();
    t[j] = centre - R[j] * centre;
  }
  Jet7 f[kNumPoseFeatures];
  PoseFeatures<Jet7>(R[int(Joint::kEyeLeft)], R[int(Joint::kEyeRight)], R[1], tj, f);
  for (int k = 0; k < kNumPoseFeatures; ++k) {
    pe.features[k] = f[k].a;
    pe.d_features.row(k) = f[k].v.transpose();
  }
  for (int j = 0; j < kNumJoints; ++j) {
    for (int r = 0; r < 3; ++r) {
      for (int cc = 0; cc < 3; ++cc) {
        pe.joint_from_rest[j].rotation(r, cc) = R[j](r, cc).a;
        pe.d_transform[j].row(4 * r + cc) = R[j](r, cc).v.transpose();
      }
      pe.joint_from_rest[j].translation[r] = t[j][r].a;
      pe.d_transform[j].row(4 * r + 3) = t[j][r].v.transpose();
    }
  }
  if (!derivatives) {
    for (auto& d : pe.d_transform) d.setZero();
    pe.d_features.setZero();
  }
  return pe;
}

std::vector<Rigid3d> Puppet::JointTransforms(const PoseParameters& theta) const {
  return EvaluatePose(theta, false).joint_from_rest;
}

Rigid3d Puppet::PartTransform(const RigidPart& part, const PoseParameters& theta) const {
  return JointTransforms(theta)[int(part.joint)];
}

Eigen::Vector2d Puppet::CoupledJaw(double open, Eigen::Vector2d* d_open) const {
  const Eigen::Vector3d basis(1.0, open, open * open);
  if (d_open) *d_open = jaw_coupling.col(1) + 2.0 * open * jaw_coupling.col(2);
  return jaw_coupling * basis;
}

const StrainAutoencoder* Puppet::MappingAutoencoder(MuscleRegion region) const {
  if (strain_mapping == StrainMapping::kLinear) return nullptr;
  const StrainAutoencoder& ae = region == MuscleRegion::kLower ? ae_lower : ae_upper;
  return ae.empty() ? nullptr : &ae;
}

Eigen::VectorXd Puppet::ProjectStrains(const Eigen::VectorXd& gamma,
                                       const PoseParameters& theta,
                                       Eigen::MatrixXd* d_gamma,
                                       Eigen::MatrixXd* d_theta) const {
  const int S = num_strains();
  if (gamma.size() != S) SINEW_THROW_INPUT() << "puppet: expected " << S << " strains, got " << gamma.size();
  Eigen::VectorXd out = gamma;
  if (d_gamma) *d_gamma = Eigen::MatrixXd::Identity(S, S);
  if (d_theta) *d_theta = Eigen::MatrixXd::Zero(S, kNumPoseParameters);
  for (int part = 0; part < 2; ++part) {
    const bool lower = part == 0;
    const StrainAutoencoder* mapped = MappingAutoencoder(lower ? MuscleRegion::kLower : MuscleRegion::kUpper);
    if (mapped == nullptr) continue;  // identity on this partition
    const StrainAutoencoder& ae = *mapped;
    const std::vector<int> ids = PartitionIndices(lower ? MuscleRegion::kLower : MuscleRegion::kUpper);
    if (ids.empty()) continue;
    const Eigen::VectorXd cond = lower ? Eigen::VectorXd(theta.segment<3>(kThetaJaw))
                                       : Eigen::VectorXd(theta.segment<4>(kThetaEyeLeft));
    const int offset = lower ? kThetaJaw : kThetaEyeLeft;
    const Eigen::VectorXd g = Gather(gamma, ids);
    const Eigen::VectorXd p = ae.Project(g, cond);
    for (size_t i = 0; i < ids.size(); ++i) out[ids[i]] = p[i];
    if (d_gamma) {
      const Eigen::MatrixXd J = ae.JacobianGamma(g, cond);
      for (size_t a = 0; a < ids.size(); ++a) {
        for (size_t b = 0; b < ids.size(); ++b) (*d_gamma)(ids[a], ids[b]) = J(a, b);
      }
    }
    if (d_theta) {
      const Eigen::MatrixXd J = ae.JacobianConditioning(g, cond);
      for (size_t a = 0; a < ids.size(); ++a) {
        for (int k = 0; k < J.cols(); ++k) (*d_theta)(ids[a], offset + k) = J(a, k);
      }
    }
  }
  return out;
}

bool Puppet::ProjectStrainsJacobianFactors(const Eigen::VectorXd& gamma,
                                           const PoseParameters& theta,
                                           StrainJacobianFactors* factors) const {
  const int S = num_strains();
  if (gamma.size() != S)
    SINEW_THROW_INPUT() << "puppet: expected " << S << " strains, got " << gamma.size();
  if (MappingAutoencoder(MuscleRegion::kLower) == nullptr || MappingAutoencoder(MuscleRegion::kUpper) == nullptr)
    return false;
  std::array<std::vector<int>, 2> ids = {PartitionIndices(MuscleRegion::kLower),
                                         PartitionIndices(MuscleRegion::kUpper)};
  if (ids[0].empty() || ids[1].empty() || int(ids[0].size() + ids[1].size()) != S) return false;
  for (int part = 0; part < 2; ++part) {
    const bool lower = part == 0;
    const Eigen::VectorXd cond = lower ? Eigen::VectorXd(theta.segment<3>(kThetaJaw))
                                       : Eigen::VectorXd(theta.segment<4>(kThetaEyeLeft));
    (lower ? ae_lower : ae_upper)
        .JacobianGammaFactors(Gather(gamma, ids[part]), cond, &factors->left[part],
                              &factors->right[part]);
  }
  factors->ids = std::move(ids);
  return true;
}

Eigen::VectorXd Puppet::ProjectStrainsVjp(const Eigen::VectorXd& gamma,
                                          const PoseParameters& theta,
                                          const Eigen::VectorXd& v) const {
  const int S = num_strains();
  if (gamma.size() != S || v.size() != S)
    SINEW_THROW_INPUT() << "puppet: expected " << S << " strains, got " << gamma.size() << " and "
                        << v.size();
  Eigen::VectorXd out = v;  // identity where a partition has no autoencoder
  for (int part = 0; part < 2; ++part) {
    const bool lower = part == 0;
    const StrainAutoencoder* mapped = MappingAutoencoder(lower ? MuscleRegion::kLower : MuscleRegion::kUpper);
    if (mapped == nullptr) continue;
    const StrainAutoencoder& ae = *mapped;
    const std::vector<int> ids =
        PartitionIndices(lower ? MuscleRegion::kLower : MuscleRegion::kUpper);
    if (ids.empty()) continue;
    const Eigen::VectorXd cond = lower ? Eigen::VectorXd(theta.segment<3>(kThetaJaw))
                                       : Eigen::VectorXd(theta.segment<4>(kThetaEyeLeft));
    const Eigen::VectorXd p = ae.VectorJacobianGamma(Gather(gamma, ids), cond, Gather(v, ids));
    for (size_t i = 0; i < ids.size(); ++i) out[ids[i]] = p[i];
  }
  return out;
}

PuppetRows Puppet::Rows(const std::vector<int>& vertex_ids) const {
  const int N = num_vertices();
  PuppetRows rows;
  rows.vertex_ids = vertex_ids;
  const int m = int(vertex_ids.size());
  rows.neutral.resize(3 * m);
  rows.lbs_weights.resize(m, lbs_weights.cols());
  rows.pose_correctives.resize(3 * m, pose_correctives.cols());
  rows.strain_basis.resize(3 * m, strain_basis.cols());
  for (int i = 0; i < m; ++i) {
    const int v = vertex_ids[i];
    if (v < 0 || v >= N) SINEW_THROW_INPUT() << "puppet rows: vertex id " << v << " out of range [0, " << N << ")";
    rows.neutral.segment<3>(3 * i) = neutral.row(v).transpose();
    rows.lbs_weights.row(i) = lbs_weights.row(v);
    rows.pose_correctives.middleRows<3>(3 * i) = pose_correctives.middleRows<3>(3 * v);
    rows.strain_basis.middleRows(3 * i, 3) = strain_basis.middleRows(3 * v, 3);
  }
  return rows;
}

Eigen::VectorXd Puppet::Evaluate(const PuppetRows& rows,
                                 const PoseParameters& theta,
                                 const Eigen::VectorXd& gamma,
                                 PuppetJacobians* jacobians,
                                 StrainMapping mapping) const {
  Eigen::VectorXd out;
  EvaluateBlock(*this, rows.neutral, rows.lbs_weights, rows.pose_correctives, rows.strain_basis,
                theta, gamma, mapping, &out, jacobians);
  return out;
}

Eigen::MatrixX3d Puppet::EvaluateMesh(const PoseParameters& theta,
                                      const Eigen::VectorXd& gamma,
                                      PuppetJacobians* jacobians,
                                      StrainMapping mapping) const {
  Eigen::VectorXd out;
  EvaluateBlock(*this, Stack(neutral), lbs_weights, pose_correctives, strain_basis, theta, gamma,
                mapping, &out, jacobians);
  Eigen::MatrixX3d V(num_vertices(), 3);
  for (int v = 0; v < V.rows(); ++v) V.row(v) = out.segment<3>(3 * v).transpose();
  return V;
}

Eigen::VectorXd Puppet::EvaluateUnposed(const PuppetRows& rows,
                                        const PoseParameters& theta,
                                        const Eigen::VectorXd& gamma,
                                        StrainMapping mapping) const {
  const PoseEvaluation pe = EvaluatePose(theta, false);
  const Eigen::VectorXd g = mapping == StrainMapping::kAutoencoder ? ProjectStrains(gamma, theta) : gamma;
  Eigen::VectorXd x = rows.neutral;
  x.noalias() += rows.pose_correctives * (pe.features - IdentityPoseFeatures());
  if (g.size() > 0) x.noalias() += rows.strain_basis * g;
  return x;
}

Eigen::VectorXd Puppet::UnposedStrainTarget(const PuppetRows& rows,
                                            const PoseParameters& theta,
                                            const Eigen::VectorXd& posed) const {
  const int m = rows.size();
  if (posed.size() != 3 * m) SINEW_THROW_INPUT() << "puppet: expected 3m = " << 3 * m << " posed values, got " << posed.size();
  const PoseEvaluation pe = EvaluatePose(theta, false);
  Eigen::VectorXd y = -(rows.neutral + rows.pose_correctives * (pe.features - IdentityPoseFeatures()));
  for (int v = 0; v < m; ++v) {
    Eigen::Matrix3d A;
    Eigen::Vector3d b;
    double w[kNumJoints];
    for (int j = 0; j < kNumJoints; ++j) w[j] = rows.lbs_weights(v, j);
    BlendedAffine(pe, w, &A, &b);
    y.segment<3>(3 * v) += A.partialPivLu().solve(posed.segment<3>(3 * v) - b);
  }
  return y;
}

Eigen::MatrixXd StrainGram(const PuppetRows& rows) {
  return rows.strain_basis.transpose() * rows.strain_basis;
}

// ---- Files. ----

void WritePuppet(const std::string& dir, Puppet* puppet) {
  puppet->Validate(dir);
  MakeDirectories(dir);
  const Puppet& p = *puppet;
  const int N = p.num_vertices();
  Json j = MakeJsonDocument(kPuppetFormat, 1);
  j["name"] = p.name;
  j["vertex_count"] = N;
  j["face_count"] = int(p.faces.rows());
  j["num_strains"] = p.num_strains();
  j["pose_parameters"] = {"jaw/" + p.jaw_controls[0].name, "jaw/" + p.jaw_controls[1].name,
                          "jaw/" + p.jaw_controls[2].name, "eye_left/yaw", "eye_left/pitch",
                          "eye_right/yaw", "eye_right/pitch"};
  Json muscles = Json::array();
  for (const PuppetMuscle& m : p.muscles) {
    muscles.push_back({{"name", m.name}, {"region", ToString(m.region)}, {"side", ToString(m.side)},
                       {"mirror", m.mirror}});
  }
  j["muscles"] = muscles;
  j["partition"] = {{"lower", p.PartitionIndices(MuscleRegion::kLower)},
                    {"upper", p.PartitionIndices(MuscleRegion::kUpper)}};
  Json joints = Json::array();
  for (int k = 0; k < kNumJoints; ++k) {
    joints.push_back({{"name", ToString(Joint(k))}, {"rest_position", ToJson(p.joint_rest_positions[k])}});
  }
  j["joints"] = joints;
  Json jaw = Json::array();
  for (const ControlRange& c : p.jaw_controls) jaw.push_back(RangeJson(c));
  j["jaw_controls"] = jaw;
  j["rest_jaw_controls"] = ToJson(p.rest_jaw_controls);
  j["jaw_coupling"] = {{p.jaw_coupling(0, 0), p.jaw_coupling(0, 1), p.jaw_coupling(0, 2)},
                       {p.jaw_coupling(1, 0), p.jaw_coupling(1, 1), p.jaw_coupling(1, 2)}};
  j["pupil_distance_mm"] = {p.pupil_distance_mm[0], p.pupil_distance_mm[1]};
  if (p.has_incisor(0) && p.has_incisor(1))
    j["incisors_mm"] = {ToJson(p.incisor_mm[0]), ToJson(p.incisor_mm[1])};
  j["eye_yaw"] = RangeJson(p.eye_yaw);
  j["eye_pitch"] = RangeJson(p.eye_pitch);
  const TrainingRanges& tr = p.training_ranges;
  j["training_ranges"] = {
      {"strain_min", ToStdVector(tr.strain_min)}, {"strain_max", ToStdVector(tr.strain_max)},
      {"jaw_controls_min", ToJson(tr.jaw_controls_min)}, {"jaw_controls_max", ToJson(tr.jaw_controls_max)},
      {"eye_min", ToStdVector(tr.eye_min)}, {"eye_max", ToStdVector(tr.eye_max)}};
  Json files = {{"neutral", "neutral.npy"},
                {"faces", "faces.npy"},
                {"face_mask", "face_mask.npy"},
                {"lbs_weights", "lbs_weights.npy"},
                {"pose_correctives", "pose_correctives.npy"},
                {"strain_basis", "strain_basis.npy"}};
  WriteNpy(JoinPath(dir, "neutral.npy"), MatrixToNpy(p.neutral, NpyDtype::kFloat64));
  {
    std::vector<int32_t> f(p.faces.rows() * 3);
    for (int i = 0; i < p.faces.rows(); ++i)
      for (int k = 0; k < 3; ++k) f[3 * i + k] = p.faces(i, k);
    WriteNpy(JoinPath(dir, "faces.npy"), MakeNpy({int64_t(p.faces.rows()), 3}, f));
  }
  WriteNpy(JoinPath(dir, "face_mask.npy"), IdsToNpy(p.face_mask));
  WriteNpy(JoinPath(dir, "lbs_weights.npy"), MatrixToNpy(p.lbs_weights));
  WriteNpy(JoinPath(dir, "pose_correctives.npy"), MatrixToNpy(p.pose_correctives));
  WriteNpy(JoinPath(dir, "strain_basis.npy"), MatrixToNpy(p.strain_basis));
  files["ae_lower"] = nullptr;
  files["ae_upper"] = nullptr;
  files["jaw_rbf"] = nullptr;
  if (!p.ae_lower.empty()) {
    p.ae_lower.Save(dir, "ae_lower");
    files["ae_lower"] = "ae_lower.json";
  }
  if (!p.ae_upper.empty()) {
    p.ae_upper.Save(dir, "ae_upper");
    files["ae_upper"] = "ae_upper.json";
  }
  if (!p.jaw_rbf.empty()) {
    p.jaw_rbf.Save(dir, "jaw_rbf");
    files["jaw_rbf"] = "jaw_rbf.json";
  }
  j["strain_mapping"] = p.strain_mapping == StrainMapping::kLinear ? "linear" : "autoencoder";
  j["prior"] = {{"rank", p.prior.rank()}};
  if (p.prior.rank() > 0) {
    WriteNpy(JoinPath(dir, "prior_mean.npy"), VectorToNpy(p.prior.mean, NpyDtype::kFloat32));
    WriteNpy(JoinPath(dir, "prior_basis.npy"), MatrixToNpy(p.prior.basis));
    WriteNpy(JoinPath(dir, "prior_variances.npy"), VectorToNpy(p.prior.variances, NpyDtype::kFloat64));
    files["prior_mean"] = "prior_mean.npy";
    files["prior_basis"] = "prior_basis.npy";
    files["prior_variances"] = "prior_variances.npy";
  }
  files["strain_prior_mean"] = nullptr;
  files["strain_prior_covariance"] = nullptr;
  if (!p.strain_prior.empty()) {
    WriteNpy(JoinPath(dir, "strain_prior_mean.npy"), VectorToNpy(p.strain_prior.mean, NpyDtype::kFloat64));
    WriteNpy(JoinPath(dir, "strain_prior_covariance.npy"), MatrixToNpy(p.strain_prior.covariance, NpyDtype::kFloat64));
    files["strain_prior_mean"] = "strain_prior_mean.npy";
    files["strain_prior_covariance"] = "strain_prior_covariance.npy";
  }
  j["facs_shapes"] = int(p.facs_shapes.cols());
  if (p.facs_shapes.cols() > 0) {
    WriteNpy(JoinPath(dir, "facs_shapes.npy"), MatrixToNpy(p.facs_shapes));
    files["facs_shapes"] = "facs_shapes.npy";
  }
  j["files"] = files;
  puppet->content_hash = ContentHash(dir, ArrayStems());
  j["content_hash"] = puppet->content_hash;
  WriteJson(JoinPath(dir, "puppet.json"), j);
}

Puppet ReadPuppet(const std::string& dir) {
  const std::string path = JoinPath(dir, "puppet.json");
  const Json j = ReadJsonFormat(path, kPuppetFormat, 1);
  const JsonReader r(j, path);
  Puppet p;
  p.name = r.String("name", "actor");
  const int N = r.Int("vertex_count");
  const int F = r.Int("face_count");
  const int S = r.Int("num_strains");
  if (N < 1) r.Fail("vertex_count", "a positive integer");
  if (S < 0) r.Fail("num_strains", ">= 0");
  const std::string hash = r.String("content_hash");
  const std::string actual = ContentHash(dir, ArrayStems());
  if (hash != actual) {
    SINEW_THROW_INPUT() << path << ": content_hash " << hash << " does not match the files (" << actual
                        << "): the puppet was modified or is incomplete";
  }
  const JsonReader muscles = r.At("muscles");
  if (int(muscles.Size()) != S) r.Fail("muscles", std::to_string(S) + " entries (num_strains)");
  for (size_t i = 0; i < muscles.Size(); ++i) {
    const JsonReader m = muscles.At(i);
    PuppetMuscle pm;
    pm.name = m.String("name");
    try {
      pm.region = MuscleRegionFromString(m.String("region"));
      pm.side = MuscleSideFromString(m.String("side", "center"));
    } catch (const InputError& e) {
      SINEW_THROW_INPUT() << m.where() << ": " << e.what();
    }
    pm.mirror = m.String("mirror", "");
    p.muscles.push_back(pm);
  }
  const JsonReader joints = r.At("joints");
  if (joints.Size() != kNumJoints) r.Fail("joints", "4 joints (head, jaw, eye_left, eye_right)");
  for (int k = 0; k < kNumJoints; ++k) {
    const JsonReader jr = joints.At(k);
    if (jr.String("name") != ToString(Joint(k))) jr.Fail(jr.where() + ".name", ToString(Joint(k)));
    p.joint_rest_positions[k] = jr.Vector3("rest_position");
  }
  const JsonReader jaw = r.At("jaw_controls");
  if (jaw.Size() != kNumJawControls) r.Fail("jaw_controls", "3 controls");
  for (size_t k = 0; k < jaw.Size(); ++k) p.jaw_controls.push_back(ReadRange(jaw.At(k)));
  p.rest_jaw_controls = r.Vector3("rest_jaw_controls");
  p.jaw_coupling.col(0) = p.rest_jaw_controls.tail<2>();
  if (j.contains("jaw_coupling")) {
    const Json& c = j.at("jaw_coupling");
    if (!c.is_array() || c.size() != 2 || !c[0].is_array() || c[0].size() != 3 || !c[1].is_array() ||
        c[1].size() != 3)
      r.Fail("jaw_coupling", "two rows of three numbers (lateral, protrusion: a, b, c)");
    for (int q = 0; q < 2; ++q)
      for (int k = 0; k < 3; ++k) {
        if (!c[q][k].is_number()) r.Fail("jaw_coupling", "numbers");
        p.jaw_coupling(q, k) = c[q][k].get<double>();
      }
    if (!p.jaw_coupling.allFinite()) r.Fail("jaw_coupling", "finite numbers");
  }
  if (r.Has("pupil_distance_mm")) {  // optional: older puppets have none
    const std::vector<double> d = r.Doubles("pupil_distance_mm", 2);
    for (int s = 0; s < 2; ++s) {
      if (!std::isfinite(d[s]) || d[s] < 0) r.Fail("pupil_distance_mm", "two distances >= 0 (mm)");
      p.pupil_distance_mm[s] = d[s];
    }
  }
  if (r.Has("incisors_mm")) {  // optional: older puppets have none
    const JsonReader inc = r.At("incisors_mm");
    if (inc.Size() != 2) r.Fail("incisors_mm", "[upper, lower] incisor points (mm)");
    for (int s = 0; s < 2; ++s) {
      const JsonReader point = inc.At(s);
      const std::vector<double> x = point.AsDoubles(3);
      p.incisor_mm[s] = Eigen::Vector3d(x[0], x[1], x[2]);
      if (!p.incisor_mm[s].allFinite()) r.Fail("incisors_mm", "finite points (mm)");
    }
  }
  p.eye_yaw = ReadRange(r.At("eye_yaw"));
  p.eye_pitch = ReadRange(r.At("eye_pitch"));
  {
    const JsonReader tr = r.At("training_ranges");
    auto vec = [&](const std::string& key, int n) {
      const std::vector<double> v = tr.Doubles(key, n);
      return Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(v.data(), n));
    };
    p.training_ranges.strain_min = vec("strain_min", S);
    p.training_ranges.strain_max = vec("strain_max", S);
    p.training_ranges.jaw_controls_min = tr.Vector3("jaw_controls_min");
    p.training_ranges.jaw_controls_max = tr.Vector3("jaw_controls_max");
    p.training_ranges.eye_min = vec("eye_min", 4);
    p.training_ranges.eye_max = vec("eye_max", 4);
  }
  const JsonReader files = r.At("files");
  auto file = [&](const std::string& key) { return JoinPath(dir, files.String(key)); };
  p.neutral = ReadMatrix(file("neutral"), N, 3);
  {
    const std::string fp = file("faces");
    const NpyArray a = ReadNpy(fp);
    CheckShape(a, {F, 3}, fp);
    p.faces.resize(F, 3);
    for (int i = 0; i < F; ++i)
      for (int k = 0; k < 3; ++k) p.faces(i, k) = int(a.At(3 * i + k));
  }
  {
    const std::string fp = file("face_mask");
    const NpyArray a = ReadNpy(fp);
    CheckShape(a, {-1}, fp);
    for (int64_t i = 0; i < a.size(); ++i) p.face_mask.push_back(int(a.At(i)));
  }
  p.lbs_weights = ReadMatrix(file("lbs_weights"), N, kNumJoints);
  p.pose_correctives = ReadMatrix(file("pose_correctives"), 3 * N, kNumPoseFeatures);
  p.strain_basis = ReadMatrix(file("strain_basis"), 3 * N, S);
  // At() throws InputError naming the field when it is missing (null: the puppet has none).
  if (!files.At("ae_lower").json().is_null()) p.ae_lower = StrainAutoencoder::Load(dir, "ae_lower");
  if (!files.At("ae_upper").json().is_null()) p.ae_upper = StrainAutoencoder::Load(dir, "ae_upper");
  if (!files.At("jaw_rbf").json().is_null()) p.jaw_rbf = JawRbf::Load(dir, "jaw_rbf");
  {
    const std::string mapping = r.String("strain_mapping", "autoencoder");
    if (mapping == "linear") p.strain_mapping = StrainMapping::kLinear;
    else if (mapping != "autoencoder") r.Fail("strain_mapping", "\"linear\" or \"autoencoder\"");
  }
  const int rank = r.At("prior").Int("rank");
  if (rank > 0) {
    p.prior.mean = ReadVector(file("prior_mean"), 3 * N);
    p.prior.basis = ReadMatrix(file("prior_basis"), 3 * N, rank);
    p.prior.variances = ReadVector(file("prior_variances"), rank);
  }
  // Optional (puppets trained before the strain prior have no such entry).
  if (files.json().contains("strain_prior_mean") && !files.json().at("strain_prior_mean").is_null()) {
    p.strain_prior.mean = ReadVector(file("strain_prior_mean"), S);
    p.strain_prior.covariance = ReadMatrix(file("strain_prior_covariance"), S, S);
  }
  const int K = r.Int("facs_shapes");
  if (K > 0) p.facs_shapes = ReadMatrix(file("facs_shapes"), 3 * N, K);
  p.content_hash = hash;
  p.Validate(path);
  return p;
}

}  // namespace sinew
