#include "model/training.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <queue>

#include "core/error.h"
#include "core/file.h"
#include "core/logging.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "core/random.h"
#include "model/actor.h"
#include "model/dataset.h"
#include "model/lbs.h"
#include "model/muscles.h"

namespace sinew {
namespace {

using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

struct ClipData {
  ClipInfo info;
  std::string meshes_path, poses_path;
  PoseTrack poses;
  bool holdout = false;
  int first_train_index = 0;  // index of frame 0 among training frames (training clips)
  Eigen::MatrixXd measured;   // F x S measured strains (§5.1)
  Eigen::MatrixXd refined;    // F x S refined strains (stage 3)
};

// The true joint transforms (joint_from_rest) of a dataset frame.
std::vector<Rigid3d> TrueTransforms(const Actor& actor, const FramePose& p) {
  return FramePoseTransforms(actor.joint_rest_positions, p);
}

PoseFeatureVector TrueFeatureDelta(const FramePose& p) {
  PoseFeatureVector f;
  const Eigen::Matrix<double, 6, 1> jaw6 = p.jaw_transform;
  PoseFeaturesFromPose<double>(p.eye_left.data(), p.eye_right.data(), jaw6.data(), f.data());
  return f - IdentityPoseFeatures();
}

void Blend(const Eigen::MatrixXd& W, int v, const std::vector<Rigid3d>& t, Eigen::Matrix3d* A, Eigen::Vector3d* b) {
  A->setIdentity();
  b->setZero();
  for (int j = 0; j < kNumJoints; ++j) {
    const double w = W(v, j);
    if (w == 0.0) continue;
    *A += w * (t[j].rotation - Eigen::Matrix3d::Identity());
    *b += w * t[j].translation;
  }
}

// A vertex that only the head moves: its blend is the head's identity (meshes are in head space).
bool HeadOnly(const Eigen::MatrixXd& W, int v) {
  return W(v, 0) == 1.0 && W(v, 1) == 0.0 && W(v, 2) == 0.0 && W(v, 3) == 0.0;
}

// Unposed residual W⁻¹(V) − T of one frame into r (3N).
void UnposedResidual(const float* V, const Eigen::VectorXd& T, const Eigen::MatrixXd& W,
                     const std::vector<Rigid3d>& t, double* r) {
  const int N = int(W.rows());
  for (int v = 0; v < N; ++v) {
    if (HeadOnly(W, v)) {  // A = I, b = 0: most of the face
      for (int k = 0; k < 3; ++k) r[3 * v + k] = double(V[3 * v + k]) - T[3 * v + k];
      continue;
    }
    Eigen::Matrix3d A;
    Eigen::Vector3d b;
    Blend(W, v, t, &A, &b);
    const Eigen::Vector3d x(V[3 * v], V[3 * v + 1], V[3 * v + 2]);
    const Eigen::Vector3d u = A.inverse() * (x - b);
    for (int k = 0; k < 3; ++k) r[3 * v + k] = u[k] - T[3 * v + k];
  }
}

// Posed vertex errors ‖A_v d_v‖ on the face mask for an unposed difference d (prediction − truth);
// exact, since skinning is affine per vertex.
void AddPosedErrors(const double* d, const Eigen::MatrixXd& W, const std::vector<Rigid3d>& t,
                    const std::vector<int>& mask, VertexErrorStats* stats) {
  for (int v : mask) {
    const Eigen::Vector3d dv(d[3 * v], d[3 * v + 1], d[3 * v + 2]);
    if (HeadOnly(W, v)) {
      stats->Add(dv.norm());
      continue;
    }
    Eigen::Matrix3d A;
    Eigen::Vector3d b;
    Blend(W, v, t, &A, &b);
    stats->Add((A * dv).norm());
  }
}

constexpr int kBlocks = 16;  // fixed row/column blocks: results independent of thread count

// acc (k x 3N) += left (k x B) · Yᵀ (Y 3N x B).
void AccumulateOuter(Eigen::MatrixXd* acc, const Eigen::MatrixXd& left, const Eigen::MatrixXd& Y, int threads) {
  const int n = int(Y.rows());
  ParallelFor(0, kBlocks, threads, [&](int b) {
    const int c0 = int(int64_t(n) * b / kBlocks), c1 = int(int64_t(n) * (b + 1) / kBlocks);
    if (c1 > c0) acc->middleCols(c0, c1 - c0).noalias() += left * Y.middleRows(c0, c1 - c0).transpose();
  });
}

// Eᵀ Y (k x B) for E 3N x k, Y 3N x B.
Eigen::MatrixXd TransposeTimes(const Eigen::MatrixXd& E, const Eigen::MatrixXd& Y, int threads) {
  const int n = int(Y.rows());
  std::vector<Eigen::MatrixXd> partial(kBlocks);
  ParallelFor(0, kBlocks, threads, [&](int b) {
    const int r0 = int(int64_t(n) * b / kBlocks), r1 = int(int64_t(n) * (b + 1) / kBlocks);
    partial[b] = E.middleRows(r0, r1 - r0).transpose() * Y.middleRows(r0, r1 - r0);
  });
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(E.cols(), Y.cols());
  for (const auto& p : partial) out += p;
  return out;
}

// Y (3N x B) -= E G for E 3N x k, G k x B.
void SubtractTimes(const Eigen::MatrixXd& E, const Eigen::MatrixXd& G, Eigen::MatrixXd* Y, int threads) {
  const int n = int(E.rows());
  ParallelFor(0, kBlocks, threads, [&](int b) {
    const int r0 = int(int64_t(n) * b / kBlocks), r1 = int(int64_t(n) * (b + 1) / kBlocks);
    if (r1 > r0) Y->middleRows(r0, r1 - r0).noalias() -= E.middleRows(r0, r1 - r0) * G;
  });
}

// E G (3N x B) for E 3N x k, G k x B.
Eigen::MatrixXd Times(const Eigen::MatrixXd& E, const Eigen::MatrixXd& G, int threads) {
  const int n = int(E.rows());
  Eigen::MatrixXd out(n, G.cols());
  ParallelFor(0, kBlocks, threads, [&](int b) {
    const int r0 = int(int64_t(n) * b / kBlocks), r1 = int(int64_t(n) * (b + 1) / kBlocks);
    if (r1 > r0) out.middleRows(r0, r1 - r0).noalias() = E.middleRows(r0, r1 - r0) * G;
  });
  return out;
}

// Geodesic (edge-length Dijkstra) distance from the seed vertices, capped at `limit`.
std::vector<double> GeodesicDistance(const Eigen::MatrixX3d& V, const FaceMatrix& F,
                                     const std::vector<char>& seed, double limit) {
  const int N = int(V.rows());
  std::vector<std::vector<int>> adj(N);
  for (int f = 0; f < F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      adj[F(f, k)].push_back(F(f, (k + 1) % 3));
      adj[F(f, (k + 1) % 3)].push_back(F(f, k));
    }
  }
  std::vector<double> dist(N, std::numeric_limits<double>::infinity());
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
  for (int v = 0; v < N; ++v) {
    if (seed[v]) {
      dist[v] = 0.0;
      queue.push({0.0, v});
    }
  }
  while (!queue.empty()) {
    const auto [d, v] = queue.top();
    queue.pop();
    if (d > dist[v] || d > limit) continue;
    for (int u : adj[v]) {
      const double nd = d + (V.row(u) - V.row(v)).norm();
      if (nd < dist[u]) {
        dist[u] = nd;
        queue.push({nd, u});
      }
    }
  }
  return dist;
}

double PointSegmentDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double l2 = ab.squaredNorm();
  const double s = l2 > 0 ? std::clamp((p - a).dot(ab) / l2, 0.0, 1.0) : 0.0;
  return (p - a - s * ab).norm();
}

// A stage that measures no vertex error (the autoencoder, the prior) has null mean and max.
Json StatsJson(const VertexErrorStats& s) {
  if (s.count == 0) return {{"mean_mm", nullptr}, {"max_mm", nullptr}, {"samples", 0}};
  return {{"mean_mm", s.mean_mm()}, {"max_mm", s.max_mm}, {"samples", s.count}};
}

Eigen::MatrixXd GatherCols(const Eigen::MatrixXd& m, const std::vector<int>& cols) {
  Eigen::MatrixXd out(m.rows(), cols.size());
  for (size_t i = 0; i < cols.size(); ++i) out.col(i) = m.col(cols[i]);
  return out;
}

