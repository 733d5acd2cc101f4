#include "farm/slurm.h"

#include <fcntl.h>
#include <poll.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <set>
#include <sstream>

#include "core/error.h"

extern char** environ;

namespace sinew {
namespace {

std::string Trim(const std::string& s) {
  const size_t b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t\r\n") - b + 1);
}

// The first line of a client's stderr (or stdout), for an error message.
std::string FirstLine(const ProgramResult& r) {
  const std::string text = Trim(r.err.empty() ? r.out : r.err);
  return text.substr(0, text.find('\n'));
}

}  // namespace

std::string FindOnPath(const std::string& name) {
  if (name.find('/') != std::string::npos) return ::access(name.c_str(), X_OK) == 0 ? name : "";
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path ? path : "");
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    if (dir.empty()) continue;
    const std::string candidate = dir + "/" + name;
    if (::access(candidate.c_str(), X_OK) == 0) return candidate;
  }
  return "";
}

ProgramResult RunProgram(const std::vector<std::string>& argv) {
  SINEW_CHECK(!argv.empty());
  ProgramResult result;
  const std::string binary = FindOnPath(argv[0]);
  if (binary.empty()) {
    result.exit_code = 127;
    result.err = argv[0] + ": not found";
    return result;
  }
  // Everything the child needs is built before fork (only async-signal-safe calls after it).
  std::vector<std::string> args = argv;
  args[0] = binary;
  std::vector<char*> cargv;
  for (std::string& s : args) cargv.push_back(s.data());
  cargv.push_back(nullptr);
  int out_pipe[2], err_pipe[2];
  if (::pipe2(out_pipe, O_CLOEXEC) != 0) SINEW_THROW_INPUT() << argv[0] << ": cannot create a pipe";
  if (::pipe2(err_pipe, O_CLOEXEC) != 0) {
    ::close(out_pipe[0]);
    ::close(out_pipe[1]);
    SINEW_THROW_INPUT() << argv[0] << ": cannot create a pipe";
  }
  const int null_fd = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
  const pid_t pid = ::fork();
  if (pid == 0) {
    if (null_fd >= 0) ::dup2(null_fd, 0);
    ::dup2(out_pipe[1], 1);
    ::dup2(err_pipe[1], 2);
    ::execve(cargv[0], cargv.data(), environ);
    ::_exit(127);
  }
  ::close(out_pipe[1]);
  ::close(err_pipe[1]);
  if (null_fd >= 0) ::close(null_fd);
  if (pid < 0) {
    ::close(out_pipe[0]);
    ::close(err_pipe[0]);
    SINEW_THROW_INPUT() << argv[0] << ": cannot start a process";
  }
  // Both pipes drained together, so a child filling one cannot block on it.
  pollfd fds[2] = {{out_pipe[0], POLLIN, 0}, {err_pipe[0], POLLIN, 0}};
  std::string* sinks[2] = {&result.out, &result.err};
  int open_fds = 2;
  char buf[4096];
  while (open_fds > 0) {
    if (::poll(fds, 2, -1) < 0) {
      if (errno == EINTR) continue;
      break;
    }
    for (int i = 0; i < 2; ++i) {
      if (fds[i].fd < 0 || !(fds[i].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      const ssize_t n = ::read(fds[i].fd, buf, sizeof(buf));
      if (n > 0) {
        sinks[i]->append(buf, size_t(n));
      } else if (n == 0 || errno != EINTR) {
        ::close(fds[i].fd);
        fds[i].fd = -1;
        --open_fds;
      }
    }
  }
  for (const pollfd& p : fds)
    if (p.fd >= 0) ::close(p.fd);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) SINEW_THROW_INPUT() << argv[0] << ": lost the child process";
  }
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return result;
}

SlurmClient FindSlurm() {
  SlurmClient c;
  std::vector<std::string> missing;
  auto find = [&](const char* name, std::string* path) {
    *path = FindOnPath(name);
    if (path->empty()) missing.push_back(name);
  };
  find("sbatch", &c.sbatch);
  find("squeue", &c.squeue);
  find("scancel", &c.scancel);
  find("scontrol", &c.scontrol);
  if (!missing.empty()) {
    std::ostringstream names;
    for (size_t i = 0; i < missing.size(); ++i) names << (i ? ", " : "") << missing[i];
    SINEW_THROW_INPUT() << "sinew farm needs Slurm's clients; not on PATH: " << names.str()
                        << ". Install them (Debian/Ubuntu: apt-get install slurm-wlm munge; or "
                           "load the cluster's Slurm module), and for a one-node cluster on this "
                           "machine run scripts/slurm-local.sh start (docs/farm.md)";
  }
  return c;
}

