// sinew character build, transfer and their accuracy on the synthetic pair (issue 25).
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "character/character_build.h"
#include "character/evaluate.h"
#include "character/rbf_warp.h"
#include "character/transfer.h"
#include "core/file.h"
#include "core/mesh.h"
#include "core/random.h"
#include "export/curves.h"
#include "model/training.h"
#include "solver/solve.h"
#include "synth/synth_character.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

namespace fs = std::filesystem;

// One small pair for the whole file: the actor, its puppet, character builds with and without
// guides.
// The pair is built once per test binary and kept under SINEW_TEST_TMP, keyed by the binary's
// size and time, so CTest's one process per test reuses it (it takes about 35 s) and a rebuilt
// binary builds it again. Not a test's TempDir, which is named after the test that first uses it.
struct Pair {
  std::string root, dir, puppet, build, build_no_guides;
  Pair() {
    struct stat st {};
    SINEW_CHECK(::stat("/proc/self/exe", &st) == 0);
    const char* base = std::getenv("SINEW_TEST_TMP");
    root = std::string(base ? base : fs::temp_directory_path().string()) + "/CharacterPair-" +
           std::to_string(st.st_size) + "-" + std::to_string(st.st_mtime);
    dir = JoinPath(root, "pair");
    puppet = JoinPath(root, "puppet");
    build = JoinPath(root, "build");
    build_no_guides = JoinPath(root, "build_no_guides");
    if (FileExists(JoinPath(root, "complete"))) return;
    const std::string staging = root + ".staging-" + std::to_string(::getpid());
    fs::remove_all(staging);
    MakeDirectories(staging);
    synth::SynthCharacterOptions o;
    o.out_dir = JoinPath(staging, "pair");
    o.face.vertices = 2000;
    o.face.seed = 3;
    o.frames = 600;
    o.holdout_frames = 240;
    synth::RunSynthCharacter(o);
    TrainOptions t;
    t.actor_dir = JoinPath(o.out_dir, "actor");
    t.dataset_dir = JoinPath(o.out_dir, "dataset");
    t.out_dir = JoinPath(staging, "puppet");
    t.autoencoder.epochs = 20;
    RunTrain(t);
    RunCharacterBuild(Options(JoinPath(staging, "pair"), t.out_dir, JoinPath(staging, "build"), true));
    RunCharacterBuild(Options(JoinPath(staging, "pair"), t.out_dir, JoinPath(staging, "build_no_guides"), false));
    WriteFileAtomic(JoinPath(staging, "complete"), "");
    std::error_code ec;
    fs::rename(staging, root, ec);  // another process may have finished first: its pair is the same
    if (ec) fs::remove_all(staging);
  }
  static CharacterBuildOptions Options(const std::string& pair, const std::string& puppet, const std::string& out,
                                       bool guides) {
    CharacterBuildOptions b;
    b.actor_dir = JoinPath(pair, "actor");
    b.dataset_dir = JoinPath(pair, "dataset");
    b.puppet_dir = puppet;
    b.character_dir = JoinPath(pair, "character");
    b.guides_dir = guides ? JoinPath(pair, "guides") : "";
    b.out_dir = out;
    return b;
  }
  CharacterBuildOptions Options(const std::string& out, bool guides) const { return Options(dir, puppet, out, guides); }
  CharacterEvalSummary Evaluate(const std::string& b) const {
    CharacterEvalOptions e;
    e.actor_puppet_dir = puppet;
    e.character_dir = b;
    e.character_package = JoinPath(dir, "character");
    e.holdout_dir = JoinPath(dir, "holdout");
    e.max_frames = 60;
    return EvaluateCharacterTransfer(e);
  }
};

const Pair& ThePair() {
  static const Pair pair;
  return pair;
}

TEST(RbfWarp, ThroughItsCentresAndExactOnAffineMaps) {
  Random rng(4);
  Eigen::MatrixX3d p(40, 3), q(40, 3);
  for (int i = 0; i < 40; ++i) {
    p.row(i) << rng.Uniform(-50, 50), rng.Uniform(-50, 50), rng.Uniform(-50, 50);
    q.row(i) = p.row(i) + Eigen::RowVector3d(rng.Uniform(-5, 5), rng.Uniform(-5, 5), rng.Uniform(-5, 5));
  }
  const RbfWarp warp(p, q);
  for (int i = 0; i < 40; ++i) EXPECT_LT((warp.Apply(p.row(i).transpose()) - q.row(i).transpose()).norm(), 1e-8);
  Eigen::Matrix3d A;
  A << 1.2, 0.1, 0, 0, 0.9, 0.2, 0.1, 0, 1.1;
  const RbfWarp affine(p, (p * A.transpose()).rowwise() + Eigen::RowVector3d(1, 2, 3));
  const Eigen::Vector3d x(7, -20, 33);
  EXPECT_LT((affine.Apply(x) - (A * x + Eigen::Vector3d(1, 2, 3))).norm(), 1e-8);
  EXPECT_LT((affine.Jacobian(x) - A).norm(), 1e-8);
  EXPECT_INPUT_ERROR(RbfWarp(p.topRows(3), q.topRows(3)), "at least 4");
}

