// WriteCurvesAnim output checked by a recursive-descent parser of Maya's animImportExport ASCII
// grammar (.anim 1.1, Autodesk's "Anim File Format" description), written here independently of
// the library's reader, on the channels of a puppet.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/file.h"
#include "core/random.h"
#include "export/curves.h"
#include "solver/solve.h"
#include "tests/testing/test_puppet.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

constexpr double kPi = 3.14159265358979323846;

// ---------------------------------------------------------------------------------------------
// Grammar (tokens are whitespace-delimited words and the punctuation ';' '{' '}'; '//' and '#'
// start comments that run to the end of the line):
//
//   file       := header+ curve*
//   header     := HEADER_KEYWORD value ';'
//                 HEADER_KEYWORD ∈ animVersion mayaVersion timeUnit linearUnit angularUnit
//                                  startTime endTime startUnitless endUnitless
//   curve      := 'anim' anim_args ';' [anim_data]
//   anim_args  := attr_full attr_leaf node INT INT INT     (row, children, attribute index)
//               | node INT INT                              (a node without curves)
//   anim_data  := 'animData' '{' data_stmt* keys '}'
//   data_stmt  := ('input' INPUT | 'output' OUTPUT | 'weighted' BOOL | 'preInfinity' INFINITY
//                 | 'postInfinity' INFINITY | 'timeUnit' W | 'linearUnit' W | 'angularUnit' W) ';'
//   keys       := 'keys' '{' key* '}'
//   key        := NUMBER NUMBER TANGENT TANGENT BOOL BOOL [BOOL] fixed_in? fixed_out? ';'
//                 (tanLock, weightLock, breakdown (v1.1); a 'fixed' tangent adds angle weight)
//
// Layout rule of the format: every line without a brace ends with ';', and a new statement
// starts on a new line (so ';' is the last token of its line and statements do not share lines).
// ---------------------------------------------------------------------------------------------

struct Token {
  std::string text;
  int line = 0;
  bool last_on_line = false;
};

struct AnimKey {
  double time = 0, value = 0;
  std::string in_tangent, out_tangent;
  int tan_lock = -1, weight_lock = -1, breakdown = -1;
};

struct AnimCurveSyntax {
  std::string attr_full, attr_leaf, node;
  int row = -1, children = -1, attr_index = -1;
  bool has_data = false;
  std::map<std::string, std::string> data;
  std::vector<AnimKey> keys;
};

struct AnimFileSyntax {
  std::vector<std::pair<std::string, std::string>> header;  // in file order
  std::vector<AnimCurveSyntax> curves;
  std::string Header(const std::string& key) const {
    for (const auto& [k, v] : header)
      if (k == key) return v;
    return "";
  }
};

std::vector<Token> Tokenize(const std::string& text) {
  std::vector<Token> tokens;
  int line = 1;
  size_t i = 0;
  auto end_line = [&] {
    if (!tokens.empty() && tokens.back().line == line) tokens.back().last_on_line = true;
    ++line;
  };
  while (i < text.size()) {
    const char c = text[i];
    if (c == '\n') {
      end_line();
      ++i;
    } else if (c == ' ' || c == '\t' || c == '\r') {
      ++i;
    } else if (c == '#' || (c == '/' && i + 1 < text.size() && text[i + 1] == '/')) {
      while (i < text.size() && text[i] != '\n') ++i;
    } else if (c == ';' || c == '{' || c == '}') {
      tokens.push_back({std::string(1, c), line});
      ++i;
    } else {
      const size_t start = i;
      while (i < text.size() && !std::isspace(static_cast<unsigned char>(text[i])) && text[i] != ';' &&
             text[i] != '{' && text[i] != '}')
        ++i;
      tokens.push_back({text.substr(start, i - start), line});
    }
  }
  end_line();
  return tokens;
}

class AnimParser {
 public:
  explicit AnimParser(const std::string& text) : tokens_(Tokenize(text)) {}

