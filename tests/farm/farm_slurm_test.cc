// `sinew farm` against a running Slurm cluster (in CI the one-node cluster of
// scripts/slurm-local.sh): farm-solved curves bit-identical to a local `sinew solve`, also after a
// window task is requeued mid-run; a failing window keeps the blend from running and `farm status`
// names it and its log; a rerun resubmits only what did not finish. Skipped, with the reason,
// only when no cluster answers.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/file.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <thread>

#include "core/file.h"
#include "core/json.h"
#include "farm/farm.h"
#include "farm/slurm.h"
#include "tests/testing/testing.h"

namespace sinew {
namespace {

using testing::RunCommand;
using testing::SinewBinary;

// The solve options of every run here: four windows of the 240-frame shot.
const char* kWindowArgs = "--window 80 --overlap 8";

// Why the cluster cannot be used, or "" when it can.
std::string SlurmUnavailable() {
  if (FindOnPath("sbatch").empty() || FindOnPath("scontrol").empty())
    return "Slurm's clients are not installed (apt-get install slurm-wlm munge; scripts/setup.sh)";
  const ProgramResult r = RunProgram({"scontrol", "ping"});
  if (r.exit_code != 0 || r.out.find("is UP") == std::string::npos)
    return "no Slurm controller answers (scripts/slurm-local.sh start): " + r.out + r.err;
  const ProgramResult s = RunProgram({"sinfo", "-h", "-o", "%t"});
  if (s.out.find("idle") == std::string::npos && s.out.find("mix") == std::string::npos &&
      s.out.find("alloc") == std::string::npos)
    return "the cluster has no node taking jobs (sinfo: " + s.out + ")";
  return "";
}

// A small actor, puppet and triangulated 240-frame shot, and its local solve: made once, by the
// first test process, under a lock (ctest runs each test in its own process).
struct FarmData {
  std::string root, puppet, shot, local;
};

const FarmData& Data() {
  static FarmData d = [] {
    FarmData d;
    const char* base = std::getenv("SINEW_TEST_TMP");
    d.root =
        std::string(base ? base : std::filesystem::temp_directory_path().string()) + "/farm_data";
    d.puppet = d.root + "/puppet";
    d.shot = d.root + "/sh010";
    d.local = d.root + "/local";
    MakeDirectories(d.root);
    const int lock = ::open((d.root + "/.lock").c_str(), O_CREAT | O_RDWR, 0644);
    ::flock(lock, LOCK_EX);
    // Made by this binary; regenerated when the binary changes.
    const std::string stamp =
        std::to_string(std::filesystem::file_size(SinewBinary())) + " " +
        std::to_string(std::filesystem::last_write_time(SinewBinary()).time_since_epoch().count());
    const std::string stamp_file = d.root + "/complete";
    if (!FileExists(stamp_file) || ReadFileToString(stamp_file) != stamp) {
      const std::string bin = SinewBinary() + " -q ";
      const std::string a = d.root + "/synth";
      std::filesystem::remove_all(d.shot);
      std::filesystem::remove_all(d.local);
      std::string log;
      for (const std::string& c :
           {"synth actor --vertices 3000 --frames 300 --threads 2 --out " + a,
            "synth shot --frames 240 --seed 7 --threads 2 --actor " + a + " --out " + d.shot,
            "train --ae-epochs 20 --facs-shapes 20 --threads 2 --actor " + a + "/actor --dataset " +
                a + "/dataset --out " + d.puppet,
            "triangulate --shot " + d.shot + " --actor " + a + "/actor",
            "solve --threads 2 " + std::string(kWindowArgs) + " --puppet " + d.puppet + " --shot " +
                d.shot + " --out " + d.local}) {
        if (RunCommand(bin + c, &log) != 0) {
          ADD_FAILURE() << c << "\n" << log;
          break;
        }
      }
      WriteFileAtomic(stamp_file, stamp);
    }
    ::flock(lock, LOCK_UN);
    ::close(lock);
    return d;
  }();
  return d;
}

std::string FarmSolve(const std::string& out, const std::string& extra = "") {
  const FarmData& d = Data();
  return SinewBinary() + " farm solve --puppet " + d.puppet + " --shot " + d.shot + " --out " +
         out + " " + kWindowArgs + " " + extra;
}

// `sinew farm status --json`, parsed; its exit status in *code.
Json Status(const std::string& out, int* code = nullptr) {
  std::string text;
  const int rc =
      RunCommand(SinewBinary() + " farm status --json --out " + out + " 2>/dev/null", &text);
  if (code) *code = rc;
  return Json::parse(text, nullptr, false);
}

// Waits until nothing of the farm is pending or running (at most `timeout_s`); false on timeout.
bool WaitForFarm(const std::string& out, double timeout_s = 240) {
  const auto start = std::chrono::steady_clock::now();
  while (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() <
         timeout_s) {
    const Json s = Status(out);
    if (s.is_discarded()) {
      std::string text;
      RunCommand(SinewBinary() + " farm status --json --out " + out, &text);
      ADD_FAILURE() << "sinew farm status --json printed no JSON:\n" << text;
      return false;
    }
    bool busy = false;
    for (const Json& shot : s["shots"])
      for (const char* list : {"window_jobs", "jobs"})
        for (const Json& j : shot[list]) busy |= j["state"] == "pending" || j["state"] == "running";
    if (!busy) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(250));
  }
  return false;
}

// The farm's curves against the local solve's: the CSV and Maya files byte for byte, the JSON's
// values exactly.
void ExpectIdenticalToLocal(const std::string& out) {
  const FarmData& d = Data();
  const std::string farm = out + "/solve/sh010";
  for (const char* f : {"curves.csv", "curves.anim"}) {
    ASSERT_TRUE(FileExists(farm + "/" + f)) << f;
    EXPECT_TRUE(ReadFileToString(farm + "/" + f) == ReadFileToString(d.local + "/" + f))
        << f << " differs";
  }
  const Json a = ReadJson(farm + "/curves.json"), b = ReadJson(d.local + "/curves.json");
  EXPECT_EQ(a["channels"], b["channels"]);
  ASSERT_TRUE(a.contains("values") || a.contains("curves"));
  for (const char* key : {"values", "curves", "channels", "fps", "first_frame"}) {
    if (b.contains(key)) {
      EXPECT_EQ(a[key], b[key]) << key;
    }
  }
}

// Removes what made a window fail, reruns the farm with `args`, and expects the rerun to skip
// the windows `skipped` ("0 1 3"), to submit `submitted` ("2"; "": not checked) and to end
// complete with the local solve's curves.
void RerunToCompletion(const std::string& out, const std::string& obstacle, const std::string& args,
                       const std::string& skipped, const std::string& submitted) {
  std::filesystem::remove_all(obstacle);
  std::string log;
  ASSERT_EQ(RunCommand(FarmSolve(out, args), &log), 0) << log;
  EXPECT_NE(log.find("skipped window(s) " + skipped), std::string::npos) << log;
  if (!submitted.empty()) {
    EXPECT_NE(log.find("window(s) " + submitted + ": job array"), std::string::npos) << log;
  }
  ASSERT_TRUE(WaitForFarm(out));
  int code = -1;
  EXPECT_EQ(Status(out, &code)["complete"], true);
  EXPECT_EQ(code, 0);
  ExpectIdenticalToLocal(out);
}

class FarmSlurm : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string why = SlurmUnavailable();
    if (!why.empty()) GTEST_SKIP() << why;
    ASSERT_TRUE(FileExists(Data().local + "/curves.csv")) << "test data not made";
  }
  testing::TempDir tmp_;
};