TEST(ShapeTransfer, IdenticalCharacterGetsTheActorsScans) {
  const Pair& pair = ThePair();
  const Actor actor = ReadActor(JoinPath(pair.dir, "actor"));
  const Puppet puppet = ReadPuppet(pair.puppet);
  CharacterPackage same;
  same.neutral = actor.neutral;
  same.landmarks = actor.landmarks;
  same.parts = actor.parts;
  const ClipMeshes meshes = ReadClipMeshes(JoinPath(pair.dir, "holdout/actor_meshes.npy"), actor.num_vertices());
  const PoseTrack poses = ReadPoses(JoinPath(pair.dir, "holdout/poses.json"));
  const ShapeTransfer transfer(ShapeTransferOptions(), actor, puppet, same, {}, "same");
  EXPECT_LT((transfer.character_joints()[int(Joint::kJaw)] - actor.joint_rest_positions[int(Joint::kJaw)]).norm(), 1e-6);
  for (int f = 0; f < meshes.num_frames; f += 10) {
    EXPECT_LT((transfer.Transfer(meshes.Frame(f), poses.frames[f]) - meshes.Frame(f)).rowwise().norm().maxCoeff(), 1e-6);
  }
}

TEST(CharacterBuild, AutoencodersAreTheActorsByteForByte) {
  const Pair& pair = ThePair();
  int files = 0;
  for (const auto& entry : fs::directory_iterator(pair.puppet)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("ae_", 0) != 0) continue;
    ++files;
    EXPECT_EQ(ReadFileToString(entry.path().string()), ReadFileToString(JoinPath(pair.build, "puppet", name))) << name;
  }
  EXPECT_GE(files, 4);
  const Puppet character = ReadPuppet(JoinPath(pair.build, "puppet"));
  EXPECT_FALSE(character.ae_lower.empty());
}

TEST(CharacterBuild, BeatsDeformationTransferOnHeldOutFrames) {
  const CharacterEvalSummary e = ThePair().Evaluate(ThePair().build);
  EXPECT_EQ(e.frames, 60);
  std::printf("sinew %.3f / %.3f mm, deformation transfer %.3f / %.3f mm (mean / max)\n", e.sinew.mean_mm,
              e.sinew.max_mm, e.deformation_transfer.mean_mm, e.deformation_transfer.max_mm);
  EXPECT_LE(e.sinew.mean_mm, 0.7 * e.deformation_transfer.mean_mm);
  EXPECT_LT(e.sinew.max_mm, e.deformation_transfer.max_mm);
}

TEST(CharacterBuild, GuideShapesLowerTheMouthError) {
  const CharacterEvalSummary with = ThePair().Evaluate(ThePair().build);
  const CharacterEvalSummary without = ThePair().Evaluate(ThePair().build_no_guides);
  std::printf("mouth mean with guides %.3f mm, without %.3f mm\n", with.sinew.mouth_mean_mm,
              without.sinew.mouth_mean_mm);
  EXPECT_LT(with.sinew.mouth_mean_mm, 0.9 * without.sinew.mouth_mean_mm);
}

