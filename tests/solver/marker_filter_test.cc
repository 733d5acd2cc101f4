#include "solver/marker_filter.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"
#include "core/random.h"

namespace sinew {
namespace {

// F frames of M markers moving on smooth curves (a few Hz at 60 fps, millimetres).
Eigen::MatrixXd SmoothTracks(int F, int M) {
  Eigen::MatrixXd xyz(F, 3 * M);
  for (int f = 0; f < F; ++f)
    for (int k = 0; k < M; ++k)
      for (int i = 0; i < 3; ++i) {
        const double t = f / 60.0;
        xyz(f, 3 * k + i) = 10 * k + 2.0 * std::sin(2 * M_PI * (1.0 + 0.3 * i) * t + k) + 0.5 * i;
      }
  return xyz;
}

double Rms(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const VisibilityMask& visible) {
  double s = 0;
  long n = 0;
  for (int f = 0; f < visible.rows(); ++f)
    for (int k = 0; k < visible.cols(); ++k)
      if (visible(f, k)) {
        s += (a.block<1, 3>(f, 3 * k) - b.block<1, 3>(f, 3 * k)).squaredNorm();
        n += 3;
      }
  return std::sqrt(s / double(n));
}

TEST(MarkerFilterTest, QuadraticTracksPassUnchanged) {
  const int F = 50, M = 3;
  Eigen::MatrixXd xyz(F, 3 * M);
  for (int f = 0; f < F; ++f)
    for (int c = 0; c < 3 * M; ++c) xyz(f, c) = 1.0 + 0.2 * c * f - 0.01 * f * f;
  VisibilityMask visible = VisibilityMask::Constant(F, M, true);
  Eigen::MatrixXd filtered = xyz;
  MarkerFilterOptions always;
  always.min_noise_mm = 0;  // exact data: filtered all the same
  const MarkerFilterStats s = FilterMarkerTracks(always, 60.0, &visible, &filtered);
  EXPECT_LT((filtered - xyz).cwiseAbs().maxCoeff(),
            1e-9);  // a local quadratic reproduces a quadratic
  EXPECT_EQ(s.half_width_frames, 3);
  EXPECT_EQ(s.replaced_samples, 0);
}

TEST(MarkerFilterTest, RemovesWhiteNoiseAndEstimatesIt) {
  const int F = 600, M = 20;
  const Eigen::MatrixXd truth = SmoothTracks(F, M);
  Random rng(3);
  Eigen::MatrixXd noisy = truth;
  for (int f = 0; f < F; ++f)
    for (int c = 0; c < 3 * M; ++c) noisy(f, c) += 0.2 * rng.Normal();
  VisibilityMask visible = VisibilityMask::Constant(F, M, true);
  for (int f = 0; f < F; ++f)
    for (int k = 0; k < M; ++k)
      if (rng.Bernoulli(0.1)) visible(f, k) = false;
  EXPECT_NEAR(EstimateMarkerNoise(noisy, visible), 0.2, 0.02);
  const VisibilityMask observed = visible;
  // Mark every gap of up to 3 frames with valid samples on both sides: the filter fills those.
  VisibilityMask short_gap = VisibilityMask::Constant(F, M, false);
  for (int k = 0; k < M; ++k)
    for (int f = 0; f < F;) {
      if (observed(f, k)) {
        ++f;
        continue;
      }
      int end = f;
      while (end < F && !observed(end, k)) ++end;
      if (f > 0 && end < F && end - f <= 3)
        for (int g = f; g < end; ++g) short_gap(g, k) = true;
      f = end;
    }
  Eigen::MatrixXd filtered = noisy;
  const MarkerFilterStats s = FilterMarkerTracks({}, 60.0, &visible, &filtered);
  EXPECT_NEAR(s.noise_mm, 0.2, 0.02);
  const double before = Rms(noisy, truth, observed), after = Rms(filtered, truth, observed);
  EXPECT_NEAR(before, 0.2, 0.01);
  // A 7-sample tricube local quadratic keeps about 0.6 of white noise's standard deviation.
  EXPECT_LT(after, 0.7 * before) << "filter leaves " << after << " mm of " << before;
  EXPECT_NEAR(s.change_rms_mm, std::sqrt(before * before - after * after), 0.03);
  // Short gaps are filled close to the truth (about as close as the filtered samples) and become
  // visible; a gap frame that two samples on each side do not reach stays missing, untouched.
  int filled = 0;
  for (int f = 0; f < F; ++f)
    for (int k = 0; k < M; ++k) {
      if (observed(f, k)) continue;
      if (visible(f, k)) {
        ++filled;
        EXPECT_TRUE(short_gap(f, k)) << f << " " << k;
        EXPECT_LT((filtered.block<1, 3>(f, 3 * k) - truth.block<1, 3>(f, 3 * k)).norm(), 1.0)
            << f << " " << k;
      } else {
        EXPECT_TRUE((filtered.block<1, 3>(f, 3 * k) == noisy.block<1, 3>(f, 3 * k)));
      }
    }
  EXPECT_EQ(filled, s.filled_samples);
  EXPECT_GT(filled, int(0.95 * short_gap.count()));
  VisibilityMask filled_mask = visible && !observed;
  EXPECT_LT(Rms(filtered, truth, filled_mask), 1.5 * after);
}

TEST(MarkerFilterTest, OutliersAreReplacedNotSmeared) {
  const int F = 120, M = 4;
  const Eigen::MatrixXd truth = SmoothTracks(F, M);
  Eigen::MatrixXd xyz = truth;
  Random rng(5);
  for (int f = 0; f < F; ++f)
    for (int c = 0; c < 3 * M; ++c) xyz(f, c) += 0.05 * rng.Normal();
  xyz(40, 3) += 8.0;  // marker 1, one frame 8 mm off
  VisibilityMask visible = VisibilityMask::Constant(F, M, true);
  Eigen::MatrixXd robust = xyz, plain = xyz;
  MarkerFilterOptions always;
  always.min_noise_mm = 0;  // 0.05 mm noise: at the default gate
  const MarkerFilterStats s = FilterMarkerTracks(always, 60.0, &visible, &robust);
  MarkerFilterOptions no_robustness = always;
  no_robustness.robust_iterations = 0;
  no_robustness.adaptive_width = false;  // (the adaptive width would keep this marker's samples)
  FilterMarkerTracks(no_robustness, 60.0, &visible, &plain);
  EXPECT_GE(s.replaced_samples, 1);
  EXPECT_LT(std::abs(robust(40, 3) - truth(40, 3)), 0.1);  // the outlier is put back on the curve
  for (int f = 37; f <= 43; ++f) EXPECT_LT(std::abs(robust(f, 3) - truth(f, 3)), 0.1) << f;
  EXPECT_GT(std::abs(plain(41, 3) - truth(41, 3)), 1.0);  // without robustness it spreads
}

// Each marker's width from its own samples (MarkerFilterOptions::adaptive_width): a marker that
// moves faster than a ±3-frame quadratic can follow keeps its samples or a narrow window, a slow
// one gets a wider window than the fixed filter's, and each ends closer to the truth than the
// fixed filter leaves it.
TEST(MarkerFilterTest, AdaptiveWidthFollowsFastMarkersAndSmoothsSlowOnes) {
  const int F = 400, M = 8;
  Eigen::MatrixXd truth(F, 3 * M);
  for (int f = 0; f < F; ++f)
    for (int k = 0; k < M; ++k)
      for (int i = 0; i < 3; ++i) {
        // Markers 0–3 a slow brow (0.5 Hz), 4–7 a fast lip (8 Hz, 3 mm: 7.5 frames a cycle).
        const double t = f / 60.0, hz = k < 4 ? 0.5 : 8.0, mm = k < 4 ? 2.0 : 3.0;
        truth(f, 3 * k + i) = 10 * k + mm * std::sin(2 * M_PI * hz * t + k + i);
      }
  Random rng(11);
  Eigen::MatrixXd noisy = truth;
  for (int f = 0; f < F; ++f)
    for (int c = 0; c < 3 * M; ++c) noisy(f, c) += 0.2 * rng.Normal();
  const VisibilityMask all = VisibilityMask::Constant(F, M, true);
  VisibilityMask visible = all;
  Eigen::MatrixXd adaptive = noisy, fixed = noisy;
  const MarkerFilterStats s = FilterMarkerTracks({}, 60.0, &visible, &adaptive);
  MarkerFilterOptions fixed_options;
  fixed_options.adaptive_width = false;
  const MarkerFilterStats sf = FilterMarkerTracks(fixed_options, 60.0, &visible, &fixed);
  EXPECT_TRUE(sf.adaptive_half_widths.empty());
  // Four markers wide (4, the default most), four at most 2.
  int wide = 0, narrow = 0;
  for (const auto& [h, n] : s.adaptive_half_widths) {
    if (h >= 4) wide += n;
    if (h <= 2) narrow += n;
  }
  EXPECT_EQ(wide, 4) << s.ToJson().dump();
  EXPECT_EQ(narrow, 4) << s.ToJson().dump();
  VisibilityMask slow = VisibilityMask::Constant(F, M, false), fast = slow;
  slow.leftCols(4).setConstant(true);
  fast.rightCols(4).setConstant(true);
  const double raw_fast = Rms(noisy, truth, fast);
  EXPECT_LT(Rms(adaptive, truth, slow), Rms(fixed, truth, slow));
  EXPECT_LT(Rms(adaptive, truth, fast), Rms(fixed, truth, fast));
  EXPECT_GT(Rms(fixed, truth, fast), raw_fast);  // the fixed window cuts the lip's peaks
  EXPECT_LT(Rms(adaptive, truth, fast), 1.02 * raw_fast);
  // The kept share of the noise: below 1 (some markers smoothed), above the widest window's.
  EXPECT_GT(s.kept_noise_fraction, 0.3);
  EXPECT_LT(s.kept_noise_fraction, 1.0);
  EXPECT_EQ(sf.kept_noise_fraction, sf.kept_noise_fraction);  // finite for the fixed filter too
  EXPECT_LT(sf.kept_noise_fraction, 0.7);
}

// Fast events that move neighbouring markers together (a lip opening and closing within two
// frames) are motion, not outliers: their samples keep their weight (coherent_robustness), so
// the lip's width is chosen on them and its track keeps them. An outlier on one marker alone is
// still replaced.
TEST(MarkerFilterTest, NeighboursMovingTogetherAreNotOutliers) {
  const int F = 120, M = 8;
  Eigen::MatrixXd truth(F, 3 * M);
  for (int f = 0; f < F; ++f)
    for (int k = 0; k < M; ++k) {
      // Markers 0–3 a lip 2 mm apart, 4–7 a cheek 20 mm away; the lip moves 6 mm every 15
      // frames, each time within two, which a ±3-frame quadratic misses by more than 1 mm.
      double lip = 0;
      for (int e = 15; e < F; e += 15) lip += ((e / 15) % 2 ? -6.0 : 6.0) / (1.0 + std::exp(-(f - e) / 0.35));
      truth.block<1, 3>(f, 3 * k) = Eigen::RowVector3d(2.0 * k + (k >= 4 ? 20.0 : 0.0), 0.1 * f, k < 4 ? lip : 0.0);
    }
  Random rng(21);
  Eigen::MatrixXd noisy = truth;
  for (int f = 0; f < F; ++f)
    for (int c = 0; c < 3 * M; ++c) noisy(f, c) += 0.05 * rng.Normal();
  noisy(30, 3 * 6 + 2) += 6.0;  // one cheek marker, one frame 6 mm off
  VisibilityMask visible = VisibilityMask::Constant(F, M, true);
  MarkerFilterOptions on;
  on.min_noise_mm = 0;  // 0.05 mm noise: at the default gate
  MarkerFilterOptions off = on;
  off.coherent_robustness = false;
  Eigen::MatrixXd with = noisy, without = noisy;
  const MarkerFilterStats s = FilterMarkerTracks(on, 60.0, &visible, &with);
  const MarkerFilterStats s_off = FilterMarkerTracks(off, 60.0, &visible, &without);
  EXPECT_GT(s.restored_samples, 0);
  EXPECT_EQ(s_off.restored_samples, 0);
  EXPECT_LT(s.replaced_samples, s_off.replaced_samples);
  VisibilityMask lip = VisibilityMask::Constant(F, M, false);
  lip.leftCols(4).setConstant(true);
  const double raw = Rms(noisy, truth, lip);
  EXPECT_LT(Rms(with, truth, lip), 1.5 * raw) << "the lip keeps its motion";
  EXPECT_GT(Rms(without, truth, lip), 1.5 * Rms(with, truth, lip))
      << "without its neighbours the passes cut it";
  for (const Eigen::MatrixXd* out : {&with, &without})  // the outlier is put back on the curve
    EXPECT_LT(std::abs((*out)(30, 3 * 6 + 2) - truth(30, 3 * 6 + 2)), 0.2);
}

TEST(MarkerFilterTest, ResultDoesNotDependOnThreads) {
  const int F = 200, M = 30;
  Eigen::MatrixXd xyz = SmoothTracks(F, M);
  Random rng(8);
  VisibilityMask visible = VisibilityMask::Constant(F, M, true);
  for (int f = 0; f < F; ++f)
    for (int k = 0; k < M; ++k) {
      for (int i = 0; i < 3; ++i) xyz(f, 3 * k + i) += 0.2 * rng.Normal();
      if (rng.Bernoulli(0.15)) visible(f, k) = false;
      if (rng.Bernoulli(0.02)) xyz(f, 3 * k) += 5.0;
    }
  MarkerFilterOptions one, three;
  one.threads = 1;
  three.threads = 3;
  Eigen::MatrixXd a = xyz, b = xyz;
  VisibilityMask va = visible, vb = visible;
  const MarkerFilterStats sa = FilterMarkerTracks(one, 60.0, &va, &a);
  const MarkerFilterStats sb = FilterMarkerTracks(three, 60.0, &vb, &b);
  EXPECT_TRUE((va == vb).all());
  for (int f = 0; f < F; ++f)
    for (int k = 0; k < M; ++k) {
      if (!va(f, k)) continue;
      EXPECT_TRUE((a.block<1, 3>(f, 3 * k) == b.block<1, 3>(f, 3 * k))) << f << " " << k;
    }
  EXPECT_EQ(sa.change_rms_mm, sb.change_rms_mm);
  EXPECT_EQ(sa.replaced_samples, sb.replaced_samples);
  EXPECT_EQ(sa.filled_samples, sb.filled_samples);
  EXPECT_GT(sa.replaced_samples, 0);
  EXPECT_GT(sa.filled_samples, 0);
}

TEST(MarkerFilterTest, HalfWidthScalesWithFrameRateAndZeroIsOff) {
  const int F = 40, M = 2;
  const Eigen::MatrixXd xyz = SmoothTracks(F, M) + 0.1 * Eigen::MatrixXd::Ones(F, 3 * M);
  VisibilityMask visible = VisibilityMask::Constant(F, M, true);
  Eigen::MatrixXd a = xyz;
  MarkerFilterOptions always;
  always.min_noise_mm = 0;
  EXPECT_EQ(FilterMarkerTracks(always, 120.0, &visible, &a).half_width_frames, 6);
  EXPECT_EQ(FilterMarkerTracks(always, 24.0, &visible, &a).half_width_frames, 1);
  // Clean markers (noise below min_noise_mm, 0.05 mm by default) are left as they are.
  Eigen::MatrixXd clean = xyz;
  const MarkerFilterStats cs = FilterMarkerTracks({}, 60.0, &visible, &clean);
  EXPECT_LT(cs.noise_mm, 0.05);
  EXPECT_EQ(cs.half_width_frames, 0);
  EXPECT_EQ(clean, xyz);
  MarkerFilterOptions off;
  off.half_width_frames = 0;
  Eigen::MatrixXd b = xyz;
  visible(10, 1) = false;  // off: not filled either
  const MarkerFilterStats s = FilterMarkerTracks(off, 60.0, &visible, &b);
  EXPECT_FALSE(visible(10, 1));
  EXPECT_EQ(s.filled_samples, 0);
  EXPECT_EQ(b, xyz);
  EXPECT_EQ(s.half_width_frames, 0);
  EXPECT_GE(s.noise_mm, 0);  // still estimated
}

TEST(MarkerFilterTest, BadOptionsAndSizesAreInputErrors) {
  Eigen::MatrixXd xyz = Eigen::MatrixXd::Zero(10, 6);
  VisibilityMask visible = VisibilityMask::Constant(10, 2, true);
  for (const char* field : {"half_width_frames", "robust_iterations", "robust_min_mm",
                            "fill_gaps_frames", "min_noise_mm"}) {
    MarkerFilterOptions o;
    if (std::string(field) == "half_width_frames") o.half_width_frames = -1;
    if (std::string(field) == "robust_iterations") o.robust_iterations = -1;
    if (std::string(field) == "robust_min_mm") o.robust_min_mm = 0;
    if (std::string(field) == "fill_gaps_frames") o.fill_gaps_frames = -2;
    if (std::string(field) == "min_noise_mm") o.min_noise_mm = -1;
    try {
      FilterMarkerTracks(o, 60.0, &visible, &xyz);
      ADD_FAILURE() << "expected InputError for " << field;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  }
  Eigen::MatrixXd wrong = Eigen::MatrixXd::Zero(10, 5);
  EXPECT_THROW(FilterMarkerTracks({}, 60.0, &visible, &wrong), InputError);
  // Too few samples in any window: nothing changes.
  VisibilityMask sparse = VisibilityMask::Constant(3, 2, true);
  Eigen::MatrixXd short_track = Eigen::MatrixXd::Random(3, 6);
  const Eigen::MatrixXd before = short_track;
  FilterMarkerTracks({}, 60.0, &sparse, &short_track);
  EXPECT_EQ(short_track, before);
}

}  // namespace
}  // namespace sinew
