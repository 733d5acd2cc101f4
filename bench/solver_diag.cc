// Error decomposition of a solve on a synthetic shot: how much of the vertex error comes from the
// model, the pseudo-inverse targets, the pose step and the strain step.
//
//   solver_diag PUPPET SHOT [--markers FILE] [--generator-actor ACTOR] [--dataset DIR]
//               [name=value ...]
//
// --generator-actor: the synthetic actor package the shot was generated from, for a puppet built
// by `actor import` (solver_bench accuracy --face B): the truth poses' jaw transforms are then
// re-expressed as the puppet's canonical jaw controls about its own pivot.
//
// name=value overrides a solve option: eye_prior, jaw_acc, eye_acc, pose_target, pose_marker,
// ae, smooth, ridge, vertices, alt, jaw_prior, psw, siters, shess (strain Hessian interval), tsit
// (pose start iterations), tverts (its vertices), aiters (alternation pose iterations), stol,
// sigma (pseudo-inverse σ_n), starget (strain-step target weight), mfilter (marker filter
// half-width, 0: off), mrobust (its robustness passes), mfill (gaps it fills), snoise (strain
// smoothness noise scale), piters, ptol, pupil, huber, alt_all, project (the projected first pose
// step, 0/1), pridge (its ridge), smarker (strain-step marker weight), tstart (the pose step
// started from fit-mesh's pose on the targets, 0/1), threads, quick (1: only the targets, the solve
// and its pose errors; for paper scale; with --dataset, only the floors); noise, dropout, outliers,
// swaps, cseed: solve the truth markers (head space) corrupted as solver_bench accuracy does
// instead of the marker file (its rows: noise=0.2 dropout=0.03 [outliers=0.05 swaps=0.01];
// dropout=0.2 for drop20).
//
// Rows (mean and max vertex error, mm, face mask, against truth/meshes.npy):
//   model floor        truth θ, truth strains through the rig (AE') and through E alone
//   rig floor          truth θ (and fit-mesh's θ), any strain displacement g fitted by least
//                      squares to the truth; fit-mesh on the truth mesh itself
//   linear floors      (--dataset DIR) truth θ, the truth's unposed residual projected onto the
//                      span of E, onto the best |γ|-dimensional basis of the training frames'
//                      unposed residuals (uncentred PCA: no strain-to-skin matrix E of |γ|
//                      columns spans them better), and the truth's head-space delta projected
//                      onto the FACS baseline's shapes
//   fit to truth       truth θ, γ from the strain step fitted to the truth mesh at the solve rows
//   truth θ, targets   truth θ, γ from the strain step fitted to the pseudo-inverse targets
//   pseudo-inverse     the targets themselves
//   solve              the full solve (pose step, strain step), as `sinew solve` runs it
// plus jaw-control and eye-angle errors of the pose step against truth/poses.json.
#include <chrono>
#include <cstdio>
#include <functional>
#include <string>

#include "bench/bench_markers.h"
#include "capture/marker_layout.h"
#include "capture/shot.h"
#include "capture/tracks.h"
#include "core/allocator.h"
#include "core/error.h"
#include "core/file.h"
#include "core/npy.h"
#include "core/parallel.h"
#include "model/actor.h"
#include "model/dataset.h"
#include "model/dataset_import.h"
#include "model/puppet.h"
#include "solver/evaluation.h"
#include "solver/fit_mesh.h"
#include "solver/pose_step.h"
#include "solver/solve.h"
#include "solver/strain_step.h"

