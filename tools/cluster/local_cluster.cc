#include "tools/cluster/local_cluster.h"

#include <fcntl.h>
#include <string.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/strip.h"
#include "common/index/manifest.h"

extern char** environ;

namespace motionsearch::cluster {
namespace {

constexpr absl::Duration kPollInterval = absl::Milliseconds(10);

std::string ReadWhole(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

// posix_spawn with stdout to `out_path` (stderr too unless `keep_stderr`),
// default signal handling and an empty signal mask, whatever the parent's.
absl::StatusOr<pid_t> SpawnProcess(const std::string& binary, const std::vector<std::string>& args,
                                   const std::string& out_path, bool keep_stderr) {
  std::vector<std::string> argv_strings = {binary};
  argv_strings.insert(argv_strings.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : argv_strings) argv.push_back(a.data());
  argv.push_back(nullptr);

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, out_path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  if (!keep_stderr) posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  sigset_t none, defaults;
  sigemptyset(&none);
  sigemptyset(&defaults);
  for (int s : {SIGTERM, SIGINT, SIGPIPE, SIGCHLD}) sigaddset(&defaults, s);
  posix_spawnattr_setsigmask(&attr, &none);
  posix_spawnattr_setsigdefault(&attr, &defaults);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);
  pid_t pid = -1;
  const int err = posix_spawn(&pid, binary.c_str(), &actions, &attr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  posix_spawnattr_destroy(&attr);
  if (err != 0) return absl::InternalError(absl::StrCat("cannot start ", binary, ": ", strerror(err)));
  return pid;
}

// Reaps `pid` if it has ended within `timeout`: its wait status.
std::optional<int> WaitPid(pid_t pid, absl::Duration timeout) {
  const absl::Time until = absl::Now() + timeout;
  while (true) {
    int status = 0;
    const pid_t r = waitpid(pid, &status, WNOHANG);
    if (r == pid) return status;
    if (r < 0) return 0;  // not our child any more: nothing to wait for
    if (absl::Now() >= until) return std::nullopt;
    absl::SleepFor(kPollInterval);
  }
}

}  // namespace

absl::StatusOr<std::unique_ptr<ServerProcess>> ServerProcess::Spawn(const std::string& binary,
                                                                   const std::vector<std::string>& args,
                                                                   const std::string& work_dir,
                                                                   const std::string& name) {
  std::error_code ec;
  std::filesystem::create_directories(work_dir, ec);
  auto p = std::unique_ptr<ServerProcess>(new ServerProcess());
  p->log_path_ = absl::StrCat(work_dir, "/", name, ".log");
  p->port_path_ = absl::StrCat(work_dir, "/", name, ".port");
  std::filesystem::remove(p->port_path_, ec);
  std::vector<std::string> all_args = args;
  all_args.insert(all_args.end(), {"--port-file", p->port_path_});
  absl::StatusOr<pid_t> pid = SpawnProcess(binary, all_args, p->log_path_, /*keep_stderr=*/false);
  if (!pid.ok()) return pid.status();
  p->pid_ = *pid;
  return p;
}

absl::Status ServerProcess::WaitForPort(absl::Duration timeout) {
  const absl::Time until = absl::Now() + timeout;
  while (true) {
    // Written atomically (temporary file, rename), so never seen half-written.
    std::string text = ReadWhole(port_path_);
    if (absl::SimpleAtoi(absl::StripAsciiWhitespace(text), &port_) && port_ > 0) return absl::OkStatus();
    if (std::optional<int> status = WaitPid(pid_, absl::ZeroDuration())) {
      pid_ = -1;
      return absl::InternalError(absl::StrCat("server exited (wait status ", *status, ") before serving; log:\n", LogTail()));
    }
    if (absl::Now() >= until) {
      return absl::DeadlineExceededError(absl::StrCat("no port in ", port_path_, " after ", absl::FormatDuration(timeout),
                                                      "; log:\n", LogTail()));
    }
    absl::SleepFor(kPollInterval);
  }
}

absl::StatusOr<std::unique_ptr<ServerProcess>> ServerProcess::Start(const std::string& binary,
                                                                   const std::vector<std::string>& args,
                                                                   const std::string& work_dir,
                                                                   const std::string& name, absl::Duration timeout) {
  absl::StatusOr<std::unique_ptr<ServerProcess>> p = Spawn(binary, args, work_dir, name);
  if (!p.ok()) return p.status();
  if (absl::Status st = (*p)->WaitForPort(timeout); !st.ok()) return st;
  return p;
}

ServerProcess::~ServerProcess() {
  if (!running()) return;
  Resume();  // a stopped process cannot take SIGTERM
  if (!Terminate(absl::Seconds(5)).ok()) Kill();
}

std::string ServerProcess::address() const { return absl::StrCat("127.0.0.1:", port_); }

std::string ServerProcess::LogTail(size_t bytes) const {
  const std::string log = ReadWhole(log_path_);
  return log.size() <= bytes ? log : log.substr(log.size() - bytes);
}

std::optional<int> ServerProcess::WaitForExit(absl::Duration timeout) {
  if (!running()) return std::nullopt;
  std::optional<int> status = WaitPid(pid_, timeout);
  if (status) pid_ = -1;
  return status;
}

void ServerProcess::Kill() {
  if (!running()) return;
  kill(pid_, SIGKILL);
  WaitForExit(absl::Seconds(10));
}

void ServerProcess::Pause() {
  if (running()) kill(pid_, SIGSTOP);
}

void ServerProcess::Resume() {
  if (running()) kill(pid_, SIGCONT);
}

absl::StatusOr<int> ServerProcess::Terminate(absl::Duration timeout) {
  if (!running()) return absl::FailedPreconditionError("not running");
  kill(pid_, SIGTERM);
  std::optional<int> status = WaitForExit(timeout);
  if (!status) {
    Kill();
    return absl::DeadlineExceededError(absl::StrCat("still running ", absl::FormatDuration(timeout), " after SIGTERM"));
  }
  if (!WIFEXITED(*status)) return absl::InternalError(absl::StrCat("ended by signal ", WTERMSIG(*status)));
  return WEXITSTATUS(*status);
}

absl::StatusOr<CompletedRun> RunToCompletion(const std::string& binary, const std::vector<std::string>& args,
                                             const std::string& work_dir, absl::Duration timeout) {
  static int runs = 0;
  const std::string out_path = absl::StrCat(work_dir, "/run-", getpid(), "-", ++runs, ".out");
  absl::StatusOr<pid_t> pid = SpawnProcess(binary, args, out_path, /*keep_stderr=*/true);
  if (!pid.ok()) return pid.status();
  std::optional<int> status = WaitPid(*pid, timeout);
  if (!status) {
    kill(*pid, SIGKILL);
    WaitPid(*pid, absl::Seconds(10));
    return absl::DeadlineExceededError(absl::StrCat(binary, " ran longer than ", absl::FormatDuration(timeout)));
  }
  CompletedRun run;
  run.exit_code = WIFEXITED(*status) ? WEXITSTATUS(*status) : 128 + WTERMSIG(*status);
  run.out = ReadWhole(out_path);
  std::error_code ec;
  std::filesystem::remove(out_path, ec);
  return run;
}

absl::Status GenerateTestCertificates(const std::string& script, const std::string& out_dir) {
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", out_dir, ": ", ec.message()));
  absl::StatusOr<CompletedRun> run = RunToCompletion("/bin/bash", {script, "--out", out_dir, "--force"}, out_dir,
                                                     absl::Seconds(60));
  if (!run.ok()) return run.status();
  if (run->exit_code != 0) {
    return absl::InternalError(absl::StrCat(script, " --out ", out_dir, " exited with ", run->exit_code, ": ", run->out));
  }
  return absl::OkStatus();
}

std::vector<std::string> ShardSecurityFlags(const ClusterLayout& layout) {
  if (layout.tls_dir.empty()) return {"--insecure"};
  const std::string& d = layout.tls_dir;
  return {"--tls-cert", d + "/shard.crt", "--tls-key", d + "/shard.key", "--tls-client-ca", d + "/ca.crt",
          "--allowed-client-identity", kCoordinatorIdentity};
}

std::vector<std::string> CoordinatorSecurityFlags(const ClusterLayout& layout) {
  if (layout.tls_dir.empty()) return {"--insecure", "--shard-insecure"};
  const std::string& d = layout.tls_dir;
  std::vector<std::string> flags = {"--tls-cert",       d + "/coordinator.crt",        "--tls-key",
                                    d + "/coordinator.key", "--shard-tls-ca",           d + "/ca.crt",
                                    "--shard-tls-cert", d + "/coordinator-client.crt", "--shard-tls-key",
                                    d + "/coordinator-client.key"};
  if (!layout.auth_token_file.empty()) flags.insert(flags.end(), {"--auth-token-file", layout.auth_token_file});
  return flags;
}

std::vector<std::string> LocalCluster::ShardArgs(int shard, int port) const {
  std::vector<std::string> args = {"--index", layout_.index_dir, "--shard", absl::StrCat(shard),
                                   "--listen", absl::StrCat("127.0.0.1:", port)};
  for (std::string& f : ShardSecurityFlags(layout_)) args.push_back(std::move(f));
  args.insert(args.end(), layout_.shard_flags.begin(), layout_.shard_flags.end());
  return args;
}

absl::StatusOr<std::unique_ptr<LocalCluster>> LocalCluster::Start(const ClusterLayout& layout) {
  absl::StatusOr<IndexManifest> manifest = ReadIndexManifest(layout.index_dir);
  if (!manifest.ok()) return manifest.status();
  auto cluster = std::unique_ptr<LocalCluster>(new LocalCluster(layout));
  for (int s = 0; s < manifest->num_shards(); ++s) {
    const int count = s < static_cast<int>(layout.replicas.size()) ? layout.replicas[s] : 1;
    std::vector<std::unique_ptr<ServerProcess>> replicas;
    for (int r = 0; r < count; ++r) {
      absl::StatusOr<std::unique_ptr<ServerProcess>> p = ServerProcess::Spawn(
          layout.shard_binary, cluster->ShardArgs(s, 0), layout.work_dir, absl::StrCat("shard", s, "-", r));
      if (!p.ok()) return p.status();
      replicas.push_back(*std::move(p));
    }
    cluster->replicas_.push_back(std::move(replicas));
  }
  std::vector<std::string> args = {"--library", manifest->library_path};
  if (layout.coordinator_index) args = {"--index", layout.index_dir};
  for (auto& replicas : cluster->replicas_) {
    std::vector<std::string> addresses;
    for (auto& p : replicas) {
      if (absl::Status st = p->WaitForPort(layout.start_timeout); !st.ok()) return st;
      addresses.push_back(p->address());
    }
    args.insert(args.end(), {"--shard", absl::StrJoin(addresses, ",")});
  }
  for (std::string& f : CoordinatorSecurityFlags(layout)) args.push_back(std::move(f));
  args.insert(args.end(), layout.coordinator_flags.begin(), layout.coordinator_flags.end());
  cluster->coordinator_args_ = args;
  absl::StatusOr<std::unique_ptr<ServerProcess>> coordinator =
      ServerProcess::Start(layout.coordinator_binary, args, layout.work_dir, "coordinator");
  if (!coordinator.ok()) return coordinator.status();
  cluster->coordinator_ = *std::move(coordinator);
  return cluster;
}

absl::Status LocalCluster::Restart(int shard, int r) {
  std::unique_ptr<ServerProcess>& p = replicas_[shard][r];
  const int port = p->port();
  p->Kill();
  absl::StatusOr<std::unique_ptr<ServerProcess>> fresh = ServerProcess::Start(
      layout_.shard_binary, ShardArgs(shard, port), layout_.work_dir, absl::StrCat("shard", shard, "-", r));
  if (!fresh.ok()) return fresh.status();
  p = *std::move(fresh);
  return absl::OkStatus();
}

}  // namespace motionsearch::cluster
