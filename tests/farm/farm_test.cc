// The farm's pieces that need no cluster: batch scripts, squeue parsing, option checks, and the
// message when Slurm is not installed.
#include "farm/farm.h"

#include <gtest/gtest.h>

#include <cstdlib>

#include "core/file.h"
#include "farm/slurm.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

using testing::RunCommand;
using testing::SinewBinary;
using testing::TempDir;

FarmSolveOptions ScriptOptions() {
  FarmSolveOptions o;
  o.puppet_dir = "/data/puppet";
  o.shot_dirs = {"/data/shots/sh010"};
  o.out_dir = "/data/farm";
  o.window.length = 80;
  o.window.overlap = 8;
  o.solve_args = {"--ae-weight", "0.1", "--jaw-keys", "/data/keys with space.json"};
  o.partition = "solve";
  o.time_limit = "30";
  o.memory = "4G";
  o.cpus_per_task = 2;
  o.sinew_command = "/opt/sinew/bin/sinew";
  o.setup_lines = {"module load sinew"};
  return o;
}

TEST(FarmScripts, WindowArrayRunsOneWindowPerTaskWithResume) {
  const FarmSolveOptions o = ScriptOptions();
  FarmScriptInputs in;
  in.options = &o;
  in.paths = ShotPaths(o.out_dir, "sh010", o.shot_dirs[0]);
  in.puppet_dir = o.puppet_dir;
  in.windows = {0, 1, 2, 5, 7, 8};
  const std::string s = WindowArrayScript(in);
  EXPECT_EQ(s.rfind("#!/bin/bash\n", 0), 0u) << s;
  for (const char* line :
       {"#SBATCH --array=0-2,5,7-8\n", "#SBATCH --requeue\n", "#SBATCH --partition=solve\n",
        "#SBATCH --time=30\n", "#SBATCH --mem=4G\n", "#SBATCH --cpus-per-task=2\n",
        "#SBATCH --output=/data/farm/farm/sh010/logs/window_%3a.log\n",
        "#SBATCH --open-mode=append\n", "module load sinew\n",
        "exit_file=/data/farm/farm/sh010/exit/$name\n"})
    EXPECT_NE(s.find(line), std::string::npos) << line << " not in\n" << s;
  EXPECT_NE(
      s.find(
          "/opt/sinew/bin/sinew -q solve --puppet /data/puppet --shot /data/shots/sh010 --out "
          "/data/farm/solve/sh010 --threads \"${SLURM_CPUS_PER_TASK:-2}\" --window 80 --overlap 8 "
          "--ae-weight 0.1 --jaw-keys '/data/keys with space.json' --resume --window-index "
          "\"$SLURM_ARRAY_TASK_ID\"\n"),
      std::string::npos)
      << s;
  EXPECT_EQ(s.find("--dependency"), std::string::npos);
  // A restart solves again whatever the checkpoints hold.
  in.resume = false;
  EXPECT_EQ(WindowArrayScript(in).find("--resume"), std::string::npos);
}

