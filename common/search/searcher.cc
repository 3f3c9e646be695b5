#include "common/search/searcher.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <filesystem>
#include <limits>
#include <numeric>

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
    int32_t num_patterns = library_ != nullptr ? library_->num_patterns(NodeAt(n)) : 0;
    for (const EncodedMotion& m : shard_.motions) {
      for (const PatternEntry& e : m.lists[n]) {
        l.patterns.push_back(e.pattern);
        num_patterns = std::max(num_patterns, e.pattern + 1);
      }
      l.offsets.push_back(static_cast<uint32_t>(l.patterns.size()));
    }
    // The posting lists, by counting: how many motions hold each pattern,
    // then each motion's distinct patterns with their counts, motion by
    // motion, so every list comes out by motion.
    std::vector<uint32_t> holders(static_cast<size_t>(std::max(num_patterns, 0)) + 1, 0);
    std::vector<int32_t> sorted;
    auto for_each_distinct = [&](size_t m, auto&& visit) {
      sorted.assign(l.patterns.begin() + l.offsets[m], l.patterns.begin() + l.offsets[m + 1]);
      std::sort(sorted.begin(), sorted.end());
      for (size_t i = 0; i < sorted.size();) {
        size_t j = i + 1;
        while (j < sorted.size() && sorted[j] == sorted[i]) ++j;
        if (sorted[i] >= 0) visit(sorted[i], static_cast<uint32_t>(j - i));
        i = j;
      }
    };
    for (size_t m = 0; m < shard_.motions.size(); ++m) {
      for_each_distinct(m, [&](int32_t p, uint32_t) { ++holders[p + 1]; });
    }
    for (size_t p = 1; p < holders.size(); ++p) holders[p] += holders[p - 1];
    l.posting_offsets = holders;
    l.posting_motions.resize(holders.back());
    l.posting_counts.resize(holders.back());
    for (size_t m = 0; m < shard_.motions.size(); ++m) {
      for_each_distinct(m, [&](int32_t p, uint32_t count) {
        const uint32_t at = holders[p]++;
        l.posting_motions[at] = static_cast<uint32_t>(m);
        l.posting_counts[at] = count;
      });
    }
    // The positional posting lists, by counting too: each pattern's entries
    // in the order of `patterns`, so every list comes out ascending.
    std::vector<uint32_t> starts(holders.size(), 0);
    for (int32_t p : l.patterns) {
      if (p >= 0) ++starts[p + 1];
    }
    for (size_t p = 1; p < starts.size(); ++p) starts[p] += starts[p - 1];
    l.entry_offsets = starts;
    l.entries.resize(starts.back());
    for (size_t e = 0; e < l.patterns.size(); ++e) {
      if (l.patterns[e] >= 0) l.entries[starts[l.patterns[e]]++] = static_cast<uint32_t>(e);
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
    const double reward = rewards[j];
    // Without a branch (which patterns match is unpredictable): a pattern
    // that does not match takes the max with 0, and gains are never below 0.
    for (int p = 0; p < table.num_patterns; ++p) {
      gains[p] = std::max(gains[p], row[p] <= params.max_tolerance ? reward : 0.0);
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

}  // namespace

// What one node's bound needs of a query, built once per search. A motion
// entry of pattern p adds at most gains[p] (EntryGains) to the node's sum:
// the loose bound, summed over posting lists. Tighter (TightSum, TightenAll): an
// entry earns a reward only at the end of a run of `needed` consecutive
// quasi-matches, and a run matches consecutive query positions (j, j + 1,
// ..., and after the last position on from the whole query's border
// fail[|q|], as the scan goes on). So an entry earns at most the largest
// reward among the query positions at which some run of `needed` can end
// there; an entry that matches but earns nothing adds at most 0 (a match
// without reward adds 0, a failed step subtracts); one whose pattern matches
// no query position adds at most its gain (0 in kSubsequence, -d(p, q[0])
// in kWhole).
// The most 64-bit words a node's run sets may take (MinConNum times the
// query's length in words) for the tight bound to be worth its scan.
constexpr int64_t kMaxRunSetWords = 256;

struct ShardSearcher::NodeBoundTerms {
  bool active = false;  // the node scores something for this query
  bool whole = false;   // kWhole (else kSubsequence)
  int needed = 0;       // the run a match needs before it earns
  double margin = 0;
  double self_gain = 1;
  const std::vector<double>* gains = nullptr;
  const std::vector<double>* rewards = nullptr;
  int query_length = 0;
  int border = 0;  // fail[|q|]: where a run goes on after the last position
  // Whether TightSum runs on this node: not in kWhole (see PatternStage),
  // and not when its sets are so large (a long query and a long MinConNum)
  // that a scan would cost more than scoring the list.
  bool tightens = false;
  // The query positions each pattern quasi-matches, as `words` 64-bit words
  // from bits[slot[p] * words]; slot[p] < 0 when it matches none.
  int words = 0;
  std::vector<int32_t> slot;
  std::vector<uint64_t> bits;
  // The node bound of a motion whose list of `length` entries sums at most `sum`.
  float Bound(double sum, uint32_t length) const {
    if (length == 0) return 0;
    // kSubsequence: gains are >= 0, and a node none of whose entries can
    // gain anything scores exactly 0.
    if (!whole && sum <= 0) return 0;
    return whole ? static_cast<float>(sum / length + margin) : static_cast<float>(std::min(1.0, sum / self_gain + margin));
  }

  // Fills slot and bits: which query positions of node n each pattern
  // quasi-matches. Only patterns that match some position get a slot: in
  // kWhole those that gain the weight (> 0); in kSubsequence those with a
  // positive gain and, when some position rewards nothing (a salience of 0),
  // those its row says match there.
  void FillMatches(const QueryTable& table, float max_tolerance) {
    words = (query_length + 63) / 64;
    slot.assign(gains->size(), -1);
    bool zero_rewards = false;
    for (int j = 0; j < query_length && !whole; ++j) zero_rewards |= !((*rewards)[j] > 0);
    int32_t next = 0;
    for (size_t p = 0; p < gains->size(); ++p) {
      bool matches = (*gains)[p] > 0;
      for (int j = 0; j < query_length && zero_rewards && !matches; ++j) {
        matches = !((*rewards)[j] > 0) && table.at(static_cast<int>(p), j) <= max_tolerance;
      }
      if (matches) slot[p] = next++;
    }
    bits.assign(static_cast<size_t>(next) * words, 0);
    for (size_t p = 0; p < gains->size(); ++p) {
      if (slot[p] < 0) continue;
      uint64_t* row = &bits[static_cast<size_t>(slot[p]) * words];
      for (int j = 0; j < query_length; ++j) {
        if (table.at(static_cast<int>(p), j) <= max_tolerance) row[j / 64] |= uint64_t{1} << (j % 64);
      }
    }
  }

  // What a list of these patterns sums to at most (see above), by a scan
  // that keeps, for r = 1 .. needed, the query positions at which a run of
  // at least r matches can end at the current entry (r = needed: at least
  // needed). Sets past `chain`, the longest r whose set is not empty, are
  // empty and neither kept nor read, so an entry outside any run costs one
  // lookup.
  double TightSum(absl::Span<const int32_t> list, std::vector<uint64_t>* scratch) const;
};

namespace {

// The run sets of the batch tight pass (ShardSearcher::NodeTightSums) for a
// query of at most 64 positions, the usual case: the sets of
// NodeBoundTerms::TightSum (for r = 1 .. needed, the query positions at
// which a run of at least r matches can end at the current entry), one word
// each, updated in place in an array on the stack: no copies, no loops over
// words. Each step is ManyWordRuns' for one word, so what an entry earns is
// the same bit for bit.
class OneWordRuns {
 public:
  OneWordRuns(const uint64_t* bits, int needed, int query_length, int border, const double* rewards)
      : bits_(bits),
        needed_(needed),
        last_(query_length - 1),
        mask_(query_length == 64 ? ~uint64_t{0} : (uint64_t{1} << query_length) - 1),
        border_bit_(uint64_t{1} << border),
        rewards_(rewards) {
    std::fill(sets_, sets_ + needed_ + 1, uint64_t{0});  // only [1, chain + 1] are read, but none unset
  }
  // An entry whose pattern has match slot `slot`, right after the last
  // (`continues`) or after entries whose patterns match no query position,
  // which end every run: the largest reward at a position where a run of
  // `needed` can end there, or -1 where none can.
  double Match(int32_t slot, bool continues) {
    if (!continues) chain_ = 0;
    const uint64_t match = bits_[slot];
    uint64_t prev = sets_[1];  // r - 1's set one entry before, for r = 2
    sets_[1] = match;
    const int reach = std::min(chain_ + 1, needed_);
    int longest = 1;
    for (int r = 2; r <= reach; ++r) {
      const uint64_t next_prev = sets_[r];
      const uint64_t carried = ((prev >> last_) & 1) != 0 ? border_bit_ : 0;
      const uint64_t out = (((prev << 1) & mask_) | carried) & match;
      sets_[r] = out;
      if (out == 0) break;
      longest = r;
      prev = next_prev;
    }
    chain_ = longest;
    if (longest < needed_) return -1;
    double most = 0;
    for (uint64_t b = sets_[needed_]; b != 0; b &= b - 1) most = std::max(most, rewards_[std::countr_zero(b)]);
    return most;
  }

 private:
  const uint64_t* bits_;
  int needed_;
  int last_;
  uint64_t mask_;
  uint64_t border_bit_;
  const double* rewards_;
  int chain_ = 0;
  uint64_t sets_[kMaxRunSetWords + 1];
};

// The same for a query of any length, word by word, with two arrays of sets
// (this entry's and the one before's) in `scratch`: the steps of TightSum,
// and of the batch pass for a query longer than 64 positions.
class ManyWordRuns {
 public:
  ManyWordRuns(const uint64_t* bits, int words, int needed, int query_length, int border, const double* rewards,
               std::vector<uint64_t>* scratch)
      : bits_(bits),
        w_(static_cast<size_t>(words)),
        needed_(needed),
        last_(query_length - 1),
        border_(border),
        last_word_mask_(query_length % 64 == 0 ? ~uint64_t{0} : (uint64_t{1} << (query_length % 64)) - 1),
        rewards_(rewards) {
    const size_t stride = static_cast<size_t>(needed + 1) * w_;
    if (scratch->size() < 2 * stride) scratch->resize(2 * stride);
    now_ = scratch->data();
    before_ = now_ + stride;
  }
  double Match(int32_t slot, bool continues) {
    if (!continues) chain_ = 0;
    std::swap(now_, before_);
    const uint64_t* match = bits_ + static_cast<size_t>(slot) * w_;
    std::copy(match, match + w_, now_ + w_);  // r = 1: wherever the pattern matches
    const int reach = std::min(chain_ + 1, needed_);
    int longest = 1;
    for (int r = 2; r <= reach; ++r) {
      const uint64_t* prev = before_ + (r - 1) * w_;
      uint64_t* out = now_ + r * w_;
      uint64_t carry = 0, any = 0;
      for (size_t k = 0; k < w_; ++k) {
        out[k] = (prev[k] << 1) | carry;
        carry = prev[k] >> 63;
      }
      out[w_ - 1] &= last_word_mask_;
      if ((prev[last_ / 64] >> (last_ % 64)) & 1) out[border_ / 64] |= uint64_t{1} << (border_ % 64);
      for (size_t k = 0; k < w_; ++k) any |= out[k] &= match[k];
      if (any == 0) break;
      longest = r;
    }
    chain_ = longest;
    if (longest < needed_) return -1;
    const uint64_t* earning = now_ + needed_ * w_;
    double most = 0;
    for (size_t k = 0; k < w_; ++k) {
      for (uint64_t b = earning[k]; b != 0; b &= b - 1) most = std::max(most, rewards_[k * 64 + std::countr_zero(b)]);
    }
    return most;
  }

 private:
  const uint64_t* bits_;
  size_t w_;
  int needed_;
  int last_;
  int border_;
  uint64_t last_word_mask_;
  const double* rewards_;
  int chain_ = 0;
  uint64_t* now_;
  uint64_t* before_;
};

}  // namespace

// The reference scan, one list at a time (the tests hold the batch pass to
// it): each entry's step is ManyWordRuns', an entry whose pattern matches no
// query position adds its gain and ends every run.
double ShardSearcher::NodeBoundTerms::TightSum(absl::Span<const int32_t> list, std::vector<uint64_t>* scratch) const {
  ManyWordRuns runs(bits.data(), words, needed, query_length, border, rewards->data(), scratch);
  double sum = 0;
  bool continues = false;
  for (int32_t p : list) {
    if (slot[p] < 0) {
      continues = false;
      sum += (*gains)[p];
      continue;
    }
    const double most = runs.Match(slot[p], continues);
    continues = true;
    if (most < 0) continue;  // matches, earns nothing: at most 0
    sum += whole ? (*gains)[p] : most;  // kWhole: the weight
  }
  return sum;
}

namespace {

// The tight sums of the motions of one node (ShardSearcher::NodeTightSums)
// that hold a marked entry: `marks` has a bit per entry of the node's lists,
// set where the entry's pattern has a match slot, and `slots` those slots,
// one per marked entry in entry order. The marked entries are visited in
// order, a run broken wherever an entry is not marked (its pattern matches
// no query position, gains 0 and ends every run in TightSum) and at every
// motion's start: the same terms added in the same order as TightSum over
// each motion's list, so the same sums bit for bit. Appends (motion, sum),
// motions ascending.
template <class Runs>
void SumMarked(absl::Span<const uint64_t> marks, absl::Span<const int32_t> slots, absl::Span<const uint32_t> offsets,
               Runs& runs, std::vector<std::pair<uint32_t, double>>* sums) {
  const uint32_t* ends = offsets.data() + 1;             // motion m's list ends at ends[m]
  uint32_t m = 0;                                        // the motion whose list holds entry e
  bool open = false;                                     // whether motion m holds a marked entry
  uint64_t next = std::numeric_limits<uint64_t>::max();  // the entry that goes on with the runs
  double sum = 0;
  const int32_t* slot = slots.data();
  for (size_t k = 0; k < marks.size(); ++k) {
    for (uint64_t b = marks[k]; b != 0; b &= b - 1) {
      const uint32_t e = static_cast<uint32_t>(k * 64 + std::countr_zero(b));
      if (e >= ends[m]) {
        if (open) sums->push_back({m, sum});
        open = false;
        sum = 0;
        while (e >= ends[m]) ++m;
        next = std::numeric_limits<uint64_t>::max();  // a run never goes on into the next motion's list
      }
      open = true;
      const double most = runs.Match(*slot++, e == next);
      if (most >= 0) sum += most;
      next = uint64_t{e} + 1;
    }
  }
  if (open) sums->push_back({m, sum});
}

}  // namespace

std::vector<std::array<float, kNumBodyNodes>> ShardSearcher::ScoreBounds(
    const std::array<NodeBoundTerms, kNumBodyNodes>& terms, std::vector<uint8_t>* touched, bool skip_tightening) const {
  const size_t num_motions = shard_.motions.size();
  std::vector<std::array<float, kNumBodyNodes>> bounds(num_motions);  // zero: nodes no list touched score at most 0
  touched->assign(num_motions, 0);
  std::vector<double> sums(num_motions, 0.0);
  std::vector<uint32_t> on_node;  // the motions this node's lists touched
  std::vector<uint8_t> seen(num_motions, 0);
  for (int n = 0; n < kNumBodyNodes; ++n) {
    const NodeBoundTerms& t = terms[n];
    if (!t.active) continue;  // switched off, or an empty query list: the node scores 0
    if (skip_tightening && t.tightens) continue;  // TightenAll's
    const std::vector<double>& gains = *t.gains;
    const NodeLists& l = lists_[n];
    const size_t num_patterns = std::min(gains.size(), l.posting_offsets.size() - 1);
    // A pattern that gains 0 adds nothing: in kSubsequence every pattern
    // that quasi-matches no query position, most of the library. When the
    // lists left touch most motions anyway (kWhole: every pattern gains or
    // loses), keeping track of which they touch costs more than it saves.
    size_t postings = 0;
    for (size_t p = 0; p < num_patterns; ++p) {
      if (gains[p] != 0) postings += l.posting_offsets[p + 1] - l.posting_offsets[p];
    }
    const bool dense = postings >= num_motions;
    // Pattern by pattern in ascending order, so each motion's sum adds the
    // same terms in the same order as a loop over its own distinct patterns.
    for (size_t p = 0; p < num_patterns; ++p) {
      const double gain = gains[p];
      if (gain == 0) continue;
      const uint32_t* motions = l.posting_motions.data();
      const uint32_t* counts = l.posting_counts.data();
      for (uint32_t k = l.posting_offsets[p]; k < l.posting_offsets[p + 1]; ++k) {
        const uint32_t m = motions[k];
        if (!dense && !seen[m]) {
          seen[m] = 1;
          on_node.push_back(m);
        }
        sums[m] += gain * counts[k];
      }
    }
    auto finish = [&](uint32_t m) {
      const uint32_t length = l.offsets[m + 1] - l.offsets[m];
      if (length == 0) return;
      bounds[m][n] = t.Bound(sums[m], length);
      (*touched)[m] |= bounds[m][n] != 0;
      sums[m] = 0;
      seen[m] = 0;
    };
    if (dense) {
      for (uint32_t m = 0; m < num_motions; ++m) finish(m);
    } else {
      for (uint32_t m : on_node) finish(m);
    }
    on_node.clear();
  }
  return bounds;
}

namespace {

// std::popcount, which without a popcount instruction in the target
// (x86-64's baseline has none) is a call into the compiler's runtime.
inline uint32_t CountBits(uint64_t x) {
#if defined(__POPCNT__) || !defined(__x86_64__)
  return static_cast<uint32_t>(std::popcount(x));
#else
  x = x - ((x >> 1) & 0x5555555555555555ULL);
  x = (x & 0x3333333333333333ULL) + ((x >> 2) & 0x3333333333333333ULL);
  x = (x + (x >> 4)) & 0x0F0F0F0F0F0F0F0FULL;
  return static_cast<uint32_t>((x * 0x0101010101010101ULL) >> 56);
#endif
}

}  // namespace

struct ShardSearcher::TightScratch {
  std::vector<uint64_t> marks;   // a bit per entry of the node's lists
  std::vector<uint32_t> before;  // per word of marks, how many bits the words before it hold
  std::vector<int32_t> slots;    // per marked entry, in entry order, its pattern's slot
  std::vector<uint64_t> runs;    // ManyWordRuns' sets
};

void ShardSearcher::NodeTightSums(int n, const NodeBoundTerms& t, TightScratch* scratch,
                                  std::vector<std::pair<uint32_t, double>>* sums) const {
  const NodeLists& l = lists_[n];
  sums->clear();
  // Mark the entries whose pattern has a slot, from those patterns'
  // positional lists; then, from the same lists, put each one's slot at its
  // rank among the marked entries, so that the pass in entry order reads the
  // slots in order and never the node's whole list of patterns: what this
  // costs is the matching entries and a word per 64 entries.
  std::vector<uint64_t>& marks = scratch->marks;
  marks.assign((l.patterns.size() + 63) / 64, 0);
  const size_t num_patterns = std::min(t.slot.size(), l.entry_offsets.size() - 1);
  for (size_t p = 0; p < num_patterns; ++p) {
    if (t.slot[p] < 0) continue;
    for (uint32_t k = l.entry_offsets[p]; k < l.entry_offsets[p + 1]; ++k) {
      const uint32_t e = l.entries[k];
      marks[e / 64] |= uint64_t{1} << (e % 64);
    }
  }
  std::vector<uint32_t>& before = scratch->before;
  before.resize(marks.size());
  uint32_t marked = 0;
  for (size_t k = 0; k < marks.size(); ++k) {
    before[k] = marked;
    marked += CountBits(marks[k]);
  }
  std::vector<int32_t>& slots = scratch->slots;
  slots.resize(marked);
  for (size_t p = 0; p < num_patterns; ++p) {
    const int32_t s = t.slot[p];
    if (s < 0) continue;
    for (uint32_t k = l.entry_offsets[p]; k < l.entry_offsets[p + 1]; ++k) {
      const uint32_t e = l.entries[k];
      const uint64_t lower = marks[e / 64] & ((uint64_t{1} << (e % 64)) - 1);
      slots[before[e / 64] + CountBits(lower)] = s;
    }
  }
  if (t.words == 1) {
    OneWordRuns runs(t.bits.data(), t.needed, t.query_length, t.border, t.rewards->data());
    SumMarked(marks, slots, l.offsets, runs, sums);
  } else {
    ManyWordRuns runs(t.bits.data(), t.words, t.needed, t.query_length, t.border, t.rewards->data(), &scratch->runs);
    SumMarked(marks, slots, l.offsets, runs, sums);
  }
}

void ShardSearcher::TightenAll(const std::array<NodeBoundTerms, kNumBodyNodes>& terms,
                               std::vector<std::array<float, kNumBodyNodes>>* bounds,
                               std::vector<uint8_t>* touched) const {
  TightScratch scratch;
  std::vector<std::pair<uint32_t, double>> sums;
  for (int n = 0; n < kNumBodyNodes; ++n) {
    const NodeBoundTerms& t = terms[n];
    if (!t.active || !t.tightens) continue;
    NodeTightSums(n, t, &scratch, &sums);
    // The motions left out hold no marked entry: their sum is 0, and so is
    // their bound, as ScoreBounds left it.
    const NodeLists& l = lists_[n];
    for (const auto& [m, sum] : sums) {
      const float bound = t.Bound(sum, l.offsets[m + 1] - l.offsets[m]);
      (*bounds)[m][n] = bound;
      (*touched)[m] |= bound != 0;
    }
  }
}

SearchHit ShardSearcher::Score(size_t m, const PreparedQuery& query, const SearchOptions& options,
                                const FrameRange* excluded) const {
  num_scored_.fetch_add(1, std::memory_order_relaxed);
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
    out.hits = PatternStage(query, options);
    if (query.mirrored != nullptr) {
      out.hits = MergeMirrorHits(std::move(out.hits), PatternStage(*query.mirrored, options), options.top_n);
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
      std::vector<SearchHit> best = PatternStage(one, candidates);
      for (SearchHit& h : best) h.mirrored = mirrored;
      ShardAnswer refined =
          RefineCandidates(one.refine, std::move(best), options, [this](const std::string& id) { return FindMotion(id); });
      hits = std::move(refined.hits);
      std::move(refined.cut.begin(), refined.cut.end(), std::back_inserter(out.cut));
    } else {
      hits = PatternStage(one, options);
      for (SearchHit& h : hits) h.mirrored = mirrored;
    }
    std::move(hits.begin(), hits.end(), std::back_inserter(out.hits));
  };
  add(query, false);
  if (query.mirrored != nullptr) add(*query.mirrored, true);
  return out;
}

