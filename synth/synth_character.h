#pragma once
// `sinew synth character`: a synthetic actor–character pair with the character's ground truth
// (issue 25, docs/character.md). The character is the synthetic face with a stylising morph of its
// anatomy (synth/character_morph.h): the same grid (vertex i is the actor's vertex i), its own
// skull, attachments, jaw pivot and eyes, muscle amplitudes scaled by the morph's local size
// change, driven by the actor's FaceState sequence.
//
// Writes out_dir/{actor, dataset} (as `synth actor`, or for the ICT world imported from
// out_dir/world, the actor's delivery), out_dir/character (the character package:
// neutral, 68 landmarks, teeth and eyes, weight maps "eyes" and "mouth"), out_dir/guides (guide
// pairs: the same mouth-region states on both faces) and out_dir/holdout (a held-out performance:
// actor_meshes.npy, character_meshes.npy F x N x 3, poses.json of the actor,
// character_poses.json).

#include <cstdint>
#include <string>

#include "synth/character_morph.h"
#include "synth/synth_face.h"

namespace sinew::synth {

struct SynthCharacterOptions {
  std::string out_dir;
  // "synthetic" (the synthetic face) or "ict" (the real-face world, synth/ict_world.h: the actor
  // is ICT person `person`, its delivery imported as actor/ and dataset/ as a studio's would be;
  // the character is person `character_person` with the morph, its truth the world's physics on
  // the morphed head).
  std::string source = "synthetic";
  std::string ict_dir;
  uint64_t person = 1, character_person = 2;
  uint64_t dataset_seed = 11;
  SynthFaceOptions face;      // the actor
  CharacterMorph morph = CharacterMorphPreset("stylised");
  int frames = 600;           // actor dataset frames
  int holdout_frames = 240;   // held-out performance frames
  uint64_t holdout_seed = 101;
  int guides = 10;            // guide pairs (at most 10)
  int threads = 0;
  void Check() const;  // throws InputError naming the bad option
};

struct SynthCharacterSummary {
  int vertices = 0, dataset_frames = 0, holdout_frames = 0, guides = 0;
  double seconds = 0.0;
};

SynthCharacterSummary RunSynthCharacter(const SynthCharacterOptions& options);

}  // namespace sinew::synth
