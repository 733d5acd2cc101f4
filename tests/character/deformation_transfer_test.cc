// Deformation transfer (Sumner & Popović 2004), the character baseline (issue 25).
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "character/deformation_transfer.h"
#include "synth/performance.h"
#include "synth/synth_face.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

const synth::SynthFace& Face() {
  static const synth::SynthFace face([] {
    synth::SynthFaceOptions o;
    o.vertices = 2000;
    o.seed = 5;
    return o;
  }());
  return face;
}

double MaxRowNorm(const Eigen::MatrixX3d& m) { return m.rowwise().norm().maxCoeff(); }

TEST(DeformationTransfer, IdenticalCharacterCopiesTheDeformation) {
  const synth::SynthFace& face = Face();
  const Eigen::MatrixX3d& rest = face.actor().neutral.vertices;
  const DeformationTransfer dt(rest, rest, face.actor().neutral.faces);
  for (const synth::FaceState& s : synth::GeneratePerformance(face, 4, 9)) {
    const Eigen::MatrixX3d deformed = face.Evaluate(s);
    EXPECT_LT(MaxRowNorm(dt.Transfer(deformed) - deformed), 1e-6);
  }
  EXPECT_LT(MaxRowNorm(dt.Transfer(rest) - rest), 1e-9);
}

TEST(DeformationTransfer, AffineCharacterGetsTheAffineDeformation) {
  const synth::SynthFace& face = Face();
  const Eigen::MatrixX3d& rest = face.actor().neutral.vertices;
  Eigen::Matrix3d L;
  L << 1.2, 0.1, 0.0, -0.05, 0.9, 0.1, 0.0, 0.2, 1.1;
  const Eigen::RowVector3d offset(3, -2, 5);
  const Eigen::MatrixX3d character = (rest * L.transpose()).rowwise() + offset;
  // A similarity G of the actor (rotation and uniform scale, so the scaled fourth vertex follows
  // it): its gradient is G on every triangle, and the character's deformed mesh is G applied to
  // the character's neutral (up to the anchored translation).
  const Eigen::Matrix3d G = 1.1 * Eigen::AngleAxisd(0.2, Eigen::Vector3d(1, 2, 0.5).normalized()).toRotationMatrix();
  const Eigen::MatrixX3d deformed = (rest * G.transpose()).rowwise() + Eigen::RowVector3d(1, 2, 3);
  const DeformationTransfer dt(rest, character, face.actor().neutral.faces);
  const Eigen::MatrixX3d out = dt.Transfer(deformed);
  const Eigen::MatrixX3d expected = character * G.transpose();
  const Eigen::RowVector3d shift = (out - expected).colwise().mean();
  EXPECT_LT(MaxRowNorm((out - expected).rowwise() - shift), 1e-6);
}

TEST(DeformationTransfer, BadInput) {
  const synth::SynthFace& face = Face();
  const Eigen::MatrixX3d& rest = face.actor().neutral.vertices;
  EXPECT_INPUT_ERROR(DeformationTransfer(rest, rest.topRows(10), face.actor().neutral.faces), "same topology");
  const DeformationTransfer dt(rest, rest, face.actor().neutral.faces);
  EXPECT_INPUT_ERROR(dt.Transfer(rest.topRows(5)), "expected");
}

}  // namespace
}  // namespace sinew
