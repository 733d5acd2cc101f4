// Single-frame mesh fit at paper scale (issue 5, paper §7.2.3; DESIGN §8: "fit-mesh at 60 fps").
//
//   fit_mesh_bench [--vertices N] [--strains S] [--fits K] [--fit-vertices K1,K2,...]
//                  [--pose-vertices P] [--alternations A] [--window-strain-solver] [--seed S]
//                  [--strain-iterations K] [--strain-tolerance T] [--precision-mm P]
//                  [--single-precision|--double-precision] [--threads T] [--puppet DIR --shot DIR]
//
// With --puppet and --shot the fits run on a trained puppet instead, against K evenly strided
// frames of the shot's truth/meshes.npy (held-out expressions of the synthetic actor): the
// iteration counts, and so the time, depend on the puppet's values and the targets, which a
// synthetic puppet with random rig meshes does not show.
//
// The fit's cost does not depend on the values of the puppet's fields, only on their sizes, so
// the benchmark needs no trained puppet (training one at paper scale takes about 6 minutes, see
// docs/benchmarks.md) and builds a synthetic one in memory: N vertices on a curved head front
// (default 85,000), S muscles (178: 104 lower, 74 upper) with local strain-basis columns (a
// Gaussian footprint of 25 mm around a random centre on the face, so G = EᵀE is as well conditioned
// as a trained basis), trained-size autoencoders with random weights, LBS weights on jaw and eyes,
// dense pose correctives on the posed vertices and a 50-neuron jaw RBF. Targets are rig meshes M(θ,
// γ) of random (θ, γ).
//
// For each fit-vertex count it times cold fits (from the rest pose) and warm refits after a
// "drag" (a 1 mm Gaussian brush of radius 10 mm around a random face vertex, started from the
// previous fit), and prints fits per second, iterations and the face-mask error.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "core/allocator.h"
#include "core/file.h"
#include "core/parallel.h"
#include "core/random.h"
#include "model/dataset.h"
#include "model/puppet.h"
#include "solver/fit_mesh.h"

