#include "common/search/searcher.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "common/search/match_defaults.h"
#include "common/search/query_check.h"

namespace motionsearch {
namespace {

// The frames of query positions [begin, end) of node n, or {0, 0} when the
// query's frames are unknown.
FrameRange QueryFrames(const PreparedQuery& query, int n, int begin, int end) {
  const std::vector<FrameRange>& frames = query.query_frames[n];
  if (begin >= end || end > static_cast<int>(frames.size())) return {};
  return {frames[begin].begin, frames[end - 1].end};
}

// All of the query's frames that any active node's list covers.
FrameRange WholeQueryFrames(const PreparedQuery& query) {
  FrameRange out{0, 0};
  bool any = false;
  for (int n = 0; n < kNumBodyNodes; ++n) {
    const std::vector<FrameRange>& frames = query.query_frames[n];
    if (query.active_weights[n] <= 0 || frames.empty()) continue;
    out = any ? FrameRange{std::min(out.begin, frames.front().begin), std::max(out.end, frames.back().end)}
              : FrameRange{frames.front().begin, frames.back().end};
    any = true;
  }
  return out;
}

// Where the query matched: the region of the highest active node that has
// one (whole_body first, as the ranking uses it) — in kWhole its longest
// quasi-matching run, in kSubsequence its best region; the whole take when
// nothing matched.
void SetRanges(const EncodedMotion& m, const std::array<ListScore, kNumBodyNodes>& scores,
               const PreparedQuery& query, MatchMode mode, SearchHit* hit) {
  const bool whole = mode == MatchMode::kWhole;
  for (int n = 0; n < kNumBodyNodes; ++n) {
    const ListScore& s = scores[n];
    const int begin = whole ? s.run_begin : s.region_begin, end = whole ? s.run_end : s.region_end;
    if (query.active_weights[n] <= 0 || end <= begin) continue;
    hit->frames = {m.lists[n][begin].begin, m.lists[n][end - 1].end};
    hit->query_frames = whole ? query.whole_query_frames : QueryFrames(query, n, s.query_begin, s.query_end);
    return;
  }
  hit->frames = {0, m.info.num_frames};
  hit->query_frames = query.whole_query_frames;
}

// The motion list positions [begin, end) of the entries that overlap `frames`.
std::pair<int, int> EntriesOverlapping(absl::Span<const PatternEntry> list, const FrameRange& frames) {
  int begin = 0;
  while (begin < static_cast<int>(list.size()) && list[begin].end <= frames.begin) ++begin;
  int end = begin;
  while (end < static_cast<int>(list.size()) && list[end].begin < frames.end) ++end;
  return {begin, end};
}

// kSubsequence's score of `list` outside positions [blocked.first,
// blocked.second): the better side's best region, in the whole list's positions.
ListScore ScoreOutside(absl::Span<const int32_t> list, std::pair<int, int> blocked, const QueryTable& table,
                       absl::Span<const double> rewards, absl::Span<const int> fail, float weight,
                       const MatchParams& params) {
  ListScore before = ScoreListWithTable(list.subspan(0, blocked.first), table, rewards, fail, weight, params);
  ListScore after = ScoreListWithTable(list.subspan(blocked.second), table, rewards, fail, weight, params);
  if (after.score <= before.score) return before;
  after.region_begin += blocked.second;
  after.region_end += blocked.second;
  return after;
}

}  // namespace

bool HitBefore(const SearchHit& a, const SearchHit& b) {
  if (a.score != b.score) return a.score > b.score;
  return a.motion_id < b.motion_id;
}

SearchOptions::ExcludedRegion OwnRegion(const std::string& id, const std::optional<FrameRange>& range) {
  FrameRange frames{0, std::numeric_limits<int>::max()};  // to the take's end, whatever its length
  if (range) {
    frames.begin = range->begin;
    if (range->end >= 0) frames.end = range->end;
  }
  return {id, frames};
}

void PushTopN(SearchHit hit, size_t n, std::vector<SearchHit>* heap) {
  if (heap->size() == n && !HitBefore(hit, heap->front())) return;
  heap->push_back(std::move(hit));
  std::push_heap(heap->begin(), heap->end(), HitBefore);
  if (heap->size() > n) {
    std::pop_heap(heap->begin(), heap->end(), HitBefore);
    heap->pop_back();
  }
}

void SortTopN(std::vector<SearchHit>* heap) { std::sort_heap(heap->begin(), heap->end(), HitBefore); }

std::vector<SearchHit> MergeHits(std::vector<std::vector<SearchHit>> lists, int n) {
  std::vector<SearchHit> all;
  for (std::vector<SearchHit>& l : lists) std::move(l.begin(), l.end(), std::back_inserter(all));
  const size_t keep = std::min(all.size(), static_cast<size_t>(std::max(0, n)));
  std::partial_sort(all.begin(), all.begin() + keep, all.end(), HitBefore);
  all.resize(keep);
  return all;
}

std::vector<SearchHit> MergeMirrorHits(std::vector<SearchHit> plain, std::vector<SearchHit> mirrored, int n) {
  absl::flat_hash_map<std::string, size_t> at;  // motion id -> its hit in `plain`
  for (size_t i = 0; i < plain.size(); ++i) at[plain[i].motion_id] = i;
  for (SearchHit& h : mirrored) {
    h.mirrored = true;
    const auto it = at.find(h.motion_id);
    if (it == at.end()) {
      plain.push_back(std::move(h));
    } else if (h.score > plain[it->second].score) {
      plain[it->second] = std::move(h);
    }
  }
  return MergeHits({std::move(plain)}, n);
}

namespace {

// A place in the pattern stage's ranking: a refined hit or a cut candidate.
struct PatternPlace {
  float pattern_score;
  const std::string* id;
  SearchHit* hit;  // null for a cut candidate
};

bool PatternBefore(const PatternPlace& a, const PatternPlace& b) {
  if (a.pattern_score != b.pattern_score) return a.pattern_score > b.pattern_score;
  return *a.id < *b.id;
}

// The hits among the best `keep` places of `places`, ranked, the top n of them.
std::vector<SearchHit> BestOfTopPlaces(std::vector<PatternPlace> places, size_t keep, int n) {
  keep = std::min(keep, places.size());
  std::partial_sort(places.begin(), places.begin() + keep, places.end(), PatternBefore);
  std::vector<SearchHit> hits;
  for (size_t i = 0; i < keep; ++i) {
    if (places[i].hit != nullptr) hits.push_back(std::move(*places[i].hit));
  }
  return MergeHits({std::move(hits)}, n);
}

}  // namespace

std::vector<SearchHit> MergeShardAnswers(std::vector<ShardAnswer> parts, int top_n, int candidates) {
  // Unrefined hits hold their pattern score in `score`; ranked by it, the
  // best max(top_n, candidates) of them hold the top top_n whatever the split.
  std::array<std::vector<PatternPlace>, 2> places;  // [0] the query's, [1] its mirror's
  for (ShardAnswer& part : parts) {
    for (SearchHit& h : part.hits) {
      places[h.mirrored].push_back({h.pattern_score.value_or(h.score), &h.motion_id, &h});
    }
    for (const CutCandidate& c : part.cut) places[c.mirrored].push_back({c.pattern_score, &c.motion_id, nullptr});
  }
  const size_t keep = static_cast<size_t>(std::max({0, top_n, candidates}));
  std::vector<SearchHit> plain = BestOfTopPlaces(std::move(places[0]), keep, top_n);
  if (places[1].empty()) return plain;
  return MergeMirrorHits(std::move(plain), BestOfTopPlaces(std::move(places[1]), keep, top_n), top_n);
}

ShardSearcher::ShardSearcher(const PatternLibrary* library, ShardIndex shard)
    : library_(library), shard_(std::move(shard)) {
  for (int n = 0; n < kNumBodyNodes; ++n) {
    NodeLists& l = lists_[n];
    l.offsets.reserve(shard_.motions.size() + 1);
    l.offsets.push_back(0);
    l.count_offsets.push_back(0);
    std::vector<int32_t> sorted;
    for (const EncodedMotion& m : shard_.motions) {
      sorted.clear();
      for (const PatternEntry& e : m.lists[n]) {
        l.patterns.push_back(e.pattern);
        sorted.push_back(e.pattern);
      }
      l.offsets.push_back(static_cast<uint32_t>(l.patterns.size()));
      std::sort(sorted.begin(), sorted.end());
      for (size_t i = 0; i < sorted.size(); ++i) {
        if (i > 0 && sorted[i] == sorted[i - 1]) {
          ++l.counts.back();
        } else {
          l.distinct.push_back(sorted[i]);
          l.counts.push_back(1);
        }
      }
      l.count_offsets.push_back(static_cast<uint32_t>(l.distinct.size()));
    }
  }
}

namespace {

std::vector<double> WholeEntryGains(const QueryTable& table, float weight, float max_tolerance) {
  // The least dissimilarity of every pattern to any query position, row by row.
  std::vector<float> least(table.row(0), table.row(0) + table.num_patterns);
  for (int j = 1; j < table.query_length; ++j) {
    const float* row = table.row(j);
    for (int p = 0; p < table.num_patterns; ++p) least[p] = std::min(least[p], row[p]);
  }
  std::vector<double> gains(table.num_patterns);
  for (int p = 0; p < table.num_patterns; ++p) {
    gains[p] = least[p] <= max_tolerance ? weight : -static_cast<double>(table.at(p, 0));
  }
  return gains;
}

// kWhole: the most one motion entry of each pattern can add to Algorithm 2's sum:
// `weight` if the pattern quasi-matches some query position (a matching
// step adds at most the weight, failing steps subtract). If it matches
// none, every step at that entry fails and the failure chain ends with
// query position 0, so the entry adds at most -d(pattern, query[0]).
//
// In kSubsequence a region's sum is at most its entries' positive gains,
// and an entry gains only by a rewarded match at a query position j its
// pattern quasi-matches, which gains rewards[j] (1, or the salience of
// q[j]) less any failed steps; so the gain is the largest rewards[j] over
// the positions the pattern quasi-matches, 0 if it matches none.
std::vector<double> EntryGains(const QueryTable& table, absl::Span<const double> rewards, float weight,
                               const MatchParams& params) {
  if (table.query_length == 0) return {};
  if (params.mode == MatchMode::kWhole) return WholeEntryGains(table, weight, params.max_tolerance);
  std::vector<double> gains(table.num_patterns, 0.0);
  for (int j = 0; j < table.query_length; ++j) {
    const float* row = table.row(j);
    for (int p = 0; p < table.num_patterns; ++p) {
      if (row[p] <= params.max_tolerance) gains[p] = std::max(gains[p], rewards[j]);
    }
  }
  return gains;
}

}  // namespace

PreparedQuery PrepareQuery(const PatternLibrary& library, const EncodedQuery& query, const SearchOptions& options) {
  PreparedQuery out;
  for (int n = 0; n < kNumBodyNodes; ++n) {
    const DissimilarityMap map{library.DissimilarityRow(NodeAt(n), 0), library.num_patterns(NodeAt(n))};
    out.fail[n] = QuasiFailure(query.lists[n], map, options.match.max_tolerance);
    out.query_frames[n] = query.frames[n];
    if (options.weights[n] <= 0) continue;
    const bool subsequence = options.match.mode == MatchMode::kSubsequence;
    out.active_weights[n] = subsequence && query.lists[n].empty() ? 0.0f : options.weights[n];
    out.tables[n] = MakeQueryTable(query.lists[n], map);
    out.rewards[n] = QueryRewards(query.lists[n], library.Salience(NodeAt(n)), options.match);
    out.entry_gains[n] = EntryGains(out.tables[n], out.rewards[n], options.weights[n], options.match);
  }
  out.refine = PrepareRefineQuery(library, query, options.weights);
  out.whole_query_frames = WholeQueryFrames(out);
  if (options.mirrored_query != nullptr) {
    SearchOptions alone = options;
    alone.mirrored_query = nullptr;
    out.mirrored = std::make_shared<const PreparedQuery>(PrepareQuery(library, *options.mirrored_query, alone));
  }
  return out;
}

namespace {

// The propagated node scores of a motion whose nodes score `own`.
std::array<float, kNumBodyNodes> NodeScores(const std::array<float, kNumBodyNodes>& own, const PreparedQuery& query,
                                            const SearchOptions& options) {
  if (options.match.mode == MatchMode::kWhole) return Propagate(own, options.match.alpha);
  return PropagateSimilarity(own, query.active_weights, options.match.alpha);
}

float WholeBodyScore(const std::array<float, kNumBodyNodes>& own, const PreparedQuery& query,
                     const SearchOptions& options) {
  return NodeScores(own, query, options)[NodeIndex(BodyNode::kWholeBody)];
}

}  // namespace

std::vector<float> ShardSearcher::ScoreBounds(const PreparedQuery& query, const SearchOptions& options) const {
  const size_t num_motions = shard_.motions.size();
  // Propagation is monotone in every node's score only for alpha in [0, 1];
  // outside, no bound: every motion is scored.
  if (!(options.match.alpha >= 0 && options.match.alpha <= 1)) {
    return std::vector<float>(num_motions, std::numeric_limits<float>::infinity());
  }
  std::vector<std::array<float, kNumBodyNodes>> own(num_motions);  // zero: inactive nodes score 0
  for (int n = 0; n < kNumBodyNodes; ++n) {
    const std::vector<double>& gains = query.entry_gains[n];
    if (gains.empty()) continue;  // switched off, or an empty query list: the node scores 0
    // The exact score sums the same terms in another order; the margin (far
    // above double rounding, far below any score gap that matters) keeps the
    // bound above it. The cast to float is monotone, and so is propagation
    // (below), so the float bound stays above the float score.
    const double margin = 1e-9 * std::max(1.0f, options.weights[n]);
    const bool whole = options.match.mode == MatchMode::kWhole;
    // kSubsequence: a region sums to at most its entries' largest gains
    // (EntryGains), and the similarity divides that by the query's self-gain.
    const double self_gain = SelfGain(query.rewards[n], options.match);
    const NodeLists& l = lists_[n];
    for (size_t m = 0; m < num_motions; ++m) {
      const uint32_t length = l.offsets[m + 1] - l.offsets[m];
      if (length == 0) continue;
      double sum = 0;
      for (uint32_t c = l.count_offsets[m]; c < l.count_offsets[m + 1]; ++c) sum += gains[l.distinct[c]] * l.counts[c];
      own[m][n] = whole ? static_cast<float>(sum / length + margin)
                        : static_cast<float>(std::min(1.0, sum / self_gain + margin));
    }
  }
  std::vector<float> bounds(num_motions);
  for (size_t m = 0; m < num_motions; ++m) bounds[m] = WholeBodyScore(own[m], query, options);
  return bounds;
}

SearchHit ShardSearcher::Score(size_t m, const PreparedQuery& query, const SearchOptions& options,
                                const FrameRange* excluded) const {
  const EncodedMotion& motion = shard_.motions[m];
  std::array<ListScore, kNumBodyNodes> scores;
  std::array<float, kNumBodyNodes> own;
  for (int n = 0; n < kNumBodyNodes; ++n) {
    const NodeLists& l = lists_[n];
    const absl::Span<const int32_t> list(l.patterns.data() + l.offsets[m], l.offsets[m + 1] - l.offsets[m]);
    if (options.weights[n] <= 0) {
      scores[n] = ListScore{};
    } else if (excluded != nullptr) {
      scores[n] = ScoreOutside(list, EntriesOverlapping(motion.lists[n], *excluded), query.tables[n],
                               query.rewards[n], query.fail[n], options.weights[n], options.match);
    } else {
      scores[n] = ScoreListWithTable(list, query.tables[n], query.rewards[n], query.fail[n], options.weights[n],
                                     options.match);
    }
    own[n] = scores[n].score;
  }
  SearchHit hit;
  hit.motion_id = motion.info.id;
  hit.source_path = motion.info.source_path;
  hit.node_scores = NodeScores(own, query, options);
  hit.score = hit.node_scores[NodeIndex(BodyNode::kWholeBody)];
  SetRanges(motion, scores, query, options.match.mode, &hit);
  hit.shard = shard_.shard;
  return hit;
}

std::vector<SearchHit> ShardSearcher::Search(const EncodedQuery& query, const SearchOptions& options) const {
  return Search(PrepareQuery(*library_, query, options), options);
}

std::vector<SearchHit> ShardSearcher::Search(const PreparedQuery& query, const SearchOptions& options) const {
  return MergeShardAnswers({SearchPart(query, options)}, options.top_n);
}

ShardAnswer ShardSearcher::SearchPart(const EncodedQuery& query, const SearchOptions& options) const {
  return SearchPart(PrepareQuery(*library_, query, options), options);
}

ShardAnswer ShardSearcher::SearchPart(const PreparedQuery& query, const SearchOptions& options) const {
  const bool refine = ShouldRefine(query.refine, options);
  const bool refine_mirror = query.mirrored != nullptr && ShouldRefine(query.mirrored->refine, options);
  ShardAnswer out;
  if (!refine && !refine_mirror) {
    // The pattern stage alone: each of the two lists is that query's own top
    // N; a take in the top N of the better-of-two is in the top N of the
    // query that gave its better hit, so merging the two here loses nothing.
    out.hits = SearchOne(query, options);
    if (query.mirrored != nullptr) {
      out.hits = MergeMirrorHits(std::move(out.hits), SearchOne(*query.mirrored, options), options.top_n);
    }
    return out;
  }
  // Refined: the query's and its mirror's candidates apart, for the merge
  // to choose each set over every shard before it pairs them per take.
  const auto add = [&](const PreparedQuery& one, bool mirrored) {
    std::vector<SearchHit> hits;
    if (ShouldRefine(one.refine, options)) {
      // The pattern stage's best candidates, then aligned frame by frame.
      SearchOptions candidates = options;
      candidates.top_n = RefineCandidateCount(options.top_n);
      std::vector<SearchHit> best = SearchOne(one, candidates);
      for (SearchHit& h : best) h.mirrored = mirrored;
      ShardAnswer refined =
          RefineCandidates(one.refine, std::move(best), options, [this](const std::string& id) { return FindMotion(id); });
      hits = std::move(refined.hits);
      std::move(refined.cut.begin(), refined.cut.end(), std::back_inserter(out.cut));
    } else {
      hits = SearchOne(one, options);
      for (SearchHit& h : hits) h.mirrored = mirrored;
    }
    std::move(hits.begin(), hits.end(), std::back_inserter(out.hits));
  };
  add(query, false);
  if (query.mirrored != nullptr) add(*query.mirrored, true);
  return out;
}

// The pattern stage (options.refine is SearchPart's business).
std::vector<SearchHit> ShardSearcher::SearchOne(const PreparedQuery& query, const SearchOptions& options) const {
  if (options.top_n <= 0) return {};
  const size_t top_n = static_cast<size_t>(options.top_n);
  // Excluded regions, by motion: in kWhole a hit is the whole take, so a
  // take with an excluded region is left out, as an excluded id is.
  const bool whole = options.match.mode == MatchMode::kWhole;
  absl::flat_hash_map<uint32_t, FrameRange> excluded;
  for (const SearchOptions::ExcludedRegion& r : options.exclude_regions) {
    if (const EncodedMotion* motion = FindMotion(r.motion_id)) {
      excluded[static_cast<uint32_t>(motion - shard_.motions.data())] = r.frames;
    }
  }
  std::vector<uint32_t> order;
  order.reserve(shard_.motions.size());
  for (size_t m = 0; m < shard_.motions.size(); ++m) {
    const std::string& id = shard_.motions[m].info.id;
    if (!options.filter.empty() && !options.filter.Matches(shard_.motions[m].info)) continue;
    if (const auto r = excluded.find(m); r != excluded.end()) {
      // Left out whole when its region covers the take, or a hit is the take.
      if (whole || (r->second.begin <= 0 && r->second.end >= shard_.motions[m].info.num_frames)) continue;
    }
    if (std::find(options.exclude_ids.begin(), options.exclude_ids.end(), id) == options.exclude_ids.end()) {
      order.push_back(static_cast<uint32_t>(m));
    }
  }
  // Score the motions in the order of their bounds, best first, and stop at
  // the first whose bound is below the N-th best exact score: neither it nor
  // any after it can enter the top N (not even on a tie, which the id breaks).
  // When every motion makes the top N (a whole ranking), bounds cannot prune.
  std::vector<float> bounds;
  if (order.size() > top_n) {
    bounds = ScoreBounds(query, options);
    std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return bounds[a] > bounds[b]; });
  }
  // A heap whose front is the worst of the best N so far.
  std::vector<SearchHit> best;
  best.reserve(std::min(top_n, order.size()) + 1);
  for (uint32_t m : order) {
    if (options.stop.ShouldStop()) break;  // the caller answers the token's status, not these hits
    if (!bounds.empty() && best.size() == top_n && bounds[m] < best.front().score) break;
    const auto region = excluded.find(m);
    PushTopN(Score(m, query, options, region == excluded.end() ? nullptr : &region->second), top_n, &best);
  }
  SortTopN(&best);
  return best;
}

