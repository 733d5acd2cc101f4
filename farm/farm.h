#pragma once
// A solve split into Slurm jobs (DESIGN §2 `farm/`, §5.8; docs/farm.md): per shot one job array
// with a task per window, or per few windows (`sinew solve --window-index K,… --resume`, each
// writing its window checkpoints), one blend job that depends on the whole array (`afterok`;
// `sinew solve --blend`; an array of one task runs the whole solve and blends, without one),
// and on request a FACS-baseline job and an eval job after them. The window solves are the same
// function of the same inputs as in a local solve and the blend is the same pure function of the
// checkpoints, so the curves are bit-identical to a local `sinew solve` with the same options.
//
// Everything lives under one output folder, on a filesystem every node shares:
//
//   OUT/farm.json                      manifest: inputs, options, every submitted job
//   OUT/solve/<shot>/                  what `sinew solve --out` writes (curves, windows/, report)
//   OUT/facs/<shot>/                   the FACS baseline's solve (--facs)
//   OUT/eval/<shot>.json, <shot>.facs.json   sinew eval --json of them (--eval)
//   OUT/farm/<shot>/*.sbatch           the generated batch scripts, as submitted
//   OUT/farm/<shot>/logs/<job>.log     each task's log (window_007.log, blend.log, …)
//   OUT/farm/<shot>/exit/<job>         each task's exit status, written when it ends
//
// A rerun with the same inputs skips windows whose checkpoint is there and resubmits the others
// (failed, cancelled, preempted, never run); tasks are requeueable, and a requeued task resumes
// from its checkpoint if it had written one.

#include <string>
#include <vector>

#include "core/json.h"
#include "farm/slurm.h"
#include "solver/windows.h"

namespace sinew {

struct FarmSolveOptions {
  std::string puppet_dir;
  std::vector<std::string> shot_dirs;  // one job array per shot; names are their folder names
  std::string out_dir;
  WindowOptions window;  // --window / --overlap of every solve (length 240, overlap 24)
  // Further `sinew solve` options, verbatim, given to every window task, the blend and the FACS
  // baseline (not --puppet, --shot, --out, --window, --overlap, --window-index, --resume,
  // --blend, --baseline, --threads, --markers: the farm sets those).
  std::vector<std::string> solve_args;
  bool facs = false;  // also the FACS-blendshape baseline (one job per shot)
  bool eval = false;  // also `sinew eval` against the shot's truth/ after the solves
  // Resubmit every window and ignore their checkpoints (tasks run without --resume).
  bool restart = false;

  // Slurm: passed to sbatch as given ("" / 0: the cluster's default).
  std::string partition;         // --partition
  std::string time_limit;        // --time of each window task, e.g. "30" (minutes) or "2:00:00"
  std::string blend_time_limit;  // --time of the blend, FACS and eval jobs ("": time_limit)
  std::string memory;            // --mem per job, e.g. "4G"
  std::string account, qos;      // --account, --qos
  int cpus_per_task = 1;         // --cpus-per-task of each job; the solve's --threads follows it
  // Windows each array task solves, in parallel over its CPUs (consecutive among those
  // submitted). 1 on a farm with a CPU slot per window; more on a small cluster, where each task
  // then pays its start-up (loading the puppet, the pseudo-inverse) once for several windows.
  int windows_per_task = 1;
  std::vector<std::string> sbatch_args;  // more sbatch options, verbatim, for every job

  // How a node runs sinew: the command (default: this binary's absolute path), e.g.
  // "apptainer exec /shared/sinew.sif sinew"; and shell lines run before it ("module load sinew").
  std::string sinew_command;
  std::vector<std::string> setup_lines;

