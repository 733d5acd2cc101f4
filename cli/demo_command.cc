// `sinew demo`: the main job end to end on the built-in synthetic actor: synthesise actor and
// shot (with plates), train the puppet, track the dots on the plates, triangulate and stabilise,
// solve, evaluate against the ground truth, export glTF, review. The stages after training run
// the same subcommands a user would type (printed as they run).
#include <chrono>
#include <cstdio>
#include <memory>

#include <functional>
#include <string>
#include <vector>

#include "cli/commands.h"
#include "core/file.h"
#include "model/dataset.h"
#include "model/puppet.h"
#include "model/training.h"
#include "solver/evaluation.h"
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

// Runs one sinew subcommand in-process, exactly as the command line would (and prints it).
void RunStage(const std::vector<std::string>& args) {
  std::string line = "sinew";
  for (const std::string& a : args) line += " " + a;
  std::fprintf(stderr, "  $ %s\n", line.c_str());
  CLI::App app{"sinew"};
  app.require_subcommand(1);
  AddAllCommands(app);
  std::vector<std::string> reversed(args.rbegin(), args.rend());
  app.parse(reversed);
}

struct StageTime {
  std::string name;
  double seconds = 0;
};

void RunDemo(const DemoOptions& o) {
  const bool small = o.scale == "small";
  const auto start = std::chrono::steady_clock::now();
  const std::string threads = std::to_string(o.threads);
  const std::string actor_dir = JoinPath(o.out_dir, "actor"), dataset_dir = JoinPath(o.out_dir, "dataset");
  const std::string shot_dir = JoinPath(o.out_dir, "shot"), puppet_dir = JoinPath(o.out_dir, "puppet");
  const std::string solve_dir = JoinPath(o.out_dir, "solve"), review_dir = JoinPath(o.out_dir, "review");
  const std::string glb = JoinPath(solve_dir, "animation.glb");
  std::vector<StageTime> times;
  auto stage = [&](const char* name, const std::function<void()>& run) {
    std::fprintf(stderr, "demo [%zu/9] %s\n", times.size() + 1, name);
    const auto t = std::chrono::steady_clock::now();
    run();
    times.push_back({name, Since(t)});
  };

  synth::SynthActorSummary as;
  stage("synthesise the actor and its dynamic scans", [&] {
    synth::SynthActorOptions a;
    a.out_dir = o.out_dir;
    a.face.vertices = small ? 3000 : 12000;
    a.frames = small ? 600 : 2400;
    a.threads = o.threads;
    as = synth::RunSynthActor(a);
  });
  synth::SynthShotSummary ss;
  stage("synthesise a held-out HMC shot with plates", [&] {
    synth::SynthShotOptions s;
    s.actor_dir = o.out_dir;
    s.out_dir = shot_dir;
    s.frames = small ? 120 : 300;
    s.plates = true;
    s.threads = o.threads;
    ss = synth::RunSynthShot(s);
  });
  TrainSummary ts;
  stage("train the puppet", [&] {
    TrainOptions t;
    t.actor_dir = actor_dir;
    t.dataset_dir = dataset_dir;
    t.out_dir = puppet_dir;
    t.num_threads = o.threads;
    ts = RunTrain(t);
  });
  // From here on the shot is treated as footage: the dots are tracked on the plates (replacing
  // the generator's own 2D tracks), then triangulated, stabilised and solved.
  stage("track the dots on the plates", [&] { RunStage({"track", "--shot", shot_dir, "--actor", actor_dir, "--threads", threads}); });
  stage("triangulate and stabilise", [&] { RunStage({"triangulate", "--shot", shot_dir, "--actor", actor_dir}); });
  stage("solve the shot", [&] {
    RunStage({"solve", "--puppet", puppet_dir, "--shot", shot_dir, "--out", solve_dir, "--write-meshes", "--threads", threads});
  });
  stage("evaluate against the ground truth", [&] {
    RunStage({"eval", "--solve", solve_dir, "--shot", shot_dir, "--puppet", puppet_dir});
  });
  stage("export glTF", [&] {
    RunStage({"export", "--puppet", puppet_dir, "--solve", solve_dir, "--actor", actor_dir, "--format", "gltf", "--out", glb});
  });
  stage("review: overlays, contact sheet, videos, report", [&] {
    RunStage({"review", "--actor", actor_dir, "--puppet", puppet_dir, "--shot", shot_dir, "--solve", solve_dir, "--out",
              review_dir, "--every", small ? "4" : "10", "--video", "--contact-sheet", "--threads", threads});
  });

  // Accuracy of the solve (the synthetic shot has ground truth).
  const Puppet puppet = ReadPuppet(puppet_dir);
  const ClipMeshes solved = ReadClipMeshes(JoinPath(solve_dir, "meshes.npy"), puppet.num_vertices());
  const ClipMeshes truth = ReadClipMeshes(JoinPath(shot_dir, "truth/meshes.npy"), puppet.num_vertices());
  std::vector<Eigen::MatrixX3d> sv, tv;
  for (int f = 0; f < solved.num_frames && f < truth.num_frames; ++f) {
    sv.push_back(solved.Frame(f));
    tv.push_back(truth.Frame(f));
  }
  const SolveEvaluation ev = EvaluateSolve(sv, tv, puppet.face_mask);

  std::printf("\nsinew demo (%s scale) finished in %.0f s\n\n", o.scale.c_str(), Since(start));
  std::printf("  %-48s %8s\n", "stage", "time (s)");
  for (const StageTime& t : times) std::printf("  %-48s %8.1f\n", t.name.c_str(), t.seconds);
  std::printf("\n  actor     %s: %d vertices, %d muscle curves, %d markers\n", actor_dir.c_str(), as.vertices, as.muscles,
              as.markers);
  std::printf("  dataset   %s: %d clips, %d frames\n", dataset_dir.c_str(), as.clips, as.frames);
  std::printf("  shot      %s: %d frames x %d cameras, %d plates\n", shot_dir.c_str(), ss.frames, ss.cameras, ss.plates);
  std::printf("  puppet    %s (train_report.json)\n", puppet_dir.c_str());
  for (const StageReport& r : ts.stages)
    if (r.holdout.count > 0)
      std::printf("              %-28s held-out mean %.3f mm, max %.2f mm\n", r.name.c_str(), r.holdout.mean_mm(),
                  r.holdout.max_mm);
  std::printf("  solve     %s: curves.json, curves.csv, curves.anim, solve_report.json, meshes.npy\n", solve_dir.c_str());
  std::printf("              vertex error vs truth: mean %.3f mm, max %.2f mm (face mask, %d frames); jitter %.4f "
              "(truth %.4f) mm/frame^2\n",
              ev.solve.mean_mm(), ev.solve.max_mm, ev.frames, ev.jitter_solve, ev.jitter_truth);
  std::printf("  glTF      %s (any glTF viewer replays the solve)\n", glb.c_str());
  std::printf("  review    %s: report.html, contact_sheet.png, overlays/, video/\n", review_dir.c_str());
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
