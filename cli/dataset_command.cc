// `sinew dataset import`: per-frame OBJs (or per-clip NPY) and one poses file of an imported
// actor → the dataset layout `sinew train` reads (model/dataset_import.h, docs/actor.md).
#include <cstdio>
#include <memory>

#include "cli/commands.h"
#include "model/dataset_import.h"

namespace sinew::cli {

void AddDatasetCommand(CLI::App& app) {
  auto* dataset = app.add_subcommand("dataset", "Build an actor's dynamic-scan dataset from a studio's files");
  dataset->require_subcommand(1);
  auto* cmd = dataset->add_subcommand(
      "import", "Per-frame meshes + poses -> dataset/ (clips/<clip>/meshes.npy, poses.json); validates every "
                "frame against the actor first");
  auto o = std::make_shared<DatasetImportOptions>();
  cmd->add_option("--actor", o->actor_dir, "actor package directory (actor.json)")->required();
  cmd->add_option("--meshes", o->meshes_pattern,
                  "mesh files, quoted pattern: 'clips/*/frame_*.obj' (clip = directory name) or 'clips/*/meshes.npy'")
      ->required();
  cmd->add_option("--poses", o->poses_path, "poses file (sinew.pose_import JSON: per clip, per frame jaw and eyes)")
      ->required();
  cmd->add_option("--out", o->out_dir, "output dataset directory")->required();
  cmd->add_option("--units", o->units, "units of the meshes (and pose translations unless the file says): mm, cm or m")
      ->capture_default_str();
  cmd->add_option("--threads", o->threads, "worker threads (0: all cores)")->capture_default_str();
  cmd->callback([o] {
    const DatasetImportSummary s = RunDatasetImport(*o);
    std::printf("dataset: %d clips, %d frames of %d vertices%s\n", s.clips, s.frames, s.vertices,
                s.derived_jaw_controls ? "; jaw controls derived (opening, lateral angle, protrusion)" : "");
    std::printf("wrote %s in %.1f s\n", o->out_dir.c_str(), s.seconds);
  });
}

}  // namespace sinew::cli
