#include "export/gltf.h"

#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>

#include "core/error.h"
#include "core/file.h"
#include "core/random.h"
#include "solver/solve.h"
#include "tests/testing/test_puppet.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

// Float precision: glTF stores float32 (≈ 6e-8 relative); the test meshes span ≈ 150 mm and a
// vertex sums ≈ 40 morph deltas, so differences stay below 1e-4 mm. Measured 4.9e-6 mm (skin),
// 3.1e-6 mm (rigid parts).
constexpr double kFloatToleranceMm = 1e-4;

tinygltf::Model LoadGlb(const std::string& bytes) {
  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  std::string err, warn;
  const bool ok = loader.LoadBinaryFromMemory(&model, &err, &warn,
                                              reinterpret_cast<const unsigned char*>(bytes.data()),
                                              static_cast<unsigned int>(bytes.size()));
  EXPECT_TRUE(ok) << err;
  EXPECT_TRUE(err.empty()) << err;
  EXPECT_TRUE(warn.empty()) << warn;
  return model;
}

// ---- An independent evaluator of the glTF 2.0 semantics (morph, then skin; node hierarchy). ----

// Components of accessor `index` as doubles (float or unsigned byte/int).
std::vector<double> AccessorValues(const tinygltf::Model& m, int index) {
  const tinygltf::Accessor& a = m.accessors.at(index);
  const tinygltf::BufferView& v = m.bufferViews.at(a.bufferView);
  const tinygltf::Buffer& b = m.buffers.at(v.buffer);
  const int comps = tinygltf::GetNumComponentsInType(a.type);
  const int size = tinygltf::GetComponentSizeInBytes(a.componentType);
  const size_t stride = v.byteStride ? v.byteStride : size_t(comps * size);
  EXPECT_LE(a.byteOffset + (a.count - 1) * stride + comps * size, v.byteLength);
  std::vector<double> out;
  for (size_t i = 0; i < a.count; ++i) {
    for (int c = 0; c < comps; ++c) {
      const unsigned char* p = b.data.data() + v.byteOffset + a.byteOffset + i * stride + c * size;
      switch (a.componentType) {
        case TINYGLTF_COMPONENT_TYPE_FLOAT: {
          float f;
          std::memcpy(&f, p, 4);
          out.push_back(f);
          break;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
          out.push_back(*p);
          break;
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
          uint16_t s;
          std::memcpy(&s, p, 2);
          out.push_back(s);
          break;
        }
        case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
          uint32_t s;
          std::memcpy(&s, p, 4);
          out.push_back(s);
          break;
        }
        default:
          ADD_FAILURE() << "unexpected component type " << a.componentType;
      }
    }
  }
  return out;
}

struct Trs {
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Quaterniond r = Eigen::Quaterniond::Identity();
  Eigen::Vector3d s = Eigen::Vector3d::Ones();
  std::vector<double> weights;
};

// Samples `sampler` at time t (seconds): STEP or LINEAR (slerp for rotations), clamped at the ends.
std::vector<double> Sample(const tinygltf::Model& m, const tinygltf::AnimationSampler& s, double t, bool rotation) {
  const std::vector<double> times = AccessorValues(m, s.input);
  const std::vector<double> values = AccessorValues(m, s.output);
  const size_t n = times.size(), width = values.size() / n;
  auto key = [&](size_t i) { return std::vector<double>(values.begin() + i * width, values.begin() + (i + 1) * width); };
  if (t <= times.front()) return key(0);
  if (t >= times.back()) return key(n - 1);
  size_t i = 0;
  while (!(times[i] <= t && t < times[i + 1])) ++i;
  if (s.interpolation == "STEP") return key(i);
  EXPECT_EQ(s.interpolation, "LINEAR");
  const double u = (t - times[i]) / (times[i + 1] - times[i]);
  const std::vector<double> a = key(i), b = key(i + 1);
  if (rotation) {
    const Eigen::Quaterniond qa(a[3], a[0], a[1], a[2]), qb(b[3], b[0], b[1], b[2]);
    const Eigen::Quaterniond q = qa.slerp(u, qb);
    return {q.x(), q.y(), q.z(), q.w()};
  }
  std::vector<double> out(width);
  for (size_t k = 0; k < width; ++k) out[k] = (1 - u) * a[k] + u * b[k];
  return out;
}

