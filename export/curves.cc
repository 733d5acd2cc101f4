#include "export/curves.h"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <set>
#include <sstream>

#include "core/error.h"
#include "core/file.h"

namespace sinew {
namespace {

constexpr char kCurvesFormat[] = "sinew.curves";
constexpr int kCurvesVersion = 1;
constexpr double kPi = 3.14159265358979323846;

// The shortest of %.15g / %.16g / %.17g that reads back as the same double (0.1, not
// 0.10000000000000001), so text files stay readable and round-trip exactly.
std::string FormatDouble(double v) {
  char buf[40];
  for (const int digits : {15, 16, 17}) {
    std::snprintf(buf, sizeof(buf), "%.*g", digits, v);
    if (std::strtod(buf, nullptr) == v) break;
  }
  return buf;
}

// Parses a whole token as a double (no trailing characters); false otherwise.
bool ParseDouble(const std::string& s, double* v) {
  if (s.empty()) return false;
  const char* begin = s.c_str();
  char* end = nullptr;
  *v = std::strtod(begin, &end);
  return end == begin + s.size() && std::isfinite(*v);
}

bool ParseInt(const std::string& s, int* v) {
  double d;
  if (!ParseDouble(s, &d) || d != std::floor(d) || std::abs(d) > 2e9) return false;
  *v = static_cast<int>(d);
  return true;
}

std::vector<std::string> SplitLines(const std::string& text) {
  std::vector<std::string> lines;
  std::string line;
  std::istringstream in(text);
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    lines.push_back(line);
  }
  return lines;
}

std::vector<std::string> SplitComma(const std::string& line) {
  std::vector<std::string> fields;
  size_t start = 0;
  for (;;) {
    const size_t comma = line.find(',', start);
    fields.push_back(line.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return fields;
}

struct TimeUnitName {
  const char* name;
  double fps;
};
// Maya's named time units and the rates it spells "<n>fps".
constexpr TimeUnitName kTimeUnits[] = {
    {"game", 15}, {"film", 24}, {"pal", 25}, {"ntsc", 30}, {"show", 48}, {"palf", 50},
    {"ntscf", 60}, {"23.976fps", 24000.0 / 1001}, {"29.97fps", 30000.0 / 1001},
    {"47.952fps", 48000.0 / 1001}, {"59.94fps", 60000.0 / 1001}};
constexpr int kIntegerFps[] = {2,   3,   4,   5,   6,   8,   10,  12,   16,   20,   40,
                               75,  80,  100, 120, 125, 150, 200, 240,  250,  300,  375,
                               400, 500, 600, 750, 1200, 1500, 2000, 3000, 6000};

}  // namespace

int Curves::ChannelIndex(const std::string& channel) const {
  for (size_t i = 0; i < channels.size(); ++i) {
    if (channels[i] == channel) return static_cast<int>(i);
  }
  return -1;
}

void Curves::Check() const {
  if (!std::isfinite(fps) || fps <= 0) {
    SINEW_THROW_INPUT() << "curves.fps: expected a finite frame rate > 0, got " << fps;
  }
  if (channels.empty()) SINEW_THROW_INPUT() << "curves.channels: expected at least one channel";
  std::set<std::string> seen;
  for (size_t i = 0; i < channels.size(); ++i) {
    const std::string& c = channels[i];
    if (c.empty()) SINEW_THROW_INPUT() << "curves.channels[" << i << "]: expected a name";
    for (const char ch : c) {
      const unsigned char u = static_cast<unsigned char>(ch);
      if (u <= ' ' || u >= 127 || ch == ',' || ch == '"' || ch == ';' || ch == '{' || ch == '}') {
        SINEW_THROW_INPUT() << "curves.channels[" << i << "]: '" << c
                            << "' has a character outside printable ASCII or one of , \" ; { }";
      }
    }
    if (!seen.insert(c).second) {
      SINEW_THROW_INPUT() << "curves.channels[" << i << "]: duplicate channel '" << c << "'";
    }
  }
  if (values.rows() < 1) SINEW_THROW_INPUT() << "curves.values: expected at least one frame";
  if (values.cols() != static_cast<int>(channels.size())) {
    SINEW_THROW_INPUT() << "curves.values: expected " << channels.size()
                        << " columns (one per channel), got " << values.cols();
  }
  for (int t = 0; t < values.rows(); ++t) {
    for (int c = 0; c < values.cols(); ++c) {
      if (!std::isfinite(values(t, c))) {
        SINEW_THROW_INPUT() << "curves.values: non-finite value at frame " << first_frame + t
                            << ", channel '" << channels[c] << "'";
      }
    }
  }
  if (!provenance.is_object()) SINEW_THROW_INPUT() << "curves.provenance: expected a JSON object";
}

std::string StrainChannel(const std::string& muscle) { return "strain/" + muscle; }
std::string JawChannel(const std::string& control) { return "jaw/" + control; }
std::string EyeChannel(const std::string& side, const std::string& angle) {
  if (side != "left" && side != "right") {
    SINEW_THROW_INPUT() << "eye side: expected \"left\" or \"right\", got \"" << side << "\"";
  }
  if (angle != "yaw" && angle != "pitch") {
    SINEW_THROW_INPUT() << "eye angle: expected \"yaw\" or \"pitch\", got \"" << angle << "\"";
  }
  return "eye_" + side + "/" + angle;
}

const char* ToString(ChannelUnit unit) {
  return unit == ChannelUnit::kAngle ? "angular" : "unitless";
}

ChannelUnit ChannelUnitOf(const std::string& channel) {
  const size_t slash = channel.rfind('/');
  const std::string leaf = slash == std::string::npos ? channel : channel.substr(slash + 1);
  if (channel.rfind("eye_", 0) == 0 || leaf == "yaw" || leaf == "pitch" || leaf == "roll") {
    return ChannelUnit::kAngle;
  }
  return ChannelUnit::kUnitless;
}

// ---------------------------------------------------------------------------------------- JSON

void WriteCurvesJson(const std::string& path, const Curves& curves) {
  curves.Check();
  Json j = MakeJsonDocument(kCurvesFormat, kCurvesVersion);
  j["fps"] = curves.fps;
  j["first_frame"] = curves.first_frame;
  j["frame_count"] = curves.num_frames();
  j["channels"] = curves.channels;
  Json rows = Json::array();
  for (int t = 0; t < curves.num_frames(); ++t) {
    rows.push_back(ToStdVector(curves.values.row(t).transpose()));
  }
  j["values"] = std::move(rows);
  j["provenance"] = curves.provenance;
  WriteJson(path, j);
}

Curves ReadCurvesJson(const std::string& path) {
  const Json j = ReadJsonFormat(path, kCurvesFormat, kCurvesVersion);
  const JsonReader r(j, path);
  Curves c;
  c.fps = r.Double("fps");
  c.first_frame = r.Int("first_frame");
  const int frames = r.Int("frame_count");
  if (frames < 1) r.Fail(path + ".frame_count", "at least 1 frame");
  c.channels = r.Strings("channels");
  const JsonReader values = r.At("values");
  if (static_cast<int>(values.Size()) != frames) {
    values.Fail(values.where(), std::to_string(frames) + " rows (frame_count), got " +
                                    std::to_string(values.Size()));
  }
  c.values.resize(frames, c.channels.size());
  for (int t = 0; t < frames; ++t) {
    const std::vector<double> row = values.At(t).AsDoubles(static_cast<int>(c.channels.size()));
    for (size_t k = 0; k < row.size(); ++k) c.values(t, k) = row[k];
  }
  if (r.Has("provenance")) c.provenance = j["provenance"];
  try {
    c.Check();
  } catch (const InputError& e) {
    SINEW_THROW_INPUT() << path << ": " << e.what();
  }
  return c;
}

// ----------------------------------------------------------------------------------------- CSV

void WriteCurvesCsv(const std::string& path, const Curves& curves) {
  curves.Check();
  std::string out = "frame";
  for (const std::string& c : curves.channels) out += "," + c;
  out += "\n";
  for (int t = 0; t < curves.num_frames(); ++t) {
    out += std::to_string(curves.first_frame + t);
    for (int c = 0; c < curves.num_channels(); ++c) out += "," + FormatDouble(curves.values(t, c));
    out += "\n";
  }
  WriteFileAtomic(path, out);
}

Curves ReadCurvesCsv(const std::string& path, double fps) {
  std::vector<std::string> lines = SplitLines(ReadFileToString(path));
  while (!lines.empty() && lines.back().empty()) lines.pop_back();
  if (lines.empty()) SINEW_THROW_INPUT() << path << ": empty file (expected a header line)";
  const std::vector<std::string> header = SplitComma(lines[0]);
  if (header[0] != "frame") {
    SINEW_THROW_INPUT() << path << ":1: expected the first column to be 'frame', got '" << header[0]
                        << "'";
  }
  Curves c;
  c.fps = fps;
  c.channels.assign(header.begin() + 1, header.end());
  const int frames = static_cast<int>(lines.size()) - 1;
  c.values.resize(frames, c.channels.size());
  for (int t = 0; t < frames; ++t) {
    const int line_no = t + 2;
    const std::vector<std::string> fields = SplitComma(lines[t + 1]);
    if (fields.size() != header.size()) {
      SINEW_THROW_INPUT() << path << ":" << line_no << ": expected " << header.size()
                          << " fields, got " << fields.size();
    }
    int frame;
    if (!ParseInt(fields[0], &frame)) {
      SINEW_THROW_INPUT() << path << ":" << line_no << ": frame: expected an integer, got '"
                          << fields[0] << "'";
    }
    if (t == 0) {
      c.first_frame = frame;
    } else if (frame != c.first_frame + t) {
      SINEW_THROW_INPUT() << path << ":" << line_no << ": frame: expected " << c.first_frame + t
                          << " (frames must be consecutive), got " << frame;
    }
    for (size_t k = 1; k < fields.size(); ++k) {
      if (!ParseDouble(fields[k], &c.values(t, k - 1))) {
        SINEW_THROW_INPUT() << path << ":" << line_no << ": " << header[k]
                            << ": expected a finite number, got '" << fields[k] << "'";
      }
    }
  }
  try {
    c.Check();
  } catch (const InputError& e) {
    SINEW_THROW_INPUT() << path << ": " << e.what();
  }
  return c;
}

// ---------------------------------------------------------------------------------------- .anim

const char* ToString(AngularUnit unit) { return unit == AngularUnit::kDegrees ? "deg" : "rad"; }

void AnimExportOptions::Check() const {
  if (node.empty()) SINEW_THROW_INPUT() << "AnimExportOptions.node: expected a Maya node name";
  for (const char ch : node) {
    if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == ':' || ch == '|')) {
      SINEW_THROW_INPUT() << "AnimExportOptions.node: '" << node
                          << "' is not a Maya node name (letters, digits, _ : |)";
    }
  }
  if (maya_version.empty() || maya_version.find_first_of(" \t\n;{}") != std::string::npos) {
    SINEW_THROW_INPUT() << "AnimExportOptions.maya_version: expected one word, got '"
                        << maya_version << "'";
  }
}