// The training poses' lateral and protrusion controls as quadratics in the opening (least
// squares, a small ridge on the slope and curvature; Puppet::jaw_coupling).
Eigen::Matrix<double, 2, 3> FitJawCoupling(const std::vector<ClipData>& clips) {
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Matrix<double, 3, 2> b = Eigen::Matrix<double, 3, 2>::Zero();
  for (const ClipData& c : clips) {
    if (c.holdout) continue;
    for (const FramePose& f : c.poses.frames) {
      const double o = f.jaw_controls[0];
      const Eigen::Vector3d x(1.0, o, o * o);
      A += x * x.transpose();
      b += x * f.jaw_controls.tail<2>().transpose();
    }
  }
  if (A(0, 0) < 1) return Eigen::Matrix<double, 2, 3>::Zero();
  const double ridge = 1e-6 * A(0, 0);
  A(1, 1) += ridge;
  A(2, 2) += ridge;
  return A.ldlt().solve(b).transpose();
}

class Trainer {
 public:
  Trainer(const TrainOptions& options, Puppet* puppet) : o_(options), p_(*puppet) {
    threads_ = options.num_threads > 0 ? options.num_threads : DefaultThreadCount();
    summary_.stages.reserve(32);  // stage references stay valid
  }
  TrainSummary Run();

 private:
  void LoadAndValidate();
  void ReadGivenStrains();
  void StageLbs();
  void StagePoseCorrectives();
  void StageStrainBasis();
  void StageAutoencoder();
  void StageJawRbf();
  void StagePriorAndFacs();
  void StageFullModel();

  // Calls fn(clip, meshes, f0, f1) for chunks of every selected clip.
  template <typename Fn>
  void ForEachChunk(const std::string& label, bool train, bool holdout, Fn fn);
  // Residuals of frames [f0, f1): W⁻¹(V) − T (3N x B), in parallel over frames, into a buffer
  // that keeps its storage from chunk to chunk.
  void Residuals(const ClipData& clip, const ClipMeshes& m, int f0, int f1, Eigen::MatrixXd* R) const;
  // Pose-corrected residuals Y = W⁻¹(V) − T − P ΔR (3N x B).
  void CorrectedResiduals(const ClipData& clip, const ClipMeshes& m, int f0, int f1, Eigen::MatrixXd* Y) const;
  bool ReportFrame(const ClipData& clip, int f) const {
    return clip.holdout || (clip.first_train_index + f) % report_stride_ == 0;
  }
  StageReport& NewStage(const std::string& name) {
    summary_.stages.push_back(StageReport{name, {}, {}, 0.0});
    return summary_.stages.back();
  }
  void LogStage(const StageReport& s) const {
    SINEW_LOG(Info) << "train: " << s.name << ": train " << s.train.mean_mm() << " mm mean, "
                    << s.train.max_mm << " mm max; held-out " << s.holdout.mean_mm() << " / "
                    << s.holdout.max_mm << " mm (" << s.seconds << " s)";
  }

  const TrainOptions& o_;
  Puppet& p_;
  int threads_ = 1;
  Actor actor_;
  Eigen::VectorXd rest_lengths_;
  std::vector<ClipData> clips_;
  int N_ = 0, S_ = 0, train_frames_ = 0, holdout_frames_ = 0, report_stride_ = 1;
  Eigen::VectorXd T_;  // 3N stacked neutral
  PoseFeatureVector feature_scale_ = PoseFeatureVector::Ones();
  // Strided training frames for the prior and the FACS shapes (posed, float) with their poses.
  std::vector<std::vector<float>> prior_frames_;
  std::vector<FramePose> prior_poses_;
  // Normal equations of the first strain-basis solve (measured strains against the pose-corrected
  // residual), gathered in the pose-correctives pass: GᵀY = GᵀR − (G ΔRᵀ) Pᵀ once P is known.
  Eigen::MatrixXd strain_gram_, strain_rhs_;
  Eigen::MatrixXd chunk_;   // residual buffer reused by every pass
  ClipMeshes clip_buffer_;  // the clip being streamed, storage reused
  TrainSummary summary_;
  Json report_;
};

void TrainOptionsCheckPositive(double v, const char* field) {
  if (!(v > 0)) SINEW_THROW_INPUT() << "train options: " << field << " must be > 0, got " << v;
}

template <typename Fn>
void Trainer::ForEachChunk(const std::string& label, bool train, bool holdout, Fn fn) {
  long total = 0;
  for (const ClipData& c : clips_) {
    if ((c.holdout && holdout) || (!c.holdout && train)) total += c.info.num_frames;
  }
  Progress progress("train: " + label, total, "frames");
  for (ClipData& c : clips_) {
    if (!((c.holdout && holdout) || (!c.holdout && train))) continue;
    ReadClipMeshes(c.meshes_path, N_, c.info.num_frames, &clip_buffer_);
    const ClipMeshes& m = clip_buffer_;
    for (int f0 = 0; f0 < m.num_frames; f0 += o_.chunk_frames) {
      const int f1 = std::min(m.num_frames, f0 + o_.chunk_frames);
      fn(c, m, f0, f1);
      progress.Advance(f1 - f0);
    }
  }
  progress.Finish();
}

void Trainer::Residuals(const ClipData& clip, const ClipMeshes& m, int f0, int f1, Eigen::MatrixXd* R) const {
  R->resize(3 * N_, f1 - f0);
  ParallelFor(f0, f1, threads_, [&](int f) {
    UnposedResidual(m.data.data() + size_t(f) * 3 * N_, T_, p_.lbs_weights,
                    TrueTransforms(actor_, clip.poses.frames[f]), R->col(f - f0).data());
  });
}

void Trainer::CorrectedResiduals(const ClipData& clip, const ClipMeshes& m, int f0, int f1, Eigen::MatrixXd* Y) const {
  Residuals(clip, m, f0, f1, Y);
  Eigen::MatrixXd D(kNumPoseFeatures, f1 - f0);
  for (int f = f0; f < f1; ++f) D.col(f - f0) = TrueFeatureDelta(clip.poses.frames[f]);
  SubtractTimes(p_.pose_correctives, D, Y, threads_);
}