class GltfScene {
 public:
  GltfScene(const tinygltf::Model& m, double t) : m_(m) {
    trs_.resize(m.nodes.size());
    parent_.assign(m.nodes.size(), -1);
    for (size_t i = 0; i < m.nodes.size(); ++i) {
      const tinygltf::Node& n = m.nodes[i];
      EXPECT_TRUE(n.matrix.empty());
      if (!n.translation.empty()) trs_[i].t = Eigen::Vector3d(n.translation[0], n.translation[1], n.translation[2]);
      if (!n.rotation.empty()) trs_[i].r = Eigen::Quaterniond(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]);
      if (!n.scale.empty()) trs_[i].s = Eigen::Vector3d(n.scale[0], n.scale[1], n.scale[2]);
      trs_[i].weights = n.weights;
      if (trs_[i].weights.empty() && n.mesh >= 0) trs_[i].weights = m.meshes[n.mesh].weights;
      for (int c : n.children) parent_.at(c) = int(i);
    }
    EXPECT_EQ(m.animations.size(), 1u);
    for (const tinygltf::Animation& a : m.animations) {
      for (const tinygltf::AnimationChannel& c : a.channels) {
        const std::vector<double> v = Sample(m, a.samplers.at(c.sampler), t, c.target_path == "rotation");
        Trs& x = trs_.at(c.target_node);
        if (c.target_path == "translation") x.t = Eigen::Vector3d(v[0], v[1], v[2]);
        else if (c.target_path == "rotation") x.r = Eigen::Quaterniond(v[3], v[0], v[1], v[2]);
        else if (c.target_path == "scale") x.s = Eigen::Vector3d(v[0], v[1], v[2]);
        else if (c.target_path == "weights") x.weights = v;
        else ADD_FAILURE() << "unknown target path " << c.target_path;
      }
    }
  }

  Eigen::Matrix4d Global(int node) const {
    const Trs& x = trs_.at(node);
    Eigen::Matrix4d local = Eigen::Matrix4d::Identity();
    local.topLeftCorner<3, 3>() = x.r.normalized().toRotationMatrix() * x.s.asDiagonal();
    local.topRightCorner<3, 1>() = x.t;
    return parent_[node] < 0 ? local : Eigen::Matrix4d(Global(parent_[node]) * local);
  }

  // Positions (m) of the mesh of `node`: morph targets, then skin (if any) or the node's global transform.
  Eigen::MatrixX3d MeshPositions(int node) const {
    const tinygltf::Node& n = m_.nodes.at(node);
    const tinygltf::Primitive& p = m_.meshes.at(n.mesh).primitives.at(0);
    const std::vector<double> pos = AccessorValues(m_, p.attributes.at("POSITION"));
    const int V = int(pos.size() / 3);
    Eigen::MatrixX3d x(V, 3);
    for (int v = 0; v < V; ++v) x.row(v) << pos[3 * v], pos[3 * v + 1], pos[3 * v + 2];
    const std::vector<double>& w = trs_.at(node).weights;
    EXPECT_EQ(w.size(), p.targets.size());
    for (size_t k = 0; k < p.targets.size(); ++k) {
      const std::vector<double> d = AccessorValues(m_, p.targets[k].at("POSITION"));
      for (int v = 0; v < V; ++v) x.row(v) += w[k] * Eigen::RowVector3d(d[3 * v], d[3 * v + 1], d[3 * v + 2]);
    }
    Eigen::MatrixX3d out(V, 3);
    if (n.skin < 0) {
      const Eigen::Matrix4d g = Global(node);
      for (int v = 0; v < V; ++v) out.row(v) = (g.topLeftCorner<3, 3>() * x.row(v).transpose() + g.topRightCorner<3, 1>()).transpose();
      return out;
    }
    // Skinned: the mesh node's own transform is ignored (glTF 2.0 §3.7.3).
    const tinygltf::Skin& skin = m_.skins.at(n.skin);
    const std::vector<double> ibm = AccessorValues(m_, skin.inverseBindMatrices);
    std::vector<Eigen::Matrix4d> joint_matrix(skin.joints.size());
    for (size_t j = 0; j < skin.joints.size(); ++j) {
      const Eigen::Matrix4d inv = Eigen::Map<const Eigen::Matrix4d>(&ibm[16 * j]);  // column-major
      joint_matrix[j] = Global(skin.joints[j]) * inv;
    }
    const std::vector<double> joints = AccessorValues(m_, p.attributes.at("JOINTS_0"));
    const std::vector<double> weights = AccessorValues(m_, p.attributes.at("WEIGHTS_0"));
    for (int v = 0; v < V; ++v) {
      Eigen::Matrix4d s = Eigen::Matrix4d::Zero();
      for (int i = 0; i < 4; ++i) s += weights[4 * v + i] * joint_matrix.at(size_t(joints[4 * v + i]));
      out.row(v) = (s.topLeftCorner<3, 3>() * x.row(v).transpose() + s.topRightCorner<3, 1>()).transpose();
    }
    return out;
  }

 private:
  const tinygltf::Model& m_;
  std::vector<Trs> trs_;
  std::vector<int> parent_;
};

