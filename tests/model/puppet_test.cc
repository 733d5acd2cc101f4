#include "model/puppet.h"

#include <gtest/gtest.h>

#include <fstream>

#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "core/random.h"
#include "tests/testing/test_puppet.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

using testing::MakeTestPuppet;
using testing::RandomGamma;
using testing::RandomTheta;

TEST(Puppet, NeutralAtRestIsExact) {
  const Puppet p = MakeTestPuppet();
  // χ(0) of this RBF is far from 0; the rest shift makes the rest pose exact anyway.
  Eigen::Matrix<double, 6, 1> chi0;
  p.jaw_rbf.Evaluate(p.rest_jaw_controls.data(), chi0.data());
  EXPECT_GT(chi0.norm(), 0.1);
  const PoseParameters rest = MakePoseParameters(p.rest_jaw_controls, Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero());
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(p.num_strains());
  const Eigen::MatrixX3d V = p.EvaluateMesh(rest, zero);
  EXPECT_TRUE((V.array() == p.neutral.array()).all());
  const PuppetRows rows = p.Rows({3, 7, 11});
  const Eigen::VectorXd x = p.Evaluate(rows, rest, zero);
  EXPECT_TRUE((x.array() == rows.neutral.array()).all());
  EXPECT_TRUE((p.Evaluate(rows, rest, zero, nullptr, StrainMapping::kLinear).array() == rows.neutral.array()).all());
}

TEST(Puppet, LbsAtRestIsIdentity) {
  const Puppet p = MakeTestPuppet();
  const PoseParameters rest = PoseParameters::Zero();
  const std::vector<Rigid3d> t = p.JointTransforms(rest);
  ASSERT_EQ(t.size(), 4u);
  for (const Rigid3d& r : t) {
    EXPECT_TRUE((r.rotation.array() == Eigen::Matrix3d::Identity().array()).all());
    EXPECT_TRUE((r.translation.array() == 0.0).all());
  }
  EXPECT_TRUE((p.EvaluatePose(rest).features.array() == IdentityPoseFeatures().array()).all());
}

TEST(Puppet, ProjectStrainsOfZeroIsZeroForEveryPose) {
  const Puppet p = MakeTestPuppet();
  Random rng(5);
  for (int k = 0; k < 50; ++k) {
    const Eigen::VectorXd g = p.ProjectStrains(Eigen::VectorXd::Zero(p.num_strains()), RandomTheta(&rng));
    EXPECT_EQ(g.norm(), 0.0);
  }
}

TEST(Puppet, ProjectStrainsScattersPartitions) {
  const Puppet p = MakeTestPuppet();
  Random rng(6);
  const PoseParameters th = RandomTheta(&rng);
  const Eigen::VectorXd g = RandomGamma(p.num_strains(), &rng);
  const Eigen::VectorXd out = p.ProjectStrains(g, th);
  const std::vector<int> lower = p.PartitionIndices(MuscleRegion::kLower);
  Eigen::VectorXd gl(lower.size());
  for (size_t i = 0; i < lower.size(); ++i) gl[i] = g[lower[i]];
  const Eigen::VectorXd pl = p.ae_lower.Project(gl, th.head<3>());
  for (size_t i = 0; i < lower.size(); ++i) EXPECT_EQ(out[lower[i]], pl[i]);
}

