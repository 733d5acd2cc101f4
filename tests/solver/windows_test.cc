#include "solver/windows.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "core/random.h"
#include "core/rigid.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

// Slices a full F × C track into per-window blocks.
std::vector<Eigen::MatrixXd> Slice(const Eigen::MatrixXd& track, const std::vector<Window>& windows) {
  std::vector<Eigen::MatrixXd> out;
  for (const Window& w : windows) out.push_back(track.middleRows(w.begin, w.size()));
  return out;
}

TEST(Windows, Nominal) {
  const std::vector<Window> w = SplitIntoWindows(1000, WindowOptions());
  // Defaults 240 / 24: starts every 216 frames; the last ends at 1000.
  ASSERT_EQ(w.size(), 5u);
  EXPECT_EQ(w[0], (Window{0, 0, 240}));
  EXPECT_EQ(w[1], (Window{1, 216, 456}));
  EXPECT_EQ(w[3], (Window{3, 648, 888}));
  EXPECT_EQ(w[4], (Window{4, 864, 1000}));
  const std::vector<Window> one = SplitIntoWindows(240, WindowOptions());
  ASSERT_EQ(one.size(), 1u);
  EXPECT_EQ(one[0], (Window{0, 0, 240}));
}

TEST(Windows, CoverageAndOverlapInvariants) {
  for (int length : {1, 2, 5, 10, 48, 240}) {
    for (int overlap : {0, 1, 2, 5, 24, 120}) {
      if (2 * overlap > length) continue;
      WindowOptions options;
      options.length = length;
      options.overlap = overlap;
      for (int frames = 1; frames < 700; frames += (frames < 60 ? 1 : 37)) {
        SCOPED_TRACE(::testing::Message() << "F=" << frames << " L=" << length << " O=" << overlap);
        const std::vector<Window> w = SplitIntoWindows(frames, options);
        ASSERT_FALSE(w.empty());
        EXPECT_EQ(w.front().begin, 0);
        EXPECT_EQ(w.back().end, frames);
        std::vector<int> cover(frames, 0);
        for (size_t k = 0; k < w.size(); ++k) {
          EXPECT_EQ(w[k].index, static_cast<int>(k));
          EXPECT_GE(w[k].size(), std::min(frames, 2 * overlap));
          EXPECT_LE(w[k].size(), length);
          for (int t = w[k].begin; t < w[k].end; ++t) ++cover[t];
          if (k > 0) {
            EXPECT_GT(w[k].begin, w[k - 1].begin);
            EXPECT_GT(w[k].end, w[k - 1].end);
            EXPECT_GE(w[k - 1].end - w[k].begin, overlap);
          }
        }
        for (int t = 0; t < frames; ++t) ASSERT_GE(cover[t], 1) << "frame " << t;
        // Weights are positive and sum to one at every frame.
        const std::vector<Eigen::VectorXd> weights = WindowBlendWeights(w, frames);
        Eigen::VectorXd total = Eigen::VectorXd::Zero(frames);
        for (size_t k = 0; k < w.size(); ++k) {
          EXPECT_GT(weights[k].minCoeff(), 0.0);
          total.segment(w[k].begin, w[k].size()) += weights[k];
        }
        EXPECT_LT((total.array() - 1.0).abs().maxCoeff(), 1e-12);
      }
    }
  }
}

