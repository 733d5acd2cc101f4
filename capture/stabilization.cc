#include "capture/stabilization.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <set>

#include "core/json.h"
#include "core/parallel.h"

namespace sinew {

std::string ToString(RobustLoss loss) {
  switch (loss) {
    case RobustLoss::kNone:
      return "none";
    case RobustLoss::kHuber:
      return "huber";
    case RobustLoss::kTukey:
      return "tukey";
  }
  return "unknown";
}

RobustLoss RobustLossFromString(const std::string& name) {
  for (RobustLoss loss : {RobustLoss::kNone, RobustLoss::kHuber, RobustLoss::kTukey}) {
    if (ToString(loss) == name) return loss;
  }
  SINEW_THROW_INPUT() << "unknown robust loss '" << name << "' (expected none, huber or tukey)";
}

void StabilizationOptions::Check() const {
  const auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  const char* kPrefix = "StabilizationOptions.";
  if (loss != RobustLoss::kNone && loss != RobustLoss::kHuber && loss != RobustLoss::kTukey) {
    SINEW_THROW_INPUT() << kPrefix << "loss: expected none, huber or tukey";
  }
  if (!positive(huber_k)) {
    SINEW_THROW_INPUT() << kPrefix << "huber_k: expected a positive number, got " << huber_k;
  }
  if (!positive(tukey_c)) {
    SINEW_THROW_INPUT() << kPrefix << "tukey_c: expected a positive number, got " << tukey_c;
  }
  if (!positive(min_scale_mm)) {
    SINEW_THROW_INPUT() << kPrefix << "min_scale_mm: expected a positive number, got "
                        << min_scale_mm;
  }
  if (max_iterations < 1) {
    SINEW_THROW_INPUT() << kPrefix << "max_iterations: expected at least 1, got " << max_iterations;
  }
  if (!(std::isfinite(tolerance_mm) && tolerance_mm >= 0)) {
    SINEW_THROW_INPUT() << kPrefix << "tolerance_mm: expected a non-negative number, got "
                        << tolerance_mm;
  }
  if (min_markers < 3) {
    SINEW_THROW_INPUT() << kPrefix << "min_markers: expected at least 3, got " << min_markers;
  }
  if (smoothing_frames < 0) {
    SINEW_THROW_INPUT() << kPrefix << "smoothing_frames: expected >= 0 (0 = off), got "
                        << smoothing_frames;
  }
  if (threads < 0) {
    SINEW_THROW_INPUT() << kPrefix << "threads: expected >= 0 (0 = all cores), got " << threads;
  }
}

Rigid3d WeightedKabsch(const Eigen::MatrixX3d& from,
                       const Eigen::MatrixX3d& to,
                       const Eigen::VectorXd& weights) {
  SINEW_CHECK_EQ(from.rows(), to.rows());
  SINEW_CHECK_EQ(from.rows(), weights.size());
  SINEW_CHECK(weights.allFinite() && weights.minCoeff() >= 0) << "weights must be >= 0";
  const double total = weights.sum();
  SINEW_CHECK_GT(total, 0.0);
  const Eigen::RowVector3d from_mean = (weights.transpose() * from) / total;
  const Eigen::RowVector3d to_mean = (weights.transpose() * to) / total;
  const Eigen::MatrixX3d from_c = from.rowwise() - from_mean;
  const Eigen::MatrixX3d to_c = to.rowwise() - to_mean;
  // Cross-covariance sum_i w_i (to_i - to_mean)(from_i - from_mean)^T = U S V^T; R = U D V^T.
  const Eigen::Matrix3d H = to_c.transpose() * weights.asDiagonal() * from_c;
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) D(2, 2) = -1;
  const Eigen::Matrix3d R = svd.matrixU() * D * svd.matrixV().transpose();
  return Rigid3d(R, to_mean.transpose() - R * from_mean.transpose());
}