namespace sinew {
namespace {

double Seconds(std::chrono::steady_clock::time_point a) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count();
}

Puppet MakeSyntheticPuppet(int N, int S, uint64_t seed) {
  Random rng(seed);
  Puppet p;
  p.name = "synthetic";
  const int cols = std::max(2, int(std::lround(std::sqrt(N * 150.0 / 180.0))));
  const int rows = (N + cols - 1) / cols;
  p.neutral.resize(N, 3);
  for (int v = 0; v < N; ++v) {
    const double x = -75.0 + 150.0 * (v % cols) / (cols - 1);
    const double y = -100.0 + 180.0 * (v / cols) / std::max(1, rows - 1);
    p.neutral.row(v) << x, y, 90.0 - 0.006 * x * x - 0.002 * y * y;
  }
  std::vector<Eigen::Vector3i> faces;
  for (int r = 0; r + 1 < rows; ++r)
    for (int c = 0; c + 1 < cols; ++c) {
      const int i = r * cols + c;
      if (i + cols + 1 >= N) continue;
      faces.emplace_back(i, i + 1, i + cols);
      faces.emplace_back(i + 1, i + cols + 1, i + cols);
    }
  p.faces.resize(int(faces.size()), 3);
  for (size_t f = 0; f < faces.size(); ++f) p.faces.row(int(f)) = faces[f].transpose();
  for (int v = 0; v < N; ++v) {
    const double x = p.neutral(v, 0) / 70.0, y = (p.neutral(v, 1) + 10.0) / 85.0;
    if (x * x + y * y < 1.0) p.face_mask.push_back(v);
  }
  const int lower = (S * 104 + 89) / 178;
  for (int i = 0; i < S; ++i) {
    PuppetMuscle m;
    char name[32];
    std::snprintf(name, sizeof name, "muscle_%03d", i);
    m.name = name;
    m.region = i < lower ? MuscleRegion::kLower : MuscleRegion::kUpper;
    p.muscles.push_back(m);
  }
  const Eigen::Vector3d eye_l(32, 30, 70), eye_r(-32, 30, 70);
  p.joint_rest_positions = {Eigen::Vector3d::Zero(), Eigen::Vector3d(0, -20, -40), eye_l, eye_r};
  p.jaw_controls = {{"open", -0.1, 1.0}, {"lateral", -1, 1}, {"protrusion", -1, 1}};
  p.training_ranges.strain_min = Eigen::VectorXd::Constant(S, -0.3);
  p.training_ranges.strain_max = Eigen::VectorXd::Constant(S, 0.3);
  // LBS: the jaw below the mouth (smooth ramp), the eyes around their centres.
  p.lbs_weights = Eigen::MatrixXd::Zero(N, kNumJoints);
  for (int v = 0; v < N; ++v) {
    const Eigen::Vector3d x = p.neutral.row(v).transpose();
    const double t = std::clamp((-x.y() - 10.0) / 30.0, 0.0, 1.0);
    double jaw = t * t * (3 - 2 * t);
    const double el = std::exp(-((x - eye_l).head<2>().squaredNorm()) / (2 * 12.0 * 12.0));
    const double er = std::exp(-((x - eye_r).head<2>().squaredNorm()) / (2 * 12.0 * 12.0));
    const double head = std::max(0.0, 1.0 - jaw - el - er);
    Eigen::Vector4d w(head, jaw, el, er);
    p.lbs_weights.row(v) = (w / w.sum()).transpose();
  }
  p.pose_correctives = Eigen::MatrixXd::Zero(3 * N, kNumPoseFeatures);
  for (int v = 0; v < N; ++v) {
    const double posed = p.lbs_weights.row(v).tail(kNumJoints - 1).sum();
    if (posed == 0) continue;
    for (int d = 0; d < 3; ++d)
      for (int k = 0; k < kNumPoseFeatures; ++k) p.pose_correctives(3 * v + d, k) = posed * rng.Normal(0, 0.5);
  }
  // Strain basis: local footprints with a per-muscle direction and a little per-vertex variation.
  p.strain_basis.resize(3 * N, S);
  for (int i = 0; i < S; ++i) {
    const int centre = p.face_mask[rng.UniformInt(int(p.face_mask.size()))];
    const Eigen::Vector3d c = p.neutral.row(centre).transpose();
    Eigen::Vector3d dir(rng.Normal(), rng.Normal(), rng.Normal());
    dir.normalize();
    const double amplitude = rng.Uniform(5.0, 15.0);
    for (int v = 0; v < N; ++v) {
      const double a = amplitude * std::exp(-(p.neutral.row(v).transpose() - c).squaredNorm() / (2 * 25.0 * 25.0));
      for (int d = 0; d < 3; ++d) p.strain_basis(3 * v + d, i) = a * (dir[d] + 0.2 * rng.Normal());
    }
  }
  p.ae_lower = StrainAutoencoder::Initialize(AutoencoderLayout(), lower, 3, seed + 1);
  p.ae_upper = StrainAutoencoder::Initialize(AutoencoderLayout(), S - lower, 4, seed + 2);
  const int M = 50;
  Eigen::MatrixX3d centres(M, 3);
  Eigen::VectorXd sigmas(M);
  Eigen::MatrixXd weights(M, 6);
  for (int i = 0; i < M; ++i) {
    centres.row(i) << rng.Uniform(0, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1);
    sigmas[i] = rng.Uniform(0.5, 2.0);
    weights.row(i) << rng.Uniform(-0.1, 0.4), rng.Normal(0, 0.05), rng.Normal(0, 0.05), rng.Normal(0, 1),
        rng.Normal(0, 1), rng.Normal(0, 2);
  }
  p.jaw_rbf = JawRbf(centres, sigmas, weights, Eigen::Vector3d(1.1, 2, 2));
  return p;
}

PoseParameters RandomTheta(Random* rng) {
  PoseParameters t;
  t << rng->Uniform(0, 0.8), rng->Uniform(-0.5, 0.5), rng->Uniform(-0.5, 0.5), rng->Uniform(-0.3, 0.3),
      rng->Uniform(-0.2, 0.2), rng->Uniform(-0.3, 0.3), rng->Uniform(-0.2, 0.2);
  return t;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

double Mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0.0 : s / double(v.size());
}

struct Row {
  int fit_vertices = 0, pose_vertices = 0;
  double build_s = 0;
  double cold_mean_ms = 0, cold_max_ms = 0;
  double cold_ms = 0, cold_pose_ms = 0, cold_strain_ms = 0, cold_pose_iterations = 0, cold_iterations = 0, cold_rounds = 0;
  double warm_ms = 0, warm_pose_ms = 0, warm_strain_ms = 0, warm_pose_iterations = 0, warm_iterations = 0, warm_rounds = 0;
  double error_mean_mm = 0, error_max_mm = 0, warm_error_mean_mm = 0;
};

int Main(int argc, char** argv) {
  int N = 85000, S = 178, fits = 20, alternations = FitMeshOptions().alternations;
  int pose_vertices = FitMeshOptions().max_pose_vertices;
  bool window_strain_solver = false;  // --window-strain-solver: SolveStrainWindow for comparison
  uint64_t seed = 7;
  std::string puppet_dir, shot_dir;
  int strain_iterations = FitMeshOptions().strain.max_iterations;
  double strain_tolerance = FitMeshOptions().strain.function_tolerance;
  double precision_mm = FitMeshOptions().strain_precision_mm;
  // The strain step's Gauss–Newton matrix in float (fit-mesh's default) or, with
  // --double-precision, assembled in double.
  bool single_precision = FitMeshOptions().strain.single_precision_hessian;
  int hessian_interval = FitMeshOptions().strain.hessian_interval;
  int threads = FitMeshOptions().threads;
  std::vector<int> fit_counts = {1000, 2000, 4000, 8000};
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--vertices") N = std::atoi(next().c_str());
    else if (a == "--strains") S = std::atoi(next().c_str());
    else if (a == "--fits") fits = std::atoi(next().c_str());
    else if (a == "--pose-vertices") pose_vertices = std::atoi(next().c_str());
    else if (a == "--window-strain-solver") window_strain_solver = true;
    else if (a == "--alternations") alternations = std::atoi(next().c_str());
    else if (a == "--seed") seed = std::strtoull(next().c_str(), nullptr, 10);
    else if (a == "--strain-iterations") strain_iterations = std::atoi(next().c_str());
    else if (a == "--strain-tolerance") strain_tolerance = std::atof(next().c_str());
    else if (a == "--precision-mm") precision_mm = std::atof(next().c_str());
    else if (a == "--single-precision")
      single_precision = true;
    else if (a == "--double-precision")
      single_precision = false;
    else if (a == "--hessian-interval")
      hessian_interval = std::atoi(next().c_str());
    else if (a == "--threads")
      threads = std::atoi(next().c_str());
    else if (a == "--puppet") puppet_dir = next();
    else if (a == "--shot") shot_dir = next();
    else if (a == "--fit-vertices") {
      fit_counts.clear();
      const std::string list = next();
      size_t pos = 0;
      while (pos <= list.size()) {
        const size_t comma = std::min(list.find(',', pos), list.size());
        fit_counts.push_back(std::atoi(list.substr(pos, comma - pos).c_str()));
        pos = comma + 1;
      }
    } else {
      std::fprintf(
          stderr,
          "usage: fit_mesh_bench [--vertices N] [--strains S] [--fits K] [--fit-vertices "
          "K1,K2,...] [--pose-vertices P] [--alternations A] [--window-strain-solver] [--seed S] "
          "[--strain-iterations K] [--strain-tolerance T] [--precision-mm P] "
          "[--single-precision|--double-precision] [--threads T] [--puppet DIR --shot DIR]\n");
      return 2;
    }
  }
  if (N < 100 || S < 2 || fits < 1) {
    std::fprintf(stderr, "fit_mesh_bench: need --vertices >= 100, --strains >= 2, --fits >= 1\n");
    return 2;
  }
  if (puppet_dir.empty() != shot_dir.empty()) {
    std::fprintf(stderr, "fit_mesh_bench: --puppet and --shot go together\n");
    return 2;
  }
  const bool trained = !puppet_dir.empty();
  auto t0 = std::chrono::steady_clock::now();
  const Puppet puppet = trained ? ReadPuppet(puppet_dir) : MakeSyntheticPuppet(N, S, seed);
  N = puppet.num_vertices();
  S = puppet.num_strains();
  std::fprintf(stderr, "%s puppet: %d vertices, %d strains, face mask %zu, %s in %.1f s\n",
               trained ? "trained" : "synthetic", N, S, puppet.face_mask.size(), trained ? "read" : "built",
               Seconds(t0));
  // Targets and drags, shared by every configuration.
  Random rng(seed + 100);
  std::vector<Eigen::MatrixX3d> targets(fits), dragged(fits);
  t0 = std::chrono::steady_clock::now();
  ClipMeshes truth;
  if (trained) truth = ReadClipMeshes(JoinPath(shot_dir, "truth/meshes.npy"), N);
  for (int k = 0; k < fits; ++k) {
    if (trained) {
      // Evenly strided frames, the first half a stride in.
      const int stride = std::max(1, truth.num_frames / fits);
      targets[k] = truth.Frame(std::min(truth.num_frames - 1, stride / 2 + k * stride));
    } else {
      const PoseParameters theta = RandomTheta(&rng);
      Eigen::VectorXd gamma(S);
      for (int i = 0; i < S; ++i) gamma[i] = std::clamp(rng.Normal(0, 0.1), -0.25, 0.25);
      targets[k] = puppet.EvaluateMesh(theta, gamma);
    }
    dragged[k] = targets[k];
    const int centre = puppet.face_mask[rng.UniformInt(int(puppet.face_mask.size()))];
    const Eigen::RowVector3d c = targets[k].row(centre);
    Eigen::RowVector3d dir(rng.Normal(), rng.Normal(), rng.Normal());
    dir.normalize();
    for (int v = 0; v < N; ++v) {
      const double d2 = (targets[k].row(v) - c).squaredNorm();
      if (d2 < 900.0) dragged[k].row(v) += dir * std::exp(-d2 / (2 * 10.0 * 10.0));
    }
  }
  const double eval_s = Seconds(t0) / fits;
  std::fprintf(stderr, "targets: %d %s (%.1f ms each)\n", fits, trained ? "truth frames" : "rig meshes", 1e3 * eval_s);

