#include "solver/marker_filter.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <vector>

#include "core/error.h"
#include "core/parallel.h"

namespace sinew {
namespace {

double Median(std::vector<double>* v) {
  if (v->empty()) return 0;
  const size_t mid = v->size() / 2;
  std::nth_element(v->begin(), v->begin() + long(mid), v->end());
  return (*v)[mid];
}

// The robust local quadratic of marker k at frame f (docs/solver.md, "Marker filtering"): the
// value, the weight of the frame's own sample in it (the leverage L_ff) and Σ_s L_fs², the share
// of white noise variance it keeps (those two only with `weights`). `ok` false where the window,
// widened up to 3h, holds fewer than four weighted samples (a gap frame: fewer than two on
// either side).
struct LocalFit {
  Eigen::Matrix<double, 1, 3> value;
  double leverage = 0, weight_sq = 0;
  bool ok = false;
};
LocalFit FitLocalQuadratic(const Eigen::MatrixXd& raw,
                           const VisibilityMask& visible,
                           const std::vector<double>& robust,
                           int k,
                           int f,
                           int h,
                           bool gap,
                           bool weights) {
  const int F = int(visible.rows());
  LocalFit out;
  for (int width = h; width <= 3 * h; width += h) {
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
    Eigen::Matrix3d B = Eigen::Matrix3d::Zero();  // rows: 1, u, u²; columns: x, y, z
    int n = 0, before = 0, after = 0;
    const int lo = std::max(0, f - width), hi = std::min(F - 1, f + width);
    for (int s = lo; s <= hi; ++s) {
      if (!visible(s, k)) continue;
      const double u = double(s - f) / (width + 1), a = 1 - std::abs(u * u * u);
      const double w = a * a * a * robust[s];
      if (w <= 0) continue;
      const Eigen::Vector3d phi(1, u, u * u);
      A.noalias() += w * phi * phi.transpose();
      B.noalias() += w * phi * raw.block<1, 3>(s, 3 * k);
      ++n;
      before += s < f;
      after += s > f;
    }
    if (n < 4 || (gap && (before < 2 || after < 2))) continue;
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(A);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) continue;
    const Eigen::Matrix3d c = ldlt.solve(B);
    if (!c.allFinite()) continue;
    out.value = c.row(0);
    out.ok = true;
    if (!weights) return out;
    // L_fs = w_s e₀ᵀ A⁻¹ φ_s: the row of the smoother that gives the value.
    const Eigen::Vector3d e0 = ldlt.solve(Eigen::Vector3d(1, 0, 0));
    double sq = 0;
    for (int s = lo; s <= hi; ++s) {
      if (!visible(s, k)) continue;
      const double u = double(s - f) / (width + 1), a = 1 - std::abs(u * u * u);
      const double w = a * a * a * robust[s];
      if (w <= 0) continue;
      const double l = w * e0.dot(Eigen::Vector3d(1, u, u * u));
      sq += l * l;
      if (s == f) out.leverage = l;
    }
    out.weight_sq = sq;
    return out;
  }
  return out;
}

// The half-widths adaptive_width chooses among (60 fps frames; 0: the samples themselves).
constexpr int kAdaptiveHalfWidths[] = {0, 2, 3, 4, 6, 8, 12};

}  // namespace

void MarkerFilterOptions::Check() const {
  if (half_width_frames < 0) {
    SINEW_THROW_INPUT()
        << "MarkerFilterOptions.half_width_frames: expected >= 0 (0: no filter), got "
        << half_width_frames;
  }
  if (robust_iterations < 0) {
    SINEW_THROW_INPUT() << "MarkerFilterOptions.robust_iterations: expected >= 0, got "
                        << robust_iterations;
  }
  if (!(min_noise_mm >= 0) || !std::isfinite(min_noise_mm)) {
    SINEW_THROW_INPUT() << "MarkerFilterOptions.min_noise_mm: expected a finite value >= 0 mm, got "
                        << min_noise_mm;
  }
  if (fill_gaps_frames < 0) {
    SINEW_THROW_INPUT()
        << "MarkerFilterOptions.fill_gaps_frames: expected >= 0 (0: no filling), got "
        << fill_gaps_frames;
  }
  if (max_half_width_frames < 1) {
    SINEW_THROW_INPUT() << "MarkerFilterOptions.max_half_width_frames: expected >= 1, got "
                        << max_half_width_frames;
  }
  if (!(robust_min_mm > 0) || !std::isfinite(robust_min_mm)) {
    SINEW_THROW_INPUT() << "MarkerFilterOptions.robust_min_mm: expected a finite value > 0 mm, got "
                        << robust_min_mm;
  }
}