void CheckSlurmController(const SlurmClient& slurm) {
  const ProgramResult r = RunProgram({slurm.scontrol, "ping"});
  if (r.exit_code != 0 || r.out.find("is UP") == std::string::npos) {
    SINEW_THROW_INPUT() << "Slurm controller not reachable (scontrol ping: "
                        << (FirstLine(r).empty() ? "no answer" : FirstLine(r))
                        << "); start it (one-node cluster: scripts/slurm-local.sh start) or check "
                           "slurm.conf (docs/farm.md)";
  }
}

std::string SubmitBatch(const SlurmClient& slurm,
                        const std::vector<std::string>& args,
                        const std::string& script_path) {
  std::vector<std::string> argv = {slurm.sbatch, "--parsable"};
  argv.insert(argv.end(), args.begin(), args.end());
  argv.push_back(script_path);
  const ProgramResult r = RunProgram(argv);
  const std::string out = Trim(r.out);
  // --parsable prints "jobid" or "jobid;cluster".
  const std::string id = out.substr(0, out.find(';'));
  if (r.exit_code != 0 || id.empty() || id.find_first_not_of("0123456789") != std::string::npos) {
    SINEW_THROW_INPUT() << script_path << ": sbatch failed (exit " << r.exit_code
                        << "): " << (FirstLine(r).empty() ? "no job id printed" : FirstLine(r));
  }
  return id;
}

std::vector<SlurmTaskState> ParseSqueue(const std::string& text) {
  std::vector<SlurmTaskState> states;
  std::istringstream lines(text);
  std::string line;
  while (std::getline(lines, line)) {
    line = Trim(line);
    if (line.empty()) continue;
    std::vector<std::string> f;
    std::stringstream fields(line);
    std::string field;
    while (std::getline(fields, field, '|')) f.push_back(Trim(field));
    if (f.size() < 3) continue;
    SlurmTaskState s;
    s.job_id = f[0];
    const std::string& task = f[1];
    if (!task.empty() && task.find_first_not_of("0123456789") == std::string::npos) {
      s.task = std::atoi(task.c_str());
    } else if (task != "N/A") {
      s.task_spec = task;
    }
    s.state = f[2];
    if (f.size() > 3) s.reason = f[3];
    states.push_back(s);
  }
  return states;
}

std::vector<SlurmTaskState> QueryJobs(const SlurmClient& slurm,
                                      const std::vector<std::string>& job_ids) {
  if (job_ids.empty()) return {};
  std::string ids;
  for (const std::string& id : job_ids) ids += (ids.empty() ? "" : ",") + id;
  const std::vector<std::string> format = {"-h", "-r", "-t", "all", "-o", "%F|%K|%T|%r"};
  std::vector<std::string> argv = {slurm.squeue};
  argv.insert(argv.end(), format.begin(), format.end());
  argv.push_back("-j");
  argv.push_back(ids);
  ProgramResult r = RunProgram(argv);
  if (r.exit_code != 0 && r.err.find("Invalid job id") != std::string::npos) {
    // squeue refuses the whole list when one id has been forgotten: list everything, filter.
    argv.resize(argv.size() - 2);
    r = RunProgram(argv);
  }
  if (r.exit_code != 0)
    SINEW_THROW_INPUT() << "squeue failed (exit " << r.exit_code << "): " << FirstLine(r);
  const std::set<std::string> wanted(job_ids.begin(), job_ids.end());
  std::vector<SlurmTaskState> states;
  for (const SlurmTaskState& s : ParseSqueue(r.out))
    if (wanted.count(s.job_id)) states.push_back(s);
  return states;
}

bool IsLiveState(const std::string& state) {
  static const std::set<std::string> live = {
      "PENDING",   "RUNNING",       "REQUEUED",   "REQUEUE_HOLD", "REQUEUE_FED",
      "SUSPENDED", "CONFIGURING",   "COMPLETING", "RESIZING",     "SIGNALING",
      "STAGE_OUT", "RESV_DEL_HOLD", "STOPPED"};
  return live.count(state) > 0;
}

void CancelJobs(const SlurmClient& slurm, const std::vector<std::string>& job_ids) {
  if (job_ids.empty()) return;
  std::vector<std::string> argv = {slurm.scancel};
  argv.insert(argv.end(), job_ids.begin(), job_ids.end());
  const ProgramResult r = RunProgram(argv);
  if (r.exit_code != 0)
    SINEW_THROW_INPUT() << "scancel failed (exit " << r.exit_code << "): " << FirstLine(r);
}

}  // namespace sinew