TEST_F(FarmSlurm, CurvesBitIdenticalToLocalSolve) {
  const std::string out = tmp_.File("farm");
  std::string log;
  ASSERT_EQ(RunCommand(FarmSolve(out, "--eval --facs --mem 1G"), &log), 0) << log;
  EXPECT_NE(log.find("shot sh010: 4 window(s)"), std::string::npos) << log;
  EXPECT_NE(log.find("window(s) 0 1 2 3: job array "), std::string::npos) << log;
  EXPECT_NE(log.find("(afterok:"), std::string::npos) << log;
  for (const char* script : {"windows.sbatch", "blend.sbatch", "facs.sbatch", "eval.sbatch"})
    EXPECT_TRUE(FileExists(out + "/farm/sh010/" + script)) << script;
  ASSERT_TRUE(WaitForFarm(out));
  int code = -1;
  const Json s = Status(out, &code);
  EXPECT_EQ(code, 0) << s.dump(1);
  EXPECT_TRUE(s["complete"].get<bool>()) << s.dump(1);
  ExpectIdenticalToLocal(out);
  // The eval job's reports of the solve and of the FACS baseline's.
  for (const char* report : {"sh010.json", "sh010.facs.json"}) {
    const Json eval = ReadJson(out + "/eval/" + report);
    EXPECT_GT(eval["solve_vertex_error"]["mean_mm"].get<double>(), 0.0) << report;
  }
  EXPECT_TRUE(FileExists(out + "/facs/sh010/curves.json"));

  // A rerun of a complete farm submits nothing.
  ASSERT_EQ(RunCommand(FarmSolve(out, "--eval --facs --mem 1G"), &log), 0) << log;
  EXPECT_NE(log.find("complete (4 window checkpoints and the curves); nothing submitted"),
            std::string::npos)
      << log;
}

