#include "solver/jaw_keys.h"

#include <gtest/gtest.h>

#include "core/file.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

TEST(JawKeys, Nominal) {
  testing::TempDir tmp;
  JawKeys keys;
  keys.Set(30, Eigen::Vector3d(0.4, -0.1, 0.05));
  keys.Set(12, Eigen::Vector3d(0.1, 0.0, 0.0));
  keys.Set(30, Eigen::Vector3d(0.5, -0.1, 0.05));  // replaces
  ASSERT_EQ(keys.size(), 2);
  EXPECT_EQ(keys.keys[0].frame, 12);
  EXPECT_EQ(keys.Find(30)->jaw_controls, Eigen::Vector3d(0.5, -0.1, 0.05));
  EXPECT_EQ(keys.Find(31), nullptr);
  WriteJawKeys(tmp.File("jaw_keys.json"), keys);
  const JawKeys back = ReadJawKeys(tmp.File("jaw_keys.json"));
  ASSERT_EQ(back.size(), 2);
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(back.keys[i].frame, keys.keys[i].frame);
    EXPECT_EQ(back.keys[i].jaw_controls, keys.keys[i].jaw_controls);  // exact round trip
  }
  EXPECT_EQ(back.controls, keys.controls);
  EXPECT_TRUE(keys.Remove(12));
  EXPECT_FALSE(keys.Remove(12));
}

TEST(JawKeys, ParsesTheCommandLineForm) {
  const JawKey k = ParseJawKey("120:0.4,0,-0.05");
  EXPECT_EQ(k.frame, 120);
  EXPECT_EQ(k.jaw_controls, Eigen::Vector3d(0.4, 0, -0.05));
  for (const char* bad : {"120", "120:0.4,0", "120:0.4,0,0,1", "x:0,0,0", ":0,0,0", "12:0,nan,0", "12:0,,0", "12:0,0,0,"}) {
    EXPECT_INPUT_ERROR(ParseJawKey(bad), "FRAME:open,lateral,protrusion");
  }
}

TEST(JawKeys, BadFilesNameTheField) {
  testing::TempDir tmp;
  WriteFileAtomic(tmp.File("a.json"), R"({"format": "sinew.jaw_keys", "version": 1, "keys": [{"frame": 3}]})");
  EXPECT_INPUT_ERROR(ReadJawKeys(tmp.File("a.json")), "jaw_controls");
  WriteFileAtomic(tmp.File("b.json"), R"({"format": "sinew.jaw_keys", "version": 1,
    "keys": [{"frame": 3, "jaw_controls": [0, 0, 0]}, {"frame": 3, "jaw_controls": [1, 0, 0]}]})");
  EXPECT_INPUT_ERROR(ReadJawKeys(tmp.File("b.json")), "frame 3 appears twice");
  WriteFileAtomic(tmp.File("c.json"), R"({"format": "sinew.jaw_keys", "version": 2, "keys": []})");
  EXPECT_INPUT_ERROR(ReadJawKeys(tmp.File("c.json")), "version");
  WriteFileAtomic(tmp.File("d.json"), R"({"format": "sinew.curves", "version": 1, "keys": []})");
  EXPECT_INPUT_ERROR(ReadJawKeys(tmp.File("d.json")), "sinew.jaw_keys");
  WriteFileAtomic(tmp.File("e.json"), R"({"format": "sinew.jaw_keys", "version": 1, "controls": ["open", "open", "x"], "keys": []})");
  EXPECT_INPUT_ERROR(ReadJawKeys(tmp.File("e.json")), "controls");
}

TEST(JawKeys, CheckAgainstTheShotAndRanges) {
  JawKeys keys;
  keys.Set(5, Eigen::Vector3d(0.2, 0, 0));
  keys.CheckAgainst("keys", 0, 10);
  EXPECT_INPUT_ERROR(keys.CheckAgainst("keys", 6, 10), "outside the shot's frames 6..15");
  EXPECT_INPUT_ERROR(keys.CheckAgainst("keys", 0, 10, {{0.3, 1}, {-1, 1}, {-1, 1}}), "open = 0.2 is outside its range");
}

}  // namespace
}  // namespace sinew
