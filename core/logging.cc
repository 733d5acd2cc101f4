#include "core/logging.h"

#include <atomic>
#include <cstdio>
#include <mutex>

#include "core/error.h"

namespace sinew {
namespace {
std::atomic<int> g_level{static_cast<int>(LogLevel::kInfo)};
std::mutex g_mutex;
}  // namespace

void SetLogLevel(LogLevel level) { g_level = static_cast<int>(level); }
LogLevel GetLogLevel() { return static_cast<LogLevel>(g_level.load()); }

const char* ToString(LogLevel level) {
  switch (level) {
    case LogLevel::kDebug: return "debug";
    case LogLevel::kInfo: return "info";
    case LogLevel::kWarning: return "warning";
    case LogLevel::kError: return "error";
    case LogLevel::kSilent: return "silent";
  }
  return "?";
}

LogLevel LogLevelFromString(const std::string& name) {
  for (LogLevel l : {LogLevel::kDebug, LogLevel::kInfo, LogLevel::kWarning, LogLevel::kError,
                     LogLevel::kSilent}) {
    if (name == ToString(l)) return l;
  }
  SINEW_THROW_INPUT() << "log level: expected debug|info|warning|error|silent, got '" << name
                      << "'";
}

namespace internal {
LogMessage::~LogMessage() {
  std::lock_guard<std::mutex> lock(g_mutex);
  const char* prefix = level_ == LogLevel::kWarning ? "warning: "
                       : level_ == LogLevel::kError ? "error: "
                                                    : "";
  std::fprintf(stderr, "%s%s\n", prefix, stream_.str().c_str());
  std::fflush(stderr);
}
}  // namespace internal

}  // namespace sinew
