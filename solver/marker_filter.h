#pragma once
// Temporal filtering of 3D marker tracks before the solve (docs/solver.md, "Marker filtering").
//
// Each marker coordinate is replaced by a robust local quadratic regression (LOWESS, Cleveland
// 1979) of its own valid samples: at frame t, the weighted least-squares quadratic in time over
// the samples within ±h frames, with tricube weights (1 − |u|³)³, u = (s − t) / (h + 1), times
// bisquare robustness weights (1 − (r / c)²)² from the previous pass's residuals r, with
// c = max(6m, robust_min_mm) (m: the marker's median residual). A sample far off its neighbours (an
// outlier, a one-frame label swap) gets robustness weight 0 and is replaced by the curve through
// the others instead of being smeared into them. Where the weights leave fewer than four samples in
// the window it widens to 2h, then 3h; a sample still short of four keeps its value. Short gaps
// (fill_gaps_frames) between valid samples are filled by the same regression; longer ones stay
// missing. Zero-phase (symmetric), so the filter adds no lag.

#include <Eigen/Core>
#include <map>

#include "core/json.h"
#include "solver/pseudo_inverse.h"  // VisibilityMask

namespace sinew {

struct MarkerFilterOptions {
  // Half-width h of the window, frames at 60 fps (scaled by fps / 60, at least 1): of the
  // robustness passes, and of the filter itself when `adaptive_width` is off. 0: no filter.
  int half_width_frames = 3;
  // Each marker's own half-width, chosen by Stein's unbiased risk estimate among keeping its
  // samples (0) and 2, 3, 4, 6, 8, 12 frames at 60 fps (scaled), at most max_half_width_frames:
  // a fast lip keeps its samples or a narrow window, a slow brow a wider one. 4: the solve smooths
  // in time itself, and wider windows' smooth bias cost it more than their lower noise gained
  // (docs/solver.md, "Marker filtering"). Off: every marker at half_width_frames.
  bool adaptive_width = true;
  int max_half_width_frames = 4;
  // Robustness passes after the first fit, and the least residual (mm) that can weigh 0: on
  // clean markers 6m is a few tenths of a millimetre, which a fast lip can miss a local
  // quadratic by (validation shot, triangulated: 0.0247 mm against 0.0241 without robustness).
  int robust_iterations = 2;
  double robust_min_mm = 1.0;
  // A sample the robustness passes weighed down gets its full weight back when one of its six
  // nearest markers misses its own curve the same way at that frame (the face moved faster than
  // the curve follows; an outlier or a swap moves one marker alone): on the ICT world's speech the
  // passes otherwise replace real samples of fast lips (docs/solver.md, "Marker filtering").
  bool coherent_robustness = true;
  // Gaps of at most this many frames at 60 fps (scaled by fps / 60) with two valid samples on
  // each side within the window are filled with the local quadratic there and become visible.
  // 0: missing samples stay missing. Longer gaps (an occlusion) are left to the pseudo-inverse's
  // prior.
  int fill_gaps_frames = 3;
  // Markers whose estimated noise (MarkerFilterStats::noise_mm) is below this are left as they
  // are: on clean markers smoothing and filling only remove real motion (the demo's tracked
  // markers, 0.007 mm: solve 0.0355 mm unfiltered, 0.0386 filtered; triangulated synthetic
  // tracks, 0.026 mm: no change either way; 0.2 mm 3D noise: 17–20% lower filtered).
  double min_noise_mm = 0.05;
  // Worker threads over markers (0: all cores). The result never depends on it.
  int threads = 0;
  void Check() const;  // Throws InputError naming the bad field.
};

struct MarkerFilterStats {
  // Marker noise σ estimated from the raw samples' second differences d = x₋ − 2x + x₊ over
  // three consecutive valid samples: 1.4826 · median|d| / √6 (white noise of σ gives var d = 6σ²;
  // the face's own acceleration at 60 fps is far smaller). Per coordinate, mm; −1 with no triple.
  double noise_mm = -1;
  // RMS of (filtered − raw) over the valid coordinates, mm.
  double change_rms_mm = 0;
  // Samples whose final robustness weight was 0 (replaced by their neighbours' curve).
  int replaced_samples = 0;
  // Samples given back their full weight because a neighbouring marker moved the same way.
  int restored_samples = 0;
  // Missing samples filled (MarkerFilterOptions::fill_gaps_frames).
  int filled_samples = 0;
  int half_width_frames = 0;  // the robustness passes' half-width, after scaling by the frame rate
  // adaptive_width: how many markers got each half-width (frames, scaled; 0: samples kept).
  std::map<int, int> adaptive_half_widths;
  // The share of white noise's standard deviation the filter keeps, sqrt of the mean over the
  // filtered samples of Σ_s L_ts² (L the filter's weights; 1 where samples are kept).
  double kept_noise_fraction = 1.0;
  Json ToJson() const;  // solve_report.json's summary.marker_filter
};

// Noise estimate alone (MarkerFilterStats::noise_mm) of F × 3M samples with an F × M mask.
double EstimateMarkerNoise(const Eigen::MatrixXd& xyz, const VisibilityMask& visible);

// Filters xyz (F × 3M, mm) in place; filled gap samples are set and marked in `visible`, the
// entries of other invisible samples are left as they are.
MarkerFilterStats FilterMarkerTracks(const MarkerFilterOptions& options,
                                     double fps,
                                     VisibilityMask* visible,
                                     Eigen::MatrixXd* xyz);

}  // namespace sinew
