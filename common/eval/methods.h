// The methods the accuracy experiment compares (docs/evaluation.md), behind
// one interface: ours through EmbeddedIndex::Search (in any MatchParams,
// so the default subsequence mode and the paper's whole-take Algorithm 2
// are two methods), and the two baselines of baselines.h over joint-angle
// frames in one PCA space (BaselineSpace).
// Thread-safety: immutable after construction; Rank* may run concurrently.
#ifndef MOTIONSEARCH_COMMON_EVAL_METHODS_H_
#define MOTIONSEARCH_COMMON_EVAL_METHODS_H_

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "common/body/rig_map.h"
#include "common/eval/baselines.h"
#include "common/eval/eval_set.h"
#include "common/library/params.h"
#include "common/search/match_defaults.h"
#include "common/search/searcher.h"

namespace motionsearch {

// The baselines' settings: the frames they compare and how.
struct BaselineSettings {
  double fps = 10;             // joint angles are sampled down to this rate
  double variance_kept = 0.95;  // of the one PCA of all takes' frames
  int max_dims = 24;            // Forbes & Fiume compare poses in a PCA space of about this size
  double dtw_band = 0.2;        // Sakoe-Chiba band of whole-take DTW, share of the longer take
  double window_seconds = 1.0;  // window-NN's windows
  double hop_seconds = 0.5;
};

// Every take's joint angles at the library's canonical rate, sampled to the
// baselines' rate and projected by one PCA fitted on all of them; and the
// same projection for a motion that is not in the index (a query file).
class BaselineSpace {
 public:
  // Loads every take of `set` (its path) with `rig_maps`.
  static absl::StatusOr<BaselineSpace> Build(const EvalSet& set, const std::vector<RigMap>& rig_maps,
                                             const IndexParams& params, const BaselineSettings& settings,
                                             int threads);
  // `motion`'s frames in the space; `rig` resolved for its skeleton.
  Eigen::MatrixXf Project(const Motion& motion, const ResolvedRig& rig) const;
  // The rows of take t that cover its source frames `range`: the stored
  // take's own frames, as a query by id and range uses them. At least one.
  Eigen::MatrixXf TakeRows(int t, const FrameRange& range) const;
  // Rows [begin, end) of take t back in its source frames (empty for an empty range).
  FrameRange SourceFrames(int t, int begin, int end) const;
  // All of take t's source frames.
  FrameRange WholeTake(int t) const { return {0, takes_[t].num_frames}; }

  const ProjectedTakes& projected() const { return projected_; }
  const BaselineSettings& settings() const { return settings_; }
  // One line: what the frames are.
  std::string Describe() const;

 private:
  BaselineSpace(ProjectedTakes projected, IndexParams params, BaselineSettings settings, std::vector<EvalTake> takes)
      : projected_(std::move(projected)), params_(params), settings_(settings), takes_(std::move(takes)) {}
  ProjectedTakes projected_;
  IndexParams params_;
  BaselineSettings settings_;
  std::vector<EvalTake> takes_;
};

// One method's answer: takes best first, each with the frames of the take
// the method says match (the whole take when it cannot say), and the wall
// time of the call that produced it.
struct RankedTake {
  int take = 0;
  FrameRange frames;
};
struct Ranking {
  std::vector<RankedTake> hits;
  double seconds = 0;
};

// An excerpt query as each method takes it: our pattern lists, and the
// baselines' frames. A method reads only its own.
struct MethodQuery {
  EncodedQuery encoded;
  Eigen::MatrixXf frames;
};

class EvalMethod {
 public:
  virtual ~EvalMethod() = default;
  const std::string& name() const { return name_; }
  // What the method is, in one line, and what its latency figure times.
  virtual std::string Describe() const = 0;
  virtual std::string Timed() const = 0;
  // Every take of the set but t, best first: a category query by the stored take t.
  virtual absl::StatusOr<Ranking> RankTake(int t) const = 0;
  // The best `n` takes for an excerpt query, none left out.
  virtual Ranking RankExcerpt(const MethodQuery& query, int n) const = 0;

 protected:
  explicit EvalMethod(std::string name) : name_(std::move(name)) {}

 private:
  std::string name_;
};

// Ours: EmbeddedIndex::Search with `match` and otherwise default options.
// A category query is the stored take's own pattern lists
// (QueryFromEncoded), as `motionsearch query --motion ID` sends it.
std::unique_ptr<EvalMethod> MakeOursMethod(std::string name, const EmbeddedIndex& index, const EvalSet& set,
                                           const MatchParams& match);
// DTW: whole-take DTW for category queries, subsequence DTW for excerpts.
std::unique_ptr<EvalMethod> MakeDtwMethod(const BaselineSpace& space);
// Window-NN: the mean nearest-window distance; excerpts placed by the best window.
std::unique_ptr<EvalMethod> MakeWindowNnMethod(const BaselineSpace& space);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_EVAL_METHODS_H_