int NodeNamed(const tinygltf::Model& m, const std::string& name) {
  for (size_t i = 0; i < m.nodes.size(); ++i)
    if (m.nodes[i].name == name) return int(i);
  ADD_FAILURE() << "no node " << name;
  return -1;
}

std::vector<double> KeyTimes(const tinygltf::Model& m) {
  return AccessorValues(m, m.animations.at(0).samplers.at(0).input);
}

// ---- Fixtures. ----

RigidPart Tetrahedron(const std::string& name, Joint joint, const Eigen::Vector3d& centre) {
  RigidPart p;
  p.name = name;
  p.joint = joint;
  p.mesh.vertices.resize(4, 3);
  p.mesh.vertices << 0, 0, 0, 8, 0, 0, 0, 8, 0, 0, 0, 8;
  p.mesh.vertices.rowwise() += centre.transpose();
  p.mesh.faces.resize(4, 3);
  p.mesh.faces << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  return p;
}

std::vector<RigidPart> TestParts(const Puppet& puppet) {
  return {Tetrahedron("teeth_upper", Joint::kHead, Eigen::Vector3d(0, -10, 50)),
          Tetrahedron("teeth_lower", Joint::kJaw, Eigen::Vector3d(0, -25, 48)),
          Tetrahedron("eye_left", Joint::kEyeLeft, puppet.joint_rest_positions[int(Joint::kEyeLeft)]),
          Tetrahedron("eye_right", Joint::kEyeRight, puppet.joint_rest_positions[int(Joint::kEyeRight)])};
}

// Frame 0 at rest (θ*, γ = 0), then random poses and strains.
SolveAnimation TestAnimation(const Puppet& puppet, int frames, uint64_t seed) {
  Random rng(seed);
  SolveAnimation a;
  a.fps = 60;
  a.first_frame = 1001;
  a.gamma = Eigen::MatrixXd::Zero(frames, puppet.num_strains());
  for (int f = 0; f < frames; ++f) {
    if (f == 0) {
      a.theta.push_back(MakePoseParameters(puppet.rest_jaw_controls, Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()));
      continue;
    }
    a.theta.push_back(testing::RandomTheta(&rng));
    a.gamma.row(f) = testing::RandomGamma(puppet.num_strains(), &rng).transpose();
  }
  return a;
}

double MaxRowDistance(const Eigen::MatrixX3d& a, const Eigen::MatrixX3d& b) {
  return (a - b).rowwise().norm().maxCoeff();
}

TEST(Gltf, ViewerSemanticsReproduceTheSolveAtEveryFrame) {
  const Puppet puppet = testing::MakeTestPuppet();
  const std::vector<RigidPart> parts = TestParts(puppet);
  const SolveAnimation anim = TestAnimation(puppet, 6, 11);
  const tinygltf::Model m = LoadGlb(SerializeGltf(puppet, parts, anim));
  const std::vector<double> times = KeyTimes(m);
  ASSERT_EQ(int(times.size()), anim.num_frames());
  const int skin = NodeNamed(m, "skin");
  double worst_skin = 0, worst_part = 0;
  for (int f = 0; f < anim.num_frames(); ++f) {
    EXPECT_NEAR(times[f], f / anim.fps, 1e-6);
    const GltfScene scene(m, times[f]);
    const Eigen::MatrixX3d expected = puppet.EvaluateMesh(anim.theta[f], anim.gamma.row(f).transpose());
    const Eigen::MatrixX3d got = scene.MeshPositions(skin) * 1000.0;  // m -> mm
    worst_skin = std::max(worst_skin, MaxRowDistance(got, expected));
    // The motion is large compared with the tolerance (the test is not vacuous).
    if (f > 0) {
      EXPECT_GT(MaxRowDistance(expected, puppet.neutral), 1.0);
    }
    for (const RigidPart& part : parts) {
      const Eigen::MatrixX3d part_expected = puppet.PartTransform(part, anim.theta[f]).Apply(part.mesh.vertices);
      const Eigen::MatrixX3d part_got = scene.MeshPositions(NodeNamed(m, "parts/" + part.name)) * 1000.0;
      worst_part = std::max(worst_part, MaxRowDistance(part_got, part_expected));
    }
  }
  EXPECT_LT(worst_skin, kFloatToleranceMm);
  EXPECT_LT(worst_part, kFloatToleranceMm);
  RecordProperty("worst_skin_error_mm", std::to_string(worst_skin));
  std::printf("max |glTF - sinew|: skin %.3g mm, rigid parts %.3g mm\n", worst_skin, worst_part);
}