Json MarkerFilterStats::ToJson() const {
  Json widths = Json::object();
  for (const auto& [h, n] : adaptive_half_widths) widths[std::to_string(h)] = n;
  return {{"noise_mm", noise_mm},
          {"change_rms_mm", change_rms_mm},
          {"replaced_samples", replaced_samples},
          {"filled_samples", filled_samples},
          {"half_width_frames", half_width_frames},
          {"adaptive_half_widths", widths},
          {"kept_noise_fraction", kept_noise_fraction},
          {"restored_samples", restored_samples}};
}

double EstimateMarkerNoise(const Eigen::MatrixXd& xyz, const VisibilityMask& visible) {
  std::vector<double> d;
  const int F = int(visible.rows()), M = int(visible.cols());
  for (int k = 0; k < M; ++k)
    for (int f = 1; f + 1 < F; ++f) {
      if (!visible(f - 1, k) || !visible(f, k) || !visible(f + 1, k)) continue;
      for (int i = 0; i < 3; ++i)
        d.push_back(
            std::abs(xyz(f - 1, 3 * k + i) - 2 * xyz(f, 3 * k + i) + xyz(f + 1, 3 * k + i)));
    }
  if (d.empty()) return -1;
  return 1.4826 * Median(&d) / std::sqrt(6.0);
}

