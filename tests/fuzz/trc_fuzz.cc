// libFuzzer target for the TRC reader (scripts/fuzz.sh builds and runs it). Any input must parse
// or raise InputError; a crash, sanitizer report or any other exception is a bug. What parses is
// finite, and writes and reads back to the same markers, frames and valid samples.
#include <cstddef>
#include <cstdint>
#include <string>

#include "capture/tracks.h"
#include "core/error.h"
#include "core/logging.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  sinew::SetLogLevel(sinew::LogLevel::kError);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = sinew::fuzz::WriteInput("fuzz.trc", data, size);
  sinew::Tracks3d tracks;
  std::string units;
  try {
    tracks = sinew::ReadTrc(path, &units);
  } catch (const sinew::InputError&) {
    return 0;
  }
  if (!tracks.xyz.allFinite() || !tracks.residual.allFinite()) __builtin_trap();
  if (tracks.xyz.cols() != 3 * tracks.num_markers() || tracks.residual.cols() != tracks.num_markers() ||
      tracks.residual.rows() != tracks.num_frames()) {
    __builtin_trap();
  }
  try {
    const std::string again_path = sinew::fuzz::ScratchDir() + "/again.trc";
    sinew::WriteTrc(again_path, tracks);
    const sinew::Tracks3d again = sinew::ReadTrc(again_path);
    if (again.markers != tracks.markers || again.num_frames() != tracks.num_frames() ||
        again.NumValid() != tracks.NumValid()) {
      __builtin_trap();
    }
  } catch (const sinew::InputError&) {
    // The writer may refuse what the reader accepts (e.g. a marker name with a tab).
  }
  return 0;
}