TEST(Windows, BlendOfIdenticalWindowsIsIdentity) {
  WindowOptions options;
  options.length = 50;
  options.overlap = 12;
  const int frames = 173;
  Random rng(1);
  Eigen::MatrixXd track(frames, 7);
  for (int i = 0; i < track.size(); ++i) track.data()[i] = rng.Uniform(-1, 1);
  // Columns 4..6 are an axis-angle rotation (norm < π).
  for (int t = 0; t < frames; ++t) track.block<1, 3>(t, 4) *= 0.9;
  const std::vector<Window> w = SplitIntoWindows(frames, options);
  const Eigen::MatrixXd blended = BlendWindows(w, Slice(track, w), frames, {4});
  EXPECT_LT((blended - track).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Windows, ConstantOffsetWindowsBlendContinuously) {
  WindowOptions options;
  options.length = 60;
  options.overlap = 20;
  const int frames = 200;
  const std::vector<Window> w = SplitIntoWindows(frames, options);
  ASSERT_GE(w.size(), 3u);
  // A smooth base track plus a per-window constant offset (as independent solves would disagree).
  Eigen::MatrixXd base(frames, 2);
  for (int t = 0; t < frames; ++t) base.row(t) << std::sin(0.05 * t), 0.01 * t;
  std::vector<Eigen::MatrixXd> values = Slice(base, w);
  std::vector<double> offset(w.size());
  for (size_t k = 0; k < w.size(); ++k) {
    offset[k] = (k % 2 == 0) ? 0.0 : 1.0;
    values[k].array() += offset[k];
  }
  const Eigen::MatrixXd blended = BlendWindows(w, values, frames);
  // The blend minus the base moves from one offset to the next over the shared frames n, never
  // faster than smoothstep's peak slope 1.5 / n per frame: no step.
  for (int c = 0; c < 2; ++c) {
    for (int t = 0; t + 1 < frames; ++t) {
      const double d = (blended(t + 1, c) - base(t + 1, c)) - (blended(t, c) - base(t, c));
      EXPECT_LE(std::abs(d), 1.5 / options.overlap + 1e-12) << "frame " << t;
    }
  }
  // Outside overlaps each window's own value is kept.
  EXPECT_NEAR(blended(0, 0), base(0, 0), 1e-15);
  EXPECT_NEAR(blended(w[1].begin + options.overlap + 1, 0) - base(w[1].begin + options.overlap + 1, 0),
              1.0, 1e-12);
  // Also for rotations: window k's rotation is R_base · R_offset(k).
  Eigen::MatrixXd rot_base(frames, 3);
  for (int t = 0; t < frames; ++t) rot_base.row(t) << 0.3 * std::sin(0.02 * t), 0.2, -0.1;
  std::vector<Eigen::MatrixXd> rot_values = Slice(rot_base, w);
  for (size_t k = 0; k < w.size(); ++k) {
    const Eigen::Matrix3d off = AxisAngleToRotation<double>(Eigen::Vector3d(0, 0.2 * offset[k], 0));
    for (int i = 0; i < w[k].size(); ++i) {
      const Eigen::Vector3d aa = rot_values[k].row(i).transpose();
      rot_values[k].row(i) = RotationToAxisAngle(AxisAngleToRotation<double>(aa) * off).transpose();
    }
  }
  const Eigen::MatrixXd rot_blended = BlendWindows(w, rot_values, frames, {0});
  for (int t = 0; t + 1 < frames; ++t) {
    const Eigen::Matrix3d a = AxisAngleToRotation<double>(Eigen::Vector3d(rot_blended.row(t).transpose()));
    const Eigen::Matrix3d b =
        AxisAngleToRotation<double>(Eigen::Vector3d(rot_blended.row(t + 1).transpose()));
    const Eigen::Matrix3d ba = AxisAngleToRotation<double>(Eigen::Vector3d(rot_base.row(t).transpose()));
    const Eigen::Matrix3d bb =
        AxisAngleToRotation<double>(Eigen::Vector3d(rot_base.row(t + 1).transpose()));
    // Relative offset rotation changes smoothly (≤ 0.2 rad · 1.5 / n per frame).
    EXPECT_LE(RotationAngleBetween(ba.transpose() * a, bb.transpose() * b),
              0.2 * 1.5 / options.overlap + 1e-9)
        << "frame " << t;
  }
}

TEST(Windows, BadInputs) {
  WindowOptions o;
  o.length = 0;
  EXPECT_THROW(o.Check(), InputError);
  o = WindowOptions();
  o.overlap = -1;
  EXPECT_THROW(o.Check(), InputError);
  o = WindowOptions();
  o.overlap = 121;
  EXPECT_THROW(SplitIntoWindows(1000, o), InputError);
  EXPECT_THROW(SplitIntoWindows(0, WindowOptions()), InputError);
  // Gaps, wrong ends and mismatched values.
  const std::vector<Window> gap = {{0, 0, 10}, {1, 12, 20}};
  EXPECT_THROW(WindowBlendWeights(gap, 20), InputError);
  const std::vector<Window> ok = {{0, 0, 10}, {1, 8, 20}};
  EXPECT_THROW(WindowBlendWeights(ok, 21), InputError);
  EXPECT_THROW(BlendWindows(ok, {Eigen::MatrixXd::Zero(10, 2)}, 20), InputError);
  EXPECT_THROW(BlendWindows(ok, {Eigen::MatrixXd::Zero(10, 2), Eigen::MatrixXd::Zero(11, 2)}, 20),
               InputError);
  Eigen::MatrixXd nan = Eigen::MatrixXd::Zero(12, 2);
  nan(3, 1) = NAN;
  EXPECT_THROW(BlendWindows(ok, {Eigen::MatrixXd::Zero(10, 2), nan}, 20), InputError);
  EXPECT_THROW(
      BlendWindows(ok, {Eigen::MatrixXd::Zero(10, 2), Eigen::MatrixXd::Zero(12, 2)}, 20, {0}),
      InputError);
}

WindowCheckpoint MakeCheckpoint(const Window& w, int channels, uint64_t seed) {
  Random rng(seed);
  WindowCheckpoint c;
  c.window = w;
  for (int i = 0; i < channels; ++i) c.channels.push_back("strain/m" + std::to_string(i));
  c.values.resize(w.size(), channels);
  for (int i = 0; i < c.values.size(); ++i) c.values.data()[i] = rng.Normal() * 1e-3;
  c.cost = 12.375;
  c.iterations = 17;
  c.time_s = 0.25;
  c.signature = "puppet:abc options:def";
  return c;
}

TEST(WindowCheckpoint, RoundTrip) {
  testing::TempDir tmp;
  const std::string dir = JoinPath(tmp.path(), "solve/windows");
  const WindowCheckpoint c = MakeCheckpoint({3, 648, 888}, 5, 2);
  WriteWindowCheckpoint(dir, c);
  EXPECT_EQ(WindowCheckpointPath(dir, 3), dir + "/window_003.json");
  const WindowCheckpoint r = ReadWindowCheckpoint(WindowCheckpointPath(dir, 3));
  EXPECT_EQ(r.window, c.window);
  EXPECT_EQ(r.channels, c.channels);
  EXPECT_EQ(r.values, c.values);  // Doubles round-trip exactly.
  EXPECT_EQ(r.cost, c.cost);
  EXPECT_EQ(r.iterations, c.iterations);
  EXPECT_EQ(r.time_s, c.time_s);
  EXPECT_EQ(r.signature, c.signature);
}

TEST(WindowCheckpoint, ResumeFindsValidWindows) {
  testing::TempDir tmp;
  const std::string dir = tmp.File("windows");
  const std::vector<Window> w = SplitIntoWindows(1000, WindowOptions());
  const std::vector<std::string> channels = MakeCheckpoint(w[0], 4, 0).channels;
  const std::string sig = "puppet:abc options:def";
  WriteWindowCheckpoint(dir, MakeCheckpoint(w[0], 4, 1));
  WriteWindowCheckpoint(dir, MakeCheckpoint(w[2], 4, 2));
  WindowCheckpoint stale = MakeCheckpoint(w[3], 4, 3);
  stale.signature = "puppet:old";
  WriteWindowCheckpoint(dir, stale);
  WindowCheckpoint other = MakeCheckpoint({4, 800, 1000}, 4, 4);  // A different split.
  WriteWindowCheckpoint(dir, other);
  const std::vector<CheckpointStatus> s = CheckWindowCheckpoints(dir, w, channels, sig);
  ASSERT_EQ(s.size(), 5u);
  EXPECT_EQ(s[0].state, CheckpointState::kValid);
  EXPECT_EQ(s[1].state, CheckpointState::kMissing);
  EXPECT_EQ(s[2].state, CheckpointState::kValid);
  EXPECT_EQ(s[3].state, CheckpointState::kInvalid);
  EXPECT_NE(s[3].reason.find("signature"), std::string::npos) << s[3].reason;
  EXPECT_EQ(s[4].state, CheckpointState::kInvalid);
  EXPECT_EQ(WindowsToSolve(s, true), (std::vector<int>{1, 3, 4}));
  EXPECT_EQ(WindowsToSolve(s, false), (std::vector<int>{0, 1, 2, 3, 4}));
  // Different channels invalidate everything.
  std::vector<std::string> fewer = channels;
  fewer.pop_back();
  for (const CheckpointStatus& st : CheckWindowCheckpoints(dir, w, fewer, sig)) {
    EXPECT_NE(st.state, CheckpointState::kValid);
  }
  EXPECT_STREQ(ToString(CheckpointState::kInvalid), "invalid");
}

TEST(WindowCheckpoint, CorruptCheckpointRejected) {
  testing::TempDir tmp;
  const std::string dir = tmp.File("windows");
  const Window w{0, 0, 20};
  const WindowCheckpoint c = MakeCheckpoint(w, 3, 5);
  WriteWindowCheckpoint(dir, c);
  const std::string path = WindowCheckpointPath(dir, 0);
  const std::string good = ReadFileToString(path);
  auto expect_rejected = [&](const std::string& text, const std::string& needle) {
    WriteFileAtomic(path, text);
    try {
      ReadWindowCheckpoint(path);
      ADD_FAILURE() << "expected InputError for: " << needle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
    const std::vector<CheckpointStatus> s = CheckWindowCheckpoints(dir, {w}, c.channels, c.signature);
    EXPECT_EQ(s[0].state, CheckpointState::kInvalid);
    EXPECT_FALSE(s[0].reason.empty());
  };
  expect_rejected(good.substr(0, good.size() / 2), "invalid JSON");  // Truncated.
  Json j = Json::parse(good);
  Json bad = j;
  bad["values"].erase(bad["values"].begin());
  expect_rejected(bad.dump(), "values");
  bad = j;
  bad["values"][3][1] = nullptr;  // A NaN written by a careless tool.
  expect_rejected(bad.dump(), "values[3][1]");
  bad = j;
  bad["values"][2].push_back(1.0);
  expect_rejected(bad.dump(), "values[2]");
  bad = j;
  bad["format"] = "sinew.curves";
  expect_rejected(bad.dump(), "format");
  bad = j;
  bad["version"] = 2;
  expect_rejected(bad.dump(), "version 2");
  bad = j;
  bad["channels"][1] = bad["channels"][0];
  expect_rejected(bad.dump(), "duplicate");
  bad = j;
  bad["end"] = 0;
  expect_rejected(bad.dump(), "begin");
  bad = j;
  bad.erase("cost");
  expect_rejected(bad.dump(), "cost");
  // Writing an inconsistent checkpoint is a bad input too.
  WindowCheckpoint wrong = c;
  wrong.values.conservativeResize(19, 3);
  EXPECT_THROW(WriteWindowCheckpoint(dir, wrong), InputError);
}

}  // namespace
}  // namespace sinew
