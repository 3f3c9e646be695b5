// Membership from a topology file that may change while the coordinator
// runs: a thread reads the file every `interval` and, when its contents
// changed, hands the new topology to `apply` (which may refuse it, e.g. for
// another shard count). A file that cannot be read or parsed, or a refusal,
// leaves the topology in use as it is, with one log line per change of the
// file (JSON on stderr, "event":"topology_refused"); an applied change logs
// "event":"topology_changed".
//
// Thread-safety: Start once; the destructor stops and joins the thread.
#ifndef MOTIONSEARCH_COORDINATOR_TOPOLOGY_WATCHER_H_
#define MOTIONSEARCH_COORDINATOR_TOPOLOGY_WATCHER_H_

#include <chrono>
#include <functional>
#include <string>
#include <thread>

#include "absl/status/status.h"
#include "absl/synchronization/notification.h"
#include "coordinator/topology.h"

namespace motionsearch::coordinator {

class TopologyWatcher {
 public:
  using ApplyFn = std::function<absl::Status(const Topology&)>;

  // `initial_contents`: the file's text the topology in use was read from.
  TopologyWatcher(std::string path, std::string initial_contents, std::chrono::milliseconds interval, ApplyFn apply);
  ~TopologyWatcher();
  TopologyWatcher(const TopologyWatcher&) = delete;
  TopologyWatcher& operator=(const TopologyWatcher&) = delete;

  void Start();
  // One check now (what the thread does every interval); for tests.
  void CheckOnce();

 private:
  void Run();

  const std::string path_;
  std::string seen_;  // the contents last acted on (applied or refused)
  const std::chrono::milliseconds interval_;
  const ApplyFn apply_;
  absl::Notification stop_;
  std::thread thread_;
};

}  // namespace motionsearch::coordinator

#endif  // MOTIONSEARCH_COORDINATOR_TOPOLOGY_WATCHER_H_
