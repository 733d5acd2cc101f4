#pragma once
// The shot report (DESIGN §5.11): per-frame reprojection errors per camera, frames flagged over
// user thresholds, and a self-contained report.html (inline CSS and SVG, no scripts or external
// resources) with strain, jaw and eye curve plots, error strips and links to overlay images.

#include <map>
#include <string>
#include <vector>

#include "review/overlay.h"

namespace sinew {

// A frame is flagged when, in any camera, a measured error exceeds its threshold (px).
struct ReviewThresholds {
  double marker_rms_px = 3.0;
  double pupil_px = 2.0;
  double teeth_px = 3.0;
  void Check() const;  // Throws InputError naming the bad field (each must be > 0).
};

struct FlaggedFrame {
  int frame = 0;
  std::vector<std::string> reasons;  // "cam_a: pupil L 4.2 px > 2"
  std::string camera;                // the camera of the largest relative excess
};

// Flags of one frame from its errors in every camera (cameras[c] names errors[c]); returns
// false (and leaves *flag untouched) when nothing exceeds a threshold.
bool FlagFrame(int frame,
               const std::vector<std::string>& cameras,
               const std::vector<FrameErrors>& errors,
               const ReviewThresholds& thresholds,
               FlaggedFrame* flag);

struct ReportCurve {
  std::string name;
  std::vector<double> values;  // one per report frame (NaN: none)
};

struct ReportData {
  std::string shot;
  double fps = 60;
  std::vector<int> frames;             // frame numbers, ascending
  std::vector<std::string> cameras;
  std::vector<std::vector<FrameErrors>> errors;  // [camera][frame index]
  std::vector<ReportCurve> strain, jaw, eye;     // eye angles in degrees
  ReviewThresholds thresholds;
  std::vector<FlaggedFrame> flagged;
  // Relative links from the report to overlay images: [camera][frame] -> path.
  std::map<std::string, std::map<int, std::string>> overlays;
  std::string contact_sheet;  // relative path or ""
  std::vector<std::string> notes;  // shown under the title (e.g. "MP4 encoder unavailable")
};

// The report as one HTML document.
std::string ReportHtml(const ReportData& data);

}  // namespace sinew
