#include "export/curves.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <sstream>

#include "core/error.h"
#include "core/file.h"
#include "core/random.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

constexpr double kPi = 3.14159265358979323846;

Curves MakeCurves(int frames, uint64_t seed) {
  Random rng(seed);
  Curves c;
  c.fps = 60;
  c.first_frame = 1001;
  c.channels = {StrainChannel("zygomaticus_major_L"), StrainChannel("orbicularis_oris_U"),
                JawChannel("open"), JawChannel("lateral"), JawChannel("protrusion"),
                EyeChannel("left", "yaw"), EyeChannel("left", "pitch"),
                EyeChannel("right", "yaw"), EyeChannel("right", "pitch")};
  c.values.resize(frames, c.channels.size());
  for (int i = 0; i < c.values.size(); ++i) c.values.data()[i] = rng.Normal() * 0.1;
  c.values(0, 0) = 1e-300;  // Extremes survive the text formats.
  c.values(1, 0) = -123456.789012345678;
  c.provenance = {{"sinew_version", "0.1.0"}, {"puppet_hash", "abc123"}, {"options", {{"window", 240}}}};
  return c;
}

// ----- A strict .anim grammar check, written independently of the library's reader. -----
// Grammar (animImportExport 1.1, as sinew writes it):
//   file    := header* curve*
//   header  := WORD VALUE ';'        (animVersion, mayaVersion, timeUnit, linearUnit, angularUnit,
//                                     startTime, endTime)
//   curve   := 'anim' ATTR LEAF NODE INT INT INT ';' 'animData' '{' setting* keys '}'
//   setting := WORD VALUE ';'        (input, output, weighted, preInfinity, postInfinity)
//   keys    := 'keys' '{' key* '}'
//   key     := TIME VALUE ITAN OTAN LOCK WLOCK BREAKDOWN ';'   (exactly 7 fields)
// Every line without a brace ends with ';', braces balance, key times strictly increase.
struct ParsedAnim {
  std::map<std::string, std::string> header;
  std::vector<std::string> attributes;
  std::vector<std::string> nodes;
  std::vector<std::map<std::string, std::string>> settings;
  std::vector<std::vector<std::pair<double, double>>> keys;
};

std::vector<std::string> Words(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> w;
  std::string s;
  while (in >> s) w.push_back(s);
  return w;
}

bool IsNumber(const std::string& s) {
  char* end = nullptr;
  std::strtod(s.c_str(), &end);
  return !s.empty() && end == s.c_str() + s.size();
}