void Trainer::LoadAndValidate() {
  actor_ = ReadActor(o_.actor_dir);
  N_ = actor_.num_vertices();
  S_ = actor_.muscles.size();
  if (S_ < 1) SINEW_THROW_INPUT() << JoinPath(o_.actor_dir, "muscles.json") << ": no muscle curves";
  rest_lengths_ = CurveLengths(actor_.muscles, actor_.neutral.vertices, actor_.neutral.faces);
  CheckRestLengths(actor_.muscles, rest_lengths_, JoinPath(o_.actor_dir, "muscles.json"));
  if (actor_.face_mask.empty()) SINEW_THROW_INPUT() << JoinPath(o_.actor_dir, "actor.json") << ": empty face_mask";
  const DatasetIndex index = ReadDatasetIndex(o_.dataset_dir);
  const std::string index_path = JoinPath(o_.dataset_dir, "dataset.json");
  if (index.num_vertices != N_) {
    SINEW_THROW_INPUT() << index_path << ": vertex_count " << index.num_vertices << " but the actor's neutral has "
                        << N_ << " vertices";
  }
  const int C = int(index.clips.size());
  if (C < 1) SINEW_THROW_INPUT() << index_path << ": no clips";
  if (o_.holdout_clips >= C) {
    SINEW_THROW_INPUT() << "train: --holdout-clips " << o_.holdout_clips << " leaves no training clip ("
                        << index_path << " has " << C << " clips)";
  }
  std::vector<char> held(C, 0);
  for (int k = 0; k < o_.holdout_clips; ++k) {
    int i = std::clamp(int(std::lround(double(k + 1) * C / (o_.holdout_clips + 1))), 1, C - 1);
    while (held[i]) i = (i + 1) % C == 0 ? 1 : (i + 1) % C;
    held[i] = 1;
  }
  for (int i = 0; i < C; ++i) {
    ClipData c;
    c.info = index.clips[i];
    c.holdout = held[i];
    const std::string dir = ClipDir(o_.dataset_dir, c.info.name);
    c.meshes_path = JoinPath(dir, "meshes.npy");
    c.poses_path = JoinPath(dir, "poses.json");
    if (!FileExists(c.poses_path)) SINEW_THROW_INPUT() << c.poses_path << ": missing poses for clip '" << c.info.name << "'";
    if (!FileExists(c.meshes_path)) SINEW_THROW_INPUT() << c.meshes_path << ": cannot open (missing clip meshes?)";
    const std::vector<int64_t> shape = ReadNpyHeader(c.meshes_path).shape;
    if (shape.size() != 3 || shape[1] != N_ || shape[2] != 3) {
      SINEW_THROW_INPUT() << c.meshes_path << ": expected shape (" << c.info.num_frames << ", " << N_ << ", 3)";
    }
    if (shape[0] != c.info.num_frames) {
      SINEW_THROW_INPUT() << c.meshes_path << ": " << shape[0] << " frames but " << index_path << " says "
                          << c.info.num_frames << " for clip '" << c.info.name << "'";
    }
    c.poses = ReadPoses(c.poses_path);
    if (int(c.poses.frames.size()) != c.info.num_frames) {
      SINEW_THROW_INPUT() << c.poses_path << ": " << c.poses.frames.size() << " frames but the clip has "
                          << c.info.num_frames;
    }
    for (size_t f = 0; f < c.poses.frames.size(); ++f) {
      const FramePose& fp = c.poses.frames[f];
      if (!fp.has_jaw_controls) {
        SINEW_THROW_INPUT() << c.poses_path << ": frames[" << f << "].jaw_controls missing (the jaw RBF needs them)";
      }
      if (!fp.jaw_controls.allFinite() || !fp.jaw_transform.allFinite() || !fp.eye_left.allFinite() ||
          !fp.eye_right.allFinite()) {
        SINEW_THROW_INPUT() << c.poses_path << ": frames[" << f << "]: non-finite pose";
      }
    }
    if (c.holdout) {
      holdout_frames_ += c.info.num_frames;
      summary_.holdout_clips.push_back(c.info.name);
    } else {
      c.first_train_index = train_frames_;
      train_frames_ += c.info.num_frames;
      summary_.train_clips.push_back(c.info.name);
    }
    clips_.push_back(std::move(c));
  }
  if (train_frames_ < 2) SINEW_THROW_INPUT() << index_path << ": fewer than 2 training frames";
  report_stride_ = std::max(1, (train_frames_ + o_.report_max_frames - 1) / o_.report_max_frames);
  T_.resize(3 * N_);
  for (int v = 0; v < N_; ++v) T_.segment<3>(3 * v) = actor_.neutral.vertices.row(v).transpose();

  // The puppet's fixed parts.
  p_.name = actor_.name;
  p_.neutral = actor_.neutral.vertices;
  p_.faces = actor_.neutral.faces;
  p_.face_mask = actor_.face_mask;
  p_.joint_rest_positions = actor_.joint_rest_positions;
  for (const RigidPart& part : actor_.parts) {
    if (!part.is_eye) continue;
    const int side = part.joint == Joint::kEyeLeft ? 0 : part.joint == Joint::kEyeRight ? 1 : -1;
    if (side < 0) continue;
    const double R = part.eye.eyeball_radius_mm, r = part.eye.pupil_radius_mm;
    p_.pupil_distance_mm[side] = std::sqrt(std::max(0.0, R * R - r * r));  // the pupil disc on the eyeball
  }
  for (int s = 0; s < 2; ++s)
    if (const RigidPart* teeth = actor_.FindPart(s == 0 ? "teeth_upper" : "teeth_lower")) {
      if (teeth->mesh.vertices.rows() > 0) p_.incisor_mm[s] = IncisorPoint(*teeth);
    }
  p_.jaw_controls = actor_.jaw_controls;
  p_.eye_yaw = actor_.eye_yaw;
  p_.eye_pitch = actor_.eye_pitch;
  p_.rest_jaw_controls.setZero();
  p_.muscles.clear();
  for (const MuscleCurve& c : actor_.muscles.curves) p_.muscles.push_back({c.name, c.region, c.side, c.mirror});
  p_.lbs_weights = Eigen::MatrixXd::Zero(N_, kNumJoints);
  p_.lbs_weights.col(0).setOnes();
  p_.pose_correctives = Eigen::MatrixXd::Zero(3 * N_, kNumPoseFeatures);
  p_.strain_basis = Eigen::MatrixXd::Zero(3 * N_, S_);
  // Control ranges seen in training.
  TrainingRanges& tr = p_.training_ranges;
  tr.jaw_controls_min.setConstant(1e300);
  tr.jaw_controls_max.setConstant(-1e300);
  tr.eye_min.setConstant(1e300);
  tr.eye_max.setConstant(-1e300);
  for (const ClipData& c : clips_) {
    if (c.holdout) continue;
    for (const FramePose& f : c.poses.frames) {
      tr.jaw_controls_min = tr.jaw_controls_min.cwiseMin(f.jaw_controls);
      tr.jaw_controls_max = tr.jaw_controls_max.cwiseMax(f.jaw_controls);
      Eigen::Vector4d e(f.eye_left.x(), f.eye_left.y(), f.eye_right.x(), f.eye_right.y());
      tr.eye_min = tr.eye_min.cwiseMin(e);
      tr.eye_max = tr.eye_max.cwiseMax(e);
    }
  }
  p_.jaw_coupling = FitJawCoupling(clips_);
}

// The strains of every clip from clips/<clip>/strains.npy (TrainOptions::given_strains).
void Trainer::ReadGivenStrains() {
  for (ClipData& c : clips_) {
    const std::string path = JoinPath(ClipDir(o_.dataset_dir, c.info.name), "strains.npy");
    if (!FileExists(path)) SINEW_THROW_INPUT() << path << ": missing (given strains of clip '" << c.info.name << "')";
    const NpyArray a = ReadNpy(path);
    CheckShape(a, {c.info.num_frames, S_}, path);
    CheckFinite(a, path);
    c.measured = NpyToMatrix(a, path, S_);
  }
  report_["strain_source"] = "given (clips/<clip>/strains.npy)";
}

// §6 step 1, and the measured strains of every frame (§5.1).
void Trainer::StageLbs() {
  const auto start = Clock::now();
  StageReport& stage = NewStage("lbs");
  const int lbs_stride = std::max(1, (train_frames_ + o_.lbs_max_frames - 1) / o_.lbs_max_frames);
  const int prior_cap = std::max(o_.prior_max_frames, o_.facs_shapes);
  const int prior_stride = std::max(1, (train_frames_ + prior_cap - 1) / prior_cap);
  std::vector<Eigen::MatrixX3d> frames;
  std::vector<std::vector<Rigid3d>> transforms;
  const CurveLengthEvaluator lengths(actor_.muscles, actor_.neutral.faces);
  const bool own_strains = !o_.given_strains;
  if (!own_strains) ReadGivenStrains();
  ForEachChunk("measure strains", true, true, [&](ClipData& c, const ClipMeshes& m, int f0, int f1) {
    if (own_strains) {
      if (f0 == 0) c.measured.resize(m.num_frames, S_);
      ParallelFor(f0, f1, threads_, [&](int f) {
        const Eigen::VectorXd s = lengths.Lengths(m.data.data() + size_t(f) * 3 * N_);
        c.measured.row(f) = ((s - rest_lengths_).array() / rest_lengths_.array()).matrix().transpose();
      });
      if (!c.measured.middleRows(f0, f1 - f0).allFinite()) {
        SINEW_THROW_INPUT() << c.meshes_path << ": non-finite strains (degenerate curve on a frame?)";
      }
    }
    if (c.holdout) return;
    for (int f = f0; f < f1; ++f) {
      const int g = c.first_train_index + f;
      if (g % lbs_stride == 0) {
        frames.push_back(m.Frame(f));
        transforms.push_back(TrueTransforms(actor_, c.poses.frames[f]));
      }
      if (g % prior_stride == 0) {
        prior_frames_.emplace_back(m.data.begin() + size_t(f) * 3 * N_, m.data.begin() + size_t(f + 1) * 3 * N_);
        prior_poses_.push_back(c.poses.frames[f]);
      }
    }
  });
  // Candidates: head everywhere; eyes near their centres; the jaw where its motion explains the
  // data (jaw-only least-squares weight) below the eyes.
  const Eigen::MatrixX3d& X = actor_.neutral.vertices;
  LbsCandidateMask mask = LbsCandidateMask::Constant(N_, kNumJoints, false);
  const double eye_y = std::min(actor_.joint_rest_positions[int(Joint::kEyeLeft)].y(),
                                actor_.joint_rest_positions[int(Joint::kEyeRight)].y());
  ParallelFor(0, N_, threads_, [&](int v) {
    mask(v, 0) = true;
    const Eigen::Vector3d x = X.row(v).transpose();
    double num = 0, den = 0;
    for (size_t t = 0; t < frames.size(); ++t) {
      const Rigid3d& J = transforms[t][int(Joint::kJaw)];
      const Eigen::Vector3d u = J * x - x;
      num += (frames[t].row(v).transpose() - x).dot(u);
      den += u.squaredNorm();
    }
    mask(v, 1) = den > 0 && num / den >= o_.jaw_candidate_min_weight && x.y() < eye_y;
    for (int j = 2; j < 4; ++j) {
      mask(v, j) = (x - actor_.joint_rest_positions[j]).norm() <= o_.eye_candidate_radius_mm;
    }
  });
  LbsFitOptions lbs;
  lbs.ridge = o_.lbs_ridge;
  lbs.num_threads = threads_;
  p_.lbs_weights = FitLbsWeights(lbs, X, frames, transforms, mask);
  frames.clear();
  transforms.clear();
  int counts[kNumJoints] = {0, 0, 0, 0};
  for (int v = 0; v < N_; ++v)
    for (int j = 0; j < kNumJoints; ++j) counts[j] += p_.lbs_weights(v, j) > 1e-3;
  report_["lbs"] = {{"frames_used", int((train_frames_ + lbs_stride - 1) / lbs_stride)},
                    {"frame_stride", lbs_stride},
                    {"vertices_with_weight", {{"head", counts[0]}, {"jaw", counts[1]}, {"eye_left", counts[2]}, {"eye_right", counts[3]}}}};
  // Strain training ranges.
  p_.training_ranges.strain_min = Eigen::VectorXd::Constant(S_, 1e300);
  p_.training_ranges.strain_max = Eigen::VectorXd::Constant(S_, -1e300);
  for (const ClipData& c : clips_) {
    if (c.holdout) continue;
    p_.training_ranges.strain_min = p_.training_ranges.strain_min.cwiseMin(c.measured.colwise().minCoeff().transpose());
    p_.training_ranges.strain_max = p_.training_ranges.strain_max.cwiseMax(c.measured.colwise().maxCoeff().transpose());
  }
  stage.seconds = SecondsSince(start);
}

