#include "character/character_build.h"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <memory>
#include <mutex>

#include "core/error.h"
#include "core/file.h"
#include "core/logging.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "model/muscles.h"
#include "solver/fit_mesh.h"

namespace sinew {
namespace {

using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

}  // namespace

void LandmarkWeightMaps(const Eigen::MatrixX3d& V, const std::vector<int>& lm, Eigen::VectorXd* eyes,
                        Eigen::VectorXd* mouth) {
  SINEW_CHECK_EQ(lm.size(), 68u);
  auto centre = [&](int a, int b) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int i = a; i <= b; ++i) c += V.row(lm[i]).transpose();
    return Eigen::Vector3d(c / double(b - a + 1));
  };
  const Eigen::Vector3d eye[2] = {centre(36, 41), centre(42, 47)};
  const double eye_width = 0.5 * ((V.row(lm[36]) - V.row(lm[39])).norm() + (V.row(lm[42]) - V.row(lm[45])).norm());
  const Eigen::Vector3d m = centre(48, 67);
  const double half_width = 0.5 * (V.row(lm[48]) - V.row(lm[54])).norm();
  eyes->resize(V.rows());
  mouth->resize(V.rows());
  for (int v = 0; v < V.rows(); ++v) {
    const Eigen::Vector3d p = V.row(v).transpose();
    double e = 0;
    for (int s = 0; s < 2; ++s) {
      e = std::max(e, std::exp(-0.5 * (p - eye[s]).squaredNorm() / std::pow(0.7 * eye_width, 2)));
    }
    const double dx = (p.x() - m.x()) / (1.3 * half_width), dy = (p.y() - m.y()) / (1.1 * half_width);
    (*eyes)[v] = e;
    (*mouth)[v] = std::exp(-(dx * dx + dy * dy));
  }
}

void ShapeTransferOptions::Check() const {
  if (cage_points < 4) SINEW_THROW_INPUT() << "--cage-points: expected >= 4, got " << cage_points;
  if (region_cage_points < 4) SINEW_THROW_INPUT() << "--region-cage-points: expected >= 4, got " << region_cage_points;
  if (!(guide_ridge >= 0)) SINEW_THROW_INPUT() << "--guide-ridge: expected >= 0, got " << guide_ridge;
  if (!(regularisation_mm >= 0)) SINEW_THROW_INPUT() << "shape transfer: regularisation_mm must be >= 0";
  if (!(distortion_warn >= 1)) SINEW_THROW_INPUT() << "--distortion-warn: expected >= 1, got " << distortion_warn;
  if (!(distortion_limit >= distortion_warn)) {
    SINEW_THROW_INPUT() << "--distortion-limit: expected >= --distortion-warn (" << distortion_warn << "), got "
                        << distortion_limit;
  }
  if (threads < 0) SINEW_THROW_INPUT() << "--threads: expected >= 0, got " << threads;
}