ParsedAnim StrictParseAnim(const std::string& text) {
  ParsedAnim p;
  std::istringstream in(text);
  std::string line;
  int depth = 0, line_no = 0;
  enum { kHeader, kCurveLine, kAnimData, kSettings, kKeys } state = kHeader;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string at = "line " + std::to_string(line_no) + " '" + line + "': ";
    std::vector<std::string> w = Words(line);
    if (w.empty()) continue;
    const bool brace = line.find('{') != std::string::npos || line.find('}') != std::string::npos;
    if (!brace) {
      if (w.back().back() != ';') throw std::runtime_error(at + "does not end with ';'");
      w.back().pop_back();
      if (w.back().empty()) w.pop_back();
      if (std::count(line.begin(), line.end(), ';') != 1) {
        throw std::runtime_error(at + "expected exactly one ';' per statement line");
      }
    }
    switch (state) {
      case kHeader:
      case kCurveLine:
        if (w[0] == "anim") {
          if (w.size() != 7) throw std::runtime_error(at + "anim line needs 6 fields");
          for (int i = 4; i < 7; ++i) {
            if (!IsNumber(w[i])) throw std::runtime_error(at + "row/children/index not numbers");
          }
          if (w[1] != w[2]) throw std::runtime_error(at + "attribute and leaf differ");
          p.attributes.push_back(w[1]);
          p.nodes.push_back(w[3]);
          p.settings.emplace_back();
          p.keys.emplace_back();
          state = kAnimData;
        } else if (state == kHeader && !brace && w.size() == 2) {
          p.header[w[0]] = w[1];
        } else {
          throw std::runtime_error(at + "unexpected");
        }
        break;
      case kAnimData:
        if (w.size() != 2 || w[0] != "animData" || w[1] != "{") {
          throw std::runtime_error(at + "expected 'animData {'");
        }
        ++depth;
        state = kSettings;
        break;
      case kSettings:
        if (w.size() == 2 && w[0] == "keys" && w[1] == "{") {
          ++depth;
          state = kKeys;
        } else if (w.size() == 1 && w[0] == "}") {
          if (--depth != 0) throw std::runtime_error(at + "unbalanced braces");
          state = kCurveLine;
        } else if (!brace && w.size() == 2) {
          p.settings.back()[w[0]] = w[1];
        } else {
          throw std::runtime_error(at + "bad animData statement");
        }
        break;
      case kKeys:
        if (w.size() == 1 && w[0] == "}") {
          --depth;
          state = kSettings;
          break;
        }
        if (brace || w.size() != 7) throw std::runtime_error(at + "a key needs 7 fields");
        if (!IsNumber(w[0]) || !IsNumber(w[1])) throw std::runtime_error(at + "key time/value");
        for (int i : {2, 3}) {
          static const std::set<std::string> kTangents = {"spline", "linear", "fast", "slow",
                                                          "flat", "step", "clamped", "fixed",
                                                          "plateau", "auto"};
          if (!kTangents.count(w[i])) throw std::runtime_error(at + "unknown tangent " + w[i]);
        }
        for (int i : {4, 5, 6}) {
          if (w[i] != "0" && w[i] != "1") throw std::runtime_error(at + "lock flags must be 0/1");
        }
        if (!p.keys.back().empty() && std::stod(w[0]) <= p.keys.back().back().first) {
          throw std::runtime_error(at + "key times not increasing");
        }
        p.keys.back().emplace_back(std::stod(w[0]), std::stod(w[1]));
        break;
    }
  }
  if (depth != 0 || (state != kCurveLine && state != kHeader)) {
    throw std::runtime_error("unterminated block at end of file");
  }
  return p;
}

TEST(Curves, Nominal) {
  const Curves c = MakeCurves(5, 1);
  EXPECT_NO_THROW(c.Check());
  EXPECT_EQ(c.num_frames(), 5);
  EXPECT_EQ(c.last_frame(), 1005);
  EXPECT_EQ(c.ChannelIndex("jaw/open"), 2);
  EXPECT_EQ(c.ChannelIndex("jaw/nope"), -1);
  EXPECT_EQ(EyeChannel("right", "pitch"), "eye_right/pitch");
  EXPECT_EQ(ChannelUnitOf("eye_left/yaw"), ChannelUnit::kAngle);
  EXPECT_EQ(ChannelUnitOf("strain/frontalis_L"), ChannelUnit::kUnitless);
  EXPECT_EQ(ChannelUnitOf("jaw/open"), ChannelUnit::kUnitless);
  EXPECT_EQ(AnimAttributeName("strain/zygomaticus_major_L"), "strain_zygomaticus_major_L");
  EXPECT_EQ(AnimAttributeName("9a-b"), "_9a_b");
  EXPECT_EQ(MayaTimeUnit(60), "ntscf");
  EXPECT_EQ(MayaTimeUnit(24), "film");
  EXPECT_EQ(MayaTimeUnit(30), "ntsc");
  EXPECT_EQ(MayaTimeUnit(120), "120fps");
  EXPECT_EQ(MayaTimeUnit(30000.0 / 1001), "29.97fps");
  for (double fps : {15.0, 24.0, 25.0, 30.0, 48.0, 50.0, 60.0, 100.0, 120.0, 24000.0 / 1001}) {
    EXPECT_EQ(FpsFromMayaTimeUnit(MayaTimeUnit(fps)), fps);
  }
}

