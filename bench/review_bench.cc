// Speed of `sinew review` (review/review.h, issue 6: >= 20 overlay images per second for a
// 1,000-frame, 4-camera shot at 1280 x 720). A synthetic actor (SynthFaceOptions defaults) is
// seen by the 4-camera HMC rig at 720 x 1280 (a 1280 x 720 sensor mounted portrait, as
// synth/synth_shot.h makes them); `plates` distinct frames are rendered once as 8-bit PNG plates
// and reused cyclically (every overlay still decodes its plate from disk). Then RunReview draws
// every layer (mesh, teeth, eyes, markers, hud) on every frame of every camera, writes JPEG
// overlays and the contact sheet, and the bench prints the overlay images per second of the
// whole RunReview call (wall clock) and of its render loop.
//
// Usage: review_bench [frames=1000] [threads=0] [format=jpg] [plates=8] [out_dir]
//   out_dir defaults to a directory under the system's temporary directory, removed at the end.

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "core/allocator.h"
#include "core/file.h"
#include "core/parallel.h"
#include "review/image_io.h"
#include "review/review.h"
#include "synth/plates.h"
#include "synth/synth_face.h"
#include "synth/synth_shot.h"

namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

// A moving face: jaw, gaze and a few actuators follow slow sines of the frame number.
sinew::synth::FaceState StateAt(const sinew::synth::SynthFace& face, int frame) {
  sinew::synth::FaceState s = face.NeutralState();
  const double t = frame / 60.0;
  s.jaw = Eigen::Vector3d(0.35 + 0.3 * std::sin(1.3 * t), 0.05 * std::sin(0.7 * t), 0.0);
  s.eye_left = s.eye_right = Eigen::Vector2d(0.15 * std::sin(0.9 * t), 0.08 * std::cos(1.1 * t));
  for (int k = 0; k < s.activation.size(); k += 5) s.activation[k] = 0.3 + 0.3 * std::sin(0.5 * t + k);
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  sinew::ConfigureAllocator();
  using namespace sinew;
  const int frames = argc > 1 ? std::atoi(argv[1]) : 1000;
  const int threads = argc > 2 ? std::atoi(argv[2]) : 0;
  const std::string format = argc > 3 ? argv[3] : "jpg";
  const int plates = argc > 4 ? std::max(1, std::atoi(argv[4])) : 8;
  const bool own_dir = argc <= 5;
  const std::string dir = own_dir ? (std::filesystem::temp_directory_path() /
                                     ("sinew_review_bench_" + std::to_string(::getpid())))
                                        .string()
                                  : std::string(argv[5]);
  MakeDirectories(dir);

  const auto t_setup = Clock::now();
  const synth::SynthFace face{synth::SynthFaceOptions()};
  const Calibration rig = synth::MakeHmcRig(face, 4, 720, 1280);
  const std::vector<Rigid3d> slip = synth::MakeHelmetSlip(frames, 0.5, 3);

  // Plates of the first `plates` frames, rendered once (2x super-sampled, with sensor noise).
  synth::PlateOptions plate_options;
  std::vector<std::string> plate_files(rig.cameras.size() * plates);
  ParallelFor(0, int(plate_files.size()), threads, [&](int i) {
    const int c = i / plates, f = i % plates;
    const synth::FaceState s = StateAt(face, f);
    const cv::Mat plate = synth::RenderPlate(face, face.Evaluate(s), face.JointTransforms(s), slip[f],
                                             rig.cameras[c], plate_options, 100 + i);
    plate_files[i] = JoinPath(dir, "plates/" + rig.cameras[c].name + "_" + std::to_string(f) + ".png");
    WritePlate(plate_files[i], plate);
  });
  const double setup_s = Seconds(Clock::now() - t_setup);

  ReviewInputs in;
  in.shot_name = "bench";
  in.fps = 60;
  in.first_frame = 0;
  in.frame_count = frames;
  in.scene = ReviewScene::FromActor(face.actor());
  in.calibration = rig;
  in.frame_source = [&](int frame) {
    const synth::FaceState s = StateAt(face, frame);
    ReviewFrame r;
    r.frame = frame;
    r.skin_in_head = face.Evaluate(s);
    const std::vector<Rigid3d> joints = face.JointTransforms(s);
    for (const RigidPart& p : in.scene.parts) r.part_from_rest.push_back(joints[int(p.joint)]);
    r.markers_in_head = face.actor().markers.Evaluate(r.skin_in_head, face.actor().neutral.faces);
    r.head_from_rig = slip[frame];
    return r;
  };
  in.plate_path = [&](const std::string& camera, int frame) {
    const int c = rig.Find(camera);
    return plate_files[c * plates + frame % plates];
  };

  ReviewOptions o;
  o.out_dir = JoinPath(dir, "review");
  o.image_format = format;
  o.threads = threads;
  std::filesystem::remove_all(o.out_dir);
  const auto t0 = Clock::now();
  const ReviewSummary s = RunReview(o, in);
  const double wall = Seconds(Clock::now() - t0);
  std::printf("review_bench: %d frames x %zu cameras at %d x %d, %d skin vertices, %d threads, %s overlays\n",
              frames, rig.cameras.size(), rig.cameras[0].width, rig.cameras[0].height,
              face.actor().num_vertices(), threads > 0 ? threads : DefaultThreadCount(), format.c_str());
  std::printf("  setup (actor, %d plates rendered): %.1f s\n", int(plate_files.size()), setup_s);
  std::printf("  RunReview: %d images in %.2f s wall = %.1f images/s (render loop %.1f images/s)\n", s.images, wall,
              s.images / wall, s.images_per_second);
  if (own_dir) std::filesystem::remove_all(dir);
  return 0;
}