namespace {

// WholeBodyScore for the many bounds of one query: the same float
// operations in the same order as Propagate and PropagateSimilarity
// (scoring.cc), so the same results bit for bit and the same monotonicity,
// with the hierarchy's order and the perfect match's propagation looked up
// once instead of per motion.
class WholeBodyPropagation {
 public:
  WholeBodyPropagation(const PreparedQuery& query, const SearchOptions& options)
      : subsequence_(options.match.mode == MatchMode::kSubsequence),
        alpha_(options.match.alpha),
        weights_(query.active_weights) {
    const std::array<BodyNode, kNumBodyNodes>& order = NodesBottomUp();
    for (int k = 0; k < kNumBodyNodes; ++k) {
      order_[k] = NodeIndex(order[k]);
      const std::optional<BodyNode> parent = NodeParent(order[k]);
      parent_[k] = parent ? NodeIndex(*parent) : -1;
    }
    if (subsequence_) perfect_ = Propagate(weights_, alpha_)[kWholeBody];
  }

  float operator()(const std::array<float, kNumBodyNodes>& own) const {
    std::array<float, kNumBodyNodes> in = own;
    if (subsequence_) {
      for (int n = 0; n < kNumBodyNodes; ++n) in[n] = weights_[n] * own[n];
    }
    std::array<float, kNumBodyNodes> out = in;
    std::array<float, kNumBodyNodes> child_sum{};
    std::array<int, kNumBodyNodes> child_count{};
    for (int k = 0; k < kNumBodyNodes; ++k) {
      const int i = order_[k];
      if (child_count[i] > 0) out[i] = alpha_ * in[i] + (1 - alpha_) * child_sum[i] / child_count[i];
      if (parent_[k] >= 0) {
        child_sum[parent_[k]] += out[i];
        ++child_count[parent_[k]];
      }
    }
    if (!subsequence_) return out[kWholeBody];
    return perfect_ > 0 ? std::min(1.0f, out[kWholeBody] / perfect_) : 0.0f;
  }

