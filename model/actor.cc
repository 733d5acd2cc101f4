#include "model/actor.h"

#include "core/error.h"
#include "core/file.h"
#include "core/json.h"

namespace sinew {

const char* ToString(Joint joint) {
  switch (joint) {
    case Joint::kHead: return "head";
    case Joint::kJaw: return "jaw";
    case Joint::kEyeLeft: return "eye_left";
    case Joint::kEyeRight: return "eye_right";
  }
  return "?";
}

Joint JointFromString(const std::string& name) {
  for (int j = 0; j < kNumJoints; ++j) {
    if (name == ToString(Joint(j))) return Joint(j);
  }
  SINEW_THROW_INPUT() << "joint: expected head|jaw|eye_left|eye_right, got '" << name << "'";
}

const RigidPart* Actor::FindPart(const std::string& name) const {
  for (const RigidPart& p : parts) {
    if (p.name == name) return &p;
  }
  return nullptr;
}

Eigen::Vector3d IncisorPoint(const RigidPart& teeth) {
  SINEW_CHECK(teeth.mesh.vertices.rows() > 0) << teeth.name << ": empty mesh";
  const double sy = teeth.name == "teeth_upper" ? -1.0 : 1.0;
  Eigen::Vector3d best_p = teeth.mesh.vertices.row(0).transpose();
  double best = -1e300;
  for (int v = 0; v < teeth.mesh.vertices.rows(); ++v) {
    const Eigen::Vector3d p = teeth.mesh.vertices.row(v).transpose();
    const double score = p.z() + sy * p.y() - 10.0 * std::abs(p.x());
    if (score > best) {
      best = score;
      best_p = p;
    }
  }
  return best_p;
}

namespace {

ControlRange ReadRange(const JsonReader& r) {
  ControlRange c;
  c.name = r.String("name");
  c.min = r.Double("min");
  c.max = r.Double("max");
  if (!(c.min < c.max)) r.Fail(r.where(), "min < max");
  return c;
}

Json RangeToJson(const ControlRange& c) { return {{"name", c.name}, {"min", c.min}, {"max", c.max}}; }

std::vector<int> CheckedIds(const JsonReader& r, const std::string& key, int limit) {
  const std::vector<int> ids = r.Ints(key);
  for (size_t i = 0; i < ids.size(); ++i) {
    if (ids[i] < 0 || ids[i] >= limit) {
      r.Fail(r.where() + "." + key + "[" + std::to_string(i) + "]",
             "a vertex id in [0, " + std::to_string(limit) + ")");
    }
  }
  return ids;
}

}  // namespace

std::vector<RigidPart> ReadRigidParts(const JsonReader& parts, const std::string& dir, bool optics_optional) {
  std::vector<RigidPart> out;
  for (size_t k = 0; k < parts.Size(); ++k) {
    const JsonReader p = parts.At(k);
    RigidPart part;
    part.name = p.String("name");
    try {
      part.joint = JointFromString(p.String("joint"));
    } catch (const InputError& e) {
      SINEW_THROW_INPUT() << p.where() << ".joint: " << e.what();
    }
    part.file = p.String("file");
    part.mesh = ReadMesh(JoinPath(dir, part.file));
    part.is_eye = p.Has("eye");
    if (part.is_eye) {
      const JsonReader e = p.At("eye");
      EyeGeometry& m = part.eye;
      m.eyeball_radius_mm = e.Double("eyeball_radius_mm");
      m.iris_radius_mm = e.Double("iris_radius_mm");
      m.pupil_radius_mm = e.Double("pupil_radius_mm");
      if (optics_optional) {
        m.iris_depth_mm = e.Double("iris_depth_mm", m.iris_depth_mm);
        m.cornea_radius_mm = e.Double("cornea_radius_mm", m.cornea_radius_mm);
        m.cornea_offset_mm = e.Double("cornea_offset_mm", m.cornea_offset_mm);
      } else {
        m.iris_depth_mm = e.Double("iris_depth_mm");
        m.cornea_radius_mm = e.Double("cornea_radius_mm");
        m.cornea_offset_mm = e.Double("cornea_offset_mm");
        if (!(m.pupil_radius_mm > 0 && m.pupil_radius_mm < m.iris_radius_mm &&
              m.iris_radius_mm < m.eyeball_radius_mm)) {
          e.Fail(e.where(), "0 < pupil_radius_mm < iris_radius_mm < eyeball_radius_mm");
        }
      }
    }
    out.push_back(std::move(part));
  }
  return out;
}

Actor ReadActor(const std::string& dir) {
  const std::string path = JoinPath(dir, "actor.json");
  const Json j = ReadJsonFormat(path, "sinew.actor", 1);
  const JsonReader r(j, path);
  if (r.String("units", "mm") != "mm") r.Fail(path + ".units", "\"mm\"");
  Actor a;
  a.name = r.String("name", "actor");
  const JsonReader files = r.At("files");
  a.neutral = ReadMesh(JoinPath(dir, files.String("neutral")));
  const int nv = a.num_vertices();
  const int expected_nv = r.Int("vertex_count");
  if (expected_nv != nv) {
    r.Fail(path + ".vertex_count", std::to_string(nv) + " (the neutral mesh has " +
                                       std::to_string(nv) + " vertices), got " +
                                       std::to_string(expected_nv));
  }
  a.face_mask = CheckedIds(r, "face_mask", nv);
  a.landmarks = CheckedIds(r, "landmarks", nv);
  if (a.landmarks.size() != 68) r.Fail(path + ".landmarks", "68 vertex ids (Multi-PIE order)");

  const JsonReader joints = r.At("joints");
  for (int k = 0; k < kNumJoints; ++k) {
    a.joint_rest_positions[k] = joints.At(ToString(Joint(k))).Vector3("rest_position_mm");
  }
  const JsonReader jaw = r.At("jaw_controls");
  if (jaw.Size() != kNumJawControls) jaw.Fail(jaw.where(), "3 jaw controls (open, lateral, protrusion)");
  for (size_t k = 0; k < jaw.Size(); ++k) a.jaw_controls.push_back(ReadRange(jaw.At(k)));
  a.eye_yaw = ReadRange(r.At("eye_ranges").At("yaw"));
  a.eye_pitch = ReadRange(r.At("eye_ranges").At("pitch"));

  const int nf = int(a.neutral.faces.rows());
  a.muscles = ReadMuscles(JoinPath(dir, files.String("muscles")), nf);
  a.markers = ReadMarkerLayout(JoinPath(dir, files.String("markers")), nf);

  a.parts = ReadRigidParts(r.At("parts"), dir, /*optics_optional=*/false);
  return a;
}

void WriteActor(const std::string& dir, const Actor& a) {
  MakeDirectories(JoinPath(dir, "parts"));
  Json j = MakeJsonDocument("sinew.actor", 1);
  j["name"] = a.name;
  j["units"] = "mm";
  j["vertex_count"] = a.num_vertices();
  j["files"] = {{"neutral", "neutral.obj"}, {"muscles", "muscles.json"}, {"markers", "markers.json"}};
  j["face_mask"] = a.face_mask;
  j["landmarks"] = a.landmarks;
  Json joints = Json::object();
  for (int k = 0; k < kNumJoints; ++k) {
    joints[ToString(Joint(k))] = {{"rest_position_mm", ToJson(a.joint_rest_positions[k])}};
  }
  j["joints"] = joints;
  Json jaw = Json::array();
  for (const ControlRange& c : a.jaw_controls) jaw.push_back(RangeToJson(c));
  j["jaw_controls"] = jaw;
  j["eye_ranges"] = {{"yaw", RangeToJson(a.eye_yaw)}, {"pitch", RangeToJson(a.eye_pitch)}};
  Json parts = Json::array();
  for (const RigidPart& p : a.parts) {
    Json e = {{"name", p.name}, {"joint", ToString(p.joint)}, {"file", p.file}};
    if (p.is_eye) {
      e["eye"] = {{"eyeball_radius_mm", p.eye.eyeball_radius_mm},
                  {"iris_radius_mm", p.eye.iris_radius_mm},
                  {"pupil_radius_mm", p.eye.pupil_radius_mm},
                  {"iris_depth_mm", p.eye.iris_depth_mm},
                  {"cornea_radius_mm", p.eye.cornea_radius_mm},
                  {"cornea_offset_mm", p.eye.cornea_offset_mm}};
    }
    parts.push_back(e);
    WriteMesh(JoinPath(dir, p.file), p.mesh);
  }
  j["parts"] = parts;
  WriteMesh(JoinPath(dir, "neutral.obj"), a.neutral);
  WriteMuscles(JoinPath(dir, "muscles.json"), a.muscles);
  WriteMarkerLayout(JoinPath(dir, "markers.json"), a.markers);
  WriteJson(JoinPath(dir, "actor.json"), j);
}

}  // namespace sinew