TEST(Gltf, RestFrameIsTheNeutralAndWeightsAreZero) {
  const Puppet puppet = testing::MakeTestPuppet(40, 3, 2, 5);
  const SolveAnimation anim = TestAnimation(puppet, 2, 3);
  const Eigen::VectorXd w = GltfMorphWeights(puppet, anim.theta[0], anim.gamma.row(0).transpose());
  EXPECT_EQ(w.size(), kNumPoseFeatures + puppet.num_strains());
  EXPECT_EQ(w.lpNorm<Eigen::Infinity>(), 0.0);  // R(θ*) − R(θ*) and AE'(0, θ*) are exactly 0
  const tinygltf::Model m = LoadGlb(SerializeGltf(puppet, {}, anim));
  const GltfScene scene(m, 0.0);
  EXPECT_LT(MaxRowDistance(scene.MeshPositions(NodeNamed(m, "skin")) * 1000.0, puppet.neutral), kFloatToleranceMm);
}

TEST(Gltf, StructureNamesAndUnits) {
  const Puppet puppet = testing::MakeTestPuppet();
  const std::vector<RigidPart> parts = TestParts(puppet);
  const SolveAnimation anim = TestAnimation(puppet, 3, 4);
  const tinygltf::Model m = LoadGlb(SerializeGltf(puppet, parts, anim, GltfExportOptions(), {{"shot", "s1"}}));
  EXPECT_EQ(m.asset.version, "2.0");
  // The skin: joints head, jaw, eye_left, eye_right; head is the root, the others its children.
  ASSERT_EQ(m.skins.size(), 1u);
  const std::vector<std::string> joint_names = {"head", "jaw", "eye_left", "eye_right"};
  ASSERT_EQ(m.skins[0].joints.size(), 4u);
  for (int j = 0; j < 4; ++j) EXPECT_EQ(m.nodes[m.skins[0].joints[j]].name, joint_names[j]);
  const int head = NodeNamed(m, "head");
  for (const char* child : {"jaw", "eye_left", "eye_right"}) {
    const auto& c = m.nodes[head].children;
    EXPECT_NE(std::find(c.begin(), c.end(), NodeNamed(m, child)), c.end()) << child;
  }
  // Joint rest translations are the pivots in metres.
  const tinygltf::Node& jaw = m.nodes[NodeNamed(m, "jaw")];
  ASSERT_EQ(jaw.translation.size(), 3u);
  for (int a = 0; a < 3; ++a) EXPECT_DOUBLE_EQ(jaw.translation[a], puppet.joint_rest_positions[1][a] * 1e-3);
  // Rigid parts hang under their joints.
  const int teeth_lower = NodeNamed(m, "parts/teeth_lower");
  const auto& jc = jaw.children;
  EXPECT_NE(std::find(jc.begin(), jc.end(), teeth_lower), jc.end());
  // Morph targets: 30 correctives + S strains, names in extras.targetNames.
  const tinygltf::Mesh& mesh = m.meshes[m.nodes[NodeNamed(m, "skin")].mesh];
  const std::vector<std::string> names = GltfMorphTargetNames(puppet);
  ASSERT_EQ(names.size(), size_t(30 + puppet.num_strains()));
  EXPECT_EQ(names[0], "corrective/eye_left/R00");
  EXPECT_EQ(names[9], "corrective/eye_right/R00");
  EXPECT_EQ(names[21], "corrective/jaw/t0");
  EXPECT_EQ(names[29], "corrective/jaw/t2");
  EXPECT_EQ(names[30], "strain/" + puppet.muscles[0].name);
  ASSERT_EQ(mesh.primitives[0].targets.size(), names.size());
  const tinygltf::Value& tn = mesh.extras.Get("targetNames");
  ASSERT_TRUE(tn.IsArray());
  ASSERT_EQ(tn.ArrayLen(), names.size());
  for (size_t k = 0; k < names.size(); ++k) EXPECT_EQ(tn.Get(int(k)).Get<std::string>(), names[k]);
  // Positions in metres, with min/max as glTF requires.
  const tinygltf::Accessor& pos = m.accessors[mesh.primitives[0].attributes.at("POSITION")];
  ASSERT_EQ(pos.minValues.size(), 3u);
  EXPECT_NEAR(pos.maxValues[0], puppet.neutral.col(0).maxCoeff() * 1e-3, 1e-8);
  EXPECT_NEAR(pos.minValues[1], puppet.neutral.col(1).minCoeff() * 1e-3, 1e-8);
  for (const auto& target : mesh.primitives[0].targets) EXPECT_FALSE(m.accessors[target.at("POSITION")].maxValues.empty());
  // asset.extras.sinew: the solve's frame rate, first frame, channels and units.
  const tinygltf::Value& s = m.asset.extras.Get("sinew");
  ASSERT_TRUE(s.IsObject());
  EXPECT_EQ(s.Get("format").Get<std::string>(), "sinew.gltf");
  EXPECT_EQ(s.Get("units").Get<std::string>(), "m");
  EXPECT_DOUBLE_EQ(s.Get("fps").GetNumberAsDouble(), 60.0);
  EXPECT_EQ(s.Get("first_frame").GetNumberAsInt(), 1001);
  EXPECT_EQ(s.Get("frame_count").GetNumberAsInt(), 3);
  EXPECT_EQ(s.Get("provenance").Get("shot").Get<std::string>(), "s1");
  const std::vector<std::string> channels = SolveChannels(puppet);
  ASSERT_EQ(s.Get("channels").ArrayLen(), channels.size());
  for (size_t c = 0; c < channels.size(); ++c) EXPECT_EQ(s.Get("channels").Get(int(c)).Get<std::string>(), channels[c]);
  // One animation: jaw translation + rotation, eye rotations, skin weights.
  ASSERT_EQ(m.animations.size(), 1u);
  EXPECT_EQ(m.animations[0].name, "solve");
  EXPECT_EQ(m.animations[0].channels.size(), 5u);
  for (const auto& sampler : m.animations[0].samplers) EXPECT_EQ(sampler.interpolation, "LINEAR");
}

