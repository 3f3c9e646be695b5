#include "rpc/metrics_testing.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"

namespace motionsearch::rpc::testing {

absl::StatusOr<HttpAnswer> HttpGet(int port, const std::string& path) {
  const int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return absl::InternalError("socket");
  // Every read and write is bounded: a stuck server fails the test, never hangs it.
  timeval timeout{10, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof(timeout));
  setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &timeout, sizeof(timeout));
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
    close(fd);
    return absl::UnavailableError(absl::StrCat("cannot connect to 127.0.0.1:", port));
  }
  const std::string request = absl::StrCat("GET ", path, " HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n");
  if (send(fd, request.data(), request.size(), MSG_NOSIGNAL) != static_cast<ssize_t>(request.size())) {
    close(fd);
    return absl::InternalError("send");
  }
  std::string raw;
  char buffer[65536];
  ssize_t n;
  while ((n = recv(fd, buffer, sizeof(buffer), 0)) > 0) raw.append(buffer, static_cast<size_t>(n));
  close(fd);
  if (n < 0) return absl::DeadlineExceededError(absl::StrCat("127.0.0.1:", port, path, ": no answer within 10 s"));
  const size_t header_end = raw.find("\r\n\r\n");
  if (header_end == std::string::npos) return absl::InternalError(absl::StrCat("not HTTP: ", raw.substr(0, 200)));
  return HttpAnswer{raw.substr(0, raw.find("\r\n")), raw.substr(header_end + 4)};
}

absl::StatusOr<Samples> ParseSamples(const std::string& text) {
  Samples out;
  for (absl::string_view line : absl::StrSplit(text, '\n', absl::SkipEmpty())) {
    if (line.front() == '#') continue;
    const size_t space = line.rfind(' ');
    double value = 0;
    if (space == absl::string_view::npos || !absl::SimpleAtod(line.substr(space + 1), &value)) {
      return absl::InvalidArgumentError(absl::StrCat("not a sample: '", line, "'"));
    }
    absl::string_view series = line.substr(0, space);
    Labels labels;
    std::string name(series);
    if (const size_t brace = series.find('{'); brace != absl::string_view::npos) {
      name = std::string(series.substr(0, brace));
      absl::string_view inner = absl::StripSuffix(series.substr(brace + 1), "}");
      // The label values our servers write hold no quotes, commas or '=', so a plain split is exact.
      for (absl::string_view pair : absl::StrSplit(inner, ',', absl::SkipEmpty())) {
        std::pair<std::string, std::string> kv = absl::StrSplit(pair, absl::MaxSplits('=', 1));
        labels[kv.first] = std::string(absl::StripSuffix(absl::StripPrefix(kv.second, "\""), "\""));
      }
    }
    out.emplace(name, std::pair{labels, value});
  }
  return out;
}

std::optional<double> Sample(const Samples& samples, const std::string& name, const Labels& labels) {
  auto [begin, end] = samples.equal_range(name);
  for (auto it = begin; it != end; ++it) {
    if (it->second.first == labels) return it->second.second;
  }
  return std::nullopt;
}

double SampleOr0(const Samples& samples, const std::string& name, const Labels& labels) {
  return Sample(samples, name, labels).value_or(0);
}

absl::StatusOr<Samples> Scrape(int port) {
  absl::StatusOr<HttpAnswer> answer = HttpGet(port, "/metrics");
  if (!answer.ok()) return answer.status();
  if (answer->status_line.find(" 200") == std::string::npos) {
    return absl::InternalError(absl::StrCat("/metrics answered '", answer->status_line, "'"));
  }
  return ParseSamples(answer->body);
}

}  // namespace motionsearch::rpc::testing