  AnimFileSyntax ParseFile() {
    AnimFileSyntax file;
    static const std::set<std::string> kHeader = {"animVersion", "mayaVersion", "timeUnit",
                                                  "linearUnit",  "angularUnit", "startTime",
                                                  "endTime",     "startUnitless", "endUnitless"};
    while (!AtEnd() && Peek() != "anim") {
      const std::string key = Word("a header keyword");
      if (!kHeader.count(key)) Fail("a header keyword, got '" + key + "'");
      std::string value = Word("a header value");
      if (key == "startTime" || key == "endTime" || key == "startUnitless" || key == "endUnitless") {
        CheckNumber(value);
      }
      EndStatement();
      file.header.emplace_back(key, value);
    }
    if (file.header.empty() || file.header[0].first != "animVersion") Fail("animVersion as the first line");
    if (file.Header("mayaVersion").empty()) Fail("a mayaVersion line");
    while (!AtEnd()) file.curves.push_back(ParseCurve());
    return file;
  }

 private:
  AnimCurveSyntax ParseCurve() {
    AnimCurveSyntax c;
    Expect("anim");
    std::vector<std::string> args;
    while (!AtEnd() && Peek() != ";") args.push_back(Word("an anim argument"));
    EndStatement();
    if (args.size() == 6) {
      c.attr_full = args[0];
      c.attr_leaf = args[1];
      c.node = args[2];
      c.row = Int(args[3]);
      c.children = Int(args[4]);
      c.attr_index = Int(args[5]);
    } else if (args.size() == 3) {
      c.node = args[0];
      c.row = Int(args[1]);
      c.children = Int(args[2]);
    } else {
      Fail("anim with 6 (attribute) or 3 (node) arguments, got " + std::to_string(args.size()));
    }
    if (!AtEnd() && Peek() == "animData") {
      if (c.attr_full.empty()) Fail("animData only after an attribute's anim line");
      ParseAnimData(&c);
    }
    return c;
  }

  void ParseAnimData(AnimCurveSyntax* c) {
    Expect("animData");
    Expect("{");
    c->has_data = true;
    static const std::map<std::string, std::set<std::string>> kValues = {
        {"input", {"time", "unitless"}},
        {"output", {"time", "linear", "angular", "unitless"}},
        {"weighted", {"0", "1"}},
        {"preInfinity", {"constant", "linear", "cycle", "cycleRelative", "oscillate"}},
        {"postInfinity", {"constant", "linear", "cycle", "cycleRelative", "oscillate"}},
        {"timeUnit", {}},
        {"linearUnit", {}},
        {"angularUnit", {}}};
    while (Peek() != "keys") {
      const std::string key = Word("an animData statement");
      auto it = kValues.find(key);
      if (it == kValues.end()) Fail("an animData keyword, got '" + key + "'");
      const std::string value = Word("a value of " + key);
      if (!it->second.empty() && !it->second.count(value)) Fail("a valid " + key + ", got '" + value + "'");
      if (c->data.count(key)) Fail("one " + key + " per animData");
      EndStatement();
      c->data[key] = value;
    }
    Expect("keys");
    Expect("{");
    while (Peek() != "}") c->keys.push_back(ParseKey());
    Expect("}");
    Expect("}");
  }

  AnimKey ParseKey() {
    static const std::set<std::string> kTangents = {"global", "fixed", "linear", "flat",    "step",
                                                    "slow",   "fast",  "spline", "clamped", "plateau",
                                                    "stepnext", "auto"};
    AnimKey k;
    k.time = Number(Word("a key time"));
    k.value = Number(Word("a key value"));
    k.in_tangent = Word("an in-tangent type");
    k.out_tangent = Word("an out-tangent type");
    if (!kTangents.count(k.in_tangent)) Fail("a tangent type, got '" + k.in_tangent + "'");
    if (!kTangents.count(k.out_tangent)) Fail("a tangent type, got '" + k.out_tangent + "'");
    k.tan_lock = Bool(Word("tanLock"));
    k.weight_lock = Bool(Word("weightLock"));
    std::vector<std::string> rest;
    while (!AtEnd() && Peek() != ";") rest.push_back(Word("key data"));
    EndStatement();
    size_t expected_fixed = 2 * (k.in_tangent == "fixed") + 2 * (k.out_tangent == "fixed");
    if (rest.size() != expected_fixed && rest.size() != expected_fixed + 1) {
      Fail("a key's breakdown flag and fixed-tangent angle/weight pairs, got " + std::to_string(rest.size()) +
           " extra fields");
    }
    size_t i = 0;
    if (rest.size() == expected_fixed + 1) k.breakdown = Bool(rest[i++]);
    for (; i < rest.size(); ++i) Number(rest[i]);
    return k;
  }

