// End to end: synthetic actor -> train -> shot -> triangulate -> sinew solve -> sinew eval.
#include "solver/solve.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>

#include "capture/marker_layout.h"
#include "capture/shot.h"
#include "capture/shot_triangulation.h"
#include "capture/tracks.h"
#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "export/curves.h"
#include "export/shot_solve.h"
#include "model/actor.h"
#include "model/dataset.h"
#include "model/puppet.h"
#include "model/training.h"
#include "solver/fit_mesh.h"
#include "synth/synth_actor.h"
#include "synth/synth_shot.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

using testing::RunCommand;
using testing::SinewBinary;

// One actor, puppet and triangulated shot shared by the suite (generation dominates).
class SolveData {
 public:
  static SolveData& Get() {
    static SolveData data;
    return data;
  }
  std::string root, actor_dir, puppet_dir, shot_dir;

 private:
  SolveData() {
    const char* base = std::getenv("SINEW_TEST_TMP");
    root = std::string(base ? base : std::filesystem::temp_directory_path().string()) + "/SolveData-" +
           std::to_string(::getpid());
    std::filesystem::remove_all(root);
    MakeDirectories(root);
    synth::SynthActorOptions a;
    a.out_dir = JoinPath(root, "synth");
    a.face.vertices = 2000;
    a.frames = 400;
    a.threads = 2;
    synth::RunSynthActor(a);
    actor_dir = JoinPath(a.out_dir, "actor");
    TrainOptions t;
    t.actor_dir = actor_dir;
    t.dataset_dir = JoinPath(a.out_dir, "dataset");
    t.out_dir = puppet_dir = JoinPath(root, "puppet");
    t.num_threads = 2;
    t.autoencoder.epochs = 60;
    RunTrain(t);
    synth::SynthShotOptions s;
    s.actor_dir = a.out_dir;
    s.out_dir = shot_dir = JoinPath(root, "shot");
    s.frames = 60;
    s.seed = 5;
    s.threads = 2;
    synth::RunSynthShot(s);
    const Actor actor = ReadActor(actor_dir);
    TriangulateShot(ShotTriangulationOptions(), shot_dir, actor.markers,
                    actor.markers.Evaluate(actor.neutral.vertices, actor.neutral.faces));
  }
  ~SolveData() {
    std::error_code ec;
    if (!std::getenv("SINEW_KEEP_TEST_TMP")) std::filesystem::remove_all(root, ec);
  }
};

std::string SolveCommand(const SolveData& d, const std::string& out, const std::string& extra) {
  return SinewBinary() + " solve --puppet " + d.puppet_dir + " --shot " + d.shot_dir + " --out " + out + " " + extra;
}

// Solves into `out` with the extra flags and returns sinew eval's mean vertex error (mm); a
// failed solve or eval fails the calling test and returns infinity.
double SolveVertexErrorMm(const SolveData& d, const std::string& out, const std::string& extra) {
  std::string log;
  if (RunCommand(SolveCommand(d, out, extra), &log) != 0) {
    ADD_FAILURE() << log;
    return std::numeric_limits<double>::infinity();
  }
  if (RunCommand(SinewBinary() + " eval --json --solve " + out + " --shot " + d.shot_dir +
                     " --puppet " + d.puppet_dir + " 2>/dev/null",
                 &log) != 0) {
    ADD_FAILURE() << log;
    return std::numeric_limits<double>::infinity();
  }
  return Json::parse(log)["solve_vertex_error"]["mean_mm"].get<double>();
}

