// Bring your own actor, end to end (issue 7): a second synthetic face that is not the template
// (variant B proportions, another resolution, random triangulation) → plain OBJs + poses in cm
// (`sinew synth export-obj`) → `sinew actor import` → `sinew dataset import` → train → a held-out
// shot painted with the transferred markers → `sinew solve` → `sinew eval`.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <set>

#include "capture/shot_triangulation.h"
#include "core/file.h"
#include "core/json.h"
#include "model/actor.h"
#include "model/dataset.h"
#include "model/template_transfer.h"
#include "model/training.h"
#include "synth/synth_actor.h"
#include "synth/synth_face.h"
#include "synth/synth_shot.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

using testing::RunCommand;
using testing::SinewBinary;

class ImportData {
 public:
  static ImportData& Get() {
    static ImportData data;
    return data;
  }
  std::string root, synth_dir, delivery, actor_dir, dataset_dir, puppet_dir, shot_dir;
  std::string log;
  bool ok = false;

 private:
  ImportData() {
    const char* base = std::getenv("SINEW_TEST_TMP");
    root = std::string(base ? base : std::filesystem::temp_directory_path().string()) + "/ImportData-" +
           std::to_string(::getpid());
    std::filesystem::remove_all(root);
    MakeDirectories(root);
    synth_dir = JoinPath(root, "synthB");
    delivery = JoinPath(root, "delivery");
    actor_dir = JoinPath(root, "actor");
    dataset_dir = JoinPath(root, "dataset");
    puppet_dir = JoinPath(root, "puppet");
    shot_dir = JoinPath(root, "shot");
    const std::string bin = SinewBinary() + " -q ";
    std::string out;
    auto run = [&](const std::string& cmd) {
      const int rc = RunCommand(cmd, &out);
      log += "$ " + cmd + "\n" + out;
      return rc == 0;
    };
    ok = run(bin + "synth actor --variant B --vertices 2600 --frames 400 --threads 2 --out " + synth_dir) &&
         run(bin + "synth export-obj --units cm --threads 2 --actor " + synth_dir + " --out " + delivery) &&
         run(bin + "actor import --units cm --preview-height 400 --neutral " + delivery + "/neutral.obj --parts " +
             delivery + "/parts --landmarks " + delivery + "/landmarks.json --out " + actor_dir) &&
         run(bin + "dataset import --units cm --threads 2 --actor " + actor_dir + " --meshes '" + delivery +
             "/clips/*/frame_*.obj' --poses " + delivery + "/poses.json --out " + dataset_dir);
    if (!ok) return;
    TrainOptions t;
    t.actor_dir = actor_dir;
    t.dataset_dir = dataset_dir;
    t.out_dir = puppet_dir;
    t.num_threads = 2;
    t.autoencoder.epochs = 60;
    RunTrain(t);
    synth::SynthShotOptions s;
    s.actor_dir = synth_dir;
    s.out_dir = shot_dir;
    s.frames = 60;
    s.seed = 5;
    s.threads = 2;
    s.markers_file = JoinPath(actor_dir, "markers.json");
    synth::RunSynthShot(s);
    const Actor actor = ReadActor(actor_dir);
    TriangulateShot(ShotTriangulationOptions(), shot_dir, actor.markers,
                    actor.markers.Evaluate(actor.neutral.vertices, actor.neutral.faces));
  }
  ~ImportData() {
    std::error_code ec;
    if (!std::getenv("SINEW_KEEP_TEST_TMP")) std::filesystem::remove_all(root, ec);
  }
};

const Actor& Template() {
  static const Actor a = ReadActor(std::string(SINEW_DATA_DIR) + "/template");
  return a;
}