TEST(Puppet, JacobiansMatchFiniteDifferences) {
  const Puppet p = MakeTestPuppet();
  Random rng(7);
  const PuppetRows rows = p.Rows({0, 3, 5, 10, 15, 29});
  for (int trial = 0; trial < 4; ++trial) {
    for (StrainMapping mapping : {StrainMapping::kAutoencoder, StrainMapping::kLinear}) {
      const PoseParameters th = RandomTheta(&rng);
      const Eigen::VectorXd g = RandomGamma(p.num_strains(), &rng);
      PuppetJacobians J;
      const Eigen::VectorXd x = p.Evaluate(rows, th, g, &J, mapping);
      const double h = 1e-6;
      for (int k = 0; k < kNumPoseParameters; ++k) {
        PoseParameters a = th, b = th;
        a[k] += h;
        b[k] -= h;
        const Eigen::VectorXd fd = (p.Evaluate(rows, a, g, nullptr, mapping) - p.Evaluate(rows, b, g, nullptr, mapping)) / (2 * h);
        EXPECT_LT((fd - J.d_theta.col(k)).norm(), 1e-5 * (1 + fd.norm())) << "theta " << k;
      }
      for (int k = 0; k < p.num_strains(); ++k) {
        Eigen::VectorXd a = g, b = g;
        a[k] += h;
        b[k] -= h;
        const Eigen::VectorXd fd = (p.Evaluate(rows, th, a, nullptr, mapping) - p.Evaluate(rows, th, b, nullptr, mapping)) / (2 * h);
        EXPECT_LT((fd - J.d_gamma.col(k)).norm(), 1e-5 * (1 + fd.norm())) << "gamma " << k;
      }
    }
  }
}

TEST(Puppet, ProjectStrainsJacobiansMatchFiniteDifferences) {
  const Puppet p = MakeTestPuppet();
  Random rng(8);
  const PoseParameters th = RandomTheta(&rng);
  const Eigen::VectorXd g = RandomGamma(p.num_strains(), &rng);
  Eigen::MatrixXd Jg, Jt;
  p.ProjectStrains(g, th, &Jg, &Jt);
  const double h = 1e-6;
  for (int k = 0; k < kNumPoseParameters; ++k) {
    PoseParameters a = th, b = th;
    a[k] += h;
    b[k] -= h;
    const Eigen::VectorXd fd = (p.ProjectStrains(g, a) - p.ProjectStrains(g, b)) / (2 * h);
    EXPECT_LT((fd - Jt.col(k)).norm(), 1e-6 * (1 + fd.norm()));
  }
  for (int k = 0; k < p.num_strains(); ++k) {
    Eigen::VectorXd a = g, b = g;
    a[k] += h;
    b[k] -= h;
    const Eigen::VectorXd fd = (p.ProjectStrains(a, th) - p.ProjectStrains(b, th)) / (2 * h);
    EXPECT_LT((fd - Jg.col(k)).norm(), 1e-6 * (1 + fd.norm()));
  }
}

TEST(Puppet, ProjectStrainsVjpIsTheTransposedJacobian) {
  const Puppet p = MakeTestPuppet();
  Random rng(23);
  for (int trial = 0; trial < 3; ++trial) {
    const PoseParameters th = RandomTheta(&rng);
    const Eigen::VectorXd g = RandomGamma(p.num_strains(), &rng);
    const Eigen::VectorXd v = RandomGamma(p.num_strains(), &rng);
    Eigen::MatrixXd Jg;
    p.ProjectStrains(g, th, &Jg);
    const Eigen::VectorXd expected = Jg.transpose() * v;
    EXPECT_LT((p.ProjectStrainsVjp(g, th, v) - expected).norm(), 1e-12 * (1 + expected.norm()));
  }
}

TEST(Puppet, FullMeshMatchesSubsetAndJacobianRows) {
  const Puppet p = MakeTestPuppet();
  Random rng(9);
  const PoseParameters th = RandomTheta(&rng);
  const Eigen::VectorXd g = RandomGamma(p.num_strains(), &rng);
  PuppetJacobians Jf, Js;
  const Eigen::MatrixX3d V = p.EvaluateMesh(th, g, &Jf);
  const std::vector<int> ids = {2, 9, 17};
  const Eigen::VectorXd x = p.Evaluate(p.Rows(ids), th, g, &Js);
  for (size_t i = 0; i < ids.size(); ++i) {
    EXPECT_LT((V.row(ids[i]).transpose() - x.segment<3>(3 * i)).norm(), 1e-12);
    EXPECT_LT((Jf.d_theta.middleRows<3>(3 * ids[i]) - Js.d_theta.middleRows<3>(3 * i)).norm(), 1e-10);
    EXPECT_LT((Jf.d_gamma.middleRows(3 * ids[i], 3) - Js.d_gamma.middleRows(3 * i, 3)).norm(), 1e-10);
  }
}

