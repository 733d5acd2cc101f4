#include "character/evaluate.h"

#include <algorithm>
#include <chrono>
#include <mutex>

#include "character/character_build.h"
#include "character/deformation_transfer.h"
#include "core/error.h"
#include "core/file.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "model/character_package.h"
#include "model/dataset.h"
#include "model/puppet.h"
#include "solver/fit_mesh.h"

namespace sinew {
namespace {

struct Accumulator {
  double sum = 0, max = 0, mouth_sum = 0, mouth_max = 0;
  long count = 0, mouth_count = 0;
  int max_vertex = -1, max_frame = -1;
  void Add(const Eigen::MatrixX3d& a, const Eigen::MatrixX3d& b, const std::vector<int>& face,
           const std::vector<char>& mouth, int frame) {
    for (int v : face) {
      const double e = (a.row(v) - b.row(v)).norm();
      sum += e;
      if (e > max) {
        max = e;
        max_vertex = v;
        max_frame = frame;
      }
      ++count;
      if (mouth[v]) {
        mouth_sum += e;
        mouth_max = std::max(mouth_max, e);
        ++mouth_count;
      }
    }
  }
  void Merge(const Accumulator& o) {
    sum += o.sum;
    mouth_sum += o.mouth_sum;
    if (o.max > max) {
      max = o.max;
      max_vertex = o.max_vertex;
      max_frame = o.max_frame;
    }
    mouth_max = std::max(mouth_max, o.mouth_max);
    count += o.count;
    mouth_count += o.mouth_count;
  }
  TransferErrors Errors() const {
    TransferErrors e;
    e.mean_mm = count ? sum / count : 0;
    e.max_mm = max;
    e.mouth_mean_mm = mouth_count ? mouth_sum / mouth_count : 0;
    e.mouth_max_mm = mouth_max;
    e.max_vertex = max_vertex;
    e.max_frame = max_frame;
    return e;
  }
};

}  // namespace

void CharacterEvalOptions::Check() const {
  if (actor_puppet_dir.empty()) SINEW_THROW_INPUT() << "--actor-puppet: the actor's puppet is required";
  if (character_dir.empty()) SINEW_THROW_INPUT() << "--character: a character build directory is required";
  if (character_package.empty()) SINEW_THROW_INPUT() << "--character-package: the character package is required";
  if (holdout_dir.empty()) SINEW_THROW_INPUT() << "--holdout: the held-out truth directory is required";
  if (max_frames < 0) SINEW_THROW_INPUT() << "--max-frames: expected >= 0, got " << max_frames;
  if (threads < 0) SINEW_THROW_INPUT() << "--threads: expected >= 0, got " << threads;
}

Json TransferErrors::ToJson() const {
  return {{"mean_mm", mean_mm}, {"max_mm", max_mm}, {"mouth_mean_mm", mouth_mean_mm},
          {"mouth_max_mm", mouth_max_mm}, {"max_vertex", max_vertex}, {"max_frame", max_frame}};
}

Json CharacterEvalSummary::ToJson() const {
  return {{"frames", frames},
          {"face_vertices", face_vertices},
          {"mouth_vertices", mouth_vertices},
          {"sinew", sinew.ToJson()},
          {"deformation_transfer", deformation_transfer.ToJson()},
          {"shape_transfer", has_shape_transfer ? shape_transfer.ToJson() : Json(nullptr)},
          {"ratio_mean", deformation_transfer.mean_mm > 0 ? sinew.mean_mm / deformation_transfer.mean_mm : 0.0},
          {"actor_fit_mean_mm", fit_mean_mm},
          {"seconds", seconds}};
}

CharacterEvalSummary EvaluateCharacterTransfer(const CharacterEvalOptions& options) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  const Puppet actor = ReadPuppet(options.actor_puppet_dir);
  const Puppet character = ReadPuppet(JoinPath(options.character_dir, "puppet"));
  const CharacterPackage package = ReadCharacter(options.character_package);
  const int n = actor.num_vertices();
  if (character.num_vertices() != n || package.num_vertices() != n) {
    SINEW_THROW_INPUT() << options.character_dir << ": the character has " << character.num_vertices()
                        << " vertices, the actor " << n;
  }
  const std::string actor_path = JoinPath(options.holdout_dir, "actor_meshes.npy");
  const std::string truth_path = JoinPath(options.holdout_dir, "character_meshes.npy");
  const ClipMeshes actor_meshes = ReadClipMeshes(actor_path, n);
  const ClipMeshes truth = ReadClipMeshes(truth_path, n, actor_meshes.num_frames);
  std::vector<int> face = actor.face_mask;
  if (face.empty()) {
    face.resize(n);
    for (int v = 0; v < n; ++v) face[v] = v;
  }
  std::vector<char> mouth(n, 0);
  const int im = package.MapIndex("mouth");
  Eigen::VectorXd mouth_map, eyes_map;
  if (im >= 0) {
    mouth_map = package.maps.col(im);
  } else {
    LandmarkWeightMaps(package.neutral.vertices, package.landmarks, &eyes_map, &mouth_map);
  }
  CharacterEvalSummary summary;
  summary.face_vertices = int(face.size());
  for (int v : face) {
    mouth[v] = mouth_map[v] >= 0.5;
    summary.mouth_vertices += mouth[v];
  }
  std::vector<int> frames;
  const int F = actor_meshes.num_frames;
  const int stride = options.max_frames > 0 ? std::max(1, (F + options.max_frames - 1) / options.max_frames) : 1;
  for (int f = 0; f < F; f += stride) frames.push_back(f);
  summary.frames = int(frames.size());

