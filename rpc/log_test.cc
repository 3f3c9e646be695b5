#include "rpc/log.h"

#include <atomic>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_split.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace motionsearch::rpc {
namespace {

using ::testing::HasSubstr;

const absl::Time kT0 = absl::FromUnixMillis(1797508501234);  // 2026-12-17T11:55:01.234Z

TEST(LogLineTest, FieldsInOrderAfterTimeAndEvent) {
  const std::vector<LogField> fields = {{"shard", 2}, {"address", "10.0.0.7:50051"}, {"serving", false}, {"p95_s", 0.25}};
  EXPECT_EQ(FormatLogLine(kT0, "replica_state", fields),
            R"({"ts":"2026-12-17T11:55:01.234Z","event":"replica_state","shard":2,"address":"10.0.0.7:50051",)"
            R"("serving":false,"p95_s":0.25})");
}

TEST(LogLineTest, SuppressedCountOnlyWhenAboveZero) {
  EXPECT_THAT(FormatLogLine(kT0, "refused", {}, 3), HasSubstr(R"(,"suppressed":3})"));
  EXPECT_THAT(FormatLogLine(kT0, "refused", {}, 0), ::testing::Not(HasSubstr("suppressed")));
}

TEST(LogLineTest, HostileStringsStayOneValidJsonLine) {
  // Quotes, backslashes, newlines, control bytes, invalid UTF-8 and valid
  // multi-byte characters, in a key and a value.
  const std::string nasty = std::string("a\"b\\c\nd\re\tf\x01g\x7fh\xff\xc3(i\xe2\x82\xac") + "\xed\xa0\x80" + "é";
  const std::string line = FormatLogLine(kT0, "ev\"ent", {{nasty, nasty}});
  EXPECT_EQ(line.find('\n'), std::string::npos);
  const nlohmann::json j = nlohmann::json::parse(line);  // throws if not valid JSON (and UTF-8)
  EXPECT_EQ(j["event"], "ev\"ent");
  const std::string want = "a\"b\\c\nd\re\tf\x01g\x7fh\xEF\xBF\xBD\xEF\xBF\xBD(i\xe2\x82\xac"
                           "\xEF\xBF\xBD\xEF\xBF\xBD\xEF\xBF\xBD"
                           "é";
  EXPECT_EQ(j[want], want);
}

TEST(LogLineTest, LongStringsAreCut) {
  const std::string big(100000, 'x');
  const nlohmann::json j = nlohmann::json::parse(FormatLogLine(kT0, "e", {{"input", big}}));
  const std::string got = j["input"];
  EXPECT_EQ(got, std::string(kMaxLogStringBytes, 'x') + "...");
}

TEST(LogLineTest, NonFiniteNumbersAreNull) {
  const nlohmann::json j = nlohmann::json::parse(FormatLogLine(kT0, "e", {{"x", 1.0 / 0.0}, {"n", int64_t{-5}}}));
  EXPECT_TRUE(j["x"].is_null());
  EXPECT_EQ(j["n"], -5);
}

struct Captured {
  absl::Mutex mu;
  std::vector<std::string> lines;
};

TEST(EventLogTest, RateLimitPerKeyCountsWhatItDropped) {
  Captured out;
  absl::Time now = kT0;
  EventLog log([&](absl::string_view line) {
    absl::MutexLock lock(&out.mu);
    out.lines.emplace_back(line);
  }, [&] { return now; });
  int written = 0;
  for (int i = 0; i < 10; ++i) written += log.LogRateLimited("refused/cost", 3, "refused", {{"reason", "cost"}});
  EXPECT_EQ(written, 3);
  // Another key has its own budget.
  EXPECT_TRUE(log.LogRateLimited("refused/inflight", 3, "refused", {{"reason", "inflight"}}));
  // Still within the same second: dropped.
  now += absl::Milliseconds(999);
  EXPECT_FALSE(log.LogRateLimited("refused/cost", 3, "refused", {{"reason", "cost"}}));
  // A new window: written, carrying the 8 dropped.
  now += absl::Milliseconds(2);
  EXPECT_TRUE(log.LogRateLimited("refused/cost", 3, "refused", {{"reason", "cost"}}));
  EXPECT_TRUE(log.LogRateLimited("refused/cost", 3, "refused", {{"reason", "cost"}}));
  ASSERT_EQ(out.lines.size(), 6u);
  for (const std::string& l : out.lines) {
    ASSERT_FALSE(l.empty());
    EXPECT_EQ(l.back(), '\n');
  }
  EXPECT_EQ(nlohmann::json::parse(out.lines[4]).value("suppressed", 0), 8);
  EXPECT_FALSE(nlohmann::json::parse(out.lines[5]).contains("suppressed"));
  EXPECT_FALSE(nlohmann::json::parse(out.lines[0]).contains("suppressed"));
}

TEST(EventLogTest, LinesFromManyThreadsStayWhole) {
  std::string buffer;  // appended to in pieces, as a writer may be called
  EventLog log([&](absl::string_view line) {
    const size_t half = line.size() / 2;
    buffer.append(line.data(), half);
    std::this_thread::yield();
    buffer.append(line.data() + half, line.size() - half);
  });
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&log, t] {
      for (int i = 0; i < 200; ++i) log.Log("tick", {{"thread", t}, {"i", i}, {"text", std::string(50, 'a' + t)}});
    });
  }
  for (std::thread& t : threads) t.join();
  const std::vector<std::string> lines = absl::StrSplit(buffer, '\n', absl::SkipEmpty());
  ASSERT_EQ(lines.size(), 800u);
  for (const std::string& l : lines) {
    const nlohmann::json j = nlohmann::json::parse(l);
    EXPECT_EQ(j["text"], std::string(50, 'a' + j["thread"].get<int>()));
  }
}

}  // namespace
}  // namespace motionsearch::rpc
