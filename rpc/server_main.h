// The frame of a server's main(): what both servers do before their own work.
#ifndef MOTIONSEARCH_RPC_SERVER_MAIN_H_
#define MOTIONSEARCH_RPC_SERVER_MAIN_H_

#include "common/util/flags.h"

namespace motionsearch::rpc {

// Blocks the shutdown signals before any thread exists, so that every thread
// inherits the mask (BlockShutdownSignals); keeps malloc to few arenas, so
// freed memory is reused and trimmed instead of stranded in one of dozens
// (LimitMallocArenas, docs/limits.md); turns abseil's Mutex deadlock
// detection off, as abseil's release builds have it; parses the arguments after the program
// name against `spec()` (flags::ParseOrExit: --help exits 0, bad usage 2).
// Then returns `run(args)`, the process exit code.
int ServerMain(int argc, char** argv, flags::VerbSpec (*spec)(), int (*run)(const flags::Args* args));

}  // namespace motionsearch::rpc

#endif  // MOTIONSEARCH_RPC_SERVER_MAIN_H_
