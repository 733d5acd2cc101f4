#pragma once
// A small deterministic random generator (xoshiro256**), identical on every platform and
// standard library, so a seed gives byte-identical synthetic data everywhere.

#include <cmath>
#include <cstdint>

namespace sinew {

class Random {
 public:
  explicit Random(uint64_t seed);
  uint64_t Next();
  // Uniform in [0, 1).
  double Uniform();
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Integer in [0, n).
  int UniformInt(int n);
  // Standard normal (Box-Muller, no cached pair so the stream is easy to reason about).
  double Normal();
  double Normal(double mean, double sigma) { return mean + sigma * Normal(); }
  bool Bernoulli(double p) { return Uniform() < p; }
  // A generator for a named sub-stream: same seed and name give the same stream.
  Random Fork(uint64_t stream) const;

 private:
  uint64_t s_[4];
  uint64_t seed_;
};

}  // namespace sinew
