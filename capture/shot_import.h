#pragma once
// `sinew shot import` (docs/own-shoot.md): a studio's shoot becomes a sinew shot (DESIGN §4) in
// one step, in either of two forms.
//
// - Footage: per camera a video file (OpenCV VideoCapture), a printf image-sequence pattern or a
//   glob, with a frame offset for sync, plus a calibration (sinew calibration.json, a COLMAP
//   model or OpenCV YAML files). Output: shot.json, calibration.json and
//   plates/<camera>/%06d.png, ready for `sinew track`.
// - Labelled markers: a C3D or TRC file with the studio's labels, a name map onto the actor's
//   marker layout, units, axes and rate. Output: shot.json, markers.json, markers3d.c3d (rig
//   space), head_from_rig.json when stabilised, and markers_head.c3d (head space), ready for
//   `sinew solve`.
//
// Everything is validated before anything is written, and the shot is staged
// (core/file.h StagedDirectory), so bad input leaves no output folder. Bad input throws
// InputError naming the file, field or line and what was expected. Both forms write
// shot_import_report.json (`sinew.shot_import_report` v1).

#include <Eigen/Core>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "calibration/camera.h"
#include "calibration/colmap.h"
#include "capture/marker_layout.h"
#include "capture/tracks.h"

namespace sinew {

// ---------------------------------------------------------------------------------------------
// Footage.

enum class CalibrationFormat {
  kAuto,    // by what the path is: *.json -> sinew; a folder with cameras.txt/.bin -> colmap;
            // *.yml/*.yaml or a folder of them -> opencv
  kSinew,   // calibration.json (calibration/camera.h ReadCalibration)
  kColmap,  // a COLMAP sparse model folder, text or binary (calibration/colmap.h)
  kOpenCv,  // OpenCV FileStorage YAML, one file per camera (ReadOpenCvYaml), or a folder of them
};
std::string ToString(CalibrationFormat format);  // "auto", "sinew", "colmap", "opencv"
// Inverse of ToString; throws InputError naming `field` and the known names.
CalibrationFormat CalibrationFormatFromString(const std::string& name,
                                              const std::string& field = "--calibration-format");

struct CalibrationImportOptions {
  std::string path;  // file or folder
  CalibrationFormat format = CalibrationFormat::kAuto;
  // COLMAP only: how images become cameras and the model's unit (calibration/colmap.h).
  ColmapImportOptions colmap;
};
// Reads a calibration in any of the formats above and checks it (Calibration::Check). OpenCV
// YAML cameras are named by the file's camera_name, else its stem. `format_used` (optional)
// receives the resolved format. Throws InputError naming the path.
Calibration ReadAnyCalibration(const CalibrationImportOptions& options,
                               CalibrationFormat* format_used = nullptr);

// Where one camera's frames come from.
enum class FootageKind {
  kVideo,    // a video file; frames numbered 0, 1, ... in decoding order
  kPattern,  // a printf pattern with one integer conversion (%d, %04d, %6d); the numbers are the
             // files' own
  kGlob,     // a shell glob (* ? [..]) over files; numbered 0, 1, ... in natural name order
             // (digit runs compared as numbers, so take9 < take10)
};
std::string ToString(FootageKind kind);  // "video", "pattern", "glob"

struct FootageSource {
  std::string camera;  // a camera of the calibration
  std::string path;    // video file, printf pattern or glob
  // Sync: camera frame `f + offset` is shot frame f.
  int offset = 0;
};
// Parses NAME=PATH[@OFFSET] (the offset is an optional trailing @ and integer, so a path may
// itself contain '@'). Throws InputError naming `field` and the expected form.
FootageSource ParseFootageSource(const std::string& text, const std::string& field = "--camera");

struct FootageImportOptions {
  std::string out_dir;  // the shot folder (replaced when it exists)
  std::string name;     // shot name; empty: the out folder's name
  CalibrationImportOptions calibration;
  std::vector<FootageSource> cameras;
  // Frames per second; 0: read from the videos (which must agree). Image sequences carry no
  // rate, so footage without a video needs it.
  double fps = 0.0;
  // A declared fps that differs from a video's is an error unless this is set.
  bool force_fps = false;
  // First shot frame; empty: the first frame every camera has (after offsets).
  std::optional<int> first_frame;
  // Shot frames; 0: every frame from first_frame that all cameras have.
  int frame_count = 0;
  // Threads over cameras; 0: all cores.
  int threads = 0;

