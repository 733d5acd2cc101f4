#include "model/training.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"
#include "core/file.h"
#include "core/npy.h"
#include "model/actor.h"
#include "model/dataset.h"
#include "model/lbs.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

constexpr int kGrid = 13;

// A tiny actor: a curved 13 x 13 grid (80 mm square), four muscle curves (two mirrored pairs,
// lower and upper), a jaw hinged below the middle. The dataset deforms it with a known linear
// model (LBS of T + Σ a_k B_k with smooth stretch fields B_k along each curve) so training has a
// well-defined answer.
Actor MakeTinyActor() {
  Actor a;
  a.name = "tiny";
  const int n = kGrid;
  a.neutral.vertices.resize(n * n, 3);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const double x = -40 + 80.0 * j / (n - 1), y = -40 + 80.0 * i / (n - 1);
      a.neutral.vertices.row(i * n + j) << x, y, 60 - 0.005 * (x * x + y * y);
    }
  }
  a.neutral.faces.resize(2 * (n - 1) * (n - 1), 3);
  int f = 0;
  for (int i = 0; i + 1 < n; ++i) {
    for (int j = 0; j + 1 < n; ++j) {
      const int v = i * n + j;
      a.neutral.faces.row(f++) << v, v + 1, v + n + 1;
      a.neutral.faces.row(f++) << v, v + n + 1, v + n;
    }
  }
  for (int v = 0; v < n * n; ++v) a.face_mask.push_back(v);
  a.joint_rest_positions = {Eigen::Vector3d::Zero(), Eigen::Vector3d(0, -5, 20),
                            Eigen::Vector3d(20, 25, 45), Eigen::Vector3d(-20, 25, 45)};
  a.jaw_controls = {{"open", 0, 1}, {"lateral", -1, 1}, {"protrusion", -1, 1}};
  for (int k = 0; k < 68; ++k) a.landmarks.push_back(k);
  // Curves along rows 2 (lower) and 10 (upper), left and right halves.
  const char* names[4] = {"lower_l", "lower_r", "upper_l", "upper_r"};
  const char* mirrors[4] = {"lower_r", "lower_l", "upper_r", "upper_l"};
  for (int k = 0; k < 4; ++k) {
    MuscleCurve c;
    c.name = names[k];
    c.mirror = mirrors[k];
    c.region = k < 2 ? MuscleRegion::kLower : MuscleRegion::kUpper;
    c.side = k % 2 == 0 ? MuscleSide::kLeft : MuscleSide::kRight;
    const int row = k < 2 ? 2 : 9;
    const int j0 = k % 2 == 0 ? 7 : 1;
    for (int j = j0; j < j0 + 5; ++j) {
      SurfacePoint p;
      p.triangle = 2 * (row * (n - 1) + j);
      p.barycentric = Eigen::Vector3d(0.4, 0.3, 0.3);
      p.depth_mm = -2.0;
      c.points.push_back(p);
    }
    a.muscles.curves.push_back(c);
  }
  return a;
}

struct TinyData {
  Eigen::MatrixXd jaw_weight;  // N
  std::vector<Eigen::MatrixX3d> fields;  // 4 displacement fields (mm per unit activation)
};

TinyData MakeFields(const Actor& a) {
  TinyData d;
  const int N = a.num_vertices();
  d.jaw_weight.resize(N, 1);
  for (int k = 0; k < 4; ++k) d.fields.push_back(Eigen::MatrixX3d::Zero(N, 3));
  for (int v = 0; v < N; ++v) {
    const Eigen::Vector3d x = a.neutral.vertices.row(v).transpose();
    const double s = std::clamp((-x.y() - 5.0) / 15.0, 0.0, 1.0);
    d.jaw_weight(v) = s * s * (3 - 2 * s);
    for (int k = 0; k < 4; ++k) {
      const double cx = k % 2 == 0 ? 20.0 : -20.0, cy = k < 2 ? -26.7 : 20.0;
      const double g = std::exp(-((x.x() - cx) * (x.x() - cx) + (x.y() - cy) * (x.y() - cy)) / (2 * 12.0 * 12.0));
      d.fields[k](v, 0) = 0.25 * (x.x() - cx) * g;  // stretch along the curve
      d.fields[k](v, 1) = 0.05 * (x.x() - cx) * g;
    }
  }
  return d;
}

