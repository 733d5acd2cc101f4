#include "core/progress.h"

#include <cstdio>

namespace sinew {
namespace {
std::atomic<bool> g_enabled{true};
}

void Progress::SetEnabled(bool enabled) { g_enabled = enabled; }
bool Progress::Enabled() { return g_enabled; }

std::string FormatDuration(double seconds) {
  char buf[64];
  if (seconds < 60) {
    std::snprintf(buf, sizeof(buf), "%.1fs", seconds);
  } else if (seconds < 3600) {
    std::snprintf(buf, sizeof(buf), "%dm%02ds", int(seconds) / 60, int(seconds) % 60);
  } else {
    std::snprintf(buf, sizeof(buf), "%dh%02dm", int(seconds) / 3600, (int(seconds) / 60) % 60);
  }
  return buf;
}

Progress::Progress(std::string label, long total, std::string unit, double interval_s)
    : label_(std::move(label)),
      unit_(std::move(unit)),
      total_(total),
      interval_s_(interval_s),
      start_(std::chrono::steady_clock::now()),
      last_print_(start_) {}

Progress::~Progress() { Finish(); }

void Progress::Advance(long count) {
  done_ += count;
  if (!g_enabled) return;
  const auto now = std::chrono::steady_clock::now();
  std::unique_lock<std::mutex> lock(mutex_, std::try_to_lock);
  if (!lock.owns_lock()) return;
  if (std::chrono::duration<double>(now - last_print_).count() >= interval_s_) {
    last_print_ = now;
    Print(false);
  }
}

void Progress::Finish() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (finished_) return;
  finished_ = true;
  if (g_enabled) Print(true);
}

void Progress::Print(bool final_line) {
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const long done = done_;
  const double rate = elapsed > 0 ? done / elapsed : 0.0;
  if (final_line) {
    std::fprintf(stderr, "%s: %ld %s in %s (%.1f/s)\n", label_.c_str(), done, unit_.c_str(),
                 FormatDuration(elapsed).c_str(), rate);
  } else {
    const double eta = rate > 0 ? (total_ - done) / rate : 0.0;
    std::fprintf(stderr, "%s: %ld/%ld %s (%.1f/s, ETA %s)\n", label_.c_str(), done, total_,
                 unit_.c_str(), rate, FormatDuration(eta).c_str());
  }
  std::fflush(stderr);
}

}  // namespace sinew