int ShardSearcher::num_matching(const MotionFilter& filter) const {
  if (filter.empty()) return num_motions();
  return static_cast<int>(std::count_if(shard_.motions.begin(), shard_.motions.end(),
                                        [&](const EncodedMotion& m) { return filter.Matches(m.info); }));
}

const EncodedMotion* ShardSearcher::FindMotion(const std::string& id) const {
  auto it = std::lower_bound(shard_.motions.begin(), shard_.motions.end(), id,
                             [](const EncodedMotion& m, const std::string& v) { return m.info.id < v; });
  return it != shard_.motions.end() && it->info.id == id ? &*it : nullptr;
}

absl::StatusOr<std::unique_ptr<EmbeddedIndex>> EmbeddedIndex::Load(const std::string& dir,
                                                                   std::optional<int> only_shard) {
  LoadOptions load;
  load.only_shard = only_shard;
  absl::StatusOr<LoadedGeneration> loaded = LoadNewestGeneration(dir, load);
  if (!loaded.ok()) return loaded.status();
  return FromGeneration(dir, *std::move(loaded));
}

absl::StatusOr<std::unique_ptr<EmbeddedIndex>> EmbeddedIndex::FromGeneration(const std::string& dir,
                                                                             LoadedGeneration loaded) {
  absl::StatusOr<MatchParams> defaults = ReadMatchDefaults(dir);
  if (!defaults.ok()) return defaults.status();
  auto index = std::unique_ptr<EmbeddedIndex>(new EmbeddedIndex());
  index->match_defaults_ = *defaults;
  index->library_ = std::move(loaded.library);
  index->manifest_ = std::move(loaded.manifest);
  for (ShardIndex& shard : loaded.shards) {
    index->shards_.push_back(std::make_unique<ShardSearcher>(index->library_.get(), std::move(shard)));
  }
  return index;
}

std::vector<SearchHit> EmbeddedIndex::Search(const EncodedQuery& query, const SearchOptions& options) const {
  const PreparedQuery prepared = PrepareQuery(*library_, query, options);
  std::vector<ShardAnswer> parts;
  for (const auto& shard : shards_) parts.push_back(shard->SearchPart(prepared, options));
  return MergeShardAnswers(std::move(parts), options.top_n);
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