// Writes actor/ and dataset/ under `root` with `clips` clips of `frames` frames.
void WriteTinyActor(const std::string& root, int clips = 6, int frames = 40) {
  const Actor a = MakeTinyActor();
  WriteActor(JoinPath(root, "actor"), a);
  const TinyData d = MakeFields(a);
  const int N = a.num_vertices();
  const std::string ds = JoinPath(root, "dataset");
  DatasetIndex index;
  index.num_vertices = N;
  for (int c = 0; c < clips; ++c) {
    ClipInfo info;
    info.name = "clip" + std::to_string(c);
    info.num_frames = frames;
    info.kind = c == 0 ? "rom" : "facs";
    index.clips.push_back(info);
    ClipMeshes meshes;
    meshes.num_frames = frames;
    meshes.num_vertices = N;
    meshes.data.resize(size_t(frames) * N * 3);
    PoseTrack poses;
    for (int t = 0; t < frames; ++t) {
      const double u = (t + 0.5) / frames;
      FramePose p;
      p.jaw_controls << 0.5 - 0.5 * std::cos(2 * M_PI * u * (1 + c % 3)), 0.3 * std::sin(2 * M_PI * u + c), 0.0;
      const double angle = 0.25 * p.jaw_controls[0] + 0.02 * p.jaw_controls[1];
      p.jaw_transform << angle, 0.05 * p.jaw_controls[1], 0, 0, 0, 0.8 * p.jaw_controls[0];
      poses.frames.push_back(p);
      Eigen::MatrixX3d rest = a.neutral.vertices;
      for (int k = 0; k < 4; ++k) {
        const double act = 0.5 + 0.5 * std::sin(2 * M_PI * u * (k + 1) + 1.7 * c + k);
        rest += act * (c % 2 == 0 || k < 2 ? 1.0 : 0.5) * d.fields[k];
      }
      std::vector<Rigid3d> joints(kNumLbsJoints);
      const Eigen::Matrix3d R = AxisAngleToRotation<double>(Eigen::Vector3d(p.jaw_transform.head<3>()));
      const Eigen::Vector3d pivot = a.joint_rest_positions[1];
      joints[1] = Rigid3d(R, pivot + p.jaw_transform.tail<3>() - R * pivot);
      Eigen::MatrixXd W = Eigen::MatrixXd::Zero(N, kNumLbsJoints);
      W.col(0) = Eigen::VectorXd::Ones(N) - d.jaw_weight.col(0);
      W.col(1) = d.jaw_weight.col(0);
      meshes.SetFrame(t, Skin(rest, W, joints));
    }
    MakeDirectories(ClipDir(ds, info.name));
    WriteClipMeshes(JoinPath(ClipDir(ds, info.name), "meshes.npy"), meshes);
    WritePoses(JoinPath(ClipDir(ds, info.name), "poses.json"), poses);
  }
  WriteDatasetIndex(ds, index);
}

TrainOptions TinyOptions(const std::string& root) {
  TrainOptions o;
  o.actor_dir = JoinPath(root, "actor");
  o.dataset_dir = JoinPath(root, "dataset");
  o.out_dir = JoinPath(root, "puppet");
  o.holdout_clips = 1;
  o.num_threads = 2;
  o.autoencoder.epochs = 40;
  o.jaw_rbf.num_neurons = 20;
  o.jaw_rbf.max_refine_iterations = 10;
  o.eye_candidate_radius_mm = 0.0;
  o.prior_rank = 10;
  o.facs_shapes = 20;
  o.locality_weight = 0.01;
  return o;
}

