#pragma once
// Errors: InputError for bad input, files and options; SINEW_CHECK for programmer bugs.

#include <sstream>
#include <stdexcept>
#include <string>

namespace sinew {

// Bad input, file or option. The message names the file, field or line and what was expected.
class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& message) : std::runtime_error(message) {}
};

namespace internal {
// Streams a message and aborts in its destructor (never throws).
class CheckFailure {
 public:
  CheckFailure(const char* file, int line, const char* condition);
  [[noreturn]] ~CheckFailure();
  std::ostream& stream() { return stream_; }

 private:
  std::ostringstream stream_;
};
// Builds an InputError message with the stream syntax and throws it.
class InputErrorBuilder {
 public:
  std::ostream& stream() { return stream_; }
  [[noreturn]] void Throw() const { throw InputError(stream_.str()); }

 private:
  std::ostringstream stream_;
};
struct Voidify {
  void operator&(std::ostream&) {}
};
}  // namespace internal

}  // namespace sinew

// Aborts with the file, line, condition and streamed message when `condition` is false.
#define SINEW_CHECK(condition)            \
  (condition) ? (void)0                   \
              : ::sinew::internal::Voidify() & \
                    ::sinew::internal::CheckFailure(__FILE__, __LINE__, #condition).stream()
#define SINEW_CHECK_EQ(a, b) SINEW_CHECK((a) == (b)) << (a) << " vs " << (b) << " "
#define SINEW_CHECK_LT(a, b) SINEW_CHECK((a) < (b)) << (a) << " vs " << (b) << " "
#define SINEW_CHECK_LE(a, b) SINEW_CHECK((a) <= (b)) << (a) << " vs " << (b) << " "
#define SINEW_CHECK_GT(a, b) SINEW_CHECK((a) > (b)) << (a) << " vs " << (b) << " "
#define SINEW_CHECK_GE(a, b) SINEW_CHECK((a) >= (b)) << (a) << " vs " << (b) << " "

// Throws sinew::InputError with a streamed message: SINEW_THROW_INPUT() << path << ": ...";
#define SINEW_THROW_INPUT()                                                   \
  for (::sinew::internal::InputErrorBuilder sinew_builder_;; sinew_builder_.Throw()) \
  sinew_builder_.stream()