TEST(SolveEndToEnd, AccuracyThreadsAndSeams) {
  const SolveData& d = SolveData::Get();
  const std::string out1 = JoinPath(d.root, "solve_t1"), out2 = JoinPath(d.root, "solve_t2");
  std::string log;
  ASSERT_EQ(RunCommand(SolveCommand(d, out1, "--threads 1 --window 30 --overlap 8 --write-meshes"), &log), 0) << log;
  ASSERT_EQ(RunCommand(SolveCommand(d, out2, "--threads 2 --window 30 --overlap 8"), &log), 0) << log;
  for (const char* f : {"curves.json", "curves.csv", "curves.anim", "solve_report.json", "meshes.npy"})
    EXPECT_TRUE(FileExists(JoinPath(out1, f))) << f;
  EXPECT_FALSE(FileExists(JoinPath(out2, "meshes.npy")));

  // Thread-count independence: identical curves.
  const Curves c1 = ReadCurvesJson(JoinPath(out1, "curves.json"));
  const Curves c2 = ReadCurvesJson(JoinPath(out2, "curves.json"));
  ASSERT_EQ(c1.channels, c2.channels);
  ASSERT_EQ(c1.num_frames(), 60);
  EXPECT_TRUE((c1.values.array() == c2.values.array()).all());
  const Puppet puppet = ReadPuppet(d.puppet_dir);
  EXPECT_EQ(c1.num_channels(), puppet.num_strains() + kNumPoseParameters);

  // Accuracy against the ground truth (meshes.npy) and against curves alone (no meshes.npy).
  std::string json1, json2;
  ASSERT_EQ(RunCommand(SinewBinary() + " eval --json --solve " + out1 + " --shot " + d.shot_dir + " --puppet " +
                           d.puppet_dir + " 2>/dev/null", &json1), 0) << json1;
  ASSERT_EQ(RunCommand(SinewBinary() + " eval --json --solve " + out2 + " --shot " + d.shot_dir + " --puppet " +
                           d.puppet_dir + " 2>/dev/null", &json2), 0) << json2;
  const Json e1 = Json::parse(json1), e2 = Json::parse(json2);
  // No sentinel numbers in what the solve and eval write; a residual the report lacks is null in
  // eval's JSON and "none" in its text, never -1.
  EXPECT_EQ(testing::FindSentinel(e1), "");
  EXPECT_EQ(testing::FindSentinel(ReadJson(JoinPath(out1, "solve_report.json"))), "");
  {
    Json report = ReadJson(JoinPath(out2, "solve_report.json"));
    report["summary"]["mean_target_marker_residual_mm"] = nullptr;
    report["summary"].erase("mean_marker_residual_mm");
    WriteJson(JoinPath(out2, "solve_report.json"), report);
    const std::string eval = SinewBinary() + " eval --solve " + out2 + " --shot " + d.shot_dir +
                             " --puppet " + d.puppet_dir + " 2>/dev/null";
    std::string json, text;
    ASSERT_EQ(RunCommand(eval + " --json", &json), 0) << json;
    const Json e = Json::parse(json);
    EXPECT_TRUE(e["marker_residual_mm"].is_null()) << json;
    EXPECT_TRUE(e["target_marker_residual_mm"].is_null()) << json;
    EXPECT_EQ(testing::FindSentinel(e), "");
    ASSERT_EQ(RunCommand(eval, &text), 0) << text;
    EXPECT_NE(text.find("marker residual solve none  targets none"), std::string::npos) << text;
    EXPECT_EQ(text.find("-1."), std::string::npos) << text;
  }
  // --mask: the puppet's face mask given as a file evaluates the same; a few vertices otherwise;
  // a vertex outside the mesh is a clear error.
  {
    const std::string mask_file = JoinPath(d.root, "mask.json");
    WriteJson(mask_file, Json{{"vertices", puppet.face_mask}});
    const std::string eval = SinewBinary() + " eval --json --solve " + out1 + " --shot " + d.shot_dir + " --puppet " +
                             d.puppet_dir + " --mask ";
    std::string masked, few, bad;
    ASSERT_EQ(RunCommand(eval + mask_file + " 2>/dev/null", &masked), 0) << masked;
    EXPECT_EQ(Json::parse(masked)["solve_vertex_error"]["mean_mm"], e1["solve_vertex_error"]["mean_mm"]);
    ASSERT_EQ(RunCommand(eval + "0-9,20 2>/dev/null", &few), 0) << few;
    EXPECT_EQ(Json::parse(few)["mask"]["vertices"].get<int>(), 11);
    EXPECT_EQ(RunCommand(eval + "0-99999999", &bad), 2);
    EXPECT_NE(bad.find("--mask"), std::string::npos) << bad;
  }
  const double solve_mm = e1["solve_vertex_error"]["mean_mm"].get<double>();
  const double target_mm = e1["target_vertex_error"]["mean_mm"].get<double>();
  std::printf("solve %.3f mm (max %.3f), pseudo-inverse targets %.3f mm (max %.3f); jitter solve %.4f truth %.4f; "
              "marker residual %.3f mm\n",
              solve_mm, e1["solve_vertex_error"]["max_mm"].get<double>(), target_mm,
              e1["target_vertex_error"]["max_mm"].get<double>(), e1["jitter_mm_per_frame2"]["solve"].get<double>(),
              e1["jitter_mm_per_frame2"]["truth"].get<double>(), e1["marker_residual_mm"].get<double>());
  // The marker filter ran, and the report says how (sinew eval reads it back).
  const Json report = ReadJson(JoinPath(out1, "solve_report.json"));
  EXPECT_EQ(report["marker_filter"]["half_width_frames"].get<int>(), 3);
  const Json& filter = report["summary"]["marker_filter"];
  EXPECT_GT(filter["noise_mm"].get<double>(), 0.0);
  // Filtered only when the markers are noisier than the gate (MarkerFilterOptions::min_noise_mm).
  if (filter["noise_mm"].get<double>() >= report["marker_filter"]["min_noise_mm"].get<double>())
    EXPECT_GT(filter["change_rms_mm"].get<double>(), 0.0);
  else
    EXPECT_EQ(filter["change_rms_mm"].get<double>(), 0.0);
  EXPECT_GE(report["summary"]["strain_smoothness_weight"].get<double>(), 0.05);
  // float32 meshes vs meshes evaluated from the curves.
  EXPECT_NEAR(e2["solve_vertex_error"]["mean_mm"].get<double>(), solve_mm, 1e-3);
  // Measured (2000 vertices, 400 dataset frames, AE 60 epochs, 60-frame shot, window 30/8):
  // solve 0.142 mm (max 5.23), pseudo-inverse targets 0.087 mm (max 4.73); jitter solve 0.026,
  // truth 0.0074 mm/frame²; marker residual 0.175 mm (0.150 mm, jitter 0.031, residual 0.183
  // with the strain step's targets at weight 1 and its AE prior at 0.1; 0.157 mm before the
  // marker filter and the noise-scaled smoothness). The solve does not beat the targets
  // here: this small puppet's own floor (truth pose, best strains) is 0.185 mm (bench/solver_diag),
  // so the bound is 3× the targets.
  EXPECT_LT(solve_mm, 0.35);
  EXPECT_LT(solve_mm, 3.0 * target_mm);  // the solve does not beat the targets yet (docs/solver.md)
  // The pose start from fit-mesh's pose on the targets against the plain pose step on the markers
  // (measured: 0.120 against 0.145 mm; on the demo shot 0.040 against 0.093 mm before the wider
  // strain bounds).
  const double plain_mm =
      SolveVertexErrorMm(d, JoinPath(d.root, "solve_plain_start"),
                         "--threads 2 --window 30 --overlap 8 --no-target-pose-start");
  std::printf("pose start from the targets %.4f mm, from the markers %.4f mm\n", solve_mm,
              plain_mm);
  EXPECT_LT(solve_mm, 0.95 * plain_mm);
  // The strain step's weighting (targets at 0.1 of the markers, AE prior 0.01) against the
  // earlier 1 and 0.1 (measured: 0.120 against 0.129 mm).
  const double weighted_mm = SolveVertexErrorMm(
      d, JoinPath(d.root, "solve_target_weighted"),
      "--threads 2 --window 30 --overlap 8 --strain-target-weight 1 --ae-weight 0.1");
  std::printf("strain step weights: defaults %.4f mm, targets 1 and AE prior 0.1 %.4f mm\n",
              solve_mm, weighted_mm);
  EXPECT_LT(solve_mm, weighted_mm);
  // Strain bounds widened by half the training range on each side against the training range
  // itself: a held-out shot combines actions past the dataset's range (measured: 0.120 against
  // 0.142 mm).
  const double range_mm = SolveVertexErrorMm(d, JoinPath(d.root, "solve_training_range"),
                                             "--threads 2 --window 30 --overlap 8 --strain-bound-margin 0");
  std::printf("strain bounds: margin 0.5 %.4f mm, the training range %.4f mm\n", solve_mm, range_mm);
  EXPECT_LT(solve_mm, range_mm);
  // Each window's own strain prior only for noisy markers: these triangulated ones (0.025 mm)
  // keep the training strains' Gaussian (measured: 0.026 mm against 0.027 with the window's).
  EXPECT_FALSE(report["summary"]["window_prior"].get<bool>());
  const std::string forced = JoinPath(d.root, "solve_window_prior");
  const double forced_mm = SolveVertexErrorMm(d, forced, "--threads 2 --window 30 --overlap 8 --window-prior-min-noise 0");
  std::printf("strain prior: the training strains' %.4f mm, each window's %.4f mm\n", solve_mm, forced_mm);
  EXPECT_TRUE(ReadJson(JoinPath(forced, "solve_report.json"))["summary"]["window_prior"].get<bool>());
  EXPECT_NE(forced_mm, solve_mm);
  // The report's AE plausibility per frame. The puppet maps strains linearly (the default
  // strain mapping), so AE' is the identity in M and the solve's strains are unchanged by it
  // (with the autoencoder mapping a heavier AE prior kept them closer to what the autoencoders
  // reproduce: 0.386 at 0.01, 0.282 at 0.1).
  const Json weighted_report =
      ReadJson(JoinPath(d.root, "solve_target_weighted/solve_report.json"));
  ASSERT_EQ(report["summary"]["per_frame"].size(), 60u);
  for (const Json& f : report["summary"]["per_frame"]) {
    const double c = f["ae_change"].get<double>();
    EXPECT_TRUE(std::isfinite(c) && c >= 0) << f.dump();
  }
  const double ae_change = report["summary"]["mean_ae_change"].get<double>();
  const double weighted_ae_change = weighted_report["summary"]["mean_ae_change"].get<double>();
  std::printf("mean AE change: AE prior 0.01 %.4f, 0.1 %.4f\n", ae_change, weighted_ae_change);
  ASSERT_EQ(puppet.strain_mapping, StrainMapping::kLinear);
  EXPECT_EQ(ae_change, 0.0);
  EXPECT_EQ(weighted_ae_change, 0.0);

  // Window seams: in the blend regions, the frame-to-frame change of the curves stays within
  // the variation seen elsewhere in the shot.
  const std::vector<Window> windows = SplitIntoWindows(60, WindowOptions{30, 8});
  ASSERT_GT(windows.size(), 1u);
  std::vector<bool> blended(60, false);
  for (size_t k = 1; k < windows.size(); ++k)
    for (int f = windows[k].begin; f < windows[k - 1].end; ++f) blended[f] = true;
  double inside = 0, outside = 0;
  for (int f = 0; f + 1 < 60; ++f) {
    const double step = (c1.values.row(f + 1) - c1.values.row(f)).norm();
    if (blended[f] || blended[f + 1]) inside = std::max(inside, step); else outside = std::max(outside, step);
  }
  std::printf("max frame-to-frame curve step: blend regions %.4f, elsewhere %.4f\n", inside, outside);
  // Measured: blend regions 0.368, elsewhere 0.467 (norm of the per-frame change of all
  // channels; 0.079 and 0.280 with the AE prior at 0.1, which holds the strains closer together).
  EXPECT_LE(inside, 1.5 * outside + 1e-9);
}

