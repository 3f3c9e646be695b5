// motionsearch health: asks a server's grpc.health.v1 service, over TLS
// like every other client (docs/security.md); exits 0 only on SERVING. The
// Kubernetes exec probes use it, since native gRPC probes cannot do TLS.
#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "common/util/flags.h"
#include "cli/remote.h"
#include "cli/verbs.h"

namespace motionsearch::cli {
namespace {

const flags::VerbSpec kSpec = {
    "health",
    "--server HOST:PORT [--service NAME] [--tls-ca FILE] [--tls-cert FILE --tls-key FILE] [--insecure]\n"
    "    [--deadline-ms N]",
    "Asks the server's standard health service (grpc.health.v1) whether NAME (default: the server as a\n"
    "whole) is SERVING. Exits 0 if so, 1 if not or when the server cannot be reached, 2 on bad usage.\n"
    "Health needs no token, so a probe needs only the TLS files.",
    {{"server", "HOST:PORT", "the server (a coordinator or a shard)"},
     {"service", "NAME", "the service to ask about, e.g. motionsearch.v1.MotionSearch (default \"\")"},
     {"deadline-ms", "N", "the call's deadline (default 2000)"}}};

int Fail(absl::string_view message, int code = 1) {
  absl::FPrintF(stderr, "motionsearch health: %s\n", message);
  return code;
}

}  // namespace

int RunHealth(const std::vector<std::string>& argv) {
  flags::VerbSpec spec = kSpec;
  for (flags::FlagSpec& f : RemoteSecurityFlags()) spec.flags.push_back(std::move(f));
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(spec, argv, &exit_code);
  if (!args) return exit_code;
  RemoteOptions remote;
  remote.deadline_ms = 2000;
  if (std::optional<std::string> v = args->Get("server")) remote.server = *v;
  if (remote.server.empty()) return Fail("--server HOST:PORT is required (see --help)", 2);
  if (std::optional<std::string> v = args->Get("deadline-ms");
      v && (!absl::SimpleAtoi(*v, &remote.deadline_ms) || remote.deadline_ms < 1)) {
    return Fail("--deadline-ms takes a whole number of milliseconds, at least 1", 2);
  }
  if (absl::Status st = RemoteSecurityFromArgs(*args, &remote); !st.ok()) return Fail(st.message(), 2);
  const std::string service = args->Get("service").value_or("");
  absl::StatusOr<bool> serving = HealthRemote(remote, service);
  if (!serving.ok()) return Fail(serving.status().message());
  absl::PrintF("%s%s: %s\n", remote.server, service.empty() ? "" : " " + service, *serving ? "SERVING" : "NOT SERVING");
  return *serving ? 0 : 1;
}

}  // namespace motionsearch::cli
