// libFuzzer target for the NPY reader (scripts/fuzz.sh builds and runs it). Any input must parse
// or raise InputError; whatever parses must serialise and parse back to the same array.
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/error.h"
#include "core/npy.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  sinew::NpyArray a;
  try {
    a = sinew::ParseNpy(bytes, "fuzz.npy");
  } catch (const sinew::InputError&) {
    return 0;
  }
  if (a.bytes.size() != size_t(a.size()) * sinew::DtypeSize(a.dtype)) __builtin_trap();
  const sinew::NpyArray b = sinew::ParseNpy(sinew::SerializeNpy(a), "fuzz.npy");
  if (b.shape != a.shape || b.dtype != a.dtype || b.bytes != a.bytes) __builtin_trap();
  return 0;
}
