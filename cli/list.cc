// motionsearch list and motionsearch info: the takes of an index or a
// cluster, with their metadata (docs/metadata.md), filtered and paged as
// ListMotions pages them. Both backends turn their takes into the wire's
// MotionInfo, so the output is one code path.
#include <iostream>
#include <optional>

#include <nlohmann/json.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "cli/remote.h"
#include "cli/verbs.h"
#include "common/search/filter.h"
#include "common/search/searcher.h"
#include "common/util/flags.h"
#include "proto/wire.h"

namespace motionsearch::cli {
namespace {

// ListMotions' page bounds (the coordinator's).
constexpr int kDefaultPageSize = 100;
constexpr int kMaxPageSize = 10000;

const flags::VerbSpec kListSpec = {
    "list",
    "(--index DIR | --server HOST:PORT) [--where EXPR]... [--page-size N] [--page-token T] [--json]\n"
    "  with --server: [--deadline-ms N] [--tls-ca FILE] [--tls-cert FILE --tls-key FILE] [--token-file FILE]\n"
    "  [--insecure]",
    "Lists the takes of an index (--index) or a cluster (--server) by id, with their frames, rate,\n"
    "duration and metadata, a page at a time: when more follow, the last line (or next_page_token in\n"
    "--json) gives the --page-token of the next page. --where keeps only matching takes (FIELD OP\n"
    "VALUE, docs/metadata.md): category=kick, performer=135, tag=a,b, duration<5, description~jump.",
    {{"index", "DIR", "the index folder (motionsearch index --out)"},
     {"server", "HOST:PORT", "a cluster's coordinator (motionsearch-coordinator)"},
     {"deadline-ms", "N", "with --server: the call's deadline (default 10000)"},
     {"where", "EXPR", "only takes matching FIELD OP VALUE; repeatable, all must hold"},
     {"page-size", "N", "takes per page, 1 to 10000 (default 100)"},
     {"page-token", "T", "where to go on: the previous page's next page token"},
     {"json", "", "print the page as JSON"}}};

const flags::VerbSpec kInfoSpec = {
    "info",
    "ID (--index DIR | --server HOST:PORT) [--json]\n"
    "  with --server: [--deadline-ms N] [--tls-ca FILE] [--tls-cert FILE --tls-key FILE] [--token-file FILE]\n"
    "  [--insecure]",
    "Prints one take of an index or a cluster: its id, source file, rate, frames, duration, shard\n"
    "and metadata (docs/metadata.md). An id the index does not hold fails (exit 1).",
    {{"index", "DIR", "the index folder (motionsearch index --out)"},
     {"server", "HOST:PORT", "a cluster's coordinator (motionsearch-coordinator)"},
     {"deadline-ms", "N", "with --server: the call's deadline (default 10000)"},
     {"json", "", "print the take as JSON"}}};

flags::VerbSpec WithSecurity(flags::VerbSpec spec) {
  for (flags::FlagSpec& f : RemoteSecurityFlags()) spec.flags.push_back(std::move(f));
  return spec;
}

nlohmann::json InfoJson(const v1::MotionInfo& m) {
  const v1::MotionMetadata& md = m.metadata();
  nlohmann::json attributes = nlohmann::json::object();
  for (const auto& [key, value] : md.attributes()) attributes[key] = value;
  return {{"id", m.id()},
          {"source", m.source_path()},
          {"fps", m.fps()},
          {"frames", m.num_frames()},
          {"duration_seconds", m.duration_seconds()},
          {"shard", m.shard()},
          {"description", md.description()},
          {"category", md.category()},
          {"performer", md.performer()},
          {"tags", std::vector<std::string>(md.tags().begin(), md.tags().end())},
          {"attributes", attributes}};
}

// One line of text, cut to `width` characters (with "..." when cut).
std::string Cut(const std::string& text, size_t width) {
  return text.size() <= width ? text : text.substr(0, width - 3) + "...";
}

void PrintPage(const v1::ListMotionsResponse& page) {
  absl::PrintF("%-24s %7s %6s %9s %5s  %-14s %-10s %s\n", "id", "frames", "fps", "duration", "shard", "category",
               "performer", "description");
  for (const v1::MotionInfo& m : page.motions()) {
    absl::PrintF("%-24s %7d %6g %8.2fs %5d  %-14s %-10s %s\n", m.id(), m.num_frames(), m.fps(), m.duration_seconds(),
                 m.shard(), Cut(m.metadata().category(), 14), Cut(m.metadata().performer(), 10),
                 Cut(m.metadata().description(), 60));
  }
  absl::PrintF("%d takes%s\n", page.motions_size(), page.partial() ? " PARTIAL (some shard did not answer)" : "");
  if (!page.next_page_token().empty()) absl::PrintF("next page: --page-token %s\n", page.next_page_token());
}

void PrintInfo(const v1::MotionInfo& m) {
  const v1::MotionMetadata& md = m.metadata();
  absl::PrintF("id           %s\n", m.id());
  absl::PrintF("source       %s\n", m.source_path().empty() ? "(not shown)" : m.source_path());
  absl::PrintF("frames       %d at %g fps, %.3f s\n", m.num_frames(), m.fps(), m.duration_seconds());
  absl::PrintF("shard        %d\n", m.shard());
  absl::PrintF("description  %s\n", md.description());
  absl::PrintF("category     %s\n", md.category());
  absl::PrintF("performer    %s\n", md.performer());
  absl::PrintF("tags         %s\n", absl::StrJoin(md.tags(), ", "));
  for (const auto& [key, value] : std::map<std::string, std::string>(md.attributes().begin(), md.attributes().end())) {
    absl::PrintF("%-12s %s\n", key, value);
  }
}

// The backend both verbs share: an index folder or a cluster.
struct Backend {
  std::optional<std::string> index;
  RemoteOptions remote;
};

// Exit code 2 (bad usage) problems as InvalidArgument.
absl::StatusOr<Backend> BackendFromArgs(const flags::Args& args) {
  Backend b;
  if (args.Has("index") == args.Has("server")) {
    return absl::InvalidArgumentError("give exactly one of --index DIR and --server HOST:PORT (see --help)");
  }
  if (args.Has("index")) {
    if (args.Has("deadline-ms")) return absl::InvalidArgumentError("--deadline-ms goes with --server");
    b.index = *args.Get("index");
    return b;
  }
  b.remote.server = *args.Get("server");
  if (absl::Status st = RemoteSecurityFromArgs(args, &b.remote); !st.ok()) return st;
  if (std::optional<std::string> v = args.Get("deadline-ms");
      v && (!absl::SimpleAtoi(*v, &b.remote.deadline_ms) || b.remote.deadline_ms < 1)) {
    return absl::InvalidArgumentError("--deadline-ms takes a whole number of milliseconds, at least 1");
  }
  return b;
}

// ListMotions over an index folder, paged as the coordinator pages: by id,
// after the token, one more looked at to know whether a page follows.
absl::StatusOr<v1::ListMotionsResponse> ListEmbedded(const std::string& dir, const v1::ListMotionsRequest& request) {
  absl::StatusOr<MotionFilter> filter = wire::FilterFromWire(request.where());
  if (!filter.ok()) return filter.status();
  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::Load(dir);
  if (!index.ok()) return index.status();
  std::vector<std::pair<const MotionInfo*, int>> matching;  // (take, shard)
  for (const auto& shard : (*index)->shards()) {
    for (const EncodedMotion& m : shard->shard().motions) {
      if (m.info.id > request.page_token() && filter->Matches(m.info)) matching.push_back({&m.info, shard->shard().shard});
    }
  }
  std::sort(matching.begin(), matching.end(), [](const auto& a, const auto& b) { return a.first->id < b.first->id; });
  const int page_size = request.page_size() == 0 ? kDefaultPageSize : request.page_size();
  v1::ListMotionsResponse page;
  for (int i = 0; i < std::min<int>(page_size, static_cast<int>(matching.size())); ++i) {
    wire::ToWire(*matching[i].first, matching[i].second, page.add_motions());
  }
  if (static_cast<int>(matching.size()) > page_size) page.set_next_page_token(matching[page_size - 1].first->id);
  return page;
}

constexpr flags::Failure ListFail{"motionsearch list"};
constexpr flags::Failure InfoFail{"motionsearch info"};

}  // namespace

int RunList(const std::vector<std::string>& argv) {
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(WithSecurity(kListSpec), argv, &exit_code);
  if (!args) return exit_code;
  absl::StatusOr<Backend> backend = BackendFromArgs(*args);
  if (!backend.ok()) return ListFail(backend.status().message(), 2);
  v1::ListMotionsRequest request;
  if (std::optional<std::string> v = args->Get("page-size")) {
    int size = 0;
    if (!absl::SimpleAtoi(*v, &size) || size < 1 || size > kMaxPageSize) {
      return ListFail(absl::StrCat("--page-size takes a whole number from 1 to ", kMaxPageSize, ", found '", *v, "'"), 2);
    }
    request.set_page_size(size);
  }
  if (std::optional<std::string> v = args->Get("page-token")) request.set_page_token(*v);
  for (const std::string& w : args->GetAll("where")) request.add_where(w);
  // Checked here too, so that a bad expression is bad usage (exit 2) either way.
  if (absl::StatusOr<MotionFilter> f = ParseFilter(args->GetAll("where")); !f.ok()) {
    return ListFail(absl::StrCat("--where: ", f.status().message()), 2);
  }
  absl::StatusOr<v1::ListMotionsResponse> page =
      backend->index ? ListEmbedded(*backend->index, request) : ListRemote(backend->remote, request);
  if (!page.ok()) return ListFail(page.status().message());
  if (args->Has("json")) {
    nlohmann::json motions = nlohmann::json::array();
    for (const v1::MotionInfo& m : page->motions()) motions.push_back(InfoJson(m));
    std::cout << nlohmann::json{{"motions", motions}, {"next_page_token", page->next_page_token()},
                                {"partial", page->partial()}}
                     .dump(2)
              << "\n";
  } else {
    PrintPage(*page);
  }
  return 0;
}

int RunInfo(const std::vector<std::string>& argv) {
  int exit_code = 0;
  std::optional<flags::Args> args =
      flags::ParseOrExit(WithSecurity(kInfoSpec), argv, &exit_code, /*allow_positional=*/true);
  if (!args) return exit_code;
  if (args->positional().size() != 1) return InfoFail("give exactly one take id (see --help)", 2);
  const std::string& id = args->positional()[0];
  absl::StatusOr<Backend> backend = BackendFromArgs(*args);
  if (!backend.ok()) return InfoFail(backend.status().message(), 2);
  v1::MotionInfo info;
  if (backend->index) {
    absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::Load(*backend->index);
    if (!index.ok()) return InfoFail(index.status().message());
    bool found = false;
    for (const auto& shard : (*index)->shards()) {
      if (const EncodedMotion* m = shard->FindMotion(id)) {
        wire::ToWire(m->info, shard->shard().shard, &info);
        found = true;
      }
    }
    if (!found) return InfoFail(absl::StrCat("NOT_FOUND: no take '", id, "' in the index ", *backend->index));
  } else {
    absl::StatusOr<v1::Motion> motion = GetMotionRemote(backend->remote, id);
    if (!motion.ok()) return InfoFail(motion.status().message());
    info = motion->info();
  }
  if (args->Has("json")) {
    std::cout << InfoJson(info).dump(2) << "\n";
  } else {
    PrintInfo(info);
  }
  return 0;
}

}  // namespace motionsearch::cli
