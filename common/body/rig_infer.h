// Infers a rig map from a skeleton alone (docs/rig-map.md, "Automatic maps").
// Joint names are normalized (namespaces such as "mixamorig:" and prefixes
// such as "CC_Base_" stripped, split into lower-case words, side words and
// numbers taken out) and classified into body roles (thigh, forearm, ...) or
// helpers (twist, roll, ik, end, face, ...). The body plan is found twice:
// from the roles, and from the hierarchy and rest-pose geometry alone (two
// legs and a spine that splits into a neck and two arms; left/right from the
// side a limb lies on relative to the facing direction the feet give). Where
// the two agree a slot is "certain"; where only one decides, it decides and
// the confidence drops. Joints neither can place are reported by name, so a
// partial map file (the `partial` statement) can place them. Plain values;
// thread-safe.
#ifndef MOTIONSEARCH_COMMON_BODY_RIG_INFER_H_
#define MOTIONSEARCH_COMMON_BODY_RIG_INFER_H_

#include <array>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/body/rig_map.h"
#include "common/motion/motion.h"

namespace motionsearch {

// How one slot was placed.
enum class SlotSource {
  kEmpty,            // no joint of this rig feeds the slot
  kNameAndTopology,  // names and hierarchy/geometry agree
  kName,             // names decided; the hierarchy alone would place it otherwise, or not at all
  kTopology,         // names told nothing; hierarchy and geometry decided
  kOverride,         // a partial map file gave it
};
absl::string_view SlotSourceName(SlotSource source);

// "certain": every slot placed by names and topology alike; "likely": names
// decided some slots alone; "guess": some slots rest on topology alone.
enum class InferConfidence { kCertain, kLikely, kGuess };
absl::string_view ConfidenceName(InferConfidence confidence);

struct InferredRig {
  // Slots and ignores as a map file would give them; name "inferred (CONVENTION)".
  RigMap map;
  // The naming convention whose patterns matched most joints: "iclone",
  // "mixamo", "unreal", "humanik", "rokoko", "cmu-bvh", "cmu-asf", "biped",
  // "generic", or "none" (names told nothing).
  std::string convention;
  std::array<SlotSource, kNumSlots> sources{};
  InferConfidence confidence = InferConfidence::kGuess;
  // Why the confidence is lower than certain, one line each.
  std::vector<std::string> notes;
  // Joints neither names nor topology could place (empty when the map is complete).
  std::vector<std::string> unplaced;
  // Set when the body plan itself was not found (e.g. one leg, two heads): what was wrong.
  std::string failure;
};

// Never fails: what could not be placed is in `unplaced` and `failure`.
InferredRig InferRigMap(const Skeleton& skeleton);

// The map file text of `inferred`, with a comment per slot saying how it was
// placed and the overall confidence, so a user can save and edit it.
std::string FormatInferredRig(const InferredRig& inferred);

// `inferred` with the slots and ignores of `override_map` (a partial map)
// put first: the joints it names leave the inferred slots and ignores, and
// leave `unplaced`. Slots it gives are marked kOverride.
InferredRig ApplyOverride(InferredRig inferred, const RigMap& override_map);

// The map chosen for a skeleton and how: what ResolveRigFor returns, with the
// inference behind it when there is one (inspect prints it).
struct RigChoice {
  ResolvedRig rig;
  bool inferred = false;
  InferredRig inference;  // valid when `inferred`
};
// The order of docs/rig-map.md: complete user maps, the built-in CMU maps,
// then inference with the first partial user map naming one of the
// skeleton's joints as override. A complete user map that names joints of
// the skeleton yet fails to resolve is an error, as before inference.
absl::StatusOr<RigChoice> ChooseRigFor(const Skeleton& skeleton, const std::vector<RigMap>& user_maps);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_BODY_RIG_INFER_H_
