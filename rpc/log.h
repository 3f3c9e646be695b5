// Structured log lines: one JSON object per line on stderr, for events an
// operator or a log pipeline looks for (a replica failing or recovering, a
// request refused), as docs/observability.md describes:
//
//   {"ts":"2026-12-17T10:55:01.234Z","event":"replica_state","shard":2,"address":"10.0.0.7:50051","state":"failing"}
//
// LogEvent("replica_state", {{"shard", 2}, {"address", addr}, {"state", "failing"}});
//
// Values are strings, integers, floating-point numbers or booleans. Strings
// are escaped for JSON, invalid UTF-8 becomes U+FFFD, and a string longer
// than kMaxLogStringBytes is cut (ending in "..."), so client input cannot
// break or flood a line. Thread-safe: lines from several threads never mix.
#ifndef MOTIONSEARCH_RPC_LOG_H_
#define MOTIONSEARCH_RPC_LOG_H_

#include <cstdint>
#include <functional>
#include <initializer_list>
#include <map>
#include <string>
#include "absl/strings/string_view.h"
#include <type_traits>
#include <utility>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "absl/types/span.h"

namespace motionsearch::rpc {

inline constexpr size_t kMaxLogStringBytes = 1024;

// One field's value, already in its JSON form.
class LogValue {
 public:
  LogValue(absl::string_view s);  // NOLINT: implicit, for {"key", value} lists
  LogValue(const char* s) : LogValue(absl::string_view(s == nullptr ? "" : s)) {}  // NOLINT
  LogValue(const std::string& s) : LogValue(absl::string_view(s)) {}               // NOLINT
  LogValue(bool b) : json_(b ? "true" : "false") {}                               // NOLINT
  template <typename T>
    requires(std::is_integral_v<T> && !std::is_same_v<T, bool>)
  LogValue(T n) : json_(std::to_string(n)) {}  // NOLINT
  LogValue(double d);                          // NOLINT; NaN and infinities as null

  const std::string& json() const { return json_; }

 private:
  std::string json_;
};

using LogField = std::pair<absl::string_view, LogValue>;

// `s` as a quoted JSON string: escaped, invalid UTF-8 as U+FFFD, cut past
// `max_bytes` (then ending in "...").
std::string JsonString(absl::string_view s, size_t max_bytes = kMaxLogStringBytes);

// The line (no newline) for an event at `time`: "ts", "event", then the
// fields in order, then "suppressed" when it is above 0.
std::string FormatLogLine(absl::Time time, absl::string_view event, absl::Span<const LogField> fields,
                          int64_t suppressed = 0);

// A sink for log lines with per-key rate limits. The process has one writing
// to stderr (DefaultEventLog); tests make their own with a capturing writer
// and a fake clock.
class EventLog {
 public:
  using Writer = std::function<void(absl::string_view line)>;  // gets the line with its '\n'
  using Clock = std::function<absl::Time()>;
  explicit EventLog(Writer writer, Clock clock = [] { return absl::Now(); });

  void Log(absl::string_view event, absl::Span<const LogField> fields);
  // Logs at most `max_per_second` lines per `limit_key` in any one-second
  // window (a window starts with the first line after the previous window
  // ended); the rest are counted, and the next line written for that key
  // carries "suppressed": how many were dropped since the last one. True when
  // this line was written.
  bool LogRateLimited(absl::string_view limit_key, int max_per_second, absl::string_view event,
                      absl::Span<const LogField> fields);

 private:
  struct Window {
    absl::Time start = absl::InfinitePast();
    int written = 0;
    int64_t suppressed = 0;
  };
  void Write(const std::string& line);

  Writer writer_;
  Clock clock_;
  absl::Mutex mu_;  // one line at a time, and the windows
  std::map<std::string, Window, std::less<>> windows_ ABSL_GUARDED_BY(mu_);
};

// The process's log, writing to stderr.
EventLog& DefaultEventLog();

// Shorthands for DefaultEventLog().
void LogEvent(absl::string_view event, std::initializer_list<LogField> fields = {});
// Default limit: 10 lines per second per key (e.g. "refused/cost").
inline constexpr int kDefaultLogLinesPerSecond = 10;
bool LogEventRateLimited(absl::string_view limit_key, absl::string_view event, std::initializer_list<LogField> fields,
                         int max_per_second = kDefaultLogLinesPerSecond);

}  // namespace motionsearch::rpc

#endif  // MOTIONSEARCH_RPC_LOG_H_
