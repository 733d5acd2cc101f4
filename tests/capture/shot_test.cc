// shot.json (capture/shot.h): reading, writing and plate file patterns.
#include "capture/shot.h"

#include <gtest/gtest.h>

#include "core/file.h"
#include "core/json.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

TEST(Shot, Nominal) {
  testing::TempDir tmp;
  ShotInfo s;
  s.name = "take";
  s.fps = 48;
  s.first_frame = -2;
  s.frame_count = 5;
  s.plates = {{"a", "plates/a/%06d.png"}, {"b", "b/%d_100%%.exr"}, {"c", "c/%4d.png"}};
  WriteShot(tmp.path(), s);
  const ShotInfo r = ReadShot(tmp.path());
  EXPECT_EQ(r.name, "take");
  EXPECT_EQ(r.fps, 48);
  EXPECT_EQ(r.first_frame, -2);
  EXPECT_EQ(r.frame_count, 5);
  EXPECT_EQ(r.plates, s.plates);
  // As printf would expand them.
  EXPECT_EQ(r.PlatePath("a", 1001), tmp.File("plates/a/001001.png"));
  EXPECT_EQ(r.PlatePath("a", -2), tmp.File("plates/a/-00002.png"));
  EXPECT_EQ(r.PlatePath("b", 7), tmp.File("b/7_100%.exr"));
  EXPECT_EQ(r.PlatePath("c", 12), tmp.File("c/  12.png"));
  EXPECT_INPUT_ERROR(r.PlatePath("d", 0), "no plates for camera 'd'");
}

// A plate pattern from shot.json went to snprintf as its format: "%s" or "%n" crashed the
// reader of any shot (found by tests/fuzz/shot_fuzz.cc). Patterns are checked on reading and
// expanded without printf.
TEST(Shot, PlatePatternsOtherThanOneIntegerAreRejected) {
  testing::TempDir tmp;
  for (const char* pattern : {"p/%s.png", "p/%n.png", "p/%d_%d.png", "p/frame.png", "p/%x.png",
                              "p/%100d.png", "p/%", "p/%-5d.png", "p/%ld.png"}) {
    Json j = MakeJsonDocument("sinew.shot", 1);
    j["fps"] = 24;
    j["frame_count"] = 3;
    j["plates"] = {{"cam", pattern}};
    WriteJson(tmp.File("shot.json"), j);
    EXPECT_INPUT_ERROR(ReadShot(tmp.path()),
                       std::string("shot.json.plates.cam: '") + pattern +
                           "': expected a file pattern with one frame number conversion");
  }
}

}  // namespace
}  // namespace sinew
