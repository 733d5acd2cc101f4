#include "farm/farm.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "capture/shot.h"
#include "capture/tracks.h"
#include "core/error.h"
#include "core/file.h"
#include "core/hash.h"

namespace sinew {
namespace {

namespace fs = std::filesystem;

constexpr const char* kManifestFormat = "sinew.farm";
constexpr int kManifestVersion = 1;

std::string AbsolutePath(const std::string& path) {
  std::string p = fs::absolute(fs::path(path)).lexically_normal().string();
  while (p.size() > 1 && p.back() == '/') p.pop_back();
  return p;
}

std::string BaseName(const std::string& path) {
  return fs::path(AbsolutePath(path)).filename().string();
}

bool IsPlainName(const std::string& s) {
  if (s.empty() || s == "." || s == "..") return false;
  for (char c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-'))
      return false;
  return true;
}

// A path that goes into #SBATCH lines and scripts: no whitespace, quotes or Slurm's '%'.
void CheckScriptPath(const std::string& path, const std::string& field) {
  for (char c : path)
    if (std::isspace(static_cast<unsigned char>(c)) || c == '%' || c == '"' || c == '\'' ||
        c == '\\')
      SINEW_THROW_INPUT()
          << field << ": '" << path
          << "' has a space, quote, backslash or '%', which batch scripts cannot carry";
}

// A value of an #SBATCH line: one line, no spaces.
void CheckSbatchValue(const std::string& value, const std::string& field) {
  for (char c : value)
    if (std::isspace(static_cast<unsigned char>(c)))
      SINEW_THROW_INPUT() << "FarmSolveOptions." << field << ": '" << value << "' has whitespace";
}

std::string NowUtc() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

long long MtimeNs(const std::string& path) {
  std::error_code ec;
  const auto t = fs::last_write_time(path, ec);
  if (ec) return 0;
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}

// "0-4", "0,2-3,7": a Slurm --array list.
std::string ArraySpec(const std::vector<int>& windows) {
  std::string spec;
  for (size_t i = 0; i < windows.size();) {
    size_t j = i;
    while (j + 1 < windows.size() && windows[j + 1] == windows[j] + 1) ++j;
    if (!spec.empty()) spec += ",";
    spec += std::to_string(windows[i]);
    if (j > i) spec += "-" + std::to_string(windows[j]);
    i = j + 1;
  }
  return spec;
}

// True when `dir`/windows holds window `w`'s checkpoint, reading cleanly with its frames.
bool HasCheckpoint(const std::string& solve_dir, const Window& w) {
  const std::string path = WindowCheckpointPath(JoinPath(solve_dir, "windows"), w.index);
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return false;
  try {
    const WindowCheckpoint c = ReadWindowCheckpoint(path);
    return c.window == w;
  } catch (const std::exception&) {
    return false;
  }
}

// The exit status a task wrote, or -1 when there is none.
int ReadExitStatus(const std::string& path) {
  std::ifstream in(path);
  int code = -1;
  if (!(in >> code)) return -1;
  return code;
}

// The line of a log that says most about a failure: sinew's error line, else the last line that
// is not the farm's own.
std::string LastLogLine(const std::string& path) {
  std::ifstream in(path);
  std::string line, last, error;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    if (line.rfind("sinew: ", 0) == 0) error = line;
    if (line.rfind("sinew farm: ", 0) != 0) last = line;
  }
  return error.empty() ? last : error;
}

// The lines every script starts with.
std::string ScriptHeader(const FarmScriptInputs& in,
                         const std::string& what,
                         const std::string& kind,
                         const std::string& log,
                         bool slow) {
  const FarmSolveOptions& o = *in.options;
  std::ostringstream s;
  s << "#!/bin/bash\n";
  s << "# sinew farm: " << what << " of shot " << in.paths.name
    << " (written by sinew farm solve; docs/farm.md)\n";
  s << "#SBATCH --job-name=sinew-" << in.paths.name << "-" << kind << "\n";
  s << "#SBATCH --output=" << log << "\n";
  s << "#SBATCH --open-mode=append\n";
  s << "#SBATCH --requeue\n";
  s << "#SBATCH --cpus-per-task=" << o.cpus_per_task << "\n";
  if (!o.partition.empty()) s << "#SBATCH --partition=" << o.partition << "\n";
  const std::string& time = slow && !o.blend_time_limit.empty() ? o.blend_time_limit : o.time_limit;
  if (!time.empty()) s << "#SBATCH --time=" << time << "\n";
  if (!o.memory.empty()) s << "#SBATCH --mem=" << o.memory << "\n";
  if (!o.account.empty()) s << "#SBATCH --account=" << o.account << "\n";
  if (!o.qos.empty()) s << "#SBATCH --qos=" << o.qos << "\n";
  for (const std::string& a : o.sbatch_args) s << "#SBATCH " << a << "\n";
  if (!in.dependency.empty()) {
    s << "#SBATCH --dependency=" << in.dependency << "\n";
    // A dependency that can no longer be met (a window failed) cancels the job instead of
    // leaving it pending for ever.
    s << "#SBATCH --kill-on-invalid-dep=yes\n";
  }
  return s.str();
}

// The part after the #SBATCH lines: set-up, the exit file(s), the start line. A task that also
// blends (`also_blend`) records its exit status as the blend's as well.
std::string ScriptPrologue(const FarmScriptInputs& in,
                           const std::string& name_expr,
                           bool also_blend = false) {
  std::ostringstream s;
  s << "set -u\n";
  for (const std::string& line : in.options->setup_lines) s << line << "\n";
  s << "name=" << name_expr << "\n";
  s << "exit_file=" << in.paths.exit_dir << "/$name\n";
  s << "rm -f \"$exit_file\"\n";
  const std::string blend_exit = in.paths.ExitPath("blend");
  if (also_blend) s << "rm -f " << blend_exit << "\n";
  s << "record_exit() { echo \"$1\" > \"$exit_file\";"
    << (also_blend ? " echo \"$1\" > " + blend_exit + ";" : std::string()) << " }\n";
  // Slurm sends SIGTERM to every process of a cancelled, preempted or requeued job; the
  // solve dies of it and the script records 143 (128 + SIGTERM).
  s << "trap 'echo \"sinew farm: $name: terminated (SIGTERM) at $(date -u +%FT%TZ)\"; "
       "record_exit 143; exit 143' TERM\n";
  s << "echo \"sinew farm: shot " << in.paths.name
    << " $name, job ${SLURM_JOB_ID:-none}, attempt $(( ${SLURM_RESTART_COUNT:-0} + 1 )), "
       "on $(hostname) at $(date -u +%FT%TZ)\"\n";
  return s.str();
}

std::string ScriptEpilogue() {
  return "rc=$?\n"
         "record_exit \"$rc\"\n"
         "echo \"sinew farm: $name: exit $rc at $(date -u +%FT%TZ)\"\n"
         "exit $rc\n";
}

// `sinew solve` with the farm's inputs, threads and forwarded options (then `extra`).
std::string SolveCommandLine(const FarmScriptInputs& in,
                             const std::string& out_dir,
                             const std::vector<std::string>& extra) {
  const FarmSolveOptions& o = *in.options;
  std::ostringstream s;
  s << o.sinew_command << " -q solve --puppet " << ShellQuote(in.puppet_dir) << " --shot "
    << ShellQuote(in.paths.shot_dir) << " --out " << ShellQuote(out_dir)
    << " --threads \"${SLURM_CPUS_PER_TASK:-" << o.cpus_per_task << "}\" --window "
    << o.window.length << " --overlap " << o.window.overlap;
  for (const std::string& a : o.solve_args) s << " " << ShellQuote(a);
  for (const std::string& a : extra) s << " " << a;
  return s.str();
}

// The farm's record of inputs a window's result depends on, beyond what its checkpoint names:
// when it changes, every window is solved again (the tasks' --resume still reuses checkpoints
// whose signature matches).
Json ShotInputs(const FarmSolveOptions& o,
                const std::string& puppet_hash,
                const ShotInfo& shot,
                const std::string& markers_path) {
  Json j;
  j["sinew_version"] = SINEW_VERSION;
  j["puppet_hash"] = puppet_hash;
  j["shot_json"] = Hex64(Fnv1a64(ReadFileToString(JoinPath(shot.dir, "shot.json"))));
  j["markers"] = {{"path", markers_path},
                  {"bytes", static_cast<long long>(fs::file_size(markers_path))},
                  {"mtime_ns", MtimeNs(markers_path)}};
  j["window"] = {{"length", o.window.length}, {"overlap", o.window.overlap}};
  j["solve_args"] = o.solve_args;
  return j;
}

// Every job id a shot's manifest entry names.
std::vector<std::string> ShotJobIds(const Json& shot) {
  std::vector<std::string> ids;
  if (!shot.contains("submissions")) return ids;
  for (const Json& s : shot["submissions"])
    for (const char* key : {"array_job", "blend_job", "facs_job", "eval_job"})
      if (s.contains(key) && !s[key].get<std::string>().empty())
        ids.push_back(s[key].get<std::string>());
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  return ids;
}

Json ReadManifest(const std::string& path) {
  Json m = ReadJsonFormat(path, kManifestFormat, kManifestVersion);
  JsonReader r(m, path);
  r.String("puppet");
  r.At("shots");
  if (!m["shots"].is_object()) r.Fail("shots", "an object of shots by name");
  for (auto& [name, shot] : m["shots"].items()) {
    JsonReader s(shot, path + ": shots." + name);
    s.String("shot");
    s.Int("frames");
    s.At("window");
    JsonReader(shot["window"], s.where() + ".window").Int("length");
    JsonReader(shot["window"], s.where() + ".window").Int("overlap");
    if (!shot.contains("submissions") || !shot["submissions"].is_array())
      s.Fail("submissions", "an array");
  }
  return m;
}

std::string StateOf(const std::map<std::string, SlurmTaskState>& queue,
                    const std::string& key,
                    SlurmTaskState* out) {
  const auto it = queue.find(key);
  if (it == queue.end()) return "";
  *out = it->second;
  return it->second.state;
}

std::string QueueKey(const std::string& job, int task) { return job + "_" + std::to_string(task); }

// A job's state from its exit file and the queue (shared by windows, blend, FACS and eval).
void ClassifyJob(const std::map<std::string, SlurmTaskState>& queue,
                 const std::string& key,
                 const std::string& exit_path,
                 bool submitted,
                 FarmJobState* j) {
  SlurmTaskState q;
  const std::string state = StateOf(queue, key, &q);
  const int code = ReadExitStatus(exit_path);
  if (!state.empty() && IsLiveState(state)) {
    j->state = state == "RUNNING" || state == "COMPLETING" ? "running" : "pending";
    j->detail = state + (q.reason.empty() || q.reason == "None" ? "" : " (" + q.reason + ")");
    return;
  }
  if (code == 0) {
    j->state = "done";
    j->detail = "exit 0";
  } else if (code == 143) {
    j->state = "cancelled";
    j->detail = "terminated (SIGTERM: cancelled, preempted or past its time limit)";
  } else if (code > 0) {
    j->state = "failed";
    j->detail = "exit " + std::to_string(code);
  } else if (!state.empty()) {
    const bool never = q.reason.find("Dependency") != std::string::npos;
    j->state = never ? "not run" : state == "COMPLETED" ? "failed" : "cancelled";
    j->detail = state + (q.reason.empty() || q.reason == "None" ? "" : " (" + q.reason + ")");
    if (state == "COMPLETED") j->detail += ", but no exit status was written";
  } else if (submitted) {
    j->state = "cancelled";
    j->detail =
        "neither queued nor finished with an exit status (cancelled before it started, or lost)";
  } else {
    j->state = "not submitted";
  }
  if (j->state == "failed" || j->state == "cancelled") j->last_log_line = LastLogLine(j->log);
}

}  // namespace

void FarmSolveOptions::Check() const {
  if (puppet_dir.empty() || !IsDirectory(puppet_dir))
    SINEW_THROW_INPUT() << "FarmSolveOptions.puppet_dir: '" << puppet_dir << "' is not a directory";
  if (shot_dirs.empty())
    SINEW_THROW_INPUT() << "FarmSolveOptions.shot_dirs: expected at least one shot";
  if (out_dir.empty()) SINEW_THROW_INPUT() << "FarmSolveOptions.out_dir: expected a folder";
  window.Check();
  if (cpus_per_task < 1)
    SINEW_THROW_INPUT() << "FarmSolveOptions.cpus_per_task: expected at least 1, got "
                        << cpus_per_task;
  if (windows_per_task < 1)
    SINEW_THROW_INPUT() << "FarmSolveOptions.windows_per_task: expected at least 1, got "
                        << windows_per_task;
  if (sinew_command.empty())
    SINEW_THROW_INPUT() << "FarmSolveOptions.sinew_command: expected a command";
  CheckSbatchValue(partition, "partition");
  CheckSbatchValue(time_limit, "time_limit");
  CheckSbatchValue(blend_time_limit, "blend_time_limit");
  CheckSbatchValue(memory, "memory");
  CheckSbatchValue(account, "account");
  CheckSbatchValue(qos, "qos");
  for (const std::string& a : sbatch_args)
    if (a.rfind("--", 0) != 0 || a.find('\n') != std::string::npos)
      SINEW_THROW_INPUT() << "FarmSolveOptions.sbatch_args: '" << a
                          << "' is not one --option[=value]";
  // Options the farm sets itself.
  static const std::set<std::string> reserved = {
      "--puppet", "--shot",  "--out",      "--window",  "--overlap", "--window-index",
      "--resume", "--blend", "--baseline", "--threads", "--markers"};
  for (const std::string& a : solve_args) {
    const std::string flag = a.substr(0, a.find('='));
    if (reserved.count(flag))
      SINEW_THROW_INPUT()
          << "FarmSolveOptions.solve_args: " << flag
          << " is set by the farm (use sinew farm solve's own --window/--overlap; each "
             "shot's markers_head.c3d is solved)";
  }
}

std::string FarmShotPaths::LogPath(const std::string& job) const {
  return JoinPath(logs_dir, job + ".log");
}
std::string FarmShotPaths::ExitPath(const std::string& job) const {
  return JoinPath(exit_dir, job);
}

FarmShotPaths ShotPaths(const std::string& out_dir,
                        const std::string& name,
                        const std::string& shot_dir) {
  const std::string out = AbsolutePath(out_dir);
  FarmShotPaths p;
  p.name = name;
  p.shot_dir = AbsolutePath(shot_dir);
  p.solve_dir = JoinPath(out, "solve", name);
  p.facs_dir = JoinPath(out, "facs", name);
  p.eval_file = JoinPath(out, "eval", name + ".json");
  p.facs_eval_file = JoinPath(out, "eval", name + ".facs.json");
  p.farm_dir = JoinPath(out, "farm", name);
  p.logs_dir = JoinPath(p.farm_dir, "logs");
  p.exit_dir = JoinPath(p.farm_dir, "exit");
  return p;
}

std::string WindowJobName(int window) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "window_%03d", window);
  return buf;
}

