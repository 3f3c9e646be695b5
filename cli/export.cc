// motionsearch export: a take of an index, or a range of its frames, as BVH on
// its own rig (docs/export.md), so that a hit can be opened in an animation
// package. The frames come from the take's source file as the index recorded
// it; the file must still hold what was indexed.
#include <array>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "cli/verbs.h"
#include "common/body/mirror.h"
#include "common/body/rig_map.h"
#include "common/import/bvh_writer.h"
#include "common/import/import.h"
#include "common/search/query.h"
#include "common/search/searcher.h"
#include "common/util/flags.h"
#include "common/util/quote.h"

namespace motionsearch::cli {
namespace {

constexpr flags::Failure Fail{"motionsearch export"};

const flags::VerbSpec kSpec = {
    "export",
    "--index DIR --motion ID [--frames A:B] [--mirror [--rig-map MAP]...] --out FILE.bvh [--json]",
    "Writes take ID of the index, or its frames A:B, as a BVH file on the take's own rig: a BVH\n"
    "source with its own skeleton and channels, an ASF/AMC source with the ASF skeleton (every\n"
    "joint with three rotation channels). Frames are the take's own, as query results give them:\n"
    "A:B is A up to but not including B; either side may be left out (A: to the end, :B from the\n"
    "start). The frames are read from the take's source file, at the path the index recorded; the\n"
    "file must still be there and hold as many frames at the same rate as when it was indexed.\n"
    "With --mirror the range is written mirrored left for right on the same rig, as mirror search\n"
    "matches it (docs/mirror.md).",
    {{"index", "DIR", "the index folder (motionsearch index --out DIR)"},
     {"motion", "ID", "the take's id, as query results name it"},
     {"frames", "A:B", "the range of the take's frames to write, end exclusive (default: all)"},
     {"mirror", "", "write the range mirrored left for right (docs/mirror.md)"},
     {"rig-map", "MAP", "with --mirror: a rig map file, complete or partial, for a rig inference cannot place "
                        "(docs/rig-map.md); repeatable"},
     {"out", "FILE", "the BVH file to write (replaced if it exists)"},
     {"json", "", "print what was written as JSON"}}};

// A joint whose rotation channels do not cover all three axes could not
// carry every rotation an ASF bone's axis frame gives it: such joints get
// the BVH convention's three (position channels stay as they are).
void CompleteRotationChannels(Skeleton* skeleton) {
  std::vector<Joint> joints = skeleton->joints();
  for (Joint& j : joints) {
    std::array<bool, 3> axes{};
    std::vector<Channel> positions;
    for (Channel c : j.channels) {
      if (IsRotation(c)) {
        axes[ChannelAxis(c)] = true;
      } else {
        positions.push_back(c);
      }
    }
    if (axes[0] && axes[1] && axes[2]) continue;
    j.channels = positions;
    for (Channel c : {Channel::kZrotation, Channel::kYrotation, Channel::kXrotation}) j.channels.push_back(c);
  }
  // Same names, parents and order: Create cannot fail on what was valid.
  *skeleton = *Skeleton::Create(std::move(joints));
}

// The take's frames as the index knows it, from its source file. Errors name
// the file and say what no longer agrees.
absl::StatusOr<Motion> LoadIndexedTake(const MotionInfo& info) {
  absl::StatusOr<Motion> motion = LoadMotion(info.source_path);
  if (!motion.ok()) {
    return absl::Status(motion.status().code(),
                        absl::StrCat("the source of motion '", QuoteForError(info.id), "' as the index recorded it: ",
                                     motion.status().message()));
  }
  if (motion->num_frames != info.num_frames || motion->fps != info.fps) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "%s changed since it was indexed: the index has %d frames at %g fps for motion '%s', the file now %d at %g fps; "
        "rebuild the index",
        info.source_path, info.num_frames, info.fps, QuoteForError(info.id), motion->num_frames, motion->fps));
  }
  return motion;
}

}  // namespace

int RunExport(const std::vector<std::string>& argv) {
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(kSpec, argv, &exit_code);
  if (!args) return exit_code;
  for (const char* flag : {"index", "motion", "frames", "out"}) {
    if (args->GetAll(flag).size() > 1) return Fail(absl::StrCat("--", flag, " given twice"), 2);
  }
  const std::optional<std::string> dir = args->Get("index");
  const std::optional<std::string> id = args->Get("motion");
  const std::optional<std::string> out = args->Get("out");
  if (!dir || dir->empty()) return Fail("--index DIR is required", 2);
  if (!id || id->empty()) return Fail("--motion ID is required", 2);
  if (!out || out->empty()) return Fail("--out FILE.bvh is required", 2);
  std::optional<FrameRange> range;
  if (const std::optional<std::string> text = args->Get("frames")) {
    absl::StatusOr<FrameRange> parsed = ParseFrameRange(*text);
    if (!parsed.ok()) return Fail(absl::StrCat("--frames: ", parsed.status().message()), 2);
    range = *parsed;
  }

  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::Load(*dir);
  if (!index.ok()) return Fail(index.status().message());
  const EncodedMotion* stored = (*index)->FindMotion(*id);
  if (stored == nullptr) return Fail(absl::StrCat("no motion '", QuoteForError(*id), "' in the index ", *dir));
  const MotionInfo& info = stored->info;
  absl::StatusOr<FrameRange> frames = ResolveFrameRange(range, info.num_frames, absl::StrCat("motion ", *id));
  if (!frames.ok()) return Fail(absl::StrCat("--frames: ", frames.status().message()), 2);
  absl::StatusOr<Motion> take = LoadIndexedTake(info);
  if (!take.ok()) return Fail(take.status().message());

  // What is written: the range, on the take's own rig, mirrored if asked.
  Motion cut = SliceFrames(*take, frames->begin, frames->end);
  if (args->Has("mirror")) {
    absl::StatusOr<std::vector<RigMap>> maps = ReadRigMapFiles(args->GetAll("rig-map"));
    if (!maps.ok()) return Fail(maps.status().message(), 2);
    absl::StatusOr<ResolvedRig> rig = ResolveRigFor(cut.skeleton, *maps);
    if (!rig.ok()) return Fail(absl::StrCat(info.source_path, ": ", rig.status().message()));
    absl::StatusOr<Motion> mirrored = MirrorMotion(cut, *rig);
    if (!mirrored.ok()) return Fail(absl::StrCat(info.source_path, ": ", mirrored.status().message()));
    cut = *std::move(mirrored);
  } else if (args->Has("rig-map")) {
    return Fail("--rig-map is for --mirror", 2);
  }
  CompleteRotationChannels(&cut.skeleton);
  if (absl::Status s = WriteBvhFile(cut, *out); !s.ok()) return Fail(s.message());

  if (args->Has("json")) {
    const nlohmann::json report = {{"motion_id", info.id},     {"source", info.source_path},
                                   {"frames", {frames->begin, frames->end}}, {"fps", cut.fps},
                                   {"mirrored", args->Has("mirror")},
                                   {"joints", cut.skeleton.num_joints()},    {"out", *out}};
    std::printf("%s\n", report.dump(2).c_str());
  } else {
    std::printf("motionsearch export: wrote %s: motion %s frames %d:%d%s (%d frames at %g fps, %d joints) from %s\n",
                out->c_str(), info.id.c_str(), frames->begin, frames->end, args->Has("mirror") ? " mirrored" : "",
                cut.num_frames, cut.fps,
                cut.skeleton.num_joints(), info.source_path.c_str());
  }
  return 0;
}

}  // namespace motionsearch::cli
