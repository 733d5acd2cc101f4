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
// of white noise variance it keeps. `ok` false where the window, widened up to 3h, holds fewer
// than four weighted samples (a gap frame: fewer than two on either side).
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
                           bool gap) {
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
    out.value = c.row(0);
    out.weight_sq = sq;
    out.ok = true;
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
          {"kept_noise_fraction", kept_noise_fraction}};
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
  // Markers are independent (each reads and writes only its own columns): in parallel, with
  // per-marker sums added in marker order, so the result does not depend on the thread count.
  std::vector<double> change2(M, 0.0);
  std::vector<long> coords(M, 0);
  std::vector<int> replaced(M, 0), filled(M, 0), chosen(M, h);
  std::vector<double> kept_sq(M, 0.0);
  std::vector<long> kept_n(M, 0);
  // adaptive_width: Stein's unbiased risk estimate of each candidate smoother L on the marker's
  // inlying samples (robustness weight > 0), with the constant −nσ² left out,
  //   R(L) = Σ_t ‖y_t − (L y)_t‖² + 2 · 3σ² Σ_t L_tt,
  // the samples themselves (L = I) costing 6σ² n. The lowest wins; replaced and gap samples take
  // the curve of the chosen width (the robustness passes' where the samples are kept).
  const double sigma2 = stats.noise_mm * stats.noise_mm;
  const bool adaptive = options.adaptive_width;
  auto ChooseWidth = [&](int k, const std::vector<double>& robust, const std::vector<char>& fill,
                         Eigen::MatrixXd* fit, std::vector<double>* weight_sq, int* width) {
    long inliers = 0;
    for (int f = 0; f < F; ++f) inliers += visible(f, k) && robust[f] > 0;
    double best = 6 * sigma2 * double(inliers);  // the samples themselves
    int best_h = 0;
    Eigen::MatrixXd best_fit;
    std::vector<double> best_sq;
    Eigen::MatrixXd candidate(F, 3);
    std::vector<double> sq(F, 1.0);
    for (int base : kAdaptiveHalfWidths) {
      if (base == 0 || base > options.max_half_width_frames) continue;
      const int w = std::max(1, int(std::lround(base * rate)));
      double risk = 0;
      for (int f = 0; f < F; ++f) {
        if (!visible(f, k) && !fill[f]) continue;
        const LocalFit l = FitLocalQuadratic(raw, visible, robust, k, f, w, fill[f] != 0);
        candidate.row(f) = l.ok ? l.value : fit->row(f);
        sq[f] = l.ok ? l.weight_sq : (*weight_sq)[f];
        if (visible(f, k) && robust[f] > 0)
          risk += (raw.block<1, 3>(f, 3 * k) - candidate.row(f)).squaredNorm() +
                  6 * sigma2 * (l.ok ? l.leverage : 1.0);
      }
      if (risk < best) best = risk, best_h = w, best_fit = candidate, best_sq = sq;
    }
    *width = best_h;
    if (best_h > 0) {
      *fit = best_fit;
      *weight_sq = best_sq;
      return;
    }
    for (int f = 0; f < F; ++f)
      if (visible(f, k) && robust[f] > 0) fit->row(f) = raw.block<1, 3>(f, 3 * k), (*weight_sq)[f] = 1.0;
  };
  ParallelFor(0, M, options.threads, [&](int k) {
    std::vector<double> robust(F), residual(F), weight_sq(F, 1.0);
    std::vector<char> fill(F);
    // Gaps of at most max_gap frames with valid samples on both sides are evaluated too.
    std::fill(fill.begin(), fill.end(), 0);
    for (int f = 0; f < F;) {
      if (visible(f, k)) {
        ++f;
        continue;
      }
      int end = f;
      while (end < F && !visible(end, k)) ++end;
      if (f > 0 && end < F && end - f <= max_gap)
        std::fill(fill.begin() + f, fill.begin() + end, 1);
      f = end;
    }
    std::fill(robust.begin(), robust.end(), 1.0);
    Eigen::MatrixXd fit(F, 3);
    for (int pass = 0; pass <= options.robust_iterations; ++pass) {
      for (int f = 0; f < F; ++f) {
        if (!visible(f, k) && !fill[f]) continue;
        // Samples the robustness weights left out (an outlier and, in the first passes, the
        // neighbours it was smeared into) can leave too few in the window: widen it, up to 3h.
        // A gap frame needs two samples on each side (an interpolation, never an extrapolation).
        const LocalFit l = FitLocalQuadratic(raw, visible, robust, k, f, h, fill[f] != 0);
        fit.row(f) = l.ok ? l.value
                          : (visible(f, k) ? Eigen::Matrix<double, 1, 3>(raw.block<1, 3>(f, 3 * k))
                                           : Eigen::Matrix<double, 1, 3>::Constant(NAN));
        weight_sq[f] = l.ok ? l.weight_sq : 1.0;
      }
      if (pass == options.robust_iterations) break;
      // Bisquare weights from this pass's residuals, scaled by the marker's median residual.
      std::vector<double> r;
      for (int f = 0; f < F; ++f)
        if (visible(f, k)) {
          residual[f] = (raw.block<1, 3>(f, 3 * k) - fit.row(f)).norm();
          r.push_back(residual[f]);
        }
      // Never below robust_min_mm: on clean markers a fast lip that a local quadratic misses by
      // a few tenths would otherwise read as an outlier (and round-off, on exact data).
      const double scale = std::max(6 * Median(&r), options.robust_min_mm);
      for (int f = 0; f < F; ++f) {
        if (!visible(f, k)) continue;
        const double x = residual[f] / scale;
        robust[f] = x < 1 ? (1 - x * x) * (1 - x * x) : 0.0;
      }
    }
    if (adaptive) ChooseWidth(k, robust, fill, &fit, &weight_sq, &chosen[k]);
    for (int f = 0; f < F; ++f) {
      if (visible(f, k)) {
        if (robust[f] > 0) kept_sq[k] += weight_sq[f], ++kept_n[k];
        if (options.robust_iterations > 0 && robust[f] == 0) ++replaced[k];
        change2[k] += (fit.row(f) - raw.block<1, 3>(f, 3 * k)).squaredNorm();
        coords[k] += 3;
        xyz->block<1, 3>(f, 3 * k) = fit.row(f);
      } else if (fill[f] && fit.row(f).allFinite()) {
        // Visible only now that the marker is done, so no fit read another gap frame's estimate.
        xyz->block<1, 3>(f, 3 * k) = fit.row(f);
        visible(f, k) = true;
        ++filled[k];
      }
    }
  });
  double change_sum = 0;
  long coord_sum = 0;
  for (int k = 0; k < M; ++k) {
    change_sum += change2[k];
    coord_sum += coords[k];
    stats.replaced_samples += replaced[k];
    stats.filled_samples += filled[k];
  }
  stats.change_rms_mm = coord_sum ? std::sqrt(change_sum / double(coord_sum)) : 0.0;
  double kept_sum = 0;
  long kept_count = 0;
  for (int k = 0; k < M; ++k) {
    kept_sum += kept_sq[k];
    kept_count += kept_n[k];
    if (adaptive) ++stats.adaptive_half_widths[chosen[k]];
  }
  stats.kept_noise_fraction = kept_count ? std::sqrt(kept_sum / double(kept_count)) : 1.0;
  return stats;
}

}  // namespace sinew
