#include "synth/synth_actor.h"

#include <chrono>

#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "core/logging.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "synth/performance.h"

namespace sinew::synth {

void SynthActorOptions::Check() const {
  if (out_dir.empty()) SINEW_THROW_INPUT() << "--out: an output directory is required";
  face.Check();
  if (frames < 48 || frames > 100000) SINEW_THROW_INPUT() << "--frames: expected 48..100000, got " << frames;
  if (threads < 0) SINEW_THROW_INPUT() << "--threads: expected >= 0, got " << threads;
}

void WriteSynthFaceOptions(const std::string& path, const SynthFaceOptions& o) {
  Json j = MakeJsonDocument("sinew.synth_actor", 1);
  j["seed"] = o.seed;
  j["vertices"] = o.vertices;
  j["muscles"] = o.muscles;
  j["markers"] = o.markers;
  j["triangulation"] = o.triangulation;
  const FaceShape& s = o.shape;
  j["shape"] = {{"half_width_mm", s.half_width_mm}, {"half_height_mm", s.half_height_mm},
                {"depth_mm", s.depth_mm}, {"max_azimuth", s.max_azimuth},
                {"min_elevation", s.min_elevation}, {"max_elevation", s.max_elevation},
                {"nose_scale", s.nose_scale}, {"eye_spacing_mm", s.eye_spacing_mm},
                {"eye_height_mm", s.eye_height_mm}, {"mouth_height_mm", s.mouth_height_mm},
                {"mouth_half_width_mm", s.mouth_half_width_mm}, {"chin_scale", s.chin_scale}};
  WriteJson(path, j);
}

SynthFaceOptions ReadSynthFaceOptions(const std::string& path) {
  const Json j = ReadJsonFormat(path, "sinew.synth_actor", 1);
  const JsonReader r(j, path);
  SynthFaceOptions o;
  if (!r.json()["seed"].is_number_unsigned() && !r.json()["seed"].is_number_integer()) {
    r.Fail(path + ".seed", "an integer");
  }
  o.seed = r.json()["seed"].get<uint64_t>();
  o.vertices = r.Int("vertices");
  o.muscles = r.Int("muscles");
  o.markers = r.Int("markers");
  o.triangulation = r.Int("triangulation", 0);
  const JsonReader s = r.At("shape");
  FaceShape& f = o.shape;
  f.half_width_mm = s.Double("half_width_mm");
  f.half_height_mm = s.Double("half_height_mm");
  f.depth_mm = s.Double("depth_mm");
  f.max_azimuth = s.Double("max_azimuth");
  f.min_elevation = s.Double("min_elevation");
  f.max_elevation = s.Double("max_elevation");
  f.nose_scale = s.Double("nose_scale");
  f.eye_spacing_mm = s.Double("eye_spacing_mm");
  f.eye_height_mm = s.Double("eye_height_mm");
  f.mouth_height_mm = s.Double("mouth_height_mm");
  f.mouth_half_width_mm = s.Double("mouth_half_width_mm");
  f.chin_scale = s.Double("chin_scale");
  o.Check();
  return o;
}

std::string ResolveActorDir(const std::string& dir) {
  if (FileExists(JoinPath(dir, "actor.json"))) return dir;
  if (FileExists(JoinPath(dir, "actor/actor.json"))) return JoinPath(dir, "actor");
  SINEW_THROW_INPUT() << dir << ": no actor.json here or in " << JoinPath(dir, "actor");
}

SynthActorSummary RunSynthActor(const SynthActorOptions& options) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  SINEW_LOG(Info) << "synth actor: building the face (" << options.face.vertices << " vertices requested)";
  const SynthFace face(options.face);
  const Actor& actor = face.actor();
  SynthActorSummary summary;
  summary.vertices = actor.num_vertices();
  summary.faces = int(actor.neutral.faces.rows());
  summary.muscles = actor.muscles.size();
  summary.markers = actor.markers.size();
  summary.stable_markers = int(actor.markers.StableIndices().size());
  summary.actuators = face.num_actuators();

  MakeDirectories(options.out_dir);
  StagedDirectory actor_out(JoinPath(options.out_dir, "actor"));
  StagedDirectory dataset_out(JoinPath(options.out_dir, "dataset"));
  WriteActor(actor_out.path(), actor);
  WriteSynthFaceOptions(JoinPath(actor_out.path(), "synth.json"), options.face);

  const std::vector<ClipSpec> clips = PlanClips(options.frames);
  DatasetIndex index;
  index.num_vertices = actor.num_vertices();
  Progress progress("synth actor", options.frames, "frames");
  for (const ClipSpec& spec : clips) {
    const std::vector<FaceState> states = GenerateClip(face, spec, options.face.seed);
    ClipMeshes meshes;
    meshes.num_frames = int(states.size());
    meshes.num_vertices = actor.num_vertices();
    meshes.data.resize(size_t(meshes.num_frames) * meshes.num_vertices * 3);
    PoseTrack poses;
    poses.fps = 60.0;
    poses.frames.resize(states.size());
    ParallelFor(0, int(states.size()), options.threads, [&](int f) {
      meshes.SetFrame(f, face.Evaluate(states[f]));
      poses.frames[f] = face.Pose(states[f]);
      progress.Advance();
    });
    const std::string dir = ClipDir(dataset_out.path(), spec.name);
    MakeDirectories(dir);
    WriteClipMeshes(JoinPath(dir, "meshes.npy"), meshes);
    WritePoses(JoinPath(dir, "poses.json"), poses);
    index.clips.push_back({spec.name, 60.0, meshes.num_frames, spec.kind});
  }
  progress.Finish();
  WriteDatasetIndex(dataset_out.path(), index);
  actor_out.Commit();
  dataset_out.Commit();
  summary.clips = int(clips.size());
  summary.frames = index.TotalFrames();
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace sinew::synth
