// `sinew export --format gltf` end to end, and the exported .glb imported and evaluated in Blender
// (headless, scripts/blender_eval.py) against sinew's own solved meshes.
#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <cstdio>
#include <string>

#include "core/file.h"
#include "core/npy.h"
#include "core/random.h"
#include "export/curves.h"
#include "export/gltf.h"
#include "model/actor.h"
#include "model/dataset.h"
#include "model/puppet.h"
#include "solver/solve.h"
#include "tests/testing/test_puppet.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

using testing::RunCommand;
using testing::SinewBinary;
using testing::TempDir;

// Blender evaluates in float32 (≈ 1e-4 mm measured on a 3,000-vertex, 178-strain puppet); the
// issue's bound for "replays the solve" is 0.01 mm.
constexpr double kBlenderToleranceMm = 0.01;

struct ExportFixture {
  std::string puppet_dir, actor_dir, solve_dir;
  Puppet puppet;  // as read back from puppet_dir
  Actor actor;    // as read back from actor_dir
  Curves curves;
  SolveAnimation animation;
};

RigidPart Tetrahedron(const std::string& name, Joint joint, const Eigen::Vector3d& centre, bool eye) {
  RigidPart p;
  p.name = name;
  p.joint = joint;
  p.file = "parts/" + name + ".obj";
  p.is_eye = eye;
  p.mesh.vertices.resize(4, 3);
  p.mesh.vertices << 0, 0, 0, 8, 0, 0, 0, 8, 0, 0, 0, 8;
  p.mesh.vertices.rowwise() += centre.transpose();
  p.mesh.faces.resize(4, 3);
  p.mesh.faces << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  return p;
}

// A small puppet, an actor package holding its rigid parts, and a solve directory of random
// but plausible curves (frame 1001 at rest).
ExportFixture MakeFixture(const TempDir& dir, int frames) {
  ExportFixture x;
  x.puppet_dir = dir.File("puppet");
  x.actor_dir = dir.File("actor");
  x.solve_dir = dir.File("solve");
  Puppet p = testing::MakeTestPuppet(60, 4, 3, 21);
  // A manifold 10 x 6 grid as the skin (the actor's OBJ reader requires one).
  const int cols = 10, rows = 6;
  Random grid_rng(17);
  p.faces.resize(2 * (cols - 1) * (rows - 1), 3);
  for (int r = 0, f = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      p.neutral.row(r * cols + c) << -50 + 100.0 * c / (cols - 1), -60 + 100.0 * r / (rows - 1),
          60 + grid_rng.Uniform(-5, 5);
      if (r + 1 < rows && c + 1 < cols) {
        const int i = r * cols + c;
        p.faces.row(f++) << i, i + 1, i + cols;
        p.faces.row(f++) << i + 1, i + cols + 1, i + cols;
      }
    }
  }
  WritePuppet(x.puppet_dir, &p);
  x.puppet = ReadPuppet(x.puppet_dir);

  Actor a;
  a.name = "test_actor";
  a.neutral.vertices = x.puppet.neutral;
  a.neutral.faces = x.puppet.faces;
  a.face_mask = x.puppet.face_mask;
  a.joint_rest_positions = x.puppet.joint_rest_positions;
  a.jaw_controls = x.puppet.jaw_controls;
  for (int i = 0; i < 68; ++i) a.landmarks.push_back(i % x.puppet.num_vertices());
  a.parts = {Tetrahedron("teeth_upper", Joint::kHead, Eigen::Vector3d(0, -10, 50), false),
             Tetrahedron("teeth_lower", Joint::kJaw, Eigen::Vector3d(0, -25, 48), false),
             Tetrahedron("eye_left", Joint::kEyeLeft, x.puppet.joint_rest_positions[2], true),
             Tetrahedron("eye_right", Joint::kEyeRight, x.puppet.joint_rest_positions[3], true)};
  WriteActor(x.actor_dir, a);
  x.actor = ReadActor(x.actor_dir);

  Random rng(5);
  x.curves.fps = 60;
  x.curves.first_frame = 1001;
  x.curves.channels = SolveChannels(x.puppet);
  const int S = x.puppet.num_strains();
  x.curves.values = Eigen::MatrixXd::Zero(frames, x.curves.channels.size());
  x.curves.values.row(0).segment<3>(S) = x.puppet.rest_jaw_controls.transpose();
  for (int f = 1; f < frames; ++f) {
    x.curves.values.row(f).head(S) = testing::RandomGamma(S, &rng).transpose();
    x.curves.values.row(f).segment<kNumPoseParameters>(S) = testing::RandomTheta(&rng).transpose();
  }
  x.curves.provenance = {{"puppet_hash", x.puppet.content_hash}};
  MakeDirectories(x.solve_dir);
  WriteCurvesJson(JoinPath(x.solve_dir, "curves.json"), x.curves);
  x.animation = SolveAnimationFromCurves(x.puppet, x.curves, "curves.json");
  // sinew's own solved meshes, as `sinew solve --write-meshes` writes them.
  ClipMeshes meshes;
  meshes.num_frames = frames;
  meshes.num_vertices = x.puppet.num_vertices();
  meshes.data.resize(size_t(frames) * meshes.num_vertices * 3);
  for (int f = 0; f < frames; ++f)
    meshes.SetFrame(f, x.puppet.EvaluateMesh(x.animation.theta[f], x.animation.gamma.row(f).transpose()));
  WriteClipMeshes(JoinPath(x.solve_dir, "meshes.npy"), meshes);
  return x;
}