// Farm tasks (--window-index K, then --blend) and an interrupted solve resumed with --resume give
// exactly the curves of one uninterrupted solve; jaw keys are honoured exactly.
TEST(SolveEndToEnd, FarmResumeAndJawKeys) {
  const SolveData& d = SolveData::Get();
  const std::string windows = "--window 30 --overlap 8 --threads 2";
  const std::string full = JoinPath(d.root, "solve_full"), farm = JoinPath(d.root, "solve_farm"),
                    resumed = JoinPath(d.root, "solve_resumed");
  std::string log;
  ASSERT_EQ(RunCommand(SolveCommand(d, full, windows), &log), 0) << log;
  const int num_windows = int(SplitIntoWindows(60, WindowOptions{30, 8}).size());
  ASSERT_EQ(num_windows, 3);
  // Blending before every window is solved is an input error naming the missing window.
  ASSERT_EQ(RunCommand(SolveCommand(d, farm, windows + " --window-index 0"), &log), 0) << log;
  EXPECT_FALSE(FileExists(JoinPath(farm, "curves.json")));
  EXPECT_EQ(RunCommand(SolveCommand(d, farm, windows + " --blend"), &log), 2) << log;
  EXPECT_NE(log.find("window 1"), std::string::npos) << log;
  for (int k = 1; k < num_windows; ++k)
    ASSERT_EQ(RunCommand(SolveCommand(d, farm, windows + " --window-index " + std::to_string(k)), &log), 0) << log;
  ASSERT_EQ(RunCommand(SolveCommand(d, farm, windows + " --blend"), &log), 0) << log;
  const Curves c_full = ReadCurvesJson(JoinPath(full, "curves.json"));
  const Curves c_farm = ReadCurvesJson(JoinPath(farm, "curves.json"));
  EXPECT_TRUE((c_full.values.array() == c_farm.values.array()).all());
  // The blend again with --skip-if-blended: the curves are those of these checkpoints, so nothing
  // is done; once a checkpoint file changes (here: a trailing space), it blends again.
  ASSERT_EQ(RunCommand(SolveCommand(d, farm, windows + " --blend --skip-if-blended"), &log), 0) << log;
  EXPECT_NE(log.find("already blended from the checkpoints"), std::string::npos) << log;
  EXPECT_EQ(RunCommand(SolveCommand(d, farm, windows + " --skip-if-blended"), &log), 2) << log;
  EXPECT_NE(log.find("--skip-if-blended: only with --blend"), std::string::npos) << log;
  {
    std::ofstream damage(WindowCheckpointPath(JoinPath(farm, "windows"), 1), std::ios::app);
    damage << " ";
  }
  EXPECT_FALSE(CurvesBlendedFromCheckpoints(farm));
  ASSERT_EQ(RunCommand(SolveCommand(d, farm, windows + " --blend --skip-if-blended"), &log), 0) << log;
  EXPECT_EQ(log.find("already blended"), std::string::npos) << log;
  EXPECT_TRUE(CurvesBlendedFromCheckpoints(farm));

  // An interrupted solve: window 1 finished (its checkpoint exists), then the process died.
  ASSERT_EQ(RunCommand(SolveCommand(d, resumed, windows + " --window-index 1"), &log), 0) << log;
  ASSERT_EQ(RunCommand(SolveCommand(d, resumed, windows + " --resume"), &log), 0) << log;
  EXPECT_NE(log.find("reused 1 window checkpoint"), std::string::npos) << log;
  const Curves c_resumed = ReadCurvesJson(JoinPath(resumed, "curves.json"));
  EXPECT_TRUE((c_full.values.array() == c_resumed.values.array()).all());
  // A checkpoint made with other options is not reused.
  ASSERT_EQ(RunCommand(SolveCommand(d, resumed, windows + " --resume --ae-weight 0.2"), &log), 0) << log;
  EXPECT_EQ(log.find("reused"), std::string::npos) << log;

  // Jaw keys: the keyed frames' jaw controls come out exactly as keyed.
  const Puppet puppet = ReadPuppet(d.puppet_dir);
  const int S = puppet.num_strains();
  const int first = c_full.first_frame;
  const std::string keys_path = JoinPath(d.root, "jaw_keys.json");
  {
    std::ofstream k(keys_path);
    k << "{\"format\": \"sinew.jaw_keys\", \"version\": 1, \"controls\": [\"open\", \"lateral\", \"protrusion\"], "
         "\"keys\": [{\"frame\": " << first + 10 << ", \"jaw_controls\": [0.3, 0.05, 0.1]}, {\"frame\": " << first + 24
      << ", \"jaw_controls\": [0.0, 0.0, 0.0]}]}";
  }
  const std::string keyed = JoinPath(d.root, "solve_keyed");
  ASSERT_EQ(RunCommand(SolveCommand(d, keyed, windows + " --jaw-keys " + keys_path), &log), 0) << log;
  const Curves c_keyed = ReadCurvesJson(JoinPath(keyed, "curves.json"));
  EXPECT_DOUBLE_EQ(c_keyed.values(10, S + 0), 0.3);
  EXPECT_DOUBLE_EQ(c_keyed.values(10, S + 1), 0.05);
  EXPECT_DOUBLE_EQ(c_keyed.values(10, S + 2), 0.1);
  for (int q = 0; q < 3; ++q) EXPECT_DOUBLE_EQ(c_keyed.values(24, S + q), 0.0);  // frame 24 is in a blend region
  // A key outside the shot is an input error naming the file.
  {
    std::ofstream k(keys_path);
    k << "{\"format\": \"sinew.jaw_keys\", \"version\": 1, \"controls\": [\"open\", \"lateral\", \"protrusion\"], "
         "\"keys\": [{\"frame\": " << first + 500 << ", \"jaw_controls\": [0.3, 0.0, 0.0]}]}";
  }
  EXPECT_EQ(RunCommand(SolveCommand(d, JoinPath(d.root, "solve_badkeys"), windows + " --jaw-keys " + keys_path), &log), 2)
      << log;
  EXPECT_NE(log.find("jaw_keys.json"), std::string::npos) << log;
  EXPECT_FALSE(FileExists(JoinPath(d.root, "solve_badkeys")));
}

