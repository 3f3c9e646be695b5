// Server processes on loopback, for the cluster tests and benchmarks: a
// ServerProcess is one motionsearch-shard or motionsearch-coordinator child
// (stdout and stderr to a log file, its port read from --port-file), and a
// LocalCluster is the shards of an index folder, with replicas, behind a
// coordinator. Every wait is bounded; destruction stops what is still
// running (SIGCONT, SIGTERM, then SIGKILL after a few seconds).
// Thread-compatible: one thread drives a process or cluster.
#ifndef MOTIONSEARCH_TOOLS_CLUSTER_LOCAL_CLUSTER_H_
#define MOTIONSEARCH_TOOLS_CLUSTER_LOCAL_CLUSTER_H_

#include <sys/types.h>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"

namespace motionsearch::cluster {

class ServerProcess {
 public:
  // Starts `binary` with `args` plus "--port-file FILE" (FILE under
  // `work_dir`, named after `name`), and waits up to `timeout` for the port.
  // Fails, quoting the log's end, if the child exits or the time runs out.
  static absl::StatusOr<std::unique_ptr<ServerProcess>> Start(const std::string& binary,
                                                             const std::vector<std::string>& args,
                                                             const std::string& work_dir, const std::string& name,
                                                             absl::Duration timeout = absl::Seconds(20));
  // Start in two steps, to start several processes at once: Spawn does not
  // wait; WaitForPort then waits up to `timeout` for the port file.
  static absl::StatusOr<std::unique_ptr<ServerProcess>> Spawn(const std::string& binary,
                                                             const std::vector<std::string>& args,
                                                             const std::string& work_dir, const std::string& name);
  absl::Status WaitForPort(absl::Duration timeout);
  ~ServerProcess();
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;

  pid_t pid() const { return pid_; }
  int port() const { return port_; }
  std::string address() const;  // "127.0.0.1:PORT"
  const std::string& log_path() const { return log_path_; }
  std::string LogTail(size_t bytes = 2000) const;
  bool running() const { return pid_ > 0; }

  void Kill();    // SIGKILL, then reaps it
  void Pause();   // SIGSTOP: the process hangs with its connections open
  void Resume();  // SIGCONT
  // SIGTERM, then waits up to `timeout`: the exit code, or DeadlineExceeded
  // if it is still running (it is then killed), or Internal if a signal ended it.
  absl::StatusOr<int> Terminate(absl::Duration timeout = absl::Seconds(10));

 private:
  ServerProcess() = default;
  // Waits up to `timeout` for the child to end; its wait status, or nullopt.
  std::optional<int> WaitForExit(absl::Duration timeout);

  pid_t pid_ = -1;
  int port_ = 0;
  std::string log_path_;
  std::string port_path_;
};

// Runs `binary` to completion with stdout to a string (stderr to the
// caller's stderr); DeadlineExceeded (after killing it) past `timeout`.
struct CompletedRun {
  int exit_code = -1;
  std::string out;
};
absl::StatusOr<CompletedRun> RunToCompletion(const std::string& binary, const std::vector<std::string>& args,
                                             const std::string& work_dir, absl::Duration timeout = absl::Seconds(30));

// The certificates of a TLS cluster: a folder as deploy/gen-certs.sh writes
// it (ca.crt, coordinator.*, shard.*, coordinator-client.*, client.*).
// Generates one with `script` (deploy/gen-certs.sh) into `out_dir`.
absl::Status GenerateTestCertificates(const std::string& script, const std::string& out_dir);

// The name in coordinator-client.crt, which TLS shards alone accept.
inline constexpr char kCoordinatorIdentity[] = "motionsearch-coordinator";

struct ClusterLayout {
  std::string shard_binary;
  std::string coordinator_binary;
  std::string index_dir;  // built by BuildIndex; its manifest gives the shard count
  std::string work_dir;   // logs and port files
  // Replicas per shard; absent shards get one.
  std::vector<int> replicas;
  std::vector<std::string> coordinator_flags;  // besides --library (or --index) and --shard
  // The coordinator takes --index DIR (a living index, docs/repository.md)
  // instead of --library FILE; add "--writer" to coordinator_flags for the
  // writer.
  bool coordinator_index = false;
  std::vector<std::string> shard_flags;  // besides --index, --shard and --listen, e.g. --refresh-ms
  // Transport security (docs/security.md). Empty: plaintext on loopback,
  // asked for explicitly (--insecure, --shard-insecure). Otherwise a
  // certificate folder (GenerateTestCertificates): the coordinator serves
  // TLS and calls the shards with mutual TLS; the shards require the
  // coordinator's client certificate and identity.
  std::string tls_dir;
  std::string auth_token_file;  // the coordinator's --auth-token-file (with tls_dir); "" for none
  // How long each shard replica may take to serve after they all start: more
  // for dozens of shards on a busy 2-core machine (bench/scaling_bench).
  absl::Duration start_timeout = absl::Seconds(20);
};

// The security flags `layout` gives a shard and the coordinator.
std::vector<std::string> ShardSecurityFlags(const ClusterLayout& layout);
std::vector<std::string> CoordinatorSecurityFlags(const ClusterLayout& layout);

class LocalCluster {
 public:
  // Starts every shard replica at once, then the coordinator.
  static absl::StatusOr<std::unique_ptr<LocalCluster>> Start(const ClusterLayout& layout);

  int num_shards() const { return static_cast<int>(replicas_.size()); }
  ServerProcess& replica(int shard, int r = 0) { return *replicas_[shard][r]; }
  ServerProcess& coordinator() { return *coordinator_; }
  std::string coordinator_address() const { return coordinator_->address(); }
  // The coordinator's arguments but --port-file: for a second one on the same shards.
  const std::vector<std::string>& coordinator_args() const { return coordinator_args_; }
  // Starts replica `r` of `shard` again, on the port it had (after Kill).
  absl::Status Restart(int shard, int r = 0);

 private:
  explicit LocalCluster(ClusterLayout layout) : layout_(std::move(layout)) {}
  std::vector<std::string> ShardArgs(int shard, int port) const;

  ClusterLayout layout_;
  std::vector<std::vector<std::unique_ptr<ServerProcess>>> replicas_;
  std::unique_ptr<ServerProcess> coordinator_;
  std::vector<std::string> coordinator_args_;
};

}  // namespace motionsearch::cluster

#endif  // MOTIONSEARCH_TOOLS_CLUSTER_LOCAL_CLUSTER_H_
