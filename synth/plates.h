#pragma once
// Rasterised grayscale plates of the synthetic actor (DESIGN §6): shaded skin with black dots,
// white teeth, sclera with dark iris and pupil, z-buffered (review/rasterizer.h).

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "calibration/camera.h"
#include "core/rigid.h"
#include "synth/synth_face.h"

namespace sinew::synth {

struct PlateOptions {
  int supersample = 2;          // samples per pixel along each axis
  double dot_radius_mm = 1.2;   // painted dot radius
  double skin_albedo = 0.5;
  double background = 0.03;
  double noise_sigma = 0.004;   // sensor noise (linear units)
};

// Renders one camera's plate (CV_32FC1, linear [0, 1]). `skin` is the skin in head space,
// `joints` the joint transforms of the frame, `head_from_rig` the stabilisation of the frame.
// `dot_area_px` (optional) receives per marker the area of its painted dot that shows in the
// plate, in plate pixels (0: hidden by the skin, an eyeball or the teeth, or out of view).
cv::Mat RenderPlate(const SynthFace& face,
                    const Eigen::MatrixX3d& skin,
                    const std::vector<Rigid3d>& joints,
                    const Rigid3d& head_from_rig,
                    const Camera& camera,
                    const PlateOptions& options,
                    uint64_t noise_seed,
                    std::vector<double>* dot_area_px = nullptr);

}  // namespace sinew::synth

namespace sinew::synth {

// A frontal pinhole camera framing the whole face (for previews and README pictures).
Camera MakePreviewCamera(int width, int height, double yaw_rad = 0.0);
// Named expressions of the synthetic face for previews: "neutral", "smile", "surprise",
// "jaw_open", "pucker", "anger", "blink_look_left".
std::vector<std::string> PreviewExpressionNames();
FaceState PreviewExpression(const SynthFace& face, const std::string& name);

}  // namespace sinew::synth