namespace {

// One marker through the filter's stages: its robustness weights, the frames of short gaps it
// fills, its curve (F × 3) and the noise share kept per frame (Σ_s L_ts²), its chosen width.
struct MarkerTrack {
  std::vector<double> robust, weight_sq;
  std::vector<char> fill;
  Eigen::MatrixXd fit;
  int width = 0;
};

// The frames of gaps of at most max_gap frames with valid samples on both sides.
std::vector<char> ShortGaps(const VisibilityMask& visible, int k, int max_gap) {
  const int F = int(visible.rows());
  std::vector<char> fill(F, 0);
  for (int f = 0; f < F;) {
    if (visible(f, k)) {
      ++f;
      continue;
    }
    int end = f;
    while (end < F && !visible(end, k)) ++end;
    if (f > 0 && end < F && end - f <= max_gap) std::fill(fill.begin() + f, fill.begin() + end, 1);
    f = end;
  }
  return fill;
}

// The curve of marker k at half-width h with its current robustness weights; with `weights`, the
// noise share kept per frame too (the robustness passes before the last need only the curve).
void FitCurve(const Eigen::MatrixXd& raw,
              const VisibilityMask& visible,
              int k,
              int h,
              bool weights,
              MarkerTrack* m) {
  const int F = int(visible.rows());
  for (int f = 0; f < F; ++f) {
    if (!visible(f, k) && !m->fill[f]) continue;
    // Samples the robustness weights left out can leave too few in the window: it widens, up to
    // 3h. A gap frame needs two samples on each side (an interpolation, never an extrapolation).
    const LocalFit l = FitLocalQuadratic(raw, visible, m->robust, k, f, h, m->fill[f] != 0, weights);
    m->fit.row(f) = l.ok ? l.value
                         : (visible(f, k) ? Eigen::Matrix<double, 1, 3>(raw.block<1, 3>(f, 3 * k))
                                          : Eigen::Matrix<double, 1, 3>::Constant(NAN));
    m->weight_sq[f] = l.ok ? l.weight_sq : 1.0;
  }
}

// Stage 1: the curve at h and robustness_iterations passes of bisquare weights from its
// residuals, scaled by the marker's median residual, never below robust_min_mm (on clean markers
// a fast lip that a local quadratic misses by a few tenths would otherwise read as an outlier).
MarkerTrack RobustCurve(const Eigen::MatrixXd& raw, const VisibilityMask& visible, const MarkerFilterOptions& options,
                        int k, int h, int max_gap) {
  const int F = int(visible.rows());
  MarkerTrack m;
  m.robust.assign(F, 1.0);
  m.weight_sq.assign(F, 1.0);
  m.fill = ShortGaps(visible, k, max_gap);
  m.fit.resize(F, 3);
  m.width = h;
  std::vector<double> residual(F, 0.0);
  for (int pass = 0; pass <= options.robust_iterations; ++pass) {
    FitCurve(raw, visible, k, h, pass == options.robust_iterations, &m);
    if (pass == options.robust_iterations) break;
    std::vector<double> r;
    for (int f = 0; f < F; ++f)
      if (visible(f, k)) {
        residual[f] = (raw.block<1, 3>(f, 3 * k) - m.fit.row(f)).norm();
        r.push_back(residual[f]);
      }
    const double scale = std::max(6 * Median(&r), options.robust_min_mm);
    for (int f = 0; f < F; ++f) {
      if (!visible(f, k)) continue;
      const double x = residual[f] / scale;
      m.robust[f] = x < 1 ? (1 - x * x) * (1 - x * x) : 0.0;
    }
  }
  return m;
}

// Each marker's nearest `count` others by their mean position over the valid samples.
std::vector<std::vector<int>> NearestMarkers(const Eigen::MatrixXd& raw, const VisibilityMask& visible, int count) {
  const int F = int(visible.rows()), M = int(visible.cols());
  Eigen::MatrixX3d mean = Eigen::MatrixX3d::Zero(M, 3);
  std::vector<int> n(M, 0);
  for (int k = 0; k < M; ++k)
    for (int f = 0; f < F; ++f)
      if (visible(f, k)) mean.row(k) += raw.block<1, 3>(f, 3 * k), ++n[k];
  std::vector<std::vector<int>> near(M);
  for (int k = 0; k < M; ++k) {
    if (n[k] == 0) continue;
    mean.row(k) /= n[k];
  }
  for (int k = 0; k < M; ++k) {
    if (n[k] == 0) continue;
    std::vector<std::pair<double, int>> d;
    for (int j = 0; j < M; ++j)
      if (j != k && n[j] > 0) d.push_back({(mean.row(j) - mean.row(k)).squaredNorm(), j});
    const int c = std::min(count, int(d.size()));
    std::partial_sort(d.begin(), d.begin() + c, d.end());
    for (int i = 0; i < c; ++i) near[k].push_back(d[i].second);
  }
  return near;
}

// Stage 2: a sample the robustness passes weighed down is given back its full weight when a
// neighbouring marker misses its own curve the same way at that frame (at least half as far,
// within 60° of the same direction): the face moved faster than the curves follow, which moves
// neighbours together, where an outlier or a label swap moves one marker alone. Returns how many.
int RestoreCoherentSamples(const Eigen::MatrixXd& raw, const VisibilityMask& visible,
                           const std::vector<std::vector<int>>& near, std::vector<MarkerTrack>* tracks,
                           std::vector<char>* changed) {
  const int F = int(visible.rows()), M = int(visible.cols());
  auto residual = [&](int f, int k) -> Eigen::Vector3d {
    return (raw.block<1, 3>(f, 3 * k) - (*tracks)[k].fit.row(f)).transpose();
  };
  std::vector<std::vector<int>> restore(M);
  for (int k = 0; k < M; ++k)
    for (int f = 0; f < F; ++f) {
      if (!visible(f, k) || (*tracks)[k].robust[f] >= 1) continue;
      const Eigen::Vector3d rk = residual(f, k);
      const double nk = rk.norm();
      int coherent = 0;
      for (int j : near[k]) {
        if (!visible(f, j)) continue;
        const Eigen::Vector3d rj = residual(f, j);
        const double nj = rj.norm();
        coherent += nj >= 0.5 * nk && rj.dot(rk) >= 0.5 * nj * nk;
      }
      if (coherent >= 2) restore[k].push_back(f);
    }
  int restored = 0;
  for (int k = 0; k < M; ++k) {
    for (int f : restore[k]) (*tracks)[k].robust[f] = 1.0;
    (*changed)[k] = !restore[k].empty();
    restored += int(restore[k].size());
  }
  return restored;
}

// Stage 3 (adaptive_width): Stein's unbiased risk estimate of each candidate smoother L on the
// marker's inlying samples (robustness weight > 0), with the constant −nσ² left out,
//   R(L) = Σ_t ‖y_t − (L y)_t‖² + 2 · 3σ² Σ_t L_tt,
// the samples themselves (L = I) costing 6σ² n. The lowest wins; replaced and gap samples take
// the curve of the chosen width (the robustness passes' where the samples are kept).
void ChooseWidth(const Eigen::MatrixXd& raw, const VisibilityMask& visible, const MarkerFilterOptions& options,
                 double rate, double sigma2, int k, MarkerTrack* m) {
  const int F = int(visible.rows());
  long inliers = 0;
  for (int f = 0; f < F; ++f) inliers += visible(f, k) && m->robust[f] > 0;
  double best = 6 * sigma2 * double(inliers);  // the samples themselves
  int best_h = 0;
  Eigen::MatrixXd best_fit, candidate(F, 3);
  std::vector<double> best_sq, sq(F, 1.0);
  for (int base : kAdaptiveHalfWidths) {
    if (base == 0 || base > options.max_half_width_frames) continue;
    const int w = std::max(1, int(std::lround(base * rate)));
    double risk = 0;
    for (int f = 0; f < F; ++f) {
      if (!visible(f, k) && !m->fill[f]) continue;
      const LocalFit l = FitLocalQuadratic(raw, visible, m->robust, k, f, w, m->fill[f] != 0, true);
      candidate.row(f) = l.ok ? l.value : m->fit.row(f);
      sq[f] = l.ok ? l.weight_sq : m->weight_sq[f];
      if (visible(f, k) && m->robust[f] > 0)
        risk += (raw.block<1, 3>(f, 3 * k) - candidate.row(f)).squaredNorm() + 6 * sigma2 * (l.ok ? l.leverage : 1.0);
    }
    if (risk < best) best = risk, best_h = w, best_fit = candidate, best_sq = sq;
  }
  m->width = best_h;
  if (best_h > 0) {
    m->fit = best_fit;
    m->weight_sq = best_sq;
    return;
  }
  for (int f = 0; f < F; ++f)
    if (visible(f, k) && m->robust[f] > 0) m->fit.row(f) = raw.block<1, 3>(f, 3 * k), m->weight_sq[f] = 1.0;
}

}  // namespace

