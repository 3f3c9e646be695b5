// motionsearch-rerig: writes a take onto another skeleton, keeping its world
// motion (docs/rerig.md). Exit status: 0 on success, 1 when reading or
// writing fails, 2 for bad usage.
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "common/body/rig_map.h"
#include "common/import/bvh_writer.h"
#include "common/import/import.h"
#include "common/util/files.h"
#include "common/util/flags.h"
#include "common/body/rerig.h"

namespace motionsearch::rerig {
namespace {

constexpr int kUsageError = 2;
constexpr flags::Failure Fail{"motionsearch-rerig"};

flags::VerbSpec Spec() {
  return {"motionsearch-rerig",
          "--out FILE.bvh [--rig-map-out FILE] [options] INPUT",
          "Writes the take INPUT (.bvh, or .amc with its ASF) onto another skeleton as BVH: other joint\n"
          "names, another rest pose, other bone lengths, added twist and finger joints. Every bone keeps\n"
          "its world direction in every frame; bones change length by the factors given, and the root's\n"
          "path scales with the legs so that the feet keep their footing (docs/rerig.md). The source's\n"
          "joints are placed through its rig map (built in for CMU, else --rig-map).",
          {{"out", "FILE", "the BVH file to write"},
           {"rig-map-out", "FILE", "also write the new skeleton's rig map (docs/rig-map.md) here"},
           {"rig-map", "FILE", "rig map of the source (repeatable; default: the built-in one that fits)"},
           {"naming", "N", "joint names: keep, mixamo, unreal, humanik or random (default keep)"},
           {"rest", "R", "rest pose: keep, a_pose (arms 45 degrees down) or bones_along_y (default keep)"},
           {"scale", "S", "factor on every bone and the root's path (default 1)"},
           {"arms", "F", "factor on the arms' and hands' bones (default 1)"},
           {"legs", "F", "factor on the legs' and feet's bones (default 1)"},
           {"spine", "F", "factor on the spine's bones (default 1)"},
           {"head", "F", "factor on the neck's and head's bones (default 1)"},
           {"jitter", "J", "each bone also by a factor in [1-J, 1+J) drawn from the seed, 0 <= J < 1 (default 0)"},
           {"twist", "WHERE", "twist joints midway along upper arms, forearms, thighs and shins: chain, leaves or both"},
           {"fingers", "", "add three fingers of three joints to each hand"},
           {"no-root", "", "with --naming unreal: no 'root' joint above the pelvis"},
           {"seed", "S", "64-bit unsigned seed of the jitter and the random names (default 1)"}}};
}

absl::Status UsageError(absl::string_view message) { return absl::InvalidArgumentError(message); }

absl::Status ParseFactor(const flags::Args& args, const std::string& name, double* out) {
  const std::optional<std::string> value = args.Get(name);
  if (value && !absl::SimpleAtod(*value, out)) {
    return UsageError(absl::StrCat("--", name, " wants a number, got '", *value, "'"));
  }
  return absl::OkStatus();
}

struct Options {
  std::string input, out, rig_map_out;
  std::vector<std::string> rig_maps;
  RerigSpec spec;
};

absl::StatusOr<Options> ParseOptions(const flags::Args& args) {
  for (const char* flag : {"out", "rig-map-out", "naming", "rest", "scale", "arms", "legs", "spine", "head",
                           "jitter", "twist", "seed"}) {
    if (args.GetAll(flag).size() > 1) return UsageError(absl::StrCat("--", flag, " given twice"));
  }
  Options o;
  o.out = args.Get("out").value_or("");
  o.rig_map_out = args.Get("rig-map-out").value_or("");
  o.rig_maps = args.GetAll("rig-map");
  if (o.out.empty()) return UsageError("--out FILE.bvh is required");
  if (args.positional().size() != 1) {
    return UsageError(absl::StrCat("expected one INPUT take, got ", args.positional().size()));
  }
  o.input = args.positional()[0];
  RerigSpec& s = o.spec;
  if (const std::optional<std::string> v = args.Get("naming")) {
    absl::StatusOr<Naming> naming = ParseNaming(*v);
    if (!naming.ok()) return UsageError(absl::StrCat("--naming: ", naming.status().message()));
    s.naming = *naming;
  }
  if (const std::optional<std::string> v = args.Get("rest")) {
    absl::StatusOr<RestPose> rest = ParseRestPose(*v);
    if (!rest.ok()) return UsageError(absl::StrCat("--rest: ", rest.status().message()));
    s.rest = *rest;
  }
  for (const auto& [flag, field] : {std::pair<const char*, double*>{"scale", &s.lengths.scale},
                                    {"arms", &s.lengths.arms},
                                    {"legs", &s.lengths.legs},
                                    {"spine", &s.lengths.spine},
                                    {"head", &s.lengths.head},
                                    {"jitter", &s.lengths.jitter}}) {
    if (absl::Status st = ParseFactor(args, flag, field); !st.ok()) return st;
  }
  if (const std::optional<std::string> v = args.Get("twist")) {
    if (*v != "chain" && *v != "leaves" && *v != "both") {
      return UsageError(absl::StrCat("--twist wants chain, leaves or both, got '", *v, "'"));
    }
    s.twist_in_chain = *v != "leaves";
    s.twist_leaves = *v != "chain";
  }
  s.fingers = args.Has("fingers");
  if (args.Has("no-root")) {
    if (s.naming != Naming::kUnreal) return UsageError("--no-root goes with --naming unreal");
    s.unreal_root = false;
  }
  if (const std::optional<std::string> v = args.Get("seed"); v && !absl::SimpleAtoi(*v, &s.seed)) {
    return UsageError(absl::StrCat("--seed wants a 64-bit unsigned number, got '", *v, "'"));
  }
  if (absl::Status st = CheckSpec(s); !st.ok()) return UsageError(st.message());
  return o;
}

int Run(const std::vector<std::string>& argv) {
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(Spec(), argv, &exit_code, /*allow_positional=*/true);
  if (!args) return exit_code;
  absl::StatusOr<Options> options = ParseOptions(*args);
  if (!options.ok()) {
    return Fail(absl::StrCat("error: ", options.status().message(), "\nTry 'motionsearch-rerig --help'."),
                kUsageError);
  }
  const Options& o = *options;
  absl::StatusOr<std::vector<RigMap>> maps = ReadRigMapFiles(o.rig_maps);
  if (!maps.ok()) return Fail(absl::StrCat("error: ", maps.status().message()), kUsageError);
  absl::StatusOr<Motion> motion = LoadMotion(o.input);
  if (!motion.ok()) return Fail(absl::StrCat("error: ", motion.status().message()));
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, *maps);
  if (!rig.ok()) return Fail(absl::StrCat("error: ", o.input, ": ", rig.status().message()));
  absl::StatusOr<RerigResult> result = Rerig(*motion, *rig, o.spec);
  if (!result.ok()) return Fail(absl::StrCat("error: ", o.input, ": ", result.status().message()));
  if (absl::Status s = WriteBvhFile(result->motion, o.out); !s.ok()) return Fail(absl::StrCat("error: ", s.message()));
  if (!o.rig_map_out.empty()) {
    if (absl::Status s = WriteFileAtomically(o.rig_map_out, FormatRigMap(result->rig_map)); !s.ok()) {
      return Fail(absl::StrCat("error: ", s.message()));
    }
  }
  std::printf("motionsearch-rerig: wrote %s: %d joints (source %d), %d frames, root path x%.4f%s%s\n", o.out.c_str(),
              result->motion.skeleton.num_joints(), motion->skeleton.num_joints(), result->motion.num_frames,
              result->root_scale, o.rig_map_out.empty() ? "" : "; rig map ", o.rig_map_out.c_str());
  return 0;
}

}  // namespace
}  // namespace motionsearch::rerig

int main(int argc, char** argv) {
  return motionsearch::rerig::Run(std::vector<std::string>(argv + 1, argv + argc));
}
