// motionsearch export: a take of an index, or a range of its frames, as BVH on
// its own rig (docs/export.md), so that a hit can be opened in an animation
// package. The frames come from the take's source file as the index recorded
// it; the file must still hold what was indexed. Embedded (--index) the file
// is read here; with --server the coordinator reads it (ExportMotion).
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "cli/remote.h"
#include "cli/verbs.h"
#include "common/body/rig_map.h"
#include "common/import/bvh_reader.h"
#include "common/import/bvh_writer.h"
#include "common/search/query.h"
#include "common/search/searcher.h"
#include "common/search/take_export.h"
#include "common/util/files.h"
#include "common/util/flags.h"
#include "common/util/quote.h"

namespace motionsearch::cli {
namespace {

constexpr flags::Failure Fail{"motionsearch export"};

const flags::VerbSpec kSpec = {
    "export",
    "(--index DIR | --server HOST:PORT) --motion ID [--frames A:B] [--mirror [--rig-map MAP]...] --out FILE.bvh\n"
    "    [--json]\n"
    "  with --server: [--deadline-ms N] [--tls-ca FILE] [--tls-cert FILE --tls-key FILE] [--token-file FILE]\n"
    "    [--insecure]",
    "Writes take ID of the index, or its frames A:B, as a BVH file on the take's own rig: a BVH\n"
    "source with its own skeleton and channels, an ASF/AMC source with the ASF skeleton (every\n"
    "joint with three rotation channels). Frames are the take's own, as query results give them:\n"
    "A:B is A up to but not including B; either side may be left out (A: to the end, :B from the\n"
    "start). The frames are read from the take's source file, at the path the index recorded; the\n"
    "file must still be there and hold as many frames at the same rate as when it was indexed.\n"
    "With --mirror the range is written mirrored left for right on the same rig, as mirror search\n"
    "matches it (docs/mirror.md). With --server a cluster's coordinator reads the file and sends\n"
    "the BVH (the ExportMotion call, docs/export.md): the same file as --index writes.",
    {{"index", "DIR", "the index folder (motionsearch index --out DIR)"},
     {"server", "HOST:PORT", "a cluster's coordinator (motionsearch-coordinator)"},
     {"deadline-ms", "N", "with --server: the call's deadline (default 10000)"},
     {"motion", "ID", "the take's id, as query results name it"},
     {"frames", "A:B", "the range of the take's frames to write, end exclusive (default: all)"},
     {"mirror", "", "write the range mirrored left for right (docs/mirror.md)"},
     {"rig-map", "MAP", "with --index --mirror: a rig map file, complete or partial, for a rig inference cannot "
                        "place (docs/rig-map.md); repeatable (with --server the coordinator's own --rig-map apply)"},
     {"out", "FILE", "the BVH file to write (replaced if it exists)"},
     {"json", "", "print what was written as JSON"}}};

// What was written, for the report line or JSON.
struct Written {
  std::string motion_id;
  std::string source;  // the take's source file ("" when the server keeps it from this caller)
  FrameRange frames;
  bool mirrored = false;
  int num_frames = 0;
  double fps = 0;
  int joints = 0;
  std::string out;
};

void PrintWritten(const Written& w, bool json) {
  if (json) {
    const nlohmann::json report = {{"motion_id", w.motion_id},     {"source", w.source},
                                   {"frames", {w.frames.begin, w.frames.end}}, {"fps", w.fps},
                                   {"mirrored", w.mirrored},
                                   {"joints", w.joints},    {"out", w.out}};
    std::printf("%s\n", report.dump(2).c_str());
  } else {
    std::printf("motionsearch export: wrote %s: motion %s frames %d:%d%s (%d frames at %g fps, %d joints) from %s\n",
                w.out.c_str(), w.motion_id.c_str(), w.frames.begin, w.frames.end, w.mirrored ? " mirrored" : "",
                w.num_frames, w.fps, w.joints, w.source.empty() ? "the server's copy" : w.source.c_str());
  }
}

// --index: the take's file read here.
int ExportEmbedded(const flags::Args& args, const std::string& dir, const std::string& id,
                   const std::optional<FrameRange>& range, const std::string& out) {
  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::Load(dir);
  if (!index.ok()) return Fail(index.status().message());
  const EncodedMotion* stored = (*index)->FindMotion(id);
  if (stored == nullptr) return Fail(absl::StrCat("no motion '", QuoteForError(id), "' in the index ", dir));
  const MotionInfo& info = stored->info;
  absl::StatusOr<FrameRange> frames = ResolveFrameRange(range, info.num_frames, absl::StrCat("motion ", id));
  if (!frames.ok()) return Fail(absl::StrCat("--frames: ", frames.status().message()), 2);
  absl::StatusOr<Motion> take = LoadIndexedTake(info);
  if (!take.ok()) return Fail(take.status().message());

  // What is written: the range, on the take's own rig, mirrored if asked.
  const bool mirror = args.Has("mirror");
  std::vector<RigMap> maps;
  if (mirror) {
    absl::StatusOr<std::vector<RigMap>> read = ReadRigMapFiles(args.GetAll("rig-map"));
    if (!read.ok()) return Fail(read.status().message(), 2);
    maps = *std::move(read);
  } else if (args.Has("rig-map")) {
    return Fail("--rig-map is for --mirror", 2);
  }
  absl::StatusOr<TakeExport> exported = ExportTakeRange(*take, *frames, mirror, maps);
  if (!exported.ok()) return Fail(absl::StrCat(info.source_path, ": ", exported.status().message()));
  const Motion& cut = exported->motion;
  if (absl::Status s = WriteBvhFile(cut, out); !s.ok()) return Fail(s.message());
  PrintWritten({info.id, info.source_path, *frames, mirror, cut.num_frames, cut.fps, cut.skeleton.num_joints(), out},
               args.Has("json"));
  return 0;
}

// --server: the coordinator reads the take's file and sends the BVH.
int ExportFromServer(const flags::Args& args, const std::string& id, const std::optional<FrameRange>& range,
                     const std::string& out) {
  if (args.Has("rig-map")) {
    return Fail("--rig-map goes with --index: with --server the coordinator's own --rig-map place the joints", 2);
  }
  RemoteOptions remote;
  remote.server = *args.Get("server");
  if (absl::Status st = RemoteSecurityFromArgs(args, &remote); !st.ok()) return Fail(st.message(), 2);
  if (std::optional<std::string> v = args.Get("deadline-ms");
      v && (!absl::SimpleAtoi(*v, &remote.deadline_ms) || remote.deadline_ms < 1)) {
    return Fail("--deadline-ms takes a whole number of milliseconds, at least 1", 2);
  }
  v1::ExportMotionRequest request;
  request.set_motion_id(id);
  if (range) {
    request.mutable_frames()->set_begin(range->begin);
    request.mutable_frames()->set_end(range->end < 0 ? 0 : range->end);  // the wire's "to the end"
  }
  request.set_mirror(args.Has("mirror"));
  absl::StatusOr<v1::ExportMotionResponse> response = ExportRemote(remote, request);
  // A range outside the take is bad usage, as with --index.
  if (!response.ok()) return Fail(response.status().message(), response.status().code() == absl::StatusCode::kInvalidArgument ? 2 : 1);
  // Read back before it is written: a malformed answer never reaches the file.
  absl::StatusOr<Motion> written = ParseBvh(response->bvh(), remote.server);
  if (!written.ok()) return Fail(absl::StrCat(remote.server, " sent a malformed BVH: ", written.status().message()));
  if (absl::Status s = WriteFileAtomically(out, response->bvh()); !s.ok()) return Fail(s.message());
  const FrameRange frames{response->frames().begin(), response->frames().end()};
  PrintWritten({response->info().id(), response->info().source_path(), frames, response->mirrored(),
                written->num_frames, written->fps, written->skeleton.num_joints(), out},
               args.Has("json"));
  return 0;
}

}  // namespace

int RunExport(const std::vector<std::string>& argv) {
  int exit_code = 0;
  flags::VerbSpec spec = kSpec;
  for (flags::FlagSpec& f : RemoteSecurityFlags()) spec.flags.push_back(std::move(f));
  std::optional<flags::Args> args = flags::ParseOrExit(spec, argv, &exit_code);
  if (!args) return exit_code;
  for (const char* flag : {"index", "server", "motion", "frames", "out"}) {
    if (args->GetAll(flag).size() > 1) return Fail(absl::StrCat("--", flag, " given twice"), 2);
  }
  const std::optional<std::string> dir = args->Get("index");
  const std::optional<std::string> server = args->Get("server");
  const std::optional<std::string> id = args->Get("motion");
  const std::optional<std::string> out = args->Get("out");
  if (dir && server) return Fail("give one of --index DIR and --server HOST:PORT, not both", 2);
  if (!server && (!dir || dir->empty())) return Fail("--index DIR is required (or --server HOST:PORT)", 2);
  if (server && server->empty()) return Fail("--server HOST:PORT is empty", 2);
  if (dir && args->Has("deadline-ms")) return Fail("--deadline-ms goes with --server", 2);
  if (!id || id->empty()) return Fail("--motion ID is required", 2);
  if (!out || out->empty()) return Fail("--out FILE.bvh is required", 2);
  std::optional<FrameRange> range;
  if (const std::optional<std::string> text = args->Get("frames")) {
    absl::StatusOr<FrameRange> parsed = ParseFrameRange(*text);
    if (!parsed.ok()) return Fail(absl::StrCat("--frames: ", parsed.status().message()), 2);
    range = *parsed;
  }
  if (server) return ExportFromServer(*args, *id, range, *out);
  return ExportEmbedded(*args, *dir, *id, range, *out);
}

}  // namespace motionsearch::cli
