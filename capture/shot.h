#pragma once
// shot.json (DESIGN §4): a shot's frame range, calibration, marker layout, track files and plates.

#include <map>
#include <string>

namespace sinew {

struct ShotInfo {
  std::string dir;   // the shot directory (paths below are relative to it)
  std::string name;
  double fps = 60.0;
  int first_frame = 0;
  int frame_count = 0;
  std::string calibration = "calibration.json";
  std::string markers = "markers.json";             // marker layout (optional)
  std::map<std::string, std::string> tracks2d;      // camera -> CSV
  std::map<std::string, std::string> plates;        // camera -> printf pattern, e.g. plates/cam/%06d.png
  std::string markers3d;                            // optional triangulated markers (.c3d/.csv/.trc/.json)

  std::string Path(const std::string& relative) const;  // dir/relative
  // Plate file of a camera and frame number (first_frame based).
  std::string PlatePath(const std::string& camera, int frame) const;
};

// Reads dir/shot.json; validates fps > 0, frame_count > 0, names and that listed files exist.
ShotInfo ReadShot(const std::string& dir);
void WriteShot(const std::string& dir, const ShotInfo& shot);

}  // namespace sinew
