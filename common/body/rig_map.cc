#include "common/body/rig_map.h"

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "common/util/files.h"

namespace motionsearch {
namespace {

struct SlotInfo {
  absl::string_view name;
  BodyNode leaf;
  absl::string_view cmu_bvh;  // space-separated chain
  absl::string_view cmu_asf;
};

// Ordered by leaf (column order of hierarchy.h).
constexpr std::array<SlotInfo, kNumSlots> kSlots = {{
    {"neck", BodyNode::kHead, "Neck", "lowerneck"},
    {"upper_neck", BodyNode::kHead, "Neck1", "upperneck"},
    {"head", BodyNode::kHead, "Head", "head"},
    {"pelvis", BodyNode::kTorso, "Hips", "root"},
    {"lower_back", BodyNode::kTorso, "LowerBack", "lowerback"},
    {"spine", BodyNode::kTorso, "Spine", "upperback"},
    {"chest", BodyNode::kTorso, "Spine1", "thorax"},
    {"left_clavicle", BodyNode::kLeftArm, "LeftShoulder", "lclavicle"},
    {"left_upper_arm", BodyNode::kLeftArm, "LeftArm", "lhumerus"},
    {"left_forearm", BodyNode::kLeftArm, "LeftForeArm", "lradius"},
    {"left_wrist", BodyNode::kLeftHand, "LeftHand", "lwrist"},
    {"left_fingers", BodyNode::kLeftHand, "LeftFingerBase LeftHandIndex1", "lhand lfingers"},
    {"left_thumb", BodyNode::kLeftHand, "LThumb", "lthumb"},
    {"right_clavicle", BodyNode::kRightArm, "RightShoulder", "rclavicle"},
    {"right_upper_arm", BodyNode::kRightArm, "RightArm", "rhumerus"},
    {"right_forearm", BodyNode::kRightArm, "RightForeArm", "rradius"},
    {"right_wrist", BodyNode::kRightHand, "RightHand", "rwrist"},
    {"right_fingers", BodyNode::kRightHand, "RightFingerBase RightHandIndex1", "rhand rfingers"},
    {"right_thumb", BodyNode::kRightHand, "RThumb", "rthumb"},
    {"left_thigh", BodyNode::kLeftLeg, "LHipJoint LeftUpLeg", "lhipjoint lfemur"},
    {"left_shin", BodyNode::kLeftLeg, "LeftLeg", "ltibia"},
    {"left_foot", BodyNode::kLeftFoot, "LeftFoot", "lfoot"},
    {"left_toes", BodyNode::kLeftFoot, "LeftToeBase", "ltoes"},
    {"right_thigh", BodyNode::kRightLeg, "RHipJoint RightUpLeg", "rhipjoint rfemur"},
    {"right_shin", BodyNode::kRightLeg, "RightLeg", "rtibia"},
    {"right_foot", BodyNode::kRightFoot, "RightFoot", "rfoot"},
    {"right_toes", BodyNode::kRightFoot, "RightToeBase", "rtoes"},
}};
static_assert(kSlots[kPelvisSlot].name == "pelvis");

RigMap BuiltIn(absl::string_view name, absl::string_view SlotInfo::*chain) {
  RigMap map;
  map.name = std::string(name);
  for (int s = 0; s < kNumSlots; ++s) {
    std::vector<std::string> joints = absl::StrSplit(kSlots[s].*chain, ' ', absl::SkipEmpty());
    map.slots[s] = std::move(joints);
  }
  return map;
}

// Checks that each joint of a chain is the direct child of the one before,
// so composing their local rotations gives the chain's rotation.
absl::Status CheckChain(const Skeleton& skeleton, int slot, const std::vector<int>& chain) {
  for (size_t i = 1; i < chain.size(); ++i) {
    if (skeleton.joint(chain[i]).parent != chain[i - 1]) {
      return absl::InvalidArgumentError(absl::StrCat(
          "slot '", SlotName(slot), "': joint '", skeleton.joint(chain[i]).name, "' is not a child of '",
          skeleton.joint(chain[i - 1]).name, "'; a slot's joints must run parent to child"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::string_view SlotName(int slot) { return kSlots[slot].name; }

std::optional<int> SlotFromName(absl::string_view name) {
  for (int s = 0; s < kNumSlots; ++s) {
    if (kSlots[s].name == name) return s;
  }
  return std::nullopt;
}

BodyNode SlotLeaf(int slot) { return kSlots[slot].leaf; }

SlotRange LeafSlots(BodyNode leaf) {
  int first = -1, count = 0;
  for (int s = 0; s < kNumSlots; ++s) {
    if (kSlots[s].leaf != leaf) continue;
    if (first < 0) first = s;
    ++count;
  }
  return {first, count};
}

const RigMap& CmuBvhRigMap() {
  static const RigMap map = BuiltIn("cmu-bvh", &SlotInfo::cmu_bvh);
  return map;
}

const RigMap& CmuAsfRigMap() {
  static const RigMap map = BuiltIn("cmu-asf", &SlotInfo::cmu_asf);
  return map;
}

absl::StatusOr<RigMap> ParseRigMap(absl::string_view text, absl::string_view file) {
  RigMap map;
  absl::flat_hash_map<std::string, int> seen_line;  // joint -> line that named it
  bool header = false;
  int line_no = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_no;
    auto error = [&](absl::string_view what) {
      return absl::InvalidArgumentError(absl::StrCat(file, ":", line_no, ": ", what));
    };
    if (const size_t hash = line.find('#'); hash != absl::string_view::npos) line = line.substr(0, hash);
    std::vector<absl::string_view> words = absl::StrSplit(line, absl::ByAnyChar(" \t\r"), absl::SkipEmpty());
    if (words.empty()) continue;
    if (!header) {
      if (words.size() != 2 || words[0] != "motionsearch-rig-map" || words[1] != "1") {
        return error("expected the header 'motionsearch-rig-map 1'");
      }
      header = true;
      continue;
    }
    if (words[0] == "partial") {
      if (words.size() != 1) return error("expected 'partial' alone on its line");
      map.partial = true;
      continue;
    }
    if (words[0] == "name") {
      if (words.size() != 2) return error("expected 'name NAME'");
      map.name = std::string(words[1]);
      continue;
    }
    std::vector<std::string>* target;
    if (words[0] == "ignore") {
      target = &map.ignored;
    } else if (std::optional<int> slot = SlotFromName(words[0])) {
      if (!map.slots[*slot].empty()) return error(absl::StrCat("slot '", words[0], "' given twice"));
      target = &map.slots[*slot];
    } else {
      return error(absl::StrCat("unknown slot '", words[0], "'; expected 'name', 'ignore' or a slot (",
                                "docs/rig-map.md lists them)"));
    }
    if (words.size() < 2) return error(absl::StrCat("'", words[0], "' names no joint"));
    for (size_t i = 1; i < words.size(); ++i) {
      std::string joint(words[i]);
      if (auto [it, fresh] = seen_line.emplace(joint, line_no); !fresh) {
        return error(absl::StrCat("joint '", joint, "' already mapped on line ", it->second));
      }
      target->push_back(std::move(joint));
    }
  }
  if (!header) return absl::InvalidArgumentError(absl::StrCat(file, ":1: empty rig map"));
  if (map.name.empty()) map.name = std::string(file);
  return map;
}

absl::StatusOr<RigMap> ReadRigMapFile(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileToString(path, int64_t{1} << 20);
  if (!text.ok()) return text.status();
  return ParseRigMap(*text, path);
}

absl::StatusOr<std::vector<RigMap>> ReadRigMapFiles(const std::vector<std::string>& paths) {
  std::vector<RigMap> maps;
  for (const std::string& path : paths) {
    absl::StatusOr<RigMap> map = ReadRigMapFile(path);
    if (!map.ok()) return map.status();
    maps.push_back(*std::move(map));
  }
  return maps;
}

std::string FormatRigMap(const RigMap& map) {
  std::string out = "motionsearch-rig-map 1\n";
  absl::StrAppend(&out, "name ", map.name, "\n");
  if (map.partial) absl::StrAppend(&out, "partial\n");
  for (int s = 0; s < kNumSlots; ++s) {
    if (!map.slots[s].empty()) absl::StrAppend(&out, SlotName(s), " ", absl::StrJoin(map.slots[s], " "), "\n");
  }
  if (!map.ignored.empty()) absl::StrAppend(&out, "ignore ", absl::StrJoin(map.ignored, " "), "\n");
  return out;
}

absl::StatusOr<ResolvedRig> ResolveRig(const RigMap& map, const Skeleton& skeleton) {
  ResolvedRig rig;
  rig.map_name = map.name;
  rig.joint_slot.assign(skeleton.num_joints(), -2);  // -2: not mentioned yet
  auto claim = [&](const std::string& name, int slot) -> absl::StatusOr<int> {
    const int j = skeleton.FindJoint(name);
    if (j < 0) {
      rig.missing_joints.push_back(name);
      return -1;
    }
    if (rig.joint_slot[j] != -2) {
      return absl::InvalidArgumentError(absl::StrCat("joint '", name, "' is mapped twice"));
    }
    rig.joint_slot[j] = slot;
    return j;
  };
  for (int s = 0; s < kNumSlots; ++s) {
    for (const std::string& name : map.slots[s]) {
      absl::StatusOr<int> j = claim(name, s);
      if (!j.ok()) return j.status();
      if (*j >= 0) rig.chains[s].push_back(*j);
    }
    if (absl::Status st = CheckChain(skeleton, s, rig.chains[s]); !st.ok()) return st;
    if (rig.chains[s].empty()) rig.empty_slots.push_back(s);
  }
  for (const std::string& name : map.ignored) {
    if (absl::StatusOr<int> j = claim(name, -1); !j.ok()) return j.status();
  }
  std::vector<std::string> unmapped;
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    if (rig.joint_slot[j] == -2) unmapped.push_back(skeleton.joint(j).name);
  }
  if (!unmapped.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "rig map '", map.name, "' does not map these joints (add them to a slot or to 'ignore'): ",
        absl::StrJoin(unmapped, ", ")));
  }
  const std::vector<int>& pelvis = rig.chains[kPelvisSlot];
  if (pelvis.empty() || pelvis.front() != 0) {
    return absl::InvalidArgumentError(absl::StrCat("rig map '", map.name, "': slot 'pelvis' must start at the root joint '",
                                                   skeleton.joint(0).name, "'"));
  }
  for (int leaf = kFirstLeaf; leaf < kNumBodyNodes; ++leaf) {
    const SlotRange r = LeafSlots(NodeAt(leaf));
    bool any = false;
    for (int s = r.first; s < r.first + r.count; ++s) any |= !rig.chains[s].empty();
    if (!any) {
      return absl::InvalidArgumentError(absl::StrCat("rig map '", map.name, "' leaves body part '",
                                                     NodeName(NodeAt(leaf)), "' with no joint in this skeleton"));
    }
  }
  return rig;
}

absl::StatusOr<const RigMap*> BuiltInRigMapFor(const Skeleton& skeleton) {
  for (const RigMap* map : {&CmuBvhRigMap(), &CmuAsfRigMap()}) {
    // The root and the thighs identify the naming scheme.
    const std::string& root = map->slots[kPelvisSlot].front();
    const std::string& thigh = map->slots[*SlotFromName("left_thigh")].back();
    if (skeleton.joint(0).name == root && skeleton.FindJoint(thigh) >= 0) return map;
  }
  return absl::NotFoundError(absl::StrCat("no built-in joint map fits this skeleton (root joint '",
                                          skeleton.joint(0).name,
                                          "'); give a rig map file (see docs/rig-map.md)"));
}

}  // namespace motionsearch