ShapeTransfer::ShapeTransfer(const ShapeTransferOptions& options,
                             const Actor& actor,
                             const Puppet& actor_puppet,
                             const CharacterPackage& character,
                             const std::vector<GuidePair>& guides,
                             const std::string& character_name)
    : options_(options) {
  options.Check();
  actor_neutral_ = actor.neutral.vertices;
  character_neutral_ = character.neutral.vertices;
  const int n = int(actor_neutral_.rows());
  if (character.num_vertices() != n) {
    SINEW_THROW_INPUT() << character_name << ": the character's neutral has " << character.num_vertices()
                        << " vertices; topology \"actor\" needs the actor's " << n;
  }
  if (character.neutral.faces != actor.neutral.faces) {
    SINEW_THROW_INPUT() << character_name << ": the character's triangles differ from the actor's (topology \"actor\" "
                        << "needs the actor's faces in the same order)";
  }
  if (actor_puppet.num_vertices() != n) {
    SINEW_THROW_INPUT() << "actor puppet: " << actor_puppet.num_vertices() << " vertices, the actor has " << n;
  }
  lbs_weights_ = actor_puppet.lbs_weights;
  actor_joints_ = actor.joint_rest_positions;

  // Weight maps.
  const int ie = character.MapIndex("eyes"), im = character.MapIndex("mouth");
  if (ie >= 0 && im >= 0) {
    eyes_map_ = character.maps.col(ie);
    mouth_map_ = character.maps.col(im);
  } else {
    LandmarkWeightMaps(character_neutral_, character.landmarks, &eyes_map_, &mouth_map_);
  }
  blend_.resize(n, 3);
  for (int v = 0; v < n; ++v) {
    const double e = options.use_regions ? eyes_map_[v] : 0.0;
    const double m = options.use_regions ? mouth_map_[v] * (1.0 - e) : 0.0;
    blend_.row(v) << 1.0 - e - m, e, m;
  }

  // Cage correspondences: landmarks, a farthest-point sample, and parts both faces have.
  std::vector<Eigen::Vector3d> src, dst;
  const std::vector<int> global_ids = FarthestPointSample(actor_neutral_, {}, options.cage_points, character.landmarks);
  for (int v : global_ids) {
    src.push_back(actor_neutral_.row(v).transpose());
    dst.push_back(character_neutral_.row(v).transpose());
  }
  for (const RigidPart& part : actor.parts) {
    const RigidPart* other = character.FindPart(part.name);
    if (!other || other->mesh.vertices.rows() != part.mesh.vertices.rows()) continue;
    for (int v : FarthestPointSample(part.mesh.vertices, {}, 12)) {
      src.push_back(part.mesh.vertices.row(v).transpose());
      dst.push_back(other->mesh.vertices.row(v).transpose());
    }
  }
  auto to_matrix = [](const std::vector<Eigen::Vector3d>& p) {
    Eigen::MatrixX3d m(p.size(), 3);
    for (size_t i = 0; i < p.size(); ++i) m.row(i) = p[i].transpose();
    return m;
  };
  try {
    global_ = RbfWarp(to_matrix(src), to_matrix(dst), options.regularisation_mm);
    cage_size_[0] = int(src.size());
    if (options.use_regions) {
      for (int r = 1; r <= 2; ++r) {
        const Eigen::VectorXd& map = r == 1 ? eyes_map_ : mouth_map_;
        std::vector<int> pool, seeds;
        for (int v = 0; v < n; ++v) {
          if (map[v] > 0.05) pool.push_back(v);
        }
        for (int v : character.landmarks) {
          if (map[v] > 0.05) seeds.push_back(v);
        }
        const std::vector<int> ids = FarthestPointSample(actor_neutral_, pool, options.region_cage_points, seeds);
        Eigen::MatrixX3d s(ids.size(), 3), d(ids.size(), 3);
        for (size_t i = 0; i < ids.size(); ++i) {
          s.row(i) = actor_neutral_.row(ids[i]);
          d.row(i) = character_neutral_.row(ids[i]);
        }
        (r == 1 ? eyes_ : mouth_) = RbfWarp(s, d, options.regularisation_mm);
        cage_size_[r] = int(ids.size());
      }
      has_regions_ = true;
    }
  } catch (const InputError& e) {
    SINEW_THROW_INPUT() << character_name << ": the actor-to-character correspondence: " << e.what();
  }
  const RbfWarp* warps[3] = {&global_, &eyes_, &mouth_};
  for (int r = 0; r < 3; ++r) {
    warped_neutral_[r] = Eigen::MatrixX3d::Zero(n, 3);
    if (r > 0 && !has_regions_) continue;
    ParallelFor(0, n, options.threads, [&](int v) {
      if (blend_(v, r) != 0.0) warped_neutral_[r].row(v) = warps[r]->Apply(actor_neutral_.row(v).transpose()).transpose();
    });
  }

  if (options.linear_warp) {
    jacobian_.resize(n);
    ParallelFor(0, n, options.threads, [&](int v) {
      const Eigen::Vector3d x = actor_neutral_.row(v).transpose();
      Eigen::Matrix3d J = blend_(v, 0) * global_.Jacobian(x);
      if (has_regions_) {
        if (blend_(v, 1) != 0.0) J += blend_(v, 1) * eyes_.Jacobian(x);
        if (blend_(v, 2) != 0.0) J += blend_(v, 2) * mouth_.Jacobian(x);
      }
      jacobian_[v] = J;
    });
  }

  // The jaw rig and eyes on the character.
  character_joints_ = actor_joints_;
  character_joints_[int(Joint::kJaw)] = global_.Apply(actor_joints_[int(Joint::kJaw)]);
  for (int j : {int(Joint::kEyeLeft), int(Joint::kEyeRight)}) {
    const RigidPart* eye = nullptr;
    for (const RigidPart& p : character.parts) {
      if (p.is_eye && int(p.joint) == j) eye = &p;
    }
    character_joints_[j] = eye ? Eigen::Vector3d(eye->mesh.vertices.colwise().mean().transpose())
                               : global_.Apply(actor_joints_[j]);
  }

  warp_pivot_ = character_joints_[int(Joint::kJaw)];
  if (options.pivot_from_guides && !guides.empty()) {
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    long rows = 0;
    for (const GuidePair& g : guides) {
      const Eigen::Vector3d aa = g.jaw_transform.head<3>(), t = g.jaw_transform.tail<3>();
      if (aa.norm() < 0.05 || g.character.rows() != n) continue;
      const Eigen::Matrix3d R = AxisAngleToRotation<double>(aa), M = Eigen::Matrix3d::Identity() - R;
      for (int v = 0; v < n; ++v) {
        if (lbs_weights_(v, int(Joint::kJaw)) < 0.95) continue;
        const Eigen::Vector3d r = g.character.row(v).transpose() - R * character_neutral_.row(v).transpose() - t;
        A += M.transpose() * M;
        b += M.transpose() * r;
        ++rows;
      }
    }
    if (rows >= 10) {
      const double lambda = 1e-3 * A.trace() / 3.0;
      character_joints_[int(Joint::kJaw)] =
          (A + lambda * Eigen::Matrix3d::Identity()).ldlt().solve(b + lambda * warp_pivot_);
      pivot_source_ = "guides";
    }
  }

  // Proportions: the blended warp's local stretch on the face.
  {
    std::vector<int> face = actor.face_mask;
    if (face.empty()) {
      face.resize(n);
      for (int v = 0; v < n; ++v) face[v] = v;
    }
    const int stride = std::max<int>(1, int(face.size()) / 3000);
    std::vector<int> ids;
    for (size_t i = 0; i < face.size(); i += stride) ids.push_back(face[i]);
    std::vector<double> scale(ids.size()), smax(ids.size()), smin(ids.size()), det(ids.size());
    ParallelFor(0, int(ids.size()), options.threads, [&](int i) {
      const int v = ids[i];
      const Eigen::Vector3d x = actor_neutral_.row(v).transpose();
      Eigen::Matrix3d J = blend_(v, 0) * global_.Jacobian(x);
      if (has_regions_) J += blend_(v, 1) * eyes_.Jacobian(x) + blend_(v, 2) * mouth_.Jacobian(x);
      const Eigen::JacobiSVD<Eigen::Matrix3d> svd(J);
      det[i] = J.determinant();
      scale[i] = std::cbrt(std::max(det[i], 1e-12));
      smax[i] = svd.singularValues()[0];
      smin[i] = svd.singularValues()[2];
    });
    std::vector<double> sorted = scale;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    WarpDistortion& d = distortion_;
    d.median_scale = sorted[sorted.size() / 2];
    d.min_det = *std::min_element(det.begin(), det.end());
    double worst = 0;
    for (size_t i = 0; i < ids.size(); ++i) {
      const double st = smax[i] / d.median_scale, sq = d.median_scale / std::max(smin[i], 1e-12);
      d.max_stretch = std::max(d.max_stretch, st);
      d.max_squash = std::max(d.max_squash, sq);
      if (std::max(st, sq) > worst) {
        worst = std::max(st, sq);
        d.worst_vertex = ids[i];
      }
    }
    if (d.min_det <= 0) {
      SINEW_THROW_INPUT() << character_name << ": the actor-to-character correspondence folds over (det "
                          << d.min_det << " near vertex " << d.worst_vertex
                          << "): the character is too far outside the actor's proportions";
    }
    if (d.worst() > options.distortion_limit) {
      SINEW_THROW_INPUT() << character_name << ": the character is far outside the actor's proportions: the "
                          << "correspondence stretches the face locally by " << d.worst() << "x against its median "
                          << "size change " << d.median_scale << " (at vertex " << d.worst_vertex
                          << "; --distortion-limit " << options.distortion_limit << ")";
    }
    if (d.worst() > options.distortion_warn) {
      SINEW_LOG(Warning) << character_name << ": the character's proportions are far from the actor's: local stretch "
                         << d.worst() << "x (median size change " << d.median_scale << ", vertex " << d.worst_vertex
                         << "; warning above " << options.distortion_warn << ")";
    }
  }

  // Guide shapes.
  if (options.use_guides && !guides.empty()) {
    for (int v = 0; v < n; ++v) {
      if (mouth_map_[v] > 0.01) guide_rows_.push_back(v);
    }
    for (const GuidePair& g : guides) {
      if (g.actor.rows() != n || g.character.rows() != n) {
        SINEW_THROW_INPUT() << "guide '" << g.name << "': " << g.actor.rows() << " / " << g.character.rows()
                            << " vertices, expected " << n;
      }
      FramePose pose;
      pose.jaw_transform = g.jaw_transform;
      const Eigen::MatrixX3d ua = Unpose(g.actor, FramePoseTransforms(actor_joints_, pose));
      const Eigen::MatrixX3d uc = Unpose(g.character, CharacterTransforms(pose));
      guide_deltas_.push_back(ua - actor_neutral_);
      guide_residuals_.push_back(uc - TransferUnposed(ua));
    }
    const int k = int(guides.size());
    Eigen::MatrixXd H = Eigen::MatrixXd::Zero(k, k);
    for (int a = 0; a < k; ++a) {
      for (int b = a; b < k; ++b) {
        double s = 0;
        for (int v : guide_rows_) s += mouth_map_[v] * guide_deltas_[a].row(v).dot(guide_deltas_[b].row(v));
        H(a, b) = H(b, a) = s;
      }
    }
    const double ridge = options.guide_ridge * std::max(H.trace() / k, 1e-12);
    guide_solve_ = (H + ridge * Eigen::MatrixXd::Identity(k, k)).inverse();
  }
}

