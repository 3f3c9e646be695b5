// MS_CHECK(condition) << "what went wrong": a precondition checked in every
// build (assert vanishes under NDEBUG, which the default RelWithDebInfo build
// sets). When it fails the process aborts, printing file:line, the condition
// and the streamed message to stderr. For programming errors only: input a
// user can get wrong is an InvalidArgument instead.
#ifndef MOTIONSEARCH_COMMON_UTIL_CHECK_H_
#define MOTIONSEARCH_COMMON_UTIL_CHECK_H_

#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "absl/base/optimization.h"

namespace motionsearch::check_internal {

// Collects the message; its destructor prints it and aborts.
class CheckFailure {
 public:
  CheckFailure(const char* file, int line, const char* condition) {
    stream_ << file << ":" << line << ": check failed: " << condition;
  }
  CheckFailure(const CheckFailure&) = delete;
  CheckFailure& operator=(const CheckFailure&) = delete;
  [[noreturn]] ~CheckFailure() {
    std::fprintf(stderr, "%s\n", stream_.str().c_str());
    std::fflush(stderr);
    std::abort();
  }
  std::ostream& stream() {
    stream_ << ": ";
    return stream_;
  }

 private:
  std::ostringstream stream_;
};

}  // namespace motionsearch::check_internal

// The loop body runs at most once: the failure's destructor aborts at the end
// of the statement. A `while` rather than an `if` leaves no dangling else.
#define MS_CHECK(condition)              \
  while (ABSL_PREDICT_FALSE(!(condition))) \
  ::motionsearch::check_internal::CheckFailure(__FILE__, __LINE__, #condition).stream()

#endif  // MOTIONSEARCH_COMMON_UTIL_CHECK_H_