MarkerFilterStats FilterMarkerTracks(const MarkerFilterOptions& options,
                                     double fps,
                                     VisibilityMask* visible_mask,
                                     Eigen::MatrixXd* xyz) {
  options.Check();
  VisibilityMask& visible = *visible_mask;
  const int F = int(visible.rows()), M = int(visible.cols());
  if (xyz->rows() != F || xyz->cols() != 3 * M)
    SINEW_THROW_INPUT() << "marker filter: expected " << F << " x " << 3 * M << " samples, got "
                        << xyz->rows() << " x " << xyz->cols();
  MarkerFilterStats stats;
  stats.noise_mm = EstimateMarkerNoise(*xyz, visible);
  if (options.half_width_frames == 0 || stats.noise_mm < options.min_noise_mm) return stats;
  const double rate = fps / 60.0;
  const int h = std::max(1, int(std::lround(options.half_width_frames * rate)));
  const int max_gap = int(std::lround(options.fill_gaps_frames * rate));
  stats.half_width_frames = h;
  const Eigen::MatrixXd raw = *xyz;
  // Each stage runs over markers in parallel; a marker reads and writes only its own track (the
  // coherence stage reads its neighbours' curves of the stage before), and sums are added in
  // marker order, so the result does not depend on the thread count.
  std::vector<MarkerTrack> tracks(M);
  ParallelFor(0, M, options.threads, [&](int k) { tracks[k] = RobustCurve(raw, visible, options, k, h, max_gap); });
  if (options.robust_iterations > 0 && options.coherent_robustness) {
    std::vector<char> changed(M, 0);
    stats.restored_samples = RestoreCoherentSamples(raw, visible, NearestMarkers(raw, visible, 6), &tracks, &changed);
    ParallelFor(0, M, options.threads, [&](int k) {
      if (changed[k]) FitCurve(raw, visible, k, h, true, &tracks[k]);
    });
  }
  const double sigma2 = stats.noise_mm * stats.noise_mm;
  if (options.adaptive_width)
    ParallelFor(0, M, options.threads, [&](int k) { ChooseWidth(raw, visible, options, rate, sigma2, k, &tracks[k]); });
  // Stage 4: the curves replace the samples; filled gap frames become visible only now, so no fit
  // read another gap frame's estimate.
  double change_sum = 0, kept_sum = 0;
  long coord_sum = 0, kept_count = 0;
  for (int k = 0; k < M; ++k) {
    const MarkerTrack& m = tracks[k];
    for (int f = 0; f < F; ++f) {
      if (visible(f, k)) {
        if (m.robust[f] > 0) kept_sum += m.weight_sq[f], ++kept_count;
        if (options.robust_iterations > 0 && m.robust[f] == 0) ++stats.replaced_samples;
        change_sum += (m.fit.row(f) - raw.block<1, 3>(f, 3 * k)).squaredNorm();
        coord_sum += 3;
        xyz->block<1, 3>(f, 3 * k) = m.fit.row(f);
      } else if (m.fill[f] && m.fit.row(f).allFinite()) {
        xyz->block<1, 3>(f, 3 * k) = m.fit.row(f);
        visible(f, k) = true;
        ++stats.filled_samples;
      }
    }
    if (options.adaptive_width) ++stats.adaptive_half_widths[m.width];
  }
  stats.change_rms_mm = coord_sum ? std::sqrt(change_sum / double(coord_sum)) : 0.0;
  stats.kept_noise_fraction = kept_count ? std::sqrt(kept_sum / double(kept_count)) : 1.0;
  return stats;
}

}  // namespace sinew
