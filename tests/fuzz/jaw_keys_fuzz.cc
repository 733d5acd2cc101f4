// libFuzzer target for jaw_keys.json (scripts/fuzz.sh builds and runs it). Any input must parse or
// raise InputError; a crash, sanitizer report or any other exception is a bug. What parses is
// sorted, finite and writes and reads back to the same keys.
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/error.h"
#include "core/logging.h"
#include "solver/jaw_keys.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  sinew::SetLogLevel(sinew::LogLevel::kError);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = sinew::fuzz::WriteInput("jaw_keys.json", data, size);
  sinew::JawKeys keys;
  try {
    keys = sinew::ReadJawKeys(path);
  } catch (const sinew::InputError&) {
    return 0;
  }
  for (int k = 0; k < keys.size(); ++k) {
    if (!keys.keys[k].jaw_controls.allFinite()) __builtin_trap();
    if (k > 0 && keys.keys[k - 1].frame >= keys.keys[k].frame) __builtin_trap();
    if (keys.Find(keys.keys[k].frame) != &keys.keys[k]) __builtin_trap();
  }
  try {
    keys.CheckAgainst("fuzz", 0, 100, {{-0.1, 1.0}, {-1, 1}, {-1, 1}});
  } catch (const sinew::InputError&) {
  }
  const std::string again_path = sinew::fuzz::ScratchDir() + "/again.json";
  sinew::WriteJawKeys(again_path, keys);
  const sinew::JawKeys again = sinew::ReadJawKeys(again_path);
  if (again.controls != keys.controls || again.size() != keys.size()) __builtin_trap();
  for (int k = 0; k < keys.size(); ++k) {
    if (again.keys[k].frame != keys.keys[k].frame ||
        again.keys[k].jaw_controls != keys.keys[k].jaw_controls) {
      __builtin_trap();
    }
  }
  return 0;
}
