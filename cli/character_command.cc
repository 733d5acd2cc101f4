// `sinew character build` and `sinew transfer`: actor-to-character transfer (paper §7.3, issue 25).
#include <cstdio>
#include <memory>

#include "character/character_build.h"
#include "character/evaluate.h"
#include "character/preview.h"
#include "character/transfer.h"
#include "cli/commands.h"

namespace sinew::cli {

void AddCharacterCommand(CLI::App& app) {
  auto* character = app.add_subcommand("character", "Build a character puppet that shares an actor's strain space");
  character->require_subcommand(1);
  auto* build = character->add_subcommand(
      "build", "From an actor (package, dataset, puppet) and a character (neutral, teeth, eyes, landmarks, weight "
               "maps, guide shapes): shape transfer of the actor's scans and the character's puppet trained on the "
               "actor's strains, with the actor's autoencoders");
  auto o = std::make_shared<CharacterBuildOptions>();
  build->add_option("--actor", o->actor_dir, "actor package (actor.json)")->required()->check(CLI::ExistingDirectory);
  build->add_option("--dataset", o->dataset_dir, "the actor's dataset (dataset.json)")->required()->check(CLI::ExistingDirectory);
  build->add_option("--puppet", o->puppet_dir, "the actor's puppet (puppet.json)")->required()->check(CLI::ExistingDirectory);
  build->add_option("--character", o->character_dir, "character package (character.json)")->required()->check(CLI::ExistingDirectory);
  build->add_option("--guides", o->guides_dir, "guide-shape pairs (guides.json); none when absent")->check(CLI::ExistingDirectory);
  build->add_option("--out", o->out_dir, "output directory (puppet/, actor/, build_report.json)")->required();
  build->add_flag("--keep-dataset", o->keep_dataset, "keep the transferred dataset in OUT/dataset");
  build->add_option("--cage-points", o->transfer.cage_points, "whole-head cage points (besides landmarks and teeth)")
      ->capture_default_str();
  build->add_option("--region-cage-points", o->transfer.region_cage_points, "cage points per region (eyes, mouth)")
      ->capture_default_str();
  auto no_regions = std::make_shared<bool>(false), no_guides = std::make_shared<bool>(false);
  build->add_flag("--no-regions", *no_regions, "the whole-head warp alone (no eye and mouth correspondences)");
  build->add_flag("--no-guides", *no_guides, "ignore the guide shapes");
  build->add_flag("--linear-warp", o->transfer.linear_warp,
                  "carry displacements through the warp's Jacobian at the neutral (fast at paper scale)");
  build->add_flag("--pivot-from-guides", o->transfer.pivot_from_guides,
                  "fit the jaw pivot to the guides whose jaw turns (default: the warp's pivot)");
  build->add_option("--guide-ridge", o->transfer.guide_ridge, "ridge of the guide weights (relative)")->capture_default_str();
  build->add_option("--distortion-warn", o->transfer.distortion_warn,
                    "warn when the correspondence stretches the face locally by more than this")
      ->capture_default_str();
  build->add_option("--distortion-limit", o->transfer.distortion_limit,
                    "refuse a character whose correspondence stretches the face locally by more than this")
      ->capture_default_str();
  build->add_option("--strains", o->strains,
                    "the actor's strains of each scan: fitted (the actor puppet's fit) or measured (its curves)")
      ->check(CLI::IsMember({"fitted", "measured"}))
      ->capture_default_str();
  build->add_option("--strain-alternations", o->strain_alternations,
                    "strain-basis solves of the character's training (1: against the actor's strains exactly)")
      ->capture_default_str();
  build->add_option("--holdout-clips", o->train.holdout_clips, "clips held out of the character's training")
      ->capture_default_str();
  build->add_option("--threads", o->transfer.threads, "worker threads (0: all cores)")->capture_default_str();
  build->callback([o, no_regions, no_guides] {
    o->transfer.use_regions = !*no_regions;
    o->transfer.use_guides = !*no_guides;
    o->Check();
    const CharacterBuildSummary s = RunCharacterBuild(*o);
    std::printf("correspondence: median size change %.3f, local stretch %.3f (warning above %.2f)%s\n",
                s.distortion.median_scale, s.distortion.worst(), o->transfer.distortion_warn,
                s.warned ? " WARNING" : "");
    std::printf("transferred %d frames in %d clips with %d guide pairs in %.1f s; trained in %.1f s\n", s.frames,
                s.clips, s.guides, s.transfer_seconds, s.train_seconds);
    std::printf("wrote %s (puppet %s)\n", o->out_dir.c_str(), s.puppet_hash.c_str());
  });

  auto* eval = character->add_subcommand(
      "eval", "Accuracy on held-out truth: sinew's transfer (the actor's puppet fitted to the actor's meshes, "
              "the character's puppet at the same pose and strains) against deformation transfer");
  auto e = std::make_shared<CharacterEvalOptions>();
  auto e_out = std::make_shared<std::string>();
  eval->add_option("--actor-puppet", e->actor_puppet_dir, "the actor's puppet")->required()->check(CLI::ExistingDirectory);
  eval->add_option("--character", e->character_dir, "a `sinew character build` output")->required()->check(CLI::ExistingDirectory);
  eval->add_option("--character-package", e->character_package, "the character package (character.json)")
      ->required()
      ->check(CLI::ExistingDirectory);
  eval->add_option("--holdout", e->holdout_dir, "held-out frames: actor_meshes.npy and character_meshes.npy (truth)")
      ->required()
      ->check(CLI::ExistingDirectory);
  eval->add_option("--max-frames", e->max_frames, "at most this many evenly strided frames (0: all)")->capture_default_str();
  eval->add_option("--actor", e->actor_dir, "the actor package: also the shape transfer alone (no puppet)")
      ->check(CLI::ExistingDirectory);
  eval->add_option("--guides", e->guides_dir, "with --actor: the guide pairs of the shape transfer")->check(CLI::ExistingDirectory);
  eval->add_option("--cage-points", e->transfer.cage_points, "with --actor: whole-head cage points")->capture_default_str();
  eval->add_option("--region-cage-points", e->transfer.region_cage_points, "with --actor: cage points per region")
      ->capture_default_str();
  eval->add_option("--fit-vertices", e->fit.max_fit_vertices, "face-mask vertices of the actor fit (0: all)")
      ->capture_default_str();
  eval->add_option("--fit-alternations", e->fit.alternations, "extra pose/strain rounds of the actor fit")
      ->capture_default_str();
  eval->add_option("--guide-ridge", e->transfer.guide_ridge, "with --actor: ridge of the guide weights")->capture_default_str();
  auto e_no_regions = std::make_shared<bool>(false);
  eval->add_flag("--no-regions", *e_no_regions, "with --actor: the whole-head warp alone");
  eval->add_flag("--linear-warp", e->transfer.linear_warp, "with --actor: the warp's Jacobian at the neutral");
  eval->add_flag("--pivot-from-guides", e->transfer.pivot_from_guides, "with --actor: fit the jaw pivot to the guides");
  eval->add_option("--report", *e_out, "write the figures as JSON here");
  eval->add_option("--threads", e->threads, "worker threads (0: all cores)")->capture_default_str();
  eval->callback([e, e_out, e_no_regions] {
    e->transfer.use_regions = !*e_no_regions;
    const CharacterEvalSummary s = EvaluateCharacterTransfer(*e);
    auto row = [](const char* name, const TransferErrors& t) {
      std::printf("%-22s mean %.3f mm  max %.3f mm  mouth mean %.3f mm  mouth max %.3f mm\n", name, t.mean_mm,
                  t.max_mm, t.mouth_mean_mm, t.mouth_max_mm);
    };
    std::printf("%d frames, %d face vertices (%d mouth); actor fit %.3f mm mean\n", s.frames, s.face_vertices,
                s.mouth_vertices, s.fit_mean_mm);
    row("sinew", s.sinew);
    row("deformation transfer", s.deformation_transfer);
    if (s.has_shape_transfer) row("shape transfer alone", s.shape_transfer);
    std::printf("ratio (mean): %.3f\n", s.deformation_transfer.mean_mm > 0 ? s.sinew.mean_mm / s.deformation_transfer.mean_mm : 0.0);
    if (!e_out->empty()) {
      Json j = MakeJsonDocument("sinew.character_eval", 1);
      j["result"] = s.ToJson();
      WriteJson(*e_out, j);
    }
  });

  auto* preview = character->add_subcommand(
      "preview", "PNGs of held-out frames: actor, character truth, sinew's transfer and deformation transfer side by "
                 "side, the transfers coloured by their error");
  auto p = std::make_shared<CharacterPreviewOptions>();
  preview->add_option("--actor-puppet", p->eval.actor_puppet_dir, "the actor's puppet")->required()->check(CLI::ExistingDirectory);
  preview->add_option("--character", p->eval.character_dir, "a `sinew character build` output")
      ->required()
      ->check(CLI::ExistingDirectory);
  preview->add_option("--character-package", p->eval.character_package, "the character package")
      ->required()
      ->check(CLI::ExistingDirectory);
  preview->add_option("--holdout", p->eval.holdout_dir, "held-out frames with the character's truth")
      ->required()
      ->check(CLI::ExistingDirectory);
  preview->add_option("--frames", p->frames, "held-out frames to draw")->required()->delimiter(',');
  preview->add_option("--out", p->out_dir, "output directory (frame_%06d.png)")->required();
  preview->add_option("--height", p->height, "panel height in pixels")->capture_default_str();
  preview->add_option("--error-scale-mm", p->error_scale_mm, "error drawn fully red (mm)")->capture_default_str();
  preview->callback([p] {
    for (const std::string& f : RenderCharacterPreview(*p)) std::printf("wrote %s\n", f.c_str());
  });

  auto* transfer = app.add_subcommand(
      "transfer", "Drive a character puppet (a character build) with an actor's solve: curves, meshes, glTF");
  auto t = std::make_shared<TransferOptions>();
  transfer->add_option("--character", t->character_dir, "a `sinew character build` output directory")
      ->required()
      ->check(CLI::ExistingDirectory);
  transfer->add_option("--curves", t->curves_path, "the actor's curves.json or solve folder")->required()->check(CLI::ExistingPath);
  transfer->add_option("--out", t->out_dir, "output directory (curves.json, meshes.npy, animation.glb)")->required();
  auto no_meshes = std::make_shared<bool>(false), no_gltf = std::make_shared<bool>(false);
  transfer->add_flag("--no-meshes", *no_meshes, "do not write meshes.npy");
  transfer->add_flag("--no-gltf", *no_gltf, "do not write animation.glb");
  transfer->add_option("--obj-every", t->obj_every, "write every k-th frame as meshes/%06d.obj (0: none)")
      ->capture_default_str();
  transfer->add_option("--batch-frames", t->batch_frames, "frames per evaluation batch")->capture_default_str();
  transfer->add_option("--threads", t->threads, "worker threads (0: all cores)")->capture_default_str();
  transfer->callback([t, no_meshes, no_gltf] {
    t->write_meshes = !*no_meshes;
    t->write_gltf = !*no_gltf;
    t->Check();
    const TransferSummary s = RunTransfer(*t);
    std::printf("transferred %d frames x %d vertices: evaluation %.3f s (%.0f frames/s), %.1f s in all\n", s.frames,
                s.vertices, s.evaluate_seconds, s.fps(), s.seconds);
    std::printf("wrote %s\n", t->out_dir.c_str());
  });
}

}  // namespace sinew::cli
