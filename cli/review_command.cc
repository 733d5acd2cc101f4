// `sinew review`: overlays of a solve (or the shot's ground truth) on the plates, MP4s, a contact
// sheet and report.html (DESIGN §5.11; review/review.h); jaw keys from the command line or an
// interactive viewer (solver/jaw_keys.h).
#include <cstdio>
#include <filesystem>
#include <cstdlib>
#include <memory>

#include <opencv2/highgui.hpp>
#include <opencv2/imgproc.hpp>

#include "capture/marker_layout.h"
#include "capture/shot.h"
#include "capture/stabilization.h"
#include "capture/tracks.h"
#include "cli/commands.h"
#include "core/error.h"
#include "core/file.h"
#include "core/logging.h"
#include "core/media.h"
#include "export/curves.h"
#include "model/actor.h"
#include "model/dataset.h"
#include "model/puppet.h"
#include "review/image_io.h"
#include "review/review.h"
#include "solver/jaw_keys.h"
#include "solver/solve.h"

namespace sinew::cli {
namespace {

struct ReviewArgs {
  std::string actor_dir, shot_dir, puppet_dir, solve_dir, frames, layers = "mesh,teeth,eyes,markers,hud";
  std::string compare_dir, compare_puppet_dir;  // the page's second solve (A/B)
  bool truth = false, interactive = false, fail_on_flags = false;
  std::string jaw_keys_in, jaw_keys_out;
  std::vector<std::string> keys;
  ReviewOptions options;
};

// Everything a review needs, read from disk; frame_source captures this object.
struct LoadedReview {
  Actor actor;
  ShotInfo shot;
  MarkerLayout layout;
  StabilizationResult stabilization;
  // Solve.
  std::unique_ptr<Puppet> puppet;
  Curves curves;
  std::vector<int> columns;  // SolveChannels -> curves column
  JawKeys keys;
  // The comparison solve (--compare) and its puppet (the first one unless --compare-puppet).
  std::unique_ptr<Puppet> compare_puppet;
  Curves compare_curves;
  std::vector<int> compare_columns;
  // Truth.
  ClipMeshes truth_meshes;
  PoseTrack truth_poses;
  ReviewInputs inputs;

  // θ, γ of a frame of the solve (jaw keys applied) or of the comparison solve.
  void SolvedParameters(int frame, PoseParameters* theta, Eigen::VectorXd* gamma, bool compare = false) const {
    const Curves& cv = compare ? compare_curves : curves;
    const std::vector<int>& cols = compare ? compare_columns : columns;
    const int S = (compare ? compare_puppet : puppet)->num_strains();
    const int row = frame - cv.first_frame;
    Eigen::VectorXd v(cols.size());
    for (size_t c = 0; c < cols.size(); ++c) v[c] = cv.values(row, cols[c]);
    *gamma = v.head(S);
    *theta = v.segment<kNumPoseParameters>(S);
    if (compare) return;
    if (const JawKey* k = keys.Find(frame)) theta->segment<3>(kThetaJaw) = k->jaw_controls;
  }

  ReviewFrame SolveFrame(int frame, const PoseParameters& theta, const Eigen::VectorXd& gamma,
                         bool compare = false) const {
    const Puppet& p = *(compare ? compare_puppet : puppet);
    ReviewFrame r;
    r.frame = frame;
    r.skin_in_head = p.EvaluateMesh(theta, gamma);
    for (const RigidPart& part : inputs.scene.parts) r.part_from_rest.push_back(p.PartTransform(part, theta));
    r.markers_in_head = layout.Evaluate(r.skin_in_head, p.faces);
    r.head_from_rig = HeadFromRig(frame);
    return r;
  }

