#include "coordinator/topology_watcher.h"

#include <cstdio>

#include "absl/strings/str_cat.h"
#include "absl/time/time.h"
#include "common/util/files.h"
#include "coordinator/replica_stats.h"
#include "rpc/log.h"

namespace motionsearch::coordinator {
namespace {

constexpr int64_t kMaxTopologyFileBytes = int64_t{1} << 20;

}  // namespace

TopologyWatcher::TopologyWatcher(std::string path, std::string initial_contents, std::chrono::milliseconds interval,
                                 ApplyFn apply)
    : path_(std::move(path)), seen_(std::move(initial_contents)), interval_(interval), apply_(std::move(apply)) {}

TopologyWatcher::~TopologyWatcher() {
  if (!thread_.joinable()) return;
  stop_.Notify();
  thread_.join();
}

void TopologyWatcher::Start() { thread_ = std::thread([this] { Run(); }); }

void TopologyWatcher::Run() {
  while (!stop_.WaitForNotificationWithTimeout(absl::FromChrono(interval_))) CheckOnce();
}

void TopologyWatcher::CheckOnce() {
  absl::StatusOr<std::string> text = ReadFileToString(path_, kMaxTopologyFileBytes, "topology file");
  // A file being replaced may be missing for a moment: not a change yet.
  if (!text.ok() || *text == seen_) return;
  seen_ = *text;
  absl::StatusOr<Topology> topology = ParseTopology(*text, path_);
  absl::Status st = topology.ok() ? apply_(*topology) : topology.status();
  if (!st.ok()) {
    rpc::LogEvent("topology_refused", {{"file", path_}, {"reason", st.message()}});
    return;
  }
  rpc::LogEvent("topology_changed",
                {{"file", path_}, {"shards", topology->num_shards()}, {"topology", DescribeTopology(*topology)}});
}

}  // namespace motionsearch::coordinator