  // ---- Token helpers. ----
  bool AtEnd() const { return pos_ >= tokens_.size(); }
  const std::string& Peek() {
    if (AtEnd()) Fail("more input");
    return tokens_[pos_].text;
  }
  std::string Word(const std::string& what) {
    const std::string& t = Peek();
    if (t == ";" || t == "{" || t == "}") Fail(what + ", got '" + t + "'");
    return tokens_[pos_++].text;
  }
  void Expect(const std::string& text) {
    if (Peek() != text) Fail("'" + text + "', got '" + Peek() + "'");
    ++pos_;
  }
  // ';' ends the statement and its line; the next statement starts on a new line.
  void EndStatement() {
    Expect(";");
    if (!tokens_[pos_ - 1].last_on_line) Fail("a new line after ';'");
  }
  static double ParseNumber(const std::string& s, bool* ok) {
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    *ok = !s.empty() && end == s.c_str() + s.size() && std::isfinite(v);
    return v;
  }
  double Number(const std::string& s) {
    bool ok;
    const double v = ParseNumber(s, &ok);
    if (!ok) Fail("a number, got '" + s + "'");
    return v;
  }
  void CheckNumber(const std::string& s) { Number(s); }
  int Int(const std::string& s) {
    const double v = Number(s);
    if (v != std::floor(v)) Fail("an integer, got '" + s + "'");
    return int(v);
  }
  int Bool(const std::string& s) {
    if (s != "0" && s != "1") Fail("0 or 1, got '" + s + "'");
    return s == "1";
  }
  [[noreturn]] void Fail(const std::string& expected) const {
    const int line = pos_ < tokens_.size() ? tokens_[pos_].line : (tokens_.empty() ? 0 : tokens_.back().line);
    throw std::runtime_error("line " + std::to_string(line) + ": expected " + expected);
  }

  std::vector<Token> tokens_;
  size_t pos_ = 0;
};

AnimFileSyntax ParseAnim(const std::string& text) { return AnimParser(text).ParseFile(); }

