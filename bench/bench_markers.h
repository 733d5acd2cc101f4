// Marker sets of the solver benchmarks, shared by solver_bench and solver_diag: a synthetic
// shot's true markers in head space and the corruptions the accuracy rows apply to them.
#ifndef SINEW_BENCH_BENCH_MARKERS_H_
#define SINEW_BENCH_BENCH_MARKERS_H_

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "capture/shot.h"
#include "capture/stabilization.h"
#include "capture/tracks.h"
#include "core/error.h"
#include "core/npy.h"
#include "core/random.h"

namespace sinew {

// The shot's true markers in head space (F × 3M), from truth/markers3d.npy and the true slip.
inline Eigen::MatrixXd HeadSpaceTruthMarkers(const ShotInfo& shot, int F, int M) {
  const NpyArray rig = ReadNpy(shot.Path("truth/markers3d.npy"));
  if (rig.shape.size() != 3 || rig.shape[0] != F || rig.shape[1] != M)
    SINEW_THROW_INPUT() << shot.Path("truth/markers3d.npy") << ": expected " << F << " x " << M
                        << " x 3";
  const StabilizationResult slip = ReadHeadFromRig(shot.Path("truth/head_from_rig.json"));
  Eigen::MatrixXd head(F, 3 * M);
  for (int f = 0; f < F; ++f)
    for (int k = 0; k < M; ++k) {
      const int64_t i = (int64_t(f) * M + k) * 3;
      const Eigen::Vector3d x(rig.At(i), rig.At(i + 1), rig.At(i + 2));
      head.row(f).segment<3>(3 * k) = (slip.head_from_rig[f] * x).transpose();
    }
  return head;
}

// Gaussian noise on every coordinate, independent dropouts, outliers displaced 2–10 mm in a random
// direction and label swaps (a marker takes its nearest neighbour's position), per frame and
// marker.
struct Corruption {
  double noise_mm = 0.2, dropout = 0.03, outliers = 0.0, swaps = 0.0;
};
inline Tracks3d Corrupt(const Eigen::MatrixXd& xyz,
                        const std::vector<std::string>& names,
                        const Eigen::MatrixX3d& neutral_markers,
                        double fps,
                        const Corruption& c,
                        uint64_t seed) {
  const int F = int(xyz.rows()), M = int(names.size());
  std::vector<int> neighbour(M, 0);
  for (int k = 0; k < M; ++k) {
    double best = 1e300;
    for (int j = 0; j < M; ++j)
      if (j != k && (neutral_markers.row(j) - neutral_markers.row(k)).squaredNorm() < best)
        best = (neutral_markers.row(j) - neutral_markers.row(k)).squaredNorm(), neighbour[k] = j;
  }
  Random rng(seed);
  Tracks3d t;
  t.fps = fps;
  t.Resize(F, names);
  for (int f = 0; f < F; ++f)
    for (int k = 0; k < M; ++k) {
      if (rng.Bernoulli(c.dropout)) continue;
      const int src = rng.Bernoulli(c.swaps) ? neighbour[k] : k;
      Eigen::Vector3d p = xyz.row(f).segment<3>(3 * src).transpose();
      for (int i = 0; i < 3; ++i) p[i] += c.noise_mm * rng.Normal();
      if (rng.Bernoulli(c.outliers)) {
        Eigen::Vector3d dir(rng.Normal(), rng.Normal(), rng.Normal());
        p += rng.Uniform(2.0, 10.0) * dir.normalized();
      }
      t.Set(f, k, p);
    }
  return t;
}

}  // namespace sinew

#endif  // SINEW_BENCH_BENCH_MARKERS_H_