  std::vector<Row> table;
  for (int count : fit_counts) {
    FitMeshOptions options;
    options.max_fit_vertices = count;
    options.alternations = alternations;
    options.max_pose_vertices = pose_vertices;
    options.block_strain_solver = !window_strain_solver;
    options.strain.max_iterations = strain_iterations;
    options.strain.function_tolerance = strain_tolerance;
    options.strain_precision_mm = precision_mm;
    options.strain.single_precision_hessian = single_precision;
    options.strain.hessian_interval = hessian_interval;
    options.threads = threads;
    Row row;
    t0 = std::chrono::steady_clock::now();
    const FitMeshModel model = MakeFitMeshModel(puppet, options);
    row.build_s = Seconds(t0);
    row.fit_vertices = int(model.fit_ids.size());
    row.pose_vertices = int(model.pose_ids.size());
    std::vector<double> cold_ms, warm_ms, cold_err, cold_max, warm_err;
    for (int k = 0; k < fits; ++k) {
      const FitMeshResult cold = FitMesh(model, targets[k], options);
      const FitMeshStart start{cold.theta, cold.gamma};
      const FitMeshResult warm = FitMesh(model, dragged[k], options, &start);
      cold_ms.push_back(1e3 * cold.time_s);
      warm_ms.push_back(1e3 * warm.time_s);
      row.cold_pose_ms += 1e3 * cold.pose_time_s / fits;
      row.cold_strain_ms += 1e3 * cold.strain_time_s / fits;
      row.warm_pose_ms += 1e3 * warm.pose_time_s / fits;
      row.warm_strain_ms += 1e3 * warm.strain_time_s / fits;
      row.cold_pose_iterations += double(cold.pose_iterations) / fits;
      row.cold_iterations += double(cold.strain_iterations) / fits;
      row.warm_pose_iterations += double(warm.pose_iterations) / fits;
      row.warm_iterations += double(warm.strain_iterations) / fits;
      row.cold_rounds += double(cold.rounds) / fits;
      row.warm_rounds += double(warm.rounds) / fits;
      // The face-mask error at full resolution (not part of the fit's time).
      const MeshError e = FaceMaskError(puppet, cold.theta, cold.gamma, targets[k]);
      const MeshError ew = FaceMaskError(puppet, warm.theta, warm.gamma, dragged[k]);
      cold_err.push_back(e.mean_mm);
      cold_max.push_back(e.max_mm);
      warm_err.push_back(ew.mean_mm);
    }
    row.cold_ms = Median(cold_ms);
    row.cold_mean_ms = Mean(cold_ms);
    row.cold_max_ms = *std::max_element(cold_ms.begin(), cold_ms.end());
    row.warm_ms = Median(warm_ms);
    row.error_mean_mm = Mean(cold_err);
    row.error_max_mm = *std::max_element(cold_max.begin(), cold_max.end());
    row.warm_error_mean_mm = Mean(warm_err);
    std::fprintf(stderr, "fit vertices %d: cold %.1f ms, warm %.1f ms (model built in %.2f s)\n", row.fit_vertices,
                 row.cold_ms, row.warm_ms, row.build_s);
    table.push_back(row);
  }
  std::printf(
      "fit-mesh, %s puppet: %d vertices, %d strains (%zu face-mask), %d fits per row, %d "
      "alternation(s), %d thread(s)\n",
      trained ? "trained" : "synthetic", N, S, puppet.face_mask.size(), fits, alternations,
      threads > 0 ? threads : DefaultThreadCount());
  std::printf("| fit vertices | pose vertices | cold ms (fps) | cold mean / max ms (fps of the mean) | cold pose + strain ms | cold pose + strain iter (rounds) | warm ms (fps) "
              "| warm pose + strain ms | warm pose + strain iter (rounds) | cold error mean / max mm | warm error mean mm |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const Row& r : table) {
    std::printf("| %d | %d | %.1f (%.0f) | %.1f / %.1f (%.0f) | %.1f + %.1f | %.1f + %.1f (%.1f) | %.1f (%.0f) | %.1f + %.1f | %.1f + %.1f (%.1f) | %.4f / %.3f | %.4f |\n",
                r.fit_vertices, r.pose_vertices, r.cold_ms, 1e3 / r.cold_ms, r.cold_mean_ms, r.cold_max_ms,
                1e3 / r.cold_mean_ms, r.cold_pose_ms, r.cold_strain_ms,
                r.cold_pose_iterations, r.cold_iterations, r.cold_rounds, r.warm_ms, 1e3 / r.warm_ms, r.warm_pose_ms,
                r.warm_strain_ms, r.warm_pose_iterations, r.warm_iterations, r.warm_rounds, r.error_mean_mm, r.error_max_mm, r.warm_error_mean_mm);
  }
  if (window_strain_solver) std::printf("strain step: SolveStrainWindow (the shot solve's), not the block solver\n");
  std::printf("times: median per fit; fps = 1000 / median ms; errors over the whole face mask at full resolution\n");
  return 0;
}

}  // namespace
}  // namespace sinew

int main(int argc, char** argv) {
  sinew::ConfigureAllocator();
  return sinew::Main(argc, argv);
}