  ReviewFrame TruthFrame(int frame) const {
    const int row = frame - shot.first_frame;
    ReviewFrame r;
    r.frame = frame;
    r.skin_in_head = truth_meshes.Frame(row);
    const FramePose& pose = truth_poses.frames[row];
    std::vector<Rigid3d> joints(kNumJoints);
    {
      const Eigen::Vector3d pivot = actor.joint_rest_positions[int(Joint::kJaw)];
      const Eigen::Matrix3d R = AxisAngleToRotation<double>(pose.jaw_transform.head<3>());
      joints[int(Joint::kJaw)] = Rigid3d(R, pivot - R * pivot + pose.jaw_transform.tail<3>());
    }
    for (int s = 0; s < 2; ++s) {
      const Joint j = s == 0 ? Joint::kEyeLeft : Joint::kEyeRight;
      const Eigen::Vector2d& e = s == 0 ? pose.eye_left : pose.eye_right;
      const Eigen::Vector3d c = actor.joint_rest_positions[int(j)];
      const Eigen::Matrix3d R = YawPitchToRotation(e.x(), e.y());
      joints[int(j)] = Rigid3d(R, c - R * c);
    }
    for (const RigidPart& p : inputs.scene.parts) r.part_from_rest.push_back(joints[int(p.joint)]);
    r.markers_in_head = layout.Evaluate(r.skin_in_head, actor.neutral.faces);
    r.head_from_rig = HeadFromRig(frame);
    return r;
  }