std::string AnimAttributeName(const std::string& channel) {
  std::string out;
  for (const char ch : channel) {
    out += std::isalnum(static_cast<unsigned char>(ch)) ? ch : '_';
  }
  if (out.empty() || std::isdigit(static_cast<unsigned char>(out[0]))) out = "_" + out;
  return out;
}

std::string MayaTimeUnit(double fps) {
  for (const TimeUnitName& u : kTimeUnits) {
    if (std::abs(fps - u.fps) < 1e-6 * u.fps) return u.name;
  }
  for (const int n : kIntegerFps) {
    if (std::abs(fps - n) < 1e-9 * n) return std::to_string(n) + "fps";
  }
  SINEW_THROW_INPUT() << "fps: " << fps
                      << " has no Maya time unit (e.g. 24 film, 30 ntsc, 60 ntscf, 120fps)";
}

double FpsFromMayaTimeUnit(const std::string& time_unit) {
  for (const TimeUnitName& u : kTimeUnits) {
    if (time_unit == u.name) return u.fps;
  }
  for (const int n : kIntegerFps) {
    if (time_unit == std::to_string(n) + "fps") return n;
  }
  SINEW_THROW_INPUT() << "timeUnit: '" << time_unit << "' is not a frame-based Maya time unit";
}

void WriteCurvesAnim(const std::string& path, const Curves& curves,
                     const AnimExportOptions& options) {
  curves.Check();
  options.Check();
  std::map<std::string, std::string> attribute_of;
  std::vector<std::string> attributes;
  for (const std::string& c : curves.channels) {
    const std::string a = AnimAttributeName(c);
    auto [it, inserted] = attribute_of.emplace(a, c);
    if (!inserted) {
      SINEW_THROW_INPUT() << "curves.channels: '" << it->second << "' and '" << c
                          << "' both map to the Maya attribute '" << a << "'";
    }
    attributes.push_back(a);
  }
  const double angle_scale = options.angular_unit == AngularUnit::kDegrees ? 180.0 / kPi : 1.0;
  std::ostringstream out;
  out << "animVersion 1.1;\n"
      << "mayaVersion " << options.maya_version << ";\n"
      << "timeUnit " << MayaTimeUnit(curves.fps) << ";\n"
      << "linearUnit mm;\n"
      << "angularUnit " << ToString(options.angular_unit) << ";\n"
      << "startTime " << curves.first_frame << ";\n"
      << "endTime " << curves.last_frame() << ";\n";
  for (int c = 0; c < curves.num_channels(); ++c) {
    const ChannelUnit unit = ChannelUnitOf(curves.channels[c]);
    const double scale = unit == ChannelUnit::kAngle ? angle_scale : 1.0;
    // row 0 (top of the exported hierarchy), 0 children, attribute index c on the node.
    out << "anim " << attributes[c] << " " << attributes[c] << " " << options.node << " 0 0 " << c
        << ";\n"
        << "animData {\n"
        << "  input time;\n"
        << "  output " << ToString(unit) << ";\n"
        << "  weighted 0;\n"
        << "  preInfinity constant;\n"
        << "  postInfinity constant;\n"
        << "  keys {\n";
    for (int t = 0; t < curves.num_frames(); ++t) {
      out << "    " << curves.first_frame + t << " " << FormatDouble(scale * curves.values(t, c))
          << " linear linear 1 1 0;\n";
    }
    out << "  }\n}\n";
  }
  WriteFileAtomic(path, out.str());
}

