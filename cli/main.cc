// motionsearch: find human motions in a motion-capture repository by example.
#include <cstdio>
#include <string>
#include <vector>

#include "cli/verbs.h"

namespace {

constexpr char kUsage[] =
    "usage: motionsearch VERB [flags]\n"
    "\n"
    "verbs:\n"
    "  inspect FILE...   skeleton, channels, frames, fps, duration and the joint -> body part map\n"
    "  index             build a pattern library and shard indexes from motion files\n"
    "  query             the takes of an index (or a cluster) most similar to a query motion\n"
    "  add               add or replace takes in an index, online, in one durable commit\n"
    "  remove            delete takes from an index, in one durable commit\n"
    "  reindex           a new pattern library from every live take, switched to online\n"
    "  export            a take of an index, or a range of its frames, as BVH on its own rig\n"
    "  list              the takes of an index (or a cluster) with their metadata, filtered and paged\n"
    "  info ID           one take: source, fps, frames, duration, shard and metadata\n"
    "  status            an index's or a cluster's generation, shards and library drift\n"
    "  health            whether a server's health service says SERVING (for probes)\n"
    "  eval              the accuracy experiment: ours and two baselines on the CMU data\n"
    "  tune              search the query constants on labelled takes; store them as the index's defaults\n"
    "\n"
    "Every verb takes --help and --json.\n";

struct Verb {
  const char* name;
  int (*run)(const std::vector<std::string>&);
};
constexpr Verb kVerbs[] = {{"inspect", motionsearch::cli::RunInspect}, {"index", motionsearch::cli::RunIndex},
                            {"query", motionsearch::cli::RunQuery}, {"eval", motionsearch::cli::RunEval},
                            {"status", motionsearch::cli::RunStatus}, {"tune", motionsearch::cli::RunTune},
                            {"health", motionsearch::cli::RunHealth}, {"export", motionsearch::cli::RunExport},
                            {"add", motionsearch::cli::RunAdd}, {"remove", motionsearch::cli::RunRemove},
                            {"reindex", motionsearch::cli::RunReindex},
                            {"list", motionsearch::cli::RunList}, {"info", motionsearch::cli::RunInfo}};

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "help") {
    std::fputs(kUsage, argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  const std::string verb = argv[1];
  for (const Verb& v : kVerbs) {
    if (verb == v.name) return v.run(std::vector<std::string>(argv + 2, argv + argc));
  }
  std::fprintf(stderr, "motionsearch: unknown verb '%s'\n\n%s", verb.c_str(), kUsage);
  return 2;
}
