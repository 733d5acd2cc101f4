#pragma once
// Progress of long work on stderr: "label: 120/7000 frames (35.2/s, ETA 3m15s)".

#include <atomic>
#include <chrono>
#include <mutex>
#include <string>

namespace sinew {

class Progress {
 public:
  // `total` work items called `unit` ("frames", "windows"). Prints at most every `interval_s`.
  Progress(std::string label, long total, std::string unit = "items", double interval_s = 1.0);
  ~Progress();
  // Adds `count` finished items (thread safe).
  void Advance(long count = 1);
  // Prints the final line (called by the destructor if not called before).
  void Finish();

  // Global switch (the CLI's --quiet); tests keep it off to keep logs short.
  static void SetEnabled(bool enabled);
  static bool Enabled();

 private:
  void Print(bool final_line);

  std::string label_, unit_;
  long total_;
  double interval_s_;
  std::atomic<long> done_{0};
  std::chrono::steady_clock::time_point start_, last_print_;
  std::mutex mutex_;
  bool finished_ = false;
};

// Formats seconds as "2h03m", "3m15s", "12.3s".
std::string FormatDuration(double seconds);

}  // namespace sinew