TEST(SolveEndToEnd, BadInput) {
  const SolveData& d = SolveData::Get();
  const Puppet puppet = ReadPuppet(d.puppet_dir);
  const ShotInfo shot = ReadShot(d.shot_dir);
  const MarkerLayout layout = ReadMarkerLayout(shot.Path(shot.markers), int(puppet.faces.rows()));
  const Tracks3d tracks = ReadTracks3d(shot.Path("markers_head.c3d"));
  // Unknown marker.
  Tracks3d bad = tracks;
  bad.markers[0] = "no_such_marker";
  EXPECT_INPUT_ERROR(MatchMarkers(puppet, layout, bad), "not in the marker layout");
  // A valid sample that is NaN.
  bad = tracks;
  int m = 0;
  while (!bad.Valid(3, m)) ++m;
  bad.xyz(3, 3 * m + 1) = std::numeric_limits<double>::quiet_NaN();
  bad.residual(3, m) = 0.0;
  EXPECT_INPUT_ERROR(MatchMarkers(puppet, layout, bad), "NaN");
  // Empty frame range.
  bad = tracks;
  bad.Resize(0, tracks.markers);
  EXPECT_INPUT_ERROR(MatchMarkers(puppet, layout, bad), "empty frame range");
  // Solve itself rejects an empty marker set.
  SolveMarkers empty;
  EXPECT_THROW(Solve(puppet, empty, SolveOptions()), InputError);

  // CLI: markers not in the layout -> exit code 2, nothing written.
  bad = tracks;
  bad.markers[0] = "no_such_marker";
  const std::string bad_path = JoinPath(d.root, "bad_markers.json");
  WriteTracks3dJson(bad_path, bad);
  const std::string out = JoinPath(d.root, "solve_bad");
  std::string log;
  EXPECT_EQ(RunCommand(SolveCommand(d, out, "--markers " + bad_path), &log), 2) << log;
  EXPECT_NE(log.find("not in the marker layout"), std::string::npos) << log;
  EXPECT_FALSE(FileExists(out));
  EXPECT_EQ(RunCommand(SolveCommand(d, out, "--window 0"), &log), 2) << log;
  EXPECT_EQ(RunCommand(SolveCommand(d, out, "--marker-filter -1"), &log), 2) << log;
  EXPECT_NE(log.find("--marker-filter"), std::string::npos) << log;
  EXPECT_EQ(RunCommand(SolveCommand(d, out, "--fill-gaps -1"), &log), 2) << log;
  EXPECT_NE(log.find("--fill-gaps"), std::string::npos) << log;
  EXPECT_EQ(RunCommand(SolveCommand(d, out, "--strain-smoothness-noise -0.1"), &log), 2) << log;
  EXPECT_NE(log.find("smoothness_noise_mm"), std::string::npos) << log;
  // The targets' weight sets the scale of the strain step's other terms: 0 is refused.
  EXPECT_EQ(RunCommand(SolveCommand(d, out, "--strain-target-weight 0"), &log), 2) << log;
  EXPECT_NE(log.find("strain.target_weight"), std::string::npos) << log;
  EXPECT_FALSE(FileExists(out));
}

