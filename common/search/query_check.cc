#include "common/search/query_check.h"

#include "absl/strings/str_cat.h"

namespace motionsearch {

absl::Status CheckEncodedQuery(const EncodedQuery& query, const PatternLibrary& library) {
  int64_t table_entries = 0;
  for (int n = 0; n < kNumBodyNodes; ++n) {
    const BodyNode node = NodeAt(n);
    const int patterns = library.num_patterns(node);
    const std::vector<int32_t>& list = query.lists[n];
    for (size_t i = 0; i < list.size(); ++i) {
      if (list[i] < 0 || list[i] >= patterns) {
        return absl::InvalidArgumentError(absl::StrCat("query list of ", NodeName(node), ", position ", i,
                                                       ": pattern ", list[i], " is not in the library, whose ",
                                                       NodeName(node), " has patterns 0 to ", patterns - 1));
      }
    }
    table_entries += static_cast<int64_t>(patterns) * static_cast<int64_t>(list.size());
  }
  const FeatureLayout layout = FeatureLayoutOf(library);
  if (absl::Status st = CheckFeatureShape(query.features, layout, library.params().canonical_fps,
                                        query.features.num_frames(), /*allow_empty=*/true);
      !st.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("query features: ", st.message()));
  }
  if (table_entries > kMaxQueryTableEntries) {
    return absl::InvalidArgumentError(absl::StrCat("the query is too long: scoring it needs ", table_entries,
                                                   " table entries, more than the limit of ", kMaxQueryTableEntries,
                                                   "; query a shorter frame range"));
  }
  return absl::OkStatus();
}

}  // namespace motionsearch
