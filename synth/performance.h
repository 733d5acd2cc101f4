#pragma once
// Clips of the synthetic actor's dynamic scans and held-out performances (DESIGN §6): FACS single
// actions, emotions as combinations, speech-like jaw and lip motion and range-of-motion sweeps,
// all smooth in time at 60 fps, with saccadic gaze and blinks.

#include <cstdint>
#include <string>
#include <vector>

#include "synth/synth_face.h"

namespace sinew::synth {

struct ClipSpec {
  std::string name;
  std::string kind;  // rom, facs, emotion, speech
  int frames = 0;
  int variant = 0;   // which action / emotion / sweep
};

// About 80 clips for 7,000 frames, fewer for small totals (at least ~24 frames a clip), with
// FACS+emotion and speech in equal proportion after two range-of-motion clips.
std::vector<ClipSpec> PlanClips(int total_frames);
// States of one clip, deterministic for (seed, spec).
std::vector<FaceState> GenerateClip(const SynthFace& face, const ClipSpec& spec, uint64_t seed);
// A held-out performance: segments of speech, emotions and actions mixed differently from the
// training clips and joined smoothly.
std::vector<FaceState> GeneratePerformance(const SynthFace& face, int frames, uint64_t seed);

}  // namespace sinew::synth
