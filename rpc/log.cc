#include "rpc/log.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace motionsearch::rpc {
namespace {

// The length of the valid UTF-8 sequence at s[i], or 0 if there is none
// (a stray continuation byte, an overlong form, a surrogate, past U+10FFFF,
// or cut short).
size_t Utf8SequenceLength(absl::string_view s, size_t i) {
  const auto byte = [&](size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned char lead = byte(i);
  if (lead < 0x80) return 1;
  size_t n = 0;
  uint32_t cp = 0;
  if ((lead & 0xE0) == 0xC0) {
    n = 2, cp = lead & 0x1F;
  } else if ((lead & 0xF0) == 0xE0) {
    n = 3, cp = lead & 0x0F;
  } else if ((lead & 0xF8) == 0xF0) {
    n = 4, cp = lead & 0x07;
  } else {
    return 0;
  }
  if (i + n > s.size()) return 0;
  for (size_t k = 1; k < n; ++k) {
    if ((byte(i + k) & 0xC0) != 0x80) return 0;
    cp = (cp << 6) | (byte(i + k) & 0x3F);
  }
  static constexpr uint32_t kSmallest[] = {0, 0, 0x80, 0x800, 0x10000};
  if (cp < kSmallest[n] || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return 0;
  return n;
}

}  // namespace

std::string JsonString(absl::string_view s, size_t max_bytes) {
  const bool cut = s.size() > max_bytes;
  if (cut) s = s.substr(0, max_bytes);
  std::string out = "\"";
  out.reserve(s.size() + 8);
  for (size_t i = 0; i < s.size();) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    if (c >= 0x80) {
      const size_t n = Utf8SequenceLength(s, i);
      if (n == 0) {
        out += "\\ufffd";
        ++i;
      } else {
        out.append(s.data() + i, n);
        i += n;
      }
      continue;
    }
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      default:
        if (c < 0x20 || c == 0x7F) {
          absl::StrAppendFormat(&out, "\\u%04x", c);
        } else {
          out += static_cast<char>(c);
        }
    }
    ++i;
  }
  if (cut) out += "...";
  out += '"';
  return out;
}

LogValue::LogValue(absl::string_view s) : json_(JsonString(s)) {}

LogValue::LogValue(double d) : json_(std::isfinite(d) ? absl::StrFormat("%.17g", d) : "null") {}

std::string FormatLogLine(absl::Time time, absl::string_view event, absl::Span<const LogField> fields,
                          int64_t suppressed) {
  std::string line = absl::StrCat("{\"ts\":\"", absl::FormatTime("%Y-%m-%dT%H:%M:%E3SZ", time, absl::UTCTimeZone()),
                                  "\",\"event\":", JsonString(event));
  for (const LogField& f : fields) absl::StrAppend(&line, ",", JsonString(f.first), ":", f.second.json());
  if (suppressed > 0) absl::StrAppend(&line, ",\"suppressed\":", suppressed);
  line += '}';
  return line;
}

EventLog::EventLog(Writer writer, Clock clock) : writer_(std::move(writer)), clock_(std::move(clock)) {}

void EventLog::Write(const std::string& line) { writer_(absl::StrCat(line, "\n")); }

void EventLog::Log(absl::string_view event, absl::Span<const LogField> fields) {
  const std::string line = FormatLogLine(clock_(), event, fields);
  absl::MutexLock lock(&mu_);
  Write(line);
}

bool EventLog::LogRateLimited(absl::string_view limit_key, int max_per_second, absl::string_view event,
                              absl::Span<const LogField> fields) {
  const absl::Time now = clock_();
  absl::MutexLock lock(&mu_);
  auto it = windows_.find(limit_key);
  if (it == windows_.end()) it = windows_.emplace(std::string(limit_key), Window{}).first;
  Window& w = it->second;
  if (now - w.start >= absl::Seconds(1)) {
    w.start = now;
    w.written = 0;
  }
  if (w.written >= max_per_second) {
    ++w.suppressed;
    return false;
  }
  ++w.written;
  Write(FormatLogLine(now, event, fields, w.suppressed));
  w.suppressed = 0;
  return true;
}

EventLog& DefaultEventLog() {
  // One write(2) per line: lines from other processes sharing stderr stay whole too.
  static EventLog* log = new EventLog([](absl::string_view line) {
    size_t done = 0;
    while (done < line.size()) {
      const ssize_t n = ::write(STDERR_FILENO, line.data() + done, line.size() - done);
      if (n <= 0) return;  // stderr gone: nothing sensible to do
      done += static_cast<size_t>(n);
    }
  });
  return *log;
}

void LogEvent(absl::string_view event, std::initializer_list<LogField> fields) {
  DefaultEventLog().Log(event, fields);
}

bool LogEventRateLimited(absl::string_view limit_key, absl::string_view event, std::initializer_list<LogField> fields,
                         int max_per_second) {
  return DefaultEventLog().LogRateLimited(limit_key, max_per_second, event, fields);
}

}  // namespace motionsearch::rpc
