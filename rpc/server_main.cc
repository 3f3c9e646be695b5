#include "rpc/server_main.h"

#include <optional>
#include <string>
#include <vector>

#include "absl/synchronization/mutex.h"
#include "rpc/admission.h"
#include "rpc/serve.h"

namespace motionsearch::rpc {

int ServerMain(int argc, char** argv, flags::VerbSpec (*spec)(), int (*run)(const flags::Args* args)) {
  BlockShutdownSignals();  // first: no thread exists yet
  LimitMallocArenas();
  // Debian builds abseil without NDEBUG, so every Mutex lock also keeps
  // abseil's lock-order graph for deadlock detection, which abseil's release
  // builds leave off: 7% of a coordinator's CPU fanning out to 16 shards.
  // Tests that run the services in their own process keep it.
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
  int exit_code = 0;
  std::optional<flags::Args> args =
      flags::ParseOrExit(spec(), std::vector<std::string>(argv + 1, argv + argc), &exit_code);
  if (!args) return exit_code;
  return run(&*args);
}

}  // namespace motionsearch::rpc