namespace sinew {
namespace {

struct Stats {
  double sum = 0, max = 0;
  long n = 0;
  void Add(double e) { sum += e; max = std::max(max, e); ++n; }
  void Merge(const Stats& o) {
    sum += o.sum;
    max = std::max(max, o.max);
    n += o.n;
  }
  double mean() const { return n ? sum / n : 0; }
};

Stats MeshError(const Puppet& puppet, const ClipMeshes& truth, int F,
                const std::function<Eigen::MatrixX3d(int)>& mesh) {
  Stats s;
  for (int f = 0; f < F; ++f) {
    const Eigen::MatrixX3d m = mesh(f);
    const Eigen::MatrixX3d t = truth.Frame(f);
    for (int v : puppet.face_mask) s.Add((m.row(v) - t.row(v)).norm());
  }
  return s;
}

void Print(const char* name, const Stats& s) { std::printf("%-28s mean %.4f mm  max %.3f mm\n", name, s.mean(), s.max); }

// Orthonormal basis (columns) of the span of A's columns.
Eigen::MatrixXd OrthonormalSpan(const Eigen::MatrixXd& A) {
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(A);
  return qr.householderQ() * Eigen::MatrixXd::Identity(A.rows(), A.cols());
}

// The linear floors of the header, on the face mask. For each basis Q (orthonormal, 3m × K) of
// unposed displacements, a frame's unposed residual y (the truth unposed at the truth pose,
// minus T and the pose correctives) is replaced by Q Qᵀ y and the error measured posed: the
// posed mesh of T + P(θ) + Q Qᵀ y against the truth.
void PrintLinearFloors(const Puppet& puppet,
                       const std::string& dataset_dir,
                       const std::vector<PoseParameters>& theta,
                       const ClipMeshes& truth,
                       int threads) {
  const int S = puppet.num_strains();
  const PuppetRows rows = puppet.Rows(puppet.face_mask);
  const int m = rows.size(), F = int(theta.size());
  auto posed_at_mask = [&](const Eigen::MatrixX3d& V) {
    Eigen::VectorXd x(3 * m);
    for (int i = 0; i < m; ++i) x.segment<3>(3 * i) = V.row(rows.vertex_ids[i]).transpose();
    return x;
  };
  const DatasetIndex index = ReadDatasetIndex(dataset_dir);
  const int n = index.TotalFrames();
  Eigen::MatrixXd Y(3 * m, n);
  int c = 0;
  for (const ClipInfo& clip : index.clips) {
    const std::string dir = ClipDir(dataset_dir, clip.name);
    const ClipMeshes meshes =
        ReadClipMeshes(JoinPath(dir, "meshes.npy"), puppet.num_vertices(), clip.num_frames);
    const PoseTrack poses = ReadPoses(JoinPath(dir, "poses.json"));
    ParallelFor(0, clip.num_frames, threads, [&](int f) {
      Y.col(c + f) = puppet.UnposedStrainTarget(rows, PoseParametersFromFrame(poses.frames[f]),
                                                posed_at_mask(meshes.Frame(f)));
    });
    c += clip.num_frames;
  }
  const Eigen::MatrixXd G = Y.transpose() * Y;
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(G);  // ascending eigenvalues
  auto pca = [&](int K) {
    const Eigen::MatrixXd V = eig.eigenvectors().rightCols(K);
    const Eigen::VectorXd s = eig.eigenvalues().tail(K).cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
    return OrthonormalSpan(Y * V * s.asDiagonal());
  };
  std::vector<Eigen::VectorXd> x(F), y(F);
  for (int t = 0; t < F; ++t) {
    x[t] = posed_at_mask(truth.Frame(t));
    y[t] = puppet.UnposedStrainTarget(rows, theta[t], x[t]);
  }
  auto unposed_floor = [&](const char* name, const Eigen::MatrixXd& Q) {
    std::vector<Stats> per(F);
    ParallelFor(0, F, threads, [&](int t) {
      PuppetRows r = rows;
      r.neutral += Q * (Q.transpose() * y[t]);
      const Eigen::VectorXd e =
          puppet.Evaluate(r, theta[t], Eigen::VectorXd::Zero(S), nullptr, StrainMapping::kLinear) -
          x[t];
      for (int i = 0; i < m; ++i) per[t].Add(e.segment<3>(3 * i).norm());
    });
    Stats s;
    for (const Stats& p : per) s.Merge(p);
    Print(name, s);
  };
  std::printf("linear floors (truth θ), %d training frames, %d face-mask vertices:\n", n, m);
  unposed_floor("  span of E", OrthonormalSpan(rows.strain_basis));
  char name[64];
  for (int K : {S / 2, S, 2 * S}) {
    std::snprintf(name, sizeof name, "  training PCA, %d", K);
    unposed_floor(name, pca(std::min(K, n)));
  }
  if (puppet.facs_shapes.cols() > 0) {
    Eigen::MatrixXd D(3 * m, puppet.facs_shapes.cols());
    for (int i = 0; i < m; ++i)
      D.middleRows<3>(3 * i) = puppet.facs_shapes.middleRows<3>(3 * rows.vertex_ids[i]);
    const Eigen::MatrixXd Q = OrthonormalSpan(D);
    Stats s;
    for (int t = 0; t < F; ++t) {
      const Eigen::VectorXd d = x[t] - rows.neutral;
      const Eigen::VectorXd e = Q * (Q.transpose() * d) - d;
      for (int i = 0; i < m; ++i) s.Add(e.segment<3>(3 * i).norm());
    }
    std::snprintf(name, sizeof name, "  FACS shapes (%d, head space)", int(D.cols()));
    Print(name, s);
  }
}

int Main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: solver_diag PUPPET SHOT [MARKERS]\n");
    return 2;
  }
  const Puppet puppet = ReadPuppet(argv[1]);
  const ShotInfo shot = ReadShot(argv[2]);
  std::string markers_path = shot.Path("markers_head.c3d");
  SolveOptions options;
  std::string generator_actor, dataset_dir;
  bool quick = false;  // quick=1: the solve and the targets only (paper scale)
  // fae=/fiters=/falt=/fverts=/fbound=: the rig-floor fit-mesh row's AE prior weight, strain
  // iterations, alternations, fit vertices, and its strain bounds scaled about 0 by this factor.
  FitMeshOptions fit_options;
  fit_options.threads = 1;
  double fit_bound_scale = 1;
  bool linear_floors = true;  // lin=0: with --dataset, leave out the linear floors
  // noise=/dropout=/outliers=/swaps=/cseed=: the truth markers corrupted as solver_bench does.
  bool corrupt = false;
  Corruption corruption;
  uint64_t corruption_seed = 1;
  for (int i = 3; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--markers" && i + 1 < argc) { markers_path = argv[++i]; continue; }
    if (a == "--dataset" && i + 1 < argc) {
      dataset_dir = argv[++i];
      continue;
    }
    if (a == "--generator-actor" && i + 1 < argc) {
      generator_actor = argv[++i];
      continue;
    }
    const size_t eq = a.find('=');
    if (eq == std::string::npos) { std::fprintf(stderr, "bad argument %s\n", a.c_str()); return 2; }
    const std::string k = a.substr(0, eq);
    const double v = std::stod(a.substr(eq + 1));
    if (k == "eye_prior") options.pose.eye_prior_weight = v;
    else if (k == "jaw_acc") options.pose.jaw_acceleration_weight = v;
    else if (k == "eye_acc") options.pose.eye_acceleration_weight = v;
    else if (k == "pose_target") options.pose.target_weight = v;
    else if (k == "pose_marker") options.pose.marker_weight = v;
    else if (k == "ae") options.strain.autoencoder_weight = v;
    else if (k == "smarker") options.strain.marker_weight = v;
    else if (k == "quick") quick = v != 0;
    else if (k == "noise")
      corrupt = true, corruption.noise_mm = v;
    else if (k == "dropout")
      corrupt = true, corruption.dropout = v;
    else if (k == "outliers")
      corrupt = true, corruption.outliers = v;
    else if (k == "swaps")
      corrupt = true, corruption.swaps = v;
    else if (k == "cseed")
      corrupt = true, corruption_seed = uint64_t(v);
    else if (k == "sigma")
      options.pseudo_inverse.noise_mm = v;
    else if (k == "mfilter")
      options.marker_filter.half_width_frames = int(v);
    else if (k == "mfill")
      options.marker_filter.fill_gaps_frames = int(v);
    else if (k == "mrobust")
      options.marker_filter.robust_iterations = int(v);
    else if (k == "starget")
      options.strain.target_weight = v;
    else if (k == "pstart") options.pose.projected_start_iterations = int(v);
    else if (k == "pmax") options.pose.projected_max_iterations = int(v);
    else if (k == "threads") options.threads = int(v);
    else if (k == "smooth") options.strain.smoothness_weight = v;
    else if (k == "snoise")
      options.strain.smoothness_noise_mm = v;
    else if (k == "ridge") options.strain.ridge_weight = v;
    else if (k == "vertices") options.max_solve_vertices = int(v);
    else if (k == "alt") options.alternations = int(v);
    else if (k == "jaw_prior") options.pose.jaw_prior_weight = v;
    else if (k == "psw") options.pose.pose_sensitive_min_weight = v;
    else if (k == "siters") options.strain.max_iterations = int(v);
    else if (k == "shess")
      options.strain.hessian_interval = int(v);
    else if (k == "tsit")
      options.pose_start_iterations = int(v);
    else if (k == "tverts")
      options.pose_start_vertices = int(v);
    else if (k == "aiters")
      options.alternation_pose_iterations = int(v);
    else if (k == "stol") options.strain.function_tolerance = v;
    else if (k == "piters") options.pose.max_iterations = int(v);
    else if (k == "ptol") options.pose.function_tolerance = v;
    else if (k == "pupil") options.pose.pupil_weight = v;
    else if (k == "huber") options.pose.marker_loss_scale_mm = v;
    else if (k == "alt_all") options.alternation_all_vertices = v != 0;
    else if (k == "project") options.pose.project_strains = v != 0;
    else if (k == "tstart")
      options.pose_start_from_targets = v != 0;
    else if (k == "pridge") options.pose.projection_ridge = v;
    else if (k == "fae")
      fit_options.strain.autoencoder_weight = v;
    else if (k == "fiters")
      fit_options.strain.max_iterations = int(v);
    else if (k == "falt")
      fit_options.alternations = int(v);
    else if (k == "fverts")
      fit_options.max_fit_vertices = int(v);
    else if (k == "fbound")
      fit_bound_scale = v;
    else if (k == "lin")
      linear_floors = v != 0;
    else { std::fprintf(stderr, "unknown option %s\n", k.c_str()); return 2; }
  }
  const MarkerLayout layout = ReadMarkerLayout(shot.Path(shot.markers), int(puppet.faces.rows()));
  Tracks3d tracks;
  if (corrupt) {
    const int frames = int(ReadNpy(shot.Path("truth/markers3d.npy")).shape.at(0));
    tracks = Corrupt(HeadSpaceTruthMarkers(shot, frames, layout.size()), layout.Names(),
                     layout.Evaluate(puppet.neutral, puppet.faces), shot.fps, corruption,
                     corruption_seed);
  } else {
    tracks = ReadTracks3d(markers_path, shot.fps);
  }
  const SolveMarkers markers = MatchMarkers(puppet, layout, tracks);
  const int F = markers.num_frames(), S = puppet.num_strains();
  const ClipMeshes truth = ReadClipMeshes(shot.Path("truth/meshes.npy"), puppet.num_vertices());
  PoseTrack poses = ReadPoses(shot.Path("truth/poses.json"));
  if (!generator_actor.empty())
    poses = WithCanonicalJawControls(
        std::move(poses), ReadActor(generator_actor).joint_rest_positions[int(Joint::kJaw)],
        puppet.joint_rest_positions[int(Joint::kJaw)]);
  const NpyArray strains = ReadNpy(shot.Path("truth/strains.npy"));
  std::vector<PoseParameters> theta(F);
  Eigen::MatrixXd gamma_true(F, S);
  for (int f = 0; f < F; ++f) {
    theta[f] = PoseParametersFromFrame(poses.frames[f]);
    for (int i = 0; i < S; ++i) gamma_true(f, i) = strains.At(int64_t(f) * S + i);
  }
  Print("model floor (AE')", MeshError(puppet, truth, F, [&](int f) {
          return puppet.EvaluateMesh(theta[f], gamma_true.row(f).transpose());
        }));
  Print("model floor (E alone)", MeshError(puppet, truth, F, [&](int f) {
          return puppet.EvaluateMesh(theta[f], gamma_true.row(f).transpose(), nullptr, StrainMapping::kLinear);
        }));