namespace {

Eigen::Matrix3d Hat(const Eigen::Vector3d& w) {
  Eigen::Matrix3d K;
  K << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  return K;
}

// Left Jacobian of SO(3): t = V rho in the se(3) exponential.
Eigen::Matrix3d Se3V(const Eigen::Vector3d& w) {
  const double theta2 = w.squaredNorm();
  const Eigen::Matrix3d K = Hat(w);
  double a, b;  // (1 - cos) / theta^2, (theta - sin) / theta^3
  if (theta2 < 1e-8) {
    a = 0.5 - theta2 / 24.0;
    b = 1.0 / 6.0 - theta2 / 120.0;
  } else {
    const double theta = std::sqrt(theta2);
    a = (1 - std::cos(theta)) / theta2;
    b = (theta - std::sin(theta)) / (theta2 * theta);
  }
  return Eigen::Matrix3d::Identity() + a * K + b * K * K;
}

}  // namespace

Eigen::Matrix<double, 6, 1> Se3Log(const Rigid3d& transform) {
  const Eigen::Vector3d w = RotationToAxisAngle(transform.rotation);
  Eigen::Matrix<double, 6, 1> twist;
  twist.head<3>() = w;
  twist.tail<3>() = Se3V(w).partialPivLu().solve(transform.translation);
  return twist;
}

Rigid3d Se3Exp(const Eigen::Matrix<double, 6, 1>& twist) {
  const Eigen::Vector3d w = twist.head<3>();
  return Rigid3d(AxisAngleToRotation<double>(w), Se3V(w) * twist.tail<3>());
}

namespace {

double Median(std::vector<double> v) {
  SINEW_CHECK(!v.empty());
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  double m = v[mid];
  if (v.size() % 2 == 0) m = 0.5 * (m + *std::max_element(v.begin(), v.begin() + mid));
  return m;
}

Eigen::VectorXd Residuals(const Rigid3d& T,
                          const Eigen::MatrixX3d& from,
                          const Eigen::MatrixX3d& to) {
  return (T.Apply(from) - to).rowwise().norm();
}

// Largest displacement of the markers between two transforms, mm.
double Change(const Rigid3d& a, const Rigid3d& b, const Eigen::MatrixX3d& from) {
  return (a.Apply(from) - b.Apply(from)).rowwise().norm().maxCoeff();
}

struct FrameFit {
  bool valid = false;
  Rigid3d head_from_rig;
  Eigen::VectorXd weights;
};

// Robust Kabsch of one frame: `from` valid stable markers in rig space, `to` their neutral.
FrameFit FitFrame(const StabilizationOptions& options,
                  const Eigen::MatrixX3d& from,
                  const Eigen::MatrixX3d& to) {
  FrameFit fit;
  const int n = int(from.rows());
  if (n < options.min_markers) return fit;
  // Degenerate (collinear or coincident) markers leave the rotation undetermined.
  const Eigen::MatrixX3d centred = from.rowwise() - from.colwise().mean();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> scatter(centred.transpose() * centred);
  const Eigen::Vector3d eig = scatter.eigenvalues();  // ascending
  if (!(eig[1] > 1e-10 * eig[2] && eig[1] > 1e-12)) return fit;

  Eigen::VectorXd w = Eigen::VectorXd::Ones(n);
  Rigid3d T = WeightedKabsch(from, to, w);
  const auto run_stage = [&](RobustLoss loss) {
    for (int it = 0; it < options.max_iterations; ++it) {
      const Eigen::VectorXd r = Residuals(T, from, to);
      const double scale = std::max(1.4826 * Median(std::vector<double>(r.data(), r.data() + n)),
                                    options.min_scale_mm);
      Eigen::VectorXd new_w(n);
      for (int i = 0; i < n; ++i) {
        if (loss == RobustLoss::kHuber) {
          const double k = options.huber_k * scale;
          new_w[i] = r[i] <= k ? 1.0 : k / r[i];
        } else {
          const double u = r[i] / (options.tukey_c * scale);
          new_w[i] = u < 1 ? (1 - u * u) * (1 - u * u) : 0.0;
        }
      }
      // Tukey may zero too many markers for a well-posed fit: keep the last good solution.
      if ((new_w.array() > 0).count() < options.min_markers) return;
      const Rigid3d next = WeightedKabsch(from, to, new_w);
      const double change = Change(next, T, from);
      T = next;
      w = new_w;
      if (change <= options.tolerance_mm) return;
    }
  };
  if (options.loss == RobustLoss::kHuber || options.loss == RobustLoss::kTukey) {
    run_stage(RobustLoss::kHuber);
  }
  if (options.loss == RobustLoss::kTukey) run_stage(RobustLoss::kTukey);
  fit.valid = T.rotation.allFinite() && T.translation.allFinite();
  fit.head_from_rig = T;
  fit.weights = w;
  return fit;
}

}  // namespace

