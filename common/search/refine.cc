#include "common/search/refine.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <queue>

#include <Eigen/Core>

#include "common/search/searcher.h"

namespace motionsearch {
namespace {

constexpr double kUnreachable = std::numeric_limits<double>::infinity();

// The take's rows dimension by dimension (dims x m), so that the costs of
// one query frame against every row run along contiguous memory (and vectorize).
std::vector<float> ByDimension(absl::Span<const float> take, int dims, size_t m) {
  std::vector<float> out(take.size());
  for (size_t j = 0; j < m; ++j) {
    for (int d = 0; d < dims; ++d) out[d * m + j] = take[j * dims + d];
  }
  return out;
}

// Squared distances of query row `q` to every take row, into `out` (m
// values); `columns` is ByDimension's. Summed over dimensions in order.
// Element-wise array arithmetic (Eigen's packets): each row's sum is the
// same sequence of float operations wherever the data sits in memory.
void RowCosts(const float* q, const std::vector<float>& columns, int dims, std::vector<float>* out) {
  const Eigen::Index m = static_cast<Eigen::Index>(out->size());
  Eigen::Map<Eigen::ArrayXf> sum(out->data(), m);
  sum.setZero();
  for (int d = 0; d < dims; ++d) {
    const Eigen::Map<const Eigen::ArrayXf> column(columns.data() + d * m, m);
    sum += (column - q[d]).square();
  }
}

// One row of the dynamic program: the least cost of aligning query frames
// [0, i] with a path ending at take frame j, and where that path starts.
struct DtwRow {
  std::vector<double> cost;
  std::vector<int> start;
  explicit DtwRow(size_t m) : cost(m, kUnreachable), start(m, 0) {}
};

// Cell j of row i from row i - 1: the cheapest of the steps 1 to
// `max_step`, the shortest on a tie, so the path is unique.
void Extend(const DtwRow& previous, const std::vector<float>& costs, size_t j, int max_step, DtwRow* current) {
  double least = kUnreachable;
  int start = 0;
  for (int step = 1; step <= max_step && static_cast<size_t>(step) <= j; ++step) {
    if (previous.cost[j - step] < least) {
      least = previous.cost[j - step];
      start = previous.start[j - step];
    }
  }
  current->cost[j] = least + costs[j];
  current->start[j] = start;
}

// The same for max_step 4 and j >= 4, without branches (the comparisons are
// unpredictable): the shorter of each pair of steps wins a tie, then steps 1-2
// over steps 3-4, which picks what Extend picks.
inline void ExtendByUpToFour(const DtwRow& previous, const std::vector<float>& costs, size_t j, DtwRow* current) {
  const double* c = previous.cost.data() + j;
  const int* s = previous.start.data() + j;
  const bool second = c[-2] < c[-1];
  const double near = second ? c[-2] : c[-1];
  const int near_start = second ? s[-2] : s[-1];
  const bool fourth = c[-4] < c[-3];
  const double far = fourth ? c[-4] : c[-3];
  const int far_start = fourth ? s[-4] : s[-3];
  const bool take_far = far < near;
  current->cost[j] = (take_far ? far : near) + costs[j];
  current->start[j] = take_far ? far_start : near_start;
}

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

FrameAlignment AlignSubsequence(absl::Span<const float> query, absl::Span<const float> take, int dims, int max_step,
                                double give_up_above) {
  FrameAlignment best;
  if (dims <= 0 || max_step < 1) return best;
  const int n = static_cast<int>(query.size() / dims);
  const size_t m = take.size() / dims;
  if (n == 0 || m == 0) return best;
  // Rows i - 1 and i of the program.
  DtwRow previous(m), current(m);
  std::vector<float> costs(m);
  const std::vector<float> columns = ByDimension(take, dims, m);
  for (int i = 0; i < n; ++i) {
    RowCosts(query.data() + static_cast<size_t>(i) * dims, columns, dims, &costs);
    if (i == 0) {  // open begin: a path may start at any take row
      for (size_t j = 0; j < m; ++j) {
        current.cost[j] = costs[j];
        current.start[j] = static_cast<int>(j);
      }
    } else {
      const size_t edge = std::min<size_t>(m, max_step == 4 ? 4 : m);
      for (size_t j = 0; j < edge; ++j) Extend(previous, costs, j, max_step, &current);
      if (max_step == 4) {
        for (size_t j = edge; j < m; ++j) ExtendByUpToFour(previous, costs, j, &current);
      }
    }
    if (*std::min_element(current.cost.begin(), current.cost.end()) > give_up_above) {
      best.gave_up = true;
      return best;
    }
    std::swap(previous, current);
  }
  // Open end: the cheapest last row (the earliest on a tie).
  for (size_t j = 0; j < m; ++j) {
    if (previous.cost[j] < kUnreachable && (!best.found || previous.cost[j] < best.cost)) {
      best.found = true;
      best.first = previous.start[j];
      best.last = static_cast<int>(j);
      best.cost = previous.cost[j];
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
                           absl::Span<const FrameRange> excluded, double max_mean_cost) {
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
  // Sampled every kAlignStride-th row, in the phase of the query's own
  // first frame, so that a query cut from this very take meets its own rows.
  const int stride = kAlignStride;
  const int window_first = std::min(CanonicalFrameAt(window.begin, source_fps, f.fps), f.num_frames());
  const int query_first = CanonicalFrameAt(query.query_frames.begin, source_fps, f.fps);
  const int first = std::min(window_first + ((query_first - window_first) % stride + stride) % stride, f.num_frames());
  const int last = std::min(CanonicalFrameAt(window.end, source_fps, f.fps), f.num_frames());
  const int dims = query.dims();
  // Every kAlignStride-th canonical frame of both: the cost grows with the
  // product of their lengths, and motion at 10 fps still places a 2 s excerpt.
  std::vector<float> values;
  values.reserve(static_cast<size_t>(std::max(0, last - first)) * dims / stride + dims);
  for (int r = first; r < last; r += stride) {
    const int8_t* row = f.frame(r);
    for (int c = 0; c < dims; ++c) values.push_back(row[query.columns[c]] * query.scale[c]);
  }
  std::vector<float> query_rows;
  for (int r = 0; r < query.frames; r += stride) {
    query_rows.insert(query_rows.end(), query.values.begin() + static_cast<size_t>(r) * dims,
                      query.values.begin() + static_cast<size_t>(r + 1) * dims);
  }
  const int query_rows_count = static_cast<int>(query_rows.size()) / dims;
  // Half-frame rows: 1 to 4 of them per query frame is 0.5x to 2x tempo.
  const FrameAlignment match = AlignOnHalfFrames(query_rows, values, dims, max_mean_cost * query_rows_count);
  out.gave_up = match.gave_up;
  if (!match.found) return out;
  out.aligned = true;
  out.mean_cost = match.cost / query_rows_count;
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
  out.frames.begin = source_frame(first + 0.5 * stride * match.first);
  // The query's frames after its last sampled one follow that one's row.
  const int tail = query.frames - 1 - (query_rows_count - 1) * stride;
  out.frames.end = std::max(out.frames.begin, source_frame(first + 0.5 * stride * match.last + tail + 1));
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

double LeastSimilarityFor(float target, float pattern_score, ScoreBlend blend) {
  const double p = std::isnan(pattern_score) ? 0.0 : std::clamp(pattern_score, 0.0f, 1.0f);
  switch (blend) {
    case ScoreBlend::kProduct:
      return p > 0 ? target / p : (target > 0 ? 2.0 : 0.0);
    case ScoreBlend::kMean:
      return 2.0 * target - p;
    case ScoreBlend::kFrameWeighted:
      return 2.0 * target / (1 + p);
  }
  return 0;
}

bool ShouldRefine(const RefineQuery& query, const SearchOptions& options) {
  return options.refine && options.match.mode == MatchMode::kSubsequence && query.active() && options.top_n > 0;
}

int RefineCandidateCount(int top_n) { return std::max(top_n, kRefineCandidates); }

namespace {

// The most a candidate's mean aligned cost may be for its blend to reach
// `target`: infinite when any similarity does, negative when none can. The
// margin keeps float rounding of the similarity and the blend from ever
// giving up on a candidate that would have reached it.
double MaxMeanCostFor(float target, float pattern_score, const RefineQuery& query, ScoreBlend blend) {
  const double least = LeastSimilarityFor(target, pattern_score, blend) * (1 - 1e-5);
  if (least <= 0) return std::numeric_limits<double>::infinity();
  if (least > 1) return -1;
  return -std::log(least) * query.similarity_scale * (1 + 1e-5) + 1e-12;
}

}  // namespace

ShardAnswer RefineCandidates(const RefineQuery& query, std::vector<SearchHit> candidates, const SearchOptions& options,
                             const std::function<const EncodedMotion*(const std::string&)>& find, ScoreBlend blend) {
  const size_t top_n = static_cast<size_t>(std::max(0, options.top_n));
  ShardAnswer out;
  // The best top_n blended scores so far, the least of them on top: the bar
  // a later candidate must reach (its id could win a tie at the bar, so only
  // a score below it is cut).
  std::priority_queue<float, std::vector<float>, std::greater<float>> best;
  std::vector<FrameRange> excluded;
  for (SearchHit& hit : candidates) {
    // Each alignment can take a while: checked before every one.
    if (options.stop.CheckNow()) break;  // the caller answers the token's status
    const EncodedMotion* take = find(hit.motion_id);
    if (take == nullptr || top_n == 0) continue;  // not this shard's: cannot happen for its own candidates
    excluded.clear();
    for (const SearchOptions::ExcludedRegion& r : options.exclude_regions) {
      if (r.motion_id == hit.motion_id) excluded.push_back(r.frames);
    }
    const double max_cost = best.size() == top_n ? MaxMeanCostFor(best.top(), hit.score, query, blend)
                                                 : std::numeric_limits<double>::infinity();
    const Refinement r = max_cost < 0 ? Refinement{} : RefineCandidate(query, *take, hit.frames, excluded, max_cost);
    if (max_cost < 0 || r.gave_up) {  // it could not reach the top
      out.cut.push_back({hit.motion_id, hit.score, hit.mirrored});
      continue;
    }
    hit.pattern_score = hit.score;
    hit.frame_similarity = r.similarity;
    hit.score = BlendScores(hit.score, r.similarity, blend);
    if (r.aligned) {
      hit.frames = r.frames;
      hit.query_frames = query.query_frames;
    }
    best.push(hit.score);
    if (best.size() > top_n) best.pop();
    out.hits.push_back(std::move(hit));
  }
  return out;
}

std::vector<SearchHit> RefineAndRank(const RefineQuery& query, std::vector<SearchHit> candidates,
                                     const SearchOptions& options,
                                     const std::function<const EncodedMotion*(const std::string&)>& find,
                                     ScoreBlend blend) {
  ShardAnswer refined = RefineCandidates(query, std::move(candidates), options, find, blend);
  return MergeHits({std::move(refined.hits)}, options.top_n);
}

}  // namespace motionsearch