TEST_F(FarmSlurm, RequeuedWindowMidRunStillIdentical) {
  const std::string out = tmp_.File("farm");
  std::string log;
  ASSERT_EQ(RunCommand(FarmSolve(out, "--mem 1G"), &log), 0) << log;
  const Json manifest = ReadJson(out + "/farm.json");
  const std::string array =
      manifest["shots"]["sh010"]["submissions"][0]["array_job"].get<std::string>();
  // Requeue window 1 once its solve has started, before it has written its checkpoint.
  const std::string checkpoint = out + "/solve/sh010/windows/window_001.json";
  const std::string task_log_path = out + "/farm/sh010/logs/window_001.log";
  bool requeued = false;
  const auto start = std::chrono::steady_clock::now();
  while (!requeued &&
         std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() < 120) {
    const bool started = FileExists(task_log_path) &&
                         ReadFileToString(task_log_path).find("attempt 1,") != std::string::npos;
    if (started && !FileExists(checkpoint)) {
      const ProgramResult r = RunProgram({"scontrol", "requeue", array + "_1"});
      ASSERT_EQ(r.exit_code, 0) << r.err;
      requeued = true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_TRUE(requeued);
  ASSERT_TRUE(WaitForFarm(out));
  int code = -1;
  const Json s = Status(out, &code);
  EXPECT_EQ(code, 0) << s.dump(1);
  ExpectIdenticalToLocal(out);
  // Its log holds both attempts: the first terminated before it finished, the second finished.
  const std::string task_log = ReadFileToString(out + "/farm/sh010/logs/window_001.log");
  EXPECT_NE(task_log.find("attempt 1,"), std::string::npos) << task_log;
  EXPECT_NE(task_log.find("attempt 2,"), std::string::npos) << task_log;
  const size_t second = task_log.find("attempt 2,");
  EXPECT_NE(task_log.substr(0, second).find("window_001: terminated (SIGTERM)"), std::string::npos)
      << task_log;
  EXPECT_EQ(task_log.substr(0, second).find("exit 0"), std::string::npos) << task_log;
  EXPECT_NE(task_log.find("window_001: exit 0", second), std::string::npos) << task_log;
}

TEST_F(FarmSlurm, FailingWindowStopsTheBlendAndStatusNamesIt) {
  const std::string out = tmp_.File("farm");
  // A directory where window 2's checkpoint goes: its task cannot write it and fails.
  const std::string obstacle = out + "/solve/sh010/windows/window_002.json";
  MakeDirectories(obstacle + "/in_the_way");
  std::string log;
  ASSERT_EQ(RunCommand(FarmSolve(out, "--mem 1G"), &log), 0) << log;
  ASSERT_TRUE(WaitForFarm(out));
  int code = -1;
  const Json s = Status(out, &code);
  EXPECT_EQ(code, 1) << s.dump(1);
  EXPECT_TRUE(s["failed"].get<bool>());
  const Json& shot = s["shots"][0];
  EXPECT_EQ(shot["window_jobs"][2]["state"], "failed") << shot.dump(1);
  EXPECT_EQ(shot["window_jobs"][2]["log"], out + "/farm/sh010/logs/window_002.log");
  for (int k : {0, 1, 3}) EXPECT_EQ(shot["window_jobs"][k]["state"], "done") << k;
  EXPECT_EQ(shot["jobs"][0]["name"], "blend");
  EXPECT_EQ(shot["jobs"][0]["state"], "not run") << shot.dump(1);
  EXPECT_FALSE(FileExists(out + "/solve/sh010/curves.json"));
  EXPECT_FALSE(FileExists(out + "/farm/sh010/logs/blend.log"));
  // The text names the window and its log, and the error from the log.
  std::string text;
  EXPECT_EQ(RunCommand(SinewBinary() + " farm status --out " + out, &text), 1) << text;
  EXPECT_NE(text.find("window 2: failed (exit "), std::string::npos) << text;
  EXPECT_NE(text.find("log " + out + "/farm/sh010/logs/window_002.log"), std::string::npos) << text;
  EXPECT_NE(text.find("sinew: "), std::string::npos) << text;
  EXPECT_NE(text.find("blend: not run (waits on window(s) 2"), std::string::npos) << text;

  // The cause removed, a rerun resubmits window 2 alone and the blend.
  RerunToCompletion(out, obstacle, "--mem 1G", "0 1 3", "2");
}

TEST_F(FarmSlurm, SeveralWindowsPerTaskIdenticalAndAFailureNamesItsWindow) {
  const std::string out = tmp_.File("farm");
  // Window 3 cannot write its checkpoint: the task of windows 2 and 3 fails.
  const std::string obstacle = out + "/solve/sh010/windows/window_003.json";
  MakeDirectories(obstacle + "/in_the_way");
  std::string log;
  ASSERT_EQ(RunCommand(FarmSolve(out, "--mem 1G --windows-per-task 2 --cpus-per-task 2"), &log), 0)
      << log;
  EXPECT_NE(log.find("window(s) 0 1 2 3: job array "), std::string::npos) << log;
  const std::string script = ReadFileToString(out + "/farm/sh010/windows.sbatch");
  EXPECT_NE(script.find("#SBATCH --array=0,2\n"), std::string::npos) << script;
  ASSERT_TRUE(WaitForFarm(out));
  int code = -1;
  const Json s = Status(out, &code);
  EXPECT_EQ(code, 1) << s.dump(1);
  const Json& shot = s["shots"][0];
  EXPECT_EQ(shot["window_jobs"][3]["state"], "failed") << shot.dump(1);
  EXPECT_EQ(shot["window_jobs"][3]["log"], out + "/farm/sh010/logs/window_002.log");
  for (int k : {0, 1}) EXPECT_EQ(shot["window_jobs"][k]["state"], "done") << k;
  EXPECT_EQ(shot["jobs"][0]["state"], "not run") << shot.dump(1);

  // The cause removed, the rerun submits what has no checkpoint.
  RerunToCompletion(out, obstacle, "--mem 1G --windows-per-task 2 --cpus-per-task 2", "0 1", "");
}

TEST_F(FarmSlurm, OneTaskForTheShotBlendsItselfWithoutABlendJob) {
  const std::string out = tmp_.File("farm");
  std::string log;
  ASSERT_EQ(RunCommand(FarmSolve(out, "--mem 1G --windows-per-task 4 --cpus-per-task 2"), &log), 0)
      << log;
  EXPECT_NE(log.find("blend: by the array's one task"), std::string::npos) << log;
  EXPECT_FALSE(FileExists(out + "/farm/sh010/blend.sbatch"));
  const Json manifest = ReadJson(out + "/farm.json");
  const Json& sub = manifest["shots"]["sh010"]["submissions"][0];
  EXPECT_EQ(sub["blend_job"], sub["array_job"]);
  ASSERT_TRUE(WaitForFarm(out));
  int code = -1;
  const Json s = Status(out, &code);
  EXPECT_EQ(code, 0) << s.dump(1);
  EXPECT_TRUE(s["complete"].get<bool>()) << s.dump(1);
  const Json& blend = s["shots"][0]["jobs"][0];
  EXPECT_EQ(blend["name"], "blend");
  EXPECT_EQ(blend["state"], "done") << blend.dump(1);
  EXPECT_EQ(blend["job_id"], sub["array_job"].get<std::string>() + "_0");
  EXPECT_EQ(blend["log"], out + "/farm/sh010/logs/window_000.log");
  ExpectIdenticalToLocal(out);
  EXPECT_FALSE(FileExists(out + "/farm/sh010/logs/blend.log"));
}

TEST_F(FarmSlurm, CancelThenRerun) {
  const std::string out = tmp_.File("farm");
  std::string log;
  ASSERT_EQ(RunCommand(FarmSolve(out, "--mem 1G"), &log), 0) << log;
  ASSERT_EQ(RunCommand(SinewBinary() + " farm cancel --out " + out, &log), 0) << log;
  EXPECT_NE(log.find("cancelled job(s)"), std::string::npos) << log;
  ASSERT_TRUE(WaitForFarm(out));
  int code = -1;
  const Json s = Status(out, &code);
  EXPECT_EQ(code, 1) << s.dump(1);
  EXPECT_FALSE(FileExists(out + "/solve/sh010/curves.json"));
  ASSERT_EQ(RunCommand(FarmSolve(out, "--mem 1G"), &log), 0) << log;
  ASSERT_TRUE(WaitForFarm(out));
  EXPECT_EQ(Status(out, &code)["complete"], true);
  ExpectIdenticalToLocal(out);
}

}  // namespace
}  // namespace sinew