  if (!quick || !dataset_dir.empty()) {
    std::vector<Eigen::MatrixX3d> truth_frames(F);
    for (int f = 0; f < F; ++f) truth_frames[f] = truth.Frame(f);
    const VertexErrorStats fl =
        RigFloorErrors(puppet, theta, truth_frames, puppet.face_mask, options.threads);
    std::printf("%-28s mean %.4f mm  max %.3f mm\n", "rig floor (truth θ, any g)", fl.mean_mm(),
                fl.max_mm);
    // The same with the pose free: each truth frame fitted by fit-mesh (its projected pose step
    // minimises over θ the fit of any g), the floor then taken at fit-mesh's pose.
    const FitMeshOptions& fo = fit_options;
    FitMeshModel fm = MakeFitMeshModel(puppet, fo);
    fm.strain_lower *= fit_bound_scale;
    fm.strain_upper *= fit_bound_scale;
    std::vector<PoseParameters> theta_mesh(F);
    std::vector<Eigen::VectorXd> gamma_mesh(F);
    ParallelFor(0, F, options.threads, [&](int f) {
      const FitMeshResult r = FitMesh(fm, truth_frames[f], fo);
      theta_mesh[f] = r.theta;
      gamma_mesh[f] = r.gamma;
    });
    const VertexErrorStats flm =
        RigFloorErrors(puppet, theta_mesh, truth_frames, puppet.face_mask, options.threads);
    std::printf("%-28s mean %.4f mm  max %.3f mm\n", "rig floor (fit-mesh θ, any g)", flm.mean_mm(),
                flm.max_mm);
    Print("fit-mesh (θ, γ through AE')", MeshError(puppet, truth, F, [&](int f) {
            return puppet.EvaluateMesh(theta_mesh[f], gamma_mesh[f]);
          }));
  }
  if (!dataset_dir.empty()) {
    if (linear_floors) PrintLinearFloors(puppet, dataset_dir, theta, truth, options.threads);
    if (quick) return 0;
  }
  const std::vector<int> ids = SolveVertexIds(puppet, markers, options.max_solve_vertices);
  const PuppetRows rows = puppet.Rows(ids);
  const Eigen::MatrixXd gram = StrainGram(rows);
  StrainWeights sw;
  sw.data = options.strain.target_weight / double(ids.size());
  sw.autoencoder = options.strain.autoencoder_weight;
  sw.ridge = options.strain.ridge_weight;
  sw.smoothness = options.strain.smoothness_weight;
  const Eigen::VectorXd lower = puppet.training_ranges.strain_min.cwiseMin(0.0);
  const Eigen::VectorXd upper = puppet.training_ranges.strain_max.cwiseMax(0.0);
  std::vector<PoseParameters> theta_fit = theta;
  auto strain_fit = [&](const std::function<Eigen::VectorXd(int)>& posed_at_ids) {
    std::vector<StrainFrameData> frames(F);
    for (int t = 0; t < F; ++t) {
      frames[t].theta = theta_fit[t];
      const Eigen::VectorXd y = puppet.UnposedStrainTarget(rows, theta[t], posed_at_ids(t));
      frames[t].b = rows.strain_basis.transpose() * y;
      frames[t].yy = y.squaredNorm();
    }
    return SolveStrainWindow(puppet, gram, frames, sw, lower, upper, options.strain).gamma;
  };
  const Eigen::MatrixXd g_fit = quick ? Eigen::MatrixXd::Zero(F, S) : strain_fit([&](int t) {
    const Eigen::MatrixX3d m = truth.Frame(t);
    Eigen::VectorXd y(3 * ids.size());
    for (size_t i = 0; i < ids.size(); ++i) y.segment<3>(3 * i) = m.row(ids[i]).transpose();
    return y;
  });
  if (!quick) Print("truth θ, γ fit to truth", MeshError(puppet, truth, F, [&](int f) {
          return puppet.EvaluateMesh(theta[f], g_fit.row(f).transpose());
        }));

