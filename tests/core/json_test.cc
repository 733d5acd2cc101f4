#include "core/json.h"

#include <gtest/gtest.h>

#include "core/file.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

using testing::ErrorOf;

TEST(Json, Nominal) {
  testing::TempDir tmp;
  Json j = MakeJsonDocument("sinew.test", 2);
  j["x"] = 1.5;
  j["v"] = {1, 2, 3};
  WriteJson(tmp.File("a.json"), j);
  const Json r = ReadJsonFormat(tmp.File("a.json"), "sinew.test", 2);
  EXPECT_EQ(r, j);
  JsonReader reader(r, "a.json");
  EXPECT_EQ(reader.Double("x"), 1.5);
  EXPECT_EQ(reader.Ints("v", 3), (std::vector<int>{1, 2, 3}));
  EXPECT_EQ(reader.Vector3("v"), Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(reader.Double("missing", 7.0), 7.0);
}

TEST(Json, RejectsUnknownFormatAndNewerVersion) {
  testing::TempDir tmp;
  WriteJson(tmp.File("a.json"), MakeJsonDocument("sinew.other", 1));
  EXPECT_NE(ErrorOf([&] { ReadJsonFormat(tmp.File("a.json"), "sinew.test", 1); })
                .find("field 'format' is \"sinew.other\", expected \"sinew.test\""),
            std::string::npos);
  WriteJson(tmp.File("b.json"), MakeJsonDocument("sinew.test", 3));
  EXPECT_NE(ErrorOf([&] { ReadJsonFormat(tmp.File("b.json"), "sinew.test", 2); })
                .find("version 3 is not supported"),
            std::string::npos);
  WriteFileAtomic(tmp.File("c.json"), "{\"version\": 1}");
  EXPECT_NE(ErrorOf([&] { ReadJsonFormat(tmp.File("c.json"), "sinew.test", 1); })
                .find("missing field 'format'"),
            std::string::npos);
}

TEST(Json, SyntaxErrorNamesLine) {
  testing::TempDir tmp;
  WriteFileAtomic(tmp.File("bad.json"), "{\n\"a\": 1,\n\"b\": ]\n}");
  const std::string e = ErrorOf([&] { ReadJson(tmp.File("bad.json")); });
  EXPECT_NE(e.find("bad.json:3: invalid JSON"), std::string::npos) << e;
}

TEST(Json, ReaderNamesFields) {
  const Json j = Json::parse(R"({"muscles": [{"name": "a", "points": [1, "x"]}]})");
  JsonReader r(j, "muscles.json");
  EXPECT_EQ(ErrorOf([&] { r.At("muscles").At(0).Doubles("points"); }),
            "muscles.json.muscles[0].points[1]: expected a number");
  EXPECT_EQ(ErrorOf([&] { r.At("muscles").At(0).String("side"); }),
            "muscles.json.muscles[0].side: missing field");
  EXPECT_EQ(ErrorOf([&] { r.At("muscles").At(0).Int("name"); }),
            "muscles.json.muscles[0].name: expected an integer");
  EXPECT_EQ(ErrorOf([&] { r.At("muscles").At(3); }), "muscles.json.muscles[3]: expected an element");
}

}  // namespace
}  // namespace sinew

namespace sinew {
namespace {
TEST(Json, OutOfRangeNumberIsInputError) {
  testing::TempDir tmp;
  WriteFileAtomic(tmp.File("big.json"), "{\"x\": 1e999}");
  EXPECT_THROW(ReadJson(tmp.File("big.json")), InputError);
}

// Integers beyond int used to wrap (4294967297 read as frame_count 1, version 2^32 + 1 as 1).
TEST(Json, IntegersOutsideIntAreRejectedNotWrapped) {
  const Json j = Json::parse(
      R"({"a": 4294967297, "b": -2147483649, "c": 2147483647, "d": -2147483648,
          "e": 18446744073709551615, "v": [1, 4294967296]})");
  JsonReader r(j, "f.json");
  EXPECT_EQ(ErrorOf([&] { r.Int("a"); }), "f.json.a: expected an integer");
  EXPECT_EQ(ErrorOf([&] { r.Int("b"); }), "f.json.b: expected an integer");
  EXPECT_EQ(ErrorOf([&] { r.Int("e"); }), "f.json.e: expected an integer");
  EXPECT_EQ(r.Int("c"), 2147483647);
  EXPECT_EQ(r.Int("d"), -2147483648);
  EXPECT_EQ(ErrorOf([&] { r.Ints("v"); }), "f.json.v[1]: expected an integer");
  EXPECT_EQ(ErrorOf([&] { CheckJsonFormat(Json::parse(R"({"format": "x", "version": 4294967297})"),
                                          "x", 1, "g.json"); }),
            "g.json: missing integer field 'version'");
}
}  // namespace
}  // namespace sinew