// fit-mesh on the held-out shot's truth meshes (the trained puppet, not the rig that made them):
// at the rig's own floor (on this small actor the best strains at the truth pose leave 0.185 mm,
// bench/solver_diag's "truth θ, γ fit to truth"; fit-mesh, free to move the pose too, reaches
// 0.160), and the two-start projected pose step is never worse than the start from rest alone
// (FitMeshOptions::projected_open_first_iterations).
TEST(FitMeshEndToEnd, HeldOutShotMeshes) {
  const SolveData& d = SolveData::Get();
  const Puppet puppet = ReadPuppet(d.puppet_dir);
  const ClipMeshes truth =
      ReadClipMeshes(JoinPath(d.shot_dir, "truth/meshes.npy"), puppet.num_vertices());
  FitMeshOptions both, rest_only;
  rest_only.projected_open_first_iterations = 0;
  const FitMeshModel model = MakeFitMeshModel(puppet, both);
  double sum_both = 0, sum_rest = 0, worst_both = 0;
  const int F = truth.num_frames;
  ASSERT_GT(F, 0);
  for (int f = 0; f < F; ++f) {
    const Eigen::MatrixX3d target = truth.Frame(f);
    const FitMeshResult a = FitMesh(model, target, both), b = FitMesh(model, target, rest_only);
    const double ea = FaceMaskError(puppet, a.theta, a.gamma, target).mean_mm;
    const double eb = FaceMaskError(puppet, b.theta, b.gamma, target).mean_mm;
    sum_both += ea;
    sum_rest += eb;
    worst_both = std::max(worst_both, ea);
    EXPECT_LE(ea, eb + 0.01) << "frame " << f;
  }
  std::printf(
      "fit-mesh on %d held-out meshes: mean %.4f mm (worst frame %.4f) with both starts, %.4f mm "
      "from rest\n",
      F, sum_both / F, worst_both, sum_rest / F);
  EXPECT_LT(sum_both / F, 0.2);
}

}  // namespace
}  // namespace sinew
