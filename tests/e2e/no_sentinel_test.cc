// No silent failure, over every command of a small pipeline: each stage exits 0, and no report,
// --json output or printed line carries a sentinel number (-1, or a magnitude of 1e30 and more)
// where a value is missing; missing values are null or absent.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <regex>
#include <string>
#include <vector>

#include "capture/marker_layout.h"
#include "capture/shot_import.h"
#include "capture/tracks.h"
#include "core/file.h"
#include "core/json.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

using testing::RunCommand;
using testing::SinewBinary;

// The printed text has no "-1" or "1e30"-like number standing alone.
std::string FindPrintedSentinel(const std::string& text) {
  static const std::regex sentinel(R"((^|[\s=:(\[,])(-1(\.0+)?|-?1(\.0+)?e\+?(3\d|[4-9]\d|\d{3})|-?inf)(?=$|[\s,;)\]]))",
                                   std::regex::icase);
  std::smatch m;
  if (!std::regex_search(text, m, sentinel)) return "";
  const size_t begin = text.rfind('\n', m.position(0));
  const size_t end = text.find('\n', m.position(0) + 1);
  return text.substr(begin == std::string::npos ? 0 : begin + 1,
                     end == std::string::npos ? std::string::npos : end - begin - 1);
}

TEST(NoSentinel, EveryCommandOfASmallPipeline) {
  testing::TempDir tmp;
  const std::string sinew = SinewBinary() + " -q ";
  std::vector<std::string> json_outputs;  // reports and --json output, by path
  auto run = [&](const std::string& args, const std::string& stdout_json = "") {
    std::string out;
    // Standard output to the JSON file, standard error to the log.
    const std::string command =
        stdout_json.empty() ? sinew + args : "(" + sinew + args + " > " + tmp.File(stdout_json) + ")";
    const int rc = RunCommand(command, &out);
    EXPECT_EQ(rc, 0) << command << "\n" << out;
    EXPECT_EQ(FindPrintedSentinel(out), "") << command << "\n" << out;
    if (!stdout_json.empty()) {
      const std::string text = ReadFileToString(tmp.File(stdout_json));
      EXPECT_EQ(FindPrintedSentinel(text), "") << command;
      json_outputs.push_back(tmp.File(stdout_json));
    }
    return rc == 0;
  };
  const std::string a = tmp.File("synth"), actor = a + "/actor", shot = tmp.File("shot");
  const std::string puppet = tmp.File("puppet"), solve = tmp.File("solve");
  ASSERT_TRUE(run("synth actor --variant B --vertices 1500 --frames 100 --threads 2 --out " + a));
  ASSERT_TRUE(run("synth shot --plates --frames 12 --width 240 --height 400 --threads 2 --actor " + a +
                  " --out " + shot));
  ASSERT_TRUE(run("train --ae-epochs 10 --jaw-rbf-neurons 10 --prior-rank 10 --facs-shapes 20 "
                  "--threads 2 --actor " + actor + " --dataset " + a + "/dataset --out " + puppet));
  ASSERT_TRUE(run("track --threads 2 --shot " + shot + " --actor " + actor));
  ASSERT_TRUE(run("triangulate --shot " + shot + " --actor " + actor));
  ASSERT_TRUE(run("solve --write-meshes --threads 2 --puppet " + puppet + " --shot " + shot +
                  " --out " + solve));
  run("eval --json --solve " + solve + " --shot " + shot + " --puppet " + puppet, "eval.json");
  run("eval --solve " + solve + " --shot " + shot + " --puppet " + puppet);
  run("export --format gltf --puppet " + puppet + " --solve " + solve + " --actor " + actor +
      " --out " + tmp.File("anim.glb"));
  run("review --every 4 --contact-sheet --threads 2 --actor " + actor + " --puppet " + puppet +
      " --shot " + shot + " --solve " + solve + " --out " + tmp.File("review"));
  run("fit-mesh --threads 2 --puppet " + puppet + " --mesh " + actor + "/neutral.obj --out " +
      tmp.File("fit.json"));
  run("info --json " + shot + "/markers3d.c3d", "info_c3d.json");
  run("info --json " + solve + "/meshes.npy", "info_npy.json");
  run("info --json " + solve + "/solve_report.json", "info_json.json");

  // Markers with no valid sample on any frame: nothing to solve from is an error, not curves.
  {
    Tracks3d none = ReadTracks3d(shot + "/markers_head.c3d");
    none.Resize(none.num_frames(), none.markers);
    WriteTracks3d(tmp.File("no_valid_markers.c3d"), none);
    std::string out;
    EXPECT_EQ(RunCommand(sinew + "solve --puppet " + puppet + " --shot " + shot + " --out " +
                             tmp.File("solve_none") + " --markers " + tmp.File("no_valid_markers.c3d"),
                         &out), 2) << out;
    EXPECT_NE(out.find("no marker is visible on any of the 12 frames"), std::string::npos) << out;
    EXPECT_FALSE(FileExists(tmp.File("solve_none/curves.json")));
  }

  // Frames 4 to 6 without a marker: a partial failure, solved from their neighbours, counted in
  // the report and printed, not a -1 residual.
  {
    Tracks3d gap = ReadTracks3d(shot + "/markers_head.c3d");
    for (int f = 4; f <= 6; ++f)
      for (int k = 0; k < gap.num_markers(); ++k) gap.Invalidate(f, k);
    WriteTracks3d(tmp.File("gap.c3d"), gap);
    std::string out;
    EXPECT_EQ(RunCommand(SinewBinary() + " solve --threads 2 --puppet " + puppet + " --shot " + shot + " --out " +
                             tmp.File("solve_gap") + " --markers " + tmp.File("gap.c3d"),
                         &out), 0) << out;
    EXPECT_NE(out.find("warning: 3 of 12 frames had no usable marker (first: frame " +
                       std::to_string(gap.first_frame + 4) + ")"),
              std::string::npos)
        << out;
    EXPECT_EQ(FindPrintedSentinel(out), "") << out;
    const Json report = ReadJson(tmp.File("solve_gap/solve_report.json"));
    EXPECT_EQ(report["summary"]["frames_without_markers"], Json({4, 5, 6})) << report["summary"].dump();
    EXPECT_EQ(testing::FindSentinel(report), "");
    EXPECT_TRUE(report["summary"]["per_frame"][5]["marker_residual_mm"].is_null());
  }

  // The studio paths: a delivered head and scans, and labelled markers with a name map.
  ASSERT_TRUE(run("synth export-obj --units cm --threads 2 --actor " + a + " --out " +
                  tmp.File("delivery")));
  run("actor import --units cm --neutral " + tmp.File("delivery/neutral.obj") + " --parts " +
      tmp.File("delivery/parts") + " --landmarks " + tmp.File("delivery/landmarks.json") +
      " --out " + tmp.File("imported_actor"));
  run("dataset import --units cm --threads 2 --actor " + tmp.File("imported_actor") + " --meshes '" +
      tmp.File("delivery") + "/clips/*/frame_*.obj' --poses " + tmp.File("delivery/poses.json") +
      " --out " + tmp.File("imported_dataset"));
  MarkerNameMap map;
  for (const std::string& name : ReadMarkerLayout(actor + "/markers.json").Names()) map.map[name] = name;
  WriteMarkerNameMap(tmp.File("name_map.json"), map);
  run("shot import --out " + tmp.File("imported_shot") + " --tracks " + shot +
      "/markers3d.c3d --name-map " + tmp.File("name_map.json") + " --markers " + actor +
      "/markers.json");
  // Head space without the actor's neutral: nothing to check the markers against.
  MakeDirectories(tmp.File("bare"));
  WriteMarkerLayout(tmp.File("bare/markers.json"), ReadMarkerLayout(actor + "/markers.json"));
  run("shot import --space head --out " + tmp.File("imported_head") + " --tracks " + shot +
      "/markers_head.c3d --name-map " + tmp.File("name_map.json") + " --markers " +
      tmp.File("bare/markers.json"));

  // Every report the stages wrote, wherever it is.
  for (const auto& entry : std::filesystem::recursive_directory_iterator(tmp.path())) {
    const std::string name = entry.path().filename().string();
    if (name.size() > 12 && name.substr(name.size() - 12) == "_report.json") {
      json_outputs.push_back(entry.path().string());
    }
  }
  for (const std::string& f : {shot + "/head_from_rig.json", tmp.File("review/review.json"),
                               tmp.File("fit.json")}) {
    json_outputs.push_back(f);
  }
  std::vector<std::string> names;
  for (const std::string& path : json_outputs) {
    ASSERT_TRUE(FileExists(path)) << path;
    names.push_back(std::filesystem::path(path).filename().string());
    EXPECT_EQ(testing::FindSentinel(ReadJson(path)), "") << path;
  }
  // The reports this test is about are all there.
  for (const char* expected : {"train_report.json", "solve_report.json", "import_report.json",
                               "shot_import_report.json", "review.json", "head_from_rig.json",
                               "eval.json", "fit.json"}) {
    EXPECT_NE(std::find(names.begin(), names.end(), expected), names.end()) << expected;
  }
  // Training stages that measure no vertex error have null errors, not 0.
  // Named: a range-for over ReadJson(...)["stages"] would read the temporary after its end.
  const Json train_report = ReadJson(puppet + "/train_report.json");
  for (const Json& stage : train_report["stages"]) {
    if (stage["name"] == "autoencoder") {
      EXPECT_TRUE(stage["train"]["mean_mm"].is_null()) << stage.dump();
      EXPECT_EQ(stage["train"]["samples"], 0) << stage.dump();
    }
  }
  const Json head = ReadJson(tmp.File("imported_head/shot_import_report.json"));
  EXPECT_TRUE(head["checks"]["scale_ratio"].is_null()) << head["checks"];
}

TEST(NoSentinel, PrintedSentinelsAreFound) {
  EXPECT_EQ(FindPrintedSentinel("rms 0.25 mm\nmedian -1 mm\n"), "median -1 mm");
  EXPECT_EQ(FindPrintedSentinel("x=-1.0"), "x=-1.0");
  EXPECT_EQ(FindPrintedSentinel("cost 1e+30"), "cost 1e+30");
  EXPECT_EQ(FindPrintedSentinel("error inf mm"), "error inf mm");
  EXPECT_EQ(FindPrintedSentinel("-1.25 mm, frames 0..-10, -12, 1e+3, 2e30x, 0.1e-31, info"), "");
}

}  // namespace
}  // namespace sinew
