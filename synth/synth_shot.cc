#include "synth/synth_shot.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include "capture/shot.h"
#include "capture/stabilization.h"
#include "capture/tracks.h"
#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "core/logging.h"
#include "core/npy.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "core/random.h"
#include "model/muscles.h"
#include "review/image_io.h"
#include "review/overlay.h"
#include "review/rasterizer.h"
#include "synth/performance.h"
#include "synth/plates.h"
#include "synth/synth_actor.h"

namespace sinew::synth {

void SynthShotOptions::Check() const {
  if (actor_dir.empty()) SINEW_THROW_INPUT() << "--actor: the synthetic actor directory is required";
  if (out_dir.empty()) SINEW_THROW_INPUT() << "--out: an output directory is required";
  if (frames < 1 || frames > 100000) SINEW_THROW_INPUT() << "--frames: expected 1..100000, got " << frames;
  if (cameras != 2 && cameras != 4) SINEW_THROW_INPUT() << "--cameras: expected 2 or 4, got " << cameras;
  auto rate = [](const char* name, double v) {
    if (!(v >= 0.0 && v <= 0.5)) SINEW_THROW_INPUT() << name << ": expected a fraction in [0, 0.5], got " << v;
  };
  rate("--dropout", dropout);
  rate("--outliers", outliers);
  rate("--swaps", swaps);
  if (!(noise_px >= 0 && noise_px <= 20)) SINEW_THROW_INPUT() << "--noise-px: expected 0..20, got " << noise_px;
  if (!(slip_mm >= 0 && slip_mm <= 20)) SINEW_THROW_INPUT() << "--slip-mm: expected 0..20, got " << slip_mm;
  if (plate_format != "png" && plate_format != "exr") {
    SINEW_THROW_INPUT() << "--plate-format: expected png or exr, got '" << plate_format << "'";
  }
  if (width < 64 || height < 64 || width > 8192 || height > 8192) {
    SINEW_THROW_INPUT() << "--width/--height: expected 64..8192 pixels, got " << width << "x" << height;
  }
  if (threads < 0) SINEW_THROW_INPUT() << "--threads: expected >= 0, got " << threads;
  if (!markers_file.empty() && plates) {
    SINEW_THROW_INPUT() << "--markers: plates draw the synthetic actor's own dots; use --markers without --plates";
  }
}

Calibration MakeHmcRig(const SynthFace& face, int cameras, int width, int height) {
  // Positions and aim points in head space (= rig space at rest). Portrait images: the long axis
  // runs down the face. Wide lenses with barrel distortion.
  struct Placement {
    const char* name;
    Eigen::Vector3d position, target;
  };
  std::vector<Placement> placements;
  if (cameras == 4) {
    placements = {{"cam_upper_left", {32, 52, 200}, {0, 28, 82}},
                  {"cam_upper_right", {-32, 52, 200}, {0, 28, 82}},
                  {"cam_lower_left", {36, -62, 192}, {0, -38, 88}},
                  {"cam_lower_right", {-36, -62, 192}, {0, -38, 88}}};
  } else {
    placements = {{"cam_left", {45, -8, 212}, {0, -8, 85}}, {"cam_right", {-45, -8, 212}, {0, -8, 85}}};
  }
  (void)face;
  Calibration calib;
  const double scale = height / 1280.0;
  for (size_t k = 0; k < placements.size(); ++k) {
    Camera c;
    c.name = placements[k].name;
    c.model = CameraModel::kOpenCV;
    c.width = width;
    c.height = height;
    c.fx = c.fy = (cameras == 4 ? 820.0 : 700.0) * scale;
    c.cx = (width - 1) / 2.0 + 3.0 * scale * (k % 2 ? -1 : 1);
    c.cy = (height - 1) / 2.0 - 2.0 * scale;
    c.distortion = {-0.18, 0.045, 0.0004, -0.0003, -0.004};
    const Eigen::Vector3d z = (placements[k].target - placements[k].position).normalized();
    // Image y (down) follows head -Y; image x = y × z.
    Eigen::Vector3d y = Eigen::Vector3d(0, -1, 0) - z * z.dot(Eigen::Vector3d(0, -1, 0));
    y.normalize();
    const Eigen::Vector3d x = y.cross(z);
    Eigen::Matrix3d R;  // rows: camera axes in rig coordinates (cam_from_rig rotation)
    R.row(0) = x.transpose();
    R.row(1) = y.transpose();
    R.row(2) = z.transpose();
    c.cam_from_rig = Rigid3d(R, -R * placements[k].position);
    calib.cameras.push_back(c);
  }
  return calib;
}

std::vector<Rigid3d> MakeHelmetSlip(int frames, double slip_mm, uint64_t seed) {
  Random rng = Random(seed).Fork(5);
  // Two slow sinusoids per axis (periods 3-9 s at 60 fps) plus a constant offset.
  double phase[6][2], period[6][2], amp[6][2];
  for (int a = 0; a < 6; ++a) {
    for (int k = 0; k < 2; ++k) {
      phase[a][k] = rng.Uniform(0, 2 * M_PI);
      period[a][k] = rng.Uniform(180, 540);
      amp[a][k] = rng.Uniform(0.3, 0.7);
    }
  }
  std::vector<Rigid3d> out(frames);
  for (int f = 0; f < frames; ++f) {
    double v[6];
    for (int a = 0; a < 6; ++a) {
      v[a] = 0;
      for (int k = 0; k < 2; ++k) v[a] += amp[a][k] * std::sin(2 * M_PI * f / period[a][k] + phase[a][k]);
    }
    const Eigen::Vector3d aa = Eigen::Vector3d(v[0], v[1], v[2]) * (slip_mm / 100.0);
    const Eigen::Vector3d t = Eigen::Vector3d(v[3], v[4], v[5]) * slip_mm;
    out[f] = Rigid3d::FromAxisAngle(aa, t);
  }
  return out;
}

SynthShotSummary RunSynthShot(const SynthShotOptions& options) {
  options.Check();
  const auto start = std::chrono::steady_clock::now();
  const std::string actor_dir = ResolveActorDir(options.actor_dir);
  const std::string synth_json = JoinPath(actor_dir, "synth.json");
  if (!FileExists(synth_json)) {
    SINEW_THROW_INPUT() << actor_dir << ": not a synthetic actor (no synth.json); synth shot needs the "
                        << "ground-truth face that `sinew synth actor` wrote";
  }
  const SynthFaceOptions face_options = ReadSynthFaceOptions(synth_json);
  const SynthFace face(face_options);
  const Actor& actor = face.actor();
  const MarkerLayout layout = options.markers_file.empty()
                                  ? actor.markers
                                  : ReadMarkerLayout(options.markers_file, int(actor.neutral.faces.rows()));
  {
    const Json a = ReadJsonFormat(JoinPath(actor_dir, "actor.json"), "sinew.actor", 1);
    if (JsonReader(a, actor_dir + "/actor.json").Int("vertex_count") != actor.num_vertices()) {
      SINEW_THROW_INPUT() << actor_dir << "/actor.json: vertex_count does not match synth.json's face";
    }
  }
  if (options.seed == face_options.seed) {
    SINEW_LOG(Warning) << "synth shot: --seed equals the actor's seed; held-out shots should use another";
  }
  const int F = options.frames, N = actor.num_vertices(), M = layout.size();
  const int S = actor.muscles.size();
  const double fps = 60.0;

  // Performance and ground truth.
  const std::vector<FaceState> states = GeneratePerformance(face, F, options.seed);
  const std::vector<Rigid3d> head_from_rig = MakeHelmetSlip(F, options.slip_mm, options.seed);
  const Calibration calib = MakeHmcRig(face, options.cameras, options.width, options.height);
  const Eigen::VectorXd rest_lengths = CurveLengths(actor.muscles, actor.neutral.vertices, actor.neutral.faces);
  ClipMeshes meshes;
  meshes.num_frames = F;
  meshes.num_vertices = N;
  meshes.data.resize(size_t(F) * N * 3);
  std::vector<float> strains(size_t(F) * S), markers_rig(size_t(F) * M * 3);
  PoseTrack poses;
  poses.fps = fps;
  poses.frames.resize(F);
  const int C = int(calib.cameras.size());
  // Visibility per camera, frame and marker (facing the camera, in view, not occluded).
  std::vector<std::vector<uint8_t>> visible(C, std::vector<uint8_t>(size_t(F) * M, 0));
  std::vector<std::vector<Eigen::Vector2d>> clean(C, std::vector<Eigen::Vector2d>(size_t(F) * M));
  // Clean 2D landmarks for review (DESIGN §4 pupils2d/, teeth2d/): per camera and frame the pupil
  // centres (left, right) and incisor points (upper, lower), NaN where hidden.
  const ReviewScene landmark_scene = ReviewScene::FromActor(actor);
  std::vector<std::vector<Eigen::Vector4d>> clean_landmarks[2];
  for (auto& l : clean_landmarks) l.assign(C, std::vector<Eigen::Vector4d>(F, Eigen::Vector4d::Constant(NAN)));
  {
    Progress progress("synth shot: ground truth", F, "frames");
    ParallelFor(0, F, options.threads, [&](int f) {
      const Eigen::MatrixX3d V = face.Evaluate(states[f]);
      meshes.SetFrame(f, V);
      poses.frames[f] = face.Pose(states[f]);
      const Eigen::VectorXd g = Strains(actor.muscles, rest_lengths, V, actor.neutral.faces);
      for (int s = 0; s < S; ++s) strains[size_t(f) * S + s] = float(g[s]);
      const Eigen::MatrixX3d mk = layout.Evaluate(V, actor.neutral.faces);
      const Eigen::MatrixX3d normals = VertexNormals(V, actor.neutral.faces);
      const Rigid3d rig_from_head = head_from_rig[f].Inverse();
      for (int c = 0; c < C; ++c) {
        const Camera& cam = calib.cameras[c];
        const Rigid3d cam_from_head = cam.cam_from_rig * rig_from_head;
        // Low-resolution depth buffer of the skin for occlusion.
        const int ds = 4;
        FragmentBuffer depth;
        depth.Reset(cam.width / ds, cam.height / ds);
        Eigen::MatrixX3d screen(N, 3);
        for (int v = 0; v < N; ++v) {
          const Eigen::Vector3d pc = cam_from_head * Eigen::Vector3d(V.row(v).transpose());
          Eigen::Vector2d px;
          if (pc.z() > 1 && cam.ProjectFromCamera(pc, &px)) {
            screen.row(v) << (px.x() + 0.5) / ds, (px.y() + 0.5) / ds, pc.z();
          } else {
            screen.row(v) << 0, 0, -1;
          }
        }
        RasterizeMesh(screen, actor.neutral.faces, 0, CullMode::kNone, &depth);
        for (int m = 0; m < M; ++m) {
          const Eigen::Vector3d p_head = mk.row(m).transpose();
          const Eigen::Vector3d p_rig = rig_from_head * p_head;
          if (c == 0) {
            for (int k = 0; k < 3; ++k) markers_rig[(size_t(f) * M + m) * 3 + k] = float(p_rig[k]);
          }
          Eigen::Vector2d px;
          if (!cam.Project(p_rig, &px) || !cam.InImage(px, 2.0)) continue;
          // Facing the camera (interpolated normal of the marker's triangle).
          const SurfacePoint& sp = layout.markers[m].surface;
          Eigen::Vector3d n = Eigen::Vector3d::Zero();
          for (int k = 0; k < 3; ++k) n += sp.barycentric[k] * normals.row(actor.neutral.faces(sp.triangle, k)).transpose();
          const Eigen::Vector3d to_cam = (cam_from_head.Inverse().translation - p_head).normalized();
          if (n.normalized().dot(to_cam) < 0.15) continue;
          const Eigen::Vector3d pc = cam_from_head * p_head;
          if (!IsVisible(depth, (px.x() + 0.5) / ds, (px.y() + 0.5) / ds, pc.z(), 2.0)) continue;
          visible[c][size_t(f) * M + m] = 1;
          clean[c][size_t(f) * M + m] = px;
        }
        {
          // Pupils and incisors: in view, not behind the skin (lids, lips), pupils facing the camera.
          ReviewFrame rf;
          rf.frame = f;
          rf.head_from_rig = head_from_rig[f];
          const std::vector<Rigid3d> joints = face.JointTransforms(states[f]);
          for (const RigidPart& p : landmark_scene.parts) rf.part_from_rest.push_back(joints[int(p.joint)]);
          const ProjectedFrame lm = ProjectLandmarks(landmark_scene, rf, cam);
          const Eigen::Vector3d cam_in_head = cam_from_head.Inverse().translation;
          for (int s = 0; s < 2; ++s) {
            for (int kind = 0; kind < 2; ++kind) {
              const int part = kind == 0 ? landmark_scene.eye[s] : landmark_scene.teeth[s];
              if (part < 0) continue;
              const RigidPart& rp = landmark_scene.parts[part];
              const Rigid3d& T = rf.part_from_rest[part];
              const Eigen::Vector3d p3 = kind == 0 ? T * PupilCircle(rp, actor.joint_rest_positions[int(rp.joint)]).centre_in_head
                                                   : T * IncisorPoint(rp);
              const Eigen::Vector2d px = kind == 0 ? lm.pupil_centre[s] : lm.incisor[s];
              if (!px.allFinite() || !cam.InImage(px, 2.0)) continue;
              if (kind == 0 && (T.rotation * Eigen::Vector3d::UnitZ()).dot((cam_in_head - p3).normalized()) < 0.2) continue;
              const Eigen::Vector3d pc = cam_from_head * p3;
              if (!IsVisible(depth, (px.x() + 0.5) / ds, (px.y() + 0.5) / ds, pc.z(), 2.0)) continue;
              clean_landmarks[kind][c][f].segment<2>(2 * s) = px;
            }
          }
        }
      }
      progress.Advance();
    });
  }

  // Observations: noise, burst dropouts (lips twice as likely), outliers, swaps. Sequential per
  // camera with its own random stream, so results do not depend on the thread count.
  StagedDirectory out(options.out_dir);
  MakeDirectories(JoinPath(out.path(), "tracks2d"));
  MakeDirectories(JoinPath(out.path(), "truth/flags"));
  SynthShotSummary summary;
  long total = 0, n_visible = 0, n_dropped = 0, n_outlier = 0, n_swapped = 0;
  ShotInfo shot;
  shot.name = "synthetic_" + std::to_string(options.seed);
  shot.fps = fps;
  shot.first_frame = 0;
  shot.frame_count = F;
  const std::vector<std::string> names = layout.Names();
  for (int c = 0; c < C; ++c) {
    const Camera& cam = calib.cameras[c];
    Random rng = Random(options.seed).Fork(1000 + c);
    Tracks2d tracks;
    tracks.camera = cam.name;
    tracks.fps = fps;
    tracks.first_frame = 0;
    tracks.Resize(F, names);
    std::vector<uint8_t> flags(size_t(F) * M, kNotVisible);
    // Burst dropouts: a two-state Markov chain per marker with mean burst length 8 frames and
    // stationary probability p (2p for mouth markers).
    std::vector<bool> in_burst(M, false);
    std::vector<int> swap_with(M, -1), swap_left(M, 0);
    for (int f = 0; f < F; ++f) {
      for (int m = 0; m < M; ++m) {
        const double p = std::min(0.5, options.dropout * (layout.markers[m].region == "mouth" ? 2.0 : 1.0));
        const double leave = 1.0 / 8.0, enter = p > 0 ? leave * p / (1.0 - p) : 0.0;
        in_burst[m] = in_burst[m] ? !rng.Bernoulli(leave) : rng.Bernoulli(enter);
      }
      // Start swap events: pairs of image neighbours exchange labels for 10 frames.
      if (options.swaps > 0) {
        for (int m = 0; m < M; ++m) {
          if (swap_left[m] > 0 || !visible[c][size_t(f) * M + m]) continue;
          if (!rng.Bernoulli(options.swaps / 10.0 / 2.0)) continue;
          int best = -1;
          double best_d = 1e9;
          for (int k = 0; k < M; ++k) {
            if (k == m || swap_left[k] > 0 || !visible[c][size_t(f) * M + k]) continue;
            const double d = (clean[c][size_t(f) * M + k] - clean[c][size_t(f) * M + m]).norm();
            if (d < best_d) {
              best_d = d;
              best = k;
            }
          }
          if (best >= 0 && best_d < 40.0) {
            swap_with[m] = best;
            swap_with[best] = m;
            swap_left[m] = swap_left[best] = 10;
          }
        }
      }
      for (int m = 0; m < M; ++m) {
        const size_t i = size_t(f) * M + m;
        ++total;
        const int partner = swap_left[m] > 0 ? swap_with[m] : -1;
        if (swap_left[m] > 0) --swap_left[m];
        if (!visible[c][i]) continue;
        ++n_visible;
        if (in_burst[m]) {
          flags[i] = kDropped;
          ++n_dropped;
          continue;
        }
        Eigen::Vector2d px = clean[c][i];
        flags[i] = kObserved;
        if (partner >= 0 && visible[c][size_t(f) * M + partner]) {
          px = clean[c][size_t(f) * M + partner];
          flags[i] = kSwapped;
          ++n_swapped;
        } else if (rng.Bernoulli(options.outliers)) {
          const double r = rng.Uniform(8, 40), a = rng.Uniform(0, 2 * M_PI);
          px += r * Eigen::Vector2d(std::cos(a), std::sin(a));
          flags[i] = kOutlier;
          ++n_outlier;
        }
        px += options.noise_px * Eigen::Vector2d(rng.Normal(), rng.Normal());
        tracks.x_px(f, m) = px.x();
        tracks.y_px(f, m) = px.y();
        tracks.weight(f, m) = 1.0;
      }
    }
    const std::string rel = "tracks2d/" + cam.name + ".csv";
    WriteTracks2dCsv(JoinPath(out.path(), rel), tracks);
    shot.tracks2d[cam.name] = rel;
    WriteNpy(JoinPath(out.path(), "truth/flags/" + cam.name + ".npy"), MakeNpy({F, M}, flags));
  }
  // pupils2d/<camera>.csv and teeth2d/<camera>.csv: clean landmarks plus the track noise, from
  // their own random streams (the marker tracks above do not change).
  for (int kind = 0; kind < 2; ++kind) {
    const std::string dir = kind == 0 ? "pupils2d" : "teeth2d";
    const std::vector<std::string> names = kind == 0 ? std::vector<std::string>{"eye_left", "eye_right"}
                                                     : std::vector<std::string>{"teeth_upper", "teeth_lower"};
    MakeDirectories(JoinPath(out.path(), dir));
    for (int c = 0; c < C; ++c) {
      Random rng = Random(options.seed).Fork(3000 + 10 * kind + c);
      Tracks2d t;
      t.camera = calib.cameras[c].name;
      t.fps = fps;
      t.first_frame = 0;
      t.Resize(F, names);
      for (int f = 0; f < F; ++f) {
        for (int s = 0; s < 2; ++s) {
          const Eigen::Vector2d px = clean_landmarks[kind][c][f].segment<2>(2 * s);
          const Eigen::Vector2d noise(rng.Normal(), rng.Normal());
          if (!px.allFinite()) continue;
          t.x_px(f, s) = px.x() + options.noise_px * noise.x();
          t.y_px(f, s) = px.y() + options.noise_px * noise.y();
          t.weight(f, s) = 1.0;
        }
      }
      WriteTracks2dCsv(JoinPath(out.path(), dir + "/" + t.camera + ".csv"), t);
    }
  }
  WriteCalibration(JoinPath(out.path(), "calibration.json"), calib);
  WriteMarkerLayout(JoinPath(out.path(), "markers.json"), layout);

  // Ground truth.
  WriteClipMeshes(JoinPath(out.path(), "truth/meshes.npy"), meshes);
  WritePoses(JoinPath(out.path(), "truth/poses.json"), poses);
  WriteNpy(JoinPath(out.path(), "truth/strains.npy"), MakeNpy({F, S}, strains));
  WriteNpy(JoinPath(out.path(), "truth/markers3d.npy"), MakeNpy({F, M, 3}, markers_rig));
  {
    StabilizationResult truth_slip;
    truth_slip.fps = fps;
    truth_slip.first_frame = 0;
    truth_slip.head_from_rig = head_from_rig;
    truth_slip.rms_mm.assign(F, 0.0);
    WriteHeadFromRig(JoinPath(out.path(), "truth/head_from_rig.json"), truth_slip);
  }
  summary.frames = F;
  summary.cameras = C;
  summary.markers = M;
  summary.visible_rate = total ? double(n_visible) / total : 0;
  summary.dropout_rate = n_visible ? double(n_dropped) / n_visible : 0;
  summary.outlier_rate = n_visible ? double(n_outlier) / n_visible : 0;
  summary.swap_rate = n_visible ? double(n_swapped) / n_visible : 0;
  {
    Json stats = MakeJsonDocument("sinew.observation_stats", 1);
    stats["samples"] = total;
    stats["visible"] = n_visible;
    stats["dropped"] = n_dropped;
    stats["outliers"] = n_outlier;
    stats["swapped"] = n_swapped;
    stats["requested"] = {{"noise_px", options.noise_px}, {"dropout", options.dropout},
                          {"outliers", options.outliers}, {"swaps", options.swaps},
                          {"slip_mm", options.slip_mm}};
    stats["rates"] = {{"visible", summary.visible_rate}, {"dropout", summary.dropout_rate},
                      {"outliers", summary.outlier_rate}, {"swaps", summary.swap_rate}};
    WriteJson(JoinPath(out.path(), "truth/observation_stats.json"), stats);
  }

  // Plates.
  if (options.plates) {
    PlateOptions plate_options;
    plate_options.noise_sigma = options.plate_noise;
    Progress progress("synth shot: plates", long(F) * C, "images");
    for (int c = 0; c < C; ++c) {
      const Camera& cam = calib.cameras[c];
      const std::string rel = "plates/" + cam.name + "/%06d." + options.plate_format;
      shot.plates[cam.name] = rel;
      MakeDirectories(JoinPath(out.path(), "plates/" + cam.name));
    }
    // Per camera, frame and marker: the area of the painted dot that shows in the plate (truth
    // for trackers: a dot behind an eyeball or seen edge-on shows nothing, whatever its flag).
    std::vector<std::vector<float>> dot_area(C, std::vector<float>(size_t(F) * M, 0.0f));
    ParallelFor(0, F, options.threads, [&](int f) {
      const Eigen::MatrixX3d V = meshes.Frame(f);
      const std::vector<Rigid3d> joints = face.JointTransforms(states[f]);
      std::vector<double> area;
      for (int c = 0; c < C; ++c) {
        const Camera& cam = calib.cameras[c];
        const cv::Mat plate = RenderPlate(face, V, joints, head_from_rig[f], cam, plate_options,
                                          options.seed * 1000003ULL + f * 16 + c, &area);
        for (int m = 0; m < M; ++m) dot_area[c][size_t(f) * M + m] = float(area[m]);
        char name[64];
        std::snprintf(name, sizeof(name), "%06d.", f);
        WritePlate(JoinPath(out.path(), "plates/" + cam.name + "/" + name + options.plate_format), plate);
        progress.Advance();
      }
    });
    MakeDirectories(JoinPath(out.path(), "truth/dot_area"));
    for (int c = 0; c < C; ++c) {
      WriteNpy(JoinPath(out.path(), "truth/dot_area/" + calib.cameras[c].name + ".npy"),
               MakeNpy({F, M}, dot_area[c]));
    }
    summary.plates = F * C;
  }
  WriteShot(out.path(), shot);
  out.Commit();
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace sinew::synth