StabilizationResult Stabilize(const StabilizationOptions& options,
                              const Tracks3d& markers_in_rig,
                              const std::vector<std::string>& stable_names,
                              const Eigen::MatrixX3d& stable_neutral_in_head) {
  options.Check();
  const int num_stable = int(stable_names.size());
  if (stable_neutral_in_head.rows() != num_stable) {
    SINEW_THROW_INPUT() << "Stabilize: " << num_stable << " stable marker names but "
                        << stable_neutral_in_head.rows() << " neutral positions";
  }
  if (num_stable < options.min_markers) {
    SINEW_THROW_INPUT() << "Stabilize: " << num_stable << " stable markers, need at least "
                        << options.min_markers;
  }
  if (!stable_neutral_in_head.allFinite()) {
    SINEW_THROW_INPUT() << "Stabilize: non-finite neutral stable marker positions";
  }
  std::vector<int> columns;
  std::set<std::string> seen;
  for (const std::string& name : stable_names) {
    if (!seen.insert(name).second) {
      SINEW_THROW_INPUT() << "Stabilize: stable marker '" << name << "' listed twice";
    }
    const int m = markers_in_rig.MarkerIndex(name);
    if (m < 0) {
      SINEW_THROW_INPUT() << "Stabilize: stable marker '" << name
                          << "' is not among the tracked markers";
    }
    columns.push_back(m);
  }

  const int num_frames = markers_in_rig.num_frames();
  StabilizationResult result;
  result.fps = markers_in_rig.fps;
  result.first_frame = markers_in_rig.first_frame;
  result.head_from_rig.assign(num_frames, Rigid3d());
  result.rms_mm.assign(num_frames, -1.0);

  // Per frame: the valid stable markers and their robust fit.
  struct FrameData {
    Eigen::MatrixX3d from, to;
    FrameFit fit;
  };
  std::vector<FrameData> frames(num_frames);
  ParallelFor(0, num_frames, options.threads, [&](int f) {
    FrameData& d = frames[f];
    std::vector<int> rows;
    for (int i = 0; i < num_stable; ++i) {
      if (markers_in_rig.Valid(f, columns[i]) &&
          markers_in_rig.Position(f, columns[i]).allFinite()) {
        rows.push_back(i);
      }
    }
    d.from.resize(rows.size(), 3);
    d.to.resize(rows.size(), 3);
    for (size_t k = 0; k < rows.size(); ++k) {
      d.from.row(k) = markers_in_rig.Position(f, columns[rows[k]]).transpose();
      d.to.row(k) = stable_neutral_in_head.row(rows[k]);
    }
    d.fit = FitFrame(options, d.from, d.to);
  });

  // Optional se(3) smoothing: a weighted Karcher mean over the contiguous valid neighbours.
  std::vector<Rigid3d> smoothed(num_frames);
  for (int f = 0; f < num_frames; ++f) smoothed[f] = frames[f].fit.head_from_rig;
  if (options.smoothing_frames > 1) {
    const int half = options.smoothing_frames / 2;
    const double sigma = std::max(0.25 * options.smoothing_frames, 0.5);
    ParallelFor(0, num_frames, options.threads, [&](int f) {
      if (!frames[f].fit.valid) return;
      int lo = f, hi = f;
      while (lo - 1 >= 0 && f - (lo - 1) <= half && frames[lo - 1].fit.valid) --lo;
      while (hi + 1 < num_frames && (hi + 1) - f <= half && frames[hi + 1].fit.valid) ++hi;
      Rigid3d mean = frames[f].fit.head_from_rig;
      for (int it = 0; it < 3; ++it) {
        const Rigid3d mean_inverse = mean.Inverse();
        Eigen::Matrix<double, 6, 1> sum = Eigen::Matrix<double, 6, 1>::Zero();
        double total = 0;
        for (int g = lo; g <= hi; ++g) {
          const double x = (g - f) / sigma;
          const double w = std::exp(-0.5 * x * x);
          sum += w * Se3Log(mean_inverse * frames[g].fit.head_from_rig);
          total += w;
        }
        mean = mean * Se3Exp(sum / total);
      }
      smoothed[f] = mean;
    });
  }

  result.markers_in_head.fps = markers_in_rig.fps;
  result.markers_in_head.first_frame = markers_in_rig.first_frame;
  result.markers_in_head.Resize(num_frames, markers_in_rig.markers);
  for (int f = 0; f < num_frames; ++f) {
    const FrameData& d = frames[f];
    if (!d.fit.valid) {
      ++result.frames_failed;
      continue;
    }
    const Rigid3d& T = smoothed[f];
    result.head_from_rig[f] = T;
    const Eigen::VectorXd r = Residuals(T, d.from, d.to);
    const Eigen::VectorXd& w = d.fit.weights;
    result.rms_mm[f] = std::sqrt(w.dot(r.cwiseProduct(r)) / w.sum());
    for (int m = 0; m < markers_in_rig.num_markers(); ++m) {
      if (!markers_in_rig.Valid(f, m)) continue;
      result.markers_in_head.Set(f, m, T * markers_in_rig.Position(f, m),
                                 markers_in_rig.residual(f, m));
    }
  }
  return result;
}