// §6 step 2 (errors of step 1 are measured in the same pass).
void Trainer::StagePoseCorrectives() {
  const auto start = Clock::now();
  StageReport& lbs_stage = summary_.stages.back();
  // Feature scale: RMS of R(θ) − R(θ*) over training frames.
  PoseFeatureVector ss = PoseFeatureVector::Zero();
  for (const ClipData& c : clips_) {
    if (c.holdout) continue;
    for (const FramePose& f : c.poses.frames) ss += TrueFeatureDelta(f).cwiseAbs2();
  }
  for (int k = 0; k < kNumPoseFeatures; ++k) {
    const double rms = std::sqrt(ss[k] / train_frames_);
    feature_scale_[k] = rms > 1e-9 ? rms : 0.0;  // 0: feature never varies, not used
  }
  Eigen::MatrixXd ZtZ = Eigen::MatrixXd::Zero(kNumPoseFeatures, kNumPoseFeatures);
  Eigen::MatrixXd ZtR = Eigen::MatrixXd::Zero(kNumPoseFeatures, 3 * N_);
  Eigen::MatrixXd GtD = Eigen::MatrixXd::Zero(S_, kNumPoseFeatures);
  strain_gram_ = Eigen::MatrixXd::Zero(S_, S_);
  strain_rhs_ = Eigen::MatrixXd::Zero(S_, 3 * N_);
  ForEachChunk("pose correctives", true, true, [&](ClipData& c, const ClipMeshes& m, int f0, int f1) {
    Residuals(c, m, f0, f1, &chunk_);
    const Eigen::MatrixXd& R = chunk_;
    const int B = f1 - f0;
    std::vector<VertexErrorStats> err(B);
    ParallelFor(0, B, threads_, [&](int b) {
      if (!ReportFrame(c, f0 + b)) return;
      const Eigen::VectorXd d = -R.col(b);
      AddPosedErrors(d.data(), p_.lbs_weights, TrueTransforms(actor_, c.poses.frames[f0 + b]), p_.face_mask, &err[b]);
    });
    for (const auto& e : err) (c.holdout ? lbs_stage.holdout : lbs_stage.train).Merge(e);
    if (c.holdout) return;
    Eigen::MatrixXd Z(kNumPoseFeatures, B), D(kNumPoseFeatures, B);
    for (int b = 0; b < B; ++b) {
      D.col(b) = TrueFeatureDelta(c.poses.frames[f0 + b]);
      for (int k = 0; k < kNumPoseFeatures; ++k) Z(k, b) = feature_scale_[k] > 0 ? D(k, b) / feature_scale_[k] : 0.0;
    }
    ZtZ.noalias() += Z * Z.transpose();
    AccumulateOuter(&ZtR, Z, R, threads_);
    const Eigen::MatrixXd Gm = c.measured.middleRows(f0, B).transpose();  // S x B
    strain_gram_.noalias() += Gm * Gm.transpose();
    GtD.noalias() += Gm * D.transpose();
    AccumulateOuter(&strain_rhs_, Gm, R, threads_);
  });
  LogStage(lbs_stage);
  StageReport& stage = NewStage("pose_correctives");
  // Influence of each rotating joint with a geodesic falloff band.
  const int block_joint[3] = {int(Joint::kEyeLeft), int(Joint::kEyeRight), int(Joint::kJaw)};
  const int block_offset[3] = {kPoseFeatureEyeLeft, kPoseFeatureEyeRight, kPoseFeatureJaw};
  const int block_size[3] = {9, 9, 12};
  std::vector<std::vector<double>> falloff(3);
  int corrected = 0;
  for (int b = 0; b < 3; ++b) {
    std::vector<char> seed(N_);
    for (int v = 0; v < N_; ++v) seed[v] = p_.lbs_weights(v, block_joint[b]) > 1e-4;
    const std::vector<double> d = GeodesicDistance(actor_.neutral.vertices, actor_.neutral.faces, seed, o_.pose_band_mm);
    falloff[b].resize(N_);
    for (int v = 0; v < N_; ++v) {
      falloff[b][v] = o_.pose_band_mm > 0 ? std::max(0.0, 1.0 - d[v] / o_.pose_band_mm) : (d[v] == 0 ? 1.0 : 0.0);
    }
  }
  const double lambda = o_.pose_ridge * train_frames_;
  std::vector<char> has(N_, 0);
  ParallelFor(0, N_, threads_, [&](int v) {
    std::vector<int> feats;
    std::vector<double> scale;
    for (int b = 0; b < 3; ++b) {
      if (falloff[b][v] <= 0) continue;
      for (int k = block_offset[b]; k < block_offset[b] + block_size[b]; ++k) {
        if (feature_scale_[k] > 0) {
          feats.push_back(k);
          scale.push_back(falloff[b][v]);
        }
      }
    }
    if (feats.empty()) return;
    has[v] = 1;
    const int K = int(feats.size());
    Eigen::MatrixXd G(K, K);
    Eigen::MatrixXd h(K, 3);
    for (int a = 0; a < K; ++a) {
      for (int b = 0; b < K; ++b) G(a, b) = ZtZ(feats[a], feats[b]);
      G(a, a) += lambda;
      h.row(a) = ZtR.block(feats[a], 3 * v, 1, 3);
    }
    const Eigen::MatrixXd X = G.llt().solve(h);
    for (int a = 0; a < K; ++a) {
      for (int r = 0; r < 3; ++r) {
        p_.pose_correctives(3 * v + r, feats[a]) = scale[a] * X(a, r) / feature_scale_[feats[a]];
      }
    }
  });
  for (char h : has) corrected += h;
  // GᵀY = GᵀR − (G ΔRᵀ) Pᵀ, in column blocks.
  ParallelFor(0, kBlocks, threads_, [&](int b) {
    const int c0 = int(int64_t(3 * N_) * b / kBlocks), c1 = int(int64_t(3 * N_) * (b + 1) / kBlocks);
    if (c1 > c0) {
      strain_rhs_.middleCols(c0, c1 - c0).noalias() -= GtD * p_.pose_correctives.middleRows(c0, c1 - c0).transpose();
    }
  });
  report_["pose_correctives"] = {{"vertices", corrected}, {"band_mm", o_.pose_band_mm}, {"ridge", o_.pose_ridge}};
  stage.seconds = SecondsSince(start);
}