TEST(Curves, JsonRoundTrip) {
  testing::TempDir tmp;
  const Curves c = MakeCurves(37, 2);
  WriteCurvesJson(tmp.File("curves.json"), c);
  const Curves r = ReadCurvesJson(tmp.File("curves.json"));
  EXPECT_EQ(r.fps, c.fps);
  EXPECT_EQ(r.first_frame, c.first_frame);
  EXPECT_EQ(r.channels, c.channels);
  EXPECT_EQ(r.values, c.values);  // Bit-exact.
  EXPECT_EQ(r.provenance, c.provenance);
  const Json j = ReadJson(tmp.File("curves.json"));
  EXPECT_EQ(j["format"], "sinew.curves");
  EXPECT_EQ(j["version"], 1);
  EXPECT_EQ(j["frame_count"], 37);
}

TEST(Curves, CsvRoundTrip) {
  testing::TempDir tmp;
  Curves c = MakeCurves(23, 3);
  c.first_frame = -4;
  c.fps = 48;
  WriteCurvesCsv(tmp.File("curves.csv"), c);
  const std::string text = ReadFileToString(tmp.File("curves.csv"));
  EXPECT_EQ(text.substr(0, text.find('\n')),
            "frame,strain/zygomaticus_major_L,strain/orbicularis_oris_U,jaw/open,jaw/lateral,"
            "jaw/protrusion,eye_left/yaw,eye_left/pitch,eye_right/yaw,eye_right/pitch");
  const Curves r = ReadCurvesCsv(tmp.File("curves.csv"), 48);
  EXPECT_EQ(r.fps, 48);
  EXPECT_EQ(r.first_frame, -4);
  EXPECT_EQ(r.channels, c.channels);
  EXPECT_EQ(r.values, c.values);  // Shortest exact text form.
  // CRLF line endings and a trailing blank line are accepted.
  std::string crlf;
  for (char ch : text) crlf += ch == '\n' ? std::string("\r\n") : std::string(1, ch);
  WriteFileAtomic(tmp.File("crlf.csv"), crlf + "\r\n");
  EXPECT_EQ(ReadCurvesCsv(tmp.File("crlf.csv"), 48).values, c.values);
}

TEST(Curves, AnimFollowsTheGrammar) {
  testing::TempDir tmp;
  const Curves c = MakeCurves(12, 4);
  WriteCurvesAnim(tmp.File("curves.anim"), c);
  const std::string text = ReadFileToString(tmp.File("curves.anim"));
  ParsedAnim p;
  ASSERT_NO_THROW(p = StrictParseAnim(text)) << text.substr(0, 2000);
  EXPECT_EQ(p.header["animVersion"], "1.1");
  EXPECT_EQ(p.header["mayaVersion"], "2024");
  EXPECT_EQ(p.header["timeUnit"], "ntscf");
  EXPECT_EQ(p.header["linearUnit"], "mm");
  EXPECT_EQ(p.header["angularUnit"], "deg");
  EXPECT_EQ(p.header["startTime"], "1001");
  EXPECT_EQ(p.header["endTime"], "1012");
  ASSERT_EQ(p.attributes.size(), c.channels.size());
  for (size_t i = 0; i < c.channels.size(); ++i) {
    SCOPED_TRACE(c.channels[i]);
    EXPECT_EQ(p.attributes[i], AnimAttributeName(c.channels[i]));
    EXPECT_EQ(p.nodes[i], "sinew_face");
    const bool angle = c.channels[i].rfind("eye_", 0) == 0;
    EXPECT_EQ(p.settings[i]["input"], "time");
    EXPECT_EQ(p.settings[i]["output"], angle ? "angular" : "unitless");
    EXPECT_EQ(p.settings[i]["weighted"], "0");
    EXPECT_EQ(p.settings[i]["preInfinity"], "constant");
    EXPECT_EQ(p.settings[i]["postInfinity"], "constant");
    ASSERT_EQ(p.keys[i].size(), 12u);
    for (int t = 0; t < 12; ++t) {
      EXPECT_EQ(p.keys[i][t].first, 1001 + t);
      const double expected = angle ? c.values(t, i) * 180 / kPi : c.values(t, i);
      EXPECT_NEAR(p.keys[i][t].second, expected, 1e-12 * (1 + std::abs(expected)));
    }
  }
  // The library's reader maps attributes back to channels and degrees back to radians.
  const Curves r = ReadCurvesAnim(tmp.File("curves.anim"), c.channels);
  EXPECT_EQ(r.fps, 60);
  EXPECT_EQ(r.first_frame, 1001);
  EXPECT_EQ(r.channels, c.channels);
  EXPECT_LT((r.values - c.values).cwiseAbs().maxCoeff(), 1e-12);
  // Without channel names, the attribute names come back.
  EXPECT_EQ(ReadCurvesAnim(tmp.File("curves.anim")).channels[5], "eye_left_yaw");

  // Radians and a custom node.
  AnimExportOptions options;
  options.angular_unit = AngularUnit::kRadians;
  options.node = "face_ctrl";
  WriteCurvesAnim(tmp.File("rad.anim"), c, options);
  p = StrictParseAnim(ReadFileToString(tmp.File("rad.anim")));
  EXPECT_EQ(p.header["angularUnit"], "rad");
  EXPECT_EQ(p.nodes[0], "face_ctrl");
  EXPECT_EQ(p.keys[5][3].second, c.values(3, 5));
  EXPECT_EQ(ReadCurvesAnim(tmp.File("rad.anim"), c.channels).values, c.values);
}