TEST(ImportEndToEnd, TransferOntoASecondFace) {
  const ImportData& d = ImportData::Get();
  ASSERT_TRUE(d.ok) << d.log;
  const Actor& t = Template();
  const Actor a = ReadActor(d.actor_dir);
  const synth::SynthFace face(synth::ReadSynthFaceOptions(JoinPath(d.synth_dir, "actor/synth.json")));
  // Not the template: other proportions, resolution and triangulation; same units after import.
  EXPECT_NE(a.num_vertices(), t.num_vertices());
  EXPECT_EQ(a.num_vertices(), face.actor().num_vertices());
  EXPECT_LT((a.neutral.vertices - face.actor().neutral.vertices).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_EQ(a.landmarks, face.actor().landmarks);
  EXPECT_TRUE(FileExists(JoinPath(d.actor_dir, "preview.png")));
  // Joints: eyes exactly (sphere fit), jaw pivot within a few mm of the generator's.
  for (int j : {int(Joint::kEyeLeft), int(Joint::kEyeRight)})
    EXPECT_LT((a.joint_rest_positions[j] - face.actor().joint_rest_positions[j]).norm(), 0.01);
  const double pivot_error = (a.joint_rest_positions[1] - face.actor().joint_rest_positions[1]).norm();
  std::printf("jaw pivot %.2f mm from the generator's\n", pivot_error);
  EXPECT_LT(pivot_error, 10.0);

  // Rest lengths within 15% of the template's, scaled by face size.
  const Eigen::MatrixX3d lt = LandmarkPositions(t.neutral, t.landmarks), la = LandmarkPositions(a.neutral, a.landmarks);
  const double scale = LandmarkFaceSize(la) / LandmarkFaceSize(lt);
  const Eigen::VectorXd l0 = CurveLengths(t.muscles, t.neutral.vertices, t.neutral.faces);
  const Eigen::VectorXd l1 = CurveLengths(a.muscles, a.neutral.vertices, a.neutral.faces);
  const Eigen::ArrayXd ratio = l1.array() / (l0.array() * scale);
  std::printf("face size %.3f x the template; rest-length ratio %.3f..%.3f (mean %.3f)\n", scale, ratio.minCoeff(),
              ratio.maxCoeff(), ratio.mean());
  // Issue 7 asks for every curve within 15%. Projected, three volume_orbicularis_oris_upper curves
  // run up the philtrum into face B's larger nose base and come out 1.27–1.33×; the transfer
  // re-places such curves along their template path by arc length (TransferTemplate).
  int outside = 0;
  for (int i = 0; i < int(ratio.size()); ++i)
    if (ratio[i] < 0.85 || ratio[i] > 1.15) {
      ++outside;
      std::printf("  curve %s: rest-length ratio %.3f\n", a.muscles.curves[i].name.c_str(), ratio[i]);
    }
  std::printf("rest lengths within 15%%: %d of %d curves (target all: %s)\n", int(ratio.size()) - outside,
              int(ratio.size()), outside == 0 ? "met" : "NOT MET");
  EXPECT_EQ(outside, 0);
  EXPECT_GT(ratio.minCoeff(), 0.85);
  EXPECT_LT(ratio.maxCoeff(), 1.15);

  const Json import_report = ReadJson(JoinPath(d.actor_dir, "import_report.json"));
  std::printf("face mask: %d vertices, %d added for curve triangles\n", int(a.face_mask.size()),
              import_report["face_mask_added_for_curves"].get<int>());
  EXPECT_LT(import_report["face_mask_added_for_curves"].get<int>(), int(0.03 * a.face_mask.size()));
  // The report lists what the transfer rules changed: every re-placed curve is back within 15%.
  ASSERT_TRUE(import_report.contains("curves_replaced_by_arc_length"));
  ASSERT_TRUE(import_report.contains("marker_order"));
  for (const Json& r : import_report["curves_replaced_by_arc_length"]) {
    EXPECT_GT(std::abs(r["ratio_projected"].get<double>() - 1.0), 0.15) << r.dump();
    EXPECT_LE(std::abs(r["ratio_after"].get<double>() - 1.0), 0.15) << r.dump();
  }
  std::printf("import report: %zu curves re-placed by arc length, %d of %d marker-order violations left, "
              "%d markers moved (max %.2f mm)\n",
              import_report["curves_replaced_by_arc_length"].size(),
              import_report["marker_order"]["violations_after"].get<int>(),
              import_report["marker_order"]["violations_projected"].get<int>(),
              import_report["marker_order"]["markers_moved"].get<int>(),
              import_report["marker_order"]["max_move_mm"].get<double>());
  EXPECT_LE(import_report["marker_order"]["violations_after"].get<int>(),
            import_report["marker_order"]["violations_projected"].get<int>());
  // No curve point leaves the face mask; partitions, depths and names kept; the lip side kept
  // (the generator knows which vertices are on the lower lip).
  std::set<int> mask(a.face_mask.begin(), a.face_mask.end());
  int lip_points = 0;
  for (int c = 0; c < a.muscles.size(); ++c) {
    const MuscleCurve& mt = t.muscles.curves[c];
    const MuscleCurve& ma = a.muscles.curves[c];
    ASSERT_EQ(mt.name, ma.name);
    EXPECT_EQ(mt.region, ma.region);
    for (size_t k = 0; k < ma.points.size(); ++k) {
      EXPECT_EQ(mt.points[k].depth_mm, ma.points[k].depth_mm);
      for (int j = 0; j < 3; ++j)
        EXPECT_TRUE(mask.count(a.neutral.faces(ma.points[k].triangle, j))) << ma.name << " point " << k;
    }
    if (ma.name.rfind("orbicularis_oris_", 0) == 0) {
      const bool lower = ma.name.find("lower") != std::string::npos;
      for (const SurfacePoint& p : ma.points) {
        for (int j = 0; j < 3; ++j) {
          const int v = a.neutral.faces(p.triangle, j);
          if (face.IsLowerLip(v)) {
            EXPECT_TRUE(lower) << ma.name << " lies on the lower lip";
          }
        }
        ++lip_points;
      }
    }
  }
  EXPECT_GT(lip_points, 0);

  // Markers keep their neighbours' order: for each marker and each pair of its 6 nearest
  // neighbours, the turning direction (m → i → j) in the tangent plane is the same on both faces
  // (pairs that are nearly collinear on the template, |sin| < 0.2, are skipped).
  const Eigen::MatrixX3d pt = t.markers.Evaluate(t.neutral.vertices, t.neutral.faces);
  const Eigen::MatrixX3d pa = a.markers.Evaluate(a.neutral.vertices, a.neutral.faces);
  // Skin normals at the markers (the interpolated normal of each embedding).
  auto marker_normals = [](const Actor& x) {
    const Eigen::MatrixX3d n = VertexNormals(x.neutral.vertices, x.neutral.faces);
    Eigen::MatrixX3d out(x.markers.size(), 3);
    for (int m = 0; m < x.markers.size(); ++m) {
      SurfacePoint a = x.markers.markers[m].surface, b = a;
      a.depth_mm = 0.0;
      b.depth_mm = 1.0;
      out.row(m) = (EvaluateSurfacePoint(b, x.neutral.vertices, x.neutral.faces, n) -
                    EvaluateSurfacePoint(a, x.neutral.vertices, x.neutral.faces, n)).transpose();
    }
    return out;
  };
  const Eigen::MatrixX3d nrm_t = marker_normals(t), nrm_a = marker_normals(a);
  int checked = 0, flipped = 0;
  for (int m = 0; m < pt.rows(); ++m) {
    std::vector<std::pair<double, int>> nn;
    for (int k = 0; k < pt.rows(); ++k)
      if (k != m) nn.emplace_back((pt.row(k) - pt.row(m)).norm(), k);
    std::partial_sort(nn.begin(), nn.begin() + 6, nn.end());
    for (int x = 0; x < 6; ++x)
      for (int y = x + 1; y < 6; ++y) {
        const int i = nn[x].second, j = nn[y].second;
        auto turn = [&](const Eigen::MatrixX3d& P, const Eigen::Vector3d& normal, double* sine) {
          const Eigen::Vector3d u = (P.row(i) - P.row(m)).transpose(), w = (P.row(j) - P.row(m)).transpose();
          const double s = u.cross(w).dot(normal);
          *sine = s / (u.norm() * w.norm());
          return s > 0;
        };
        double st, sa;
        const bool bt = turn(pt, nrm_t.row(m).transpose(), &st), ba = turn(pa, nrm_a.row(m).transpose(), &sa);
        if (std::abs(st) < 0.2) continue;
        ++checked;
        if (bt != ba) {
          ++flipped;
          if (flipped <= 5)
            std::printf("  marker %s: neighbours %s, %s change order (sin %.3f -> %.3f)\n",
                        a.markers.markers[m].name.c_str(), a.markers.markers[i].name.c_str(),
                        a.markers.markers[j].name.c_str(), st, sa);
        }
      }
  }
  std::printf("marker neighbour order: %d pairs checked, %d changed (target none: %s)\n", checked, flipped,
              flipped == 0 ? "met" : "NOT MET");
  EXPECT_GT(checked, 1000);
  // Projected, 13 pairs flip, between near-collinear neighbours at the lips and the nose; the
  // transfer moves such markers toward their neighbourhood's Procrustes fit (TransferTemplate).
  EXPECT_EQ(flipped, 0);
}

TEST(ImportEndToEnd, TrainAndSolveAHeldOutShot) {
  const ImportData& d = ImportData::Get();
  ASSERT_TRUE(d.ok) << d.log;
  const Json report = ReadJson(JoinPath(d.puppet_dir, "train_report.json"));
  ASSERT_TRUE(report.contains("stages")) << report.dump();
  const std::string out = JoinPath(d.root, "solve");
  std::string log;
  ASSERT_EQ(RunCommand(SinewBinary() + " -q solve --threads 2 --window 30 --overlap 8 --puppet " + d.puppet_dir +
                           " --shot " + d.shot_dir + " --out " + out, &log), 0) << log;
  std::string json;
  ASSERT_EQ(RunCommand(SinewBinary() + " eval --json --solve " + out + " --shot " + d.shot_dir + " --puppet " +
                           d.puppet_dir + " 2>/dev/null", &json), 0) << json;
  const Json e = Json::parse(json);
  const double solve_mm = e["solve_vertex_error"]["mean_mm"].get<double>();
  const double target_mm = e["target_vertex_error"]["mean_mm"].get<double>();
  std::printf("second face: solve %.3f mm (max %.3f), pseudo-inverse targets %.3f mm; marker residual %.3f mm\n",
              solve_mm, e["solve_vertex_error"]["max_mm"].get<double>(), target_mm,
              e["marker_residual_mm"].get<double>());
  // Same bounds as the template face's end-to-end solve (tests/e2e/solve_test.cc).
  EXPECT_LT(solve_mm, 0.35);
  EXPECT_LT(solve_mm, 3.0 * target_mm);
}

TEST(ImportEndToEnd, BadInputExitsWithCode2) {
  const ImportData& d = ImportData::Get();
  ASSERT_TRUE(d.ok) << d.log;
  std::string log;
  const std::string out = JoinPath(d.root, "actor_bad");
  // Wrong units: centimetre files read as millimetres (a face 13 mm wide).
  EXPECT_EQ(RunCommand(SinewBinary() + " actor import --neutral " + d.delivery + "/neutral.obj --parts " + d.delivery +
                           "/parts --landmarks " + d.delivery + "/landmarks.json --out " + out, &log), 2) << log;
  EXPECT_NE(log.find("are the units right"), std::string::npos) << log;
  EXPECT_FALSE(FileExists(out));
  EXPECT_EQ(RunCommand(SinewBinary() + " dataset import --actor " + d.actor_dir + " --meshes '" + d.delivery +
                           "/clips/*/frame_*.obj' --poses " + d.delivery + "/poses.json --out " + out, &log), 2) << log;
  EXPECT_NE(log.find("are the units right"), std::string::npos) << log;
  EXPECT_FALSE(FileExists(out));
}

}  // namespace
}  // namespace sinew