TEST(Puppet, UnposedPathInvertsSkinning) {
  const Puppet p = MakeTestPuppet();
  Random rng(10);
  const PoseParameters th = RandomTheta(&rng);
  const Eigen::VectorXd g = RandomGamma(p.num_strains(), &rng);
  const PuppetRows rows = p.Rows({0, 1, 2, 3, 4, 5, 6, 7});
  const Eigen::VectorXd posed = p.Evaluate(rows, th, g);
  const Eigen::VectorXd y = p.UnposedStrainTarget(rows, th, posed);
  const Eigen::VectorXd Eg = rows.strain_basis * p.ProjectStrains(g, th);
  EXPECT_LT((y - Eg).norm(), 1e-9 * (1 + Eg.norm()));
  const Eigen::VectorXd u = p.EvaluateUnposed(rows, th, g);
  EXPECT_LT((u - rows.neutral - rows.pose_correctives * (p.EvaluatePose(th).features - IdentityPoseFeatures()) - Eg).norm(), 1e-9);
  const Eigen::MatrixXd G = StrainGram(rows);
  EXPECT_LT((G - rows.strain_basis.transpose() * rows.strain_basis).norm(), 1e-9);
}

TEST(Puppet, PartsFollowTheirJoints) {
  const Puppet p = MakeTestPuppet();
  Random rng(11);
  const PoseParameters th = RandomTheta(&rng);
  RigidPart teeth;
  teeth.name = "teeth_lower";
  teeth.joint = Joint::kJaw;
  const Rigid3d jaw = p.PartTransform(teeth, th);
  const Eigen::Matrix<double, 6, 1> j6 = p.JawTransform6(th.head<3>());
  const Eigen::Vector3d pivot = p.joint_rest_positions[1];
  // The pivot moves by the jaw translation only.
  EXPECT_LT((jaw * pivot - (pivot + j6.tail<3>())).norm(), 1e-12);
  RigidPart eye;
  eye.joint = Joint::kEyeLeft;
  const Rigid3d e = p.PartTransform(eye, th);
  EXPECT_LT((e * p.joint_rest_positions[2] - p.joint_rest_positions[2]).norm(), 1e-12);
  EXPECT_LT((e.rotation - YawPitchToRotation(th[3], th[4])).norm(), 1e-15);
}