std::string ShellQuote(const std::string& word) {
  if (!word.empty() &&
      word.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789"
                             "_-./=:,+@%") == std::string::npos)
    return word;
  std::string q = "'";
  for (char c : word) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::vector<std::vector<int>> WindowTasks(const std::vector<int>& windows, int per_task) {
  SINEW_CHECK(per_task >= 1);
  std::vector<std::vector<int>> tasks;
  for (size_t i = 0; i < windows.size(); i += size_t(per_task))
    tasks.emplace_back(windows.begin() + i, windows.begin() + std::min(windows.size(), i + size_t(per_task)));
  return tasks;
}

std::string WindowArrayScript(const FarmScriptInputs& in) {
  const std::vector<std::vector<int>> tasks = WindowTasks(in.windows, in.options->windows_per_task);
  std::vector<int> heads;
  for (const std::vector<int>& t : tasks) heads.push_back(t.front());
  std::ostringstream s;
  s << ScriptHeader(in, "window solves", "windows", JoinPath(in.paths.logs_dir, "window_%3a.log"),
                    false);
  s << "#SBATCH --array=" << ArraySpec(heads) << "\n";
  s << ScriptPrologue(in, "window_$(printf '%03d' \"$SLURM_ARRAY_TASK_ID\")", tasks.size() == 1);
  std::vector<std::string> extra;
  if (in.resume) extra.push_back("--resume");
  bool several = false;
  for (const std::vector<int>& t : tasks) several = several || t.size() > 1;
  if (tasks.size() == 1) {
    // One task for every window to solve: a whole solve, which reads the other windows'
    // checkpoints, writes its own and blends. It is the shot's blend too: no blend job follows.
  } else if (several) {
    // The windows of each task, by its array index (its first window).
    s << "case \"$SLURM_ARRAY_TASK_ID\" in\n";
    for (const std::vector<int>& t : tasks) {
      s << "  " << t.front() << ") windows=";
      for (size_t i = 0; i < t.size(); ++i) s << (i ? "," : "") << t[i];
      s << " ;;\n";
    }
    s << "  *) echo \"sinew farm: no windows for array task $SLURM_ARRAY_TASK_ID\"; echo 2 > \"$exit_file\"; exit 2 ;;\n";
    s << "esac\n";
    extra.push_back("--window-index \"$windows\"");
  } else {
    extra.push_back("--window-index \"$SLURM_ARRAY_TASK_ID\"");
  }
  s << SolveCommandLine(in, in.paths.solve_dir, extra) << "\n";
  s << ScriptEpilogue();
  return s.str();
}

