#pragma once
// Accuracy of actor-to-character transfer on held-out frames with the character's ground truth
// (issue 25, docs/character.md "Measuring a transfer"). Both methods get the same input, the
// actor's held-out meshes:
//   - deformation transfer (character/deformation_transfer.h) of each mesh onto the character's
//     neutral;
//   - sinew: the actor's puppet fitted to each mesh (solver/fit_mesh.h: θ, γ), the character's
//     puppet evaluated at the same θ, γ.
// Errors are vertex distances (mm) to the character's truth over the actor's face mask, and over
// its mouth region (mouth weight map ≥ 0.5; from the landmarks when the package has no maps).

#include <string>
#include <vector>

#include "character/character_build.h"
#include "core/json.h"
#include "solver/fit_mesh.h"

namespace sinew {

struct CharacterEvalOptions {
  std::string actor_puppet_dir;   // the actor's puppet
  std::string character_dir;      // a `sinew character build` output (puppet/, actor/)
  std::string character_package;  // the character package (neutral, weight maps)
  std::string holdout_dir;        // actor_meshes.npy, character_meshes.npy (truth), F x N x 3
  int max_frames = 0;             // evenly strided; 0: all
  // With the actor's package (and guides), also the shape transfer alone (the build's step 3 on
  // the held-out meshes with their true poses, holdout/poses.json): what the puppet is trained
  // towards, without the puppet.
  std::string actor_dir, guides_dir;
  ShapeTransferOptions transfer;  // of the shape transfer alone
  // sinew's fit of the actor's puppet to each actor mesh (threads: 1, frames run in parallel).
  FitMeshOptions fit;
  bool deformation_transfer = true;
  int threads = 0;
  void Check() const;  // throws InputError naming the bad field
};

struct TransferErrors {
  double mean_mm = 0, max_mm = 0, mouth_mean_mm = 0, mouth_max_mm = 0;
  int max_vertex = -1, max_frame = -1;  // where the maximum is
  Json ToJson() const;
};

struct CharacterEvalSummary {
  int frames = 0, face_vertices = 0, mouth_vertices = 0;
  TransferErrors sinew, deformation_transfer, shape_transfer;
  bool has_shape_transfer = false;
  double fit_mean_mm = 0;  // the actor puppet's fit to the actor's meshes
  double seconds = 0;
  Json ToJson() const;
};

CharacterEvalSummary EvaluateCharacterTransfer(const CharacterEvalOptions& options);

}  // namespace sinew
