#pragma once
// `sinew synth shot`: a held-out synthetic HMC shot (DESIGN §4 "Shot", §6): calibration with lens
// distortion, helmet slip, 2D tracks with noise, dropouts, outliers and swaps, optional plates,
// and ground truth under truth/ (which solvers never read).

#include <cstdint>
#include <string>
#include <vector>

#include "calibration/camera.h"
#include "core/rigid.h"
#include "synth/synth_face.h"

namespace sinew::synth {

struct SynthShotOptions {
  std::string actor_dir;  // a `synth actor --out` directory (or its actor/ subdirectory)
  std::string out_dir;
  int frames = 240;
  int cameras = 4;            // 2 or 4
  double noise_px = 0.2;      // Gaussian sigma of 2D track noise
  double dropout = 0.02;      // fraction of visible samples dropped, in bursts (lips twice as often)
  double outliers = 0.0;      // fraction of samples displaced by 8-40 px
  double swaps = 0.0;         // fraction of samples whose label is swapped with a neighbour
  double slip_mm = 0.5;       // helmet slip amplitude (rotation slip_mm / 100 rad)
  uint64_t seed = 2;
  bool plates = false;
  std::string plate_format = "png";  // png | exr
  int width = 720, height = 1280;    // plate size (portrait, as HMC cameras are mounted)
  double plate_noise = 0.004;        // sensor noise sigma on linear plates
  int threads = 0;
  // Painted markers from this markers.json (embedded on the same skin, e.g. an imported actor's
  // transferred layout) instead of the synthetic actor's own; "" keeps the actor's.
  std::string markers_file;
  void Check() const;  // throws InputError naming the bad option
};

struct SynthShotSummary {
  int frames = 0, cameras = 0, markers = 0, plates = 0;
  // Over all cameras: visible samples / all, and the rates among visible samples.
  double visible_rate = 0, dropout_rate = 0, outlier_rate = 0, swap_rate = 0;
  double seconds = 0;
};

// Observation flags stored per camera in truth/flags/<camera>.npy (uint8 frames x markers).
enum ObservationFlag : uint8_t {
  kObserved = 0,
  kNotVisible = 1,   // out of view, facing away or occluded by the face
  kDropped = 2,      // random burst dropout
  kOutlier = 3,      // observed, displaced 8-40 px
  kSwapped = 4,      // observed, carries a neighbour's position
};

// The HMC rig for a face (cameras looking at it from ~120 mm, rig space = head space at rest).
Calibration MakeHmcRig(const SynthFace& face, int cameras, int width, int height);
// Slow rigid helmet drift: head_from_rig per frame.
std::vector<Rigid3d> MakeHelmetSlip(int frames, double slip_mm, uint64_t seed);

SynthShotSummary RunSynthShot(const SynthShotOptions& options);

}  // namespace sinew::synth
