// libFuzzer target for shot.json (scripts/fuzz.sh builds and runs it). Any input must parse or
// raise InputError; a crash, sanitizer report or any other exception is a bug. What parses has a
// positive frame rate and frame count and writes and reads back the same.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

#include "capture/shot.h"
#include "core/error.h"
#include "core/file.h"
#include "core/logging.h"
#include "tests/fuzz/fuzz_input.h"

namespace {
std::string ShotDir() { return sinew::fuzz::ScratchDir() + "/shot"; }
}  // namespace

// The seeds' track files, so that inputs naming them get past the existence check.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  sinew::SetLogLevel(sinew::LogLevel::kError);
  std::filesystem::create_directories(ShotDir() + "/tracks2d");
  for (const char* camera : {"cam0", "cam1", "upper_left", "upper_right", "lower_left", "lower_right"}) {
    sinew::WriteFileAtomic(ShotDir() + "/tracks2d/" + camera + ".csv", "frame,marker,x_px,y_px\n");
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string dir = ShotDir();
  sinew::fuzz::WriteInput("shot/shot.json", data, size);
  sinew::ShotInfo shot;
  try {
    shot = sinew::ReadShot(dir);
  } catch (const sinew::InputError&) {
    return 0;
  }
  if (!(shot.fps > 0) || shot.frame_count <= 0) __builtin_trap();
  for (const auto& [camera, pattern] : shot.plates) (void)shot.PlatePath(camera, shot.first_frame);
  const std::string again_dir = sinew::fuzz::ScratchDir() + "/again";
  std::filesystem::create_directories(again_dir + "/tracks2d");
  for (const auto& [camera, file] : shot.tracks2d) {
    // Names that leave the folder are the reader's business, not the round trip's.
    if (file.find("..") != std::string::npos || (!file.empty() && file[0] == '/')) return 0;
  }
  try {
    for (const auto& [camera, file] : shot.tracks2d) {
      std::filesystem::create_directories(std::filesystem::path(again_dir + "/" + file).parent_path());
      sinew::WriteFileAtomic(again_dir + "/" + file, "");
    }
    sinew::WriteShot(again_dir, shot);
    const sinew::ShotInfo again = sinew::ReadShot(again_dir);
    if (again.name != shot.name || again.fps != shot.fps || again.first_frame != shot.first_frame ||
        again.frame_count != shot.frame_count || again.tracks2d != shot.tracks2d ||
        again.plates != shot.plates || again.markers3d != shot.markers3d) {
      __builtin_trap();
    }
  } catch (const sinew::InputError&) {
  } catch (const std::filesystem::filesystem_error&) {
    // A track path the scratch folder cannot hold (e.g. a file where a folder is needed).
  }
  std::error_code ec;
  std::filesystem::remove_all(again_dir, ec);
  return 0;
}
