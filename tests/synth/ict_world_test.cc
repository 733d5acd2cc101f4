// The real-face world on the ICT head (issue 23): invariants of its physics. Skips without
// ../shared/data/ict.
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include "core/file.h"
#include "core/json.h"
#include "model/head_delivery.h"
#include "synth/ict_world.h"
#include "tests/testing/testing.h"

namespace sinew::synth {
namespace {

std::string IctDir() {
  const std::string shared = testing::SharedDataDir();
  const std::string dir = shared.empty() ? "" : JoinPath(shared, "ict");
  return !dir.empty() && FileExists(JoinPath(dir, "generic_neutral_mesh.obj")) ? dir : "";
}

const IctWorld& World() {
  static const IctWorld* w = [] {
    IctWorldOptions o;
    o.ict_dir = IctDir();
    return new IctWorld(o);
  }();
  return *w;
}

#define SKIP_WITHOUT_ICT() \
  if (IctDir().empty()) GTEST_SKIP() << "../shared/data/ict is not present"

TEST(IctWorld, NeutralIsThePersonAndDiffersFromTheGenericHead) {
  SKIP_WITHOUT_ICT();
  const IctWorld& w = World();
  EXPECT_LT((w.Evaluate(w.Neutral()) - w.neutral_mesh().vertices).cwiseAbs().maxCoeff(), 1e-9);
  const ObjFile generic = ReadObjFile(JoinPath(IctDir(), "generic_neutral_mesh.obj"), 10.0);
  EXPECT_GT((w.neutral_mesh().vertices - generic.mesh.vertices).rowwise().norm().maxCoeff(), 5.0);
}

TEST(IctWorld, ShapesCombineNonlinearly) {
  SKIP_WITHOUT_ICT();
  const IctWorld& w = World();
  const Eigen::MatrixX3d rest = w.Evaluate(w.Neutral());
  IctState a = w.Neutral(), b = w.Neutral(), ab = w.Neutral(), half = w.Neutral();
  a.activation[w.Expression("mouthSmile_L")] = 1.0;
  b.activation[w.Expression("mouthStretch_L")] = 1.0;
  ab.activation = a.activation + b.activation;
  half.activation = 0.5 * a.activation;
  const Eigen::MatrixX3d da = w.Evaluate(a) - rest, db = w.Evaluate(b) - rest, dab = w.Evaluate(ab) - rest;
  const Eigen::MatrixX3d dhalf = w.Evaluate(half) - rest;
  // Not additive (tissue limit, bulge) and not linear in the activation (saturation).
  const double additive = (dab - da - db).rowwise().norm().maxCoeff();
  const double linear = (dhalf - 0.5 * da).rowwise().norm().maxCoeff();
  std::printf("non-additivity %.2f mm, non-linearity %.2f mm\n", additive, linear);
  EXPECT_GT(additive, 0.5);
  EXPECT_GT(linear, 0.5);
  // The tissue limit: ten mouth shapes at once move the skin far less than their single
  // displacements add up to where they overlap.
  IctState all = w.Neutral();
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(rest.rows());
  for (const char* name : {"mouthSmile_L", "mouthStretch_L", "mouthUpperUp_L", "mouthLowerDown_L", "mouthDimple_L",
                           "mouthPress_L", "mouthFrown_L", "cheekSquint_L", "mouthLeft", "mouthShrugUpper"}) {
    IctState one = w.Neutral();
    one.activation[w.Expression(name)] = 1.0;
    all.activation[w.Expression(name)] = 1.0;
    sum += (w.Evaluate(one) - rest).rowwise().norm();
  }
  const Eigen::VectorXd combined = (w.Evaluate(all) - rest).rowwise().norm();
  int v_max = 0;
  sum.maxCoeff(&v_max);
  std::printf("where single shapes add up to %.1f mm, the ten together move %.1f mm\n", sum[v_max], combined[v_max]);
  EXPECT_GT(sum[v_max], 10.0);
  EXPECT_LT(combined[v_max], 0.7 * sum[v_max]);
}

TEST(IctWorld, JawIsRigidWithTheCondylesSlidingAndTheEyesTurn) {
  SKIP_WITHOUT_ICT();
  const IctWorld& w = World();
  const Eigen::MatrixX3d rest = w.Evaluate(w.Neutral());
  for (double open : {0.1, 0.3, 0.5}) {
    IctState s = w.Neutral();
    s.jaw[0] = open;
    const Eigen::MatrixX3d V = w.Evaluate(s);
    const Rigid3d J = w.JawTransform(s.jaw);
    // The lower teeth ride the jaw exactly.
    double worst = 0;
    for (int v = 19247; v <= 21450; ++v)
      worst = std::max(worst, (V.row(v).transpose() - J * Eigen::Vector3d(rest.row(v).transpose())).norm());
    EXPECT_LT(worst, 1e-9) << open;
    // The upper teeth stay.
    EXPECT_LT((V.middleRows(17039, 2208) - rest.middleRows(17039, 2208)).cwiseAbs().maxCoeff(), 1e-12);
    // The hinge itself moves only by the condyle slide: none at small openings, forward beyond.
    const double slide = (J * w.hinge_point() - w.hinge_point()).norm();
    if (open <= 0.1) {
      EXPECT_LT(slide, 1e-9);
    }
    if (open >= 0.5) {
      EXPECT_GT(slide, 1.0);
    }
  }
  IctState s = w.Neutral();
  s.eye_left = Eigen::Vector2d(0.3, 0.1);
  const Eigen::MatrixX3d V = w.Evaluate(s);
  const Hinge h = FitHinge(rest.middleRows(21451, 1570), V.middleRows(21451, 1570), Eigen::Vector3d::Zero());
  EXPECT_NEAR(h.angle, Eigen::AngleAxisd(w.EyeRotation(s.eye_left)).angle(), 1e-9);
  EXPECT_LT(h.rms_mm, 1e-9);
  // The lids follow: the upper lid moves with the gaze.
  EXPECT_GT((V.topRows(14062) - rest.topRows(14062)).rowwise().norm().maxCoeff(), 0.5);
}

TEST(IctWorld, LipsDoNotCross) {
  SKIP_WITHOUT_ICT();
  const IctWorld& w = World();
  IctState s = w.Neutral();
  s.activation[w.Expression("mouthRollLower")] = 1.0;
  s.activation[w.Expression("mouthShrugLower")] = 1.0;
  s.activation[w.Expression("mouthPress_L")] = 1.0;
  s.activation[w.Expression("mouthPress_R")] = 1.0;
  const Eigen::MatrixX3d V = w.Evaluate(s);
  // Landmarks 62 (inner upper lip) and 66 (inner lower lip): the lower one stays below.
  const Json indices = ReadJson(JoinPath(IctDir(), "vertex_indices.json"));
  const std::vector<int> lm = indices["idx_to_landmark_verts"].get<std::vector<int>>();
  EXPECT_LE(V(lm[66], 1), V(lm[62], 1) + 1e-9);
}

TEST(IctWorld, DatasetAndPerformanceAreDeterministic) {
  SKIP_WITHOUT_ICT();
  const IctWorld& w = World();
  const std::vector<IctClip> a = GenerateIctDataset(w, 600, 3), b = GenerateIctDataset(w, 600, 3);
  ASSERT_EQ(a.size(), b.size());
  int frames = 0;
  for (size_t c = 0; c < a.size(); ++c) {
    ASSERT_EQ(a[c].frames.size(), b[c].frames.size());
    frames += int(a[c].frames.size());
    for (size_t f = 0; f < a[c].frames.size(); ++f)
      EXPECT_EQ(a[c].frames[f].activation, b[c].frames[f].activation);
  }
  EXPECT_EQ(frames, 600);
  EXPECT_EQ(a.front().kind, "rom");
  const std::vector<IctState> p = GenerateIctPerformance(w, 120, 5);
  EXPECT_EQ(p.size(), 120u);
  EXPECT_EQ(GenerateIctPerformance(w, 120, 5)[60].activation, p[60].activation);
}

}  // namespace
}  // namespace sinew::synth
