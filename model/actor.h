#pragma once
// The actor package (DESIGN §4): neutral skin, rigid parts, joints, muscle curves, markers,
// landmarks and ranges. What `sinew synth actor` writes and a studio provides.

#include <string>
#include <vector>

#include "capture/marker_layout.h"
#include "core/json.h"
#include "core/mesh.h"
#include "model/muscles.h"

namespace sinew {

// Joints of the skinning model, in this order everywhere (LBS weight columns, glTF joints).
enum class Joint { kHead = 0, kJaw = 1, kEyeLeft = 2, kEyeRight = 3 };
constexpr int kNumJoints = 4;
const char* ToString(Joint joint);
Joint JointFromString(const std::string& name);  // throws InputError

// The three canonical jaw controls (paper §5.5): opening, lateral excursion, protrusion.
constexpr int kNumJawControls = 3;

struct ControlRange {
  std::string name;
  double min = 0.0, max = 1.0;
};

// Eye drawing geometry (for review overlays and plates), in the eye's rest frame: the eye
// looks down +Z from `center`.
struct EyeGeometry {
  double eyeball_radius_mm = 12.0;
  double iris_radius_mm = 6.0;
  double pupil_radius_mm = 2.0;
  // Distance from the eye centre to the iris plane along the gaze (mm).
  double iris_depth_mm = 10.4;
  // Radius of the corneal bulge sphere and its centre offset along the gaze (mm).
  double cornea_radius_mm = 7.8;
  double cornea_offset_mm = 5.0;
};

struct RigidPart {
  std::string name;   // teeth_upper, teeth_lower, eye_left, eye_right
  Joint joint = Joint::kHead;
  std::string file;   // relative to the actor directory, e.g. parts/teeth_upper.obj
  TriMesh mesh;       // rest pose, head space (mm)
  bool is_eye = false;
  EyeGeometry eye;    // when is_eye
};

struct Actor {
  std::string name = "actor";
  TriMesh neutral;                 // skin at rest, head space (mm)
  std::vector<int> face_mask;      // vertex ids used for errors and solving
  // Rest positions of the joints in head space (pivot of the jaw, eye centres), Joint order.
  std::vector<Eigen::Vector3d> joint_rest_positions = std::vector<Eigen::Vector3d>(kNumJoints, Eigen::Vector3d::Zero());
  std::vector<ControlRange> jaw_controls;  // kNumJawControls: open, lateral, protrusion
  ControlRange eye_yaw{"yaw", -0.6, 0.6};      // radians
  ControlRange eye_pitch{"pitch", -0.5, 0.4};  // radians
  MuscleSet muscles;
  MarkerLayout markers;
  std::vector<int> landmarks;      // 68 vertex ids, Multi-PIE order
  std::vector<RigidPart> parts;

  int num_vertices() const { return int(neutral.vertices.rows()); }
  const RigidPart* FindPart(const std::string& name) const;
};

// The teeth landmark of a teeth part (rest pose, head space): the front-centre incisal point,
// the rest vertex maximising z ± y − 10 |x| (+y for teeth_lower, −y for teeth_upper). The shot
// generator's teeth2d/, the puppet's incisors (pose-step teeth terms) and review all use it.
Eigen::Vector3d IncisorPoint(const RigidPart& teeth);

// The "parts" array of a package manifest ({name, joint, file, eye?}), meshes read from `dir`.
// An actor's eyes give every optic; with `optics_optional` (a character package) iris depth and
// cornea default to EyeGeometry's and the radii are not checked against each other.
std::vector<RigidPart> ReadRigidParts(const JsonReader& parts, const std::string& dir, bool optics_optional);

// Reads `dir/actor.json` and the files it names; validates counts, ids and finiteness,
// throwing InputError naming the file and field.
Actor ReadActor(const std::string& dir);
// Writes the package into `dir` (created if needed).
void WriteActor(const std::string& dir, const Actor& actor);

}  // namespace sinew
