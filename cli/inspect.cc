// motionsearch inspect: what a motion file holds and how its joints map onto
// the body hierarchy.
#include <cstdio>
#include <iostream>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/util/flags.h"
#include "cli/verbs.h"
#include "common/body/rig_infer.h"
#include "common/body/rig_map.h"
#include "common/import/import.h"

namespace motionsearch::cli {
namespace {

const flags::VerbSpec kSpec = {
    "inspect",
    "FILE... [--rig-map MAP]... [--json]",
    "Reads each BVH or ASF/AMC file strictly and prints its format, joints, channels, frames,\n"
    "fps and duration, and the joint -> body part map used for it (the first complete --rig-map\n"
    "that fits, a built-in CMU map, or the map inferred from the skeleton, with a 'partial'\n"
    "--rig-map as override). An inferred map is printed in the map-file format with how each\n"
    "slot was placed and how sure it is (docs/rig-map.md), ready to save and edit.\n"
    "Exit status 1 if any file fails to read or to map.",
    {{"rig-map", "MAP", "a rig map file, complete or 'partial' (docs/rig-map.md); repeatable"},
     {"json", "", "one JSON object per file, one per line"}}};

std::string ChannelList(const Joint& j) {
  std::vector<std::string> names;
  for (Channel c : j.channels) names.emplace_back(ChannelName(c));
  return absl::StrJoin(names, " ");
}

// The slot a joint feeds, or "" when the rig map ignores it.
std::string SlotOf(const absl::StatusOr<ResolvedRig>& rig, int joint) {
  if (!rig.ok() || rig->joint_slot[joint] < 0) return "";
  return std::string(SlotName(rig->joint_slot[joint]));
}

nlohmann::json InferenceJson(const InferredRig& inferred) {
  nlohmann::json sources = nlohmann::json::object();
  for (int s = 0; s < kNumSlots; ++s) sources[std::string(SlotName(s))] = std::string(SlotSourceName(inferred.sources[s]));
  return {{"convention", inferred.convention},
          {"confidence", std::string(ConfidenceName(inferred.confidence))},
          {"notes", inferred.notes},
          {"slot_sources", sources},
          {"map", FormatInferredRig(inferred)}};
}

nlohmann::json ToJson(const std::string& path, const Motion& m, const absl::StatusOr<RigChoice>& choice) {
  const absl::StatusOr<ResolvedRig> rig =
      choice.ok() ? absl::StatusOr<ResolvedRig>(choice->rig) : absl::StatusOr<ResolvedRig>(choice.status());
  nlohmann::json joints = nlohmann::json::array();
  for (int j = 0; j < m.skeleton.num_joints(); ++j) {
    const Joint& joint = m.skeleton.joint(j);
    std::vector<std::string> channels;
    for (Channel c : joint.channels) channels.emplace_back(ChannelName(c));
    nlohmann::json o = {{"name", joint.name},
                        {"parent", joint.parent < 0 ? nlohmann::json(nullptr) : nlohmann::json(m.skeleton.joint(joint.parent).name)},
                        {"offset", {joint.offset.x(), joint.offset.y(), joint.offset.z()}},
                        {"channels", channels}};
    const std::string slot = SlotOf(rig, j);
    o["slot"] = slot.empty() ? nlohmann::json(nullptr) : nlohmann::json(slot);
    o["body_part"] = slot.empty() ? nlohmann::json(nullptr)
                                  : nlohmann::json(std::string(NodeName(SlotLeaf(*SlotFromName(slot)))));
    joints.push_back(std::move(o));
  }
  nlohmann::json out = {{"file", path},          {"id", m.id},
                        {"format", m.format},    {"frames", m.num_frames},
                        {"fps", m.fps},          {"duration_seconds", m.duration_seconds()},
                        {"num_joints", m.skeleton.num_joints()}, {"num_channels", m.skeleton.num_channels()},
                        {"joints", joints}};
  if (rig.ok()) {
    std::vector<std::string> empty;
    for (int s : rig->empty_slots) empty.emplace_back(SlotName(s));
    out["rig_map"] = {{"name", rig->map_name}, {"missing_joints", rig->missing_joints}, {"empty_slots", empty}};
    if (choice->inferred) out["rig_map"]["inferred"] = InferenceJson(choice->inference);
  } else {
    out["rig_map"] = {{"error", std::string(rig.status().message())}};
  }
  return out;
}

void PrintText(const std::string& path, const Motion& m, const absl::StatusOr<RigChoice>& choice) {
  const absl::StatusOr<ResolvedRig> rig =
      choice.ok() ? absl::StatusOr<ResolvedRig>(choice->rig) : absl::StatusOr<ResolvedRig>(choice.status());
  absl::PrintF("file      %s\nformat    %s\nmotion    %s\n", path, m.format, m.id);
  absl::PrintF("joints    %d (%d channels)\nframes    %d\nfps       %g\nduration  %.3f s\n", m.skeleton.num_joints(),
               m.skeleton.num_channels(), m.num_frames, m.fps, m.duration_seconds());
  if (rig.ok()) {
    absl::PrintF("rig map   %s\n", rig->map_name);
    if (choice->inferred) {
      absl::PrintF("inferred  convention %s, confidence %s\n", choice->inference.convention,
                   ConfidenceName(choice->inference.confidence));
      for (const std::string& note : choice->inference.notes) absl::PrintF("note      %s\n", note);
    }
    if (!rig->missing_joints.empty()) absl::PrintF("missing   %s\n", absl::StrJoin(rig->missing_joints, ", "));
    for (int s : rig->empty_slots) absl::PrintF("empty     slot %s has no joint in this rig\n", SlotName(s));
  } else {
    absl::PrintF("rig map   none: %s\n", rig.status().message());
  }
  absl::PrintF("\n%-26s %-26s %-14s %-16s %s\n", "joint", "parent", "body part", "slot", "channels");
  for (int j = 0; j < m.skeleton.num_joints(); ++j) {
    const Joint& joint = m.skeleton.joint(j);
    const std::string slot = SlotOf(rig, j);
    const std::string part = slot.empty() ? (rig.ok() ? "(ignored)" : "-") : std::string(NodeName(SlotLeaf(*SlotFromName(slot))));
    absl::PrintF("%-26s %-26s %-14s %-16s %s\n", joint.name,
                 joint.parent < 0 ? "-" : m.skeleton.joint(joint.parent).name, part, slot.empty() ? "-" : slot,
                 ChannelList(joint));
  }
  if (rig.ok() && choice->inferred) {
    absl::PrintF(
        "\nThe inferred map, as a map file (save it, edit it, pass it with --rig-map; with a line\n"
        "'partial' it need only keep the slots you change). After '#': how each slot was placed.\n\n%s",
        FormatInferredRig(choice->inference));
  }
}

}  // namespace

int RunInspect(const std::vector<std::string>& argv) {
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(kSpec, argv, &exit_code, /*allow_positional=*/true);
  if (!args) return exit_code;
  if (args->positional().empty()) {
    absl::FPrintF(stderr, "motionsearch inspect: name at least one FILE\n\n%s", flags::HelpText(kSpec));
    return 2;
  }
  absl::StatusOr<std::vector<RigMap>> read_maps = ReadRigMapFiles(args->GetAll("rig-map"));
  if (!read_maps.ok()) {
    absl::FPrintF(stderr, "motionsearch inspect: %s\n", read_maps.status().message());
    return 1;
  }
  const std::vector<RigMap> maps = *std::move(read_maps);
  const bool json = args->Has("json");
  int status = 0;
  bool first = true;
  for (const std::string& path : args->positional()) {
    absl::StatusOr<Motion> motion = LoadMotion(path);
    if (!motion.ok()) {
      absl::FPrintF(stderr, "motionsearch inspect: %s\n", motion.status().message());
      if (json) std::cout << nlohmann::json{{"file", path}, {"error", std::string(motion.status().message())}} << "\n";
      status = 1;
      continue;
    }
    const absl::StatusOr<RigChoice> rig = ChooseRigFor(motion->skeleton, maps);
    if (!rig.ok()) status = 1;
    if (json) {
      std::cout << ToJson(path, *motion, rig).dump() << "\n";
    } else {
      if (!first) std::cout << "\n";
      PrintText(path, *motion, rig);
    }
    first = false;
  }
  return status;
}

}  // namespace motionsearch::cli
