#pragma once
// A character package and guide-shape pairs (issue 25, docs/formats.md "Character"): what
// `sinew character build` reads beside the actor's package and puppet.
//
// character/character.json: {"format": "sinew.character", "version": 1, "name", "units": "mm",
//   "vertex_count", "topology": "actor" (vertex i is the actor's vertex i), "neutral": "neutral.obj",
//   "landmarks": [68 vertex ids, Multi-PIE order], "parts": [{"name", "joint", "file", "eye"?}]
//   (teeth and eyes, optional), "weight_maps": {"file": "weight_maps.npy", "names": ["eyes",
//   "mouth"]} (optional: N x K float32 in [0, 1])}.
// guides/guides.json: {"format": "sinew.guides", "version": 1, "pairs": [{"name", "actor":
//   "actor_smile.obj", "character": "character_smile.obj", "jaw_transform": [6] (the actor shape's
//   head_from_jaw about the actor's pivot, as poses.json; optional, rest)}]}.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/mesh.h"
#include "model/actor.h"

namespace sinew {

struct CharacterPackage {
  std::string name = "character";
  TriMesh neutral;             // head space (mm)
  std::vector<int> landmarks;  // 68 vertex ids
  std::vector<RigidPart> parts;
  std::vector<std::string> map_names;  // weight maps, e.g. "eyes", "mouth"
  Eigen::MatrixXd maps;                // N x K in [0, 1]
  int num_vertices() const { return int(neutral.vertices.rows()); }
  const RigidPart* FindPart(const std::string& name) const;
  // The weight map column of `name`, or -1.
  int MapIndex(const std::string& name) const;
};

// Reads dir/character.json and its files; throws InputError naming the file and field (a vertex
// count other than the neutral's, landmark ids beyond it, a weight map of the wrong shape).
CharacterPackage ReadCharacter(const std::string& dir);
void WriteCharacter(const std::string& dir, const CharacterPackage& character);

struct GuidePair {
  std::string name;
  Eigen::MatrixX3d actor, character;  // N x 3 each
  Eigen::Matrix<double, 6, 1> jaw_transform = Eigen::Matrix<double, 6, 1>::Zero();
};

// Reads dir/guides.json; every pair needs both partners with `vertex_count` vertices
// (InputError naming the pair and the missing or mismatched file otherwise).
std::vector<GuidePair> ReadGuides(const std::string& dir, int vertex_count);
// Writes guides.json and <name>_actor.obj / <name>_character.obj with `faces`.
void WriteGuides(const std::string& dir, const std::vector<GuidePair>& guides, const FaceMatrix& faces);

}  // namespace sinew
