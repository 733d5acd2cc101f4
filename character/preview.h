#pragma once
// Pictures of a transfer (issue 25, docs/character.md): for held-out frames, one PNG each with the
// actor's mesh, the character's truth, sinew's transfer and deformation transfer side by side,
// frontal, shaded; the two transfers coloured by their vertex error against the truth (white 0,
// red at `error_scale_mm` and above).

#include <string>
#include <vector>

#include "character/evaluate.h"

namespace sinew {

struct CharacterPreviewOptions {
  CharacterEvalOptions eval;  // the puppets, character package and held-out truth
  std::vector<int> frames;    // held-out frames to draw
  std::string out_dir;        // frame_%06d.png
  int height = 480;           // pixels per panel
  double error_scale_mm = 2.0;
  void Check() const;  // throws InputError naming the bad field
};

// Returns the files written.
std::vector<std::string> RenderCharacterPreview(const CharacterPreviewOptions& options);

}  // namespace sinew