namespace {

// .anim tokens: words, ';', '{' and '}', with the line each came from. Comments (// and #) dropped.
struct AnimToken {
  std::string text;
  int line;
};

std::vector<AnimToken> TokenizeAnim(const std::string& text) {
  std::vector<AnimToken> tokens;
  int line = 1;
  size_t i = 0;
  while (i < text.size()) {
    const char ch = text[i];
    if (ch == '\n') {
      ++line;
      ++i;
    } else if (std::isspace(static_cast<unsigned char>(ch))) {
      ++i;
    } else if (ch == '#' || (ch == '/' && i + 1 < text.size() && text[i + 1] == '/')) {
      while (i < text.size() && text[i] != '\n') ++i;
    } else if (ch == ';' || ch == '{' || ch == '}') {
      tokens.push_back({std::string(1, ch), line});
      ++i;
    } else {
      size_t j = i;
      while (j < text.size() && !std::isspace(static_cast<unsigned char>(text[j])) &&
             text[j] != ';' && text[j] != '{' && text[j] != '}') {
        ++j;
      }
      tokens.push_back({text.substr(i, j - i), line});
      i = j;
    }
  }
  return tokens;
}

struct AnimCurve {
  std::string attribute;
  std::string output = "unitless";
  std::vector<double> times, values;
};

double LinearUnitToMm(const std::string& unit, const std::string& where) {
  static const std::map<std::string, double> kScale = {
      {"mm", 1}, {"cm", 10}, {"m", 1000}, {"km", 1e6}, {"in", 25.4}, {"ft", 304.8},
      {"yd", 914.4}, {"mi", 1609344}};
  auto it = kScale.find(unit);
  if (it == kScale.end()) SINEW_THROW_INPUT() << where << ": unknown linearUnit '" << unit << "'";
  return it->second;
}

double AngularUnitToRad(const std::string& unit, const std::string& where) {
  if (unit == "rad") return 1;
  if (unit == "deg") return kPi / 180;
  if (unit == "min") return kPi / (180 * 60);
  if (unit == "sec") return kPi / (180 * 3600);
  SINEW_THROW_INPUT() << where << ": unknown angularUnit '" << unit << "'";
}

}  // namespace