// §6 step 3 (errors of step 2 are measured in the first pass).
void Trainer::StageStrainBasis() {
  const auto start = Clock::now();
  StageReport& pose_stage = summary_.stages.back();
  // Distances vertex → curve polyline on the neutral, and per-vertex active muscle lists.
  const Eigen::MatrixX3d normals = VertexNormals(actor_.neutral.vertices, actor_.neutral.faces);
  std::vector<Eigen::MatrixX3d> curve_points(S_);
  for (int i = 0; i < S_; ++i) {
    curve_points[i] = CurvePositions(actor_.muscles.curves[i], actor_.neutral.vertices, actor_.neutral.faces, normals);
  }
  const double cutoff = o_.locality_cutoff * o_.locality_radius_mm;
  std::vector<std::vector<std::pair<int, double>>> active(N_);
  ParallelFor(0, N_, threads_, [&](int v) {
    const Eigen::Vector3d x = actor_.neutral.vertices.row(v).transpose();
    for (int i = 0; i < S_; ++i) {
      double d = std::numeric_limits<double>::infinity();
      const Eigen::MatrixX3d& P = curve_points[i];
      for (int k = 0; k + 1 < P.rows(); ++k) {
        d = std::min(d, PointSegmentDistance(x, P.row(k).transpose(), P.row(k + 1).transpose()));
      }
      if (d <= cutoff) active[v].push_back({i, d / o_.locality_radius_mm});
    }
  });
  auto solve_basis = [&](const Eigen::MatrixXd& GtG, const Eigen::MatrixXd& GtY) {
    const double gbar = std::max(GtG.trace() / S_, 1e-300);
    ParallelFor(0, N_, threads_, [&](int v) {
      const auto& act = active[v];
      for (int r = 0; r < 3; ++r) p_.strain_basis.row(3 * v + r).setZero();
      if (act.empty()) return;
      const int K = int(act.size());
      Eigen::MatrixXd G(K, K), h(K, 3);
      for (int a = 0; a < K; ++a) {
        for (int b = 0; b < K; ++b) G(a, b) = GtG(act[a].first, act[b].first);
        const double q = act[a].second;
        G(a, a) += gbar * (o_.strain_ridge + o_.locality_weight * q * q);
        h.row(a) = GtY.block(act[a].first, 3 * v, 1, 3);
      }
      const Eigen::MatrixXd X = G.llt().solve(h);
      for (int a = 0; a < K; ++a)
        for (int r = 0; r < 3; ++r) p_.strain_basis(3 * v + r, act[a].first) = X(a, r);
    });
  };
  Eigen::MatrixXd GtG = std::move(strain_gram_);
  Eigen::MatrixXd GtY = std::move(strain_rhs_);
  const auto strain_start = Clock::now();
  solve_basis(GtG, GtY);
  Json alternations = Json::array();
  StageReport& stage = NewStage("strain_basis");
  StageReport refined_stage{"strain_basis_refined", {}, {}, 0.0};
  for (int k = 1; k <= o_.strain_alternations; ++k) {
    const bool final_pass = k == o_.strain_alternations;
    const Eigen::MatrixXd EtE = p_.strain_basis.transpose() * p_.strain_basis;
    const double mu = std::max(o_.strain_refine_weight * EtE.trace() / S_, 1e-300);
    const Eigen::LLT<Eigen::MatrixXd> refine((EtE + mu * Eigen::MatrixXd::Identity(S_, S_)).eval());
    GtG.setZero();
    GtY.setZero();
    double change = 0.0, norm = 0.0;
    const std::string label = final_pass ? "strain errors" : "strain basis " + std::to_string(k + 1) + "/" +
                                                                 std::to_string(o_.strain_alternations);
    ForEachChunk(label, true, final_pass, [&](ClipData& c, const ClipMeshes& m, int f0, int f1) {
      const int B = f1 - f0;
      CorrectedResiduals(c, m, f0, f1, &chunk_);
      const Eigen::MatrixXd& Y = chunk_;
      const Eigen::MatrixXd Gm = c.measured.middleRows(f0, B).transpose();
      // (b) per-frame ridge refinement of γ_t towards the measured strains.
      const Eigen::MatrixXd Gr = refine.solve(TransposeTimes(p_.strain_basis, Y, threads_) + mu * Gm);
      change += (Gr - Gm).squaredNorm();
      norm += Gm.squaredNorm();
      if (final_pass) {
        if (f0 == 0) c.refined.resize(m.num_frames, S_);
        c.refined.middleRows(f0, B) = Gr.transpose();
        std::vector<int> cols;
        for (int b = 0; b < B; ++b) if (ReportFrame(c, f0 + b)) cols.push_back(b);
        if (!cols.empty()) {
          const Eigen::MatrixXd Ys = GatherCols(Y, cols);
          const Eigen::MatrixXd Dm = Times(p_.strain_basis, GatherCols(Gm, cols), threads_) - Ys;
          const Eigen::MatrixXd Dr = Times(p_.strain_basis, GatherCols(Gr, cols), threads_) - Ys;
          std::vector<VertexErrorStats> ep(cols.size()), em(cols.size()), er(cols.size());
          ParallelFor(0, int(cols.size()), threads_, [&](int i) {
            const auto t = TrueTransforms(actor_, c.poses.frames[f0 + cols[i]]);
            const Eigen::VectorXd d = -Ys.col(i);  // step 2's error: the residual left for E
            AddPosedErrors(d.data(), p_.lbs_weights, t, p_.face_mask, &ep[i]);
            AddPosedErrors(Dm.col(i).data(), p_.lbs_weights, t, p_.face_mask, &em[i]);
            AddPosedErrors(Dr.col(i).data(), p_.lbs_weights, t, p_.face_mask, &er[i]);
          });
          for (size_t i = 0; i < cols.size(); ++i) {
            (c.holdout ? pose_stage.holdout : pose_stage.train).Merge(ep[i]);
            (c.holdout ? stage.holdout : stage.train).Merge(em[i]);
            (c.holdout ? refined_stage.holdout : refined_stage.train).Merge(er[i]);
          }
        }
      }
      if (final_pass || c.holdout) return;
      GtG.noalias() += Gr * Gr.transpose();
      AccumulateOuter(&GtY, Gr, Y, threads_);
    });
    alternations.push_back({{"solve", k}, {"relative_strain_change", std::sqrt(change / std::max(norm, 1e-300))}});
    if (!final_pass) solve_basis(GtG, GtY);
  }
  LogStage(pose_stage);
  int nnz = 0;
  for (int v = 0; v < N_; ++v) nnz += int(active[v].size());
  // How local each muscle's column of E is: the share of Σ_v ‖E_{v,i}‖² at vertices within
  // kLocalityReportMm of curve i on the neutral (mean and smallest over the muscles that move
  // skin).
  constexpr double kLocalityReportMm = 40.0;
  Eigen::VectorXd near = Eigen::VectorXd::Zero(S_), total = Eigen::VectorXd::Zero(S_);
  for (int v = 0; v < N_; ++v)
    for (const auto& [i, q] : active[v]) {
      const double e = p_.strain_basis.block(3 * v, i, 3, 1).squaredNorm();
      total[i] += e;
      if (q * o_.locality_radius_mm <= kLocalityReportMm) near[i] += e;
    }
  double share_sum = 0.0, share_min = 1.0;
  int moving = 0;
  for (int i = 0; i < S_; ++i) {
    if (!(total[i] > 0)) continue;
    const double share = near[i] / total[i];
    share_sum += share;
    share_min = std::min(share_min, share);
    ++moving;
  }
  report_["strain_basis"] = {
      {"alternations", alternations},
      {"mean_active_muscles_per_vertex", double(nnz) / N_},
      {"locality_radius_mm", o_.locality_radius_mm},
      {"locality_weight", o_.locality_weight},
      {"column_energy_within_40mm",
       {{"mean", moving ? share_sum / moving : 1.0}, {"min", moving ? share_min : 1.0}}},
      {"refined_strain_errors_note",
       "strain_basis_refined: γ fitted per frame to the mesh (an upper bound on what a solve can "
       "reach); strain_basis: measured strains"}};
  stage.seconds = SecondsSince(strain_start);
  refined_stage.seconds = 0.0;
  summary_.stages.push_back(refined_stage);
  (void)start;
}