std::string ExportCommand(const ExportFixture& x,
                          const std::string& out,
                          const std::string& extra = "",
                          const std::string& format = "gltf") {
  return SinewBinary() + " export --puppet " + x.puppet_dir + " --solve " + x.solve_dir + " --actor " +
         x.actor_dir + " --format " + format + " --out " + out + " " + extra;
}

TEST(ExportCommand, WritesAGlbOfTheSolve) {
  TempDir dir;
  const ExportFixture x = MakeFixture(dir, 5);
  const std::string glb = dir.File("out/shot.glb");
  std::string out;
  ASSERT_EQ(RunCommand(ExportCommand(x, glb), &out), 0) << out;
  EXPECT_NE(out.find("5 frames"), std::string::npos) << out;
  tinygltf::TinyGLTF loader;
  tinygltf::Model m;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&m, &err, &warn, glb)) << err;
  EXPECT_EQ(m.skins.size(), 1u);
  EXPECT_EQ(m.meshes.size(), 1u + x.actor.parts.size());
  EXPECT_EQ(m.meshes[0].primitives[0].targets.size(), size_t(kNumPoseFeatures + x.puppet.num_strains()));
  EXPECT_EQ(m.accessors[m.animations.at(0).samplers.at(0).input].count, 5u);
  const tinygltf::Value& s = m.asset.extras.Get("sinew");
  EXPECT_EQ(s.Get("first_frame").GetNumberAsInt(), 1001);
  EXPECT_EQ(s.Get("puppet_hash").Get<std::string>(), x.puppet.content_hash);
  // The CLI writes what the library writes for the same inputs (same binary chunk).
  const std::string library = SerializeGltf(x.puppet, x.actor.parts, x.animation);
  tinygltf::Model lm;
  ASSERT_TRUE(loader.LoadBinaryFromMemory(&lm, &err, &warn, reinterpret_cast<const unsigned char*>(library.data()),
                                          static_cast<unsigned int>(library.size())))
      << err;
  EXPECT_TRUE(m.buffers.at(0).data == lm.buffers.at(0).data);
}

