// `sinew farm solve|status|cancel`: a shot's windows as a Slurm job array and a dependent blend
// (farm/farm.h; docs/farm.md).
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "cli/commands.h"
#include "cli/validators.h"
#include "core/error.h"
#include "farm/farm.h"
#include "farm/slurm.h"

namespace sinew::cli {
namespace {

// This binary's absolute path, which the batch scripts run by default.
std::string SelfPath() {
  char buf[4096];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof(buf) - 1);
  if (n <= 0) return "sinew";
  buf[n] = '\0';
  return buf;
}

std::string List(const std::vector<int>& v) {
  std::string s;
  for (int k : v) s += (s.empty() ? "" : " ") + std::to_string(k);
  return s;
}

// The options after -- parsed as `sinew solve` parses them (its own command definition, with a
// callback that does nothing), so a misspelt option or a bad value fails here, not in every task.
void CheckSolveArgs(const FarmSolveOptions& o) {
  CLI::App app;
  AddSolveCommand(app);
  app.get_subcommand("solve")->callback([] {});
  std::vector<std::string> args = {"solve", "--puppet", o.puppet_dir, "--shot", o.shot_dirs.front(),
                                   "--out", o.out_dir};
  args.insert(args.end(), o.solve_args.begin(), o.solve_args.end());
  std::reverse(args.begin(), args.end());  // CLI11 takes the arguments last first
  try {
    app.parse(args);
  } catch (const CLI::ParseError& e) {
    SINEW_THROW_INPUT() << "sinew solve options after --: " << e.what();
  }
}

void RunFarmSolve(FarmSolveOptions o) {
  const SlurmClient slurm = FindSlurm();
  if (o.sinew_command.empty()) o.sinew_command = SelfPath();
  o.Check();
  CheckSolveArgs(o);
  CheckSlurmController(slurm);
  const FarmSubmission r = SubmitFarmSolve(o, slurm);
  for (const FarmShotSubmission& s : r.shots) {
    std::printf("shot %s: %d window(s)", s.name.c_str(), s.num_windows);
    if (!s.note.empty()) {
      std::printf("; %s\n", s.note.c_str());
      continue;
    }
    std::printf("\n");
    if (!s.skipped_windows.empty())
      std::printf("  skipped window(s) %s: their checkpoints are there\n",
                  List(s.skipped_windows).c_str());
    if (!s.array_job.empty())
      std::printf("  window(s) %s: job array %s\n", List(s.submitted_windows).c_str(),
                  s.array_job.c_str());
    if (s.blend_in_array)
      std::printf("  blend: by the array's one task, after its windows\n");
    else if (!s.blend_job.empty())
      std::printf("  blend: job %s%s\n", s.blend_job.c_str(),
                  s.array_job.empty() ? "" : (" (afterok:" + s.array_job + ")").c_str());
    if (!s.facs_job.empty()) std::printf("  FACS baseline: job %s\n", s.facs_job.c_str());
    if (!s.eval_job.empty()) std::printf("  eval: job %s (after the solves)\n", s.eval_job.c_str());
  }
  std::printf(
      "wrote %s and the batch scripts under %s/farm/; follow with sinew farm status --out %s\n",
      r.manifest_path.c_str(), o.out_dir.c_str(), o.out_dir.c_str());
}

void PrintJob(const FarmJobState& j) {
  std::printf("  %s: %s",
              j.window >= 0 ? ("window " + std::to_string(j.window)).c_str() : j.name.c_str(),
              j.state.c_str());
  if (!j.detail.empty()) std::printf(" (%s)", j.detail.c_str());
  if (!j.job_id.empty()) std::printf(", job %s", j.job_id.c_str());
  if (j.state != "done" && j.state != "not submitted") std::printf(", log %s", j.log.c_str());
  std::printf("\n");
  if (!j.last_log_line.empty()) std::printf("    %s\n", j.last_log_line.c_str());
}

void RunFarmStatus(const std::string& out_dir, bool json) {
  std::unique_ptr<SlurmClient> slurm;
  std::string no_queue;
  try {
    slurm = std::make_unique<SlurmClient>(FindSlurm());
  } catch (const InputError& e) {
    no_queue = e.what();
  }
  const FarmStatus s = GetFarmStatus(out_dir, slurm.get());
  if (json) {
    std::printf("%s\n", s.ToJson().dump(1).c_str());
  } else {
    if (!no_queue.empty()) std::printf("queue not consulted: %s\n", no_queue.c_str());
    for (const FarmShotStatus& shot : s.shots) {
      std::map<std::string, int> count;
      for (const FarmJobState& w : shot.windows) ++count[w.state];
      std::string counts;
      for (const auto& [state, n] : count)
        counts += (counts.empty() ? "" : ", ") + std::to_string(n) + " " + state;
      std::printf("shot %s: %s; %d window(s): %s\n", shot.name.c_str(),
                  shot.complete ? "complete"
                  : shot.failed ? "FAILED"
                                : "in progress",
                  shot.num_windows, counts.c_str());
      for (const FarmJobState& w : shot.windows)
        if (w.state != "done") PrintJob(w);
      for (const FarmJobState& j : shot.jobs) PrintJob(j);
      if (shot.complete) std::printf("  curves: %s/curves.json\n", shot.solve_dir.c_str());
    }
    if (s.failed)
      std::printf("rerun the same sinew farm solve to resubmit what failed or was cancelled\n");
  }
  if (s.failed) throw ExitCode{1};
}

}  // namespace