// §6 step 4, with plausibility checks.
// The training frames' refined strains (rows) as a Gaussian: their mean and sample covariance.
StrainPrior StrainPriorOf(const Eigen::MatrixXd& strains) {
  StrainPrior prior;
  if (strains.rows() < 2) return prior;
  prior.mean = strains.colwise().mean().transpose();
  const Eigen::MatrixXd centred = strains.rowwise() - prior.mean.transpose();
  prior.covariance = centred.transpose() * centred / double(strains.rows() - 1);
  return prior;
}

void Trainer::StageAutoencoder() {
  const auto start = Clock::now();
  StageReport& stage = NewStage("autoencoder");
  Json ae_report;
  auto collect = [&](bool holdout, Eigen::MatrixXd* G, Eigen::MatrixXd* C3, Eigen::MatrixXd* C4) {
    const int n = holdout ? holdout_frames_ : train_frames_;
    G->resize(n, S_);
    C3->resize(n, 3);
    C4->resize(n, 4);
    int row = 0;
    for (const ClipData& c : clips_) {
      if (c.holdout != holdout) continue;
      for (int f = 0; f < c.info.num_frames; ++f, ++row) {
        const FramePose& fp = c.poses.frames[f];
        G->row(row) = c.refined.row(f);
        C3->row(row) = fp.jaw_controls.transpose();
        C4->row(row) << fp.eye_left.x(), fp.eye_left.y(), fp.eye_right.x(), fp.eye_right.y();
      }
    }
  };
  Eigen::MatrixXd G, C3, C4, Gv, C3v, C4v;
  collect(false, &G, &C3, &C4);
  collect(true, &Gv, &C3v, &C4v);
  p_.strain_prior = StrainPriorOf(G);
  if (!o_.autoencoder_puppet_dir.empty()) {
    const Puppet source = ReadPuppet(o_.autoencoder_puppet_dir);
    if (source.num_strains() != S_) {
      SINEW_THROW_INPUT() << JoinPath(o_.autoencoder_puppet_dir, "puppet.json") << ": " << source.num_strains()
                          << " strains, the trained actor has " << S_;
    }
    for (int i = 0; i < S_; ++i) {
      if (source.muscles[i].name != p_.muscles[i].name) {
        SINEW_THROW_INPUT() << JoinPath(o_.autoencoder_puppet_dir, "puppet.json") << ": muscle " << i << " is '"
                            << source.muscles[i].name << "', the trained actor's is '" << p_.muscles[i].name << "'";
      }
    }
    p_.ae_lower = source.ae_lower;
    p_.ae_upper = source.ae_upper;
    report_["autoencoder"] = {{"shared_from", o_.autoencoder_puppet_dir}, {"puppet_hash", source.content_hash}};
    stage.seconds = SecondsSince(start);
    return;
  }
  const bool use_val = Gv.rows() > 0;
  Json plausibility;
  for (int part = 0; part < 2; ++part) {
    const bool lower = part == 0;
    const std::vector<int> ids = p_.PartitionIndices(lower ? MuscleRegion::kLower : MuscleRegion::kUpper);
    StrainAutoencoder& ae = lower ? p_.ae_lower : p_.ae_upper;
    ae = StrainAutoencoder();
    if (ids.empty()) continue;
    // Mirrored pairs inside the partition, as partition-local indices.
    std::vector<std::pair<int, int>> pairs;
    {
      std::vector<int> local(S_, -1);
      for (size_t k = 0; k < ids.size(); ++k) local[ids[k]] = int(k);
      for (int i : ids) {
        const int j = p_.muscles[i].mirror.empty() ? -1 : actor_.muscles.Find(p_.muscles[i].mirror);
        if (j > i && j < S_ && local[j] >= 0) pairs.push_back({local[i], local[j]});
      }
    }
    AutoencoderTrainOptions opt = o_.autoencoder;
    opt.seed = o_.autoencoder.seed + part;
    if (opt.mirror_pairs.empty()) opt.mirror_pairs = pairs;
    if (opt.layout.latent_size == 0) {
      opt.layout.latent_size = std::max(1, int(std::ceil(o_.ae_latent_fraction * double(ids.size()))));
    }
    const Eigen::MatrixXd g = GatherCols(G, ids), gv = GatherCols(Gv, ids);
    const Eigen::MatrixXd& cg = lower ? C3 : C4;
    const Eigen::MatrixXd& cv = lower ? C3v : C4v;
    const AutoencoderTrainSummary s = ae.Train(opt, g, cg, gv, cv);
    ae_report[lower ? "lower" : "upper"] = {{"muscles", int(ids.size())},
                                            {"mirror_pairs", int(pairs.size())},
                                            {"layer_sizes", ae.LayerSizes()},
                                            {"train_rmse", s.final_train_rmse},
                                            {"validation_rmse", s.final_validation_rmse},
                                            {"best_epoch", s.best_epoch},
                                            {"epochs_run", int(s.train_rmse.size())},
                                            {"epochs", opt.epochs},
                                            {"strain_rms_train", std::sqrt(g.squaredNorm() / std::max<double>(1, g.size()))},
                                            {"strain_rms_validation", std::sqrt(gv.squaredNorm() / std::max<double>(1, gv.size()))},
                                            {"seconds", s.seconds}};
    // Plausibility (§5.4) on the held-out strains (training strains without a hold-out); the
    // manifold is represented by all training and held-out samples of the partition.
    Eigen::MatrixXd reference(g.rows() + gv.rows(), g.cols());
    reference << g, gv;
    PlausibilityOptions po;
    po.seed = o_.autoencoder.seed + 17 + part;
    const AutoencoderPlausibility pl =
        EvaluatePlausibility(ae, use_val ? gv : g, use_val ? cv : cg, reference, pairs, po);
    auto stats = [](const PlausibilityStats& st, bool implausible) {
      Json j = {{"samples", st.samples},
                {"mean_relative_change", st.mean_relative_change},
                {"median_relative_change", st.median_relative_change}};
      if (implausible) {
        j["mean_source_distance_ratio"] = st.mean_source_distance_ratio;
        j["mean_manifold_distance_ratio"] = st.mean_manifold_distance_ratio;
        j["fraction_moved_closer"] = st.fraction_moved_closer;
      }
      return j;
    };
    plausibility[lower ? "lower" : "upper"] = {{"plausible", stats(pl.plausible, false)},
                                               {"noise", stats(pl.noise, true)},
                                               {"noise_std_strain", pl.noise_std},
                                               {"one_of_pair", stats(pl.one_of_pair, true)}};
  }
  plausibility["set"] = use_val ? "held-out" : "training";
  plausibility["note"] =
      "per partition; relative change = |AE'(v) - v| / |v|; implausible v~ from plausible g (noise "
      "of std noise_std_strain, or the second muscle of the most active mirror pair set to 0): "
      "source distance ratio = |AE'(v~) - g| / |v~ - g|, manifold distance ratio = d(AE'(v~)) / "
      "d(v~) with d = distance (in units of each muscle's training std) to the nearest training or "
      "held-out sample; fraction_moved_closer: d(AE'(v~)) < d(v~)";
  ae_report["plausibility"] = plausibility;
  report_["autoencoder"] = ae_report;
  stage.seconds = SecondsSince(start);
}