void WriteHeadFromRig(const std::string& path, const StabilizationResult& result) {
  const int n = result.num_frames();
  SINEW_CHECK_EQ(int(result.rms_mm.size()), n);
  if (!(std::isfinite(result.fps) && result.fps > 0)) {
    SINEW_THROW_INPUT() << path << ": cannot write fps " << result.fps << " (expected > 0)";
  }
  Json j = MakeJsonDocument(kHeadFromRigFormat, kHeadFromRigVersion);
  j["fps"] = result.fps;
  j["first_frame"] = result.first_frame;
  Json frames = Json::array();
  for (int f = 0; f < n; ++f) {
    const Rigid3d& T = result.head_from_rig[f];
    if (!T.rotation.allFinite() || !T.translation.allFinite()) {
      SINEW_THROW_INPUT() << path << ": cannot write a non-finite head_from_rig at frame "
                          << result.first_frame + f;
    }
    const bool valid = result.rms_mm[f] >= 0;
    Json frame = Json::object();
    frame["axis_angle"] = ToJson(RotationToAxisAngle(T.rotation));
    frame["translation_mm"] = ToJson(T.translation);
    frame["rms_mm"] = valid ? result.rms_mm[f] : -1.0;
    frame["valid"] = valid;
    frames.push_back(std::move(frame));
  }
  j["frames"] = std::move(frames);
  WriteJson(path, j);
}

StabilizationResult ReadHeadFromRig(const std::string& path) {
  Json j;
  try {
    j = ReadJsonFormat(path, kHeadFromRigFormat, kHeadFromRigVersion);
  } catch (const Json::exception& e) {
    SINEW_THROW_INPUT() << path << ": invalid JSON (" << e.what() << ")";
  }
  const JsonReader root(j, path);
  StabilizationResult result;
  result.fps = root.Double("fps");
  if (!(result.fps > 0)) root.Fail(path + ".fps", "a positive frame rate");
  result.first_frame = root.Int("first_frame");
  const JsonReader frames = root.At("frames");
  const size_t n = frames.Size();
  for (size_t i = 0; i < n; ++i) {
    const JsonReader fr = frames.At(i);
    if (!fr.json().is_object()) fr.Fail(fr.where(), "an object");
    const Eigen::Vector3d aa = fr.Vector3("axis_angle");
    const Eigen::Vector3d t = fr.Vector3("translation_mm");
    if (!fr.Has("valid")) SINEW_THROW_INPUT() << fr.where() << ".valid: missing field";
    const bool valid = fr.Bool("valid", false);
    double rms = fr.Double("rms_mm");
    if (valid && rms < 0)
      fr.Fail(fr.where() + ".rms_mm", "a non-negative number for a valid frame");
    if (!valid) {
      rms = -1;
      ++result.frames_failed;
    }
    result.head_from_rig.push_back(Rigid3d::FromAxisAngle(aa, t));
    result.rms_mm.push_back(rms);
  }
  result.markers_in_head.fps = result.fps;
  result.markers_in_head.first_frame = result.first_frame;
  result.markers_in_head.Resize(int(n), {});
  return result;
}

}  // namespace sinew