std::string ParseError(const std::string& text) {
  try {
    ParseAnim(text);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

// A puppet with studio-like muscle names (one with a character Maya attributes cannot hold).
Puppet NamedPuppet() {
  Puppet p = testing::MakeTestPuppet(30, 4, 3, 7);
  const std::vector<std::string> names = {"orbicularis_oris_L", "depressor_anguli_oris.R", "mentalis",
                                          "zygomaticus_major_L", "risorius_R", "frontalis_medial_L",
                                          "corrugator_R"};
  for (size_t i = 0; i < names.size(); ++i) p.muscles[i].name = names[i];
  return p;
}

Curves SolveLikeCurves(const Puppet& puppet, int frames, double fps, int first_frame, uint64_t seed) {
  Random rng(seed);
  Curves c;
  c.fps = fps;
  c.first_frame = first_frame;
  c.channels = SolveChannels(puppet);
  c.values.resize(frames, c.channels.size());
  for (int i = 0; i < c.values.size(); ++i) c.values.data()[i] = rng.Uniform(-0.5, 0.5);
  return c;
}

TEST(AnimGrammar, SolveCurvesParseAndNameThePuppetChannels) {
  const Puppet puppet = NamedPuppet();
  const Curves curves = SolveLikeCurves(puppet, 12, 60, 1001, 1);
  testing::TempDir dir;
  WriteCurvesAnim(dir.File("curves.anim"), curves);
  const AnimFileSyntax file = ParseAnim(ReadFileToString(dir.File("curves.anim")));

  EXPECT_EQ(file.header[0].first, "animVersion");
  EXPECT_EQ(file.Header("animVersion"), "1.1");
  EXPECT_EQ(file.Header("timeUnit"), "ntscf");  // 60 fps
  EXPECT_EQ(file.Header("linearUnit"), "mm");
  EXPECT_EQ(file.Header("angularUnit"), "deg");
  EXPECT_EQ(file.Header("startTime"), "1001");
  EXPECT_EQ(file.Header("endTime"), "1012");

  // One curve per puppet channel, in SolveChannels order, on one node, named after the channel.
  const std::vector<std::string> channels = SolveChannels(puppet);
  ASSERT_EQ(file.curves.size(), channels.size());
  std::set<std::string> names;
  for (size_t i = 0; i < channels.size(); ++i) {
    const AnimCurveSyntax& c = file.curves[i];
    SCOPED_TRACE(channels[i]);
    EXPECT_EQ(c.attr_full, AnimAttributeName(channels[i]));
    EXPECT_EQ(c.attr_leaf, c.attr_full);
    EXPECT_EQ(c.node, "sinew_face");
    EXPECT_EQ(c.row, 0);
    EXPECT_EQ(c.children, 0);
    EXPECT_EQ(c.attr_index, int(i));
    names.insert(c.attr_full);
    ASSERT_TRUE(c.has_data);
    EXPECT_EQ(c.data.at("input"), "time");
    const bool angle = channels[i].rfind("eye_", 0) == 0;
    EXPECT_EQ(c.data.at("output"), angle ? "angular" : "unitless");
    EXPECT_EQ(c.data.at("weighted"), "0");
    EXPECT_EQ(c.data.at("preInfinity"), "constant");
    EXPECT_EQ(c.data.at("postInfinity"), "constant");
    ASSERT_EQ(c.keys.size(), 12u);
    for (int t = 0; t < 12; ++t) {
      const AnimKey& k = c.keys[t];
      EXPECT_EQ(k.time, 1001 + t);
      const double v = curves.values(t, int(i));
      EXPECT_DOUBLE_EQ(k.value, angle ? v * 180.0 / kPi : v);
      EXPECT_EQ(k.in_tangent, "linear");
      EXPECT_EQ(k.out_tangent, "linear");
      EXPECT_EQ(k.tan_lock, 1);
      EXPECT_EQ(k.weight_lock, 1);
      EXPECT_EQ(k.breakdown, 0);
    }
  }
  EXPECT_EQ(names.size(), channels.size());  // distinct attributes
  // The names a rigger sees: strain_<muscle>, jaw_<control>, eye_<side>_<angle>.
  EXPECT_EQ(file.curves[0].attr_full, "strain_orbicularis_oris_L");
  EXPECT_EQ(file.curves[1].attr_full, "strain_depressor_anguli_oris_R");  // '.' → '_'
  const int S = puppet.num_strains();
  EXPECT_EQ(file.curves[S].attr_full, "jaw_" + puppet.jaw_controls[0].name);
  EXPECT_EQ(file.curves[S + 2].attr_full, "jaw_" + puppet.jaw_controls[2].name);
  EXPECT_EQ(file.curves[S + 3].attr_full, "eye_left_yaw");
  EXPECT_EQ(file.curves[S + 6].attr_full, "eye_right_pitch");
}

TEST(AnimGrammar, RadiansAndFilmRate) {
  const Puppet puppet = NamedPuppet();
  const Curves curves = SolveLikeCurves(puppet, 3, 24, -2, 2);
  AnimExportOptions options;
  options.angular_unit = AngularUnit::kRadians;
  options.node = "face_ctrl";
  testing::TempDir dir;
  WriteCurvesAnim(dir.File("c.anim"), curves, options);
  const AnimFileSyntax file = ParseAnim(ReadFileToString(dir.File("c.anim")));
  EXPECT_EQ(file.Header("timeUnit"), "film");
  EXPECT_EQ(file.Header("angularUnit"), "rad");
  EXPECT_EQ(file.Header("startTime"), "-2");
  EXPECT_EQ(file.Header("endTime"), "0");
  const int eye = curves.ChannelIndex("eye_right/yaw");
  ASSERT_GE(eye, 0);
  EXPECT_EQ(file.curves[eye].node, "face_ctrl");
  EXPECT_EQ(file.curves[eye].data.at("output"), "angular");
  for (int t = 0; t < 3; ++t) {
    EXPECT_EQ(file.curves[eye].keys[t].time, -2 + t);
    EXPECT_EQ(file.curves[eye].keys[t].value, curves.values(t, eye));  // radians, exact digits
  }
}

TEST(AnimGrammar, ParserAcceptsTheSpecsOptionalForms) {
  // Comments, a node without curves, fixed tangents with angle/weight, a v1.0 key without the
  // breakdown flag and unitless input.
  const std::string text =
      "animVersion 1.1;  // version\n"
      "mayaVersion 2024;\n"
      "# a comment line\n"
      "timeUnit film;\n"
      "anim group 0 1;\n"
      "anim translate.translateX translateX group|pCube1 1 0 0;\n"
      "animData {\n"
      "  input unitless;\n"
      "  output linear;\n"
      "  weighted 1;\n"
      "  preInfinity cycle;\n"
      "  postInfinity oscillate;\n"
      "  keys {\n"
      "    0 1.5 fixed spline 1 0 0 12.5 1;\n"
      "    1 2 spline fixed 0 0 -3 0.5;\n"
      "    2 2.5 fixed fixed 1 1 1 1 1 2 2;\n"
      "  }\n"
      "}\n";
  const AnimFileSyntax file = ParseAnim(text);
  ASSERT_EQ(file.curves.size(), 2u);
  EXPECT_FALSE(file.curves[0].has_data);
  EXPECT_EQ(file.curves[0].node, "group");
  EXPECT_EQ(file.curves[1].attr_leaf, "translateX");
  ASSERT_EQ(file.curves[1].keys.size(), 3u);
  EXPECT_EQ(file.curves[1].keys[0].breakdown, 0);
  EXPECT_EQ(file.curves[1].keys[1].breakdown, -1);  // absent: v1.0 key
  EXPECT_EQ(file.curves[1].keys[2].value, 2.5);
}

TEST(AnimGrammar, ParserRejectsBrokenFiles) {
  const std::string head = "animVersion 1.1;\nmayaVersion 2024;\n";
  const std::string curve_start = "anim a a n 0 0 0;\nanimData {\n  input time;\n  output unitless;\n  keys {\n";
  const std::string curve_end = "  }\n}\n";
  const std::string good_key = "    1 0.5 linear linear 1 1 0;\n";
  ASSERT_EQ(ParseError(head + curve_start + good_key + curve_end), "");  // the base is valid
  const std::map<std::string, std::string> broken = {
      {"missing ';'", head + curve_start + "    1 0.5 linear linear 1 1 0\n" + curve_end},
      {"two statements on a line", "animVersion 1.1; mayaVersion 2024;\n"},
      {"no animVersion first", "mayaVersion 2024;\nanimVersion 1.1;\n"},
      {"unknown header", head + "frameRate 60;\n"},
      {"bad tangent", head + curve_start + "    1 0.5 curvy linear 1 1 0;\n" + curve_end},
      {"too many key fields", head + curve_start + "    1 0.5 linear linear 1 1 0 4;\n" + curve_end},
      {"too few key fields", head + curve_start + "    1 0.5 linear linear 1;\n" + curve_end},
      {"non-number time", head + curve_start + "    one 0.5 linear linear 1 1 0;\n" + curve_end},
      {"lock not 0/1", head + curve_start + "    1 0.5 linear linear 2 1 0;\n" + curve_end},
      {"unclosed animData", head + curve_start + good_key + "  }\n"},
      {"no keys block", head + "anim a a n 0 0 0;\nanimData {\n  input time;\n}\n"},
      {"bad output", head + "anim a a n 0 0 0;\nanimData {\n  output pixels;\n  keys {\n  }\n}\n"},
      {"anim arity", head + "anim a a n 0 0;\n"},
      {"non-integer row", head + "anim a a n 0.5 0 0;\n"},
      {"bad startTime", head + "startTime soon;\n"},
  };
  for (const auto& [what, text] : broken) EXPECT_NE(ParseError(text), "") << what;
}

}  // namespace
}  // namespace sinew