std::vector<Rigid3d> ShapeTransfer::CharacterTransforms(const FramePose& pose) const {
  return FramePoseTransforms(character_joints_, pose);
}

Eigen::MatrixX3d ShapeTransfer::Unpose(const Eigen::MatrixX3d& V, const std::vector<Rigid3d>& t) const {
  Eigen::MatrixX3d U(V.rows(), 3);
  for (int v = 0; v < V.rows(); ++v) {
    if (lbs_weights_(v, 0) == 1.0) {
      U.row(v) = V.row(v);
      continue;
    }
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    for (int j = 0; j < kNumJoints; ++j) {
      const double w = lbs_weights_(v, j);
      if (w == 0.0) continue;
      A += w * t[j].rotation;
      b += w * t[j].translation;
    }
    U.row(v) = (A.inverse() * (V.row(v).transpose() - b)).transpose();
  }
  return U;
}

Eigen::MatrixX3d ShapeTransfer::Repose(const Eigen::MatrixX3d& U, const std::vector<Rigid3d>& t) const {
  Eigen::MatrixX3d V(U.rows(), 3);
  for (int v = 0; v < U.rows(); ++v) {
    if (lbs_weights_(v, 0) == 1.0) {
      V.row(v) = U.row(v);
      continue;
    }
    Eigen::Vector3d x = Eigen::Vector3d::Zero();
    const Eigen::Vector3d u = U.row(v).transpose();
    for (int j = 0; j < kNumJoints; ++j) {
      const double w = lbs_weights_(v, j);
      if (w != 0.0) x += w * (t[j] * u);
    }
    V.row(v) = x.transpose();
  }
  return V;
}

