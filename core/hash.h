#pragma once
// 64-bit FNV-1a: the content fingerprints of puppets, solve signatures, farm inputs and window
// checkpoints. Not cryptographic; it tells apart files that were changed, not forged.

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace sinew {

inline constexpr uint64_t kFnv1a64Offset = 1469598103934665603ull;

// The hash of `n` bytes continued from `h` (kFnv1a64Offset for a fresh hash).
uint64_t Fnv1a64(const void* data, size_t n, uint64_t h = kFnv1a64Offset);
inline uint64_t Fnv1a64(std::string_view bytes, uint64_t h = kFnv1a64Offset) {
  return Fnv1a64(bytes.data(), bytes.size(), h);
}
// 16 lower-case hex digits.
std::string Hex64(uint64_t h);

}  // namespace sinew
