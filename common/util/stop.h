// StopToken: whether long work should stop because its deadline passed or
// its caller went away. Polled inside the loops of parsing, encoding and
// scoring, so a request that is no longer wanted stops within a few
// milliseconds instead of running to its end.
//
// A default StopToken never stops (embedded use, tools). ShouldStop is cheap
// enough for inner loops: it reads the clock only every kCheckEvery calls.
// Copies share nothing but the deadline and the callback; a token is used by
// one thread at a time (each thread polls its own copy).
#ifndef MOTIONSEARCH_COMMON_UTIL_STOP_H_
#define MOTIONSEARCH_COMMON_UTIL_STOP_H_

#include <chrono>
#include <functional>
#include <string>
#include <utility>

#include "absl/status/status.h"

namespace motionsearch {

class StopToken {
 public:
  using Clock = std::chrono::steady_clock;

  StopToken() = default;
  // Stops once `deadline` has passed or `cancelled` (may be empty; must be
  // thread-safe and fast) says yes.
  explicit StopToken(Clock::time_point deadline, std::function<bool()> cancelled = nullptr)
      : deadline_(deadline), cancelled_(std::move(cancelled)), armed_(true) {}

  // The same for a deadline on the system clock (gRPC's and the
  // coordinator's), carried over to the steady clock now.
  static StopToken ForSystemDeadline(std::chrono::system_clock::time_point deadline,
                                     std::function<bool()> cancelled = nullptr) {
    const auto left = deadline - std::chrono::system_clock::now();
    const auto steady = left > std::chrono::hours(24 * 365) ? Clock::time_point::max()
                                                            : Clock::now() + std::chrono::duration_cast<Clock::duration>(left);
    return StopToken(steady, std::move(cancelled));
  }

  // Polls the clock and the callback every kCheckEvery calls; once true,
  // stays true.
  bool ShouldStop() const {
    if (!armed_ || stopped_) return stopped_;
    if (++calls_ % kCheckEvery != 0) return false;
    return CheckNow();
  }
  // Checks now, whatever the call count (before or after a costly step).
  bool CheckNow() const {
    if (!armed_) return false;
    if (!stopped_) stopped_ = Clock::now() >= deadline_ || (cancelled_ && cancelled_());
    return stopped_;
  }
  // What to answer once stopped: CANCELLED when the caller went away,
  // else DEADLINE_EXCEEDED; `what` says which work stopped.
  absl::Status StopStatus(const char* what) const {
    if (cancelled_ && cancelled_()) return absl::CancelledError(std::string(what) + ": the caller went away");
    return absl::DeadlineExceededError(std::string(what) + ": stopped at the request's deadline");
  }
  bool armed() const { return armed_; }
  Clock::time_point deadline() const { return deadline_; }

  static constexpr int kCheckEvery = 256;

 private:
  Clock::time_point deadline_ = Clock::time_point::max();
  std::function<bool()> cancelled_;
  bool armed_ = false;
  mutable bool stopped_ = false;
  mutable unsigned calls_ = 0;
};

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_UTIL_STOP_H_
