// `sinew train`: builds a puppet from an actor package and its dynamic scans (DESIGN §5.4).
#include <cstdio>
#include <memory>
#include <string>

#include "cli/commands.h"
#include "model/training.h"

namespace sinew::cli {

void AddTrainCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("train", "Train a puppet (face model) from an actor and its dataset");
  auto o = std::make_shared<TrainOptions>();
  cmd->add_option("--actor", o->actor_dir, "actor package directory (actor.json)")->required()->check(CLI::ExistingDirectory);
  cmd->add_option("--dataset", o->dataset_dir, "dataset directory (dataset.json)")->required()->check(CLI::ExistingDirectory);
  cmd->add_option("--out", o->out_dir, "output puppet directory")->required();
  cmd->add_option("--holdout-clips", o->holdout_clips, "clips held out for validation")->capture_default_str();
  cmd->add_option("--threads", o->num_threads, "worker threads (0: all cores)")->capture_default_str();
  cmd->add_option("--ae-epochs", o->autoencoder.epochs, "autoencoder training epochs")->capture_default_str();
  cmd->add_option("--strain-mapping", o->strain_mapping,
                  "how the puppet's strains reach the strain basis: linear (E γ) or autoencoder (E AE'(γ))")
      ->transform(CLI::CheckedTransformer(std::map<std::string, StrainMapping>{
                      {"linear", StrainMapping::kLinear}, {"autoencoder", StrainMapping::kAutoencoder}}))
      ->capture_default_str();
  cmd->add_option("--ae-latent-fraction", o->ae_latent_fraction,
                  "autoencoder latent width as a fraction of each partition's muscles")
      ->capture_default_str();
  cmd->add_option("--ae-noise", o->autoencoder.noise_std,
                  "autoencoder denoising noise (std, in each muscle's training std)")
      ->capture_default_str();
  cmd->add_option("--ae-pair-fraction", o->autoencoder.pair_fraction,
                  "fraction of noisy inputs with one muscle of a mirrored pair disturbed (0: off)")
      ->capture_default_str();
  cmd->add_option("--locality-radius-mm", o->locality_radius_mm, "strain-basis locality radius (mm)")->capture_default_str();
  cmd->add_option("--strain-alternations", o->strain_alternations, "strain-basis solves (E / γ alternation)")->capture_default_str();
  cmd->add_option("--strain-refine-weight", o->strain_refine_weight,
                  "pull of the refined strains towards the measured ones (× trace(EᵀE)/S)")
      ->capture_default_str();
  cmd->add_option("--jaw-rbf-neurons", o->jaw_rbf.num_neurons, "neurons of the jaw proxy χ (§5.5)")
      ->capture_default_str();
  cmd->add_option("--prior-rank", o->prior_rank, "pseudo-inverse PCA rank")->capture_default_str();
  cmd->add_option("--facs-shapes", o->facs_shapes, "FACS-baseline shapes")->capture_default_str();
  cmd->callback([o] {
    o->Check();
    const TrainSummary s = RunTrain(*o);
    // "mean / max mm", or "-" for a stage that measures no vertex error (autoencoder, prior).
    auto stats = [](const VertexErrorStats& e) {
      char buf[64];
      if (e.count == 0) return std::string("-");
      std::snprintf(buf, sizeof(buf), "%.3f / %.3f mm", e.mean_mm(), e.max_mm);
      return std::string(buf);
    };
    for (const StageReport& st : s.stages) {
      std::printf("%-28s train %-18s  held-out %-18s  (%.1f s)\n", st.name.c_str(), stats(st.train).c_str(),
                  stats(st.holdout).c_str(), st.seconds);
    }
    std::printf("wrote %s (%d training, %d held-out frames) in %.1f s\n", o->out_dir.c_str(), s.train_frames,
                s.holdout_frames, s.seconds);
  });
}

}  // namespace sinew::cli
