#include "model/character_package.h"

#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "core/npy.h"

namespace sinew {

const RigidPart* CharacterPackage::FindPart(const std::string& name) const {
  for (const RigidPart& p : parts) {
    if (p.name == name) return &p;
  }
  return nullptr;
}

int CharacterPackage::MapIndex(const std::string& name) const {
  for (size_t k = 0; k < map_names.size(); ++k) {
    if (map_names[k] == name) return int(k);
  }
  return -1;
}

CharacterPackage ReadCharacter(const std::string& dir) {
  const std::string path = JoinPath(dir, "character.json");
  if (!FileExists(path)) SINEW_THROW_INPUT() << path << ": missing (a character package needs character.json)";
  const Json j = ReadJsonFormat(path, "sinew.character", 1);
  const JsonReader r(j, path);
  if (r.String("units", "mm") != "mm") r.Fail(path + ".units", "\"mm\"");
  if (r.String("topology", "actor") != "actor") {
    r.Fail(path + ".topology", "\"actor\" (the character's vertex i corresponds to the actor's vertex i)");
  }
  CharacterPackage c;
  c.name = r.String("name", "character");
  const std::string mesh_path = JoinPath(dir, r.String("neutral"));
  c.neutral = ReadMesh(mesh_path);
  const int nv = c.num_vertices();
  const int expected = r.Int("vertex_count");
  if (expected != nv) {
    SINEW_THROW_INPUT() << path << ".vertex_count: " << expected << " but " << mesh_path << " has " << nv
                        << " vertices";
  }
  c.landmarks = r.Ints("landmarks");
  if (c.landmarks.size() != 68) r.Fail(path + ".landmarks", "68 vertex ids (Multi-PIE order)");
  for (size_t i = 0; i < c.landmarks.size(); ++i) {
    if (c.landmarks[i] < 0 || c.landmarks[i] >= nv) {
      SINEW_THROW_INPUT() << path << ".landmarks[" << i << "]: vertex id " << c.landmarks[i] << " but "
                          << mesh_path << " has " << nv << " vertices (ids in [0, " << nv << "))";
    }
  }
  if (r.Has("parts")) c.parts = ReadRigidParts(r.At("parts"), dir, /*optics_optional=*/true);
  if (r.Has("weight_maps")) {
    const JsonReader m = r.At("weight_maps");
    const std::string map_path = JoinPath(dir, m.String("file"));
    c.map_names = m.Strings("names");
    const NpyArray a = ReadNpy(map_path);
    CheckShape(a, {nv, int64_t(c.map_names.size())}, map_path);
    CheckFinite(a, map_path);
    c.maps = NpyToMatrix(a, map_path);
    if (c.maps.size() > 0 && (c.maps.minCoeff() < 0 || c.maps.maxCoeff() > 1)) {
      SINEW_THROW_INPUT() << map_path << ": weights must lie in [0, 1]";
    }
  }
  return c;
}

void WriteCharacter(const std::string& dir, const CharacterPackage& c) {
  MakeDirectories(JoinPath(dir, "parts"));
  Json j = MakeJsonDocument("sinew.character", 1);
  j["name"] = c.name;
  j["units"] = "mm";
  j["topology"] = "actor";
  j["vertex_count"] = c.num_vertices();
  j["neutral"] = "neutral.obj";
  j["landmarks"] = c.landmarks;
  Json parts = Json::array();
  for (const RigidPart& p : c.parts) {
    Json e = {{"name", p.name}, {"joint", ToString(p.joint)}, {"file", p.file}};
    if (p.is_eye) {
      e["eye"] = {{"eyeball_radius_mm", p.eye.eyeball_radius_mm}, {"iris_radius_mm", p.eye.iris_radius_mm},
                  {"pupil_radius_mm", p.eye.pupil_radius_mm},     {"iris_depth_mm", p.eye.iris_depth_mm},
                  {"cornea_radius_mm", p.eye.cornea_radius_mm},   {"cornea_offset_mm", p.eye.cornea_offset_mm}};
    }
    parts.push_back(e);
    WriteMesh(JoinPath(dir, p.file), p.mesh);
  }
  j["parts"] = parts;
  if (!c.map_names.empty()) {
    j["weight_maps"] = {{"file", "weight_maps.npy"}, {"names", c.map_names}};
    WriteNpy(JoinPath(dir, "weight_maps.npy"), MatrixToNpy(c.maps));
  }
  WriteMesh(JoinPath(dir, "neutral.obj"), c.neutral);
  WriteJson(JoinPath(dir, "character.json"), j);
}

std::vector<GuidePair> ReadGuides(const std::string& dir, int vertex_count) {
  const std::string path = JoinPath(dir, "guides.json");
  if (!FileExists(path)) SINEW_THROW_INPUT() << path << ": missing (guide shapes need guides.json)";
  const Json j = ReadJsonFormat(path, "sinew.guides", 1);
  const JsonReader r(j, path);
  const JsonReader pairs = r.At("pairs");
  std::vector<GuidePair> out;
  for (size_t k = 0; k < pairs.Size(); ++k) {
    const JsonReader p = pairs.At(k);
    GuidePair g;
    g.name = p.String("name");
    for (int side = 0; side < 2; ++side) {
      const char* key = side == 0 ? "actor" : "character";
      if (!p.Has(key)) {
        SINEW_THROW_INPUT() << p.where() << " ('" << g.name << "'): no \"" << key
                            << "\" shape: each guide pairs an actor shape with its character partner";
      }
      const std::string file = JoinPath(dir, p.String(key));
      if (!FileExists(file)) {
        SINEW_THROW_INPUT() << file << ": missing " << key << " partner of guide '" << g.name << "' ("
                            << p.where() << "." << key << ")";
      }
      const TriMesh m = ReadMesh(file);
      if (m.vertices.rows() != vertex_count) {
        SINEW_THROW_INPUT() << file << ": " << m.vertices.rows() << " vertices, expected " << vertex_count
                            << " (guide '" << g.name << "', " << key << ")";
      }
      (side == 0 ? g.actor : g.character) = m.vertices;
    }
    if (p.Has("jaw_transform")) {
      const std::vector<double> t = p.Doubles("jaw_transform", 6);
      for (int i = 0; i < 6; ++i) g.jaw_transform[i] = t[i];
    }
    out.push_back(std::move(g));
  }
  if (out.empty()) SINEW_THROW_INPUT() << path << ".pairs: no guide pairs";
  return out;
}

void WriteGuides(const std::string& dir, const std::vector<GuidePair>& guides, const FaceMatrix& faces) {
  MakeDirectories(dir);
  Json j = MakeJsonDocument("sinew.guides", 1);
  Json pairs = Json::array();
  for (const GuidePair& g : guides) {
    const std::string a = g.name + "_actor.obj", c = g.name + "_character.obj";
    TriMesh m;
    m.faces = faces;
    m.vertices = g.actor;
    WriteMesh(JoinPath(dir, a), m);
    m.vertices = g.character;
    WriteMesh(JoinPath(dir, c), m);
    pairs.push_back({{"name", g.name},
                     {"actor", a},
                     {"character", c},
                     {"jaw_transform", std::vector<double>(g.jaw_transform.data(), g.jaw_transform.data() + 6)}});
  }
  j["pairs"] = pairs;
  WriteJson(JoinPath(dir, "guides.json"), j);
}

}  // namespace sinew
