#include "export/gltf.h"

#include <tiny_gltf.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <sstream>

#include "core/error.h"
#include "core/file.h"
#include "core/mesh.h"
#include "core/progress.h"
#include "model/pose_features.h"
#include "solver/solve.h"

namespace sinew {
namespace {

constexpr double kMetresPerMm = 1e-3;
constexpr char kGltfFormat[] = "sinew.gltf";

// Pose-feature index of the jaw translation entry of row r (model/pose_features.h).
bool IsTranslationFeature(int k) { return k >= kPoseFeatureJaw && (k - kPoseFeatureJaw) % 4 == 3; }

tinygltf::Value ToValue(const Json& j) {
  switch (j.type()) {
    case Json::value_t::null:
      return tinygltf::Value();
    case Json::value_t::boolean:
      return tinygltf::Value(j.get<bool>());
    case Json::value_t::number_integer:
    case Json::value_t::number_unsigned: {
      const int64_t v = j.get<int64_t>();
      if (v >= std::numeric_limits<int>::min() && v <= std::numeric_limits<int>::max()) {
        return tinygltf::Value(int(v));
      }
      return tinygltf::Value(double(v));
    }
    case Json::value_t::number_float:
      return tinygltf::Value(j.get<double>());
    case Json::value_t::string:
      return tinygltf::Value(j.get<std::string>());
    case Json::value_t::array: {
      tinygltf::Value::Array a;
      for (const Json& e : j) a.push_back(ToValue(e));
      return tinygltf::Value(std::move(a));
    }
    case Json::value_t::object: {
      tinygltf::Value::Object o;
      for (auto it = j.begin(); it != j.end(); ++it) o[it.key()] = ToValue(it.value());
      return tinygltf::Value(std::move(o));
    }
    default:
      return tinygltf::Value();
  }
}

// One buffer; every accessor gets its own tightly packed, 4-byte aligned buffer view.
class GltfBuilder {
 public:
  explicit GltfBuilder(tinygltf::Model* model) : model_(model) {
    model_->buffers.resize(1);
  }

  // Float accessor of `count` elements of `type` (TINYGLTF_TYPE_*); min/max per component when
  // `bounds` (required for POSITION and animation inputs).
  int AddFloats(const std::vector<float>& data, int type, int components, bool bounds, int target) {
    const size_t count = data.size() / components;
    const int view = AddView(data.data(), data.size() * sizeof(float), target);
    tinygltf::Accessor a;
    a.bufferView = view;
    a.byteOffset = 0;
    a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
    a.count = count;
    a.type = type;
    if (bounds) {
      a.minValues.assign(components, std::numeric_limits<double>::infinity());
      a.maxValues.assign(components, -std::numeric_limits<double>::infinity());
      for (size_t i = 0; i < count; ++i) {
        for (int c = 0; c < components; ++c) {
          a.minValues[c] = std::min(a.minValues[c], double(data[i * components + c]));
          a.maxValues[c] = std::max(a.maxValues[c], double(data[i * components + c]));
        }
      }
    }
    model_->accessors.push_back(a);
    return int(model_->accessors.size()) - 1;
  }