Curves ReadCurvesAnim(const std::string& path, const std::vector<std::string>& channels) {
  const std::vector<AnimToken> tokens = TokenizeAnim(ReadFileToString(path));
  size_t pos = 0;
  auto where = [&](size_t p) {
    const int line = p < tokens.size() ? tokens[p].line : (tokens.empty() ? 1 : tokens.back().line);
    return path + ":" + std::to_string(line);
  };
  // Reads words up to ';' or '{'; returns the terminator.
  auto statement = [&](std::vector<std::string>* words) -> std::string {
    words->clear();
    while (pos < tokens.size()) {
      const std::string& t = tokens[pos].text;
      if (t == ";" || t == "{") {
        ++pos;
        return t;
      }
      if (t == "}") SINEW_THROW_INPUT() << where(pos) << ": unexpected '}'";
      words->push_back(t);
      ++pos;
    }
    SINEW_THROW_INPUT() << where(pos) << ": unexpected end of file (missing ';')";
  };

  std::map<std::string, std::string> header;
  std::vector<AnimCurve> curves;
  std::vector<std::string> words;
  bool pending_anim = false;
  while (pos < tokens.size()) {
    const size_t start = pos;
    const std::string term = statement(&words);
    if (words.empty()) SINEW_THROW_INPUT() << where(start) << ": empty statement";
    const std::string& key = words[0];
    if (term == ";") {
      if (key == "anim") {
        // "anim attr leaf node row children index" (a bare "anim node row children index"
        // names a node without curves).
        if (words.size() == 7) {
          curves.push_back(AnimCurve());
          curves.back().attribute = words[2];
          pending_anim = true;
        } else if (words.size() != 5) {
          SINEW_THROW_INPUT() << where(start) << ": malformed anim line";
        }
      } else if (words.size() == 2 && curves.empty()) {
        header[key] = words[1];
      } else {
        SINEW_THROW_INPUT() << where(start) << ": unexpected statement '" << key << "'";
      }
      continue;
    }
    // term == "{": only animData after an anim line.
    if (key != "animData" || words.size() != 1 || !pending_anim) {
      SINEW_THROW_INPUT() << where(start) << ": unexpected block '" << key << "'";
    }
    pending_anim = false;
    AnimCurve& curve = curves.back();
    for (;;) {
      if (pos < tokens.size() && tokens[pos].text == "}") {
        ++pos;
        break;
      }
      const size_t s = pos;
      const std::string t = statement(&words);
      if (words.empty()) SINEW_THROW_INPUT() << where(s) << ": empty statement";
      if (t == "{") {
        if (words[0] != "keys" || words.size() != 1) {
          SINEW_THROW_INPUT() << where(s) << ": unexpected block '" << words[0] << "'";
        }
        while (pos < tokens.size() && tokens[pos].text != "}") {
          const size_t k = pos;
          if (statement(&words) != ";" || words.size() < 6) {
            SINEW_THROW_INPUT() << where(k) << ": expected a key 'time value in out lock lock ...;'";
          }
          double time, value;
          if (!ParseDouble(words[0], &time) || !ParseDouble(words[1], &value)) {
            SINEW_THROW_INPUT() << where(k) << ": expected a numeric key time and value";
          }
          curve.times.push_back(time);
          curve.values.push_back(value);
        }
        if (pos >= tokens.size()) SINEW_THROW_INPUT() << where(pos) << ": unterminated keys block";
        ++pos;  // '}'
      } else if (words[0] == "input") {
        if (words.size() != 2 || words[1] != "time") {
          SINEW_THROW_INPUT() << where(s) << ": only time-input curves are supported";
        }
      } else if (words[0] == "output") {
        if (words.size() != 2) SINEW_THROW_INPUT() << where(s) << ": malformed output line";
        curve.output = words[1];
      }
      // weighted, pre/postInfinity, tangentType, …: irrelevant for sampled curves.
    }
  }
  if (pending_anim) SINEW_THROW_INPUT() << path << ": anim line without animData";
  if (curves.empty()) SINEW_THROW_INPUT() << path << ": no animation curves";
  if (header.count("animVersion") == 0) SINEW_THROW_INPUT() << path << ": missing animVersion";
  if (header.count("timeUnit") == 0) SINEW_THROW_INPUT() << path << ": missing timeUnit";

  Curves out;
  out.fps = FpsFromMayaTimeUnit(header["timeUnit"]);
  const double to_rad = AngularUnitToRad(header.count("angularUnit") ? header["angularUnit"] : "deg", path);
  const double to_mm = LinearUnitToMm(header.count("linearUnit") ? header["linearUnit"] : "cm", path);
  // The reference key times: consecutive integers shared by every curve.
  const AnimCurve& first = curves[0];
  if (first.times.empty()) SINEW_THROW_INPUT() << path << ": curve '" << first.attribute << "' has no keys";
  int first_frame;
  if (!ParseInt(FormatDouble(first.times[0]), &first_frame)) {
    SINEW_THROW_INPUT() << path << ": key times must be integer frames";
  }
  out.first_frame = first_frame;
  const int frames = static_cast<int>(first.times.size());
  std::map<std::string, int> by_attribute;
  for (size_t i = 0; i < curves.size(); ++i) {
    const AnimCurve& c = curves[i];
    if (!by_attribute.emplace(c.attribute, static_cast<int>(i)).second) {
      SINEW_THROW_INPUT() << path << ": attribute '" << c.attribute << "' has two curves";
    }
    if (static_cast<int>(c.times.size()) != frames) {
      SINEW_THROW_INPUT() << path << ": curve '" << c.attribute << "' has " << c.times.size()
                          << " keys, expected " << frames << " (one per frame, like the others)";
    }
    for (int t = 0; t < frames; ++t) {
      if (c.times[t] != first_frame + t) {
        SINEW_THROW_INPUT() << path << ": curve '" << c.attribute << "' key " << t << " at time "
                            << c.times[t] << ", expected frame " << first_frame + t
                            << " (keys at every frame)";
      }
    }
    if (c.output != "unitless" && c.output != "angular" && c.output != "linear") {
      SINEW_THROW_INPUT() << path << ": curve '" << c.attribute << "' has unsupported output '"
                          << c.output << "'";
    }
  }
  std::vector<int> order;
  if (channels.empty()) {
    for (size_t i = 0; i < curves.size(); ++i) {
      out.channels.push_back(curves[i].attribute);
      order.push_back(static_cast<int>(i));
    }
  } else {
    for (const std::string& ch : channels) {
      auto it = by_attribute.find(AnimAttributeName(ch));
      if (it == by_attribute.end()) {
        SINEW_THROW_INPUT() << path << ": no curve for channel '" << ch << "' (attribute '"
                            << AnimAttributeName(ch) << "')";
      }
      out.channels.push_back(ch);
      order.push_back(it->second);
    }
  }
  out.values.resize(frames, order.size());
  for (size_t j = 0; j < order.size(); ++j) {
    const AnimCurve& c = curves[order[j]];
    const double scale = c.output == "angular" ? to_rad : (c.output == "linear" ? to_mm : 1.0);
    for (int t = 0; t < frames; ++t) out.values(t, j) = scale * c.values[t];
  }
  try {
    out.Check();
  } catch (const InputError& e) {
    SINEW_THROW_INPUT() << path << ": " << e.what();
  }
  return out;
}

}  // namespace sinew