  void Check() const;  // Throws InputError naming the bad option.
};

struct FootageCameraSummary {
  std::string camera, path;
  FootageKind kind = FootageKind::kVideo;
  int offset = 0;
  // The camera frame numbers available: [first_available, first_available + available).
  int first_available = 0, available = 0;
  double fps = 0.0;  // the video's rate; 0 for image sequences
  int width = 0, height = 0, channels = 0, bit_depth = 8;  // of the written plates
};

struct FootageImportSummary {
  std::string out_dir;
  CalibrationFormat calibration_format = CalibrationFormat::kAuto;
  double fps = 0.0;
  std::string fps_source;  // "declared", "video", "declared (forced over the video's)"
  int first_frame = 0, frame_count = 0;
  std::vector<FootageCameraSummary> cameras;
  // Calibration cameras that got no footage (left out of the shot's calibration.json).
  std::vector<std::string> unused_calibration_cameras;
  long frames_written = 0;
};

// Validates the calibration, the camera names (each must be a calibration camera: an error lists
// both the given and the calibration's names), every source's frame range after its offset and
// image size (the calibration's), then writes the shot. Plates are PNG at the source's bit depth
// (8 or 16), one channel when the source frame is grey (colour channels all equal), else colour.
FootageImportSummary ImportFootage(const FootageImportOptions& options);

// ---------------------------------------------------------------------------------------------
// Labelled markers.

// name_map.json: {"format": "sinew.marker_name_map", "version": 1,
//   "map": {"STUDIO_LABEL": "sinew_marker_name", ...}, "ignore": ["STUDIO_LABEL", ...]}
// "ignore" is optional. Reading rejects a label given twice, two labels onto one marker, a label
// both mapped and ignored, empty names and an empty map.
inline constexpr const char* kMarkerNameMapFormat = "sinew.marker_name_map";
inline constexpr int kMarkerNameMapVersion = 1;
struct MarkerNameMap {
  std::map<std::string, std::string> map;  // studio label -> sinew marker
  std::set<std::string> ignore;            // studio labels deliberately left out
};
MarkerNameMap ReadMarkerNameMap(const std::string& path);
void WriteMarkerNameMap(const std::string& path, const MarkerNameMap& map);

// Which source axis (and sign) becomes each of sinew's X, Y, Z: "x,z,-y" means X = x, Y = z,
// Z = -y. Returns the 3x3 signed permutation A with p_sinew = A p_source. Throws InputError
// naming `field` unless each of x, y, z appears once.
Eigen::Matrix3d ParseAxes(const std::string& text, const std::string& field = "--axes");

// Where the file's coordinates live.
enum class MarkerSpace {
  kRig,   // a capture frame the head moves in: stabilised on the layout's stable markers
  kHead,  // already the actor's head space (sinew's: +Y up, +Z out of the face, +X to the
          // actor's left): kept as they are
};
std::string ToString(MarkerSpace space);  // "rig", "head"
MarkerSpace MarkerSpaceFromString(const std::string& name, const std::string& field = "--space");

struct MarkerImportOptions {
  std::string out_dir;        // the shot folder (replaced when it exists)
  std::string name;           // shot name; empty: the out folder's name
  std::string tracks_path;    // .c3d or .trc
  std::string name_map_path;  // sinew.marker_name_map
  // The actor's markers.json, or an actor package folder holding one. The actor's neutral mesh
  // (actor.json's files.neutral beside it) is used when present: stabilisation needs it, and
  // it checks the units and the head space.
  std::string layout_path;
  // "mm", "cm" or "m"; empty: the file's (C3D POINT:UNITS, TRC Units). A file without units
  // needs it. A declared unit that differs from the file's is an error unless force_units, and
  // then it wins: coordinates are rescaled from the file's unit to the declared one.
  std::string units;
  bool force_units = false;
  std::string axes = "x,y,z";
  // Frames per second; 0: the file's. A declared rate that differs is an error unless force_fps.
  double fps = 0.0;
  bool force_fps = false;
  MarkerSpace space = MarkerSpace::kRig;
  // Unmapped labels (in the file, neither mapped nor ignored) and missing labels (mapped, not in
  // the file) are errors unless this is set; then they are listed in the report.
  bool allow_missing = false;
  // Frames of the file to import: first (the file's numbering; empty: its first) and count
  // (0: to its end).
  std::optional<int> first_frame;
  int frame_count = 0;
  // kRig: temporal smoothing of head_from_rig, frames (0: per frame; a studio's capture volume
  // sees the whole head move, not a slow helmet slip).
  int smoothing_frames = 0;
  // kRig: after stabilisation the stable markers must sit this close to their neutral positions
  // (median over frames of the per-frame RMS, mm); kHead: without any fit. Larger means the
  // axes, the map or the space are wrong.
  double max_stable_rms_mm = 3.0;
  // With the neutral: the markers' spread must be within this factor of the neutral's (catches
  // wrong units).
  double max_scale_ratio = 2.0;
  int threads = 0;

  void Check() const;  // Throws InputError naming the bad option.
};

struct MarkerImportSummary {
  std::string out_dir;
  std::string file_units;  // as the file states them; empty when it does not
  std::string units;       // used
  double fps = 0.0;
  std::string fps_source;  // "file", "declared", "declared (forced over the file's)"
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
  bool mirrored = false;  // the axes change handedness
  int first_frame = 0, frame_count = 0;
  int file_markers = 0;  // labels in the file
  int markers = 0;       // imported (layout markers with a label in the file)
  int layout_markers = 0;
  long valid_samples = 0;
  std::vector<std::string> unmapped_labels;                  // in the file, not in the map
  std::vector<std::pair<std::string, std::string>> missing;  // (label, marker) not in the file
  std::vector<std::string> ignored_labels;                   // in the file and ignored
  std::vector<std::string> labels_without_samples;           // mapped, present, never valid
  std::vector<std::string> layout_markers_not_mapped;        // no label maps onto them
  bool neutral_found = false;
  // Spread / neutral spread (median over frames); absent when unchecked (no neutral, or no frame
  // with 3 valid markers).
  std::optional<double> scale_ratio;
  bool stabilized = false;
  int stable_markers = 0, frames_failed = 0;
  // Median RMS of the stable markers from their neutral positions; absent when unchecked.
  std::optional<double> median_stable_rms_mm;
};

// Reads and validates everything, then writes the shot.
MarkerImportSummary ImportMarkers(const MarkerImportOptions& options);

}  // namespace sinew
