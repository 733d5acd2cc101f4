// End to end: synthetic actor -> sinew train -> puppet, with held-out accuracy thresholds.
#include <gtest/gtest.h>

#include "core/file.h"
#include "core/json.h"
#include "model/puppet.h"
#include "model/training.h"
#include "synth/synth_actor.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

TEST(TrainEndToEnd, SyntheticActor) {
  testing::TempDir tmp;
  synth::SynthActorOptions so;
  so.out_dir = tmp.path();
  so.face.vertices = 2000;
  so.frames = 400;
  so.threads = 2;
  synth::RunSynthActor(so);
  TrainOptions o;
  o.actor_dir = JoinPath(tmp.path(), "actor");
  o.dataset_dir = JoinPath(tmp.path(), "dataset");
  o.out_dir = JoinPath(tmp.path(), "puppet");
  o.num_threads = 2;
  o.autoencoder.epochs = 60;
  const TrainSummary s = RunTrain(o);
  // Measured (2002 vertices, 178 curves, 16 clips / 400 frames, 2 held out, 60 AE epochs):
  // held-out mean vertex error lbs 0.27 mm, strain basis with measured strains 0.118 (0.096 with
  // 3 E solves at refinement weight 0.1, below; 0.117 with that and the 40 mm locality radius of
  // before), with refined strains 0.027 (0.033), full model E alone (χ jaw) 0.119 (0.098), with
  // AE' 0.18 (0.20);
  // incisor (χ) 0.006 mm. Each muscle's column keeps 99.5% of its energy within 40 mm of its
  // curve on average (smallest 88%).
  const StageReport* lbs = s.Find("lbs");
  const StageReport* strain = s.Find("strain_basis");
  const StageReport* linear = s.Find("full_model_linear");
  const StageReport* full = s.Find("full_model");
  const StageReport* rbf = s.Find("jaw_rbf");
  ASSERT_TRUE(lbs && strain && linear && full && rbf);
  EXPECT_LT(lbs->holdout.mean_mm(), 0.5);
  EXPECT_LT(strain->holdout.mean_mm(), 0.13);
  EXPECT_LT(strain->holdout.mean_mm(), 0.7 * lbs->holdout.mean_mm());
  EXPECT_LT(linear->holdout.mean_mm(), 0.22);
  EXPECT_LT(full->holdout.mean_mm(), 0.35);
  EXPECT_LT(rbf->holdout.mean_mm(), 0.1);
  const Puppet p = ReadPuppet(o.out_dir);
  EXPECT_EQ(p.num_strains(), 178);
  EXPECT_EQ(p.facs_shapes.cols(), 200);
  EXPECT_TRUE((p.EvaluateMesh(PoseParameters::Zero(), Eigen::VectorXd::Zero(178)).array() == p.neutral.array()).all());
  const Json report = ReadJson(JoinPath(o.out_dir, "train_report.json"));
  EXPECT_TRUE(report.contains("full_model_vs_linear"));
  // The locality penalty keeps each muscle on its own skin.
  const Json& locality = report["strain_basis"]["column_energy_within_40mm"];
  EXPECT_GT(locality["mean"].get<double>(), 0.98);
  EXPECT_GT(locality["min"].get<double>(), 0.8);

  // The strain fine-tuning (10 E solves, refinement weight 0.01) against 3 solves at 0.1: the
  // strains fitted to held-out meshes (what a solve can reach) fit better. (With the 80 mm
  // locality penalty the measured strains themselves fitted worse; without it they fit better
  // too: 0.109 against 0.116 mm.)
  TrainOptions light = o;
  light.out_dir = JoinPath(tmp.path(), "puppet_light");
  light.strain_alternations = 3;
  light.strain_refine_weight = 0.1;
  light.autoencoder.epochs = 1;
  const TrainSummary l = RunTrain(light);
  const double refined = s.Find("strain_basis_refined")->holdout.mean_mm();
  const double refined_light = l.Find("strain_basis_refined")->holdout.mean_mm();
  EXPECT_LT(refined, 0.03);
  EXPECT_LT(refined, 0.9 * refined_light);
}

}  // namespace
}  // namespace sinew