  Rigid3d HeadFromRig(int frame) const {
    const int row = frame - stabilization.first_frame;
    if (row < 0 || row >= stabilization.num_frames()) return Rigid3d();
    return stabilization.head_from_rig[row];
  }
};

// The last component of a directory path (the page's solve labels).
std::string DirName(const std::string& dir) {
  std::filesystem::path p(dir);
  if (p.filename().empty()) p = p.parent_path();
  return p.filename().string();
}

// A solve's curves.json with the columns of the puppet's SolveChannels.
Curves ReadSolveCurves(const std::string& path, const Puppet& puppet, std::vector<int>* columns) {
  Curves curves = ReadCurvesJson(path);
  columns->clear();
  for (const std::string& ch : SolveChannels(puppet)) {
    const int col = curves.ChannelIndex(ch);
    if (col < 0) SINEW_THROW_INPUT() << path << ": lacks channel " << ch << " of the puppet";
    columns->push_back(col);
  }
  return curves;
}

// --compare DIR: the page's second solve, over frames f0..f1 of the first.
void LoadCompare(const ReviewArgs& a, LoadedReview* L, int f0, int f1) {
  const std::string puppet_dir = a.compare_puppet_dir.empty() ? a.puppet_dir : a.compare_puppet_dir;
  L->compare_puppet = std::make_unique<Puppet>(ReadPuppet(puppet_dir));
  const Puppet& p = *L->compare_puppet;
  if (p.num_vertices() != L->puppet->num_vertices() || p.faces.rows() != L->puppet->faces.rows())
    SINEW_THROW_INPUT() << puppet_dir << ": the comparison puppet has " << p.num_vertices() << " vertices, the solve's "
                        << L->puppet->num_vertices() << " (not the same actor)";
  const std::string path = JoinPath(a.compare_dir, "curves.json");
  L->compare_curves = ReadSolveCurves(path, p, &L->compare_columns);
  if (L->compare_curves.first_frame > f0 || L->compare_curves.last_frame() < f1)
    SINEW_THROW_INPUT() << path << ": frames " << L->compare_curves.first_frame << ".." << L->compare_curves.last_frame()
                        << " do not cover the solve's " << f0 << ".." << f1;
  ReviewInputs& in = L->inputs;
  in.label = "A: " + DirName(a.solve_dir);
  in.compare_label = "B: " + DirName(a.compare_dir);
  const LoadedReview* self = L;
  in.compare_frame_source = [self](int frame) {
    PoseParameters theta;
    Eigen::VectorXd gamma;
    self->SolvedParameters(frame, &theta, &gamma, true);
    return self->SolveFrame(frame, theta, gamma, true);
  };
  in.compare_jaw.resize(3);
  for (int k = 0; k < 3; ++k) in.compare_jaw[k].name = p.jaw_controls[k].name;
  in.compare_eye = {{"left yaw", {}}, {"left pitch", {}}, {"right yaw", {}}, {"right pitch", {}}};
  for (int f = f0; f <= f1; ++f) {
    PoseParameters theta;
    Eigen::VectorXd gamma;
    L->SolvedParameters(f, &theta, &gamma, true);
    for (int k = 0; k < 3; ++k) in.compare_jaw[k].values.push_back(theta[kThetaJaw + k]);
    for (int k = 0; k < 4; ++k) in.compare_eye[k].values.push_back(theta[kThetaEyeLeft + k] * 180 / M_PI);
  }
}

std::unique_ptr<LoadedReview> Load(const ReviewArgs& a) {
  auto L = std::make_unique<LoadedReview>();
  L->actor = ReadActor(a.actor_dir);
  L->shot = ReadShot(a.shot_dir);
  const ShotInfo& shot = L->shot;
  const Calibration calibration = ReadCalibration(shot.Path(shot.calibration));
  const int N = L->actor.num_vertices();
  if (!a.compare_dir.empty() && a.truth)
    SINEW_THROW_INPUT() << "--compare: compares two solves; give it with --solve, not --truth";
  if (a.truth == !a.solve_dir.empty()) {
    SINEW_THROW_INPUT() << "review: give either --solve DIR (with --puppet) or --truth (the shot's ground truth)";
  }
  L->layout = FileExists(shot.Path(shot.markers)) ? ReadMarkerLayout(shot.Path(shot.markers), int(L->actor.neutral.faces.rows()))
                                                  : L->actor.markers;
  ReviewInputs& in = L->inputs;
  in.scene = ReviewScene::FromActor(L->actor);
  in.scene.marker_names = L->layout.Names();
  in.face_mask = L->actor.face_mask;
  in.label = a.truth ? "truth" : "A: " + DirName(a.solve_dir);
  in.shot_name = shot.name.empty() ? "shot" : shot.name;
  in.fps = shot.fps;
  in.calibration = calibration;
  // Stabilisation (the truth's own when reviewing the truth).
  std::string hfr = shot.Path("head_from_rig.json");
  if (a.truth && FileExists(shot.Path("truth/head_from_rig.json"))) hfr = shot.Path("truth/head_from_rig.json");
  if (FileExists(hfr)) {
    L->stabilization = ReadHeadFromRig(hfr);
  } else {
    SINEW_LOG(Warning) << hfr << ": missing; overlays assume head space = rig space (run sinew triangulate)";
  }
  if (a.truth) {
    L->truth_meshes = ReadClipMeshes(shot.Path("truth/meshes.npy"), N, shot.frame_count);
    L->truth_poses = ReadPoses(shot.Path("truth/poses.json"));
    if (int(L->truth_poses.frames.size()) != shot.frame_count)
      SINEW_THROW_INPUT() << shot.Path("truth/poses.json") << ": " << L->truth_poses.frames.size() << " frames, the shot has "
                          << shot.frame_count;
    in.first_frame = shot.first_frame;
    in.frame_count = shot.frame_count;
    const LoadedReview* self = L.get();
    in.frame_source = [self](int frame) { return self->TruthFrame(frame); };
    ReportCurve jaw[3] = {{"open", {}}, {"lateral", {}}, {"protrusion", {}}};
    ReportCurve eye[4] = {{"left yaw", {}}, {"left pitch", {}}, {"right yaw", {}}, {"right pitch", {}}};
    for (const FramePose& p : L->truth_poses.frames) {
      for (int k = 0; k < 3; ++k) jaw[k].values.push_back(p.has_jaw_controls ? p.jaw_controls[k] : NAN);
      eye[0].values.push_back(p.eye_left.x() * 180 / M_PI);
      eye[1].values.push_back(p.eye_left.y() * 180 / M_PI);
      eye[2].values.push_back(p.eye_right.x() * 180 / M_PI);
      eye[3].values.push_back(p.eye_right.y() * 180 / M_PI);
    }
    in.jaw.assign(jaw, jaw + 3);
    in.eye.assign(eye, eye + 4);
  } else {
    if (a.puppet_dir.empty()) SINEW_THROW_INPUT() << "review: --solve needs --puppet (the puppet the solve used)";
    L->puppet = std::make_unique<Puppet>(ReadPuppet(a.puppet_dir));
    const Puppet& puppet = *L->puppet;
    if (puppet.num_vertices() != N || puppet.faces.rows() != L->actor.neutral.faces.rows())
      SINEW_THROW_INPUT() << a.puppet_dir << ": the puppet has " << puppet.num_vertices() << " vertices, the actor "
                          << a.actor_dir << " has " << N << " (not the same actor)";
    const std::string curves_path = JoinPath(a.solve_dir, "curves.json");
    L->curves = ReadSolveCurves(curves_path, puppet, &L->columns);
    // Frames both the solve and the shot have.
    const int f0 = std::max(L->curves.first_frame, shot.first_frame);
    const int f1 = std::min(L->curves.last_frame(), shot.first_frame + shot.frame_count - 1);
    if (f1 < f0)
      SINEW_THROW_INPUT() << curves_path << ": frames " << L->curves.first_frame << ".." << L->curves.last_frame()
                          << " do not overlap the shot's " << shot.first_frame << ".." << shot.first_frame + shot.frame_count - 1;
    in.first_frame = f0;
    in.frame_count = f1 - f0 + 1;
    if (!a.jaw_keys_in.empty()) {
      L->keys = ReadJawKeys(a.jaw_keys_in);
      L->keys.CheckAgainst(a.jaw_keys_in, shot.first_frame, shot.frame_count);
    }
    const LoadedReview* self = L.get();
    in.frame_source = [self](int frame) {
      PoseParameters theta;
      Eigen::VectorXd gamma;
      self->SolvedParameters(frame, &theta, &gamma);
      return self->SolveFrame(frame, theta, gamma);
    };
    if (!a.compare_dir.empty()) LoadCompare(a, L.get(), f0, f1);
    const int S = puppet.num_strains();
    for (int f = f0; f <= f1; ++f) {
      PoseParameters theta;
      Eigen::VectorXd gamma;
      L->SolvedParameters(f, &theta, &gamma);
      if (f == f0) {
        in.strain.resize(S);
        for (int s = 0; s < S; ++s) in.strain[s].name = puppet.muscles[s].name;
        in.jaw.resize(3);
        for (int k = 0; k < 3; ++k) in.jaw[k].name = puppet.jaw_controls[k].name;
        in.eye = {{"left yaw", {}}, {"left pitch", {}}, {"right yaw", {}}, {"right pitch", {}}};
      }
      for (int s = 0; s < S; ++s) in.strain[s].values.push_back(gamma[s]);
      for (int k = 0; k < 3; ++k) in.jaw[k].values.push_back(theta[kThetaJaw + k]);
      for (int k = 0; k < 4; ++k) in.eye[k].values.push_back(theta[kThetaEyeLeft + k] * 180 / M_PI);
    }
  }
  // Observations.
  for (const auto& t : shot.tracks2d) {
    if (calibration.Find(t.first) < 0)
      SINEW_THROW_INPUT() << shot.Path("shot.json") << ": tracks2d names camera '" << t.first
                          << "', which " << shot.calibration << " lacks";
    in.markers2d[t.first] = ReadTracks2dCsv(shot.Path(t.second), t.first, shot.fps);
  }
  for (const Camera& c : calibration.cameras) {
    const std::string p = shot.Path("pupils2d/" + c.name + ".csv"), t = shot.Path("teeth2d/" + c.name + ".csv");
    if (FileExists(p)) in.pupils2d[c.name] = ReadTracks2dCsv(p, c.name, shot.fps);
    if (FileExists(t)) in.teeth2d[c.name] = ReadTracks2dCsv(t, c.name, shot.fps);
  }
  for (const auto& p : shot.plates) {
    if (calibration.Find(p.first) < 0)
      SINEW_THROW_INPUT() << shot.Path("shot.json") << ": plates name camera '" << p.first << "', which "
                          << shot.calibration << " lacks";
  }
  const ShotInfo* s = &L->shot;
  in.plate_path = [s](const std::string& camera, int frame) {
    return s->plates.count(camera) ? s->PlatePath(camera, frame) : std::string();
  };
  return L;
}

void ParseFrames(const std::string& text, ReviewOptions* o) {
  if (text.empty()) return;
  const size_t colon = text.find(':');
  char* end = nullptr;
  auto num = [&](const std::string& s, int* v) {
    if (s.empty()) return;
    const long x = std::strtol(s.c_str(), &end, 10);
    if (end != s.c_str() + s.size()) SINEW_THROW_INPUT() << "--frames '" << text << "': expected A:B (frame numbers)";
    *v = int(x);
  };
  if (colon == std::string::npos) {
    num(text, &o->first_frame);
    o->last_frame = o->first_frame;
  } else {
    num(text.substr(0, colon), &o->first_frame);
    num(text.substr(colon + 1), &o->last_frame);
  }
}

void WriteKeys(const ReviewArgs& a, const LoadedReview* loaded) {
  JawKeys keys;
  if (FileExists(a.jaw_keys_out)) keys = ReadJawKeys(a.jaw_keys_out);  // add to an existing file
  for (const std::string& k : a.keys) {
    const JawKey key = ParseJawKey(k);
    keys.Set(key.frame, key.jaw_controls);
  }
  if (loaded) {
    std::vector<std::pair<double, double>> ranges;
    if (loaded->puppet) {
      keys.controls.clear();
      for (const ControlRange& r : loaded->puppet->jaw_controls) {
        keys.controls.push_back(r.name);
        ranges.emplace_back(r.min, r.max);
      }
    }
    keys.CheckAgainst("--key", loaded->shot.first_frame, loaded->shot.frame_count, ranges);
  }
  WriteJawKeys(a.jaw_keys_out, keys);
  std::printf("wrote %d jaw key%s to %s\n", keys.size(), keys.size() == 1 ? "" : "s", a.jaw_keys_out.c_str());
}

// The viewer: OpenCV highgui window over one camera's overlays.
void RunInteractive(const ReviewArgs& a, LoadedReview* L) {
  const char* display = std::getenv("DISPLAY");
  const char* wayland = std::getenv("WAYLAND_DISPLAY");
  if ((!display || !*display) && (!wayland || !*wayland)) {
    SINEW_THROW_INPUT() << "--interactive needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is set; "
                           "write jaw keys without one with --jaw-keys-out FILE --key FRAME:open,lateral,protrusion";
  }
  if (!L->puppet) SINEW_THROW_INPUT() << "--interactive edits jaw keys of a solve: give --solve and --puppet";
  const std::string window = "sinew review";
  try {
    media::NamedWindow(window, cv::WINDOW_AUTOSIZE);
  } catch (const cv::Exception& e) {
    SINEW_THROW_INPUT() << "--interactive: cannot open a window (" << e.what() << ")";
  }
  ReviewInputs& in = L->inputs;
  std::vector<std::string> cams = a.options.cameras.empty() ? in.calibration.Names() : a.options.cameras;
  for (const std::string& c : cams) in.calibration.Get(c);
  int frame = in.first_frame, cam = 0;
  unsigned layers = a.options.style.layers;
  bool dirty = false;
  const std::string out_path = a.jaw_keys_out.empty() ? "jaw_keys.json" : a.jaw_keys_out;
  if (FileExists(out_path)) L->keys = ReadJawKeys(out_path);
  Eigen::Vector3d nudge = Eigen::Vector3d::Zero();
  std::printf("keys: a/d frame -/+1, A/D -/+10, c camera, 1-5 layers (mesh teeth eyes markers hud),\n"
              "      o/O open -/+, l/L lateral -/+, p/P protrusion -/+ (0.01), k key this frame, x delete key,\n"
              "      s save %s, q quit\n", out_path.c_str());
  for (;;) {
    PoseParameters theta;
    Eigen::VectorXd gamma;
    L->SolvedParameters(frame, &theta, &gamma);
    theta.segment<3>(kThetaJaw) += nudge;
    const ReviewFrame state = L->SolveFrame(frame, theta, gamma);
    const Camera& camera = in.calibration.Get(cams[cam]);
    const std::string plate = in.plate_path(camera.name, frame);
    cv::Mat image = plate.empty() ? cv::Mat(camera.height, camera.width, CV_32FC3, cv::Scalar(0.02, 0.02, 0.02))
                                  : LoadPlateRgb(plate, camera);
    const CameraObservations obs = ObservationsAt(in, camera.name, frame);
    const ProjectedFrame projected = ProjectFrame(in.scene, state, camera);
    OverlayStyle style = a.options.style;
    style.layers = layers;
    char jaw[160];
    std::snprintf(jaw, sizeof(jaw), "  jaw %.3f %.3f %.3f%s%s", theta[0], theta[1], theta[2],
                  L->keys.Find(frame) ? "  [key]" : "", dirty ? "  (unsaved)" : "");
    DrawOverlay(projected, obs, style,
                HeadsUpLine(in.shot_name, camera.name, frame, ComputeErrors(projected, obs)) + jaw, &image);
    cv::Mat bgr;
    cv::Mat srgb = image.clone();
    for (int y = 0; y < srgb.rows; ++y) {
      float* p = srgb.ptr<float>(y);
      for (int x = 0; x < srgb.cols * 3; ++x) p[x] = float(LinearToSrgb(std::clamp(p[x], 0.0f, 1.0f)));
    }
    srgb.convertTo(bgr, CV_8UC3, 255.0);
    cv::cvtColor(bgr, bgr, cv::COLOR_RGB2BGR);
    media::ShowImage(window, bgr);
    const int key = media::WaitKey(0);
    if (key < 0 || key == 'q' || key == 27) break;
    const int last = in.first_frame + in.frame_count - 1;
    auto move = [&](int d) {
      frame = std::clamp(frame + d, in.first_frame, last);
      nudge.setZero();
    };
    switch (key) {
      case 'a': move(-1); break;
      case 'd': move(1); break;
      case 'A': move(-10); break;
      case 'D': move(10); break;
      case 'c': cam = (cam + 1) % int(cams.size()); break;
      case '1': case '2': case '3': case '4': case '5': layers ^= 1u << (key - '1'); break;
      case 'o': nudge[0] -= 0.01; break;
      case 'O': nudge[0] += 0.01; break;
      case 'l': nudge[1] -= 0.01; break;
      case 'L': nudge[1] += 0.01; break;
      case 'p': nudge[2] -= 0.01; break;
      case 'P': nudge[2] += 0.01; break;
      case 'k': L->keys.Set(frame, theta.segment<3>(kThetaJaw)); nudge.setZero(); dirty = true; break;
      case 'x': dirty |= L->keys.Remove(frame); break;
      case 's': WriteJawKeys(out_path, L->keys); dirty = false; std::printf("wrote %s\n", out_path.c_str()); break;
      default: break;
    }
  }
  media::DestroyAllWindows();
  if (dirty) {
    WriteJawKeys(out_path, L->keys);
    std::printf("wrote %d jaw keys to %s\n", L->keys.size(), out_path.c_str());
  }
}

void RunReviewCommand(ReviewArgs& a) {
  a.options.style.layers = LayersFromString(a.layers);
  ParseFrames(a.frames, &a.options);
  if (!a.keys.empty() && a.jaw_keys_out.empty()) SINEW_THROW_INPUT() << "--key needs --jaw-keys-out FILE";
  const bool only_keys = !a.jaw_keys_out.empty() && !a.keys.empty() && a.options.out_dir.empty() && !a.interactive;
  if (a.interactive) {
    // Fail before loading anything when there is no display.
    const char* d = std::getenv("DISPLAY");
    const char* w = std::getenv("WAYLAND_DISPLAY");
    if ((!d || !*d) && (!w || !*w)) {
      SINEW_THROW_INPUT() << "--interactive needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is set; "
                             "write jaw keys without one with --jaw-keys-out FILE --key FRAME:open,lateral,protrusion";
    }
  }
  std::unique_ptr<LoadedReview> loaded = Load(a);
  if (!a.keys.empty()) WriteKeys(a, loaded.get());
  if (a.interactive) {
    RunInteractive(a, loaded.get());
    return;
  }
  if (only_keys) return;
  if (a.options.out_dir.empty()) SINEW_THROW_INPUT() << "--out: an output directory is required";
  const ReviewSummary s = RunReview(a.options, loaded->inputs);
  std::printf("reviewed %d frames: %d overlay images in %.1f s (%.1f images/s), %d flagged frame%s\n", s.frames,
              s.images, s.seconds, s.images_per_second, s.flagged, s.flagged == 1 ? "" : "s");
  if (a.options.video && !s.video_written) std::printf("%s\n", s.video_note.c_str());
  std::printf("report: %s\n", s.report_path.c_str());
  if (!s.page_path.empty())
    std::printf("interactive page: %s (%.1f MB, plates %.1f MB)\n", s.page_path.c_str(), s.page_bytes / 1e6,
                s.page_plate_bytes / 1e6);
  if (a.fail_on_flags && s.flagged > 0) throw ExitCode{1};
}

}  // namespace

void AddReviewCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("review", "Overlay a solve (or the ground truth) on the plates; report, contact sheet, video, jaw keys");
  auto a = std::make_shared<ReviewArgs>();
  ReviewOptions& o = a->options;
  cmd->add_option("--actor", a->actor_dir, "actor package (rigid parts: teeth, eyes)")->required();
  cmd->add_option("--shot", a->shot_dir, "shot directory (shot.json, calibration, tracks2d, plates, head_from_rig.json)")->required();
  cmd->add_option("--puppet", a->puppet_dir, "puppet directory the solve used");
  cmd->add_option("--solve", a->solve_dir, "solve directory (curves.json)");
  cmd->add_flag("--truth", a->truth, "review the shot's ground truth (truth/) instead of a solve");
  cmd->add_option("--out", o.out_dir, "output directory (overlays/, video/, contact_sheet.png, review.json, report.html)");
  cmd->add_option("--cameras", o.cameras, "cameras to review (default: all)")->delimiter(',');
  cmd->add_option("--frames", a->frames, "frame range A:B (inclusive shot frame numbers; default: all)");
  cmd->add_option("--every", o.every, "overlay every K-th frame (flagged frames always)")->capture_default_str();
  cmd->add_option("--layers", a->layers, "layers: mesh,teeth,eyes,markers,hud (or all)")->capture_default_str();
  cmd->add_option("--format", o.image_format, "overlay images: jpg, png (8-bit sRGB) or exr (linear)")->capture_default_str();
  cmd->add_flag("--video", o.video, "also write video/<camera>.mp4 (mp4v)");
  cmd->add_flag("--contact-sheet,!--no-contact-sheet", o.contact_sheet, "write contact_sheet.png (cameras x sampled frames)")->capture_default_str();
  cmd->add_option("--contact-columns", o.contact_columns, "frames in the contact sheet")->capture_default_str();
  cmd->add_option("--marker-px", o.thresholds.marker_rms_px, "flag frames whose marker RMS in a camera exceeds this (px)")->capture_default_str();
  cmd->add_option("--pupil-px", o.thresholds.pupil_px, "flag frames whose pupil error exceeds this (px; needs pupils2d/)")->capture_default_str();
  cmd->add_option("--teeth-px", o.thresholds.teeth_px, "flag frames whose teeth error exceeds this (px; needs teeth2d/)")->capture_default_str();
  cmd->add_flag("--fail-on-flags", a->fail_on_flags, "exit with code 1 when frames are flagged");
  cmd->add_option("--threads", o.threads, "threads over frames (0: all cores)")->capture_default_str();
  cmd->add_option("--jaw-keys", a->jaw_keys_in, "jaw_keys.json to apply to the solve before drawing");
  cmd->add_option("--jaw-keys-out", a->jaw_keys_out, "jaw_keys.json to write (keys are added to an existing file)");
  cmd->add_option("--key", a->keys, "jaw key FRAME:open,lateral,protrusion (repeatable; needs --jaw-keys-out)");
  cmd->add_flag("--page,!--no-page", o.page,
                "write review.html, the interactive page (every frame, downscaled plates; default: on)");
  cmd->add_option("--page-scale", o.page_plate_scale, "the page's plates: scale of the camera size (JPEG)")
      ->capture_default_str();
  cmd->add_option("--compare", a->compare_dir, "a second solve directory shown beside --solve on the page (A/B)");
  cmd->add_option("--compare-puppet", a->compare_puppet_dir, "the puppet of --compare (default: --puppet)");
  cmd->add_flag("--interactive", a->interactive, "OpenCV viewer: scrub frames, toggle layers, nudge jaw controls, save keys");
  cmd->callback([a] { RunReviewCommand(*a); });
}

}  // namespace sinew::cli
