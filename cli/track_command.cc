// `sinew track`: labelled 2D marker tracks from a shot's plates (capture/dot_tracker.h).
#include <cstdio>
#include <memory>
#include <sstream>

#include "calibration/camera.h"
#include "capture/dot_tracker.h"
#include "capture/multiview_labels.h"
#include "capture/shot.h"
#include "cli/commands.h"
#include "core/error.h"
#include "core/file.h"
#include "core/parallel.h"
#include "model/actor.h"
#include "review/image_io.h"

namespace sinew::cli {
namespace {

struct TrackArgs {
  std::string shot_dir, actor_dir, cameras, frames, out_dir = "tracks2d";
  int threads = 0;
  DotTrackerOptions tracker;
  bool across_views = true;
  MultiViewLabelOptions multiview;
};

// The actor package inside DIR (a `synth actor --out` directory) or DIR itself.
std::string ActorDir(const std::string& dir) {
  if (FileExists(JoinPath(dir, "actor/actor.json"))) return JoinPath(dir, "actor");
  return dir;
}

std::vector<std::string> SplitCommas(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

// "A:B" -> [A, B) frame numbers, inside the shot's range.
void ParseFrames(const std::string& text, const ShotInfo& shot, int* first, int* count) {
  *first = shot.first_frame;
  *count = shot.frame_count;
  if (text.empty()) return;
  const size_t colon = text.find(':');
  int a = 0, b = 0;
  char tail = 0;
  if (colon == std::string::npos || std::sscanf(text.substr(0, colon).c_str(), "%d%c", &a, &tail) != 1 ||
      std::sscanf(text.substr(colon + 1).c_str(), "%d%c", &b, &tail) != 1) {
    SINEW_THROW_INPUT() << "--frames: expected A:B (frame numbers, B exclusive), got '" << text << "'";
  }
  if (a >= b || a < shot.first_frame || b > shot.first_frame + shot.frame_count) {
    SINEW_THROW_INPUT() << "--frames: " << text << " is not a non-empty range inside the shot's frames "
                        << shot.first_frame << ":" << shot.first_frame + shot.frame_count;
  }
  *first = a;
  *count = b - a;
}

void RunTrack(const TrackArgs& args) {
  args.tracker.Check();
  args.multiview.Check();
  if (args.out_dir.empty() || args.out_dir.find("..") != std::string::npos || args.out_dir[0] == '/') {
    SINEW_THROW_INPUT() << "--out-dir: expected a folder relative to the shot, got '" << args.out_dir << "'";
  }
  ShotInfo shot = ReadShot(args.shot_dir);
  const Calibration calib = ReadCalibration(shot.Path(shot.calibration));
  calib.Check();
  const Actor actor = ReadActor(ActorDir(args.actor_dir));
  std::vector<std::string> cameras = SplitCommas(args.cameras);
  if (cameras.empty()) {
    for (const auto& [name, pattern] : shot.plates) cameras.push_back(name);
  }
  if (cameras.empty()) SINEW_THROW_INPUT() << shot.Path("shot.json") << ": plates: no cameras have plates";
  for (const std::string& c : cameras) {
    calib.Get(c);  // throws naming the known cameras
    if (!shot.plates.count(c)) {
      SINEW_THROW_INPUT() << shot.Path("shot.json") << ": plates: no plates for camera '" << c << "'";
    }
  }
  int first = 0, count = 0;
  ParseFrames(args.frames, shot, &first, &count);
  const MarkerPrior prior = MakeMarkerPrior(actor.markers, actor.neutral);

  std::vector<Tracks2d> tracks(cameras.size());
  std::vector<DotTrackerSummary> summaries(cameras.size());
  std::vector<std::vector<std::vector<Dot>>> detections(cameras.size());
  const bool across = args.across_views && cameras.size() >= 2;
  ParallelFor(0, int(cameras.size()), args.threads, [&](int i) {
    const Camera& cam = calib.Get(cameras[i]);
    tracks[i] = TrackDots(
        args.tracker, cam, prior, Rigid3d(), first, count, shot.fps,
        [&](int f) { return ReadPlate(shot.PlatePath(cam.name, f)); }, &summaries[i],
        across ? &detections[i] : nullptr);
  });
  if (across) {
    MultiViewLabelOptions o = args.multiview;
    o.threads = args.threads;
    o.max_dot_radius_px = args.tracker.detection.max_radius_px;
    std::vector<PlateLoader> plates;
    for (const std::string& name : cameras) {
      plates.push_back([&shot, name](int f) { return ReadPlate(shot.PlatePath(name, f)); });
    }
    const MultiViewLabelSummary s =
        LabelAcrossViews(o, calib, prior, Rigid3d(), detections, &tracks, plates);
    std::printf(
        "across the cameras: %ld points from agreeing views; %ld labels added, %ld moved, %ld "
        "removed, "
        "%ld measured at the projection\n",
        s.points, s.added, s.replaced, s.removed, s.measured);
  }
  // No silent failure: a camera with no labelled dot on any frame (wrong plates, calibration or
  // detection settings) is an error naming it, not an empty track file; nothing is written.
  std::string empty_cameras;
  for (size_t i = 0; i < cameras.size(); ++i) {
    if ((tracks[i].weight.array() > 0).any()) continue;
    empty_cameras += (empty_cameras.empty() ? "" : ", ") + cameras[i] + " (" +
                     std::to_string(summaries[i].detections) + " dots detected)";
  }
  if (!empty_cameras.empty()) {
    SINEW_THROW_INPUT() << "track: no dot labelled on any of the " << count << " frames " << first
                        << ":" << first + count << " of camera(s) " << empty_cameras
                        << ": check the plates, the calibration and the detection options, or "
                           "leave the camera out with --cameras";
  }
  // Everything is tracked: now write. Each CSV goes to a temporary file and is renamed into
  // place; an existing file is kept as <file>.bak.
  MakeDirectories(shot.Path(args.out_dir));
  for (size_t i = 0; i < cameras.size(); ++i) {
    const std::string rel = JoinPath(args.out_dir, cameras[i] + ".csv");
    const std::string path = shot.Path(rel);
    const std::string tmp = path + ".tmp";
    WriteTracks2dCsv(tmp, tracks[i]);
    if (FileExists(path) && std::rename(path.c_str(), (path + ".bak").c_str()) != 0) {
      SINEW_THROW_INPUT() << path << ": cannot back up to " << path << ".bak";
    }
    if (std::rename(tmp.c_str(), path.c_str()) != 0) SINEW_THROW_INPUT() << path << ": cannot write";
    shot.tracks2d[cameras[i]] = rel;
    const DotTrackerSummary& s = summaries[i];
    // Samples written: the tracker's, after the check across the cameras.
    const long written = long((tracks[i].weight.array() > 0).count());
    const long frames_without_dots =
        long((!(tracks[i].weight.array() > 0).rowwise().any()).count());
    std::printf(
        "%s: %d frames, %ld samples (%d labelled on frame %d, %ld tracked, %ld dropped, %ld "
        "re-acquired), %ld frames without a labelled dot -> %s\n",
        cameras[i].c_str(), s.frames, written, s.labelled_first_frame, first, s.tracked, s.dropped,
        s.reacquired, frames_without_dots, rel.c_str());
  }
  WriteShot(shot.dir, shot);
}

}  // namespace

void AddTrackCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("track", "Detect, label and track the painted dots of a shot's plates");
  auto a = std::make_shared<TrackArgs>();
  cmd->add_option("--shot", a->shot_dir, "shot directory (shot.json)")->required();
  cmd->add_option("--actor", a->actor_dir, "actor package (markers.json and the neutral mesh)")->required();
  cmd->add_option("--cameras", a->cameras, "comma-separated cameras (default: all with plates)");
  cmd->add_option("--frames", a->frames, "A:B frame numbers, B exclusive (default: the whole shot)");
  cmd->add_option("--out-dir", a->out_dir, "folder in the shot for <camera>.csv")->capture_default_str();
  cmd->add_option("--threads", a->threads, "threads over cameras (0: all cores)")->capture_default_str();
  DotTrackerOptions& o = a->tracker;
  cmd->add_option("--dot-radius-mm", o.dot_radius_mm, "painted dot radius")->capture_default_str();
  cmd->add_option("--max-dot-radius-px", o.detection.max_radius_px, "largest dot radius")->capture_default_str();
  cmd->add_option("--min-dot-radius-px", o.detection.min_radius_px, "smallest dot radius")->capture_default_str();
  cmd->add_option("--snap-radius-px", o.snap_radius_px, "LK prediction -> detection radius")->capture_default_str();
  cmd->add_option("--label-gate-mm", o.label_gate_mm, "final labelling gate on the face")->capture_default_str();
  cmd->add_option("--initial-gate-mm", o.initial_gate_mm, "first labelling gate on the face")->capture_default_str();
  cmd->add_option("--reacquire-gate-mm", o.reacquire_gate_mm, "re-acquisition gate")->capture_default_str();
  cmd->add_option("--lk-window-px", o.lk_window_px, "Lucas-Kanade window (odd)")->capture_default_str();
  cmd->add_option("--lk-levels", o.lk_levels, "Lucas-Kanade pyramid levels")->capture_default_str();
  cmd->add_flag("--across-views,!--no-across-views", a->across_views,
                "label each camera from the point the other cameras agree on (default: on)");
  cmd->add_flag("--measure-missing,!--no-measure-missing", a->multiview.measure_missing,
                "across the views: measure dots with no detection inside their predicted outline "
                "(default: on)");
  cmd->add_option("--across-take-px", a->multiview.take_px,
                  "across the views: take the detection within this of the projection")
      ->capture_default_str();
  cmd->callback([a] { RunTrack(*a); });
}

}  // namespace sinew::cli
