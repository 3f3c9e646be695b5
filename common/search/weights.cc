#include "common/search/weights.h"

#include <algorithm>
#include <initializer_list>
#include <optional>
#include <string>
#include <utility>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/util/quote.h"

namespace motionsearch {
namespace {

// 1 on every node at or below one of `roots`, 0 on all others.
NodeWeights OnlyBelow(std::initializer_list<BodyNode> roots) {
  NodeWeights w{};
  for (int n = 0; n < kNumBodyNodes; ++n) {
    for (std::optional<BodyNode> a = NodeAt(n); a; a = NodeParent(*a)) {
      if (std::find(roots.begin(), roots.end(), *a) != roots.end()) w[n] = 1;
    }
  }
  return w;
}

bool IsValidWeight(float w) { return w >= 0 && w <= kMaxNodeWeight; }  // false for NaN

}  // namespace

absl::StatusOr<NodeWeights> WeightsPreset(absl::string_view name) {
  if (name == "upper-body") return OnlyBelow({BodyNode::kUpperBody});
  if (name == "lower-body") return OnlyBelow({BodyNode::kLowerBody});
  if (name == "arms") return OnlyBelow({BodyNode::kLeftArmHand, BodyNode::kRightArmHand});
  if (name == "legs") return OnlyBelow({BodyNode::kLeftLegFoot, BodyNode::kRightLegFoot});
  return absl::InvalidArgumentError(absl::StrCat("unknown preset '", QuoteForError(name), "' (upper-body, lower-body, arms, legs)"));
}

absl::Status SetNodeWeight(absl::string_view node, float weight, NodeWeights* weights) {
  const std::optional<BodyNode> n = NodeFromName(node);
  if (!n) return absl::InvalidArgumentError(absl::StrCat("unknown body node '", QuoteForError(node), "'"));
  if (!IsValidWeight(weight)) {
    return absl::InvalidArgumentError(
        absl::StrCat("the weight of ", node, " must be from 0 to ", kMaxNodeWeight, ", found ", weight));
  }
  (*weights)[NodeIndex(*n)] = weight;
  return absl::OkStatus();
}

absl::Status ApplyWeightsText(absl::string_view text, NodeWeights* weights) {
  NodeWeights out = *weights;
  for (absl::string_view item : absl::StrSplit(text, ',', absl::SkipEmpty())) {
    const std::pair<absl::string_view, absl::string_view> kv = absl::StrSplit(item, absl::MaxSplits('=', 1));
    if (!NodeFromName(kv.first)) return absl::InvalidArgumentError(absl::StrCat("unknown body node '", QuoteForError(kv.first), "'"));
    float w = 0;
    if (!absl::SimpleAtof(kv.second, &w) || !IsValidWeight(w)) {
      return absl::InvalidArgumentError(absl::StrCat("expected ", QuoteForError(kv.first), "=W with W >= 0, found '", QuoteForError(item), "'"));
    }
    if (absl::Status st = SetNodeWeight(kv.first, w, &out); !st.ok()) return st;
  }
  *weights = out;
  return absl::OkStatus();
}

absl::Status CheckSomeWeight(const NodeWeights& weights) {
  for (float w : weights) {
    if (w > 0) return absl::OkStatus();
  }
  return absl::InvalidArgumentError("every weight is 0: nothing would be scored");
}

}  // namespace motionsearch