TEST(Curves, StrictParserRejectsBrokenAnim) {
  // The checker itself must catch what it claims to.
  const std::string good =
      "animVersion 1.1;\nmayaVersion 2024;\ntimeUnit ntscf;\nanim a a n 0 0 0;\nanimData {\n"
      "  input time;\n  output unitless;\n  keys {\n    1 0.5 linear linear 1 1 0;\n"
      "    2 0.25 linear linear 1 1 0;\n  }\n}\n";
  EXPECT_NO_THROW(StrictParseAnim(good));
  auto replaced = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    s.replace(s.find(from), from.size(), to);
    return s;
  };
  EXPECT_THROW(StrictParseAnim(replaced("timeUnit ntscf;", "timeUnit ntscf")), std::runtime_error);
  EXPECT_THROW(StrictParseAnim(replaced("2 0.25 linear linear 1 1 0;", "0 0.25 linear linear 1 1 0;")),
               std::runtime_error);
  EXPECT_THROW(StrictParseAnim(replaced("1 1 0;\n    2", "1 1;\n    2")), std::runtime_error);
  EXPECT_THROW(StrictParseAnim(good.substr(0, good.size() - 2)), std::runtime_error);
  // The library reader rejects broken files too.
  testing::TempDir tmp;
  auto reader_rejects = [&](const std::string& text) {
    WriteFileAtomic(tmp.File("x.anim"), text);
    EXPECT_THROW(ReadCurvesAnim(tmp.File("x.anim")), InputError) << text;
  };
  EXPECT_NO_THROW((WriteFileAtomic(tmp.File("ok.anim"), good), ReadCurvesAnim(tmp.File("ok.anim"))));
  reader_rejects(replaced("timeUnit ntscf;", "timeUnit ntscf"));
  reader_rejects(good.substr(0, good.size() - 2));
  reader_rejects(replaced("timeUnit ntscf;", "timeUnit hour;"));
  reader_rejects(replaced("2 0.25", "3 0.25"));  // Not one key per frame.
  reader_rejects(replaced("0.5 linear", "abc linear"));
  reader_rejects(replaced("1 1 0;\n    2", "1;\n    2"));
}

