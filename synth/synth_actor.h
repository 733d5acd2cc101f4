#pragma once
// `sinew synth actor`: writes the synthetic actor package and its dynamic-scan dataset
// (DESIGN §4, §6), deterministically for a seed.

#include <string>

#include "synth/synth_face.h"

namespace sinew::synth {

struct SynthActorOptions {
  // Output directory; receives actor/ and dataset/ (each replaced atomically when complete).
  std::string out_dir;
  SynthFaceOptions face;
  // Total dataset frames over all clips (~7,000 at paper scale, ~80 clips).
  int frames = 600;
  // Worker threads (0: all cores). Results do not depend on it.
  int threads = 0;
  void Check() const;  // throws InputError naming the bad option
};

struct SynthActorSummary {
  int vertices = 0, faces = 0, muscles = 0, markers = 0, stable_markers = 0, actuators = 0;
  int clips = 0, frames = 0;
  double seconds = 0.0;
};

SynthActorSummary RunSynthActor(const SynthActorOptions& options);

// synth.json, written beside actor.json, lets `sinew synth shot` rebuild the ground truth.
void WriteSynthFaceOptions(const std::string& path, const SynthFaceOptions& options);
SynthFaceOptions ReadSynthFaceOptions(const std::string& path);
// Finds the actor directory inside a synth output directory (DIR/actor) or DIR itself.
std::string ResolveActorDir(const std::string& dir);

}  // namespace sinew::synth