// §6 step 5.
void Trainer::StageJawRbf() {
  const auto start = Clock::now();
  StageReport& stage = NewStage("jaw_rbf");
  const int stride = std::max(1, (train_frames_ + o_.rbf_max_samples - 1) / o_.rbf_max_samples);
  std::vector<Eigen::Vector3d> cs;
  std::vector<Eigen::Matrix<double, 6, 1>> ts;
  for (const ClipData& c : clips_) {
    if (c.holdout) continue;
    for (int f = 0; f < c.info.num_frames; ++f) {
      if ((c.first_train_index + f) % stride) continue;
      cs.push_back(c.poses.frames[f].jaw_controls);
      ts.push_back(c.poses.frames[f].jaw_transform);
    }
  }
  // The neutral (c = 0, identity) is a sample, so χ(c*) ≈ 0 before the exact rest shift.
  cs.push_back(Eigen::Vector3d::Zero());
  ts.push_back(Eigen::Matrix<double, 6, 1>::Zero());
  Eigen::MatrixX3d C(cs.size(), 3);
  Eigen::MatrixXd Tm(ts.size(), 6);
  for (size_t i = 0; i < cs.size(); ++i) {
    C.row(i) = cs[i].transpose();
    Tm.row(i) = ts[i].transpose();
  }
  JawRbfOptions opt = o_.jaw_rbf;
  opt.num_threads = threads_;
  int distinct = 0;
  {
    std::vector<std::array<double, 3>> u;
    for (const auto& c : cs) u.push_back({c.x(), c.y(), c.z()});
    std::sort(u.begin(), u.end());
    distinct = int(std::unique(u.begin(), u.end()) - u.begin());
  }
  opt.num_neurons = std::max(1, std::min(opt.num_neurons, distinct));
  const JawRbfFitSummary s = p_.jaw_rbf.Fit(opt, C, Tm);
  // Incisor error: the front-centre tip of the lower teeth (or the chin landmark).
  const Eigen::Vector3d tip =
      p_.has_incisor(1)
          ? p_.incisor_mm[1]
          : Eigen::Vector3d(
                actor_.neutral.vertices.row(actor_.landmarks.size() > 8 ? actor_.landmarks[8] : 0)
                    .transpose());
  const Eigen::Vector3d pivot = actor_.joint_rest_positions[int(Joint::kJaw)];
  auto apply = [&](const Eigen::Matrix<double, 6, 1>& j6) {
    const Eigen::Matrix3d R = AxisAngleToRotation<double>(Eigen::Vector3d(j6.head<3>()));
    return Eigen::Vector3d(R * (tip - pivot) + pivot + j6.tail<3>());
  };
  for (const ClipData& c : clips_) {
    for (const FramePose& f : c.poses.frames) {
      const double e = (apply(p_.JawTransform6(f.jaw_controls)) - apply(f.jaw_transform)).norm();
      (c.holdout ? stage.holdout : stage.train).Add(e);
    }
  }
  report_["jaw_rbf"] = {{"neurons", p_.jaw_rbf.num_neurons()},
                        {"samples", s.num_samples},
                        {"incisor_train", StatsJson(stage.train)},
                        {"incisor_holdout", StatsJson(stage.holdout)},
                        {"fit_rotation_rms_rad", s.final_rotation_rms_rad},
                        {"fit_translation_rms_mm", s.final_translation_rms_mm},
                        {"refine_iterations", s.refine_iterations},
                        {"incisor_tip_mm", ToJson(tip)},
                        {"note", "stage errors of jaw_rbf are incisor-tip errors (mm), not vertex errors"}};
  stage.seconds = SecondsSince(start);
}

// §6 step 6: PCA prior (§5.5) and FACS-baseline shapes (§5.9) from strided training frames.
void Trainer::StagePriorAndFacs() {
  const auto start = Clock::now();
  const int M = int(prior_frames_.size());
  const int n = 3 * N_;
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(n);
  for (const auto& f : prior_frames_)
    for (int i = 0; i < n; ++i) mean[i] += f[i];
  mean /= std::max(M, 1);
  Eigen::MatrixXf X(n, M);
  for (int k = 0; k < M; ++k)
    for (int i = 0; i < n; ++i) X(i, k) = float(prior_frames_[k][i] - mean[i]);
  // Snapshot PCA: eigen-decomposition of the M x M Gram.
  const Eigen::MatrixXd K = (X.transpose() * X).cast<double>();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(K);
  const int r = std::max(0, std::min(o_.prior_rank, M - 1));
  p_.prior.mean = mean;
  p_.prior.basis.resize(n, r);
  p_.prior.variances.resize(r);
  double total = std::max(K.trace(), 1e-300), kept = 0;
  Eigen::MatrixXd Vr(M, r);
  for (int i = 0; i < r; ++i) {
    const int col = M - 1 - i;  // descending
    const double lam = std::max(eig.eigenvalues()[col], 0.0);
    kept += lam;
    p_.prior.variances[i] = lam / std::max(M, 1);
    Vr.col(i) = eig.eigenvectors().col(col) / std::sqrt(std::max(lam, 1e-300));
  }
  if (r > 0) {
    const Eigen::MatrixXf Vf = Vr.cast<float>();
    ParallelFor(0, kBlocks, threads_, [&](int b) {
      const int r0 = int(int64_t(n) * b / kBlocks), r1 = int(int64_t(n) * (b + 1) / kBlocks);
      p_.prior.basis.middleRows(r0, r1 - r0) = (X.middleRows(r0, r1 - r0) * Vf).cast<double>();
    });
  }
  report_["prior"] = {{"rank", r}, {"frames", M}, {"explained_variance", kept / total}};
  // FACS shapes: farthest-point sampling of unposed deltas W⁻¹(V) − T, on the face mask.
  std::vector<int> rows;
  for (int v : p_.face_mask)
    for (int k = 0; k < 3; ++k) rows.push_back(3 * v + k);
  Eigen::MatrixXf D(n, M);
  ParallelFor(0, M, threads_, [&](int k) {
    Eigen::VectorXd r_k(n);
    UnposedResidual(prior_frames_[k].data(), T_, p_.lbs_weights, TrueTransforms(actor_, prior_poses_[k]), r_k.data());
    D.col(k) = r_k.cast<float>();
  });
  Eigen::MatrixXf Dm(rows.size(), M);
  for (size_t i = 0; i < rows.size(); ++i) Dm.row(i) = D.row(rows[i]);
  const Eigen::VectorXf sq = Dm.colwise().squaredNorm().transpose();
  const int count = std::min(o_.facs_shapes, M);
  std::vector<int> chosen;
  Eigen::VectorXf nearest = Eigen::VectorXf::Constant(M, std::numeric_limits<float>::infinity());
  if (count > 0) {
    int first = 0;
    sq.maxCoeff(&first);  // the strongest expression first
    chosen.push_back(first);
    while (int(chosen.size()) < count) {
      const int s = chosen.back();
      const Eigen::VectorXf dots = Dm.transpose() * Dm.col(s);
      for (int k = 0; k < M; ++k) nearest[k] = std::min(nearest[k], std::max(0.0f, sq[k] + sq[s] - 2 * dots[k]));
      for (int c : chosen) nearest[c] = -1;
      int next = 0;
      nearest.maxCoeff(&next);
      if (nearest[next] <= 0) break;  // fewer distinct shapes than asked
      chosen.push_back(next);
    }
  }
  // Stored as head-space (posed) deltas V − T: the baseline is a plain blendshape rig T + D w
  // with no skinning, so its shapes must carry the jaw and eye motion of the frames they were
  // taken from (unposed deltas would leave it unable to open the jaw). The choice of frames uses
  // the unposed deltas, so it samples expressions rather than jaw positions.
  p_.facs_shapes.resize(n, chosen.size());
  for (size_t i = 0; i < chosen.size(); ++i) {
    const std::vector<float>& x = prior_frames_[chosen[i]];
    for (int j = 0; j < n; ++j) p_.facs_shapes(j, i) = double(x[j]) - T_[j];
  }
  report_["facs_shapes"] = {{"shapes", int(chosen.size())}, {"candidates", M}};
  prior_frames_.clear();
  prior_poses_.clear();
  report_["prior"]["seconds"] = SecondsSince(start);
  StageReport& stage = NewStage("prior_and_facs");
  stage.seconds = SecondsSince(start);
}