Eigen::MatrixX3d ShapeTransfer::TransferUnposed(const Eigen::MatrixX3d& U) const {
  const RbfWarp* warps[3] = {&global_, &eyes_, &mouth_};
  Eigen::MatrixX3d C = character_neutral_;
  for (int v = 0; v < U.rows(); ++v) {
    const Eigen::Vector3d u = U.row(v).transpose();
    const Eigen::Vector3d d = u - actor_neutral_.row(v).transpose();
    if (d.squaredNorm() < 1e-18) continue;
    if (!jacobian_.empty()) {
      C.row(v) += (jacobian_[v] * d).transpose();
      continue;
    }
    for (int r = 0; r < (has_regions_ ? 3 : 1); ++r) {
      const double b = blend_(v, r);
      if (b == 0.0) continue;
      C.row(v) += b * (warps[r]->Apply(u) - warped_neutral_[r].row(v).transpose()).transpose();
    }
  }
  return C;
}

Eigen::MatrixX3d ShapeTransfer::Transfer(const Eigen::MatrixX3d& actor_mesh, const FramePose& pose, bool guides) const {
  if (actor_mesh.rows() != actor_neutral_.rows()) {
    SINEW_THROW_INPUT() << "shape transfer: the actor mesh has " << actor_mesh.rows() << " vertices, expected "
                        << actor_neutral_.rows();
  }
  const Eigen::MatrixX3d U = Unpose(actor_mesh, FramePoseTransforms(actor_joints_, pose));
  Eigen::MatrixX3d C = TransferUnposed(U);
  if (guides && !guide_residuals_.empty()) {
    const int k = int(guide_residuals_.size());
    Eigen::VectorXd rhs = Eigen::VectorXd::Zero(k);
    for (int v : guide_rows_) {
      const Eigen::RowVector3d d = U.row(v) - actor_neutral_.row(v);
      for (int a = 0; a < k; ++a) rhs[a] += mouth_map_[v] * guide_deltas_[a].row(v).dot(d);
    }
    const Eigen::VectorXd w = guide_solve_ * rhs;
    for (int v : guide_rows_) {
      Eigen::RowVector3d c = Eigen::RowVector3d::Zero();
      for (int a = 0; a < k; ++a) c += w[a] * guide_residuals_[a].row(v);
      C.row(v) += mouth_map_[v] * c;
    }
  }
  return Repose(C, CharacterTransforms(pose));
}

