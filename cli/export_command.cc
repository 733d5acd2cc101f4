// `sinew export`: a solve as an interchange file (DESIGN §4 "Solve"; export/gltf.h).
#include <cstdio>
#include <memory>

#include "cli/commands.h"
#include "core/error.h"
#include "core/file.h"
#include "core/json.h"
#include "export/curves.h"
#include "export/gltf.h"
#include "model/actor.h"
#include "model/puppet.h"

namespace sinew::cli {
namespace {

struct ExportArgs {
  std::string puppet_dir, solve_dir, actor_dir, out_path, format = "gltf", interpolation = "linear";
  bool any_puppet = false;
};

void RunExport(const ExportArgs& a) {
  GltfExportOptions options;
  options.interpolation = GltfInterpolationFromString(a.interpolation);
  options.Check();
  if (a.format != "gltf") SINEW_THROW_INPUT() << "--format: expected gltf, got '" << a.format << "'";
  const Puppet puppet = ReadPuppet(a.puppet_dir);
  const std::string curves_path = JoinPath(a.solve_dir, "curves.json");
  const Curves curves = ReadCurvesJson(curves_path);
  // A solve of another puppet has the same channel names but means another face.
  if (!a.any_puppet && curves.provenance.contains("puppet_hash") && curves.provenance["puppet_hash"].is_string()) {
    const std::string hash = curves.provenance["puppet_hash"].get<std::string>();
    if (hash != puppet.content_hash) {
      SINEW_THROW_INPUT() << curves_path << ": provenance.puppet_hash " << hash << " is not the puppet's "
                          << puppet.content_hash << " (solved with another puppet; --any-puppet exports anyway)";
    }
  }
  const SolveAnimation animation = SolveAnimationFromCurves(puppet, curves, curves_path);
  std::vector<RigidPart> parts;
  if (!a.actor_dir.empty()) {
    const Actor actor = ReadActor(a.actor_dir);
    if (actor.num_vertices() != puppet.num_vertices()) {
      SINEW_THROW_INPUT() << a.actor_dir << ": the actor has " << actor.num_vertices() << " vertices, the puppet "
                          << puppet.num_vertices();
    }
    parts = actor.parts;
  }
  Json provenance = {{"sinew_version", SINEW_VERSION}, {"puppet", a.puppet_dir}, {"solve", a.solve_dir},
                     {"curves_provenance", curves.provenance}};
  if (!a.actor_dir.empty()) provenance["actor"] = a.actor_dir;
  const std::string dir = DirName(a.out_path);
  if (!IsDirectory(dir)) MakeDirectories(dir);
  WriteGltf(a.out_path, puppet, parts, animation, options, provenance);
  std::printf("wrote %s: %d frames at %g fps from frame %d, %d vertices, %d morph targets, %zu rigid parts\n",
              a.out_path.c_str(), animation.num_frames(), animation.fps, animation.first_frame,
              puppet.num_vertices(), int(GltfMorphTargetNames(puppet).size()), parts.size());
}

}  // namespace

void AddExportCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("export", "Export a solve for other tools (glTF 2.0 binary with skin, morphs, animation)");
  auto a = std::make_shared<ExportArgs>();
  cmd->add_option("--puppet", a->puppet_dir, "puppet directory (sinew train)")->required();
  cmd->add_option("--solve", a->solve_dir, "solve directory with curves.json (sinew solve --out)")->required();
  cmd->add_option("--out", a->out_path, "output file, e.g. shot.glb")->required();
  cmd->add_option("--format", a->format, "output format: gltf (binary .glb, metres, +Y up)")->capture_default_str();
  cmd->add_option("--actor", a->actor_dir, "actor package: adds its rigid parts (teeth, eyes) on their joints");
  cmd->add_option("--interpolation", a->interpolation, "between frames: linear or step (exact at frames either way)")
      ->capture_default_str();
  cmd->add_flag("--any-puppet", a->any_puppet, "export even if curves.json names another puppet's hash");
  cmd->callback([a] { RunExport(*a); });
}

}  // namespace sinew::cli
