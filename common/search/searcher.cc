#include "common/search/searcher.h"

#include <algorithm>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "common/index/index_builder.h"
#include "common/util/files.h"

namespace motionsearch {
namespace {

// Where the query matched best: the longest quasi-matching run of the
// highest active node that has one (whole_body first, as the ranking uses
// it); the whole take when nothing matched.
FrameRange BestRange(const EncodedMotion& m, const std::array<ListScore, kNumBodyNodes>& scores,
                     const SearchOptions& options) {
  for (int n = 0; n < kNumBodyNodes; ++n) {
    const ListScore& s = scores[n];
    if (options.weights[n] <= 0 || s.run_end <= s.run_begin) continue;
    return {m.lists[n][s.run_begin].begin, m.lists[n][s.run_end - 1].end};
  }
  return {0, m.info.num_frames};
}

// A shard names its library by id, so its pattern ids fit unless the file
// was made by hand; checked anyway, since the scorer indexes the maps by them.
absl::Status CheckPatternIds(const ShardIndex& shard, const PatternLibrary& library, const std::string& file) {
  for (const EncodedMotion& m : shard.motions) {
    for (int n = 0; n < kNumBodyNodes; ++n) {
      for (const PatternEntry& e : m.lists[n]) {
        if (e.pattern >= library.num_patterns(NodeAt(n))) {
          return absl::DataLossError(absl::StrCat(file, ": motion ", m.info.id, " names pattern ", e.pattern, " of ",
                                                  NodeName(NodeAt(n)), ", which has ", library.num_patterns(NodeAt(n))));
        }
      }
    }
  }
  return absl::OkStatus();
}

}  // namespace

bool HitBefore(const SearchHit& a, const SearchHit& b) {
  if (a.score != b.score) return a.score > b.score;
  return a.motion_id < b.motion_id;
}

std::vector<SearchHit> MergeHits(std::vector<std::vector<SearchHit>> lists, int n) {
  std::vector<SearchHit> all;
  for (std::vector<SearchHit>& l : lists) std::move(l.begin(), l.end(), std::back_inserter(all));
  const size_t keep = std::min(all.size(), static_cast<size_t>(std::max(0, n)));
  std::partial_sort(all.begin(), all.begin() + keep, all.end(), HitBefore);
  all.resize(keep);
  return all;
}

ShardSearcher::ShardSearcher(const PatternLibrary* library, ShardIndex shard)
    : library_(library), shard_(std::move(shard)) {
  for (int n = 0; n < kNumBodyNodes; ++n) {
    NodeLists& l = lists_[n];
    l.offsets.reserve(shard_.motions.size() + 1);
    l.offsets.push_back(0);
    for (const EncodedMotion& m : shard_.motions) {
      for (const PatternEntry& e : m.lists[n]) l.patterns.push_back(e.pattern);
      l.offsets.push_back(static_cast<uint32_t>(l.patterns.size()));
    }
  }
}

std::vector<SearchHit> ShardSearcher::Search(const EncodedQuery& query, const SearchOptions& options) const {
  std::array<QueryTable, kNumBodyNodes> tables;
  std::array<std::vector<int>, kNumBodyNodes> fail;
  for (int n = 0; n < kNumBodyNodes; ++n) {
    const DissimilarityMap map{library_->DissimilarityRow(NodeAt(n), 0), library_->num_patterns(NodeAt(n))};
    fail[n] = QuasiFailure(query.lists[n], map, options.match.max_tolerance);
    if (options.weights[n] > 0) tables[n] = MakeQueryTable(query.lists[n], map);
  }
  std::vector<SearchHit> hits;
  hits.reserve(shard_.motions.size());
  std::array<ListScore, kNumBodyNodes> scores;
  std::array<float, kNumBodyNodes> own;
  for (size_t m = 0; m < shard_.motions.size(); ++m) {
    const EncodedMotion& motion = shard_.motions[m];
    if (std::find(options.exclude_ids.begin(), options.exclude_ids.end(), motion.info.id) != options.exclude_ids.end()) {
      continue;
    }
    for (int n = 0; n < kNumBodyNodes; ++n) {
      const NodeLists& l = lists_[n];
      const absl::Span<const int32_t> list(l.patterns.data() + l.offsets[m], l.offsets[m + 1] - l.offsets[m]);
      scores[n] = options.weights[n] > 0
                      ? ScoreListWithTable(list, tables[n], fail[n], options.weights[n], options.match)
                      : ListScore{};
      own[n] = scores[n].score;
    }
    SearchHit hit;
    hit.motion_id = motion.info.id;
    hit.source_path = motion.info.source_path;
    hit.node_scores = Propagate(own, options.match.alpha);
    hit.score = hit.node_scores[NodeIndex(BodyNode::kWholeBody)];
    hit.frames = BestRange(motion, scores, options);
    hit.shard = shard_.shard;
    hits.push_back(std::move(hit));
  }
  return MergeHits({std::move(hits)}, options.top_n);
}

const EncodedMotion* ShardSearcher::FindMotion(const std::string& id) const {
  auto it = std::lower_bound(shard_.motions.begin(), shard_.motions.end(), id,
                             [](const EncodedMotion& m, const std::string& v) { return m.info.id < v; });
  return it != shard_.motions.end() && it->info.id == id ? &*it : nullptr;
}

absl::StatusOr<std::unique_ptr<EmbeddedIndex>> EmbeddedIndex::Load(const std::string& dir) {
  namespace fs = std::filesystem;
  const std::string manifest_path = (fs::path(dir) / kManifestFileName).string();
  absl::StatusOr<std::string> text = ReadFileToString(manifest_path, int64_t{1} << 24, "");
  if (!text.ok()) {
    return absl::NotFoundError(absl::StrCat(dir, " is not a complete index (", text.status().message(), ")"));
  }
  const nlohmann::json manifest = nlohmann::json::parse(*text, nullptr, /*allow_exceptions=*/false);
  if (manifest.is_discarded() || !manifest.contains("shards") || !manifest["shards"].is_array() ||
      !manifest.contains("library") || !manifest["library"].contains("id")) {
    return absl::DataLossError(absl::StrCat(manifest_path, ": not a motion-search index manifest"));
  }
  auto index = std::unique_ptr<EmbeddedIndex>(new EmbeddedIndex());
  absl::StatusOr<PatternLibrary> library = PatternLibrary::Load((fs::path(dir) / kLibraryFileName).string());
  if (!library.ok()) return library.status();
  if (library->id() != manifest["library"]["id"].get<std::string>()) {
    return absl::FailedPreconditionError(absl::StrCat(manifest_path, ": names library ",
                                                      manifest["library"]["id"].get<std::string>(),
                                                      " but the library file is ", library->id()));
  }
  index->library_ = std::make_unique<PatternLibrary>(*std::move(library));
  for (const nlohmann::json& s : manifest["shards"]) {
    if (!s.contains("file") || !s["file"].is_string()) return absl::DataLossError(absl::StrCat(manifest_path, ": bad shard entry"));
    const std::string path = (fs::path(dir) / s["file"].get<std::string>()).string();
    absl::StatusOr<ShardIndex> shard = LoadShard(path, index->library_->id());
    if (!shard.ok()) return shard.status();
    if (absl::Status st = CheckPatternIds(*shard, *index->library_, path); !st.ok()) return st;
    index->shards_.push_back(std::make_unique<ShardSearcher>(index->library_.get(), *std::move(shard)));
  }
  return index;
}

std::vector<SearchHit> EmbeddedIndex::Search(const EncodedQuery& query, const SearchOptions& options) const {
  std::vector<std::vector<SearchHit>> lists;
  for (const auto& shard : shards_) lists.push_back(shard->Search(query, options));
  return MergeHits(std::move(lists), options.top_n);
}

const EncodedMotion* EmbeddedIndex::FindMotion(const std::string& id) const {
  for (const auto& shard : shards_) {
    if (const EncodedMotion* m = shard->FindMotion(id)) return m;
  }
  return nullptr;
}

int EmbeddedIndex::num_motions() const {
  int n = 0;
  for (const auto& shard : shards_) n += shard->num_motions();
  return n;
}

}  // namespace motionsearch
