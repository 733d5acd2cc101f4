// The ICT actor-character pair (issue 25): person 1 as the actor (its delivery imported), person 2
// with the stylised morph as the character. A small world (600 dataset frames, 120 held-out frames)
// so it runs in CI; skips without ../shared/data/ict.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>

#include "character/character_build.h"
#include "character/evaluate.h"
#include "core/file.h"
#include "model/training.h"
#include "synth/synth_character.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

namespace fs = std::filesystem;

std::string IctDir() {
  const std::string shared = testing::SharedDataDir();
  const std::string dir = shared.empty() ? "" : JoinPath(shared, "ict");
  return !dir.empty() && FileExists(JoinPath(dir, "generic_neutral_mesh.obj")) ? dir : "";
}

TEST(IctCharacter, BuildSharesTheAutoencodersAndBeatsDeformationTransfer) {
  if (IctDir().empty()) GTEST_SKIP() << "../shared/data/ict is not present";
  testing::TempDir tmp;
  synth::SynthCharacterOptions o;
  o.source = "ict";
  o.ict_dir = IctDir();
  o.out_dir = tmp.File("pair");
  o.frames = 600;
  o.holdout_frames = 120;
  const synth::SynthCharacterSummary s = synth::RunSynthCharacter(o);
  EXPECT_EQ(s.vertices, 14062);
  EXPECT_EQ(s.guides, 10);
  TrainOptions t;
  t.actor_dir = tmp.File("pair/actor");
  t.dataset_dir = tmp.File("pair/dataset");
  t.out_dir = tmp.File("puppet");
  t.autoencoder.epochs = 20;
  RunTrain(t);
  CharacterBuildOptions b;
  b.actor_dir = t.actor_dir;
  b.dataset_dir = t.dataset_dir;
  b.puppet_dir = t.out_dir;
  b.character_dir = tmp.File("pair/character");
  b.guides_dir = tmp.File("pair/guides");
  b.out_dir = tmp.File("build");
  const CharacterBuildSummary bs = RunCharacterBuild(b);
  EXPECT_EQ(bs.guides, 10);
  for (const auto& entry : fs::directory_iterator(t.out_dir)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("ae_", 0) != 0) continue;
    EXPECT_EQ(ReadFileToString(entry.path().string()), ReadFileToString(JoinPath(b.out_dir, "puppet", name))) << name;
  }
  CharacterEvalOptions e;
  e.actor_puppet_dir = t.out_dir;
  e.character_dir = b.out_dir;
  e.character_package = b.character_dir;
  e.holdout_dir = tmp.File("pair/holdout");
  e.max_frames = 30;
  e.actor_dir = b.actor_dir;
  e.guides_dir = b.guides_dir;
  const CharacterEvalSummary r = EvaluateCharacterTransfer(e);
  std::printf("ICT pair: sinew %.3f / %.3f mm, shape transfer %.3f / %.3f mm, deformation transfer %.3f / %.3f mm\n",
              r.sinew.mean_mm, r.sinew.max_mm, r.shape_transfer.mean_mm, r.shape_transfer.max_mm,
              r.deformation_transfer.mean_mm, r.deformation_transfer.max_mm);
  EXPECT_LT(r.sinew.mean_mm, r.deformation_transfer.mean_mm);
  EXPECT_LE(r.shape_transfer.mean_mm, 0.7 * r.deformation_transfer.mean_mm);
}

}  // namespace
}  // namespace sinew