// The trained model on held-out (and strided training) frames given true poses (jaw through χ)
// and measured strains: with AE' and with E alone.
void Trainer::StageFullModel() {
  const auto start = Clock::now();
  StageReport& with_ae = NewStage("full_model");
  StageReport linear{"full_model_linear", {}, {}, 0.0};
  StageReport true_jaw{"full_model_linear_true_jaw", {}, {}, 0.0};
  ForEachChunk("full model", true, true, [&](ClipData& c, const ClipMeshes& m, int f0, int f1) {
    std::vector<int> frames;
    for (int f = f0; f < f1; ++f) if (ReportFrame(c, f)) frames.push_back(f);
    if (frames.empty()) return;
    const int B = int(frames.size());
    Eigen::MatrixXd Ga(S_, B), Gl(S_, B), Dm(kNumPoseFeatures, B);
    std::vector<std::vector<Rigid3d>> transforms(B);
    for (int b = 0; b < B; ++b) {
      const FramePose& fp = c.poses.frames[frames[b]];
      const PoseParameters th = PoseParametersFromFrame(fp);
      const PoseEvaluation pe = p_.EvaluatePose(th, false);
      Gl.col(b) = c.measured.row(frames[b]).transpose();
      Ga.col(b) = p_.ProjectStrains(Gl.col(b), th);
      Dm.col(b) = pe.features - IdentityPoseFeatures();
      transforms[b] = pe.joint_from_rest;
    }
    // Unposed predictions T + P ΔR + E g (3N x B) for both mappings.
    const Eigen::MatrixXd PB = Times(p_.pose_correctives, Dm, threads_);
    const Eigen::MatrixXd Ua = Times(p_.strain_basis, Ga, threads_) + PB;
    const Eigen::MatrixXd Ul = Times(p_.strain_basis, Gl, threads_) + PB;
    std::vector<VertexErrorStats> ea(B), el(B), et(B);
    ParallelFor(0, B, threads_, [&](int b) {
      const float* V = m.data.data() + size_t(frames[b]) * 3 * N_;
      const auto truth = TrueTransforms(actor_, c.poses.frames[frames[b]]);
      for (int v : p_.face_mask) {
        Eigen::Matrix3d A;
        Eigen::Vector3d t;
        Blend(p_.lbs_weights, v, transforms[b], &A, &t);
        const Eigen::Vector3d x(V[3 * v], V[3 * v + 1], V[3 * v + 2]);
        const Eigen::Vector3d T = T_.segment<3>(3 * v);
        ea[b].Add((A * (T + Ua.col(b).segment<3>(3 * v)) + t - x).norm());
        el[b].Add((A * (T + Ul.col(b).segment<3>(3 * v)) + t - x).norm());
        Eigen::Matrix3d At;
        Eigen::Vector3d tt;
        Blend(p_.lbs_weights, v, truth, &At, &tt);
        et[b].Add((At * (T + Ul.col(b).segment<3>(3 * v)) + tt - x).norm());
      }
    });
    for (int b = 0; b < B; ++b) {
      (c.holdout ? with_ae.holdout : with_ae.train).Merge(ea[b]);
      (c.holdout ? linear.holdout : linear.train).Merge(el[b]);
      (c.holdout ? true_jaw.holdout : true_jaw.train).Merge(et[b]);
    }
  });
  with_ae.seconds = SecondsSince(start);
  summary_.stages.push_back(linear);
  summary_.stages.push_back(true_jaw);
}

TrainSummary Trainer::Run() {
  const auto start = Clock::now();
  LoadAndValidate();
  SINEW_LOG(Info) << "train: " << N_ << " vertices, " << S_ << " strains, " << train_frames_ << " training and "
                  << holdout_frames_ << " held-out frames in " << clips_.size() << " clips";
  StageLbs();
  StagePoseCorrectives();
  StageStrainBasis();
  LogStage(*summary_.Find("strain_basis"));
  LogStage(*summary_.Find("strain_basis_refined"));
  StageAutoencoder();
  StageJawRbf();
  LogStage(summary_.stages.back());
  StagePriorAndFacs();
  StageFullModel();
  LogStage(*summary_.Find("full_model"));
  LogStage(*summary_.Find("full_model_linear"));
  p_.strain_mapping = o_.strain_mapping;  // after the report's AE' and E-alone comparison
  p_.Validate("trained puppet");
  summary_.train_frames = train_frames_;
  summary_.holdout_frames = holdout_frames_;
  summary_.seconds = SecondsSince(start);

  Json report = MakeJsonDocument("sinew.train_report", 1);
  report["actor"] = o_.actor_dir;
  report["dataset"] = o_.dataset_dir;
  report["vertices"] = N_;
  report["face_mask_vertices"] = int(p_.face_mask.size());
  report["strains"] = S_;
  report["strain_mapping"] = o_.strain_mapping == StrainMapping::kLinear ? "linear" : "autoencoder";
  report["train_clips"] = summary_.train_clips;
  report["holdout_clips"] = summary_.holdout_clips;
  report["train_frames"] = train_frames_;
  report["holdout_frames"] = holdout_frames_;
  report["train_error_frame_stride"] = report_stride_;
  Json stages = Json::array();
  for (const StageReport& s : summary_.stages) {
    Json js = {{"name", s.name}, {"train", StatsJson(s.train)}, {"seconds", s.seconds}};
    js["holdout"] = holdout_frames_ > 0 ? StatsJson(s.holdout) : Json(nullptr);
    stages.push_back(js);
  }
  report["stages"] = stages;
  for (auto it = report_.begin(); it != report_.end(); ++it) report[it.key()] = it.value();
  const StageReport* fa = summary_.Find("full_model");
  const StageReport* fl = summary_.Find("full_model_linear");
  report["full_model_vs_linear"] = {
      {"holdout_with_autoencoder", StatsJson(fa->holdout)},
      {"holdout_strain_basis_alone", StatsJson(fl->holdout)},
      {"note", "M(θ, γ̂) on held-out clips with true jaw controls (jaw through χ), true eye angles and "
               "measured strains γ̂: with AE'(γ̂, θ) vs E γ̂"}};
  report["seconds"] = summary_.seconds;
  report["threads"] = threads_;
  summary_.report = report;
  return summary_;
}

}  // namespace

void TrainOptions::Check() const {
  if (actor_dir.empty()) SINEW_THROW_INPUT() << "train options: actor_dir is empty";
  if (dataset_dir.empty()) SINEW_THROW_INPUT() << "train options: dataset_dir is empty";
  if (holdout_clips < 0) SINEW_THROW_INPUT() << "train options: holdout_clips must be >= 0";
  if (num_threads < 0) SINEW_THROW_INPUT() << "train options: num_threads must be >= 0";
  if (chunk_frames < 1) SINEW_THROW_INPUT() << "train options: chunk_frames must be >= 1";
  if (report_max_frames < 1) SINEW_THROW_INPUT() << "train options: report_max_frames must be >= 1";
  if (lbs_max_frames < 1) SINEW_THROW_INPUT() << "train options: lbs_max_frames must be >= 1";
  if (!(lbs_ridge >= 0)) SINEW_THROW_INPUT() << "train options: lbs_ridge must be >= 0";
  if (!(jaw_candidate_min_weight >= 0)) SINEW_THROW_INPUT() << "train options: jaw_candidate_min_weight must be >= 0";
  if (!(eye_candidate_radius_mm >= 0)) SINEW_THROW_INPUT() << "train options: eye_candidate_radius_mm must be >= 0";
  TrainOptionsCheckPositive(pose_ridge, "pose_ridge");
  if (!(pose_band_mm >= 0)) SINEW_THROW_INPUT() << "train options: pose_band_mm must be >= 0";
  TrainOptionsCheckPositive(strain_ridge, "strain_ridge");
  if (!(locality_weight >= 0)) SINEW_THROW_INPUT() << "train options: locality_weight must be >= 0";
  TrainOptionsCheckPositive(locality_radius_mm, "locality_radius_mm");
  TrainOptionsCheckPositive(locality_cutoff, "locality_cutoff");
  if (strain_alternations < 1) SINEW_THROW_INPUT() << "train options: strain_alternations must be >= 1";
  TrainOptionsCheckPositive(strain_refine_weight, "strain_refine_weight");
  autoencoder.Check();
  if (!(ae_latent_fraction > 0 && ae_latent_fraction <= 1)) {
    SINEW_THROW_INPUT() << "--ae-latent-fraction: expected in (0, 1], got " << ae_latent_fraction;
  }
  jaw_rbf.Check();
  if (rbf_max_samples < 1) SINEW_THROW_INPUT() << "train options: rbf_max_samples must be >= 1";
  if (prior_rank < 0) SINEW_THROW_INPUT() << "train options: prior_rank must be >= 0";
  if (prior_max_frames < 1) SINEW_THROW_INPUT() << "train options: prior_max_frames must be >= 1";
  if (facs_shapes < 0) SINEW_THROW_INPUT() << "train options: facs_shapes must be >= 0";
}

const StageReport* TrainSummary::Find(const std::string& name) const {
  for (const StageReport& s : stages) {
    if (s.name == name) return &s;
  }
  return nullptr;
}

TrainSummary TrainPuppet(const TrainOptions& options, Puppet* puppet) {
  options.Check();
  Trainer trainer(options, puppet);
  return trainer.Run();
}

TrainSummary RunTrain(const TrainOptions& options) {
  options.Check();
  if (options.out_dir.empty()) SINEW_THROW_INPUT() << "train options: out_dir is empty";
  Puppet puppet;
  TrainSummary summary = TrainPuppet(options, &puppet);
  StagedDirectory out(options.out_dir);
  const auto write_start = Clock::now();
  WritePuppet(out.path(), &puppet);
  summary.report["puppet_hash"] = puppet.content_hash;
  summary.report["write_seconds"] = SecondsSince(write_start);
  WriteJson(JoinPath(out.path(), "train_report.json"), summary.report);
  out.Commit();
  return summary;
}

}  // namespace sinew