TEST(Gltf, StepHoldsEachFrameAndIsExactAtFrames) {
  const Puppet puppet = testing::MakeTestPuppet();
  const SolveAnimation anim = TestAnimation(puppet, 4, 8);
  GltfExportOptions options;
  options.interpolation = GltfInterpolationFromString("step");
  const tinygltf::Model m = LoadGlb(SerializeGltf(puppet, {}, anim, options));
  for (const auto& sampler : m.animations[0].samplers) EXPECT_EQ(sampler.interpolation, "STEP");
  const std::vector<double> times = KeyTimes(m);
  const int skin = NodeNamed(m, "skin");
  for (int f = 1; f < anim.num_frames(); ++f) {
    const Eigen::MatrixX3d expected = puppet.EvaluateMesh(anim.theta[f], anim.gamma.row(f).transpose());
    EXPECT_LT(MaxRowDistance(GltfScene(m, times[f]).MeshPositions(skin) * 1000.0, expected), kFloatToleranceMm);
    // Half a frame later the frame still holds.
    const double mid = 0.5 * (times[f] + (f + 1 < anim.num_frames() ? times[f + 1] : times[f] + 1.0 / anim.fps));
    EXPECT_LT(MaxRowDistance(GltfScene(m, mid).MeshPositions(skin) * 1000.0, expected), kFloatToleranceMm);
  }
  // LINEAR moves between frames.
  const tinygltf::Model linear = LoadGlb(SerializeGltf(puppet, {}, anim));
  const double mid = 0.5 * (times[1] + times[2]);
  const Eigen::MatrixX3d at1 = puppet.EvaluateMesh(anim.theta[1], anim.gamma.row(1).transpose());
  EXPECT_GT(MaxRowDistance(GltfScene(linear, mid).MeshPositions(skin) * 1000.0, at1), 0.1);
}