 private:
  static constexpr int kWholeBody = static_cast<int>(BodyNode::kWholeBody);
  bool subsequence_;
  float alpha_;
  std::array<float, kNumBodyNodes> weights_;
  std::array<int, kNumBodyNodes> order_{};
  std::array<int, kNumBodyNodes> parent_{};
  float perfect_ = 0;
};

// A motion waiting to be scored: an upper bound of its score.
struct Candidate {
  float bound;
  uint32_t motion;
};

// The heap's order: the highest bound first, and among equal bounds the
// lowest motion index, which is the lowest id (a shard's motions are sorted
// by id, as FindMotion relies on), so candidates leave the heap in the
// order their best possible hits would rank.
bool PopsAfter(const Candidate& a, const Candidate& b) {
  return a.bound != b.bound ? a.bound < b.bound : a.motion > b.motion;
}

}  // namespace

std::array<ShardSearcher::NodeBoundTerms, kNumBodyNodes> ShardSearcher::BoundTerms(const PreparedQuery& query,
                                                                                  const SearchOptions& options) const {
  const bool whole = options.match.mode == MatchMode::kWhole;
  std::array<NodeBoundTerms, kNumBodyNodes> terms;
  for (int n = 0; n < kNumBodyNodes; ++n) {
    NodeBoundTerms& t = terms[n];
    t.gains = &query.entry_gains[n];
    t.active = !t.gains->empty();
    if (!t.active) continue;
    t.whole = whole;
    // The exact score sums the same terms in another order; the margin (far
    // above double rounding, far below any score gap that matters) keeps the
    // bound above it. The cast to float is monotone, and so is propagation,
    // so the float bound stays above the float score.
    t.margin = 1e-9 * std::max(1.0f, options.weights[n]);
    // kSubsequence: a region sums to at most its entries' largest gains
    // (EntryGains), and the similarity divides that by the query's self-gain.
    t.self_gain = SelfGain(query.rewards[n], options.match);
    t.rewards = &query.rewards[n];
    t.query_length = query.tables[n].query_length;
    t.needed = std::min(options.match.min_con_num, t.query_length);
    t.border = query.fail[n][t.query_length];
    t.tightens = !whole && static_cast<int64_t>(t.needed) * ((t.query_length + 63) / 64) <= kMaxRunSetWords;
    if (t.tightens) t.FillMatches(query.tables[n], options.match.max_tolerance);
  }
  return terms;
}

