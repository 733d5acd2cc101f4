// `sinew shot import`: a studio's shoot -> a sinew shot (capture/shot_import.h), from footage
// and a calibration, or from a labelled C3D/TRC file and a marker name map.
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "capture/shot_import.h"
#include "cli/commands.h"
#include "core/error.h"

namespace sinew::cli {
namespace {

struct ShotImportArgs {
  std::string out_dir, name;
  // Footage.
  std::string calibration, calibration_format = "auto";
  bool colmap_per_camera = false;
  double colmap_scale_mm = 1.0;
  std::vector<std::string> cameras;
  // Labelled markers.
  std::string tracks, name_map, markers, units, axes = "x,y,z", space = "rig";
  bool force_units = false, allow_missing = false;
  int smoothing_frames = 0;
  double max_stable_rms_mm = 3.0;
  // Both.
  double fps = 0.0;
  bool force_fps = false;
  int first_frame = 0, frames = 0, threads = 0;
  bool has_first_frame = false;
};

void PrintList(const char* what, const std::vector<std::string>& items) {
  if (items.empty()) return;
  std::printf("%s (%zu):", what, items.size());
  for (const std::string& s : items) std::printf(" %s", s.c_str());
  std::printf("\n");
}

void RunFootage(const ShotImportArgs& a) {
  FootageImportOptions o;
  o.out_dir = a.out_dir;
  o.name = a.name;
  o.calibration.path = a.calibration;
  o.calibration.format = CalibrationFormatFromString(a.calibration_format);
  o.calibration.colmap.grouping =
      a.colmap_per_camera ? ColmapCameraGrouping::kPerCamera : ColmapCameraGrouping::kPerImage;
  o.calibration.colmap.scale_to_mm = a.colmap_scale_mm;
  for (const std::string& c : a.cameras) o.cameras.push_back(ParseFootageSource(c));
  o.fps = a.fps;
  o.force_fps = a.force_fps;
  if (a.has_first_frame) o.first_frame = a.first_frame;
  o.frame_count = a.frames;
  o.threads = a.threads;
  const FootageImportSummary s = ImportFootage(o);
  std::printf("calibration: %s (%s)\n", a.calibration.c_str(),
              ToString(s.calibration_format).c_str());
  for (const FootageCameraSummary& c : s.cameras) {
    std::printf(
        "%s: %s %s, camera frames %d..%d of %d..%d (offset %d), %dx%d, %d channel(s), %d-bit\n",
        c.camera.c_str(), ToString(c.kind).c_str(), c.path.c_str(), s.first_frame + c.offset,
        s.first_frame + s.frame_count - 1 + c.offset, c.first_available,
        c.first_available + c.available - 1, c.offset, c.width, c.height, c.channels, c.bit_depth);
  }
  PrintList("calibration cameras without footage, left out", s.unused_calibration_cameras);
  std::printf("shot frames %d..%d at %g fps (%s): wrote %ld plates into %s\n", s.first_frame,
              s.first_frame + s.frame_count - 1, s.fps, s.fps_source.c_str(), s.frames_written,
              s.out_dir.c_str());
}

void RunMarkers(const ShotImportArgs& a) {
  MarkerImportOptions o;
  o.out_dir = a.out_dir;
  o.name = a.name;
  o.tracks_path = a.tracks;
  o.name_map_path = a.name_map;
  o.layout_path = a.markers;
  o.units = a.units;
  o.force_units = a.force_units;
  o.axes = a.axes;
  o.fps = a.fps;
  o.force_fps = a.force_fps;
  o.space = MarkerSpaceFromString(a.space);
  o.allow_missing = a.allow_missing;
  if (a.has_first_frame) o.first_frame = a.first_frame;
  o.frame_count = a.frames;
  o.smoothing_frames = a.smoothing_frames;
  o.max_stable_rms_mm = a.max_stable_rms_mm;
  o.threads = a.threads;
  const MarkerImportSummary s = ImportMarkers(o);
  std::printf(
      "%s: %d labels, frames %d..%d at %g fps (%s), units %s%s, axes %s%s\n", a.tracks.c_str(),
      s.file_markers, s.first_frame, s.first_frame + s.frame_count - 1, s.fps, s.fps_source.c_str(),
      s.units.c_str(),
      s.file_units.empty() ? " (declared)" : (s.units == s.file_units ? " (file)" : " (forced)"),
      a.axes.c_str(), s.mirrored ? " (mirrors the data)" : "");
  std::printf("imported %d of the layout's %d markers, %ld valid samples\n", s.markers,
              s.layout_markers, s.valid_samples);
  PrintList("unmapped labels (in the file, not in the map)", s.unmapped_labels);
  std::vector<std::string> missing;
  for (const auto& [label, marker] : s.missing) missing.push_back(label + "->" + marker);
  PrintList("missing labels (mapped, not in the file)", missing);
  PrintList("ignored labels", s.ignored_labels);
  PrintList("labels without a valid sample", s.labels_without_samples);
  if (s.scale_ratio) std::printf("spread against the actor's neutral: %.3f\n", *s.scale_ratio);
  if (s.stabilized) {
    std::printf("stabilised on %d stable markers: median rms %.3f mm, %d frames failed\n",
                s.stable_markers, s.median_stable_rms_mm.value_or(0.0), s.frames_failed);
  } else if (s.median_stable_rms_mm) {
    std::printf("head space: the %d stable markers sit %.3f mm (median rms) from the neutral\n",
                s.stable_markers, *s.median_stable_rms_mm);
  }
  std::printf("wrote %s (report: shot_import_report.json)\n", s.out_dir.c_str());
}

}  // namespace

void AddShotCommand(CLI::App& app) {
  auto* shot = app.add_subcommand("shot", "Bring in a studio's shoot as a sinew shot");
  shot->require_subcommand(1);
  auto* cmd = shot->add_subcommand("import",
                                   "Footage + calibration -> plates for sinew track; or a labelled "
                                   "C3D/TRC + name map -> markers for "
                                   "sinew solve");
  auto a = std::make_shared<ShotImportArgs>();
  cmd->add_option("--out", a->out_dir, "shot folder to write (replaced if it exists)")->required();
  cmd->add_option("--name", a->name, "shot name (default: the folder's name)");
  const char* footage = "Footage (plates)";
  auto* calibration =
      cmd->add_option(
             "--calibration", a->calibration,
             "calibration.json, a COLMAP model folder, or OpenCV YAML (a file or a folder of them)")
          ->group(footage);
  cmd->add_option("--calibration-format", a->calibration_format, "auto|sinew|colmap|opencv")
      ->capture_default_str()
      ->group(footage);
  cmd->add_flag(
         "--colmap-per-camera", a->colmap_per_camera,
         "COLMAP: one camera per COLMAP camera, named after its images' folder (default: one per "
         "image, named after its stem)")
      ->group(footage);
  cmd->add_option("--colmap-scale-mm", a->colmap_scale_mm, "COLMAP: millimetres per model unit")
      ->capture_default_str()
      ->group(footage);
  auto* camera =
      cmd->add_option(
             "--camera", a->cameras,
             "NAME=PATH[@OFFSET], repeated: a video, a printf pattern (take_%04d.png) or a "
             "quoted glob ('take_*.png'); camera frame f+OFFSET is shot frame f")
          ->group(footage);
  const char* markers = "Labelled markers (C3D/TRC)";
  auto* tracks =
      cmd->add_option("--tracks", a->tracks, "labelled markers: .c3d or .trc")->group(markers);
  auto* name_map = cmd->add_option("--name-map", a->name_map,
                                   "sinew.marker_name_map JSON: studio label -> marker")
                       ->group(markers);
  auto* layout =
      cmd->add_option(
             "--markers", a->markers,
             "the actor's markers.json (or its actor package; its neutral is used when there)")
          ->group(markers);
  cmd->add_option("--units", a->units, "mm|cm|m (default: the file's)")->group(markers);
  cmd->add_flag("--force-units", a->force_units, "--units wins over the file's units")
      ->group(markers);
  cmd->add_option("--axes", a->axes, "source axis for sinew's X,Y,Z, signed (e.g. x,z,-y)")
      ->capture_default_str()
      ->group(markers);
  cmd->add_option("--space", a->space,
                  "rig: stabilise on the stable markers (needs the actor's neutral); head: already "
                  "the actor's "
                  "head space")
      ->capture_default_str()
      ->group(markers);
  cmd->add_flag("--allow-missing", a->allow_missing,
                "import despite unmapped or missing labels (listed in shot_import_report.json)")
      ->group(markers);
  cmd->add_option("--smoothing-frames", a->smoothing_frames,
                  "--space rig: smoothing of head_from_rig (0: per frame)")
      ->capture_default_str()
      ->group(markers);
  cmd->add_option("--max-stable-rms-mm", a->max_stable_rms_mm,
                  "stable markers farther than this from the neutral (median rms) are an error")
      ->capture_default_str()
      ->group(markers);
  cmd->add_option("--fps", a->fps, "frame rate (default: the video's or the file's)");
  cmd->add_flag("--force-fps", a->force_fps, "--fps wins over the video's or the file's rate");
  auto* first = cmd->add_option(
      "--first-frame", a->first_frame,
      "first shot frame (footage) or file frame (markers); default: the first all have");
  cmd->add_option("--frames", a->frames, "frame count (default: all from the first frame)");
  cmd->add_option("--threads", a->threads, "threads (0: all cores)")->capture_default_str();
  for (CLI::Option* f : {calibration, camera}) {
    for (CLI::Option* m : {tracks, name_map, layout}) f->excludes(m);
  }
  cmd->callback([a, first, calibration, camera, tracks, name_map, layout] {
    a->has_first_frame = first->count() > 0;
    const bool is_footage = calibration->count() > 0 || camera->count() > 0;
    const bool is_markers = tracks->count() > 0 || name_map->count() > 0 || layout->count() > 0;
    if (is_footage) {
      if (!calibration->count())
        SINEW_THROW_INPUT() << "--calibration: footage needs the cameras' calibration";
      if (!camera->count())
        SINEW_THROW_INPUT() << "--camera: expected at least one NAME=PATH_OR_PATTERN[@OFFSET]";
      RunFootage(*a);
    } else if (is_markers) {
      if (!tracks->count())
        SINEW_THROW_INPUT() << "--tracks: expected the labelled .c3d or .trc file";
      if (!name_map->count())
        SINEW_THROW_INPUT() << "--name-map: expected the studio-label -> marker map";
      if (!layout->count()) SINEW_THROW_INPUT() << "--markers: expected the actor's markers.json";
      RunMarkers(*a);
    } else {
      SINEW_THROW_INPUT()
          << "shot import: give footage (--calibration, --camera ...) or labelled markers "
             "(--tracks, --name-map, --markers)";
    }
  });
}

}  // namespace sinew::cli
