// `sinew synth actor|shot`: the synthetic actor and shot generator (DESIGN §6).
#include <cstdio>
#include <memory>

#include "cli/commands.h"
#include "core/error.h"
#include "core/file.h"
#include "review/image_io.h"
#include "synth/ict_world.h"
#include "synth/obj_export.h"
#include "synth/plates.h"
#include "synth/synth_actor.h"
#include "synth/synth_character.h"
#include "synth/synth_shot.h"

namespace sinew::cli {

void AddSynthCommand(CLI::App& app) {
  auto* synth = app.add_subcommand("synth", "Generate the synthetic actor and shots with ground truth");
  synth->require_subcommand(1);

  auto* actor = synth->add_subcommand("actor", "Write a synthetic actor package and its dynamic-scan dataset");
  auto a = std::make_shared<synth::SynthActorOptions>();
  actor->add_option("--out", a->out_dir, "output directory (gets actor/ and dataset/)")->required();
  actor->add_option("--vertices", a->face.vertices, "approximate skin vertex count")->capture_default_str();
  actor->add_option("--muscles", a->face.muscles, "muscle curves")->capture_default_str();
  actor->add_option("--markers", a->face.markers, "painted markers")->capture_default_str();
  actor->add_option("--frames", a->frames, "dataset frames over all clips")->capture_default_str();
  actor->add_option("--seed", a->face.seed, "random seed")->capture_default_str();
  actor->add_option("--triangulation", a->face.triangulation,
                    "grid cell split: 0 alternating, 1 uniform, 2 random")->capture_default_str();
  actor->add_option("--nose-scale", a->face.shape.nose_scale, "face proportions: nose")->capture_default_str();
  actor->add_option("--chin-scale", a->face.shape.chin_scale, "face proportions: chin")->capture_default_str();
  actor->add_option("--face-width-mm", a->face.shape.half_width_mm, "half width of the head")->capture_default_str();
  actor->add_option("--eye-spacing-mm", a->face.shape.eye_spacing_mm, "eye centre distance from the midline")->capture_default_str();
  actor->add_option("--threads", a->threads, "worker threads (0: all cores)")->capture_default_str();
  auto face = std::make_shared<std::string>("synthetic");
  auto ict = std::make_shared<synth::IctActorOptions>();
  actor->add_option("--face", *face,
                    "synthetic (sinew's generated face) or ict (the real-face world on the ICT-FaceKit head: "
                    "writes a studio-style delivery for actor/dataset import)")
      ->check(CLI::IsMember({"synthetic", "ict"}))
      ->capture_default_str();
  actor->add_option("--ict", ict->world.ict_dir, "--face ict: the ICT-FaceKit folder");
  actor->add_option("--person", ict->world.person_seed,
                    "--face ict: the person (seed of the identity weights; 0: ICT's generic head)")
      ->capture_default_str();
  auto variant = std::make_shared<std::string>();
  actor->add_option("--variant", *variant,
                    "proportion preset: template (default face) or B (a second face; random triangulation "
                    "unless --triangulation is given); other proportion options then apply on top");
  actor->callback([a, variant, actor, face, ict] {
    if (*face == "ict") {
      ict->out_dir = a->out_dir;
      ict->frames = actor->count("--frames") ? a->frames : 3000;
      ict->seed = actor->count("--seed") ? a->face.seed : ict->seed;
      ict->threads = a->threads;
      synth::RunIctActor(*ict);
      std::printf("wrote the ICT world's delivery to %s/delivery (head.obj, head_parts.json, landmarks.json, "
                  "jaw_open.obj, poses.json, clips/) and %s/world.json\n",
                  a->out_dir.c_str(), a->out_dir.c_str());
      return;
    }
    if (!variant->empty()) {
      synth::SynthActorOptions given = *a;
      a->face.shape = synth::FaceShapeVariant(*variant);
      if (actor->count("--triangulation") == 0 && *variant != "template") a->face.triangulation = 2;
      if (actor->count("--nose-scale")) a->face.shape.nose_scale = given.face.shape.nose_scale;
      if (actor->count("--chin-scale")) a->face.shape.chin_scale = given.face.shape.chin_scale;
      if (actor->count("--face-width-mm")) a->face.shape.half_width_mm = given.face.shape.half_width_mm;
      if (actor->count("--eye-spacing-mm")) a->face.shape.eye_spacing_mm = given.face.shape.eye_spacing_mm;
    }
    const synth::SynthActorSummary s = synth::RunSynthActor(*a);
    std::printf("actor: %d vertices, %d triangles, %d muscle curves, %d markers (%d stable), %d actuators\n",
                s.vertices, s.faces, s.muscles, s.markers, s.stable_markers, s.actuators);
    std::printf("dataset: %d clips, %d frames in %.1f s\n", s.clips, s.frames, s.seconds);
    std::printf("wrote %s/actor and %s/dataset\n", a->out_dir.c_str(), a->out_dir.c_str());
  });

  auto* character = synth->add_subcommand(
      "character", "Write a synthetic actor-character pair: the actor, its dataset, the character package, "
                   "guide-shape pairs and a held-out performance with the character's ground truth");
  auto c = std::make_shared<synth::SynthCharacterOptions>();
  auto morph = std::make_shared<std::string>("stylised");
  character->add_option("--out", c->out_dir, "output directory (gets actor/, dataset/, character/, guides/, holdout/)")
      ->required();
  character->add_option("--vertices", c->face.vertices, "approximate skin vertex count")->capture_default_str();
  character->add_option("--frames", c->frames, "actor dataset frames over all clips")->capture_default_str();
  character->add_option("--holdout-frames", c->holdout_frames, "held-out performance frames")->capture_default_str();
  character->add_option("--seed", c->face.seed, "random seed of the actor")->capture_default_str();
  character->add_option("--holdout-seed", c->holdout_seed, "random seed of the held-out performance")
      ->capture_default_str();
  character->add_option("--morph", *morph, "the character's proportions: stylised, extreme or identity")
      ->capture_default_str();
  character->add_option("--eye-scale", c->morph.eye_scale, "morph: eye regions scaled by this");
  character->add_option("--mouth-width-scale", c->morph.mouth_width_scale, "morph: mouth widened by this");
  character->add_option("--jaw-length-mm", c->morph.jaw_length_mm, "morph: the jaw longer by this");
  character->add_option("--guides", c->guides, "guide-shape pairs (0..10)")->capture_default_str();
  character->add_option("--threads", c->threads, "worker threads (0: all cores)")->capture_default_str();
  character->add_option("--face", c->source,
                        "synthetic (sinew's generated face) or ict (the real-face world: ICT person --person as the "
                        "actor, imported from its delivery; person --character-person with the morph as the character)")
      ->check(CLI::IsMember({"synthetic", "ict"}))
      ->capture_default_str();
  character->add_option("--ict", c->ict_dir, "--face ict: the ICT-FaceKit folder");
  character->add_option("--person", c->person, "--face ict: the actor's person (identity seed)")->capture_default_str();
  character->add_option("--character-person", c->character_person, "--face ict: the character's person (identity seed)")
      ->capture_default_str();
  character->callback([c, morph, character] {
    const synth::SynthCharacterOptions given = *c;
    c->morph = synth::CharacterMorphPreset(*morph);
    if (character->count("--eye-scale")) c->morph.eye_scale = given.morph.eye_scale;
    if (character->count("--mouth-width-scale")) c->morph.mouth_width_scale = given.morph.mouth_width_scale;
    if (character->count("--jaw-length-mm")) c->morph.jaw_length_mm = given.morph.jaw_length_mm;
    const synth::SynthCharacterSummary s = synth::RunSynthCharacter(*c);
    std::printf("pair: %d vertices, %d dataset frames, %d guide pairs, %d held-out frames in %.1f s\n", s.vertices,
                s.dataset_frames, s.guides, s.holdout_frames, s.seconds);
    std::printf("wrote %s/{actor,dataset,character,guides,holdout}\n", c->out_dir.c_str());
  });

  auto* preview = synth->add_subcommand("preview", "Render frontal previews of a synthetic actor's expressions");
  auto p_actor = std::make_shared<std::string>(), p_out = std::make_shared<std::string>();
  auto p_size = std::make_shared<int>(640);
  preview->add_option("--actor", *p_actor, "synthetic actor (the synth actor --out directory)")->required();
  preview->add_option("--out", *p_out, "output directory for PNGs")->required();
  preview->add_option("--size", *p_size, "image height in pixels")->capture_default_str();
  preview->callback([p_actor, p_out, p_size] {
    const synth::SynthFace face(synth::ReadSynthFaceOptions(JoinPath(synth::ResolveActorDir(*p_actor), "synth.json")));
    MakeDirectories(*p_out);
    const Camera front = synth::MakePreviewCamera(*p_size * 3 / 4, *p_size);
    synth::PlateOptions plate;
    plate.noise_sigma = 0;
    std::vector<cv::Mat> images;
    for (const std::string& name : synth::PreviewExpressionNames()) {
      const synth::FaceState s = synth::PreviewExpression(face, name);
      images.push_back(synth::RenderPlate(face, face.Evaluate(s), face.JointTransforms(s), Rigid3d(), front, plate, 0));
      WritePlate(JoinPath(*p_out, name + ".png"), images.back());
      std::printf("wrote %s\n", JoinPath(*p_out, name + ".png").c_str());
    }
    cv::Mat sheet;
    cv::hconcat(images, sheet);
    WritePlate(JoinPath(*p_out, "expressions.png"), sheet);
    std::printf("wrote %s\n", JoinPath(*p_out, "expressions.png").c_str());
  });

  auto* shot = synth->add_subcommand("shot", "Write a held-out synthetic HMC shot with ground truth");
  auto s = std::make_shared<synth::SynthShotOptions>();
  shot->add_option("--actor", s->actor_dir, "synthetic actor (the synth actor --out directory)");
  auto shot_face = std::make_shared<std::string>("synthetic");
  auto ict_shot = std::make_shared<synth::IctShotOptions>();
  shot->add_option("--face", *shot_face, "synthetic, or ict: a held-out shot of the ICT world as labelled C3D markers")
      ->check(CLI::IsMember({"synthetic", "ict"}))
      ->capture_default_str();
  shot->add_option("--world", ict_shot->world_dir, "--face ict: the ICT world (sinew synth actor --face ict --out)");
  shot->add_option("--noise-mm", ict_shot->noise_mm, "--face ict: 3D marker noise (sigma, mm)")->capture_default_str();
  shot->add_option("--out", s->out_dir, "output shot directory")->required();
  shot->add_option("--frames", s->frames, "shot length")->capture_default_str();
  shot->add_option("--cameras", s->cameras, "HMC cameras: 2 or 4")->capture_default_str();
  shot->add_option("--noise-px", s->noise_px, "2D track noise (sigma, pixels)")->capture_default_str();
  shot->add_option("--dropout", s->dropout, "fraction of visible samples dropped (bursts)")->capture_default_str();
  shot->add_option("--outliers", s->outliers, "fraction of samples displaced 8-40 px")->capture_default_str();
  shot->add_option("--swaps", s->swaps, "fraction of samples with swapped labels")->capture_default_str();
  shot->add_option("--slip-mm", s->slip_mm, "helmet slip amplitude (mm)")->capture_default_str();
  shot->add_option("--seed", s->seed, "random seed (use one unlike the actor's)")->capture_default_str();
  shot->add_flag("--plates", s->plates, "render grayscale plates");
  shot->add_option("--plate-format", s->plate_format, "png or exr")->capture_default_str();
  shot->add_option("--width", s->width, "plate width (pixels)")->capture_default_str();
  shot->add_option("--height", s->height, "plate height (pixels)")->capture_default_str();
  shot->add_option("--threads", s->threads, "worker threads (0: all cores)")->capture_default_str();
  shot->add_option("--markers", s->markers_file,
                   "painted markers from this markers.json on the same skin (e.g. an imported actor's)");
  shot->callback([s, shot, shot_face, ict_shot] {
    if (*shot_face == "ict") {
      ict_shot->out_dir = s->out_dir;
      ict_shot->markers_path = s->markers_file;
      if (shot->count("--frames")) ict_shot->frames = s->frames;
      if (shot->count("--seed")) ict_shot->seed = s->seed;
      ict_shot->dropout = shot->count("--dropout") ? s->dropout : 0.0;
      ict_shot->outliers = s->outliers;
      ict_shot->swaps = s->swaps;
      ict_shot->threads = s->threads;
      synth::RunIctShot(*ict_shot);
      std::printf("wrote %s: truth/ and delivery/markers.c3d with delivery/name_map.json (for sinew shot import)\n",
                  s->out_dir.c_str());
      return;
    }
    if (s->actor_dir.empty()) SINEW_THROW_INPUT() << "--actor: the synthetic actor is required";
    const synth::SynthShotSummary r = synth::RunSynthShot(*s);
    std::printf("shot: %d frames, %d cameras, %d markers; visible samples %.1f%%, dropped %.2f%%, "
                "outliers %.2f%%, swapped %.2f%%\n",
                r.frames, r.cameras, r.markers, 100.0 * r.visible_rate, 100.0 * r.dropout_rate,
                100.0 * r.outlier_rate, 100.0 * r.swap_rate);
    if (r.plates > 0) std::printf("plates: %d images\n", r.plates);
    std::printf("wrote %s in %.1f s\n", s->out_dir.c_str(), r.seconds);
  });

  auto* exp = synth->add_subcommand("export-obj",
                                    "Write a synthetic actor and dataset as plain OBJs, landmarks and poses "
                                    "(what sinew actor/dataset import read)");
  auto e = std::make_shared<synth::ObjExportOptions>();
  exp->add_option("--actor", e->synth_dir, "synthetic actor (the synth actor --out directory)")->required();
  exp->add_option("--out", e->out_dir, "output directory")->required();
  exp->add_option("--units", e->units, "units of the written files: mm, cm or m")->capture_default_str();
  exp->add_option("--threads", e->threads, "worker threads (0: all cores)")->capture_default_str();
  exp->callback([e] {
    const synth::ObjExportSummary r = synth::RunObjExport(*e);
    std::printf("exported %d clips, %d frames of %d vertices to %s\n", r.clips, r.frames, r.vertices,
                e->out_dir.c_str());
  });
}

}  // namespace sinew::cli
