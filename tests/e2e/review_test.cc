// End to end: synthetic actor and shot with plates -> `sinew review --truth`, jaw keys, and the
// command's clear errors (unknown camera, missing plate, no display).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>

#include "core/file.h"
#include "core/json.h"
#include "review/image_io.h"
#include "solver/jaw_keys.h"
#include "synth/synth_actor.h"
#include "synth/synth_shot.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

using testing::RunCommand;
using testing::SinewBinary;

struct ReviewData {
  static ReviewData& Get() {
    static ReviewData d;
    return d;
  }
  std::string root, actor_dir, shot_dir;

 private:
  ReviewData() {
    const char* base = std::getenv("SINEW_TEST_TMP");
    root = std::string(base ? base : std::filesystem::temp_directory_path().string()) + "/ReviewData-" +
           std::to_string(::getpid());
    std::filesystem::remove_all(root);
    synth::SynthActorOptions a;
    a.out_dir = JoinPath(root, "synth");
    a.face.vertices = 2000;
    a.face.seed = 11;
    a.frames = 48;
    a.threads = 2;
    synth::RunSynthActor(a);
    actor_dir = JoinPath(a.out_dir, "actor");
    synth::SynthShotOptions s;
    s.actor_dir = actor_dir;
    s.out_dir = shot_dir = JoinPath(root, "shot");
    s.frames = 12;
    s.cameras = 2;
    s.plates = true;
    s.width = 240;
    s.height = 400;
    s.seed = 3;
    s.threads = 2;
    synth::RunSynthShot(s);
  }
};

std::string Base() {
  const ReviewData& d = ReviewData::Get();
  return SinewBinary() + " -q review --actor " + d.actor_dir + " --shot " + d.shot_dir;
}

TEST(ReviewCli, TruthOfASyntheticShotInOneCommand) {
  testing::TempDir tmp;
  std::string out;
  const int rc = RunCommand(Base() + " --truth --out " + tmp.File("review") + " --every 3 --contact-sheet --video", &out);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("reviewed 12 frames"), std::string::npos) << out;
  EXPECT_NE(out.find("0 flagged frames"), std::string::npos) << out;
  EXPECT_TRUE(FileExists(tmp.File("review/report.html")));
  EXPECT_TRUE(FileExists(tmp.File("review/contact_sheet.png")));
  EXPECT_TRUE(FileExists(tmp.File("review/overlays/cam_left/000009.jpg")));
  EXPECT_FALSE(FileExists(tmp.File("review/overlays/cam_left/000001.jpg")));
  // The interactive page has every frame's plate, whatever --every is (tests/browser/ drives it).
  EXPECT_TRUE(FileExists(tmp.File("review/review.html")));
  EXPECT_TRUE(FileExists(tmp.File("review/page/cam_left/000001.jpg")));
  EXPECT_NE(out.find("interactive page: "), std::string::npos) << out;
  // The MP4 either exists or the run said why not.
  const bool mp4 = FileExists(tmp.File("review/video/cam_left.mp4"));
  EXPECT_TRUE(mp4 || out.find("MP4 video not written") != std::string::npos) << out;
  // The synthetic shot has pupil and teeth tracks and the truth matches them.
  const Json j = ReadJson(tmp.File("review/review.json"));
  int pupils = 0;
  for (const auto& cam : j["errors"].items()) {
    for (const Json& row : cam.value()) {
      for (const Json& e : row["pupil_px"]) {
        if (e.is_null()) continue;
        ++pupils;
        EXPECT_LT(e.get<double>(), 1.5);
      }
    }
  }
  EXPECT_GT(pupils, 10);
  // Overlays are drawn on the plates (the plate shows through: not a flat background).
  const cv::Mat overlay = ReadPlate(tmp.File("review/overlays/cam_left/000000.jpg"));
  cv::Scalar mean, sd;
  cv::meanStdDev(overlay, mean, sd);
  EXPECT_GT(sd[0], 0.05);
}

TEST(ReviewCli, BadInputsGiveExitCode2AndNameTheProblem) {
  const ReviewData& d = ReviewData::Get();
  testing::TempDir tmp;
  std::string out;
  EXPECT_EQ(RunCommand(Base() + " --truth --out " + tmp.File("a") + " --cameras cam_left,cam_nowhere", &out), 2);
  EXPECT_NE(out.find("cam_nowhere"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(Base() + " --truth --out " + tmp.File("b") + " --frames 5:40", &out), 2);
  EXPECT_NE(out.find("--frames"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(Base() + " --out " + tmp.File("c"), &out), 2);
  EXPECT_NE(out.find("--solve"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(Base() + " --truth --compare " + tmp.File("x") + " --out " + tmp.File("e"), &out), 2);
  EXPECT_NE(out.find("--compare: compares two solves"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(Base() + " --truth --page-scale 0 --out " + tmp.File("f"), &out), 2);
  EXPECT_NE(out.find("--page-scale"), std::string::npos) << out;
  // A copy of the shot with one plate missing.
  const std::string shot = tmp.File("shot");
  std::filesystem::copy(d.shot_dir, shot, std::filesystem::copy_options::recursive);
  std::filesystem::remove(JoinPath(shot, "plates/cam_left/000007.png"));
  EXPECT_EQ(RunCommand(SinewBinary() + " -q review --actor " + d.actor_dir + " --shot " + shot + " --truth --out " +
                           tmp.File("d"), &out), 2);
  EXPECT_NE(out.find("cam_left/000007.png"), std::string::npos) << out;
  EXPECT_FALSE(FileExists(tmp.File("d")));
}

TEST(ReviewCli, InteractiveWithoutADisplayFailsClearly) {
  std::string out;
  EXPECT_EQ(RunCommand("env -u DISPLAY -u WAYLAND_DISPLAY " + Base() + " --truth --interactive", &out), 2);
  EXPECT_NE(out.find("--interactive needs a display"), std::string::npos) << out;
}

TEST(ReviewCli, WritesJawKeysFromTheCommandLine) {
  testing::TempDir tmp;
  std::string out;
  ASSERT_EQ(RunCommand(Base() + " --truth --jaw-keys-out " + tmp.File("jaw_keys.json") + " --key 3:0.4,0,0.05 --key 8:0.1,0.2,0",
                       &out), 0) << out;
  JawKeys keys = ReadJawKeys(tmp.File("jaw_keys.json"));
  ASSERT_EQ(keys.size(), 2);
  EXPECT_EQ(keys.Find(3)->jaw_controls, Eigen::Vector3d(0.4, 0, 0.05));
  // Adding to the file keeps the earlier keys.
  ASSERT_EQ(RunCommand(Base() + " --truth --jaw-keys-out " + tmp.File("jaw_keys.json") + " --key 3:0.5,0,0", &out), 0) << out;
  keys = ReadJawKeys(tmp.File("jaw_keys.json"));
  ASSERT_EQ(keys.size(), 2);
  EXPECT_EQ(keys.Find(3)->jaw_controls, Eigen::Vector3d(0.5, 0, 0));
  EXPECT_EQ(RunCommand(Base() + " --truth --jaw-keys-out " + tmp.File("k.json") + " --key 99:0,0,0", &out), 2);
  EXPECT_NE(out.find("outside the shot's frames 0..11"), std::string::npos) << out;
  EXPECT_EQ(RunCommand(Base() + " --truth --jaw-keys-out " + tmp.File("k.json") + " --key 3:0,0", &out), 2);
  EXPECT_NE(out.find("FRAME:open,lateral,protrusion"), std::string::npos) << out;
}

}  // namespace
}  // namespace sinew