  const PseudoInverse pinv = MakePseudoInverse(puppet, markers, options.pseudo_inverse);
  const PseudoInverseResult coeffs = pinv.Solve(markers.xyz, markers.visible);
  const Eigen::MatrixXd targets = pinv.TargetsAt(coeffs.coefficients, ids);
  const Eigen::MatrixXd g_pi =
      quick ? Eigen::MatrixXd::Zero(F, S) : strain_fit([&](int t) { return Eigen::VectorXd(targets.row(t).transpose()); });
  if (!quick) Print("truth θ, γ fit to targets", MeshError(puppet, truth, F, [&](int f) {
          return puppet.EvaluateMesh(theta[f], g_pi.row(f).transpose());
        }));
  Print("pseudo-inverse targets", MeshError(puppet, truth, F, [&](int f) {
          Eigen::MatrixX3d m = pinv.FullTarget(coeffs.coefficients.row(f).transpose());
          return m;
        }));

  const auto t0 = std::chrono::steady_clock::now();
  const SolveResult r = Solve(puppet, markers, options);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf(
      "marker filter: noise %.4f mm (estimated), moved %.4f mm rms, %d samples replaced, %d "
      "filled; strain smoothness %.3g\n",
      r.summary.marker_filter.noise_mm, r.summary.marker_filter.change_rms_mm,
      r.summary.marker_filter.replaced_samples, r.summary.marker_filter.filled_samples,
      r.summary.strain_smoothness_weight);
  std::vector<Eigen::MatrixX3d> solved(F), truth_meshes(F);
  for (int f = 0; f < F; ++f) {
    solved[f] = puppet.EvaluateMesh(r.theta[f], r.gamma.row(f).transpose());
    truth_meshes[f] = truth.Frame(f);
  }
  Print("solve", MeshError(puppet, truth, F, [&](int f) { return solved[f]; }));
  // Jitter as `sinew eval` reports it (mean vertex acceleration on the face mask).
  std::printf("jitter                       solve %.4f  truth %.4f mm/frame²\n",
              MeanVertexAcceleration(solved, puppet.face_mask),
              MeanVertexAcceleration(truth_meshes, puppet.face_mask));
  Print("solved θ, γ = 0", MeshError(puppet, truth, F, [&](int f) {
          return puppet.EvaluateMesh(r.theta[f], Eigen::VectorXd::Zero(S));
        }));
  Print("truth θ, γ = 0", MeshError(puppet, truth, F, [&](int f) {
          return puppet.EvaluateMesh(theta[f], Eigen::VectorXd::Zero(S));
        }));
  for (int mix = 0; mix < 2 && !quick; ++mix) {
    for (int f = 0; f < F; ++f) {
      theta_fit[f] = theta[f];
      if (mix == 0) theta_fit[f].head<3>() = r.theta[f].head<3>();
      else theta_fit[f].tail<4>() = r.theta[f].tail<4>();
    }
    const Eigen::MatrixXd g = strain_fit([&](int t) { return Eigen::VectorXd(targets.row(t).transpose()); });
    Print(mix == 0 ? "solved jaw, truth eyes" : "truth jaw, solved eyes", MeshError(puppet, truth, F, [&](int f) {
            return puppet.EvaluateMesh(theta_fit[f], g.row(f).transpose());
          }));
  }
  // The pose step alone on the truth mesh at the solve vertices (no markers) and on the targets:
  // how much of the pose error comes from the targets.
  if (!quick) {
    const PoseStepModel pm = MakePoseStepModel(puppet, ids, markers.embeddings, options.pose.pose_sensitive_min_weight);
    Eigen::MatrixXd truth_at(F, 3 * ids.size());
    for (int t = 0; t < F; ++t) {
      const Eigen::MatrixX3d m = truth.Frame(t);
      for (size_t i = 0; i < ids.size(); ++i) truth_at.block<1, 3>(t, 3 * i) = m.row(ids[i]);
    }
    const Eigen::MatrixXd no_markers(F, 3 * markers.num_markers());
    const VisibilityMask none = VisibilityMask::Zero(F, markers.num_markers());
    for (int src = 0; src < 2; ++src) {
      const PoseWindowResult pr = SolvePoseWindow(pm, src == 0 ? truth_at : targets, no_markers, none, markers.fps,
                                                  options.pose);
      Eigen::Matrix<double, kNumPoseParameters, 1> e = Eigen::Matrix<double, kNumPoseParameters, 1>::Zero();
      for (int f = 0; f < F; ++f) e += (pr.theta[f] - theta[f]).cwiseAbs();
      e /= F;
      std::printf("pose step on %s (no markers): jaw %.4f %.4f %.4f, eyes (deg) %.3f %.3f %.3f %.3f, %d iterations\n",
                  src == 0 ? "truth" : "targets", e[0], e[1], e[2], e[3] * 57.2958, e[4] * 57.2958, e[5] * 57.2958,
                  e[6] * 57.2958, pr.iterations);
    }
  }
  Eigen::Matrix<double, kNumPoseParameters, 1> abs_err = Eigen::Matrix<double, kNumPoseParameters, 1>::Zero();
  for (int f = 0; f < F; ++f) abs_err += (r.theta[f] - theta[f]).cwiseAbs();
  abs_err /= F;
  std::printf("pose step mean |error|: jaw %.4f %.4f %.4f, eyes (deg) %.3f %.3f %.3f %.3f\n", abs_err[0],
              abs_err[1], abs_err[2], abs_err[3] * 57.2958, abs_err[4] * 57.2958, abs_err[5] * 57.2958,
              abs_err[6] * 57.2958);
  double pose_s = 0, strain_s = 0;
  int pose_it = 0, strain_it = 0;
  for (const WindowSolveSummary& w : r.summary.windows) {
    pose_s += w.pose_time_s;
    strain_s += w.strain_time_s;
    pose_it += w.pose_iterations;
    strain_it += w.strain_iterations;
  }
  std::printf(
      "solve %.2f s (%.1f fps): pseudo-inverse %.2f s, pose start %.2f s wall (%ld iterations), "
      "pose %.2f s (%d "
      "iterations), strain %.2f s (%d)\n",
      secs, F / secs, r.summary.pseudo_inverse_s, r.summary.pose_start_s,
      r.summary.pose_start_iterations, pose_s, pose_it, strain_s, strain_it);
  return 0;
}

}  // namespace
}  // namespace sinew

int main(int argc, char** argv) {
  sinew::ConfigureAllocator();
  try {
    return sinew::Main(argc, argv);
  } catch (const sinew::InputError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  }
}