  int AddIndices(const std::vector<uint32_t>& data) {
    const int view = AddView(data.data(), data.size() * sizeof(uint32_t), TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
    tinygltf::Accessor a;
    a.bufferView = view;
    a.byteOffset = 0;
    a.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
    a.count = data.size();
    a.type = TINYGLTF_TYPE_SCALAR;
    model_->accessors.push_back(a);
    return int(model_->accessors.size()) - 1;
  }

  int AddJoints(const std::vector<uint8_t>& data) {
    const int view = AddView(data.data(), data.size(), TINYGLTF_TARGET_ARRAY_BUFFER);
    tinygltf::Accessor a;
    a.bufferView = view;
    a.byteOffset = 0;
    a.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE;
    a.count = data.size() / 4;
    a.type = TINYGLTF_TYPE_VEC4;
    model_->accessors.push_back(a);
    return int(model_->accessors.size()) - 1;
  }

 private:
  int AddView(const void* bytes, size_t length, int target) {
    std::vector<unsigned char>& buf = model_->buffers[0].data;
    while (buf.size() % 4 != 0) buf.push_back(0);
    tinygltf::BufferView v;
    v.buffer = 0;
    v.byteOffset = buf.size();
    v.byteLength = length;
    v.target = target;
    const auto* p = static_cast<const unsigned char*>(bytes);
    buf.insert(buf.end(), p, p + length);
    model_->bufferViews.push_back(v);
    return int(model_->bufferViews.size()) - 1;
  }

  tinygltf::Model* model_;
};

std::vector<float> PositionsInMetres(const Eigen::MatrixX3d& V) {
  std::vector<float> out(3 * V.rows());
  for (int v = 0; v < V.rows(); ++v)
    for (int a = 0; a < 3; ++a) out[3 * v + a] = float(V(v, a) * kMetresPerMm);
  return out;
}

std::vector<uint32_t> FaceIndices(const FaceMatrix& F) {
  std::vector<uint32_t> out(3 * F.rows());
  for (int f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) out[3 * f + k] = uint32_t(F(f, k));
  return out;
}

std::vector<double> Vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

// glTF quaternion [x, y, z, w] of R, sign chosen to continue `previous` (slerp takes the short way).
Eigen::Vector4d GltfQuaternion(const Eigen::Matrix3d& R, const Eigen::Vector4d& previous) {
  Eigen::Quaterniond q(R);
  q.normalize();
  Eigen::Vector4d out(q.x(), q.y(), q.z(), q.w());
  if (out.dot(previous) < 0) out = -out;
  return out;
}

void CheckInputs(const Puppet& puppet, const std::vector<RigidPart>& parts, const SolveAnimation& anim) {
  const int F = anim.num_frames(), S = puppet.num_strains(), N = puppet.num_vertices();
  if (!(std::isfinite(anim.fps) && anim.fps > 0)) SINEW_THROW_INPUT() << "glTF export: fps must be finite and > 0, got " << anim.fps;
  if (F < 1) SINEW_THROW_INPUT() << "glTF export: the animation has no frames";
  if (anim.gamma.rows() != F || anim.gamma.cols() != S) {
    SINEW_THROW_INPUT() << "glTF export: strains must be " << F << " x " << S << " (frames x muscles), got "
                        << anim.gamma.rows() << " x " << anim.gamma.cols();
  }
  if (!anim.gamma.allFinite()) SINEW_THROW_INPUT() << "glTF export: non-finite strains";
  for (int f = 0; f < F; ++f) {
    if (!anim.theta[f].allFinite()) SINEW_THROW_INPUT() << "glTF export: non-finite pose at frame " << anim.first_frame + f;
  }
  if (N < 1 || puppet.faces.rows() < 1) SINEW_THROW_INPUT() << "glTF export: the puppet has no skin triangles";
  if (puppet.lbs_weights.rows() != N || puppet.lbs_weights.cols() != kNumJoints)
    SINEW_THROW_INPUT() << "glTF export: lbs_weights must be " << N << " x " << kNumJoints;
  for (const RigidPart& p : parts) {
    const std::string where = "glTF export: part '" + p.name + "'";
    if (p.name.empty()) SINEW_THROW_INPUT() << "glTF export: a rigid part has no name";
    if (p.mesh.vertices.rows() < 1 || p.mesh.faces.rows() < 1) SINEW_THROW_INPUT() << where << ": empty mesh";
    if (!p.mesh.vertices.allFinite()) SINEW_THROW_INPUT() << where << ": non-finite vertices";
    for (int f = 0; f < p.mesh.faces.rows(); ++f)
      for (int k = 0; k < 3; ++k)
        if (p.mesh.faces(f, k) < 0 || p.mesh.faces(f, k) >= p.mesh.vertices.rows())
          SINEW_THROW_INPUT() << where << ": face " << f << " has a vertex id out of range";
  }
}

// Mesh primitive for a rigid part (positions, normals, indices).
int AddRigidMesh(GltfBuilder* b, tinygltf::Model* model, const RigidPart& part) {
  tinygltf::Primitive prim;
  prim.mode = TINYGLTF_MODE_TRIANGLES;
  prim.attributes["POSITION"] = b->AddFloats(PositionsInMetres(part.mesh.vertices), TINYGLTF_TYPE_VEC3, 3, true,
                                             TINYGLTF_TARGET_ARRAY_BUFFER);
  const Eigen::MatrixX3d n = VertexNormals(part.mesh.vertices, part.mesh.faces);
  std::vector<float> normals(3 * n.rows());
  for (int v = 0; v < n.rows(); ++v)
    for (int a = 0; a < 3; ++a) normals[3 * v + a] = float(n(v, a));
  prim.attributes["NORMAL"] = b->AddFloats(normals, TINYGLTF_TYPE_VEC3, 3, false, TINYGLTF_TARGET_ARRAY_BUFFER);
  prim.indices = b->AddIndices(FaceIndices(part.mesh.faces));
  tinygltf::Mesh mesh;
  mesh.name = part.name;
  mesh.primitives.push_back(prim);
  model->meshes.push_back(mesh);
  return int(model->meshes.size()) - 1;
}

}  // namespace

const char* ToString(GltfInterpolation interpolation) {
  return interpolation == GltfInterpolation::kStep ? "STEP" : "LINEAR";
}

GltfInterpolation GltfInterpolationFromString(const std::string& name) {
  if (name == "linear" || name == "LINEAR") return GltfInterpolation::kLinear;
  if (name == "step" || name == "STEP") return GltfInterpolation::kStep;
  SINEW_THROW_INPUT() << "glTF interpolation: expected linear or step, got '" << name << "'";
}

void GltfExportOptions::Check() const {
  if (animation_name.empty()) SINEW_THROW_INPUT() << "GltfExportOptions.animation_name: expected a name";
}

SolveAnimation SolveAnimationFromCurves(const Puppet& puppet, const Curves& curves, const std::string& where) {
  curves.Check();
  const std::vector<std::string> channels = SolveChannels(puppet);
  const int S = puppet.num_strains(), F = curves.num_frames();
  std::vector<int> column(channels.size());
  for (size_t c = 0; c < channels.size(); ++c) {
    column[c] = curves.ChannelIndex(channels[c]);
    if (column[c] < 0) SINEW_THROW_INPUT() << where << ": lacks channel " << channels[c] << " of the puppet";
  }
  SolveAnimation a;
  a.fps = curves.fps;
  a.first_frame = curves.first_frame;
  a.theta.resize(F);
  a.gamma.resize(F, S);
  for (int f = 0; f < F; ++f) {
    for (int s = 0; s < S; ++s) a.gamma(f, s) = curves.values(f, column[s]);
    for (int k = 0; k < kNumPoseParameters; ++k) a.theta[f][k] = curves.values(f, column[S + k]);
  }
  return a;
}

std::vector<std::string> GltfMorphTargetNames(const Puppet& puppet) {
  std::vector<std::string> names(kNumPoseFeatures);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      const std::string rc = "R" + std::to_string(r) + std::to_string(c);
      names[kPoseFeatureEyeLeft + 3 * r + c] = "corrective/eye_left/" + rc;
      names[kPoseFeatureEyeRight + 3 * r + c] = "corrective/eye_right/" + rc;
      names[kPoseFeatureJaw + 4 * r + c] = "corrective/jaw/" + rc;
    }
    names[kPoseFeatureJaw + 4 * r + 3] = "corrective/jaw/t" + std::to_string(r);
  }
  for (const PuppetMuscle& m : puppet.muscles) names.push_back(StrainChannel(m.name));
  return names;
}

