// Error decomposition of a solve on a synthetic shot: how much of the vertex error comes from the
// model, the pseudo-inverse targets, the pose step and the strain step.
//
//   solver_diag PUPPET SHOT [--markers FILE] [--generator-actor ACTOR] [name=value ...]
//
// --generator-actor: the synthetic actor package the shot was generated from, for a puppet built
// by `actor import` (solver_bench accuracy --face B): the truth poses' jaw transforms are then
// re-expressed as the puppet's canonical jaw controls about its own pivot.
//
// name=value overrides a solve option: eye_prior, jaw_acc, eye_acc, pose_target, pose_marker,
// ae, smooth, ridge, vertices, alt, jaw_prior, psw, siters, shess (strain Hessian interval), tsit
// (pose start iterations), tverts (its vertices), aiters (alternation pose iterations),
// stol,
// piters, ptol, pupil, huber, alt_all, project (the projected first pose step, 0/1), pridge (its
// ridge), smarker (strain-step marker weight), tstart (the pose step started from fit-mesh's pose
// on the targets, 0/1), threads, quick (1: only the targets, the solve and its pose errors; for
// paper scale).
//
// Rows (mean and max vertex error, mm, face mask, against truth/meshes.npy):
//   model floor        truth θ, truth strains through the rig (AE') and through E alone
//   rig floor          truth θ, any strain displacement g fitted by least squares to the truth
//   fit to truth       truth θ, γ from the strain step fitted to the truth mesh at the solve rows
//   truth θ, targets   truth θ, γ from the strain step fitted to the pseudo-inverse targets
//   pseudo-inverse     the targets themselves
//   solve              the full solve (pose step, strain step), as `sinew solve` runs it
// plus jaw-control and eye-angle errors of the pose step against truth/poses.json.
#include <chrono>
#include <cstdio>
#include <functional>
#include <string>

#include "capture/marker_layout.h"
#include "capture/shot.h"
#include "capture/tracks.h"
#include "core/allocator.h"
#include "core/error.h"
#include "core/npy.h"
#include "model/actor.h"
#include "model/dataset.h"
#include "model/dataset_import.h"
#include "model/puppet.h"
#include "solver/evaluation.h"
#include "solver/pose_step.h"
#include "solver/solve.h"
#include "solver/strain_step.h"

namespace sinew {
namespace {

struct Stats {
  double sum = 0, max = 0;
  long n = 0;
  void Add(double e) { sum += e; max = std::max(max, e); ++n; }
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

int Main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: solver_diag PUPPET SHOT [MARKERS]\n");
    return 2;
  }
  const Puppet puppet = ReadPuppet(argv[1]);
  const ShotInfo shot = ReadShot(argv[2]);
  std::string markers_path = shot.Path("markers_head.c3d");
  SolveOptions options;
  std::string generator_actor;
  bool quick = false;  // quick=1: the solve and the targets only (paper scale)
  for (int i = 3; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--markers" && i + 1 < argc) { markers_path = argv[++i]; continue; }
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
    else if (k == "pstart") options.pose.projected_start_iterations = int(v);
    else if (k == "pmax") options.pose.projected_max_iterations = int(v);
    else if (k == "threads") options.threads = int(v);
    else if (k == "smooth") options.strain.smoothness_weight = v;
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
    else { std::fprintf(stderr, "unknown option %s\n", k.c_str()); return 2; }
  }
  const MarkerLayout layout = ReadMarkerLayout(shot.Path(shot.markers), int(puppet.faces.rows()));
  const SolveMarkers markers = MatchMarkers(puppet, layout, ReadTracks3d(markers_path, shot.fps));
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

  if (!quick) {
    std::vector<Eigen::MatrixX3d> truth_frames(F);
    for (int f = 0; f < F; ++f) truth_frames[f] = truth.Frame(f);
    const VertexErrorStats fl =
        RigFloorErrors(puppet, theta, truth_frames, puppet.face_mask, options.threads);
    std::printf("%-28s mean %.4f mm  max %.3f mm\n", "rig floor (truth θ, any g)", fl.mean_mm(),
                fl.max_mm);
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