TEST(Training, Nominal) {
  testing::TempDir tmp;
  WriteTinyActor(tmp.path());
  const TrainOptions o = TinyOptions(tmp.path());
  const TrainSummary s = RunTrain(o);
  EXPECT_EQ(s.train_frames, 200);
  EXPECT_EQ(s.holdout_frames, 40);
  const StageReport* lbs = s.Find("lbs");
  const StageReport* strain = s.Find("strain_basis");
  const StageReport* full = s.Find("full_model_linear");
  const StageReport* rbf = s.Find("jaw_rbf");
  ASSERT_TRUE(lbs && strain && full && rbf);
  for (const StageReport& st : s.stages) {
    std::printf("%-28s train %.4f / %.4f mm  held-out %.4f / %.4f mm\n", st.name.c_str(), st.train.mean_mm(),
                st.train.max_mm, st.holdout.mean_mm(), st.holdout.max_mm);
  }
  // Measured on this data (locality_weight 0.01): lbs held-out 0.30 mm mean, pose correctives
  // 0.24, strain basis with measured strains 0.079, full model with E alone and the χ jaw 0.081,
  // with the (barely trained, 4-muscle) AE 0.20; incisor error of χ 0.017 mm.
  EXPECT_GT(lbs->holdout.mean_mm(), 0.2);
  EXPECT_LT(strain->holdout.mean_mm(), 0.4 * lbs->holdout.mean_mm());
  EXPECT_LT(full->holdout.mean_mm(), 0.12);
  EXPECT_LT(rbf->holdout.mean_mm(), 0.05);
  EXPECT_LT(s.Find("full_model")->holdout.mean_mm(), 0.35);
  // The written puppet reads back and reproduces the neutral at rest.
  const Puppet p = ReadPuppet(o.out_dir);
  EXPECT_EQ(p.num_vertices(), kGrid * kGrid);
  EXPECT_EQ(p.num_strains(), 4);
  EXPECT_TRUE((p.EvaluateMesh(PoseParameters::Zero(), Eigen::VectorXd::Zero(4)).array() == p.neutral.array()).all());
  // Only vertices below the hinge line get jaw weight.
  for (int v = 0; v < p.num_vertices(); ++v) {
    if (p.neutral(v, 1) > 0) {
      EXPECT_EQ(p.lbs_weights(v, 1), 0.0) << v;
    }
  }
  EXPECT_TRUE(FileExists(JoinPath(o.out_dir, "train_report.json")));
  const Json report = ReadJson(JoinPath(o.out_dir, "train_report.json"));
  EXPECT_EQ(report["format"], "sinew.train_report");
  EXPECT_TRUE(report.contains("autoencoder"));
  EXPECT_TRUE(report["autoencoder"].contains("plausibility"));
}

TEST(Training, RejectsBadInput) {
  {
    testing::TempDir tmp;
    WriteTinyActor(tmp.path(), 3, 20);
    DatasetIndex index = ReadDatasetIndex(JoinPath(tmp.path(), "dataset"));
    index.num_vertices += 1;
    WriteDatasetIndex(JoinPath(tmp.path(), "dataset"), index);
    Puppet p;
    EXPECT_THROW(TrainPuppet(TinyOptions(tmp.path()), &p), InputError);
  }
  {
    testing::TempDir tmp;
    WriteTinyActor(tmp.path(), 3, 20);
    std::remove(JoinPath(ClipDir(JoinPath(tmp.path(), "dataset"), "clip1"), "poses.json").c_str());
    Puppet p;
    try {
      TrainPuppet(TinyOptions(tmp.path()), &p);
      FAIL() << "expected InputError";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("clip1"), std::string::npos) << e.what();
    }
  }
  {
    testing::TempDir tmp;
    WriteTinyActor(tmp.path(), 3, 20);
    const std::string path = JoinPath(ClipDir(JoinPath(tmp.path(), "dataset"), "clip2"), "meshes.npy");
    ClipMeshes m = ReadClipMeshes(path, kGrid * kGrid);
    m.data[100] = std::nanf("");
    WriteClipMeshes(path, m);
    Puppet p;
    EXPECT_THROW(TrainPuppet(TinyOptions(tmp.path()), &p), InputError);
  }
  {
    testing::TempDir tmp;
    WriteTinyActor(tmp.path(), 3, 20);
    DatasetIndex index = ReadDatasetIndex(JoinPath(tmp.path(), "dataset"));
    index.clips[0].num_frames = 19;
    WriteDatasetIndex(JoinPath(tmp.path(), "dataset"), index);
    Puppet p;
    EXPECT_THROW(TrainPuppet(TinyOptions(tmp.path()), &p), InputError);
  }
  TrainOptions bad;
  EXPECT_THROW(bad.Check(), InputError);
  bad.actor_dir = "a";
  bad.dataset_dir = "b";
  bad.locality_radius_mm = 0;
  EXPECT_THROW(bad.Check(), InputError);
  // The fine-tuning's pull and the jaw proxy's size, as `sinew train` sets them.
  TrainOptions good;
  good.actor_dir = "a";
  good.dataset_dir = "b";
  good.out_dir = "c";
  EXPECT_NO_THROW(good.Check());
  TrainOptions refine = good;
  refine.strain_refine_weight = 0;
  EXPECT_THROW(refine.Check(), InputError);
  TrainOptions neurons = good;
  neurons.jaw_rbf.num_neurons = 0;
  EXPECT_THROW(neurons.Check(), InputError);
}

}  // namespace
}  // namespace sinew