std::string BlendScript(const FarmScriptInputs& in) {
  std::ostringstream s;
  s << ScriptHeader(in, "blend of the window checkpoints", "blend", in.paths.LogPath("blend"),
                    true);
  s << ScriptPrologue(in, "blend");
  // After a one-task array, which blends itself, this finds the curves current and stops.
  s << SolveCommandLine(in, in.paths.solve_dir, {"--blend --skip-if-blended"}) << "\n";
  s << ScriptEpilogue();
  return s.str();
}

std::string FacsScript(const FarmScriptInputs& in) {
  std::ostringstream s;
  s << ScriptHeader(in, "FACS-blendshape baseline", "facs", in.paths.LogPath("facs"), true);
  s << ScriptPrologue(in, "facs");
  s << SolveCommandLine(in, in.paths.facs_dir, {"--baseline facs"}) << "\n";
  s << ScriptEpilogue();
  return s.str();
}

std::string EvalScript(const FarmScriptInputs& in) {
  const FarmSolveOptions& o = *in.options;
  std::ostringstream s;
  s << ScriptHeader(in, "evaluation against the truth", "eval", in.paths.LogPath("eval"), true);
  s << ScriptPrologue(in, "eval");
  auto eval = [&](const std::string& solve_dir, const std::string& file) {
    s << "  " << o.sinew_command << " eval --json --solve " << ShellQuote(solve_dir) << " --shot "
      << ShellQuote(in.paths.shot_dir) << " --puppet " << ShellQuote(in.puppet_dir) << " > "
      << ShellQuote(file + ".partial") << " || exit $?\n";
    s << "  mv " << ShellQuote(file + ".partial") << " " << ShellQuote(file) << " || exit $?\n";
    s << "  echo \"sinew farm: wrote " << file << "\"\n";
  };
  s << "(\n";
  eval(in.paths.solve_dir, in.paths.eval_file);
  if (o.facs) eval(in.paths.facs_dir, in.paths.facs_eval_file);
  s << ")\n";
  s << ScriptEpilogue();
  return s.str();
}

