#pragma once
// Minimal leveled logging to stderr. Libraries never print to stdout.

#include <sstream>
#include <string>

namespace sinew {

enum class LogLevel { kDebug = 0, kInfo = 1, kWarning = 2, kError = 3, kSilent = 4 };

// Messages below this level are dropped. Default kInfo.
void SetLogLevel(LogLevel level);
LogLevel GetLogLevel();
const char* ToString(LogLevel level);
// Parses "debug", "info", "warning", "error", "silent"; throws InputError otherwise.
LogLevel LogLevelFromString(const std::string& name);

namespace internal {
class LogMessage {
 public:
  explicit LogMessage(LogLevel level) : level_(level) {}
  ~LogMessage();
  std::ostream& stream() { return stream_; }

 private:
  LogLevel level_;
  std::ostringstream stream_;
};
}  // namespace internal

}  // namespace sinew

#define SINEW_LOG(level)                                                          \
  if (::sinew::LogLevel::k##level < ::sinew::GetLogLevel()) {                      \
  } else                                                                           \
    ::sinew::internal::LogMessage(::sinew::LogLevel::k##level).stream()