TEST(Curves, BadInputs) {
  testing::TempDir tmp;
  const Curves good = MakeCurves(4, 5);
  auto expect_bad = [&](Curves c, const std::string& needle) {
    try {
      c.Check();
      ADD_FAILURE() << "expected InputError: " << needle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
    EXPECT_THROW(WriteCurvesJson(tmp.File("bad.json"), c), InputError);
    EXPECT_THROW(WriteCurvesCsv(tmp.File("bad.csv"), c), InputError);
    EXPECT_THROW(WriteCurvesAnim(tmp.File("bad.anim"), c), InputError);
  };
  Curves c = good;
  c.fps = 0;
  expect_bad(c, "fps");
  c = good;
  c.channels[3] = c.channels[2];
  expect_bad(c, "duplicate");
  c = good;
  c.channels[1] = "strain/a,b";
  expect_bad(c, "channels[1]");
  c = good;
  c.channels[1] = "strain/a b";
  expect_bad(c, "channels[1]");
  c = good;
  c.values(2, 4) = NAN;
  expect_bad(c, "frame 1003");
  c = good;
  c.values.conservativeResize(4, 8);
  expect_bad(c, "columns");
  c = good;
  c.values.resize(0, 9);
  expect_bad(c, "at least one frame");
  c = good;
  c.provenance = Json::array();
  expect_bad(c, "provenance");

  // Channels colliding after the '/' → '_' mapping cannot go to .anim (but can go to JSON).
  c = good;
  c.channels[0] = "strain/a_b";
  c.channels[1] = "strain_a/b";
  EXPECT_NO_THROW(WriteCurvesJson(tmp.File("ok.json"), c));
  EXPECT_THROW(WriteCurvesAnim(tmp.File("bad.anim"), c), InputError);
  c = good;
  c.fps = 61;
  EXPECT_THROW(WriteCurvesAnim(tmp.File("bad.anim"), c), InputError);
  AnimExportOptions o;
  o.node = "bad node";
  EXPECT_THROW(o.Check(), InputError);
  EXPECT_THROW(WriteCurvesAnim(tmp.File("bad.anim"), good, o), InputError);
  EXPECT_THROW(EyeChannel("middle", "yaw"), InputError);

  // Readers.
  WriteCurvesJson(tmp.File("c.json"), good);
  Json j = ReadJson(tmp.File("c.json"));
  auto json_rejects = [&](const Json& doc, const std::string& needle) {
    WriteJson(tmp.File("bad.json"), doc);
    try {
      ReadCurvesJson(tmp.File("bad.json"));
      ADD_FAILURE() << "expected InputError: " << needle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  Json bad = j;
  bad["format"] = "sinew.solve_window";
  json_rejects(bad, "format");
  bad = j;
  bad["version"] = 2;
  json_rejects(bad, "version 2");
  bad = j;
  bad["frame_count"] = 5;
  json_rejects(bad, "values");
  bad = j;
  bad["values"][1][2] = "x";
  json_rejects(bad, "values[1][2]");
  bad = j;
  bad["fps"] = -1;
  json_rejects(bad, "fps");
  bad = j;
  bad.erase("channels");
  json_rejects(bad, "channels");

  WriteCurvesCsv(tmp.File("c.csv"), good);
  const std::string csv = ReadFileToString(tmp.File("c.csv"));
  auto csv_rejects = [&](const std::string& text, const std::string& needle, double fps = 60) {
    WriteFileAtomic(tmp.File("bad.csv"), text);
    try {
      ReadCurvesCsv(tmp.File("bad.csv"), fps);
      ADD_FAILURE() << "expected InputError: " << needle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  csv_rejects("", "empty");
  csv_rejects("time" + csv.substr(5), "'frame'");
  csv_rejects(csv, "fps", 0);
  const size_t line3 = csv.find('\n', csv.find('\n') + 1) + 1;
  csv_rejects(csv.substr(0, line3) + "1003" + csv.substr(csv.find(',', line3)), ":3: frame");
  std::string short_row = csv;
  short_row.erase(short_row.rfind(','), short_row.rfind('\n') - short_row.rfind(','));
  csv_rejects(short_row, "fields");
  std::string nan_row = csv;
  nan_row.replace(nan_row.rfind(',') + 1, nan_row.rfind('\n') - nan_row.rfind(',') - 1, "nan");
  csv_rejects(nan_row, "finite");
  EXPECT_THROW(ReadCurvesCsv(tmp.File("missing.csv"), 60), InputError);
  EXPECT_THROW(ReadCurvesJson(tmp.File("missing.json")), InputError);
  EXPECT_THROW(ReadCurvesAnim(tmp.File("missing.anim")), InputError);

  // .anim reader: a channel asked for that is not in the file.
  WriteCurvesAnim(tmp.File("c.anim"), good);
  EXPECT_THROW(ReadCurvesAnim(tmp.File("c.anim"), {"strain/absent"}), InputError);
}

}  // namespace
}  // namespace sinew