TEST(CharacterBuild, BadInput) {
  const Pair& pair = ThePair();
  testing::TempDir tmp;
  // Landmarks that imply a bigger mesh than the character's.
  const std::string character = tmp.File("character");
  fs::copy(JoinPath(pair.dir, "character"), character, fs::copy_options::recursive);
  {
    Json j = ReadJsonFormat(JoinPath(character, "character.json"), "sinew.character", 1);
    j["landmarks"][30] = 999999;
    WriteJson(JoinPath(character, "character.json"), j);
  }
  CharacterBuildOptions o = pair.Options(tmp.File("out"), true);
  o.character_dir = character;
  EXPECT_INPUT_ERROR(RunCharacterBuild(o), "landmarks[30]");
  // A character mesh with fewer vertices than the actor's topology (its landmarks in range).
  const std::string small = tmp.File("small");
  fs::copy(JoinPath(pair.dir, "character"), small, fs::copy_options::recursive);
  {
    fs::copy_file(JoinPath(small, "parts/teeth_upper.obj"), JoinPath(small, "neutral.obj"),
                  fs::copy_options::overwrite_existing);
    const int nv = int(ReadMesh(JoinPath(small, "neutral.obj")).vertices.rows());
    Json j = ReadJsonFormat(JoinPath(small, "character.json"), "sinew.character", 1);
    j["vertex_count"] = nv;
    for (int k = 0; k < 68; ++k) j["landmarks"][k] = k % nv;
    j.erase("weight_maps");
    WriteJson(JoinPath(small, "character.json"), j);
  }
  o = pair.Options(tmp.File("out"), true);
  o.character_dir = small;
  EXPECT_INPUT_ERROR(RunCharacterBuild(o), "topology \"actor\" needs the actor's");
  // A guide without its character partner.
  const std::string guides = tmp.File("guides");
  fs::copy(JoinPath(pair.dir, "guides"), guides, fs::copy_options::recursive);
  fs::remove(JoinPath(guides, "smile_character.obj"));
  o = pair.Options(tmp.File("out"), true);
  o.guides_dir = guides;
  EXPECT_INPUT_ERROR(RunCharacterBuild(o), "missing character partner of guide 'smile'");
  // A character far outside the actor's proportions.
  synth::SynthCharacterOptions x;
  x.out_dir = tmp.File("extreme");
  x.face.vertices = 2000;
  x.face.seed = 3;
  x.frames = 48;
  x.holdout_frames = 2;
  x.guides = 0;
  x.morph = synth::CharacterMorphPreset("extreme");
  synth::RunSynthCharacter(x);
  o = pair.Options(tmp.File("out"), false);
  o.character_dir = JoinPath(x.out_dir, "character");
  EXPECT_INPUT_ERROR(RunCharacterBuild(o), "far outside the actor's proportions");
  EXPECT_FALSE(FileExists(tmp.File("out")));
  // The CLI: exit code 2, nothing written.
  std::string output;
  const int rc = testing::RunCommand(testing::SinewBinary() + " character build --actor " + o.actor_dir +
                                         " --dataset " + o.dataset_dir + " --puppet " + o.puppet_dir +
                                         " --character " + o.character_dir + " --out " + tmp.File("cli_out"),
                                     &output);
  EXPECT_EQ(rc, 2) << output;
  EXPECT_NE(output.find("far outside"), std::string::npos) << output;
  EXPECT_FALSE(FileExists(tmp.File("cli_out")));
}

TEST(Transfer, CurvesDriveTheCharacter) {
  const Pair& pair = ThePair();
  testing::TempDir tmp;
  const Puppet actor = ReadPuppet(pair.puppet);
  const Puppet character = ReadPuppet(JoinPath(pair.build, "puppet"));
  // Curves of a few frames in the actor's channels.
  Curves curves;
  curves.channels = SolveChannels(actor);
  curves.values = Eigen::MatrixXd::Zero(5, curves.channels.size());
  Random rng(2);
  for (int f = 0; f < 5; ++f) {
    for (int s = 0; s < actor.num_strains(); ++s) {
      curves.values(f, s) = 0.5 * rng.Uniform(actor.training_ranges.strain_min[s], actor.training_ranges.strain_max[s]);
    }
    curves.values(f, actor.num_strains()) = 0.1 * f;  // jaw open
  }
  WriteCurvesJson(tmp.File("curves.json"), curves);
  TransferOptions o;
  o.character_dir = pair.build;
  o.curves_path = tmp.File("curves.json");
  o.out_dir = tmp.File("out");
  o.obj_every = 2;
  const TransferSummary s = RunTransfer(o);
  EXPECT_EQ(s.frames, 5);
  const ClipMeshes meshes = ReadClipMeshes(tmp.File("out/meshes.npy"), character.num_vertices(), 5);
  const SolveAnimation anim = SolveAnimationFromCurves(character, curves, "curves");
  for (int f = 0; f < 5; ++f) {
    const Eigen::MatrixX3d ref = character.EvaluateMesh(anim.theta[f], anim.gamma.row(f).transpose(), nullptr,
                                                        character.strain_mapping);
    EXPECT_LT((meshes.Frame(f) - ref).rowwise().norm().maxCoeff(), 1e-3);
  }
  EXPECT_TRUE(FileExists(tmp.File("out/animation.glb")));
  EXPECT_TRUE(FileExists(tmp.File("out/meshes/000004.obj")));
  EXPECT_TRUE(FileExists(tmp.File("out/curves.json")));
  o.curves_path = tmp.File("missing.json");
  o.out_dir = tmp.File("out2");
  EXPECT_INPUT_ERROR(RunTransfer(o), "missing.json");
}

}  // namespace
}  // namespace sinew