TriMesh ShapeTransfer::WarpMesh(const TriMesh& actor_mesh) const {
  TriMesh m = actor_mesh;
  for (int v = 0; v < m.vertices.rows(); ++v) m.vertices.row(v) = global_.Apply(m.vertices.row(v).transpose()).transpose();
  return m;
}

Json ShapeTransfer::Report() const {
  const WarpDistortion& d = distortion_;
  return {{"cage_points", {{"head", cage_size_[0]}, {"eyes", cage_size_[1]}, {"mouth", cage_size_[2]}}},
          {"regions", has_regions_},
          {"guides", num_guides()},
          {"jaw_pivot_mm", ToJson(character_joints_[int(Joint::kJaw)])},
          {"jaw_pivot_source", pivot_source_},
          {"warp_jaw_pivot_mm", ToJson(warp_pivot_)},
          {"eye_left_mm", ToJson(character_joints_[int(Joint::kEyeLeft)])},
          {"eye_right_mm", ToJson(character_joints_[int(Joint::kEyeRight)])},
          {"distortion",
           {{"median_scale", d.median_scale},
            {"max_stretch", d.max_stretch},
            {"max_squash", d.max_squash},
            {"min_det", d.min_det},
            {"worst_vertex", d.worst_vertex},
            {"warn_above", options_.distortion_warn},
            {"limit", options_.distortion_limit}}}};
}

