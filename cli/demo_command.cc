// `sinew demo`: the main job end to end on the built-in synthetic actor, running every stage
// that exists so far: synthesise actor and shot (with plates), train the puppet, triangulate and
// stabilise the shot's markers.
#include <chrono>
#include <cstdio>
#include <memory>

#include "capture/shot_triangulation.h"
#include "cli/commands.h"
#include "core/file.h"
#include "model/actor.h"
#include "model/training.h"
#include "synth/synth_actor.h"
#include "synth/synth_shot.h"

namespace sinew::cli {
namespace {

struct DemoOptions {
  std::string out_dir = "demo_out";
  std::string scale = "demo";  // demo | small
  int threads = 0;
};

double Since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

void RunDemo(const DemoOptions& o) {
  const bool small = o.scale == "small";
  const auto start = std::chrono::steady_clock::now();
  synth::SynthActorOptions a;
  a.out_dir = o.out_dir;
  a.face.vertices = small ? 3000 : 12000;
  a.frames = small ? 600 : 2400;
  a.threads = o.threads;
  std::fprintf(stderr, "demo [1/4] synthesise the actor and its dynamic scans\n");
  const synth::SynthActorSummary as = synth::RunSynthActor(a);

  synth::SynthShotOptions s;
  s.actor_dir = o.out_dir;
  s.out_dir = JoinPath(o.out_dir, "shot");
  s.frames = small ? 120 : 300;
  s.plates = true;
  s.threads = o.threads;
  std::fprintf(stderr, "demo [2/4] synthesise a held-out HMC shot with plates\n");
  const synth::SynthShotSummary ss = synth::RunSynthShot(s);

  std::fprintf(stderr, "demo [3/4] train the puppet\n");
  const auto t_train = std::chrono::steady_clock::now();
  TrainOptions t;
  t.actor_dir = JoinPath(o.out_dir, "actor");
  t.dataset_dir = JoinPath(o.out_dir, "dataset");
  t.out_dir = JoinPath(o.out_dir, "puppet");
  t.num_threads = o.threads;
  const TrainSummary ts = RunTrain(t);
  const double train_s = Since(t_train);

  std::fprintf(stderr, "demo [4/4] triangulate and stabilise the shot's markers\n");
  const auto t_tri = std::chrono::steady_clock::now();
  const Actor actor = ReadActor(t.actor_dir);
  ShotTriangulationOptions tri;
  tri.triangulation.threads = o.threads;
  tri.stabilization.threads = o.threads;
  const ShotTriangulationSummary tr = TriangulateShot(
      tri, s.out_dir, actor.markers, actor.markers.Evaluate(actor.neutral.vertices, actor.neutral.faces));
  const double tri_s = Since(t_tri);

  std::printf("sinew demo (%s scale) in %.0f s\n", o.scale.c_str(), Since(start));
  std::printf("  actor    %s/actor    %d vertices, %d muscle curves, %d markers\n", o.out_dir.c_str(),
              as.vertices, as.muscles, as.markers);
  std::printf("  dataset  %s/dataset  %d clips, %d frames (%.1f s)\n", o.out_dir.c_str(), as.clips, as.frames,
              as.seconds);
  std::printf("  shot     %s/shot     %d frames x %d cameras, %d plates in plates/ (%.1f s)\n", o.out_dir.c_str(),
              ss.frames, ss.cameras, ss.plates, ss.seconds);
  std::printf("  puppet   %s/puppet   trained in %.1f s; train_report.json:\n", o.out_dir.c_str(), train_s);
  for (const StageReport& r : ts.stages) {
    if (r.holdout.count > 0) {
      std::printf("             %-28s held-out mean %.3f mm, max %.2f mm\n", r.name.c_str(), r.holdout.mean_mm(),
                  r.holdout.max_mm);
    }
  }
  std::printf("  markers  %s          %d points, median reprojection %.3f px; stabilised %d frames "
              "(median rms %.3f mm) (%.1f s)\n",
              tr.markers3d_path.c_str(), tr.triangulation.points_triangulated,
              tr.triangulation.median_reprojection_px, tr.frames - tr.frames_failed,
              tr.median_stabilization_rms_mm, tri_s);
  std::printf("Next, solve the shot into curves and measure it against the ground truth:\n"
              "  sinew solve --puppet %s --shot %s --out %s/solve --write-meshes\n"
              "  sinew eval --solve %s/solve --shot %s --puppet %s\n"
              "The dot tracker runs on the plates with: sinew track --shot %s --actor %s/actor\n"
              "Not built yet: review overlays and glTF export.\n",
              t.out_dir.c_str(), s.out_dir.c_str(), o.out_dir.c_str(), o.out_dir.c_str(), s.out_dir.c_str(),
              t.out_dir.c_str(), s.out_dir.c_str(), o.out_dir.c_str());
}

}  // namespace

void AddDemoCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("demo", "Run the main job on the built-in synthetic actor");
  auto o = std::make_shared<DemoOptions>();
  cmd->add_option("--out", o->out_dir, "output directory")->capture_default_str();
  cmd->add_option("--scale", o->scale, "demo or small")->capture_default_str()->check(CLI::IsMember({"demo", "small"}));
  cmd->add_option("--threads", o->threads, "worker threads (0: all cores)")->capture_default_str();
  cmd->callback([o] { RunDemo(*o); });
}

}  // namespace sinew::cli
