#include "common/eval/methods.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/eval/metrics.h"
#include "common/import/import.h"
#include "common/library/segment_vectors.h"
#include "common/util/parallel.h"

namespace motionsearch {

namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

// rank(), with the seconds it took.
template <typename Rank>
auto TimeRanking(const Rank& rank) {
  const Clock::time_point start = Clock::now();
  auto r = rank();
  r.seconds = Since(start);
  return r;
}

}  // namespace

absl::StatusOr<BaselineSpace> BaselineSpace::Build(const EvalSet& set, const std::vector<RigMap>& rig_maps,
                                                   const IndexParams& params, const BaselineSettings& settings,
                                                   int threads) {
  std::vector<Eigen::MatrixXf> frames(set.takes.size());
  std::vector<absl::Status> status(set.takes.size());
  ParallelFor(static_cast<int64_t>(set.takes.size()), threads, [&](int64_t i) {
    absl::StatusOr<Motion> motion = LoadMotion(set.takes[i].path);
    if (!motion.ok()) {
      status[i] = motion.status();
      return;
    }
    absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, rig_maps);
    if (!rig.ok()) {
      status[i] = absl::InvalidArgumentError(absl::StrCat(set.takes[i].path, ": ", rig.status().message()));
      return;
    }
    frames[i] = SampleFrames(CanonicalFeatures(*motion, *rig, params), params.canonical_fps, settings.fps);
  });
  for (const absl::Status& s : status) {
    if (!s.ok()) {
      return absl::Status(s.code(), absl::StrCat("a take of the index cannot be loaded for the baselines (pass the "
                                                 "--rig-map the index was built with): ",
                                                 s.message()));
    }
  }
  return BaselineSpace(ProjectTakes(frames, settings.variance_kept, settings.max_dims), params, settings, set.takes);
}

Eigen::MatrixXf BaselineSpace::Project(const Motion& motion, const ResolvedRig& rig) const {
  return projected_.pca.Project(
      SampleFrames(CanonicalFeatures(motion, rig, params_), params_.canonical_fps, settings_.fps));
}

Eigen::MatrixXf BaselineSpace::TakeRows(int t, const FrameRange& range) const {
  const Eigen::MatrixXf& rows = projected_.takes[t];
  const double scale = settings_.fps / takes_[t].fps;  // rows per source frame
  // Row k is at time k / fps: the rows whose times fall inside the range's first and last frame.
  const int last_row = static_cast<int>(rows.rows()) - 1;
  int begin = std::clamp(static_cast<int>(std::ceil(range.begin * scale - 1e-9)), 0, last_row);
  int end = std::clamp(static_cast<int>(std::floor((range.end - 1) * scale + 1e-9)) + 1, begin + 1, last_row + 1);
  return rows.middleRows(begin, end - begin);
}

FrameRange BaselineSpace::SourceFrames(int t, int begin, int end) const {
  const double scale = takes_[t].fps / settings_.fps;  // source frames per row
  const int n = takes_[t].num_frames;
  const int first = std::clamp(static_cast<int>(std::lround(begin * scale)), 0, n);
  if (end <= begin || first == n) return {first, first};
  // Through the source frame of the last row.
  const int last = std::clamp(static_cast<int>(std::lround((end - 1) * scale)), first, n - 1);
  return {first, last + 1};
}

std::string BaselineSpace::Describe() const {
  return absl::StrFormat(
      "%s (%d columns) at the canonical %g fps, sampled to %g fps, one PCA of all takes' frames "
      "(%g%% variance, at most %d dims) -> %d dims",
      FeatureKindName(params_.features), FeatureColumns(params_.features), params_.canonical_fps, settings_.fps, 100 * settings_.variance_kept, settings_.max_dims,
      projected_.pca.output_dims());
}

namespace {

class OursMethod : public EvalMethod {
 public:
  OursMethod(std::string name, const EmbeddedIndex& index, const EvalSet& set, const MatchParams& match)
      : EvalMethod(std::move(name)), index_(index), set_(set), match_(match) {
    for (size_t t = 0; t < set.takes.size(); ++t) take_of_[set.takes[t].id] = static_cast<int>(t);
  }

  std::string Describe() const override {
    return absl::StrFormat("the index's pattern lists; %s%s; MaxTolerance %g, MinConNum %d, alpha %g",
                           match_.mode == MatchMode::kWhole ? "whole takes (Algorithm 2 as printed)"
                                                            : "best-matching region (subsequence)",
                           match_.salience ? " with salience" : "", match_.max_tolerance, match_.min_con_num,
                           match_.alpha);
  }
  std::string Timed() const override {
    return absl::StrFormat("EmbeddedIndex::Search over all %d takes", set_.takes.size());
  }

  absl::StatusOr<Ranking> RankTake(int t) const override {
    const EncodedMotion* stored = index_.FindMotion(set_.takes[t].id);
    if (stored == nullptr) return absl::NotFoundError(absl::StrCat(set_.takes[t].id, " is not in the index"));
    absl::StatusOr<EncodedQuery> query = QueryFromEncoded(*stored, std::nullopt);
    if (!query.ok()) return query.status();
    SearchOptions options = Options(static_cast<int>(set_.takes.size()));  // the whole ranking, for mAP
    options.exclude_ids = {set_.takes[t].id};
    return Search(*query, options);
  }

