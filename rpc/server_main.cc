#include "rpc/server_main.h"

#include <optional>
#include <string>
#include <vector>

#include "rpc/admission.h"
#include "rpc/serve.h"

namespace motionsearch::rpc {

int ServerMain(int argc, char** argv, flags::VerbSpec (*spec)(), int (*run)(const flags::Args* args)) {
  BlockShutdownSignals();  // first: no thread exists yet
  LimitMallocArenas();
  int exit_code = 0;
  std::optional<flags::Args> args =
      flags::ParseOrExit(spec(), std::vector<std::string>(argv + 1, argv + argc), &exit_code);
  if (!args) return exit_code;
  return run(&*args);
}

}  // namespace motionsearch::rpc