void AddFarmCommand(CLI::App& app) {
  auto* farm = app.add_subcommand(
      "farm", "Solve shots on a Slurm cluster: windows as job arrays, a dependent blend");
  farm->require_subcommand(1);

  auto* solve = farm->add_subcommand(
      "solve",
      "Submit one job array per shot (a task per window) and a blend job after it; sinew solve "
      "options after -- go to every solve");
  auto o = std::make_shared<FarmSolveOptions>();
  solve->add_option("--puppet", o->puppet_dir, "puppet directory (sinew train)")->required();
  solve
      ->add_option("--shot", o->shot_dirs,
                   "shot directories (each with markers_head.c3d); repeatable")
      ->required();
  solve->add_option("--out", o->out_dir, "output folder on a filesystem every node shares")
      ->required();
  solve->add_option("--window", o->window.length, "frames per window (as sinew solve)")
      ->capture_default_str();
  solve->add_option("--overlap", o->window.overlap, "frames shared by neighbouring windows")
      ->capture_default_str();
  solve->add_flag("--facs", o->facs, "also solve the FACS-blendshape baseline (a job per shot)");
  solve->add_flag("--eval", o->eval,
                  "also run sinew eval against each shot's truth/ after the solves");
  solve->add_flag("--restart", o->restart, "solve every window again, ignoring their checkpoints");
  solve->add_option("--partition", o->partition, "Slurm partition (sbatch --partition)");
  solve->add_option("--time", o->time_limit,
                    "time limit of a window task (sbatch --time, e.g. 30 or 1:00:00)");
  solve->add_option("--blend-time", o->blend_time_limit,
                    "time limit of the blend, FACS and eval jobs (default: --time)");
  solve->add_option("--mem", o->memory, "memory per job (sbatch --mem, e.g. 4G)");
  solve->add_option("--account", o->account, "Slurm account (sbatch --account)");
  solve->add_option("--qos", o->qos, "Slurm quality of service (sbatch --qos)");
  solve
      ->add_option("--cpus-per-task", o->cpus_per_task,
                   "CPUs of each job; the solves use as many threads")
      ->capture_default_str()
      ->check(kPositive);
  solve
      ->add_option("--windows-per-task", o->windows_per_task,
                   "windows each array task solves, in parallel on its CPUs (a small cluster: "
                   "fewer task start-ups)")
      ->capture_default_str()
      ->check(kPositive);
  solve
      ->add_option("--sbatch-arg", o->sbatch_args,
                   "another sbatch option for every job (--opt=value); repeatable")
      ->allow_extra_args(false);
  solve->add_option("--sinew", o->sinew_command,
                    "how a node runs sinew (default: this binary), e.g. \"apptainer exec "
                    "/shared/sinew.sif sinew\"");
  solve
      ->add_option("--setup", o->setup_lines,
                   "a shell line each job runs first (e.g. \"module load sinew\"); repeatable")
      ->allow_extra_args(false);
  solve->add_option("solve_args", o->solve_args, "sinew solve options for every solve (after --)");
  solve->callback([o] { RunFarmSolve(*o); });

  auto* status = farm->add_subcommand("status",
                                      "Windows, blend, FACS and eval jobs of a farm folder: done, "
                                      "queued, running or failed (with the log)");
  auto out = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  status->add_option("--out", *out, "the sinew farm solve --out folder")->required();
  status->add_flag("--json", *json, "print the status as JSON");
  status->callback([out, json] { RunFarmStatus(*out, *json); });

  auto* cancel =
      farm->add_subcommand("cancel", "Cancel the queued and running jobs of a farm folder");
  auto cancel_out = std::make_shared<std::string>();
  auto names = std::make_shared<std::vector<std::string>>();
  cancel->add_option("--out", *cancel_out, "the sinew farm solve --out folder")->required();
  cancel->add_option("--shot", *names, "only these shots (their folder names); repeatable");
  cancel->callback([cancel_out, names] {
    const SlurmClient slurm = FindSlurm();
    const std::vector<std::string> ids = CancelFarm(*cancel_out, slurm, *names);
    if (ids.empty()) {
      std::printf("nothing queued or running\n");
      return;
    }
    std::printf("cancelled job(s)");
    for (const std::string& id : ids) std::printf(" %s", id.c_str());
    std::printf("; a rerun of sinew farm solve resubmits what did not finish\n");
  });
}

}  // namespace sinew::cli