  void Check() const;  // Throws InputError naming the bad field.
};

// Where one shot's files are (absolute paths under OUT).
struct FarmShotPaths {
  std::string name, shot_dir, solve_dir, facs_dir, eval_file, facs_eval_file;
  std::string farm_dir, logs_dir, exit_dir;
  std::string LogPath(const std::string& job) const;   // logs/<job>.log
  std::string ExitPath(const std::string& job) const;  // exit/<job>
};
FarmShotPaths ShotPaths(const std::string& out_dir,
                        const std::string& name,
                        const std::string& shot_dir);

// "window_007": the log and exit name of a window task.
std::string WindowJobName(int window);

// The batch scripts (pure functions of their inputs, written into OUT/farm/<shot>/).
struct FarmScriptInputs {
  const FarmSolveOptions* options = nullptr;
  FarmShotPaths paths;
  std::string puppet_dir;    // absolute
  std::vector<int> windows;  // the windows the array solves
  bool resume = true;
  std::string dependency;  // e.g. "afterok:123" ("": none)
};
// The windows of `windows` in tasks of `per_task` consecutive entries: task → its windows. A
// task's array index is its first window, which also names its log and exit file.
std::vector<std::vector<int>> WindowTasks(const std::vector<int>& windows, int per_task);
// Each window task solves its windows (task SLURM_ARRAY_TASK_ID = its first window) into
// solve/<shot>/windows.
std::string WindowArrayScript(const FarmScriptInputs& in);
// Blends the checkpoints into solve/<shot>/ (curves.json, …).
std::string BlendScript(const FarmScriptInputs& in);
// The FACS baseline into facs/<shot>/.
std::string FacsScript(const FarmScriptInputs& in);
// sinew eval --json of the solve (and the FACS solve when options->facs) into eval/.
std::string EvalScript(const FarmScriptInputs& in);

// A word for a POSIX shell: unchanged when it is plain, single-quoted otherwise.
std::string ShellQuote(const std::string& word);

// What a submission did for one shot.
struct FarmShotSubmission {
  std::string name;
  int num_windows = 0;
  std::vector<int> skipped_windows;                      // checkpoints already there
  std::vector<int> submitted_windows;                    // in the array
  std::string array_job, blend_job, facs_job, eval_job;  // "" when not submitted
  // The array is one task, which blends: blend_job is array_job and no blend job was submitted.
  bool blend_in_array = false;
  // Why nothing was submitted for the shot ("" when something was): still queued, complete.
  std::string note;
};
struct FarmSubmission {
  std::vector<FarmShotSubmission> shots;
  std::string manifest_path;
};

// Writes the scripts and the manifest and submits with sbatch. Throws InputError for bad inputs
// (a missing shot, markers or puppet, two shots of one name, a shot without truth/ with
// --eval) before anything is submitted; a shot whose jobs are still queued is left alone.
FarmSubmission SubmitFarmSolve(const FarmSolveOptions& options, const SlurmClient& slurm);

// The state of one job of the farm (a window task, the blend, FACS, eval).
struct FarmJobState {
  std::string name;  // window_003, blend, facs, eval
  int window = -1;   // for window tasks
  // done, pending, running, failed, cancelled, not run, not submitted
  std::string state;
  std::string detail;         // Slurm's state and reason, the exit status, what it waits for
  std::string job_id;         // the Slurm job (array task as "123_4")
  std::string log;            // its log file (absolute)
  std::string last_log_line;  // for failures: the last line of the log
};
struct FarmShotStatus {
  std::string name, solve_dir;
  int num_windows = 0;
  std::vector<FarmJobState> windows;  // one per window
  std::vector<FarmJobState> jobs;     // blend, facs, eval (those the farm runs for the shot)
  bool complete = false;              // curves written and every requested job done
  bool failed = false;                // something failed, was cancelled or cannot run
};
struct FarmStatus {
  std::string out_dir;
  std::vector<FarmShotStatus> shots;
  bool complete = false, failed = false;
  Json ToJson() const;
};

// The farm's state from its files (checkpoints, exit statuses, logs) and, when `slurm` is given,
// the queue. InputError when OUT has no farm.json.
FarmStatus GetFarmStatus(const std::string& out_dir, const SlurmClient* slurm);

// Cancels the live jobs of every shot (or of those named); returns the job ids cancelled.
std::vector<std::string> CancelFarm(const std::string& out_dir,
                                    const SlurmClient& slurm,
                                    const std::vector<std::string>& shot_names = {});

}  // namespace sinew