  FitMeshOptions fit = options.fit;
  fit.threads = 1;
  const FitMeshModel model = MakeFitMeshModel(actor, fit);
  std::unique_ptr<DeformationTransfer> dt;
  if (options.deformation_transfer) dt = std::make_unique<DeformationTransfer>(actor.neutral, package.neutral.vertices, actor.faces);
  std::unique_ptr<ShapeTransfer> st;
  PoseTrack poses;
  if (!options.actor_dir.empty()) {
    const Actor actor_package = ReadActor(options.actor_dir);
    std::vector<GuidePair> guides;
    if (!options.guides_dir.empty()) guides = ReadGuides(options.guides_dir, n);
    st = std::make_unique<ShapeTransfer>(options.transfer, actor_package, actor, package, guides,
                                         options.character_package);
    poses = ReadPoses(JoinPath(options.holdout_dir, "poses.json"));
    if (int(poses.frames.size()) != F) {
      SINEW_THROW_INPUT() << JoinPath(options.holdout_dir, "poses.json") << ": " << poses.frames.size()
                          << " frames, the meshes have " << F;
    }
  }
  std::mutex mu;
  Accumulator sinew_acc, dt_acc, st_acc;
  Progress progress("character eval", long(frames.size()), "frames");
  double fit_sum = 0;
  ParallelFor(0, int(frames.size()), options.threads, [&](int i) {
    const int f = frames[i];
    const Eigen::MatrixX3d a = actor_meshes.Frame(f), c = truth.Frame(f);
    const FitMeshResult r = FitMesh(model, a, fit);
    const Eigen::MatrixX3d s = character.EvaluateMesh(r.theta, r.gamma, nullptr, character.strain_mapping);
    Accumulator sa, da;
    sa.Add(s, c, face, mouth, f);
    if (dt) da.Add(dt->Transfer(a), c, face, mouth, f);
    Accumulator ta;
    if (st) ta.Add(st->Transfer(a, poses.frames[f]), c, face, mouth, f);
    std::lock_guard<std::mutex> lock(mu);
    st_acc.Merge(ta);
    progress.Advance();
    sinew_acc.Merge(sa);
    dt_acc.Merge(da);
    fit_sum += r.fit_error_mean_mm;
  });
  progress.Finish();
  summary.sinew = sinew_acc.Errors();
  summary.deformation_transfer = dt_acc.Errors();
  summary.shape_transfer = st_acc.Errors();
  summary.has_shape_transfer = st != nullptr;
  summary.fit_mean_mm = frames.empty() ? 0 : fit_sum / frames.size();
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace sinew