void CharacterBuildOptions::Check() const {
  if (actor_dir.empty()) SINEW_THROW_INPUT() << "--actor: an actor package is required";
  if (dataset_dir.empty()) SINEW_THROW_INPUT() << "--dataset: the actor's dataset is required";
  if (puppet_dir.empty()) SINEW_THROW_INPUT() << "--puppet: the actor's puppet is required";
  if (character_dir.empty()) SINEW_THROW_INPUT() << "--character: a character package is required";
  if (out_dir.empty()) SINEW_THROW_INPUT() << "--out: an output directory is required";
  if (strains != "fitted" && strains != "measured") {
    SINEW_THROW_INPUT() << "--strains: expected fitted or measured, got '" << strains << "'";
  }
  if (strain_alternations < 1) SINEW_THROW_INPUT() << "--strain-alternations: expected >= 1, got " << strain_alternations;
  transfer.Check();
}

CharacterBuildSummary RunCharacterBuild(const CharacterBuildOptions& options) {
  options.Check();
  const auto start = Clock::now();
  CharacterBuildSummary summary;
  // Everything is read and checked before anything is written.
  const Actor actor = ReadActor(options.actor_dir);
  const Puppet actor_puppet = ReadPuppet(options.puppet_dir);
  const DatasetIndex index = ReadDatasetIndex(options.dataset_dir);
  const CharacterPackage character = ReadCharacter(options.character_dir);
  const std::string character_json = JoinPath(options.character_dir, "character.json");
  const int n = actor.num_vertices();
  if (index.num_vertices != n) {
    SINEW_THROW_INPUT() << JoinPath(options.dataset_dir, "dataset.json") << ": vertex_count " << index.num_vertices
                        << ", the actor has " << n;
  }
  if (actor_puppet.num_vertices() != n || actor_puppet.faces != actor.neutral.faces) {
    SINEW_THROW_INPUT() << JoinPath(options.puppet_dir, "puppet.json") << ": not a puppet of " << options.actor_dir
                        << " (" << actor_puppet.num_vertices() << " vertices, the actor has " << n << ")";
  }
  std::vector<GuidePair> guides;
  if (!options.guides_dir.empty()) guides = ReadGuides(options.guides_dir, n);
  ShapeTransferOptions transfer_options = options.transfer;
  transfer_options.threads = 1;  // frames run in parallel below
  const ShapeTransfer transfer(transfer_options, actor, actor_puppet, character, guides, character_json);
  summary.distortion = transfer.distortion();
  summary.warned = transfer.distortion().worst() > options.transfer.distortion_warn;
  summary.guides = transfer.num_guides();
  summary.vertices = n;

  StagedDirectory out(options.out_dir);
  const std::string actor_out = JoinPath(out.path(), "actor"), dataset_out = JoinPath(out.path(), "dataset");
  // The character as an actor package: its neutral, joints, landmarks and parts with the actor's
  // muscle and marker embeddings (same topology), mask and ranges.
  Actor ca = actor;
  ca.name = character.name;
  ca.neutral = character.neutral;
  ca.joint_rest_positions = transfer.character_joints();
  ca.landmarks = character.landmarks;
  for (RigidPart& part : ca.parts) {
    const RigidPart* own = character.FindPart(part.name);
    part.mesh = own ? own->mesh : transfer.WarpMesh(part.mesh);
    if (own && own->is_eye) part.eye = own->eye;
  }
  WriteActor(actor_out, ca);

  // The transferred dataset.
  const auto transfer_start = Clock::now();
  DatasetIndex out_index = index;
  Progress progress("character transfer", index.TotalFrames(), "frames");
  ClipMeshes m;
  const bool fitted = options.strains == "fitted";
  FitMeshOptions fit;
  fit.threads = 1;
  std::unique_ptr<FitMeshModel> fit_model;
  if (fitted) fit_model = std::make_unique<FitMeshModel>(MakeFitMeshModel(actor_puppet, fit));
  const CurveLengthEvaluator lengths(actor.muscles, actor.neutral.faces);
  const Eigen::VectorXd rest_lengths = CurveLengths(actor.muscles, actor.neutral.vertices, actor.neutral.faces);
  const int S = actor_puppet.num_strains();
  if (actor.muscles.size() != S) {
    SINEW_THROW_INPUT() << JoinPath(options.puppet_dir, "puppet.json") << ": " << S << " strains, "
                        << JoinPath(options.actor_dir, "muscles.json") << " has " << actor.muscles.size() << " curves";
  }
  double fit_sum = 0;
  std::mutex fit_mutex;
  for (const ClipInfo& clip : index.clips) {
    const std::string dir = ClipDir(options.dataset_dir, clip.name);
    ReadClipMeshes(JoinPath(dir, "meshes.npy"), n, clip.num_frames, &m);
    const PoseTrack poses = ReadPoses(JoinPath(dir, "poses.json"));
    if (int(poses.frames.size()) != clip.num_frames) {
      SINEW_THROW_INPUT() << JoinPath(dir, "poses.json") << ": " << poses.frames.size() << " frames, the clip has "
                          << clip.num_frames;
    }
    ClipMeshes c = m;
    Eigen::MatrixXd strains(clip.num_frames, S);
    ParallelFor(0, clip.num_frames, options.transfer.threads, [&](int f) {
      const Eigen::MatrixX3d scan = m.Frame(f);
      c.SetFrame(f, transfer.Transfer(scan, poses.frames[f]));
      if (fitted) {
        const FitMeshResult r = FitMesh(*fit_model, scan, fit);
        strains.row(f) = r.gamma.transpose();
        std::lock_guard<std::mutex> lock(fit_mutex);
        fit_sum += r.fit_error_mean_mm;
      } else {
        const Eigen::VectorXd s = lengths.Lengths(m.data.data() + size_t(f) * 3 * n);
        strains.row(f) = ((s - rest_lengths).array() / rest_lengths.array()).matrix().transpose();
      }
      progress.Advance();
    });
    const std::string cdir = ClipDir(dataset_out, clip.name);
    MakeDirectories(cdir);
    WriteClipMeshes(JoinPath(cdir, "meshes.npy"), c);
    WriteNpy(JoinPath(cdir, "strains.npy"), MatrixToNpy(strains));
    WritePoses(JoinPath(cdir, "poses.json"), poses);
    summary.frames += clip.num_frames;
    ++summary.clips;
  }
  progress.Finish();
  WriteDatasetIndex(dataset_out, out_index);
  summary.transfer_seconds = SecondsSince(transfer_start);

  // The character's puppet on the actor's strains, with the actor's autoencoders.
  const auto train_start = Clock::now();
  TrainOptions train = options.train;
  train.actor_dir = actor_out;
  train.dataset_dir = dataset_out;
  train.given_strains = true;
  train.strain_alternations = options.strain_alternations;
  train.autoencoder_puppet_dir = options.puppet_dir;
  train.strain_mapping = actor_puppet.strain_mapping;
  train.num_threads = options.transfer.threads;
  Puppet puppet;
  TrainSummary ts = TrainPuppet(train, &puppet);
  puppet.name = character.name;
  const std::string puppet_out = JoinPath(out.path(), "puppet");
  WritePuppet(puppet_out, &puppet);
  ts.report["puppet_hash"] = puppet.content_hash;
  WriteJson(JoinPath(puppet_out, "train_report.json"), ts.report);
  summary.train_seconds = SecondsSince(train_start);
  summary.puppet_hash = puppet.content_hash;

  Json report = MakeJsonDocument("sinew.character_build", 1);
  report["actor"] = options.actor_dir;
  report["puppet"] = options.puppet_dir;
  report["character"] = options.character_dir;
  report["guides"] = options.guides_dir;
  report["transfer"] = transfer.Report();
  report["frames"] = summary.frames;
  report["strains"] = options.strains;
  if (fitted) report["actor_fit_mean_mm"] = summary.frames > 0 ? fit_sum / summary.frames : 0.0;
  report["transfer_seconds"] = summary.transfer_seconds;
  report["train_seconds"] = summary.train_seconds;
  report["actor_puppet_hash"] = actor_puppet.content_hash;
  report["puppet_hash"] = puppet.content_hash;
  if (!options.keep_dataset) std::filesystem::remove_all(dataset_out);
  summary.seconds = SecondsSince(start);
  report["seconds"] = summary.seconds;
  WriteJson(JoinPath(out.path(), "build_report.json"), report);
  out.Commit();
  return summary;
}

}  // namespace sinew