std::vector<std::array<float, kNumBodyNodes>> ShardSearcher::NodeBoundsForTests(const PreparedQuery& query,
                                                                               const SearchOptions& options,
                                                                               bool tight) const {
  std::array<NodeBoundTerms, kNumBodyNodes> terms = BoundTerms(query, options);
  std::vector<uint8_t> touched;
  const std::vector<std::array<float, kNumBodyNodes>> loose = ScoreBounds(terms, &touched, false);
  if (!tight || options.match.mode == MatchMode::kWhole) return loose;
  // The tight bounds the search ranks by, each at most the loose one (either bounds the score).
  std::vector<std::array<float, kNumBodyNodes>> bounds = loose;
  TightenAll(terms, &bounds, &touched);
  for (size_t m = 0; m < bounds.size(); ++m) {
    for (int n = 0; n < kNumBodyNodes; ++n) bounds[m][n] = std::min(bounds[m][n], loose[m][n]);
  }
  return bounds;
}

std::vector<std::array<double, kNumBodyNodes>> ShardSearcher::TightSumsForTests(const PreparedQuery& query,
                                                                                const SearchOptions& options,
                                                                                bool batch) const {
  std::array<NodeBoundTerms, kNumBodyNodes> terms = BoundTerms(query, options);
  std::vector<std::array<double, kNumBodyNodes>> out(shard_.motions.size());
  TightScratch scratch;
  std::vector<std::pair<uint32_t, double>> sums;
  for (int n = 0; n < kNumBodyNodes; ++n) {
    const NodeBoundTerms& t = terms[n];
    if (!t.active || !t.tightens) continue;
    const NodeLists& l = lists_[n];
    if (batch) {
      NodeTightSums(n, t, &scratch, &sums);
      for (const auto& [m, sum] : sums) out[m][n] = sum;
      continue;
    }
    for (size_t m = 0; m < out.size(); ++m) {
      out[m][n] = t.TightSum(absl::MakeConstSpan(l.patterns.data() + l.offsets[m], l.offsets[m + 1] - l.offsets[m]),
                             &scratch.runs);
    }
  }
  return out;
}

