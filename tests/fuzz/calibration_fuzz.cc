// libFuzzer target for calibration.json, the cameras (scripts/fuzz.sh builds and runs it). Any
// input must parse or raise InputError; a crash, sanitizer report or any other exception is a bug.
// What parses passes Calibration::Check, projects and unprojects without trouble, and writes and
// reads back to the same cameras.
#include <cstddef>
#include <cstdint>
#include <string>

#include "calibration/camera.h"
#include "core/error.h"
#include "core/logging.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  sinew::SetLogLevel(sinew::LogLevel::kError);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = sinew::fuzz::WriteInput("calibration.json", data, size);
  sinew::Calibration calibration;
  try {
    calibration = sinew::ReadCalibration(path);
    calibration.Check();
  } catch (const sinew::InputError&) {
    return 0;
  }
  for (const sinew::Camera& camera : calibration.cameras) {
    const Eigen::Vector2d centre(camera.cx, camera.cy);
    const Eigen::Vector3d ray = camera.Unproject(centre);
    Eigen::Vector2d pixel;
    (void)camera.ProjectFromCamera(ray * 100.0, &pixel);
    (void)camera.Project(camera.Center() + Eigen::Vector3d(0, 0, 1), &pixel);
    (void)camera.Undistort(Eigen::Vector2d(0, 0));
    (void)camera.Distort(Eigen::Vector2d(camera.width - 1.0, camera.height - 1.0));
  }
  const std::string again_path = sinew::fuzz::ScratchDir() + "/again.json";
  sinew::WriteCalibration(again_path, calibration);
  const sinew::Calibration again = sinew::ReadCalibration(again_path);
  if (again.Names() != calibration.Names()) __builtin_trap();
  for (size_t c = 0; c < again.cameras.size(); ++c) {
    const sinew::Camera& a = again.cameras[c];
    const sinew::Camera& b = calibration.cameras[c];
    if (a.width != b.width || a.height != b.height || a.fx != b.fx || a.fy != b.fy || a.cx != b.cx ||
        a.cy != b.cy) {
      __builtin_trap();
    }
  }
  return 0;
}
