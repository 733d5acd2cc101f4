#include "solver/windows.h"

#include <cmath>
#include <cstdio>
#include <set>

#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "core/rigid.h"

namespace sinew {
namespace {

constexpr char kCheckpointFormat[] = "sinew.solve_window";
constexpr int kCheckpointVersion = 1;

double SmoothStep(double u) { return u * u * (3.0 - 2.0 * u); }

void CheckWindowList(const std::vector<Window>& windows, int num_frames) {
  if (num_frames < 1) SINEW_THROW_INPUT() << "num_frames: expected >= 1, got " << num_frames;
  if (windows.empty()) SINEW_THROW_INPUT() << "windows: expected at least one window";
  for (size_t k = 0; k < windows.size(); ++k) {
    const Window& w = windows[k];
    if (w.size() < 1) {
      SINEW_THROW_INPUT() << "windows[" << k << "]: expected begin < end, got [" << w.begin << ", "
                          << w.end << ")";
    }
    if (k == 0 && w.begin != 0) {
      SINEW_THROW_INPUT() << "windows[0]: expected to start at frame 0, got " << w.begin;
    }
    if (k > 0) {
      const Window& p = windows[k - 1];
      if (w.begin <= p.begin || w.end <= p.end) {
        SINEW_THROW_INPUT() << "windows[" << k << "]: expected begin and end after windows["
                            << k - 1 << "]'s";
      }
      if (w.begin > p.end) {
        SINEW_THROW_INPUT() << "windows[" << k << "]: frames [" << p.end << ", " << w.begin
                            << ") are not covered by any window";
      }
    }
  }
  if (windows.back().end != num_frames) {
    SINEW_THROW_INPUT() << "windows: expected the last window to end at frame " << num_frames
                        << ", got " << windows.back().end;
  }
}

}  // namespace

void WindowOptions::Check() const {
  if (length < 1) SINEW_THROW_INPUT() << "WindowOptions.length: expected >= 1 frame, got " << length;
  if (overlap < 0) {
    SINEW_THROW_INPUT() << "WindowOptions.overlap: expected >= 0 frames, got " << overlap;
  }
  if (2 * overlap > length) {
    SINEW_THROW_INPUT() << "WindowOptions.overlap: expected at most half the window length ("
                        << length / 2 << " frames), got " << overlap;
  }
}

std::vector<Window> SplitIntoWindows(int num_frames, const WindowOptions& options) {
  options.Check();
  if (num_frames < 1) SINEW_THROW_INPUT() << "num_frames: expected >= 1, got " << num_frames;
  std::vector<Window> windows;
  if (num_frames <= options.length) {
    windows.push_back({0, 0, num_frames});
    return windows;
  }
  const int stride = options.length - options.overlap;  // >= overlap >= 0 and >= 1.
  for (int begin = 0;; begin += stride) {
    Window w;
    w.index = static_cast<int>(windows.size());
    w.begin = begin;
    w.end = begin + options.length;
    if (w.end >= num_frames) {
      w.end = num_frames;
      // The previous window ends at begin + overlap < F, so this one has more than `overlap`
      // frames; pull its start back if it is shorter than 2·overlap.
      if (w.size() < 2 * options.overlap) w.begin = num_frames - 2 * options.overlap;
      windows.push_back(w);
      break;
    }
    windows.push_back(w);
  }
  return windows;
}

std::vector<Eigen::VectorXd> WindowBlendWeights(const std::vector<Window>& windows,
                                                int num_frames) {
  CheckWindowList(windows, num_frames);
  const int n = static_cast<int>(windows.size());
  std::vector<Eigen::VectorXd> weights(n);
  Eigen::VectorXd total = Eigen::VectorXd::Zero(num_frames);
  for (int k = 0; k < n; ++k) {
    const Window& w = windows[k];
    weights[k] = Eigen::VectorXd::Ones(w.size());
    if (k > 0) {
      const int shared = windows[k - 1].end - w.begin;
      for (int t = w.begin; t < windows[k - 1].end; ++t) {
        weights[k][t - w.begin] *= SmoothStep((t - w.begin + 0.5) / shared);
      }
    }
    if (k + 1 < n) {
      const Window& next = windows[k + 1];
      const int shared = w.end - next.begin;
      for (int t = next.begin; t < w.end; ++t) {
        weights[k][t - w.begin] *= 1.0 - SmoothStep((t - next.begin + 0.5) / shared);
      }
    }
    total.segment(w.begin, w.size()) += weights[k];
  }
  for (int k = 0; k < n; ++k) {
    weights[k].array() /= total.segment(windows[k].begin, windows[k].size()).array();
  }
  return weights;
}

Eigen::MatrixXd BlendWindows(const std::vector<Window>& windows,
                             const std::vector<Eigen::MatrixXd>& values,
                             int num_frames,
                             const std::vector<int>& rotation_columns) {
  CheckWindowList(windows, num_frames);
  if (values.size() != windows.size()) {
    SINEW_THROW_INPUT() << "values: expected one matrix per window (" << windows.size()
                        << "), got " << values.size();
  }
  const int channels = static_cast<int>(values[0].cols());
  for (size_t k = 0; k < values.size(); ++k) {
    if (values[k].rows() != windows[k].size() || values[k].cols() != channels) {
      SINEW_THROW_INPUT() << "values[" << k << "]: expected " << windows[k].size() << " × "
                          << channels << ", got " << values[k].rows() << " × " << values[k].cols();
    }
    if (!values[k].allFinite()) SINEW_THROW_INPUT() << "values[" << k << "]: expected finite values";
  }
  std::vector<bool> is_rotation(channels, false);
  for (size_t i = 0; i < rotation_columns.size(); ++i) {
    const int j = rotation_columns[i];
    if (j < 0 || j + 3 > channels) {
      SINEW_THROW_INPUT() << "rotation_columns[" << i << "]: expected a column in [0, "
                          << channels - 2 << "), got " << j;
    }
    for (int d = 0; d < 3; ++d) {
      if (is_rotation[j + d]) {
        SINEW_THROW_INPUT() << "rotation_columns[" << i << "]: overlaps another rotation";
      }
      is_rotation[j + d] = true;
    }
  }

  const std::vector<Eigen::VectorXd> weights = WindowBlendWeights(windows, num_frames);
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(num_frames, channels);
  // Linear channels: weighted sums, window by window in index order (fixed summation order).
  for (size_t k = 0; k < windows.size(); ++k) {
    const Window& w = windows[k];
    for (int i = 0; i < w.size(); ++i) {
      for (int c = 0; c < channels; ++c) {
        if (!is_rotation[c]) out(w.begin + i, c) += weights[k][i] * values[k](i, c);
      }
    }
  }
  if (rotation_columns.empty()) return out;

  // Rotation channels: tangent space at the earliest covering window's rotation.
  std::vector<int> first(num_frames, -1);
  for (int k = static_cast<int>(windows.size()) - 1; k >= 0; --k) {
    for (int t = windows[k].begin; t < windows[k].end; ++t) first[t] = k;
  }
  for (const int j : rotation_columns) {
    std::vector<Eigen::Vector3d> tangent(num_frames, Eigen::Vector3d::Zero());
    std::vector<int> covering(num_frames, 0);
    for (size_t k = 0; k < windows.size(); ++k) {
      const Window& w = windows[k];
      for (int i = 0; i < w.size(); ++i) {
        const int t = w.begin + i;
        ++covering[t];
        const Window& w0 = windows[first[t]];
        const Eigen::Vector3d aa0 = values[first[t]].block<1, 3>(t - w0.begin, j).transpose();
        const Eigen::Vector3d aa = values[k].block<1, 3>(i, j).transpose();
        const Eigen::Matrix3d r0 = AxisAngleToRotation<double>(aa0);
        const Eigen::Matrix3d rk = AxisAngleToRotation<double>(aa);
        tangent[t] += weights[k][i] * RotationToAxisAngle(r0.transpose() * rk);
      }
    }
    for (int t = 0; t < num_frames; ++t) {
      const Window& w0 = windows[first[t]];
      const Eigen::Vector3d aa0 = values[first[t]].block<1, 3>(t - w0.begin, j).transpose();
      if (covering[t] == 1) {
        out.block<1, 3>(t, j) = aa0.transpose();  // Outside overlaps: the window's value as is.
      } else {
        const Eigen::Matrix3d r =
            AxisAngleToRotation<double>(aa0) * AxisAngleToRotation<double>(tangent[t]);
        out.block<1, 3>(t, j) = RotationToAxisAngle(r).transpose();
      }
    }
  }
  return out;
}

void WindowCheckpoint::Check() const {
  if (window.size() < 1) {
    SINEW_THROW_INPUT() << "window " << window.index << ": expected begin < end, got ["
                        << window.begin << ", " << window.end << ")";
  }
  if (window.index < 0 || window.begin < 0) {
    SINEW_THROW_INPUT() << "window " << window.index << ": expected a non-negative index and begin";
  }
  std::set<std::string> seen;
  for (size_t c = 0; c < channels.size(); ++c) {
    if (channels[c].empty()) SINEW_THROW_INPUT() << "channels[" << c << "]: expected a name";
    if (!seen.insert(channels[c]).second) {
      SINEW_THROW_INPUT() << "channels[" << c << "]: duplicate channel '" << channels[c] << "'";
    }
  }
  if (values.rows() != window.size() || values.cols() != static_cast<int>(channels.size())) {
    SINEW_THROW_INPUT() << "window " << window.index << " values: expected " << window.size()
                        << " × " << channels.size() << ", got " << values.rows() << " × "
                        << values.cols();
  }
  if (!values.allFinite()) {
    SINEW_THROW_INPUT() << "window " << window.index << " values: expected finite values";
  }
  if (!std::isfinite(cost) || !std::isfinite(time_s) || iterations < 0) {
    SINEW_THROW_INPUT() << "window " << window.index
                        << ": expected finite cost and time_s and iterations >= 0";
  }
}

std::string WindowCheckpointPath(const std::string& windows_dir, int index) {
  char name[32];
  std::snprintf(name, sizeof(name), "window_%03d.json", index);
  return JoinPath(windows_dir, name);
}

void WriteWindowCheckpoint(const std::string& windows_dir, const WindowCheckpoint& checkpoint) {
  checkpoint.Check();
  Json j = MakeJsonDocument(kCheckpointFormat, kCheckpointVersion);
  j["index"] = checkpoint.window.index;
  j["begin"] = checkpoint.window.begin;
  j["end"] = checkpoint.window.end;
  j["channels"] = checkpoint.channels;
  Json rows = Json::array();
  for (int i = 0; i < checkpoint.values.rows(); ++i) {
    rows.push_back(ToStdVector(checkpoint.values.row(i).transpose()));
  }
  j["values"] = std::move(rows);
  j["cost"] = checkpoint.cost;
  j["iterations"] = checkpoint.iterations;
  j["time_s"] = checkpoint.time_s;
  j["signature"] = checkpoint.signature;
  MakeDirectories(windows_dir);
  WriteJson(WindowCheckpointPath(windows_dir, checkpoint.window.index), j);
}

WindowCheckpoint ReadWindowCheckpoint(const std::string& path) {
  const Json j = ReadJsonFormat(path, kCheckpointFormat, kCheckpointVersion);
  const JsonReader r(j, path);
  WindowCheckpoint c;
  c.window.index = r.Int("index");
  c.window.begin = r.Int("begin");
  c.window.end = r.Int("end");
  if (c.window.index < 0 || c.window.begin < 0 || c.window.end <= c.window.begin) {
    r.Fail(path + ".begin", "0 <= begin < end and index >= 0");
  }
  c.channels = r.Strings("channels");
  const JsonReader values = r.At("values");
  if (static_cast<int>(values.Size()) != c.window.size()) {
    values.Fail(values.where(), std::to_string(c.window.size()) + " rows (end - begin), got " +
                                    std::to_string(values.Size()));
  }
  c.values.resize(c.window.size(), c.channels.size());
  for (int i = 0; i < c.window.size(); ++i) {
    const std::vector<double> row = values.At(i).AsDoubles(static_cast<int>(c.channels.size()));
    for (size_t k = 0; k < row.size(); ++k) c.values(i, k) = row[k];
  }
  c.cost = r.Double("cost");
  c.iterations = r.Int("iterations");
  c.time_s = r.Double("time_s");
  c.signature = r.String("signature", "");
  try {
    c.Check();
  } catch (const InputError& e) {
    SINEW_THROW_INPUT() << path << ": " << e.what();
  }
  return c;
}

const char* ToString(CheckpointState state) {
  switch (state) {
    case CheckpointState::kMissing: return "missing";
    case CheckpointState::kValid: return "valid";
    case CheckpointState::kInvalid: return "invalid";
  }
  return "unknown";
}

std::vector<CheckpointStatus> CheckWindowCheckpoints(const std::string& windows_dir,
                                                     const std::vector<Window>& windows,
                                                     const std::vector<std::string>& channels,
                                                     const std::string& signature) {
  std::vector<CheckpointStatus> status(windows.size());
  for (size_t k = 0; k < windows.size(); ++k) {
    const std::string path = WindowCheckpointPath(windows_dir, windows[k].index);
    if (!FileExists(path)) continue;
    CheckpointStatus& s = status[k];
    s.state = CheckpointState::kInvalid;
    WindowCheckpoint c;
    try {
      c = ReadWindowCheckpoint(path);
    } catch (const InputError& e) {
      s.reason = e.what();
      continue;
    }
    if (!(c.window == windows[k])) {
      s.reason = path + ": frames [" + std::to_string(c.window.begin) + ", " +
                 std::to_string(c.window.end) + ") do not match this solve's window [" +
                 std::to_string(windows[k].begin) + ", " + std::to_string(windows[k].end) + ")";
    } else if (c.channels != channels) {
      s.reason = path + ": channels differ from this solve's";
    } else if (c.signature != signature) {
      s.reason = path + ": signature '" + c.signature + "' differs from this solve's '" +
                 signature + "' (puppet, shot or options changed)";
    } else {
      s.state = CheckpointState::kValid;
    }
  }
  return status;
}

std::vector<int> WindowsToSolve(const std::vector<CheckpointStatus>& status, bool resume) {
  std::vector<int> todo;
  for (size_t k = 0; k < status.size(); ++k) {
    if (!resume || status[k].state != CheckpointState::kValid) todo.push_back(static_cast<int>(k));
  }
  return todo;
}

}  // namespace sinew