FarmSubmission SubmitFarmSolve(const FarmSolveOptions& options, const SlurmClient& slurm) {
  options.Check();
  const std::string out = AbsolutePath(options.out_dir);
  CheckScriptPath(out, "--out");
  const std::string puppet_dir = AbsolutePath(options.puppet_dir);
  CheckScriptPath(puppet_dir, "--puppet");
  const std::string puppet_json = JoinPath(puppet_dir, "puppet.json");
  if (!FileExists(puppet_json))
    SINEW_THROW_INPUT() << puppet_json << ": no puppet here (run sinew train)";
  const std::string puppet_hash =
      JsonReader(ReadJson(puppet_json), puppet_json).String("content_hash");

  // Every shot checked before anything is submitted.
  struct ShotPlan {
    FarmShotPaths paths;
    ShotInfo shot;
    std::vector<Window> windows;
    Json inputs;
  };
  std::vector<ShotPlan> plans;
  std::map<std::string, std::string> dir_of_name;
  for (const std::string& dir : options.shot_dirs) {
    const std::string name = BaseName(dir);
    if (!IsPlainName(name))
      SINEW_THROW_INPUT() << dir << ": the shot's folder name '" << name
                          << "' names its outputs; use letters, digits, '.', '_' and '-'";
    if (dir_of_name.count(name))
      SINEW_THROW_INPUT() << dir << ": another shot has the folder name '" << name << "' ("
                          << dir_of_name[name] << "); each shot's outputs are named after it";
    dir_of_name[name] = dir;
    ShotPlan p;
    p.paths = ShotPaths(out, name, dir);
    CheckScriptPath(p.paths.shot_dir, dir);
    p.shot = ReadShot(p.paths.shot_dir);
    const std::string markers = p.shot.Path("markers_head.c3d");
    if (!FileExists(markers))
      SINEW_THROW_INPUT() << markers << ": no head-space markers (run sinew triangulate)";
    const Tracks3d tracks = ReadTracks3d(markers, p.shot.fps);
    if (tracks.num_frames() < 1) SINEW_THROW_INPUT() << markers << ": no frames";
    p.windows = SplitIntoWindows(tracks.num_frames(), options.window);
    if (options.eval) {
      const std::string truth = p.shot.Path("truth/meshes.npy");
      if (!FileExists(truth))
        SINEW_THROW_INPUT() << truth << ": --eval needs the shot's truth (a synthetic shot)";
    }
    p.inputs = ShotInputs(options, puppet_hash, p.shot, markers);
    plans.push_back(std::move(p));
  }

  MakeDirectories(out);
  const std::string manifest_path = JoinPath(out, "farm.json");
  Json manifest = FileExists(manifest_path) ? ReadManifest(manifest_path)
                                            : MakeJsonDocument(kManifestFormat, kManifestVersion);
  if (!manifest.contains("shots")) manifest["shots"] = Json::object();
  manifest["puppet"] = puppet_dir;
  manifest["sinew_command"] = options.sinew_command;
  manifest["facs"] = options.facs;
  manifest["eval"] = options.eval;

  FarmSubmission result;
  result.manifest_path = manifest_path;
  for (ShotPlan& p : plans) {
    FarmShotSubmission sub;
    sub.name = p.paths.name;
    sub.num_windows = int(p.windows.size());
    Json& entry = manifest["shots"][p.paths.name];
    const bool same_inputs =
        entry.contains("inputs") && entry["inputs"] == p.inputs && !options.restart;
    // Jobs of an earlier submission still in the queue: leave the shot to them. When every such
    // job only waits on a dependency, what it waits on has ended: after a failed window Slurm
    // cancels the blend on its next pass (--kill-on-invalid-dep), after a successful array it
    // starts it on that pass. The rerun cancels them and submits what is still to do, which
    // includes them.
    std::vector<std::string> live, waiting;
    for (const SlurmTaskState& s : QueryJobs(slurm, ShotJobIds(entry))) {
      if (!IsLiveState(s.state)) continue;
      if (s.state == "PENDING" && s.reason.rfind("Dependency", 0) == 0)
        waiting.push_back(s.job_id);
      else
        live.push_back(s.job_id);
    }
    if (live.empty() && !waiting.empty()) CancelJobs(slurm, waiting);
    if (!live.empty()) live.insert(live.end(), waiting.begin(), waiting.end());
    if (!live.empty()) {
      std::sort(live.begin(), live.end());
      live.erase(std::unique(live.begin(), live.end()), live.end());
      std::string ids;
      for (const std::string& id : live) ids += (ids.empty() ? "" : ",") + id;
      sub.note = "jobs " + ids +
                 " still queued or running; nothing submitted (sinew farm status / cancel)";
      result.shots.push_back(sub);
      continue;
    }
    if (!entry.contains("submissions")) entry["submissions"] = Json::array();
    entry["shot"] = p.paths.shot_dir;
    entry["frames"] = p.windows.back().end;
    entry["window"] = {{"length", options.window.length}, {"overlap", options.window.overlap}};
    entry["inputs"] = p.inputs;

    for (const Window& w : p.windows) {
      if (same_inputs && HasCheckpoint(p.paths.solve_dir, w)) {
        sub.skipped_windows.push_back(w.index);
      } else {
        sub.submitted_windows.push_back(w.index);
      }
    }
    const std::string curves = JoinPath(p.paths.solve_dir, "curves.json");
    const bool blend = !sub.submitted_windows.empty() || !same_inputs || !FileExists(curves) ||
                       ReadExitStatus(p.paths.ExitPath("blend")) != 0;
    const bool facs =
        options.facs && (!same_inputs || !FileExists(JoinPath(p.paths.facs_dir, "curves.json")) ||
                         ReadExitStatus(p.paths.ExitPath("facs")) != 0);
    const bool eval = options.eval && (blend || facs || !FileExists(p.paths.eval_file) ||
                                       (options.facs && !FileExists(p.paths.facs_eval_file)));
    if (!blend && !facs && !eval) {
      sub.note = "complete (" + std::to_string(sub.num_windows) +
                 " window checkpoints and the curves); nothing submitted";
      result.shots.push_back(sub);
      continue;
    }

    MakeDirectories(p.paths.logs_dir);
    MakeDirectories(p.paths.exit_dir);
    MakeDirectories(JoinPath(p.paths.solve_dir, "windows"));
    if (options.eval) MakeDirectories(DirName(p.paths.eval_file));
    FarmScriptInputs in;
    in.options = &options;
    in.paths = p.paths;
    in.puppet_dir = puppet_dir;
    in.resume = !options.restart;
    auto submit = [&](const std::string& file, const std::string& text, const std::string& job) {
      const std::string path = JoinPath(p.paths.farm_dir, file);
      WriteFileAtomic(path, text);
      fs::permissions(path, fs::perms::owner_exec | fs::perms::group_exec | fs::perms::others_exec,
                      fs::perm_options::add);
      if (!job.empty()) std::remove(p.paths.ExitPath(job).c_str());
      return SubmitBatch(slurm, {}, path);
    };
    Json record = {{"time", NowUtc()}};
    if (!sub.submitted_windows.empty()) {
      for (int k : sub.submitted_windows) std::remove(p.paths.ExitPath(WindowJobName(k)).c_str());
      in.windows = sub.submitted_windows;
      sub.array_job = submit("windows.sbatch", WindowArrayScript(in), "");
      record["array_job"] = sub.array_job;
      record["windows"] = sub.submitted_windows;
      record["windows_per_task"] = options.windows_per_task;
    }
    const bool one_task =
        !sub.submitted_windows.empty() &&
        WindowTasks(sub.submitted_windows, options.windows_per_task).size() == 1;
    if (blend && one_task) {
      // The array's one task solves every window and blends (WindowArrayScript).
      sub.blend_job = sub.array_job;
      sub.blend_in_array = true;
      record["blend_job"] = sub.blend_job;
      record["blend_task"] = sub.submitted_windows.front();
      std::remove(JoinPath(p.paths.farm_dir, "blend.sbatch").c_str());
    } else if (blend) {
      in.dependency = sub.array_job.empty() ? "" : "afterok:" + sub.array_job;
      sub.blend_job = submit("blend.sbatch", BlendScript(in), "blend");
      record["blend_job"] = sub.blend_job;
    }
    if (facs) {
      in.dependency = "";
      sub.facs_job = submit("facs.sbatch", FacsScript(in), "facs");
      record["facs_job"] = sub.facs_job;
    }
    if (eval) {
      std::string dep;
      for (const std::string& id : {sub.blend_job, sub.facs_job})
        if (!id.empty()) dep += ":" + id;
      in.dependency = dep.empty() ? "" : "afterok" + dep;
      sub.eval_job = submit("eval.sbatch", EvalScript(in), "eval");
      record["eval_job"] = sub.eval_job;
    }
    entry["submissions"].push_back(record);
    // Written after every shot, so the jobs of the shots submitted so far are on record.
    WriteJson(manifest_path, manifest);
    result.shots.push_back(sub);
  }
  WriteJson(manifest_path, manifest);
  return result;
}