  Ranking RankExcerpt(const MethodQuery& query, int n) const override { return Search(query.encoded, Options(n)); }

 private:
  SearchOptions Options(int top_n) const {
    SearchOptions options;
    options.top_n = top_n;
    options.match = match_;
    return options;
  }
  Ranking Search(const EncodedQuery& query, const SearchOptions& options) const {
    Ranking r;
    const Clock::time_point start = Clock::now();
    const std::vector<SearchHit> hits = index_.Search(query, options);
    r.seconds = Since(start);
    for (const SearchHit& h : hits) r.hits.push_back({take_of_.at(h.motion_id), h.frames});
    return r;
  }

  const EmbeddedIndex& index_;
  const EvalSet& set_;
  MatchParams match_;
  absl::flat_hash_map<std::string, int> take_of_;
};

// The best `n` of the baseline's matches, their rows mapped back to source frames.
Ranking RankMatches(const BaselineSpace& space, const std::vector<SubsequenceMatch>& matches, int n) {
  std::vector<double> distances;
  distances.reserve(matches.size());
  for (const SubsequenceMatch& m : matches) distances.push_back(m.distance);
  std::vector<int> order = RankByDistance(distances, -1);
  order.resize(std::min<size_t>(order.size(), std::max(0, n)));
  Ranking r;
  for (int t : order) r.hits.push_back({t, space.SourceFrames(t, matches[t].begin, matches[t].end)});
  return r;
}

// Whole-take ranking by distances, take t left out; each hit is the whole take.
Ranking RankWhole(const BaselineSpace& space, const std::vector<double>& distances, int t) {
  Ranking r;
  for (int other : RankByDistance(distances, t)) {
    r.hits.push_back({other, space.WholeTake(other)});
  }
  return r;
}

class DtwMethod : public EvalMethod {
 public:
  explicit DtwMethod(const BaselineSpace& space)
      : EvalMethod("dtw"), space_(space), dtw_(space.projected().takes, space.settings().dtw_band) {}

  std::string Describe() const override {
    return absl::StrFormat(
        "DTW of whole takes for category queries (Sakoe-Chiba band %g%% of the longer take + the length "
        "difference, path cost / path length); subsequence DTW (open ends, cost / query frames) for excerpts",
        100 * space_.settings().dtw_band);
  }
  std::string Timed() const override { return absl::StrFormat("DTW to all %d takes, ranked", dtw_.num_takes()); }

  absl::StatusOr<Ranking> RankTake(int t) const override {
    return TimeRanking([&] { return RankWhole(space_, dtw_.Distances(space_.projected().takes[t]), t); });
  }
  Ranking RankExcerpt(const MethodQuery& query, int n) const override {
    return TimeRanking([&] { return RankMatches(space_, dtw_.Subsequences(query.frames), n); });
  }

 private:
  const BaselineSpace& space_;
  DtwBaseline dtw_;
};

class WindowNnMethod : public EvalMethod {
 public:
  explicit WindowNnMethod(const BaselineSpace& space)
      : EvalMethod("window-nn"),
        space_(space),
        window_(static_cast<int>(std::lround(space.settings().window_seconds * space.settings().fps))),
        hop_(static_cast<int>(std::lround(space.settings().hop_seconds * space.settings().fps))),
        nn_(space.projected().takes, window_, hop_) {}

  std::string Describe() const override {
    return absl::StrFormat(
        "windows of %g s (%d frames) every %g s, flattened to %d dims; distance = mean over the query's "
        "windows of the distance to the take's nearest window; excerpts placed by the nearest window pair",
        space_.settings().window_seconds, window_, space_.settings().hop_seconds,
        window_ * space_.projected().pca.output_dims());
  }
  std::string Timed() const override {
    return absl::StrFormat("windowing the query, exact distances to all %d windows of %d takes, ranked",
                           nn_.num_windows(), nn_.num_takes());
  }

  absl::StatusOr<Ranking> RankTake(int t) const override {
    return TimeRanking([&] { return RankWhole(space_, nn_.Distances(space_.projected().takes[t]), t); });
  }
  Ranking RankExcerpt(const MethodQuery& query, int n) const override {
    return TimeRanking([&] { return RankMatches(space_, nn_.Locate(query.frames), n); });
  }

 private:
  const BaselineSpace& space_;
  int window_, hop_;
  WindowNnBaseline nn_;
};

}  // namespace

std::unique_ptr<EvalMethod> MakeOursMethod(std::string name, const EmbeddedIndex& index, const EvalSet& set,
                                           const MatchParams& match) {
  return std::make_unique<OursMethod>(std::move(name), index, set, match);
}
std::unique_ptr<EvalMethod> MakeDtwMethod(const BaselineSpace& space) { return std::make_unique<DtwMethod>(space); }
std::unique_ptr<EvalMethod> MakeWindowNnMethod(const BaselineSpace& space) {
  return std::make_unique<WindowNnMethod>(space);
}

}  // namespace motionsearch
