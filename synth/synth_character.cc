#include "synth/synth_character.h"

#include <chrono>
#include <cmath>

#include "core/error.h"
#include "core/file.h"
#include "core/logging.h"
#include "core/npy.h"
#include "core/parallel.h"
#include "model/character_package.h"
#include "model/actor_import.h"
#include "model/dataset.h"
#include "model/dataset_import.h"
#include "synth/ict_world.h"
#include "synth/performance.h"
#include "synth/synth_actor.h"

namespace sinew::synth {
namespace {

// Mouth-region guide states: (actuator name prefix, activation) pairs and jaw controls.
struct GuideDef {
  const char* name;
  std::vector<std::pair<const char*, double>> actuators;
  Eigen::Vector3d jaw;
};

std::vector<GuideDef> GuideDefs() {
  return {
      {"smile", {{"zygomaticus_major", 0.8}}, {0, 0, 0}},
      {"pucker", {{"orbicularis_oris", 0.9}}, {0, 0, 0}},
      {"open", {}, {0.7, 0, 0}},
      {"open_smile", {{"zygomaticus_major", 0.6}, {"risorius", 0.4}}, {0.5, 0, 0}},
      {"frown", {{"depressor_anguli_oris", 0.8}, {"mentalis", 0.5}}, {0, 0, 0}},
      {"sneer", {{"levator_labii_superioris", 0.8}, {"levator_labii_alaeque_nasi", 0.6}}, {0, 0, 0}},
      {"wide", {{"risorius", 0.9}, {"platysma", 0.6}}, {0.3, 0, 0}},
      {"lip_down", {{"depressor_labii_inferioris", 0.9}}, {0.2, 0, 0}},
      {"funnel", {{"orbicularis_oris", 0.6}}, {0.35, 0, 0.5}},
      {"lateral", {{"buccinator", 0.5}}, {0.3, 0.8, 0}},
  };
}

FaceState GuideState(const SynthFace& face, const GuideDef& d) {
  FaceState s = face.NeutralState();
  s.jaw = d.jaw;
  for (const auto& [prefix, a] : d.actuators) {
    for (int k = 0; k < face.num_actuators(); ++k) {
      if (face.actuators()[k].name.rfind(prefix, 0) == 0) s.activation[k] = a;
    }
  }
  return s;
}

Eigen::Matrix<double, 6, 1> JawTransform6(const FramePose& p) { return p.jaw_transform; }

// ICT mouth-region guide states: (expression, activation) pairs and the jaw (rad, rad, mm).
std::vector<std::pair<const char*, std::pair<std::vector<std::pair<const char*, double>>, Eigen::Vector3d>>>
IctGuideDefs() {
  return {
      {"smile", {{{"mouthSmile_L", 0.8}, {"mouthSmile_R", 0.8}}, {0, 0, 0}}},
      {"pucker", {{{"mouthPucker", 0.9}}, {0, 0, 0}}},
      {"open", {{}, {0.3, 0, 0}}},
      {"open_smile", {{{"mouthSmile_L", 0.6}, {"mouthSmile_R", 0.6}}, {0.2, 0, 0}}},
      {"frown", {{{"mouthFrown_L", 0.8}, {"mouthFrown_R", 0.8}}, {0, 0, 0}}},
      {"sneer", {{{"mouthUpperUp_L", 0.7}, {"mouthUpperUp_R", 0.7}, {"noseSneer_L", 0.5}, {"noseSneer_R", 0.5}}, {0, 0, 0}}},
      {"wide", {{{"mouthStretch_L", 0.8}, {"mouthStretch_R", 0.8}}, {0.1, 0, 0}}},
      {"lip_down", {{{"mouthLowerDown_L", 0.8}, {"mouthLowerDown_R", 0.8}}, {0.1, 0, 0}}},
      {"funnel", {{{"mouthFunnel", 0.8}}, {0.15, 0, 0}}},
      {"lateral", {{{"mouthLeft", 0.7}}, {0.15, 0.05, 0}}},
  };
}

// A frame's pose in the imported actor's convention: jaw about its pivot, eyes as yaw/pitch.
FramePose IctPose(const IctWorld& world, const IctState& s, const Eigen::Vector3d& pivot) {
  FramePose p;
  const Rigid3d J = world.JawTransform(s.jaw);
  p.jaw_controls = s.jaw;
  p.jaw_transform << RotationToAxisAngle(J.rotation), J.translation + J.rotation * pivot - pivot;
  p.eye_left = s.eye_left;
  p.eye_right = s.eye_right;
  return p;
}

SynthCharacterSummary RunIctCharacter(const SynthCharacterOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  IctActorOptions ao;
  ao.world.ict_dir = o.ict_dir;
  ao.world.person_seed = o.person;
  ao.out_dir = JoinPath(o.out_dir, "world");
  ao.frames = o.frames;
  ao.seed = o.dataset_seed;
  ao.threads = o.threads;
  MakeDirectories(o.out_dir);
  RunIctActor(ao);
  const std::string delivery = JoinPath(ao.out_dir, "delivery");
  ActorImportOptions ia;
  ia.mesh_path = JoinPath(delivery, "head.obj");
  ia.head_parts_path = JoinPath(delivery, "head_parts.json");
  ia.landmarks_path = JoinPath(delivery, "landmarks.json");
  ia.jaw_open_path = JoinPath(delivery, "jaw_open.obj");
  ia.units = "cm";
  ia.out_dir = JoinPath(o.out_dir, "actor");
  RunActorImport(ia);
  DatasetImportOptions id;
  id.actor_dir = ia.out_dir;
  id.meshes_pattern = JoinPath(delivery, "clips/*/meshes.npy");
  id.poses_path = JoinPath(delivery, "poses.json");
  id.out_dir = JoinPath(o.out_dir, "dataset");
  id.threads = o.threads;
  const DatasetImportSummary ds = RunDatasetImport(id);
  const Actor actor = ReadActor(ia.out_dir);
  const int n = actor.num_vertices();
  SINEW_CHECK_EQ(n, IctWorld::kSkinVertices);

  const IctWorld world(ao.world);
  IctWorldOptions co = ao.world;
  co.person_seed = o.character_person;
  co.morph = o.morph;
  SINEW_LOG(Info) << "synth character: building the ICT character (person " << o.character_person << ", morphed)";
  const IctWorld character(co);
  const Eigen::MatrixX3d& head_a = world.neutral_mesh().vertices;
  const Eigen::MatrixX3d& head_c = character.neutral_mesh().vertices;
  SINEW_CHECK_LT((head_a.topRows(n) - actor.neutral.vertices).cwiseAbs().maxCoeff(), 1e-3);

  CharacterPackage pkg;
  pkg.name = "character";
  pkg.neutral.vertices = head_c.topRows(n);
  pkg.neutral.faces = actor.neutral.faces;
  pkg.landmarks = actor.landmarks;
  // The character's parts: the imported actor's parts, vertex by vertex from the same head ids.
  for (const RigidPart& part : actor.parts) {
    RigidPart cp = part;
    for (int v = 0; v < part.mesh.vertices.rows(); ++v) {
      int best = -1;
      double best_d = 1e-2;
      for (int u = n; u < head_a.rows(); ++u) {
        const double d = (head_a.row(u) - part.mesh.vertices.row(v)).squaredNorm();
        if (d < best_d) {
          best_d = d;
          best = u;
        }
      }
      SINEW_CHECK(best >= 0) << "part " << part.name << " vertex " << v << " is not a head vertex";
      cp.mesh.vertices.row(v) = head_c.row(best);
    }
    pkg.parts.push_back(cp);
  }
  {
    StagedDirectory out(JoinPath(o.out_dir, "character"));
    WriteCharacter(out.path(), pkg);
    out.Commit();
  }
  const Eigen::Vector3d pivot = actor.joint_rest_positions[int(Joint::kJaw)];
  std::vector<GuidePair> guides;
  const auto defs = IctGuideDefs();
  for (int k = 0; k < o.guides && k < int(defs.size()); ++k) {
    IctState s = world.Neutral();
    for (const auto& [name, a] : defs[k].second.first) {
      const int e = world.Expression(name);
      if (e >= 0) s.activation[e] = a;
    }
    s.jaw = defs[k].second.second;
    GuidePair g;
    g.name = defs[k].first;
    g.actor = world.Evaluate(s).topRows(n);
    g.character = character.Evaluate(s).topRows(n);
    g.jaw_transform = IctPose(world, s, pivot).jaw_transform;
    guides.push_back(std::move(g));
  }
  if (!guides.empty()) {
    StagedDirectory out(JoinPath(o.out_dir, "guides"));
    WriteGuides(out.path(), guides, pkg.neutral.faces);
    out.Commit();
  }
  const std::vector<IctState> states = GenerateIctPerformance(world, o.holdout_frames, o.holdout_seed);
  ClipMeshes am, cm;
  for (ClipMeshes* m : {&am, &cm}) {
    m->num_frames = int(states.size());
    m->num_vertices = n;
    m->data.resize(size_t(m->num_frames) * n * 3);
  }
  PoseTrack ap;
  ap.frames.resize(states.size());
  ParallelFor(0, int(states.size()), o.threads, [&](int f) {
    am.SetFrame(f, world.Evaluate(states[f]).topRows(n));
    cm.SetFrame(f, character.Evaluate(states[f]).topRows(n));
    ap.frames[f] = IctPose(world, states[f], pivot);
  });
  {
    StagedDirectory out(JoinPath(o.out_dir, "holdout"));
    WriteClipMeshes(JoinPath(out.path(), "actor_meshes.npy"), am);
    WriteClipMeshes(JoinPath(out.path(), "character_meshes.npy"), cm);
    WritePoses(JoinPath(out.path(), "poses.json"), ap);
    out.Commit();
  }
  SynthCharacterSummary summary;
  summary.vertices = n;
  summary.dataset_frames = ds.frames;
  summary.holdout_frames = int(states.size());
  summary.guides = int(guides.size());
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace

void SynthCharacterOptions::Check() const {
  if (out_dir.empty()) SINEW_THROW_INPUT() << "--out: an output directory is required";
  if (source != "synthetic" && source != "ict") {
    SINEW_THROW_INPUT() << "--face: expected synthetic or ict, got '" << source << "'";
  }
  face.Check();
  if (source == "ict" && person == character_person && morph.IsIdentity()) {
    SINEW_THROW_INPUT() << "--character-person: the character must differ from the actor (another person or a morph)";
  }
  morph.Check();
  if (frames < 48 || frames > 100000) SINEW_THROW_INPUT() << "--frames: expected 48..100000, got " << frames;
  if (holdout_frames < 1 || holdout_frames > 100000) {
    SINEW_THROW_INPUT() << "--holdout-frames: expected 1..100000, got " << holdout_frames;
  }
  if (guides < 0 || guides > 10) SINEW_THROW_INPUT() << "--guides: expected 0..10, got " << guides;
  if (threads < 0) SINEW_THROW_INPUT() << "--threads: expected >= 0, got " << threads;
}

SynthCharacterSummary RunSynthCharacter(const SynthCharacterOptions& options) {
  options.Check();
  if (options.source == "ict") return RunIctCharacter(options);
  const auto start = std::chrono::steady_clock::now();
  SynthActorOptions actor_options;
  actor_options.out_dir = options.out_dir;
  actor_options.face = options.face;
  actor_options.frames = options.frames;
  actor_options.threads = options.threads;
  const SynthActorSummary actor_summary = RunSynthActor(actor_options);

  const SynthFace actor(options.face);
  SynthFaceOptions character_options = options.face;
  character_options.morph = options.morph;
  SINEW_LOG(Info) << "synth character: building the character's face";
  const SynthFace character(character_options);
  const int n = actor.actor().num_vertices();
  SINEW_CHECK_EQ(character.actor().num_vertices(), n);

  // The character package, with weight maps from its own anatomy.
  CharacterPackage pkg;
  pkg.name = "character";
  pkg.neutral = character.actor().neutral;
  pkg.landmarks = character.actor().landmarks;
  pkg.parts = character.actor().parts;
  pkg.map_names = {"eyes", "mouth"};
  pkg.maps.resize(n, 2);
  {
    const CharacterMorph& m = character.morph();
    const Eigen::Vector3d eye[2] = {m.Apply(m.eye_centre[0]), m.Apply(m.eye_centre[1])};
    const Eigen::Vector3d mouth = m.Apply(m.mouth_centre);
    const double eye_sigma = 16.0 * options.morph.eye_scale;
    const double mouth_half_width = 24.0 * options.morph.mouth_width_scale;
    for (int v = 0; v < n; ++v) {
      const Eigen::Vector3d p = pkg.neutral.vertices.row(v).transpose();
      double e = 0;
      for (int s = 0; s < 2; ++s) e = std::max(e, std::exp(-0.5 * (p - eye[s]).squaredNorm() / (eye_sigma * eye_sigma)));
      const double dx = (p.x() - mouth.x()) / (1.3 * mouth_half_width), dy = (p.y() - mouth.y()) / 26.0;
      pkg.maps(v, 0) = e;
      pkg.maps(v, 1) = std::exp(-0.5 * (dx * dx + dy * dy) * 2.0);
    }
  }
  MakeDirectories(options.out_dir);
  {
    StagedDirectory out(JoinPath(options.out_dir, "character"));
    WriteCharacter(out.path(), pkg);
    out.Commit();
  }

  // Guide pairs.
  const std::vector<GuideDef> defs = GuideDefs();
  std::vector<GuidePair> guides;
  for (int k = 0; k < options.guides; ++k) {
    const FaceState s = GuideState(actor, defs[k]);
    GuidePair g;
    g.name = defs[k].name;
    g.actor = actor.Evaluate(s);
    g.character = character.Evaluate(s);
    g.jaw_transform = JawTransform6(actor.Pose(s));
    guides.push_back(std::move(g));
  }
  if (!guides.empty()) {
    StagedDirectory out(JoinPath(options.out_dir, "guides"));
    WriteGuides(out.path(), guides, pkg.neutral.faces);
    out.Commit();
  }

  // The held-out performance on both faces.
  const std::vector<FaceState> states = GeneratePerformance(actor, options.holdout_frames, options.holdout_seed);
  ClipMeshes am, cm;
  for (ClipMeshes* m : {&am, &cm}) {
    m->num_frames = int(states.size());
    m->num_vertices = n;
    m->data.resize(size_t(m->num_frames) * n * 3);
  }
  PoseTrack ap, cp;
  ap.frames.resize(states.size());
  cp.frames.resize(states.size());
  ParallelFor(0, int(states.size()), options.threads, [&](int f) {
    am.SetFrame(f, actor.Evaluate(states[f]));
    cm.SetFrame(f, character.Evaluate(states[f]));
    ap.frames[f] = actor.Pose(states[f]);
    cp.frames[f] = character.Pose(states[f]);
  });
  {
    StagedDirectory out(JoinPath(options.out_dir, "holdout"));
    WriteClipMeshes(JoinPath(out.path(), "actor_meshes.npy"), am);
    WriteClipMeshes(JoinPath(out.path(), "character_meshes.npy"), cm);
    WritePoses(JoinPath(out.path(), "poses.json"), ap);
    WritePoses(JoinPath(out.path(), "character_poses.json"), cp);
    out.Commit();
  }
  SynthCharacterSummary summary;
  summary.vertices = n;
  summary.dataset_frames = actor_summary.frames;
  summary.holdout_frames = int(states.size());
  summary.guides = int(guides.size());
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace sinew::synth
