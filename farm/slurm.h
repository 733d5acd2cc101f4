#pragma once
// Slurm through its own command-line clients (sbatch, squeue, scancel, scontrol), run as child
// processes without a shell. Nothing here links against Slurm, so sinew builds and runs where
// Slurm is not installed; FindSlurm() says what is missing.

#include <string>
#include <vector>

namespace sinew {

struct ProgramResult {
  int exit_code = -1;  // the exit status; 128 + N when killed by signal N; 127 when not started
  std::string out, err;
};

// Runs argv[0] (an absolute path, or a name looked up on PATH) with `argv`, stdin from
// /dev/null, and returns its exit status, stdout and stderr.
ProgramResult RunProgram(const std::vector<std::string>& argv);

// The absolute path of `name` on PATH, or "" when it is not there.
std::string FindOnPath(const std::string& name);

// The clients sinew uses.
struct SlurmClient {
  std::string sbatch, squeue, scancel, scontrol;
};

// Finds the clients on PATH. InputError naming the missing ones and how to install them
// (Debian: slurm-wlm; a one-node cluster: scripts/slurm-local.sh) when any is absent.
SlurmClient FindSlurm();

// The controller answers (`scontrol ping`); InputError with Slurm's own message otherwise.
void CheckSlurmController(const SlurmClient& slurm);

// `sbatch --parsable ARGS SCRIPT`: the job id. InputError with sbatch's message (a bad partition,
// memory or time limit) naming the script when it fails.
std::string SubmitBatch(const SlurmClient& slurm,
                        const std::vector<std::string>& args,
                        const std::string& script_path);

// One job, or one task of a job array, as squeue lists it.
struct SlurmTaskState {
  std::string job_id;     // the array's job id (the job's own for a plain job)
  int task = -1;          // array task index; -1 for a plain job or a still unsplit pending array
  std::string task_spec;  // squeue's %K for an unsplit array ("0-4%2", "1,3"), else ""
  std::string state;      // PENDING, RUNNING, COMPLETED, FAILED, CANCELLED, …
  std::string reason;     // why pending or ended ("Dependency", "DependencyNeverSatisfied", …)
};

// Parses squeue -h -r -o "%F|%K|%T|%r" output (one line per job or task).
std::vector<SlurmTaskState> ParseSqueue(const std::string& text);

// The queue's entries (finished ones included while the controller keeps them, MinJobAge) of
// these job ids; ids it has forgotten are left out.
std::vector<SlurmTaskState> QueryJobs(const SlurmClient& slurm,
                                      const std::vector<std::string>& job_ids);

// True for states in which a job may still run (pending, running, requeued, suspended, …).
bool IsLiveState(const std::string& state);

// `scancel` of these job ids (whole arrays); InputError with scancel's message when it fails.
void CancelJobs(const SlurmClient& slurm, const std::vector<std::string>& job_ids);

}  // namespace sinew
