// The synthetic actor–character pair (issue 25): the character is the same physics on morphed
// anatomy, with the actor's vertex topology.
#include <gtest/gtest.h>

#include "core/file.h"
#include "model/character_package.h"
#include "model/dataset.h"
#include "synth/performance.h"
#include "synth/synth_character.h"
#include "synth/synth_face.h"
#include "tests/testing/testing.h"

namespace sinew::synth {
namespace {

SynthFaceOptions SmallFace() {
  SynthFaceOptions o;
  o.vertices = 2000;
  o.seed = 11;
  return o;
}

TEST(CharacterMorph, IdentityIsExact) {
  const CharacterMorph m;
  const Eigen::Vector3d p(1.25, -3.5, 70.125);
  EXPECT_TRUE(m.IsIdentity());
  EXPECT_EQ(m.Apply(p), p);
  EXPECT_EQ(m.LocalScale(p), 1.0);
}

TEST(CharacterMorph, StylisedScalesEyesAndMouth) {
  CharacterMorph m = CharacterMorphPreset("stylised");
  m.eye_centre[0] = Eigen::Vector3d(32, 28, 60);
  m.eye_centre[1] = Eigen::Vector3d(-32, 28, 60);
  m.mouth_centre = Eigen::Vector3d(0, -35, 95);
  // About an eye centre the morph is a scaling by eye_scale (and the head width in x).
  const Eigen::Matrix3d J = m.Jacobian(m.eye_centre[0]);
  EXPECT_NEAR(J(1, 1), 1.3, 0.02);
  EXPECT_NEAR(J(0, 0), 1.3 * 1.06, 0.05);
  EXPECT_GT(m.Jacobian(m.mouth_centre)(0, 0), 1.25);
  // The chin moves down by the jaw length.
  EXPECT_NEAR(m.Apply(Eigen::Vector3d(0, -100, 80)).y(), -108, 1e-4);
  EXPECT_INPUT_ERROR(CharacterMorphPreset("huge"), "--morph");
}

TEST(SynthCharacter, IdentityMorphIsTheActor) {
  const SynthFace actor(SmallFace());
  SynthFaceOptions o = SmallFace();
  o.morph = CharacterMorph();
  const SynthFace same(o);
  const std::vector<FaceState> states = GeneratePerformance(actor, 6, 3);
  for (const FaceState& s : states) EXPECT_EQ((actor.Evaluate(s) - same.Evaluate(s)).norm(), 0.0);
}

TEST(SynthCharacter, SamePhysicsOnOtherAnatomy) {
  const SynthFace actor(SmallFace());
  SynthFaceOptions o = SmallFace();
  o.morph = CharacterMorphPreset("stylised");
  const SynthFace character(o);
  ASSERT_EQ(character.actor().num_vertices(), actor.actor().num_vertices());
  EXPECT_EQ(character.actor().neutral.faces, actor.actor().neutral.faces);
  const Eigen::MatrixX3d A0 = actor.Evaluate(actor.NeutralState());
  const Eigen::MatrixX3d C0 = character.Evaluate(character.NeutralState());
  EXPECT_EQ((C0 - character.actor().neutral.vertices).norm(), 0.0);
  EXPECT_GT((C0 - A0).rowwise().norm().maxCoeff(), 5.0);
  // The character's motion is its own: not the actor's displacements copied.
  FaceState smile = actor.NeutralState();
  smile.activation[actor.ActuatorIndex("zygomaticus_major_L")] = 0.8;
  smile.jaw = Eigen::Vector3d(0.5, 0, 0);
  const Eigen::MatrixX3d da = actor.Evaluate(smile) - A0, dc = character.Evaluate(smile) - C0;
  const double diff = (dc - da).rowwise().norm().mean(), size = da.rowwise().norm().mean();
  EXPECT_GT(diff, 0.05 * size);
  // The jaw turns about the character's own pivot: the lower teeth follow rigidly.
  EXPECT_GT((character.jaw_pivot() - actor.jaw_pivot()).norm(), 0.1);
  const Rigid3d J = character.JawTransform(smile.jaw);
  EXPECT_NEAR((J * character.jaw_pivot() - character.jaw_pivot()).norm(),
              (character.Pose(smile).jaw_transform.tail<3>()).norm(), 1e-9);
}

TEST(SynthCharacter, WritesThePair) {
  testing::TempDir tmp;
  SynthCharacterOptions o;
  o.out_dir = tmp.path();
  o.face = SmallFace();
  o.frames = 96;
  o.holdout_frames = 12;
  o.guides = 4;
  const SynthCharacterSummary s = RunSynthCharacter(o);
  EXPECT_EQ(s.guides, 4);
  const CharacterPackage c = ReadCharacter(tmp.File("character"));
  EXPECT_EQ(c.num_vertices(), s.vertices);
  EXPECT_EQ(c.landmarks.size(), 68u);
  EXPECT_EQ(c.MapIndex("mouth"), 1);
  EXPECT_NE(c.FindPart("teeth_lower"), nullptr);
  EXPECT_EQ(ReadGuides(tmp.File("guides"), s.vertices).size(), 4u);
  const ClipMeshes truth = ReadClipMeshes(tmp.File("holdout/character_meshes.npy"), s.vertices, 12);
  EXPECT_GT((truth.Frame(11) - c.neutral.vertices).rowwise().norm().maxCoeff(), 0.5);
  EXPECT_TRUE(FileExists(tmp.File("actor/actor.json")));
  EXPECT_TRUE(FileExists(tmp.File("holdout/poses.json")));
}

}  // namespace
}  // namespace sinew::synth
