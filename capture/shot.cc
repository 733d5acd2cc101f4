#include "capture/shot.h"

#include <cstdio>

#include "core/error.h"
#include "core/file.h"
#include "core/json.h"

namespace sinew {

std::string ShotInfo::Path(const std::string& relative) const { return JoinPath(dir, relative); }

std::string ShotInfo::PlatePath(const std::string& camera, int frame) const {
  auto it = plates.find(camera);
  if (it == plates.end()) SINEW_THROW_INPUT() << Path("shot.json") << ": no plates for camera '" << camera << "'";
  char buf[1024];
  std::snprintf(buf, sizeof(buf), it->second.c_str(), frame);
  return Path(buf);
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