TEST(ExportCommand, BadInputExitsWithCode2) {
  TempDir dir;
  ExportFixture x = MakeFixture(dir, 3);
  std::string out;
  EXPECT_EQ(RunCommand(ExportCommand(x, dir.File("a.glb"), "", "fbx"), &out), 2);
  EXPECT_NE(out.find("--format: expected gltf"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(ExportCommand(x, dir.File("a.glb"), "--interpolation cubic"), &out), 2);
  EXPECT_NE(out.find("expected linear or step"), std::string::npos) << out;
  // Curves solved with another puppet.
  Curves other = x.curves;
  other.provenance["puppet_hash"] = "fnv1a64:0000000000000000";
  WriteCurvesJson(JoinPath(x.solve_dir, "curves.json"), other);
  EXPECT_EQ(RunCommand(ExportCommand(x, dir.File("a.glb")), &out), 2);
  EXPECT_NE(out.find("solved with another puppet"), std::string::npos) << out;
  EXPECT_FALSE(FileExists(dir.File("a.glb")));
  EXPECT_EQ(RunCommand(ExportCommand(x, dir.File("a.glb"), "--any-puppet"), &out), 0) << out;
  // A channel of the puppet missing from the curves.
  Curves missing = x.curves;
  missing.channels.pop_back();
  missing.values = missing.values.leftCols(missing.channels.size()).eval();
  WriteCurvesJson(JoinPath(x.solve_dir, "curves.json"), missing);
  EXPECT_EQ(RunCommand(ExportCommand(x, dir.File("b.glb")), &out), 2);
  EXPECT_NE(out.find("lacks channel eye_right/pitch"), std::string::npos) << out;
  EXPECT_FALSE(FileExists(dir.File("b.glb")));
}

Eigen::MatrixX3d FrameOf(const NpyArray& a, int frame, int vertices) {
  Eigen::MatrixX3d m(vertices, 3);
  for (int v = 0; v < vertices; ++v)
    for (int k = 0; k < 3; ++k) m(v, k) = a.At((int64_t(frame) * vertices + v) * 3 + k);
  return m;
}

TEST(BlenderRoundTrip, ImportedGlbReplaysTheSolvedMeshes) {
  if (RunCommand("command -v blender > /dev/null 2>&1") != 0) {
    GTEST_SKIP() << "blender is not on PATH (Debian: apt-get install blender python3-numpy; scripts/setup.sh)";
  }
  TempDir dir;
  const int F = 8;
  const ExportFixture x = MakeFixture(dir, F);
  const std::string glb = dir.File("shot.glb");
  std::string out;
  ASSERT_EQ(RunCommand(ExportCommand(x, glb), &out), 0) << out;
  const std::vector<int> frames = {1001, 1002, 1005, 1008};
  const std::string script = std::string(SINEW_SOURCE_ROOT) + "/scripts/blender_eval.py";
  const std::string result = dir.File("blender.npy");
  ASSERT_EQ(RunCommand("blender -b --factory-startup --python " + script + " -- " + glb + " 1001,1002,1005,1008 " +
                           result,
                       &out),
            0)
      << out;
  ASSERT_TRUE(FileExists(result)) << out;

  // Skin: vertex order survives the import (the basis shape is the neutral), then every frame
  // matches sinew's meshes.npy.
  const int N = x.puppet.num_vertices();
  const NpyArray rest = ReadNpy(dir.File("blender.rest.npy"));
  ASSERT_EQ(rest.shape, (std::vector<int64_t>{N, 3})) << out;
  EXPECT_LT((FrameOf(rest, 0, N) - x.puppet.neutral).rowwise().norm().maxCoeff(), 1e-3);
  const NpyArray skin = ReadNpy(result);
  ASSERT_EQ(skin.shape, (std::vector<int64_t>{int64_t(frames.size()), N, 3}));
  const ClipMeshes solved = ReadClipMeshes(JoinPath(x.solve_dir, "meshes.npy"), N, F);
  double worst = 0, worst_part = 0;
  for (size_t i = 0; i < frames.size(); ++i) {
    const int f = frames[i] - x.curves.first_frame;
    const Eigen::MatrixX3d expected = solved.Frame(f);
    worst = std::max(worst, (FrameOf(skin, int(i), N) - expected).rowwise().norm().maxCoeff());
    if (f > 0) {
      EXPECT_GT((expected - x.puppet.neutral).rowwise().norm().maxCoeff(), 1.0);  // it moves
    }
  }
  EXPECT_LE(worst, kBlenderToleranceMm);
  // Rigid parts follow their joints.
  for (const RigidPart& part : x.actor.parts) {
    const NpyArray p = ReadNpy(dir.File("blender." + part.name + ".npy"));
    const int V = int(part.mesh.vertices.rows());
    ASSERT_EQ(p.shape, (std::vector<int64_t>{int64_t(frames.size()), V, 3})) << part.name;
    for (size_t i = 0; i < frames.size(); ++i) {
      const int f = frames[i] - x.curves.first_frame;
      const Eigen::MatrixX3d expected =
          x.puppet.PartTransform(part, x.animation.theta[f]).Apply(part.mesh.vertices);
      worst_part = std::max(worst_part, (FrameOf(p, int(i), V) - expected).rowwise().norm().maxCoeff());
    }
  }
  EXPECT_LE(worst_part, kBlenderToleranceMm);
  std::printf("Blender vs sinew: skin max %.3g mm, rigid parts max %.3g mm (tolerance %.2g mm)\n", worst, worst_part,
              kBlenderToleranceMm);
}

}  // namespace
}  // namespace sinew
