// `sinew demo`: the main job end to end on the built-in synthetic actor.
#include <cstdio>
#include <memory>

#include "cli/commands.h"
#include "core/file.h"
#include "synth/synth_actor.h"
#include "synth/synth_shot.h"

namespace sinew::cli {

struct DemoOptions {
  std::string out_dir = "demo_out";
  std::string scale = "demo";  // demo | small
  int threads = 0;
};

void AddDemoCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("demo", "Run the main job on the built-in synthetic actor");
  auto o = std::make_shared<DemoOptions>();
  cmd->add_option("--out", o->out_dir, "output directory")->capture_default_str();
  cmd->add_option("--scale", o->scale, "demo or small")->capture_default_str()->check(CLI::IsMember({"demo", "small"}));
  cmd->add_option("--threads", o->threads, "worker threads (0: all cores)")->capture_default_str();
  cmd->callback([o] {
    const bool small = o->scale == "small";
    synth::SynthActorOptions a;
    a.out_dir = o->out_dir;
    a.face.vertices = small ? 3000 : 12000;
    a.frames = small ? 600 : 2400;
    a.threads = o->threads;
    std::fprintf(stderr, "demo [1/2] synthesise the actor and its dynamic scans\n");
    const synth::SynthActorSummary as = synth::RunSynthActor(a);
    synth::SynthShotOptions s;
    s.actor_dir = o->out_dir;
    s.out_dir = JoinPath(o->out_dir, "shot");
    s.frames = small ? 120 : 300;
    s.plates = true;
    s.threads = o->threads;
    std::fprintf(stderr, "demo [2/2] synthesise a held-out HMC shot with plates\n");
    const synth::SynthShotSummary ss = synth::RunSynthShot(s);
    std::printf("sinew demo (%s scale)\n", o->scale.c_str());
    std::printf("  actor    %s/actor    %d vertices, %d muscle curves, %d markers\n", o->out_dir.c_str(),
                as.vertices, as.muscles, as.markers);
    std::printf("  dataset  %s/dataset  %d clips, %d frames (%.1f s)\n", o->out_dir.c_str(), as.clips,
                as.frames, as.seconds);
    std::printf("  shot     %s/shot     %d frames x %d cameras, %d plates (%.1f s)\n", o->out_dir.c_str(),
                ss.frames, ss.cameras, ss.plates, ss.seconds);
    std::printf("Training, tracking, triangulation, solving, export and review are not built yet;\n"
                "this demo runs what exists (synthesise actor and shot, render plates).\n");
  });
}

}  // namespace sinew::cli