TEST(FarmScripts, SeveralWindowsPerTaskAreListedByTheTasksFirstWindow) {
  FarmSolveOptions o = ScriptOptions();
  o.windows_per_task = 2;
  EXPECT_EQ(WindowTasks({0, 1, 2, 5, 7}, 2), (std::vector<std::vector<int>>{{0, 1}, {2, 5}, {7}}));
  EXPECT_EQ(WindowTasks({3}, 4), (std::vector<std::vector<int>>{{3}}));
  FarmScriptInputs in;
  in.options = &o;
  in.paths = ShotPaths(o.out_dir, "sh010", o.shot_dirs[0]);
  in.puppet_dir = o.puppet_dir;
  in.windows = {0, 1, 2, 5, 7};
  const std::string s = WindowArrayScript(in);
  for (const char* line : {"#SBATCH --array=0,2,7\n", "case \"$SLURM_ARRAY_TASK_ID\" in\n",
                           "  0) windows=0,1 ;;\n", "  2) windows=2,5 ;;\n", "  7) windows=7 ;;\n",
                           "--resume --window-index \"$windows\"\n"})
    EXPECT_NE(s.find(line), std::string::npos) << line << " not in\n" << s;
  // An index without windows fails the task rather than solving nothing.
  EXPECT_NE(s.find("*) echo \"sinew farm: no windows for array task $SLURM_ARRAY_TASK_ID\"; echo 2 > "
                   "\"$exit_file\"; exit 2 ;;"),
            std::string::npos)
      << s;
  // The case statement runs after the exit file is named and before the solve.
  EXPECT_LT(s.find("exit_file="), s.find("case "));
  EXPECT_LT(s.find("esac"), s.find(" -q solve "));

  // One task for every window to solve: a whole solve that reads the other checkpoints and
  // blends, without --window-index.
  in.windows = {3, 4};
  const std::string one = WindowArrayScript(in);
  EXPECT_NE(one.find("#SBATCH --array=3\n"), std::string::npos) << one;
  EXPECT_EQ(one.find("--window-index"), std::string::npos) << one;
  EXPECT_EQ(one.find("case "), std::string::npos) << one;
  EXPECT_NE(one.find(" --resume\n"), std::string::npos) << one;
  // It is the shot's blend as well; a task of an array of several is not.
  EXPECT_NE(one.find("echo \"$1\" > /data/farm/farm/sh010/exit/blend;"), std::string::npos) << one;
  EXPECT_EQ(s.find("exit/blend"), std::string::npos) << s;
}

// The one task of an array records its exit status as its own and as the blend's, also when it
// fails or is terminated; the scripts run here with `true`/`false`/`sleep` for sinew.
TEST(FarmScripts, OneTaskRecordsItsExitStatusAsTheBlends) {
  TempDir tmp;
  FarmSolveOptions o = ScriptOptions();
  o.out_dir = tmp.File("farm");
  o.setup_lines.clear();
  FarmScriptInputs in;
  in.options = &o;
  in.paths = ShotPaths(o.out_dir, "sh010", o.shot_dirs[0]);
  in.puppet_dir = o.puppet_dir;
  in.windows = {0, 1, 2};
  o.windows_per_task = 3;
  MakeDirectories(in.paths.exit_dir);
  const std::string script = tmp.File("windows.sbatch");
  const std::string window_exit = in.paths.ExitPath("window_000");
  const std::string blend_exit = in.paths.ExitPath("blend");
  for (const auto& [command, code] :
       std::vector<std::pair<std::string, std::string>>{{"true", "0"}, {"false", "1"}}) {
    o.sinew_command = command;
    WriteFileAtomic(script, WindowArrayScript(in));
    WriteFileAtomic(blend_exit, "stale");
    std::string log;
    RunCommand("SLURM_ARRAY_TASK_ID=0 bash " + script, &log);
    EXPECT_EQ(ReadFileToString(window_exit), code + "\n") << command << "\n" << log;
    EXPECT_EQ(ReadFileToString(blend_exit), code + "\n") << command << "\n" << log;
  }
  // SIGTERM (Slurm's cancel, preemption or requeue) mid-solve: 143 for both.
  o.sinew_command = "sleep 30; true";
  WriteFileAtomic(script, WindowArrayScript(in));
  // As Slurm does, to the task's whole process group, once the trap is set (the start line).
  const std::string task_log = tmp.File("task.log");
  std::string log;
  RunCommand("SLURM_ARRAY_TASK_ID=0 setsid bash " + script + " > " + task_log +
                 " & pid=$!; until [ -s " + task_log + " ]; do sleep 0.05; done; "
                 "/bin/kill -TERM -- -$pid; wait $pid",
             &log);
  log += ReadFileToString(task_log);
  EXPECT_EQ(ReadFileToString(window_exit), "143\n") << log;
  EXPECT_EQ(ReadFileToString(blend_exit), "143\n") << log;
}

