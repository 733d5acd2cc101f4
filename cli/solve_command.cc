// `sinew solve`: stabilised head-space markers -> animation curves of the puppet (DESIGN §4
// "Solve", §5.5–§5.8; export/shot_solve.h runs it, solver/solve.h solves).
#include <algorithm>
#include <cstdio>
#include <memory>

#include "cli/commands.h"
#include "cli/validators.h"
#include "export/shot_solve.h"

namespace sinew::cli {
namespace {

void PrintFacsOutcome(const ShotSolveOptions& a, const ShotSolveOutcome& o) {
  const FacsSolveSummary& s = o.facs_summary;
  std::printf("FACS baseline: solved %d frames, %d markers, %d shapes, %zu windows in %.1f s (%.1f fps)\n",
              s.frames, s.markers, s.shapes, s.windows.size(), s.total_s, s.frames / std::max(1e-9, s.total_s));
  std::printf("mean marker residual %s; wrote %s\n", MmOrNone(s.mean_marker_residual_mm()).c_str(),
              a.out_dir.c_str());
}

void RunSolve(const ShotSolveOptions& a) {
  const ShotSolveOutcome r = SolveShot(a);
  if (r.already_blended) {
    std::printf("%s: the curves are already blended from the checkpoints in %s; nothing to do\n", a.out_dir.c_str(),
                r.windows_dir.c_str());
    return;
  }
  if (r.baseline == "facs") return PrintFacsOutcome(a, r);
  if (r.pose_uses_pupils) std::printf("pose step uses pupils2d/\n");
  if (r.pose_uses_teeth) std::printf("pose step uses teeth2d/ (lower incisor)\n");
  if (!r.complete) {
    std::printf("solved window(s)");
    for (int k : r.solved_windows) std::printf(" %d", k);
    if (r.solved_windows.empty()) std::printf(" none (valid checkpoints exist)");
    std::printf(" into %s; join them with sinew solve --blend\n", r.windows_dir.c_str());
    return;
  }
  const SolveSummary& s = r.summary;
  if (!r.resumed_windows.empty()) std::printf("reused %zu window checkpoint(s)\n", r.resumed_windows.size());
  std::printf("solved %d frames, %d markers, %d solve vertices (%d pose), %zu windows in %.1f s "
              "(pseudo-inverse %.2f s, windows %.1f s; %.1f fps)\n",
              s.frames, s.markers, s.solve_vertices, s.pose_vertices, s.windows.size(), s.total_s, s.pseudo_inverse_s,
              s.windows_s, s.frames / std::max(1e-9, s.total_s));
  if (s.marker_filter.noise_mm >= 0)
    std::printf(
        "marker noise %.3f mm (estimated); filter moved samples %.3f mm rms, replaced %d, "
        "filled %d; strain smoothness %.3g\n",
        s.marker_filter.noise_mm, s.marker_filter.change_rms_mm, s.marker_filter.replaced_samples,
        s.marker_filter.filled_samples, s.strain_smoothness_weight);
  const std::vector<int> lost = s.frames_without_markers();
  if (!lost.empty())
    std::printf("warning: %zu of %d frames had no usable marker (first: frame %d); their values rest on "
                "the neighbouring frames and the priors (solve_report.json: frames_without_markers)\n",
                lost.size(), s.frames, r.curves.first_frame + lost.front());
  std::printf(
      "mean marker residual %s; strains %.1f%% from what the rig's autoencoders reproduce; "
      "wrote %s\n",
      MmOrNone(s.mean_marker_residual_mm()).c_str(), 100.0 * s.mean_ae_change(), a.out_dir.c_str());
}

}  // namespace

void AddSolveCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("solve", "Solve a shot's stabilised markers into puppet animation curves");
  auto a = std::make_shared<ShotSolveOptions>();
  cmd->add_option("--puppet", a->puppet_dir, "puppet directory (sinew train)")->required();
  cmd->add_option("--shot", a->shot_dir, "shot directory (shot.json, markers.json, markers_head.c3d)")->required();
  cmd->add_option("--out", a->out_dir, "output solve directory")->required();
  cmd->add_option("--markers", a->markers_file, "head-space markers (.c3d/.trc/.csv/.json; default: shot's markers_head.c3d)");
  cmd->add_option("--threads", a->solve.threads, "threads over windows (0: all cores)")->capture_default_str();
  cmd->add_option("--window", a->solve.window.length, "frames per window")->capture_default_str();
  cmd->add_option("--overlap", a->solve.window.overlap, "frames shared by neighbouring windows")->capture_default_str();
  cmd->add_option(
         "--marker-filter", a->solve.marker_filter.half_width_frames,
         "half-width in frames at 60 fps of the robust local-quadratic marker filter's robustness passes (0: off)")
      ->capture_default_str()
      ->check(kNonNegative);
  cmd->add_option("--marker-filter-max", a->solve.marker_filter.max_half_width_frames,
                  "each marker's filter half-width is chosen from its samples, up to this many frames at 60 fps")
      ->capture_default_str()
      ->check(kPositive);
  cmd->add_flag("--marker-filter-fixed", [a](int64_t) { a->solve.marker_filter.adaptive_width = false; },
                "filter every marker at --marker-filter instead of choosing its half-width");
  cmd->add_flag("--marker-filter-alone", [a](int64_t) { a->solve.marker_filter.coherent_robustness = false; },
                "the filter's robustness passes judge each marker alone, not against its neighbours' motion");
  cmd->add_option(
         "--fill-gaps", a->solve.marker_filter.fill_gaps_frames,
         "fill marker gaps of at most this many frames at 60 fps from the filter's curve (0: off)")
      ->capture_default_str()
      ->check(kNonNegative);
  cmd->add_option("--solve-vertices", a->solve.max_solve_vertices, "face-mask solve vertices (at most)")->capture_default_str();
  cmd->add_option("--ae-weight", a->solve.strain.autoencoder_weight, "strain step AE prior weight")->capture_default_str();
  cmd->add_option("--strain-bound-margin", a->solve.strain.bound_margin,
                  "strain bounds: the training range widened by this fraction of its width each side")
      ->capture_default_str();
  cmd->add_option("--strain-smoothness", a->solve.strain.smoothness_weight, "strain velocity penalty")->capture_default_str();
  cmd->add_option(
         "--strain-smoothness-noise", a->solve.strain.smoothness_noise_mm,
         "marker noise (mm) above which the strain smoothness grows as (noise / this)^2 (0: fixed)")
      ->capture_default_str();
  cmd->add_option("--strain-ridge", a->solve.strain.ridge_weight, "strain ridge weight")->capture_default_str();
  cmd->add_option_function<double>(
         "--target-noise",
         [a](double v) {
           a->solve.pseudo_inverse.noise_mm = v;
           a->solve.target_noise_from_markers = false;
         },
         "marker noise (mm) the pseudo-inverse targets assume (default: 0.6 × the markers' estimated noise, "
         "at least 0.1)");
  cmd->add_option("--strain-prior", a->solve.strain.prior_weight,
                  "weight of the training strains' Gaussian with --no-window-prior, in units of its MAP weight (0: off)")
      ->capture_default_str();
  cmd->add_option("--strain-prior-noise", a->solve.strain.prior_noise_floor_mm,
                  "least marker noise (mm) the strain prior's weight assumes")
      ->capture_default_str();
  cmd->add_option("--strain-prior-floor", a->solve.strain.prior_floor,
                  "variance added to the training strains' Gaussian, as a fraction of its mean strain variance")
      ->capture_default_str();
  cmd->add_flag("--no-window-prior", [a](int64_t) { a->solve.strain.window_prior = false; },
                "use the training strains' Gaussian (--strain-prior) instead of each window's own strain prior");
  cmd->add_option("--window-prior", a->solve.strain.window_prior_weight,
                  "weight of each window's strain prior (empirical Bayes from its markers), in units of its MAP weight")
      ->capture_default_str();
  cmd->add_option("--window-prior-min-noise", a->solve.strain.window_prior_min_noise_mm,
                  "least estimated marker noise (mm) for which each window fits its own strain prior")
      ->capture_default_str();
  cmd->add_option("--window-prior-floor", a->solve.strain.window_prior_floor,
                  "variance added to the window's strain prior, as a fraction of its mean strain variance")
      ->capture_default_str();
  cmd->add_option("--window-prior-iterations", a->solve.strain.window_prior_iterations,
                  "EM steps fitting each window's strain prior, from the training strains' Gaussian")
      ->capture_default_str();
  cmd->add_option("--strain-iterations", a->solve.strain.max_iterations, "strain step sweeps")->capture_default_str();
  cmd->add_flag("--pose-only", [a](int64_t) { a->solve.solve_strains = false; }, "skip the strain step (γ = 0)");
  cmd->add_option("--jaw-acceleration", a->solve.pose.jaw_acceleration_weight,
                  "acceleration penalty of the jaw's opening and lateral angles (per rad/frame²)")
      ->capture_default_str();
  cmd->add_option("--jaw-protrusion-acceleration", a->solve.pose.jaw_protrusion_acceleration_weight,
                  "acceleration penalty of the jaw's protrusion (per mm/frame²)")
      ->capture_default_str();
  cmd->add_option("--eye-acceleration", a->solve.pose.eye_acceleration_weight,
                  "acceleration penalty of the eye angles (per rad/frame²)")
      ->capture_default_str();
  cmd->add_option("--jaw-prior", a->solve.pose.jaw_prior_weight,
                  "prior on lateral/protrusion jaw controls (mm^2 against the target error; 0: off)")
      ->capture_default_str();
  cmd->add_option("--eye-prior", a->solve.pose.eye_prior_weight, "pull of the eye angles towards straight ahead")->capture_default_str();
  cmd->add_flag("--no-projected-pose", [a](int64_t) { a->solve.pose.project_strains = false; },
                "first pose step at strains 0 instead of with the strains eliminated (variable projection)");
  cmd->add_flag(
      "--no-target-pose-start", [a](int64_t) { a->solve.pose_start_from_targets = false; },
      "start the pose step from the plain pose step on the markers instead of fit-mesh's pose on "
      "each "
      "frame's pseudo-inverse target");
  cmd->add_option("--pose-target-weight", a->solve.pose.target_weight,
                  "pose step weight of the pseudo-inverse targets (0: markers alone)")
      ->capture_default_str();
  cmd->add_option("--strain-target-weight", a->solve.strain.target_weight,
                  "strain step weight of the pseudo-inverse targets against the markers")
      ->capture_default_str();
  cmd->add_option("--strain-marker-weight", a->solve.strain.marker_weight,
                  "strain step weight of the markers against the targets (0: targets alone)")
      ->capture_default_str();
  cmd->add_flag("--write-meshes", a->write_meshes, "also write meshes.npy (F x N x 3 float32, head space)");
  cmd->add_option("--jaw-keys", a->jaw_keys_file, "jaw_keys.json (sinew review): jaw controls held at these frames");
  cmd->add_flag("--resume", a->solve.resume, "reuse valid window checkpoints in OUT/windows (an interrupted solve)");
  cmd->add_option("--window-index", a->window_indices,
                  "solve only these windows (0-based, repeatable or comma-separated: 3,4; a farm "
                  "task), writing OUT/windows checkpoints")
      ->delimiter(',')
      ->check(kNonNegative);
  cmd->add_flag("--blend", a->solve.blend_only,
                "solve nothing: blend the window checkpoints in OUT/windows into the curves (after farm tasks)");
  cmd->add_flag("--skip-if-blended", a->skip_if_blended,
                "with --blend: do nothing when OUT's curves were blended from exactly these checkpoints");
  cmd->add_option("--alternations", a->solve.alternations, "extra pose-then-strain rounds")->capture_default_str();
  cmd->add_option("--pupil-weight", a->solve.pose.pupil_weight, "pose step 2D pupil term weight (per px; 0: off)")->capture_default_str();
  cmd->add_option("--teeth-weight", a->solve.pose.teeth_weight,
                  "pose step 2D lower-incisor term weight (per px; 0: off)")
      ->capture_default_str();
  cmd->add_option("--pose-iterations", a->solve.pose.max_iterations, "pose step iterations (Ceres)")->capture_default_str();
  cmd->add_option("--baseline", a->baseline, "solver: sinew, or facs for the FACS-blendshape baseline (DESIGN 5.9)")
      ->capture_default_str()
      ->check(CLI::IsMember({"sinew", "facs"}));
  cmd->callback([a] { RunSolve(*a); });
}

}  // namespace sinew::cli