Eigen::VectorXd GltfMorphWeights(const Puppet& puppet, const PoseParameters& theta, const Eigen::VectorXd& gamma) {
  const int S = puppet.num_strains();
  Eigen::VectorXd w(kNumPoseFeatures + S);
  // The same R(θ*) as Puppet::Evaluate (§5.2).
  const PoseFeatureVector df = puppet.EvaluatePose(theta).features - IdentityPoseFeatures();
  for (int k = 0; k < kNumPoseFeatures; ++k) w[k] = IsTranslationFeature(k) ? df[k] * kMetresPerMm : df[k];
  if (S > 0) w.tail(S) = puppet.ProjectStrains(gamma, theta);
  return w;
}

std::string SerializeGltf(const Puppet& puppet,
                          const std::vector<RigidPart>& parts,
                          const SolveAnimation& anim,
                          const GltfExportOptions& options,
                          const Json& provenance) {
  options.Check();
  CheckInputs(puppet, parts, anim);
  if (!provenance.is_object()) SINEW_THROW_INPUT() << "glTF export: provenance must be a JSON object";
  const int N = puppet.num_vertices(), S = puppet.num_strains(), F = anim.num_frames();
  const int K = kNumPoseFeatures + S;
  const std::vector<std::string> target_names = GltfMorphTargetNames(puppet);

  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = std::string("sinew ") + SINEW_VERSION;
  GltfBuilder b(&model);

  // ---- Joints: head (root, identity), jaw and eyes at their pivots. ----
  const int kSkinNode = kNumJoints;
  model.nodes.resize(kNumJoints + 1);
  std::vector<Eigen::Vector3d> pivot_m(kNumJoints);
  for (int j = 0; j < kNumJoints; ++j) {
    tinygltf::Node& n = model.nodes[j];
    n.name = ToString(Joint(j));
    pivot_m[j] = j == int(Joint::kHead) ? Eigen::Vector3d::Zero()
                                         : Eigen::Vector3d(puppet.joint_rest_positions[j] * kMetresPerMm);
    if (!pivot_m[j].allFinite()) SINEW_THROW_INPUT() << "glTF export: non-finite rest position of joint " << n.name;
    if (j != int(Joint::kHead)) {
      n.translation = Vec(pivot_m[j]);
      model.nodes[int(Joint::kHead)].children.push_back(j);
    }
  }
  {
    // Column-major 4x4: translate(−pivot).
    std::vector<float> ibm;
    for (int j = 0; j < kNumJoints; ++j) {
      const float m[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, float(-pivot_m[j].x()), float(-pivot_m[j].y()),
                           float(-pivot_m[j].z()), 1};
      ibm.insert(ibm.end(), m, m + 16);
    }
    tinygltf::Skin skin;
    skin.name = "face";
    skin.skeleton = int(Joint::kHead);
    for (int j = 0; j < kNumJoints; ++j) skin.joints.push_back(j);
    skin.inverseBindMatrices = b.AddFloats(ibm, TINYGLTF_TYPE_MAT4, 16, false, 0);
    model.skins.push_back(skin);
  }

  // ---- Skin mesh with morph targets. ----
  {
    tinygltf::Primitive prim;
    prim.mode = TINYGLTF_MODE_TRIANGLES;
    prim.attributes["POSITION"] =
        b.AddFloats(PositionsInMetres(puppet.neutral), TINYGLTF_TYPE_VEC3, 3, true, TINYGLTF_TARGET_ARRAY_BUFFER);
    const Eigen::MatrixX3d normals = VertexNormals(puppet.neutral, puppet.faces);
    std::vector<float> nrm(3 * N);
    for (int v = 0; v < N; ++v)
      for (int a = 0; a < 3; ++a) nrm[3 * v + a] = float(normals(v, a));
    prim.attributes["NORMAL"] = b.AddFloats(nrm, TINYGLTF_TYPE_VEC3, 3, false, TINYGLTF_TARGET_ARRAY_BUFFER);
    // JOINTS_0 / WEIGHTS_0: the head takes 1 − Σ of the others (sinew's LBS gives a vertex's
    // missing share to the rest frame); unused slots point at joint 0 with weight 0.
    std::vector<uint8_t> joints(4 * N);
    std::vector<float> weights(4 * N);
    for (int v = 0; v < N; ++v) {
      double others = 0;
      for (int j = 1; j < kNumJoints; ++j) {
        const double w = puppet.lbs_weights(v, j);
        if (!(w >= 0)) SINEW_THROW_INPUT() << "glTF export: lbs_weights(" << v << ", " << j << ") is negative";
        others += w;
      }
      weights[4 * v] = float(std::max(0.0, 1.0 - others));
      joints[4 * v] = 0;
      for (int j = 1; j < kNumJoints; ++j) {
        const double w = puppet.lbs_weights(v, j);
        joints[4 * v + j] = w > 0 ? uint8_t(j) : 0;
        weights[4 * v + j] = float(w);
      }
    }
    prim.attributes["JOINTS_0"] = b.AddJoints(joints);
    prim.attributes["WEIGHTS_0"] = b.AddFloats(weights, TINYGLTF_TYPE_VEC4, 4, false, TINYGLTF_TARGET_ARRAY_BUFFER);
    prim.indices = b.AddIndices(FaceIndices(puppet.faces));
    // Targets: P columns (mm → m; the translation columns are per metre of weight, so unchanged),
    // then E columns (mm → m).
    std::vector<float> delta(3 * N);
    for (int k = 0; k < K; ++k) {
      const bool corrective = k < kNumPoseFeatures;
      const double scale = corrective && IsTranslationFeature(k) ? 1.0 : kMetresPerMm;
      for (int i = 0; i < 3 * N; ++i) {
        const double d = corrective ? puppet.pose_correctives(i, k) : puppet.strain_basis(i, k - kNumPoseFeatures);
        delta[i] = float(d * scale);
      }
      std::map<std::string, int> target;
      target["POSITION"] = b.AddFloats(delta, TINYGLTF_TYPE_VEC3, 3, true, TINYGLTF_TARGET_ARRAY_BUFFER);
      prim.targets.push_back(target);
    }
    tinygltf::Mesh mesh;
    mesh.name = "skin";  // Blender names a skinned object after its mesh
    mesh.primitives.push_back(prim);
    mesh.weights.assign(K, 0.0);
    tinygltf::Value::Array names;
    for (const std::string& n : target_names) names.push_back(tinygltf::Value(n));
    tinygltf::Value::Object extras;
    extras["targetNames"] = tinygltf::Value(std::move(names));
    mesh.extras = tinygltf::Value(std::move(extras));
    model.meshes.push_back(mesh);
    tinygltf::Node& n = model.nodes[kSkinNode];
    n.name = "skin";
    n.mesh = int(model.meshes.size()) - 1;
    n.skin = 0;
  }

  // ---- Rigid parts, children of their joints at translate(−pivot). ----
  std::vector<std::string> part_names;
  for (const RigidPart& part : parts) {
    for (const std::string& used : part_names) {
      if (used == part.name) SINEW_THROW_INPUT() << "glTF export: two rigid parts named '" << part.name << "'";
    }
    part_names.push_back(part.name);
    tinygltf::Node n;
    n.name = "parts/" + part.name;  // the actor's layout; eye parts share their joints' names
    n.mesh = AddRigidMesh(&b, &model, part);
    const int j = int(part.joint);
    if (j < 0 || j >= kNumJoints) SINEW_THROW_INPUT() << "glTF export: part '" << part.name << "' has no valid joint";
    if (j != int(Joint::kHead)) n.translation = Vec(-pivot_m[j]);
    tinygltf::Value::Object extras;
    extras["joint"] = tinygltf::Value(std::string(ToString(part.joint)));
    n.extras = tinygltf::Value(std::move(extras));
    model.nodes.push_back(n);
    model.nodes[j].children.push_back(int(model.nodes.size()) - 1);
  }
  for (const tinygltf::Node& n : model.nodes) {
    int count = 0;
    for (const tinygltf::Node& o : model.nodes) count += o.name == n.name;
    if (count > 1) SINEW_THROW_INPUT() << "glTF export: node name '" << n.name << "' is used twice";
  }

  // ---- Animation: per-frame joint transforms and morph weights. ----
  {
    std::vector<float> times(F);
    for (int f = 0; f < F; ++f) times[f] = float(f / anim.fps);
    std::vector<float> jaw_t(3 * F), jaw_q(4 * F), eye_q[2] = {std::vector<float>(4 * F), std::vector<float>(4 * F)};
    std::vector<float> morph(size_t(F) * K);
    Eigen::Vector4d prev_q[3] = {Eigen::Vector4d(0, 0, 0, 1), Eigen::Vector4d(0, 0, 0, 1), Eigen::Vector4d(0, 0, 0, 1)};
    Progress progress("glTF animation", F, "frames");
    for (int f = 0; f < F; ++f) {
      const std::vector<Rigid3d> tr = puppet.JointTransforms(anim.theta[f]);
      // joint_from_rest = [R | t] = global · translate(−pivot) with global = [R | t + R pivot].
      const int jaw = int(Joint::kJaw);
      const Eigen::Vector3d node_t =
          tr[jaw].translation * kMetresPerMm + tr[jaw].rotation * pivot_m[jaw];
      for (int a = 0; a < 3; ++a) jaw_t[3 * f + a] = float(node_t[a]);
      prev_q[0] = GltfQuaternion(tr[jaw].rotation, prev_q[0]);
      for (int a = 0; a < 4; ++a) jaw_q[4 * f + a] = float(prev_q[0][a]);
      for (int side = 0; side < 2; ++side) {
        const int j = side == 0 ? int(Joint::kEyeLeft) : int(Joint::kEyeRight);
        prev_q[1 + side] = GltfQuaternion(tr[j].rotation, prev_q[1 + side]);
        for (int a = 0; a < 4; ++a) eye_q[side][4 * f + a] = float(prev_q[1 + side][a]);
      }
      const Eigen::VectorXd w = GltfMorphWeights(puppet, anim.theta[f], anim.gamma.row(f).transpose());
      for (int k = 0; k < K; ++k) morph[size_t(f) * K + k] = float(w[k]);
      progress.Advance();
    }
    progress.Finish();
    const int input = b.AddFloats(times, TINYGLTF_TYPE_SCALAR, 1, true, 0);
    tinygltf::Animation a;
    a.name = options.animation_name;
    auto channel = [&](int node, const std::string& path, const std::vector<float>& values, int type, int comps) {
      tinygltf::AnimationSampler s;
      s.input = input;
      s.output = b.AddFloats(values, type, comps, false, 0);
      s.interpolation = ToString(options.interpolation);
      a.samplers.push_back(s);
      tinygltf::AnimationChannel c;
      c.sampler = int(a.samplers.size()) - 1;
      c.target_node = node;
      c.target_path = path;
      a.channels.push_back(c);
    };
    channel(int(Joint::kJaw), "translation", jaw_t, TINYGLTF_TYPE_VEC3, 3);
    channel(int(Joint::kJaw), "rotation", jaw_q, TINYGLTF_TYPE_VEC4, 4);
    channel(int(Joint::kEyeLeft), "rotation", eye_q[0], TINYGLTF_TYPE_VEC4, 4);
    channel(int(Joint::kEyeRight), "rotation", eye_q[1], TINYGLTF_TYPE_VEC4, 4);
    channel(kSkinNode, "weights", morph, TINYGLTF_TYPE_SCALAR, 1);
    Json extras = {{"fps", anim.fps}, {"first_frame", anim.first_frame}, {"frame_count", F},
                   {"time", "(frame - first_frame) / fps seconds"}};
    a.extras = ToValue(extras);
    model.animations.push_back(a);
  }

  tinygltf::Scene scene;
  scene.name = puppet.name;
  scene.nodes = {int(Joint::kHead), kSkinNode};
  model.scenes.push_back(scene);
  model.defaultScene = 0;

  std::vector<std::string> joint_names;
  for (int j = 0; j < kNumJoints; ++j) joint_names.push_back(ToString(Joint(j)));
  Json sinew = MakeJsonDocument(kGltfFormat, 1);
  sinew["units"] = "m";
  sinew["source_units"] = "mm";
  sinew["axes"] = "sinew head space: +X actor's left, +Y up, +Z out of the face (glTF axes, unchanged)";
  sinew["fps"] = anim.fps;
  sinew["first_frame"] = anim.first_frame;
  sinew["frame_count"] = F;
  sinew["interpolation"] = ToString(options.interpolation);
  sinew["joints"] = joint_names;
  sinew["morph_targets"] = target_names;
  sinew["morph_weights"] =
      "corrective/*: R(theta) - R(theta*) (jaw t entries in m); strain/*: AE'(gamma, theta)";
  sinew["channels"] = SolveChannels(puppet);
  sinew["rigid_parts"] = part_names;
  sinew["puppet_hash"] = puppet.content_hash;
  sinew["provenance"] = provenance;
  tinygltf::Value::Object asset_extras;
  asset_extras["sinew"] = ToValue(sinew);
  model.asset.extras = tinygltf::Value(std::move(asset_extras));

  tinygltf::TinyGLTF writer;
  std::ostringstream out;
  SINEW_CHECK(writer.WriteGltfSceneToStream(&model, out, /*prettyPrint=*/false, /*writeBinary=*/true))
      << "tinygltf failed to serialise the model";
  return out.str();
}

void WriteGltf(const std::string& path,
               const Puppet& puppet,
               const std::vector<RigidPart>& parts,
               const SolveAnimation& animation,
               const GltfExportOptions& options,
               const Json& provenance) {
  WriteFileAtomic(path, SerializeGltf(puppet, parts, animation, options, provenance));
}

}  // namespace sinew