TEST(Puppet, RoundTrip) {
  testing::TempDir tmp;
  Puppet p = MakeTestPuppet();
  WritePuppet(tmp.path(), &p);
  EXPECT_FALSE(p.content_hash.empty());
  const Puppet q = ReadPuppet(tmp.path());
  EXPECT_EQ(q.content_hash, p.content_hash);
  EXPECT_EQ(q.num_vertices(), p.num_vertices());
  ASSERT_EQ(q.num_strains(), p.num_strains());
  for (int i = 0; i < p.num_strains(); ++i) {
    EXPECT_EQ(q.muscles[i].name, p.muscles[i].name);
    EXPECT_EQ(q.muscles[i].region, p.muscles[i].region);
  }
  EXPECT_TRUE((q.neutral.array() == p.neutral.array()).all());  // float64 on disk
  EXPECT_TRUE((q.faces.array() == p.faces.array()).all());
  EXPECT_LT((q.lbs_weights - p.lbs_weights).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((q.strain_basis - p.strain_basis).cwiseAbs().maxCoeff(), 1e-5);
  EXPECT_LT((q.pose_correctives - p.pose_correctives).cwiseAbs().maxCoeff(), 1e-5);
  EXPECT_EQ(q.prior.rank(), 4);
  EXPECT_EQ(q.facs_shapes.cols(), 5);
  Random rng(12);
  const PoseParameters th = RandomTheta(&rng);
  const Eigen::VectorXd g = RandomGamma(p.num_strains(), &rng);
  EXPECT_LT((q.EvaluateMesh(th, g) - p.EvaluateMesh(th, g)).cwiseAbs().maxCoeff(), 1e-3);
  // Rest stays exact after the round trip.
  EXPECT_TRUE((q.EvaluateMesh(PoseParameters::Zero(), Eigen::VectorXd::Zero(q.num_strains())).array() ==
               q.neutral.array()).all());
  // A second write of what was read reproduces the files and the hash.
  testing::TempDir tmp2;
  Puppet r = q;
  WritePuppet(tmp2.path(), &r);
  EXPECT_EQ(r.content_hash, p.content_hash);
}

// The strain mapping, strain prior and jaw coupling survive the round trip; with the linear
// mapping AE' is the identity although the autoencoders are still there.
TEST(Puppet, StrainMappingPriorAndJawCouplingRoundTrip) {
  Puppet p = MakeTestPuppet();
  const int S = p.num_strains();
  Random rng(21);
  const PoseParameters th = RandomTheta(&rng);
  const Eigen::VectorXd g = RandomGamma(S, &rng);
  ASSERT_GT((p.ProjectStrains(g, th) - g).norm(), 1e-6);  // the test puppet's AE moves strains
  p.strain_mapping = StrainMapping::kLinear;
  p.strain_prior.mean = Eigen::VectorXd::LinSpaced(S, -0.1, 0.1);
  const Eigen::MatrixXd L = Eigen::MatrixXd::Random(S, S);
  p.strain_prior.covariance = L * L.transpose() / S;
  p.jaw_coupling << 0.0, 0.01, -0.02, 0.1, -4.0, 20.0;
  testing::TempDir tmp;
  WritePuppet(tmp.path(), &p);
  const Puppet q = ReadPuppet(tmp.path());
  EXPECT_EQ(q.strain_mapping, StrainMapping::kLinear);
  EXPECT_FALSE(q.ae_lower.empty());
  Eigen::MatrixXd A;
  EXPECT_EQ(q.ProjectStrains(g, th, &A), g);
  EXPECT_EQ(A, Eigen::MatrixXd::Identity(S, S));
  EXPECT_EQ(q.ProjectStrainsVjp(g, th, g), g);
  EXPECT_EQ(q.strain_prior.mean, p.strain_prior.mean);  // float64 on disk
  EXPECT_EQ(q.strain_prior.covariance, p.strain_prior.covariance);
  EXPECT_EQ(q.jaw_coupling, p.jaw_coupling);
  // CoupledJaw is the quadratic, its derivative the analytic one.
  Eigen::Vector2d d;
  const Eigen::Vector2d m = q.CoupledJaw(0.3, &d);
  EXPECT_NEAR(m[1], 0.1 - 4.0 * 0.3 + 20.0 * 0.09, 1e-12);
  const double h = 1e-6;
  EXPECT_LT(((q.CoupledJaw(0.3 + h) - q.CoupledJaw(0.3 - h)) / (2 * h) - d).norm(), 1e-6);
  // A puppet.json without the new entries (an older puppet) maps through its autoencoders.
  Puppet old = MakeTestPuppet();
  testing::TempDir tmp2;
  WritePuppet(tmp2.path(), &old);
  {
    Json j = ReadJson(JoinPath(tmp2.path(), "puppet.json"));
    j.erase("strain_mapping");
    j.erase("jaw_coupling");
    j["files"].erase("strain_prior_mean");
    j["files"].erase("strain_prior_covariance");
    WriteJson(JoinPath(tmp2.path(), "puppet.json"), j);
  }
  const Puppet r = ReadPuppet(tmp2.path());
  EXPECT_EQ(r.strain_mapping, StrainMapping::kAutoencoder);
  EXPECT_TRUE(r.strain_prior.empty());
  EXPECT_EQ(r.CoupledJaw(0.4), r.rest_jaw_controls.tail<2>());
}

// The incisors (for the pose step's teeth terms) and pupil distances survive the round trip; a
// puppet written without incisors reads back without them.
TEST(Puppet, IncisorsAndPupilsRoundTrip) {
  testing::TempDir tmp, tmp2;
  Puppet p = MakeTestPuppet();
  WritePuppet(tmp2.path(), &p);
  EXPECT_FALSE(ReadPuppet(tmp2.path()).has_incisor(1));
  p.incisor_mm[0] = Eigen::Vector3d(0.5, -38, 71);
  p.incisor_mm[1] = Eigen::Vector3d(0.25, -45, 70);
  p.pupil_distance_mm[0] = p.pupil_distance_mm[1] = 11.8;
  WritePuppet(tmp.path(), &p);
  const Puppet q = ReadPuppet(tmp.path());
  for (int s = 0; s < 2; ++s) {
    ASSERT_TRUE(q.has_incisor(s));
    EXPECT_EQ(q.incisor_mm[s], p.incisor_mm[s]);
    EXPECT_EQ(q.pupil_distance_mm[s], 11.8);
  }
}

TEST(Puppet, ReadRejectsModifiedAndBadFiles) {
  testing::TempDir tmp;
  Puppet p = MakeTestPuppet();
  WritePuppet(tmp.path(), &p);
  // A modified array breaks the content hash.
  {
    std::string s = ReadFileToString(tmp.File("strain_basis.npy"));
    s[s.size() - 1] ^= 1;
    WriteFileAtomic(tmp.File("strain_basis.npy"), s);
  }
  EXPECT_THROW(ReadPuppet(tmp.path()), InputError);
  testing::TempDir tmp2;
  WritePuppet(tmp2.path(), &p);
  {
    std::string s = ReadFileToString(tmp2.File("puppet.json"));
    const size_t pos = s.find("sinew.puppet");
    s.replace(pos, 12, "sinew.pupper");
    WriteFileAtomic(tmp2.File("puppet.json"), s);
  }
  EXPECT_THROW(ReadPuppet(tmp2.path()), InputError);
  EXPECT_THROW(ReadPuppet(tmp.File("missing")), InputError);
  Puppet bad = MakeTestPuppet();
  bad.strain_basis(0, 0) = std::nan("");
  testing::TempDir tmp3;
  EXPECT_THROW(WritePuppet(tmp3.path(), &bad), InputError);
}

// A manifest whose files lack the autoencoder or jaw RBF entry (rather than naming null) used to
// escape as nlohmann's out_of_range, an internal error (exit 3); it is an InputError naming it.
TEST(Puppet, ManifestWithoutAFileEntryNamesIt) {
  testing::TempDir tmp;
  Puppet p = MakeTestPuppet();
  WritePuppet(tmp.path(), &p);
  for (const char* key : {"ae_lower", "ae_upper", "jaw_rbf"}) {
    Json j = ReadJson(tmp.File("puppet.json"));
    j["files"].erase(key);
    WriteJson(tmp.File("puppet.json"), j);
    EXPECT_INPUT_ERROR(ReadPuppet(tmp.path()), std::string("puppet.json.files.") + key + ": missing field");
    j["files"][key] = std::string(key) + ".json";
    WriteJson(tmp.File("puppet.json"), j);
  }
  EXPECT_NO_THROW(ReadPuppet(tmp.path()));
}

TEST(Puppet, BadInputThrows) {
  const Puppet p = MakeTestPuppet();
  EXPECT_THROW(p.EvaluateMesh(PoseParameters::Zero(), Eigen::VectorXd::Zero(2)), InputError);
  EXPECT_THROW(p.Rows({-1}), InputError);
  EXPECT_THROW(p.Rows({p.num_vertices()}), InputError);
}

}  // namespace
}  // namespace sinew
