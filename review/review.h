#pragma once
// `sinew review` as a library call (DESIGN §5.11): overlays of a solve (or of the ground truth)
// on every camera's plates, an MP4 per camera, a contact sheet, review.json and report.html.
//
// Output directory (written staged: it appears complete or not at all):
//   overlays/<camera>/<frame %06d>.<jpg|png|exr>   frames A:B every K, plus every flagged frame
//   video/<camera>.mp4                              with --video (mp4v)
//   contact_sheet.png                               cameras x sampled frames
//   review.json                                     per-frame errors, flags, thresholds, timing
//   report.html
//   review.html, page/<camera>/<frame %06d>.jpg      the interactive page (review/page.h) and its
//                                                   downscaled plates

#include <functional>
#include <map>
#include <string>
#include <vector>

#include "calibration/camera.h"
#include "capture/tracks.h"
#include "review/overlay.h"
#include "review/report.h"

namespace sinew {

struct ReviewOptions {
  std::string out_dir;
  // Cameras to review (empty: all of the calibration); an unknown name is an InputError.
  std::vector<std::string> cameras;
  // Inclusive frame range (shot frame numbers); clamped to the frames the inputs have when
  // left at the defaults, an InputError when given and outside them.
  int first_frame = kUnset, last_frame = kUnset;
  // Overlay every K-th frame of the range (flagged frames are always drawn).
  int every = 1;
  OverlayStyle style;
  ProjectOptions projection;
  ReviewThresholds thresholds;
  // Overlay image format: jpg, png (8-bit sRGB) or exr (linear half).
  std::string image_format = "jpg";
  bool video = false;
  bool contact_sheet = true;
  int contact_columns = 6;
  // Thumbnail width in the contact sheet, px.
  int contact_width_px = 240;
  int threads = 0;  // 0: all cores
  // The interactive page (review.html, review/page.h): every frame of the range, whatever
  // `every` is, with the plates downscaled by page_plate_scale into JPEGs of page_plate_quality.
  bool page = true;
  double page_plate_scale = 0.5;
  int page_plate_quality = 85;
  // Skin vertices of the page's wireframe.
  int page_wire_vertices = 400;

  static constexpr int kUnset = -2147483647;
  void Check() const;  // Throws InputError naming the bad field.
};

struct ReviewInputs {
  std::string shot_name = "shot";
  double fps = 60;
  // Frames available: [first_frame, first_frame + frame_count).
  int first_frame = 0, frame_count = 0;
  ReviewScene scene;
  Calibration calibration;
  // The face at a frame number (thread safe: called from several threads).
  std::function<ReviewFrame(int frame)> frame_source;
  // Observations per camera name (optional; frames by the tracks' own first_frame).
  std::map<std::string, Tracks2d> markers2d, pupils2d, teeth2d;
  // Plate file of (camera, frame) or "" when the camera has no plates (overlays then go on a
  // dark background). Plates must exist for every reviewed frame and match the camera's size.
  std::function<std::string(const std::string& camera, int frame)> plate_path;
  // Curves for the report (one value per frame of [first_frame, first_frame + frame_count)).
  std::vector<ReportCurve> strain, jaw, eye;
  // The skin's face mask (vertex ids; empty: every vertex), where the page's wireframe goes.
  std::vector<int> face_mask;
  // Page label of the solve ("A: solve").
  std::string label = "A";
  // A second solve of the same frames for the page's side-by-side comparison (A/B); none when
  // compare_frame_source is empty. Its errors are computed against the same observations.
  std::function<ReviewFrame(int frame)> compare_frame_source;
  std::string compare_label = "B";
  std::vector<ReportCurve> compare_jaw, compare_eye;
};

struct ReviewSummary {
  int frames = 0;          // frames in the range (errors computed for each)
  int images = 0;          // overlay images written
  int flagged = 0;         // flagged frames
  std::vector<int> flagged_frames;
  double seconds = 0;      // whole run
  double images_per_second = 0;
  bool video_written = false;
  std::string video_note;  // why no video, when asked for and not written
  std::string report_path;
  std::string page_path;   // review.html ("" without the page)
  double page_bytes = 0;   // its size, and the size of its plates
  double page_plate_bytes = 0;
};

// Checks the inputs against the options (cameras, frame range, plates present with the right
// size, observations for known cameras), then renders. Throws InputError naming the bad
// camera, file or frame before anything is written.
ReviewSummary RunReview(const ReviewOptions& options, const ReviewInputs& inputs);

// Observations of one camera at a frame, aligned with the scene's marker names.
CameraObservations ObservationsAt(const ReviewInputs& inputs, const std::string& camera, int frame);

// A plate as linear RGB (CV_32FC3) of the camera's size; gray plates are expanded. Throws
// InputError naming the file when missing or of another size than the camera.
cv::Mat LoadPlateRgb(const std::string& path, const Camera& camera);

}  // namespace sinew