TEST(FarmScripts, BlendWaitsForTheArrayAndDiesWithIt) {
  const FarmSolveOptions o = ScriptOptions();
  FarmScriptInputs in;
  in.options = &o;
  in.paths = ShotPaths(o.out_dir, "sh010", o.shot_dirs[0]);
  in.puppet_dir = o.puppet_dir;
  in.dependency = "afterok:1234";
  const std::string s = BlendScript(in);
  EXPECT_NE(s.find("#SBATCH --dependency=afterok:1234\n"), std::string::npos) << s;
  EXPECT_NE(s.find("#SBATCH --kill-on-invalid-dep=yes\n"), std::string::npos) << s;
  EXPECT_NE(s.find("#SBATCH --output=/data/farm/farm/sh010/logs/blend.log\n"), std::string::npos)
      << s;
  EXPECT_NE(s.find(" --blend --skip-if-blended\n"), std::string::npos) << s;
  EXPECT_EQ(s.find("--window-index"), std::string::npos) << s;
  EXPECT_NE(FacsScript(in).find("--out /data/farm/facs/sh010 "), std::string::npos);
  EXPECT_NE(FacsScript(in).find("--baseline facs"), std::string::npos);
  const std::string eval = EvalScript(in);
  EXPECT_NE(eval.find(" eval --json --solve /data/farm/solve/sh010 --shot /data/shots/sh010 "
                      "--puppet /data/puppet > "
                      "/data/farm/eval/sh010.json.partial || exit $?"),
            std::string::npos)
      << eval;
}

TEST(FarmScripts, ShellQuote) {
  EXPECT_EQ(ShellQuote("--window=80"), "--window=80");
  EXPECT_EQ(ShellQuote("/a/b.json"), "/a/b.json");
  EXPECT_EQ(ShellQuote("a b"), "'a b'");
  EXPECT_EQ(ShellQuote("it's"), "'it'\\''s'");
  EXPECT_EQ(ShellQuote("$HOME"), "'$HOME'");
  EXPECT_EQ(ShellQuote(""), "''");
}

TEST(FarmSlurmParse, SqueueLines) {
  const std::vector<SlurmTaskState> s = ParseSqueue(
      "123|0|RUNNING|None\n123|1|PENDING|Resources\n124|N/A|PENDING|Dependency\n"
      "125|2-4%1|PENDING|JobArrayTaskLimit\n\n126|N/A|CANCELLED|DependencyNeverSatisfied\n");
  ASSERT_EQ(s.size(), 5u);
  EXPECT_EQ(s[0].job_id, "123");
  EXPECT_EQ(s[0].task, 0);
  EXPECT_EQ(s[0].state, "RUNNING");
  EXPECT_EQ(s[1].reason, "Resources");
  EXPECT_EQ(s[2].task, -1);
  EXPECT_EQ(s[2].task_spec, "");
  EXPECT_EQ(s[3].task_spec, "2-4%1");
  EXPECT_EQ(s[4].reason, "DependencyNeverSatisfied");
  EXPECT_TRUE(IsLiveState("PENDING"));
  EXPECT_TRUE(IsLiveState("RUNNING"));
  EXPECT_FALSE(IsLiveState("COMPLETED"));
  EXPECT_FALSE(IsLiveState("CANCELLED"));
}

