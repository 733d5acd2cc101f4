#include "solver/jaw_keys.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <set>
#include <sstream>

#include "core/error.h"
#include "core/json.h"

namespace sinew {

void JawKeys::Set(int frame, const Eigen::Vector3d& jaw_controls) {
  auto it = std::lower_bound(keys.begin(), keys.end(), frame,
                             [](const JawKey& k, int f) { return k.frame < f; });
  if (it != keys.end() && it->frame == frame) {
    it->jaw_controls = jaw_controls;
  } else {
    JawKey key;
    key.frame = frame;
    key.jaw_controls = jaw_controls;
    keys.insert(it, key);
  }
}

bool JawKeys::Remove(int frame) {
  auto it = std::find_if(keys.begin(), keys.end(), [&](const JawKey& k) { return k.frame == frame; });
  if (it == keys.end()) return false;
  keys.erase(it);
  return true;
}

const JawKey* JawKeys::Find(int frame) const {
  auto it = std::lower_bound(keys.begin(), keys.end(), frame,
                             [](const JawKey& k, int f) { return k.frame < f; });
  return it != keys.end() && it->frame == frame ? &*it : nullptr;
}

void JawKeys::Check(const std::string& where) const {
  if (controls.size() != 3 || std::set<std::string>(controls.begin(), controls.end()).size() != 3) {
    SINEW_THROW_INPUT() << where << ": controls: expected three distinct jaw control names";
  }
  for (size_t i = 0; i < keys.size(); ++i) {
    if (!keys[i].jaw_controls.allFinite()) {
      SINEW_THROW_INPUT() << where << ": keys[" << i << "] (frame " << keys[i].frame
                          << "): jaw_controls must be finite";
    }
    if (i > 0 && keys[i].frame <= keys[i - 1].frame) {
      SINEW_THROW_INPUT() << where << ": keys[" << i << "]: frame " << keys[i].frame
                          << (keys[i].frame == keys[i - 1].frame ? " appears twice" : " is out of order")
                          << " (keys must be sorted by frame, one per frame)";
    }
  }
}

void JawKeys::CheckAgainst(const std::string& where,
                           int first_frame,
                           int frame_count,
                           const std::vector<std::pair<double, double>>& ranges) const {
  Check(where);
  for (const JawKey& k : keys) {
    if (k.frame < first_frame || k.frame >= first_frame + frame_count) {
      SINEW_THROW_INPUT() << where << ": key at frame " << k.frame << " is outside the shot's frames "
                          << first_frame << ".." << first_frame + frame_count - 1;
    }
    if (ranges.size() == 3) {
      for (int c = 0; c < 3; ++c) {
        if (k.jaw_controls[c] < ranges[c].first || k.jaw_controls[c] > ranges[c].second) {
          SINEW_THROW_INPUT() << where << ": key at frame " << k.frame << ": " << controls[c] << " = "
                              << k.jaw_controls[c] << " is outside its range [" << ranges[c].first << ", "
                              << ranges[c].second << "]";
        }
      }
    }
  }
}

JawKey ParseJawKey(const std::string& text) {
  auto fail = [&]() {
    SINEW_THROW_INPUT() << "jaw key '" << text << "': expected FRAME:open,lateral,protrusion (e.g. 120:0.4,0,0.05)";
  };
  const size_t colon = text.find(':');
  if (colon == std::string::npos || colon == 0) fail();
  JawKey key;
  {
    const std::string f = text.substr(0, colon);
    char* end = nullptr;
    const long v = std::strtol(f.c_str(), &end, 10);
    if (end != f.c_str() + f.size() || v < -1000000000L || v > 1000000000L) fail();
    key.frame = int(v);
  }
  std::vector<double> values;
  std::stringstream ss(text.substr(colon + 1));
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || end != item.c_str() + item.size() || !std::isfinite(v)) fail();
    values.push_back(v);
  }
  if (values.size() != 3 || text.back() == ',') fail();
  key.jaw_controls = Eigen::Vector3d(values[0], values[1], values[2]);
  return key;
}

JawKeys ReadJawKeys(const std::string& path) {
  const Json j = ReadJsonFormat(path, kJawKeysFormat, kJawKeysVersion);
  const JsonReader r(j, path);
  JawKeys keys;
  if (r.Has("controls")) {
    keys.controls = r.Strings("controls");
  }
  const JsonReader list = r.At("keys");
  keys.keys.clear();
  for (size_t i = 0; i < list.Size(); ++i) {
    const JsonReader k = list.At(i);
    JawKey key;
    key.frame = k.Int("frame");
    const std::vector<double> c = k.Doubles("jaw_controls", 3);
    key.jaw_controls = Eigen::Vector3d(c[0], c[1], c[2]);
    keys.keys.push_back(key);
  }
  keys.Check(path);
  return keys;
}

void WriteJawKeys(const std::string& path, const JawKeys& keys) {
  keys.Check(path);
  Json j = MakeJsonDocument(kJawKeysFormat, kJawKeysVersion);
  j["controls"] = keys.controls;
  j["keys"] = Json::array();
  for (const JawKey& k : keys.keys) {
    j["keys"].push_back({{"frame", k.frame},
                         {"jaw_controls", {k.jaw_controls[0], k.jaw_controls[1], k.jaw_controls[2]}}});
  }
  WriteJson(path, j);
}

}  // namespace sinew