std::vector<SearchHit> ShardSearcher::PatternStage(const PreparedQuery& query, const SearchOptions& options) const {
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
  auto score = [&](uint32_t m) {
    const auto region = excluded.find(m);
    return Score(m, query, options, region == excluded.end() ? nullptr : &region->second);
  };
  // A heap whose front is the worst of the best N so far.
  std::vector<SearchHit> best;
  best.reserve(std::min(top_n, order.size()) + 1);
  // When every motion makes the top N (a whole ranking), bounds cannot
  // prune; and propagation is monotone in every node's score only for alpha
  // in [0, 1], so outside it there is no bound: every motion is scored.
  if (order.size() <= top_n || !(options.match.alpha >= 0 && options.match.alpha <= 1)) {
    for (uint32_t m : order) {
      if (options.stop.ShouldStop()) break;  // the caller answers the token's status, not these hits
      PushTopN(score(m), top_n, &best);
    }
    SortTopN(&best);
    return best;
  }
  const std::array<NodeBoundTerms, kNumBodyNodes> terms = BoundTerms(query, options);
  // Every candidate with its bound: on a node that tightens (kSubsequence)
  // the tight one, from one pass over the node's matching entries
  // (TightenAll), elsewhere the loose one from the posting lists. A motion
  // whose every node bound is 0 has bound 0 overall (propagation keeps 0 at
  // 0). In kWhole every entry adds to the bound (a pattern that matches
  // nothing subtracts), so a tight bound, a pass over the whole list, would
  // cost about what scoring it does: no node tightens there.
  std::vector<uint8_t> touched;
  std::vector<std::array<float, kNumBodyNodes>> bounds = ScoreBounds(terms, &touched, true);
  TightenAll(terms, &bounds, &touched);
  const WholeBodyPropagation whole_body(query, options);
  std::vector<Candidate> heap;
  heap.reserve(order.size());
  for (uint32_t m : order) heap.push_back({touched[m] ? whole_body(bounds[m]) : 0.0f, m});
  std::make_heap(heap.begin(), heap.end(), PopsAfter);
  // Whether motion m's best possible hit, of score `bound`, would rank
  // before the N-th best hit so far (once there are N).
  auto can_enter = [&](float bound, uint32_t m) {
    if (best.size() < top_n) return true;
    const SearchHit& worst = best.front();
    return bound > worst.score || (bound == worst.score && shard_.motions[m].info.id < worst.motion_id);
  };
  // Best bound first; stop at the first candidate whose bound cannot beat
  // the N-th best exact hit, not even on a tie, which the id breaks: none
  // after it can either.
  while (!heap.empty()) {
    if (options.stop.ShouldStop()) break;  // the caller answers the token's status, not these hits
    const Candidate c = heap.front();
    if (!can_enter(c.bound, c.motion)) break;
    std::pop_heap(heap.begin(), heap.end(), PopsAfter);
    heap.pop_back();
    PushTopN(score(c.motion), top_n, &best);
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
