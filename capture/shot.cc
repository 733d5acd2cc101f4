#include "capture/shot.h"

#include <cctype>
#include <cstdint>
#include <cstdlib>

#include "core/error.h"
#include "core/file.h"
#include "core/json.h"

namespace sinew {

std::string ShotInfo::Path(const std::string& relative) const { return JoinPath(dir, relative); }

namespace {

// Expands the one integer conversion of a plate pattern (%d, %Nd or %0Nd, N at most 2 digits;
// %% is a percent sign) into *out. False for any other '%' or a count of conversions other than
// one. The pattern never reaches printf: a shot.json from elsewhere may hold %s or %n.
bool ExpandFramePattern(const std::string& pattern, int frame, std::string* out) {
  out->clear();
  int conversions = 0;
  for (size_t i = 0; i < pattern.size(); ++i) {
    if (pattern[i] != '%') {
      out->push_back(pattern[i]);
      continue;
    }
    if (i + 1 < pattern.size() && pattern[i + 1] == '%') {
      out->push_back('%');
      ++i;
      continue;
    }
    size_t k = i + 1;
    const bool zero_pad = k < pattern.size() && pattern[k] == '0';
    size_t width = 0;
    while (k < pattern.size() && k - i <= 2 && std::isdigit(static_cast<unsigned char>(pattern[k]))) {
      width = 10 * width + size_t(pattern[k] - '0');
      ++k;
    }
    if (k >= pattern.size() || pattern[k] != 'd' || ++conversions > 1) return false;
    const std::string digits = std::to_string(std::abs(int64_t(frame)));
    const size_t sign = frame < 0 ? 1 : 0;
    const size_t pad = width > digits.size() + sign ? width - digits.size() - sign : 0;
    if (!zero_pad) out->append(pad, ' ');
    if (sign) out->push_back('-');
    if (zero_pad) out->append(pad, '0');
    out->append(digits);
    i = k;
  }
  return conversions == 1;
}

}  // namespace

std::string ShotInfo::PlatePath(const std::string& camera, int frame) const {
  auto it = plates.find(camera);
  if (it == plates.end()) SINEW_THROW_INPUT() << Path("shot.json") << ": no plates for camera '" << camera << "'";
  std::string name;
  if (!ExpandFramePattern(it->second, frame, &name)) {
    SINEW_THROW_INPUT() << Path("shot.json") << ".plates." << camera << ": '" << it->second
                        << "': expected a file pattern with one frame number conversion (%d, %04d; "
                           "%% for a percent sign), e.g. plates/cam/%06d.png";
  }
  return Path(name);
}

ShotInfo ReadShot(const std::string& dir) {
  const std::string path = JoinPath(dir, "shot.json");
  const Json j = ReadJsonFormat(path, "sinew.shot", 1);
  const JsonReader r(j, path);
  ShotInfo s;
  s.dir = dir;
  s.name = r.String("name", "shot");
  s.fps = r.Double("fps");
  if (!(s.fps > 0)) r.Fail(path + ".fps", "a positive frame rate");
  s.first_frame = r.Int("first_frame", 0);
  s.frame_count = r.Int("frame_count");
  if (s.frame_count <= 0) r.Fail(path + ".frame_count", "a positive frame count (the frame range is empty)");
  if (r.String("units", "mm") != "mm") r.Fail(path + ".units", "\"mm\"");
  s.calibration = r.String("calibration", "calibration.json");
  s.markers = r.String("markers", "markers.json");
  s.markers3d = r.String("markers3d", "");
  for (const char* key : {"tracks2d", "plates"}) {
    if (!r.Has(key)) continue;
    const JsonReader m = r.At(key);
    if (!m.json().is_object()) m.Fail(m.where(), "an object camera -> path");
    for (auto it = m.json().begin(); it != m.json().end(); ++it) {
      if (!it.value().is_string()) m.Fail(m.where() + "." + it.key(), "a path string");
      (std::string(key) == "tracks2d" ? s.tracks2d : s.plates)[it.key()] = it.value().get<std::string>();
    }
  }
  for (const auto& [camera, pattern] : s.plates) s.PlatePath(camera, s.first_frame);  // checks it
  for (const auto& [camera, file] : s.tracks2d) {
    if (!FileExists(s.Path(file))) {
      SINEW_THROW_INPUT() << path << ".tracks2d." << camera << ": file " << s.Path(file) << " does not exist";
    }
  }
  return s;
}

void WriteShot(const std::string& dir, const ShotInfo& s) {
  Json j = MakeJsonDocument("sinew.shot", 1);
  j["name"] = s.name;
  j["fps"] = s.fps;
  j["first_frame"] = s.first_frame;
  j["frame_count"] = s.frame_count;
  j["units"] = "mm";
  j["calibration"] = s.calibration;
  j["markers"] = s.markers;
  if (!s.markers3d.empty()) j["markers3d"] = s.markers3d;
  j["tracks2d"] = Json::object();
  for (const auto& [c, f] : s.tracks2d) j["tracks2d"][c] = f;
  j["plates"] = Json::object();
  for (const auto& [c, f] : s.plates) j["plates"][c] = f;
  WriteJson(JoinPath(dir, "shot.json"), j);
}

}  // namespace sinew