TEST(FarmOptions, BadOptionsNameTheField) {
  TempDir tmp;
  MakeDirectories(tmp.File("puppet"));
  FarmSolveOptions o;
  o.puppet_dir = tmp.File("puppet");
  o.shot_dirs = {tmp.File("shot")};
  o.out_dir = tmp.File("out");
  o.sinew_command = "sinew";
  EXPECT_NO_THROW(o.Check());
  FarmSolveOptions bad = o;
  bad.solve_args = {"--window-index", "3"};
  EXPECT_INPUT_ERROR(bad.Check(), "--window-index is set by the farm");
  bad = o;
  bad.solve_args = {"--window=60"};
  EXPECT_INPUT_ERROR(bad.Check(), "--window is set by the farm");
  bad = o;
  bad.cpus_per_task = 0;
  EXPECT_INPUT_ERROR(bad.Check(), "cpus_per_task");
  bad = o;
  bad.partition = "a b";
  EXPECT_INPUT_ERROR(bad.Check(), "FarmSolveOptions.partition");
  bad = o;
  bad.sbatch_args = {"exclusive"};
  EXPECT_INPUT_ERROR(bad.Check(), "sbatch_args");
  bad = o;
  bad.puppet_dir = tmp.File("none");
  EXPECT_INPUT_ERROR(bad.Check(), "puppet_dir");
  bad = o;
  bad.window.overlap = 50;
  bad.window.length = 60;
  EXPECT_INPUT_ERROR(bad.Check(), "overlap");
}

TEST(FarmStatus, NoFarmFolderIsAnInputError) {
  TempDir tmp;
  EXPECT_INPUT_ERROR(GetFarmStatus(tmp.path(), nullptr), "farm.json: no farm here");
}

// Without Slurm's clients on PATH: what is missing and how to install it, exit status 2.
TEST(FarmWithoutSlurm, SaysWhatIsMissingAndHowToInstall) {
  TempDir tmp;
  const char* path = std::getenv("PATH");
  const std::string saved = path ? path : "";
  setenv("PATH", tmp.path().c_str(), 1);
  const std::string error = testing::ErrorOf([] { FindSlurm(); });
  setenv("PATH", saved.c_str(), 1);
  EXPECT_NE(error.find("sbatch, squeue, scancel, scontrol"), std::string::npos) << error;
  EXPECT_NE(error.find("apt-get install slurm-wlm munge"), std::string::npos) << error;

  for (const std::string& command :
       {"farm solve --puppet " + tmp.path() + " --shot " + tmp.path() + " --out " + tmp.File("o"),
        "farm cancel --out " + tmp.File("o")}) {
    std::string out;
    EXPECT_EQ(RunCommand("env PATH=" + tmp.path() + " " + SinewBinary() + " " + command, &out), 2)
        << out;
    EXPECT_NE(out.find("sinew: error: sinew farm needs Slurm's clients; not on PATH: sbatch"),
              std::string::npos)
        << out;
    EXPECT_NE(out.find("apt-get install slurm-wlm munge"), std::string::npos) << out;
    EXPECT_NE(out.find("scripts/slurm-local.sh start"), std::string::npos) << out;
  }
}

TEST(FarmCli, BadInputExitsTwoNamingIt) {
  TempDir tmp;
  std::string out;
  // Options the farm sets itself, after --.
  EXPECT_EQ(RunCommand(SinewBinary() + " farm solve --puppet " + tmp.path() + " --shot " +
                           tmp.path() + " --out " + tmp.File("o") + " -- --window-index 2",
                       &out),
            2)
      << out;
  if (!FindOnPath("sbatch").empty()) {
    EXPECT_NE(out.find("--window-index is set by the farm"), std::string::npos) << out;
  }
  // A sinew solve option that does not exist, or a bad value, fails at submission.
  for (const char* bad : {"--no-such-option", "--ae-weight abc"}) {
    EXPECT_EQ(RunCommand(SinewBinary() + " farm solve --puppet " + tmp.path() + " --shot " +
                             tmp.path() + " --out " + tmp.File("o") + " -- " + bad,
                         &out),
              2)
        << out;
    if (!FindOnPath("sbatch").empty()) {
      EXPECT_NE(out.find("sinew solve options after --: "), std::string::npos) << out;
    }
  }
  EXPECT_FALSE(FileExists(tmp.File("o")));
  EXPECT_EQ(RunCommand(SinewBinary() + " farm status --out " + tmp.path(), &out), 2) << out;
  EXPECT_NE(out.find("farm.json: no farm here"), std::string::npos) << out;
}

}  // namespace
}  // namespace sinew