TEST(Gltf, WriteGltfWritesALoadableFile) {
  const Puppet puppet = testing::MakeTestPuppet();
  const SolveAnimation anim = TestAnimation(puppet, 2, 9);
  testing::TempDir dir;
  const std::string path = dir.File("shot.glb");
  WriteGltf(path, puppet, TestParts(puppet), anim);
  const std::string bytes = ReadFileToString(path);
  ASSERT_GT(bytes.size(), 12u);
  EXPECT_EQ(bytes.substr(0, 4), "glTF");  // GLB magic
  tinygltf::TinyGLTF loader;
  tinygltf::Model m;
  std::string err, warn;
  EXPECT_TRUE(loader.LoadBinaryFromFile(&m, &err, &warn, path)) << err;
  EXPECT_EQ(m.meshes.size(), 5u);  // skin + 4 parts
}

TEST(Gltf, SolveAnimationFromCurvesMatchesChannelsByName) {
  const Puppet puppet = testing::MakeTestPuppet();
  const int S = puppet.num_strains();
  std::vector<std::string> channels = SolveChannels(puppet);
  Random rng(2);
  Curves c;
  c.fps = 30;
  c.first_frame = 7;
  // Reversed order plus an unrelated channel.
  c.channels.assign(channels.rbegin(), channels.rend());
  c.channels.push_back("extra/thing");
  c.values.resize(3, c.channels.size());
  for (int i = 0; i < c.values.size(); ++i) c.values.data()[i] = rng.Normal();
  const SolveAnimation a = SolveAnimationFromCurves(puppet, c, "curves.json");
  EXPECT_EQ(a.fps, 30);
  EXPECT_EQ(a.first_frame, 7);
  ASSERT_EQ(a.num_frames(), 3);
  for (int f = 0; f < 3; ++f) {
    for (int s = 0; s < S; ++s) EXPECT_EQ(a.gamma(f, s), c.values(f, c.ChannelIndex(channels[s])));
    for (int k = 0; k < kNumPoseParameters; ++k) EXPECT_EQ(a.theta[f][k], c.values(f, c.ChannelIndex(channels[S + k])));
  }
  c.channels.erase(c.channels.begin());  // drop eye_right/pitch
  c.values = c.values.rightCols(c.channels.size()).eval();
  EXPECT_INPUT_ERROR(SolveAnimationFromCurves(puppet, c, "solve/curves.json"), "solve/curves.json: lacks channel eye_right/pitch");
}

TEST(Gltf, BadInputIsAnInputError) {
  const Puppet puppet = testing::MakeTestPuppet();
  const SolveAnimation good = TestAnimation(puppet, 2, 1);
  SolveAnimation a = good;
  a.gamma = Eigen::MatrixXd::Zero(2, puppet.num_strains() + 1);
  EXPECT_INPUT_ERROR(SerializeGltf(puppet, {}, a), "strains must be 2 x 7");
  a = good;
  a.theta.clear();
  a.gamma.resize(0, puppet.num_strains());
  EXPECT_INPUT_ERROR(SerializeGltf(puppet, {}, a), "no frames");
  a = good;
  a.fps = 0;
  EXPECT_INPUT_ERROR(SerializeGltf(puppet, {}, a), "fps");
  a = good;
  a.theta[1][0] = std::nan("");
  EXPECT_INPUT_ERROR(SerializeGltf(puppet, {}, a), "non-finite pose at frame 1002");
  std::vector<RigidPart> parts = TestParts(puppet);
  parts[1].name = parts[0].name;
  EXPECT_INPUT_ERROR(SerializeGltf(puppet, parts, good), "two rigid parts named 'teeth_upper'");
  parts = TestParts(puppet);
  parts[2].mesh.faces(0, 0) = 99;
  EXPECT_INPUT_ERROR(SerializeGltf(puppet, parts, good), "part 'eye_left': face 0");
  EXPECT_INPUT_ERROR(SerializeGltf(puppet, {}, good, GltfExportOptions(), Json::array()), "provenance");
  EXPECT_INPUT_ERROR(GltfInterpolationFromString("cubic"), "expected linear or step");
  GltfExportOptions o;
  o.animation_name = "";
  EXPECT_INPUT_ERROR(o.Check(), "animation_name");
}

}  // namespace
}  // namespace sinew
