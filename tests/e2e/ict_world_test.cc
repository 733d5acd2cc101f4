// The real-face world end to end (issues 22, 23), as a studio's delivery would go: `sinew synth
// actor --face ict` → `actor import` (the whole head, parts file, landmark ids, jaw-open shape) →
// `dataset import` → `train` → `synth shot --face ict` (labelled C3D + name map) → `shot import`
// → `solve` (sinew and the FACS baseline) → `eval`. A small world (600 dataset frames, a 60-frame
// shot) so it runs in CI; skips without ../shared/data/ict.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>

#include "core/file.h"
#include "core/json.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

using testing::RunCommand;
using testing::SinewBinary;

std::string IctDir() {
  const std::string shared = testing::SharedDataDir();
  const std::string dir = shared.empty() ? "" : JoinPath(shared, "ict");
  return !dir.empty() && FileExists(JoinPath(dir, "generic_neutral_mesh.obj")) ? dir : "";
}

TEST(IctWorldEndToEnd, DeliveryImportTrainSolveEval) {
  if (IctDir().empty()) GTEST_SKIP() << "../shared/data/ict is not present";
  const char* base = std::getenv("SINEW_TEST_TMP");
  const std::string root = std::string(base ? base : std::filesystem::temp_directory_path().string()) +
                           "/IctWorld-" + std::to_string(::getpid());
  std::filesystem::remove_all(root);
  MakeDirectories(root);
  const std::string bin = SinewBinary() + " -q ";
  const std::string w = JoinPath(root, "world"), d = JoinPath(w, "delivery"), actor = JoinPath(root, "actor");
  const std::string dataset = JoinPath(root, "dataset"), puppet = JoinPath(root, "puppet");
  const std::string shot0 = JoinPath(root, "shot0"), shot = JoinPath(root, "shot");
  std::string out;
  auto run = [&](const std::string& cmd) {
    const int rc = RunCommand(cmd, &out);
    EXPECT_EQ(rc, 0) << cmd << "\n" << out;
    return rc == 0;
  };
  ASSERT_TRUE(run(bin + "synth actor --face ict --ict " + IctDir() + " --person 3 --frames 600 --out " + w));
  ASSERT_TRUE(run(bin + "actor import --units cm --mesh " + d + "/head.obj --head-parts " + d +
                  "/head_parts.json --landmarks " + d + "/landmarks.json --jaw-open " + d +
                  "/jaw_open.obj --preview-height 0 --out " + actor));
  ASSERT_TRUE(run(bin + "dataset import --actor " + actor + " --meshes '" + d + "/clips/*/meshes.npy' --poses " + d +
                  "/poses.json --out " + dataset));
  ASSERT_TRUE(run(bin + "train --actor " + actor + " --dataset " + dataset + " --ae-epochs 60 --out " + puppet));
  ASSERT_TRUE(run(bin + "synth shot --face ict --world " + w + " --markers " + actor + "/markers.json --frames 60 --out " +
                  shot0));
  ASSERT_TRUE(run(bin + "shot import --tracks " + shot0 + "/delivery/markers.c3d --name-map " + shot0 +
                  "/delivery/name_map.json --markers " + actor + " --space head --out " + shot));
  std::filesystem::copy(JoinPath(shot0, "truth"), JoinPath(shot, "truth"), std::filesystem::copy_options::recursive);
  auto solve_error = [&](const std::string& name, const std::string& extra) {
    const std::string solve = JoinPath(root, name);
    if (!run(bin + "solve --puppet " + puppet + " --shot " + shot + " --window 30 --overlap 8 --out " + solve + " " +
             extra))
      return Json();
    std::string json;
    EXPECT_EQ(RunCommand(SinewBinary() + " eval --json --solve " + solve + " --shot " + shot + " --puppet " + puppet +
                             " 2>/dev/null",
                         &json),
              0)
        << json;
    return Json::parse(json);
  };
  const Json sinew = solve_error("solve", "");
  const Json facs = solve_error("facs", "--baseline facs");
  ASSERT_TRUE(sinew.contains("solve_vertex_error") && facs.contains("solve_vertex_error"));
  const double s = sinew["solve_vertex_error"]["mean_mm"].get<double>();
  const double f = facs["solve_vertex_error"]["mean_mm"].get<double>();
  const double t = sinew["target_vertex_error"]["mean_mm"].get<double>();
  std::printf("ICT world, 60 frames: sinew %.3f mm, FACS %.3f mm, pseudo-inverse targets %.3f mm\n", s, f, t);
  // On a held-out shot of the real-face world sinew beats the FACS baseline and its own
  // pseudo-inverse targets (0.159 against 0.171 and 0.252 mm when this was written; with the
  // autoencoder in M(θ, γ), the 80 mm locality radius and σ_n 0.5 it was 2.2–2.5× FACS).
  EXPECT_LT(s, f);
  EXPECT_LT(s, t);
  EXPECT_LT(f, 1.0);
  // The markers' 0.2 mm noise is above the gate: each window fits its own strain prior, and that
  // beats the training strains' Gaussian (measured: 0.118 against 0.125 mm).
  EXPECT_TRUE(ReadJson(JoinPath(root, "solve/solve_report.json"))["summary"]["window_prior"].get<bool>());
  const Json training = solve_error("training_prior", "--no-window-prior");
  ASSERT_TRUE(training.contains("solve_vertex_error"));
  const double st = training["solve_vertex_error"]["mean_mm"].get<double>();
  std::printf("strain prior: each window's %.3f mm, the training strains' %.3f mm\n", s, st);
  EXPECT_LT(s, st);
  std::filesystem::remove_all(root);
}

}  // namespace
}  // namespace sinew
