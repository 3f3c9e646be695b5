#include "rpc/serve.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "motionsearch/v1/motionsearch.grpc.pb.h"

namespace motionsearch::rpc {
namespace {

using ::testing::HasSubstr;

absl::StatusOr<ServeOptions> Parse(const std::vector<std::string>& argv) {
  flags::VerbSpec spec{"motionsearch-test-server", "", "", ServeFlags()};
  absl::StatusOr<flags::Args> args = flags::Args::Parse(spec, argv);
  if (!args.ok()) return args.status();
  return ServeOptionsFromArgs(*args);
}

TEST(ServeOptionsTest, DefaultsAndFlags) {
  absl::StatusOr<ServeOptions> d = Parse({"--insecure"});
  ASSERT_TRUE(d.ok());
  EXPECT_EQ(d->listen, "127.0.0.1:0");
  EXPECT_EQ(d->max_message_mb, 64);
  EXPECT_TRUE(d->port_file.empty());
  absl::StatusOr<ServeOptions> o = Parse({"--listen", "[::1]:7000", "--port-file", "/tmp/p", "--max-message-mb", "8", "--insecure"});
  ASSERT_TRUE(o.ok()) << o.status();
  EXPECT_EQ(o->listen, "[::1]:7000");
  EXPECT_EQ(o->port_file, "/tmp/p");
  EXPECT_EQ(o->max_message_mb, 8);
}

TEST(ServeOptionsTest, BadValuesSayWhatWasExpected) {
  EXPECT_THAT(Parse({"--listen", "localhost"}).status().message(), HasSubstr("expected HOST:PORT"));
  EXPECT_THAT(Parse({"--listen", "localhost:70000"}).status().message(), HasSubstr("expected HOST:PORT"));
  EXPECT_THAT(Parse({"--listen", ":80"}).status().message(), HasSubstr("expected HOST:PORT"));
  EXPECT_THAT(Parse({"--max-message-mb", "0"}).status().message(), HasSubstr("from 1 to 2047"));
  EXPECT_THAT(Parse({"--max-message-mb", "4096"}).status().message(), HasSubstr("from 1 to 2047"));
}

TEST(StartServerTest, PortZeroBindsAFreePortAndAPortInUseIsRefused) {
  ServeOptions options;
  // gRPC starts no server without a service (reflection, off by default, was one).
  v1::ShardService::Service service;
  const std::vector<NamedService> services = {{&service, v1::ShardService::service_full_name()}};
  absl::StatusOr<StartedServer> a = StartServer(options, services);
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_GT(a->port, 0);
  EXPECT_EQ(a->address, absl::StrCat("127.0.0.1:", a->port));
  // SO_REUSEPORT is off: a second server cannot take the same port.
  options.listen = a->address;
  absl::StatusOr<StartedServer> b = StartServer(options, services);
  EXPECT_EQ(b.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(b.status().message(), HasSubstr("cannot listen on " + a->address));
  a->server->Shutdown(std::chrono::system_clock::now());
}

}  // namespace
}  // namespace motionsearch::rpc