Json FarmStatus::ToJson() const {
  Json j = MakeJsonDocument("sinew.farm_status", 1);
  j["out"] = out_dir;
  j["complete"] = complete;
  j["failed"] = failed;
  auto job = [](const FarmJobState& s) {
    Json o = {{"name", s.name},
              {"state", s.state},
              {"detail", s.detail},
              {"job_id", s.job_id},
              {"log", s.log}};
    if (s.window >= 0) o["window"] = s.window;
    if (!s.last_log_line.empty()) o["last_log_line"] = s.last_log_line;
    return o;
  };
  j["shots"] = Json::array();
  for (const FarmShotStatus& s : shots) {
    Json o = {{"name", s.name},
              {"solve", s.solve_dir},
              {"windows", s.num_windows},
              {"complete", s.complete},
              {"failed", s.failed}};
    o["window_jobs"] = Json::array();
    for (const FarmJobState& w : s.windows) o["window_jobs"].push_back(job(w));
    o["jobs"] = Json::array();
    for (const FarmJobState& w : s.jobs) o["jobs"].push_back(job(w));
    j["shots"].push_back(o);
  }
  return j;
}

FarmStatus GetFarmStatus(const std::string& out_dir, const SlurmClient* slurm) {
  FarmStatus status;
  status.out_dir = AbsolutePath(out_dir);
  const std::string manifest_path = JoinPath(status.out_dir, "farm.json");
  if (!FileExists(manifest_path))
    SINEW_THROW_INPUT() << manifest_path << ": no farm here (sinew farm solve --out " << out_dir
                        << " writes it)";
  const Json manifest = ReadManifest(manifest_path);
  const bool facs = manifest.value("facs", false), eval = manifest.value("eval", false);
  status.complete = true;
  for (const auto& [name, entry] : manifest["shots"].items()) {
    FarmShotStatus s;
    s.name = name;
    const FarmShotPaths paths = ShotPaths(status.out_dir, name, entry["shot"].get<std::string>());
    s.solve_dir = paths.solve_dir;
    WindowOptions wo;
    wo.length = entry["window"]["length"].get<int>();
    wo.overlap = entry["window"]["overlap"].get<int>();
    const std::vector<Window> windows = SplitIntoWindows(entry["frames"].get<int>(), wo);
    s.num_windows = int(windows.size());

    std::map<std::string, SlurmTaskState> queue;
    if (slurm != nullptr)
      for (const SlurmTaskState& q : QueryJobs(*slurm, ShotJobIds(entry)))
        queue[q.task >= 0 ? QueueKey(q.job_id, q.task) : q.job_id] = q;
    // The latest submission of each job.
    // Window → its array job and the array index of its task (the task's first window).
    std::map<int, std::string> window_job;
    std::map<int, int> window_task;
    std::map<std::string, std::string> job_of;
    int blend_task = -1;  // the array task that blends (a one-task array), or -1: a blend job
    for (const Json& sub : entry["submissions"]) {
      if (sub.contains("array_job")) {
        const int per_task = sub.contains("windows_per_task") ? sub["windows_per_task"].get<int>() : 1;
        for (const std::vector<int>& t : WindowTasks(sub["windows"].get<std::vector<int>>(), std::max(per_task, 1)))
          for (int k : t) {
            window_job[k] = sub["array_job"].get<std::string>();
            window_task[k] = t.front();
          }
      }
      for (const char* kind : {"blend", "facs", "eval"})
        if (sub.contains(std::string(kind) + "_job"))
          job_of[kind] = sub[std::string(kind) + "_job"].get<std::string>();
      if (sub.contains("blend_job"))
        blend_task = sub.contains("blend_task") ? sub["blend_task"].get<int>() : -1;
    }
    for (const Window& w : windows) {
      FarmJobState j;
      const auto it = window_job.find(w.index);
      const int task = it != window_job.end() ? window_task[w.index] : w.index;
      j.name = WindowJobName(w.index);
      j.window = w.index;
      j.log = paths.LogPath(WindowJobName(task));
      if (it != window_job.end()) j.job_id = QueueKey(it->second, task);
      if (HasCheckpoint(paths.solve_dir, w)) {
        j.state = "done";
        j.detail =
            "checkpoint " + WindowCheckpointPath(JoinPath(paths.solve_dir, "windows"), w.index);
      } else {
        // An array still pending as one entry ("0-4") stands for each of its tasks.
        std::string key = j.job_id;
        if (it != window_job.end() && !queue.count(key) && queue.count(it->second))
          key = it->second;
        ClassifyJob(queue, key, paths.ExitPath(WindowJobName(task)), it != window_job.end(), &j);
        if (j.state == "done") {
          j.state = "failed";
          j.detail = "exit 0 but no valid checkpoint";
        }
      }
      s.windows.push_back(j);
    }
    std::vector<std::string> kinds = {"blend"};
    if (facs) kinds.push_back("facs");
    if (eval) kinds.push_back("eval");
    for (const std::string& kind : kinds) {
      FarmJobState j;
      j.name = kind;
      j.log = paths.LogPath(kind);
      const auto it = job_of.find(kind);
      if (it != job_of.end()) j.job_id = it->second;
      std::string key = j.job_id;
      if (kind == "blend" && blend_task >= 0 && it != job_of.end()) {
        j.log = paths.LogPath(WindowJobName(blend_task));
        j.job_id = QueueKey(it->second, blend_task);
        key = queue.count(j.job_id) || !queue.count(it->second) ? j.job_id : it->second;
      }
      ClassifyJob(queue, key, paths.ExitPath(kind), it != job_of.end(), &j);
      if (kind == "blend" && j.state == "done" &&
          !FileExists(JoinPath(paths.solve_dir, "curves.json"))) {
        j.state = "failed";
        j.detail = "exit 0 but no curves.json";
      }
      s.jobs.push_back(j);
    }
    // Jobs that wait on a window that failed will never run.
    std::vector<int> failed_windows;
    for (const FarmJobState& w : s.windows)
      if (w.state == "failed" || w.state == "cancelled" || w.state == "not submitted")
        failed_windows.push_back(w.window);
    for (FarmJobState& j : s.jobs) {
      if (failed_windows.empty() || j.state == "done" || j.state == "running") continue;
      std::string list;
      for (int k : failed_windows) list += (list.empty() ? "" : ", ") + std::to_string(k);
      j.state = "not run";
      j.detail = "waits on window(s) " + list + (j.detail.empty() ? "" : "; " + j.detail);
      j.last_log_line.clear();
    }
    s.complete = true;
    for (const auto* list : {&s.windows, &s.jobs})
      for (const FarmJobState& j : *list) {
        if (j.state != "done") s.complete = false;
        if (j.state == "failed" || j.state == "cancelled" || j.state == "not run" ||
            j.state == "not submitted")
          s.failed = true;
      }
    status.complete = status.complete && s.complete;
    status.failed = status.failed || s.failed;
    status.shots.push_back(s);
  }
  return status;
}

std::vector<std::string> CancelFarm(const std::string& out_dir,
                                    const SlurmClient& slurm,
                                    const std::vector<std::string>& shot_names) {
  const std::string manifest_path = JoinPath(AbsolutePath(out_dir), "farm.json");
  if (!FileExists(manifest_path))
    SINEW_THROW_INPUT() << manifest_path << ": no farm here (sinew farm solve --out " << out_dir
                        << " writes it)";
  const Json manifest = ReadManifest(manifest_path);
  for (const std::string& n : shot_names)
    if (!manifest["shots"].contains(n))
      SINEW_THROW_INPUT() << manifest_path << ": no shot named '" << n << "'";
  std::vector<std::string> ids;
  for (const auto& [name, entry] : manifest["shots"].items()) {
    if (!shot_names.empty() &&
        std::find(shot_names.begin(), shot_names.end(), name) == shot_names.end())
      continue;
    for (const SlurmTaskState& s : QueryJobs(slurm, ShotJobIds(entry)))
      if (IsLiveState(s.state)) ids.push_back(s.job_id);
  }
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  CancelJobs(slurm, ids);
  return ids;
}

}  // namespace sinew
