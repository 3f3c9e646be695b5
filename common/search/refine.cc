#include "common/search/refine.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/search/searcher.h"

namespace motionsearch {
namespace {

constexpr double kUnreachable = std::numeric_limits<double>::infinity();

// Squared distances of query row `q` to every take row, into `out` (m values).
void RowCosts(const float* q, absl::Span<const float> take, int dims, std::vector<float>* out) {
  const size_t m = out->size();
  for (size_t j = 0; j < m; ++j) {
    const float* t = take.data() + j * dims;
    float sum = 0;
    for (int d = 0; d < dims; ++d) {
      const float diff = q[d] - t[d];
      sum += diff * diff;
    }
    (*out)[j] = sum;
  }
}

// One row of the dynamic program: the least cost of aligning query frames
// [0, i] with a path ending at take frame j, and where that path starts.
struct DtwRow {
  std::vector<double> cost;
  std::vector<int> start;
  explicit DtwRow(size_t m) : cost(m, kUnreachable), start(m, 0) {}
};

// Whether a query frame's features take part: its node is weighted and the
// query has lists for it (a hybrid's uncovered groups do not).
bool GroupTakesPart(int group, const EncodedQuery& query, const std::array<float, kNumBodyNodes>& weights) {
  const int node = NodeIndex(kFeatureGroupNodes[group]);
  return weights[node] > 0 && !query.lists[node].empty();
}

}  // namespace

RefineQuery PrepareRefineQuery(const PatternLibrary& library, const EncodedQuery& query,
                               const std::array<float, kNumBodyNodes>& weights) {
  RefineQuery out;
  const FeatureLayout layout = FeatureLayoutOf(library);
  const FrameFeatures& f = query.features;
  if (f.empty() || f.dims != layout.total_dims || f.num_frames() > kMaxRefineQueryFrames) return out;
  double total_weight = 0;
  for (int g = 0; g < kFeatureGroups; ++g) {
    if (GroupTakesPart(g, query, weights)) total_weight += weights[NodeIndex(kFeatureGroupNodes[g])];
  }
  if (total_weight <= 0) return out;
  for (int g = 0; g < kFeatureGroups; ++g) {
    if (!GroupTakesPart(g, query, weights)) continue;
    // sqrt of the group's share, so that squared distances are weighted by it.
    const double share = weights[NodeIndex(kFeatureGroupNodes[g])] / total_weight;
    for (int d = 0; d < layout.dims[g]; ++d) {
      const int column = layout.offset[g] + d;
      out.columns.push_back(column);
      out.scale.push_back(static_cast<float>(layout.step[column] * std::sqrt(share)));
      // Two independent draws of a dimension of variance v differ by 2v on average.
      out.unrelated_cost += 2.0 * share * layout.variance[column];
    }
  }
  out.frames = f.num_frames();
  out.values.reserve(static_cast<size_t>(out.frames) * out.columns.size());
  for (int r = 0; r < out.frames; ++r) {
    const int8_t* row = f.frame(r);
    for (size_t c = 0; c < out.columns.size(); ++c) out.values.push_back(row[out.columns[c]] * out.scale[c]);
  }
  out.query_frames = query.feature_frames;
  out.similarity_scale = kSimilarityCostShare * out.unrelated_cost;
  return out;
}

SubsequenceMatch SubsequenceDtw(absl::Span<const float> query, absl::Span<const float> take, int dims, int max_step) {
  SubsequenceMatch best;
  if (dims <= 0 || max_step < 1) return best;
  const int n = static_cast<int>(query.size() / dims);
  const size_t m = take.size() / dims;
  if (n == 0 || m == 0) return best;
  // Rows i - 1 and i of the program.
  DtwRow previous(m), current(m);
  std::vector<float> costs(m);
  for (int i = 0; i < n; ++i) {
    RowCosts(query.data() + static_cast<size_t>(i) * dims, take, dims, &costs);
    for (size_t j = 0; j < m; ++j) {
      if (i == 0) {  // open begin: a path may start at any take row
        current.cost[j] = costs[j];
        current.start[j] = static_cast<int>(j);
        continue;
      }
      // The shortest step first, and ties kept, so the path is unique.
      double least = kUnreachable;
      int start = 0;
      for (int step = 1; step <= max_step && static_cast<size_t>(step) <= j; ++step) {
        if (previous.cost[j - step] < least) {
          least = previous.cost[j - step];
          start = previous.start[j - step];
        }
      }
      current.cost[j] = least + costs[j];
      current.start[j] = start;
    }
    std::swap(previous, current);
  }
  // Open end: the cheapest last row (the earliest on a tie).
  for (size_t j = 0; j < m; ++j) {
    if (previous.cost[j] < kUnreachable && (!best.found || previous.cost[j] < best.cost)) {
      best = {true, previous.start[j], static_cast<int>(j), previous.cost[j]};
    }
  }
  return best;
}

std::vector<float> HalfFrameRows(absl::Span<const float> rows, int dims) {
  const size_t n = dims > 0 ? rows.size() / dims : 0;
  std::vector<float> out;
  if (n == 0) return out;
  out.reserve((2 * n - 1) * dims);
  for (size_t r = 0; r < n; ++r) {
    if (r > 0) {
      for (int d = 0; d < dims; ++d) out.push_back(0.5f * (rows[(r - 1) * dims + d] + rows[r * dims + d]));
    }
    out.insert(out.end(), rows.begin() + r * dims, rows.begin() + (r + 1) * dims);
  }
  return out;
}

FrameRange AlignmentWindow(FrameRange region, int pad, int take_frames, absl::Span<const FrameRange> excluded) {
  const FrameRange wide{std::max(0, region.begin - pad), std::min(take_frames, region.end + pad)};
  if (wide.end <= wide.begin) return {};
  // The excluded-free parts of the take, in order.
  std::vector<FrameRange> cuts(excluded.begin(), excluded.end());
  std::sort(cuts.begin(), cuts.end(), [](const FrameRange& a, const FrameRange& b) { return a.begin < b.begin; });
  std::vector<FrameRange> free;
  int from = 0;
  for (const FrameRange& c : cuts) {
    if (c.begin > from) free.push_back({from, c.begin});
    from = std::max(from, c.end);
  }
  if (from < take_frames) free.push_back({from, take_frames});
  FrameRange best;
  for (const FrameRange& f : free) {
    const FrameRange overlap{std::max(f.begin, wide.begin), std::min(f.end, wide.end)};
    if (overlap.end - overlap.begin > best.end - best.begin) best = overlap;
  }
  return best;
}

Refinement RefineCandidate(const RefineQuery& query, const EncodedMotion& take, FrameRange region,
                           absl::Span<const FrameRange> excluded) {
  Refinement out;
  const FrameFeatures& f = take.features;
  if (!query.active() || f.empty() || f.fps <= 0) return out;
  const double source_fps = take.info.fps;
  // Padding on each side, in the take's frames: room for an excerpt whose
  // pattern-stage region covers only part of it, or lies in another cycle
  // of a repetitive take (docs/refinement.md measures the choice).
  const int pad = static_cast<int>(std::ceil(kWindowPadQueries * query.frames * source_fps / f.fps));
  const FrameRange window = AlignmentWindow(region, pad, take.info.num_frames, excluded);
  if (window.end <= window.begin) return out;
  // The take's rows whose times fall in the window.
  const int first = std::min(CanonicalFrameAt(window.begin, source_fps, f.fps), f.num_frames());
  const int last = std::min(CanonicalFrameAt(window.end, source_fps, f.fps), f.num_frames());
  const int dims = query.dims();
  std::vector<float> values;
  values.reserve(static_cast<size_t>(std::max(0, last - first)) * dims);
  for (int r = first; r < last; ++r) {
    const int8_t* row = f.frame(r);
    for (int c = 0; c < dims; ++c) values.push_back(row[query.columns[c]] * query.scale[c]);
  }
  // Half-frame rows: 1 to 4 of them per query frame is 0.5x to 2x tempo.
  const SubsequenceMatch match = SubsequenceDtw(query.values, HalfFrameRows(values, dims), dims, 4);
  if (!match.found) return out;
  out.aligned = true;
  out.mean_cost = match.cost / query.frames;
  out.similarity =
      query.similarity_scale > 0 ? static_cast<float>(std::exp(-out.mean_cost / query.similarity_scale)) : 1.0f;
  // Back to the take's frames: the first query frame's time, and one
  // canonical frame past the last one's, rounded as segment boundaries are
  // (SourceFrame), and kept inside the window (rounding could touch an
  // excluded neighbour).
  const auto source_frame = [&](double canonical_row) {
    const long long frame = std::llround(canonical_row * source_fps / f.fps);
    return static_cast<int>(std::clamp<long long>(frame, window.begin, window.end));
  };
  out.frames.begin = source_frame(first + 0.5 * match.first);
  out.frames.end = std::max(out.frames.begin, source_frame(first + 0.5 * match.last + 1));
  return out;
}

float BlendScores(float pattern_score, float frame_similarity, ScoreBlend blend) {
  // Outside [0, 1] only in MatchMode::kWhole, whose scores are not similarities.
  const float p = std::isnan(pattern_score) ? 0.0f : std::clamp(pattern_score, 0.0f, 1.0f);
  const float s = std::isnan(frame_similarity) ? 0.0f : std::clamp(frame_similarity, 0.0f, 1.0f);
  switch (blend) {
    case ScoreBlend::kProduct:
      return p * s;
    case ScoreBlend::kMean:
      return 0.5f * (p + s);
    case ScoreBlend::kFrameWeighted:
      return s * 0.5f * (1 + p);
  }
  return p * s;
}

bool ShouldRefine(const RefineQuery& query, const SearchOptions& options) {
  return options.refine && options.match.mode == MatchMode::kSubsequence && query.active() && options.top_n > 0;
}

int RefineCandidateCount(int top_n) { return std::max(top_n, kRefineCandidates); }

std::vector<SearchHit> RefineAndRank(const RefineQuery& query, std::vector<SearchHit> candidates,
                                     const SearchOptions& options,
                                     const std::function<const EncodedMotion*(const std::string&)>& find,
                                     ScoreBlend blend) {
  std::vector<FrameRange> excluded;
  for (SearchHit& hit : candidates) {
    const EncodedMotion* take = find(hit.motion_id);
    if (take == nullptr) continue;  // not this shard's: cannot happen for its own candidates
    excluded.clear();
    for (const SearchOptions::ExcludedRegion& r : options.exclude_regions) {
      if (r.motion_id == hit.motion_id) excluded.push_back(r.frames);
    }
    const Refinement r = RefineCandidate(query, *take, hit.frames, excluded);
    hit.frame_similarity = r.similarity;
    hit.score = BlendScores(hit.score, r.similarity, blend);
    if (r.aligned) {
      hit.frames = r.frames;
      hit.query_frames = query.query_frames;
    }
  }
  const size_t keep = std::min(candidates.size(), static_cast<size_t>(std::max(0, options.top_n)));
  std::partial_sort(candidates.begin(), candidates.begin() + keep, candidates.end(), HitBefore);
  candidates.resize(keep);
  return candidates;
}

}  // namespace motionsearch
