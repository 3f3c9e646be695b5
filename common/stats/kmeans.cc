#include "common/stats/kmeans.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <vector>

#include "common/stats/kmeans_internal.h"
#include "common/util/check.h"
#include "common/util/parallel.h"
#include "common/util/random.h"

// Lloyd iterations are exact (every point ends with the center a brute-force
// scan would pick, ties to the lower index) but skip most distances with
// bounds, in the manner of Hamerly and of Yinyang k-means (Ding et al. 2015):
// each point keeps an upper bound on the distance to its own center, a lower
// bound on the distance to every other center, and a lower bound per group of
// nearby centers; centers' moves loosen the bounds, and a point's centers are
// only compared when its bounds no longer prove the assignment. Groups are
// built as K grows: a new center joins the group of the cluster it splits,
// and a group that gets too big is cut in two (both halves inherit its bound,
// which stays valid for a subset).

namespace motionsearch {
namespace {

constexpr float kInfinity = std::numeric_limits<float>::infinity();
// Group bounds are floats; a finite "none" keeps their arithmetic NaN-free.
constexpr float kFloatMax = std::numeric_limits<float>::max();

// Work is cut into tasks of a fixed size, never by thread count, and every
// reduction runs in task order, so the result does not depend on `threads`.
constexpr int kPointsPerTask = 1024;
constexpr int kCentersPerTask = 16;
constexpr int kMaxGroupSize = 32;

// The squared distance that decides assignments: float, 8 lanes (vectorised
// by Eigen), the lanes summed after every 16 dimensions to stop early,
// returning the partial sum, once it exceeds `limit`. A partial sum is a lower
// bound of the full one (adding non-negative floats never lowers a sum), and
// the full sum does not depend on `limit`.
inline float SquaredDistanceUpTo(const float* x, const float* c, int d, float limit) {
  using Lanes = Eigen::Array<float, 8, 1>;
  const auto square_diff = [&](int j) {
    return (Eigen::Map<const Lanes>(x + j) - Eigen::Map<const Lanes>(c + j)).square();
  };
  Lanes lanes = Lanes::Zero();
  int j = 0;
  for (; j + 32 <= d; j += 16) {
    lanes += square_diff(j) + square_diff(j + 8);
    const float partial = lanes.sum();
    if (partial > limit) return partial;
  }
  for (; j + 8 <= d; j += 8) lanes += square_diff(j);
  float sum = lanes.sum();
  for (; j < d; ++j) {
    const float t = x[j] - c[j];
    sum += t * t;
  }
  return sum;
}

// The squared distance that reports errors and picks far points: double,
// summed in dimension order.
double SquaredDistanceDouble(const float* x, const float* c, int d) {
  double sum = 0;
  for (int j = 0; j < d; ++j) {
    const double t = static_cast<double>(x[j]) - c[j];
    sum += t * t;
  }
  return sum;
}

// The largest float not above v (clamped to the finite range).
float FloatBelow(double v) {
  if (v >= kFloatMax) return kFloatMax;
  if (v <= -kFloatMax) return -kFloatMax;
  const float f = static_cast<float>(v);
  return f > v ? std::nextafter(f, -kInfinity) : f;
}

// For each point, the index of the first point identical to it (itself if
// none comes before); -0 and +0 compare equal, as they do in the distances.
std::vector<int> FirstIdentical(const Eigen::Ref<const RowMatrixXf>& points) {
  const int n = static_cast<int>(points.rows());
  const int d = static_cast<int>(points.cols());
  const auto row = [&](int i) { return points.data() + static_cast<Eigen::Index>(i) * points.outerStride(); };
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return std::lexicographical_compare(row(a), row(a) + d, row(b), row(b) + d);
  });
  std::vector<int> first(n);
  for (int s = 0; s < n; ++s) {
    const int i = order[s];
    const bool repeat = s > 0 && std::equal(row(i), row(i) + d, row(order[s - 1]));
    first[i] = repeat ? first[order[s - 1]] : i;
  }
  return first;
}

class AdaptiveKMeansSolver {
 public:
  AdaptiveKMeansSolver(const Eigen::Ref<const RowMatrixXf>& points, const AdaptiveKMeansParams& params);
  Clustering Run();
  Clustering LloydFrom(const RowMatrixXf& centers);

 private:
  int num_point_tasks() const { return (n_ + kPointsPerTask - 1) / kPointsPerTask; }
  int num_groups() const { return static_cast<int>(group_centers_.size()); }
  const float* Point(int i) const { return points_.data() + static_cast<Eigen::Index>(i) * points_.outerStride(); }
  const float* Center(int j) const { return centers_.data() + static_cast<size_t>(j) * d_; }
  float* Center(int j) { return centers_.data() + static_cast<size_t>(j) * d_; }
  float* GroupBounds(int i) { return group_lower_.data() + static_cast<size_t>(i) * num_groups(); }

  // Bounds are on true distances. Up/Down widen them by more than the
  // relative error of a computed distance (below (d/16 + 7) * 2^-24), so a
  // pruned comparison never disagrees with a computed one.
  double Up(double distance) const { return distance * (1 + slack_); }
  double Down(double distance) const { return distance * (1 - slack_); }
  // A stored group bound is the bound plus the group's drift since the last
  // MaterializeBounds; the last term covers the double rounding of that.
  double GroupLower(float stored, int g) const {
    return stored - group_drift_sum_[g] - 0x1.0p-45 * (std::abs(stored) + group_drift_sum_[g]);
  }
  float StoreGroupLower(double lower, int g) const { return FloatBelow(lower + group_drift_sum_[g]); }
  void LowerGroupBound(float* bounds, int g, double lower) const {
    bounds[g] = std::min(bounds[g], StoreGroupLower(lower, g));
  }

  template <typename Fn>
  void ForEachPoint(const Fn& fn) const;
  Clustering EveryDistinctPointACenter(const std::vector<int>& first_identical) const;
  void Seed(int k);
  void AddCenter(const float* row, int group);
  void SplitLargeGroups();
  void SplitGroup(int g);
  void AssignToAll();
  void ScanGroups(int i, int own, float own_sq);
  void AssignPoint(int i);
  void Assign();
  void MarkChanges();
  void BuildMembers();
  void ComputePointErrors();
  bool UpdateCenters();
  bool UpdateMean(int j, std::vector<double>& sum);  // `sum`: d scratch values
  void SumMembers(int j, std::vector<double>& sum) const;
  bool ReseedEmptyClusters();
  void AccumulateDrifts();
  void Lloyd();
  void MaterializeBounds();
  void DropEmptyClusters();
  void ComputeClusterErrors();
  std::vector<int> FarthestMembers(int cluster, int limit) const;
  int Grow(int wanted);
  std::vector<double> NewCenterGaps(int first_new) const;
  void AssignToNewCenters(int first_new);
  void AssignToNewCenter(int i, int first_new, const std::vector<double>& gaps, std::vector<float>& new_sq);
  Clustering Result() const;

  const Eigen::Ref<const RowMatrixXf>& points_;
  const AdaptiveKMeansParams& params_;
  const int n_;
  const int d_;
  const double slack_;
  mutable TaskRunner runner_;  // mutable: a scheduler, not state of the result

  int k_ = 0;
  std::vector<float> centers_;  // k x d, row-major
  std::vector<char> dirty_;     // per center: not the mean of its current members
  std::vector<double> drift_;   // per center: bound on its move in the last update

  std::vector<int> group_of_;                     // per center
  std::vector<std::vector<int>> group_centers_;   // per group, ascending
  std::vector<double> group_drift_sum_;           // per group: sum of its largest drift per update
  double largest_drift_ = 0;                      // in the last update, over all centers

  std::vector<int> assignment_;
  std::vector<int> previous_assignment_;
  std::vector<double> upper_;        // per point: bound above the distance to its center
  std::vector<double> lower_;        // per point: bound below the distance to any other center
  std::vector<float> group_lower_;   // per point, per group: stored bound (GroupLower) below the
                                     // distance to the group's centers other than the point's own
  std::vector<double> point_sq_;     // per point: squared distance to its center (double)

  std::vector<int> member_start_;  // k + 1 offsets into members_
  std::vector<int> members_;       // points grouped by center, ascending within a center

  std::vector<double> errors_;
  int steps_ = 0;
};

AdaptiveKMeansSolver::AdaptiveKMeansSolver(const Eigen::Ref<const RowMatrixXf>& points,
                                           const AdaptiveKMeansParams& params)
    : points_(points),
      params_(params),
      n_(static_cast<int>(points.rows())),
      d_(static_cast<int>(points.cols())),
      slack_((d_ + 64) * 0x1.0p-24),
      runner_(std::clamp(params.threads, 1, num_point_tasks())),
      group_centers_(1),  // all centers start in group 0
      group_drift_sum_(1, 0.0),
      assignment_(n_),
      previous_assignment_(n_),
      upper_(n_),
      lower_(n_),
      point_sq_(n_) {}

template <typename Fn>
void AdaptiveKMeansSolver::ForEachPoint(const Fn& fn) const {
  runner_.Run(num_point_tasks(), [&](int task) {
    const int end = std::min(n_, (task + 1) * kPointsPerTask);
    for (int i = task * kPointsPerTask; i < end; ++i) fn(i);
  });
}

Clustering AdaptiveKMeansSolver::Run() {
  const std::vector<int> first_identical = FirstIdentical(points_);
  int distinct = 0;
  for (int i = 0; i < n_; ++i) distinct += first_identical[i] == i;
  const int cap = std::min(std::max(1, params_.max_k), distinct);
  const int initial_k = std::clamp(params_.initial_k, 1, cap);
  if (initial_k == distinct) return EveryDistinctPointACenter(first_identical);

  Seed(initial_k);
  AssignToAll();
  steps_ = 1;
  Lloyd();
  const double growth = params_.growth > 1 ? params_.growth : 1;
  while (*std::max_element(errors_.begin(), errors_.end()) > params_.max_error && k_ < cap) {
    const double grown = std::ceil(k_ * growth);
    const int target = grown >= cap ? cap : std::max(k_ + 1, static_cast<int>(grown));
    const int k_before = k_;
    if (Grow(target - k_) == 0) break;
    ++steps_;
    Lloyd();
    if (k_ <= k_before) break;  // the new clusters emptied out again: stop rather than cycle
  }
  return Result();
}

Clustering AdaptiveKMeansSolver::LloydFrom(const RowMatrixXf& centers) {
  for (int j = 0; j < centers.rows(); ++j) AddCenter(centers.row(j).data(), 0);
  std::fill(assignment_.begin(), assignment_.end(), 0);  // the hint for the first scan
  AssignToAll();
  steps_ = 1;
  Lloyd();
  return Result();
}

// K reaches the number of distinct points: each is a center, every error 0.
Clustering AdaptiveKMeansSolver::EveryDistinctPointACenter(const std::vector<int>& first_identical) const {
  std::vector<int> center_of(n_, -1);
  std::vector<int> rows;
  for (int i = 0; i < n_; ++i) {
    if (first_identical[i] != i) continue;
    center_of[i] = static_cast<int>(rows.size());
    rows.push_back(i);
  }
  Clustering result;
  result.centers.resize(static_cast<Eigen::Index>(rows.size()), d_);
  for (size_t c = 0; c < rows.size(); ++c) result.centers.row(c) = points_.row(rows[c]);
  result.assignment.resize(n_);
  for (int i = 0; i < n_; ++i) result.assignment[i] = center_of[first_identical[i]];
  result.errors.assign(rows.size(), 0.0);
  result.steps = 1;
  return result;
}

// k-means++: each next center is a point drawn with probability proportional
// to its squared distance to the nearest center so far. Needs k <= the number
// of distinct points, so the distances never all vanish.
void AdaptiveKMeansSolver::Seed(int k) {
  std::mt19937_64 rng(params_.seed);
  const int first = std::min(n_ - 1, static_cast<int>(Uniform01(rng) * n_));
  AddCenter(Point(first), 0);
  std::vector<double> nearest_sq(n_);
  ForEachPoint([&](int i) {
    nearest_sq[i] = SquaredDistanceDouble(Point(i), Center(0), d_);
    assignment_[i] = 0;
  });
  while (k_ < k) {
    const double total = std::accumulate(nearest_sq.begin(), nearest_sq.end(), 0.0);
    const double target = Uniform01(rng) * total;
    int pick = -1;
    double running = 0;
    for (int i = 0; i < n_ && (pick < 0 || running <= target); ++i) {
      if (nearest_sq[i] == 0) continue;
      running += nearest_sq[i];
      pick = i;  // rounding may leave target unreached: the last candidate stands
    }
    const int c = k_;
    AddCenter(Point(pick), 0);
    ForEachPoint([&](int i) {
      const double sq = SquaredDistanceDouble(Point(i), Center(c), d_);
      if (sq < nearest_sq[i]) {
        nearest_sq[i] = sq;
        assignment_[i] = c;  // a hint for the first scan
      }
    });
  }
}

void AdaptiveKMeansSolver::AddCenter(const float* row, int group) {
  centers_.insert(centers_.end(), row, row + d_);
  dirty_.push_back(1);  // a point, not yet a mean
  drift_.push_back(0);
  group_of_.push_back(group);
  group_centers_[group].push_back(k_);
  ++k_;
}

// Cuts every group over kMaxGroupSize, each new group copying its parent's
// per-point bounds (a bound for a set holds for its subsets).
void AdaptiveKMeansSolver::SplitLargeGroups() {
  const int old_groups = num_groups();
  std::vector<int> parent;
  for (int g = 0; g < num_groups(); ++g) {
    while (group_centers_[g].size() > kMaxGroupSize) {
      parent.push_back(g);
      SplitGroup(g);
    }
  }
  if (parent.empty() || group_lower_.empty()) return;
  const int groups = num_groups();
  std::vector<float> relaid(static_cast<size_t>(n_) * groups);
  ForEachPoint([&](int i) {
    const float* from = group_lower_.data() + static_cast<size_t>(i) * old_groups;
    float* to = relaid.data() + static_cast<size_t>(i) * groups;
    std::copy(from, from + old_groups, to);
    for (int g = old_groups; g < groups; ++g) to[g] = to[parent[g - old_groups]];
  });
  group_lower_.swap(relaid);
}

// Halves a group at the median of its centers along the coordinate where
// they spread most, so that groups stay compact.
void AdaptiveKMeansSolver::SplitGroup(int g) {
  std::vector<int>& centers = group_centers_[g];
  int widest = 0;
  float widest_range = -1;
  for (int t = 0; t < d_; ++t) {
    const auto [lo, hi] = std::minmax_element(centers.begin(), centers.end(),
                                              [&](int a, int b) { return Center(a)[t] < Center(b)[t]; });
    if (Center(*hi)[t] - Center(*lo)[t] > widest_range) {
      widest_range = Center(*hi)[t] - Center(*lo)[t];
      widest = t;
    }
  }
  std::stable_sort(centers.begin(), centers.end(),
                   [&](int a, int b) { return Center(a)[widest] < Center(b)[widest]; });
  std::vector<int> upper_half(centers.begin() + centers.size() / 2, centers.end());
  centers.resize(centers.size() / 2);
  std::sort(centers.begin(), centers.end());
  std::sort(upper_half.begin(), upper_half.end());
  const int added = num_groups();
  for (int j : upper_half) group_of_[j] = added;
  group_centers_.push_back(std::move(upper_half));
  group_drift_sum_.push_back(group_drift_sum_[g]);
}

// The first assignment to a fresh set of centers: full scans (every group
// bound unknown), starting from the hint in assignment_.
void AdaptiveKMeansSolver::AssignToAll() {
  SplitLargeGroups();
  group_lower_.assign(static_cast<size_t>(n_) * num_groups(), -kFloatMax);
  ForEachPoint([&](int i) {
    const int hint = assignment_[i];
    ScanGroups(i, hint, SquaredDistanceUpTo(Point(i), Center(hint), d_, kInfinity));
  });
  previous_assignment_ = assignment_;
}

// Finds the nearest center of point i, given its current center `own` at
// squared distance `own_sq`, visiting only the groups whose bound does not
// rule them out, and renews the bounds of the groups visited. Within a group a
// center is abandoned once it cannot be the group's nearest (or, when that is
// the best so far, its runner-up), which keeps the group's bound tight.
// (Skipping centers by their own small moves, Yinyang's local filter, was
// tried: it leaves group bounds loose, so points fail their tests every
// iteration, and was about 3x slower here.)
void AdaptiveKMeansSolver::ScanGroups(int i, int own, float own_sq) {
  const float* x = Point(i);
  float* bounds = GroupBounds(i);
  int best = own;
  float best_sq = own_sq;
  double best_distance = std::sqrt(own_sq);
  int best_group = -1;  // the group the best came from, if not own
  double best_group_first = 0;
  double best_group_second = 0;
  double lower = std::numeric_limits<double>::infinity();  // over the groups but best_group
  for (int g = 0; g < num_groups(); ++g) {
    const double group_lower = GroupLower(bounds[g], g);
    if (Down(group_lower) > best_distance) {
      lower = std::min(lower, group_lower);
      continue;
    }
    int first = -1;
    float first_sq = kInfinity;
    float second_sq = kInfinity;
    for (int j : group_centers_[g]) {
      if (j == own) continue;
      const float sq = SquaredDistanceUpTo(x, Center(j), d_, first_sq <= best_sq ? second_sq : first_sq);
      if (sq < first_sq) {  // centers are visited in ascending order: ties keep the lower index
        second_sq = first_sq;
        first_sq = sq;
        first = j;
      } else if (sq < second_sq) {
        second_sq = sq;
      }
    }
    const double first_bound = Down(std::sqrt(first_sq));
    bounds[g] = StoreGroupLower(first_bound, g);
    if (first >= 0 && (first_sq < best_sq || (first_sq == best_sq && first < best))) {
      if (best_group >= 0) lower = std::min(lower, best_group_first);
      best = first;
      best_sq = first_sq;
      best_distance = std::sqrt(first_sq);
      best_group = g;
      best_group_first = first_bound;
      best_group_second = Down(std::sqrt(second_sq));
    } else {
      lower = std::min(lower, first_bound);
    }
  }
  // The new center leaves its group's bound; a former center joins its own.
  if (best_group >= 0) {
    bounds[best_group] = StoreGroupLower(best_group_second, best_group);
    lower = std::min(lower, best_group_second);
  }
  if (best != own) {
    const double own_bound = Down(std::sqrt(own_sq));
    LowerGroupBound(bounds, group_of_[own], own_bound);
    lower = std::min(lower, own_bound);
  }
  assignment_[i] = best;
  upper_[i] = Up(best_distance);
  lower_[i] = lower;
}

// After the centers moved: the point keeps its center if the bounds, loosened
// by the moves, still prove it nearest; failing that, the distance to its own
// center is recomputed; failing that too, the groups are scanned.
void AdaptiveKMeansSolver::AssignPoint(int i) {
  const int own = assignment_[i];
  const double upper = upper_[i] + drift_[own];
  const double lower = lower_[i] - largest_drift_;
  lower_[i] = lower;
  if (Up(upper) < Down(lower)) {
    upper_[i] = upper;
    return;
  }
  const float own_sq = SquaredDistanceUpTo(Point(i), Center(own), d_, kInfinity);
  upper_[i] = Up(std::sqrt(own_sq));
  if (std::sqrt(own_sq) < Down(lower)) return;
  ScanGroups(i, own, own_sq);
}

void AdaptiveKMeansSolver::Assign() {
  ForEachPoint([&](int i) { AssignPoint(i); });
  MarkChanges();
}

// A cluster that gained or lost a point no longer has its mean as center.
void AdaptiveKMeansSolver::MarkChanges() {
  for (int i = 0; i < n_; ++i) {
    if (assignment_[i] == previous_assignment_[i]) continue;
    dirty_[previous_assignment_[i]] = 1;
    dirty_[assignment_[i]] = 1;
    previous_assignment_[i] = assignment_[i];
  }
}

// Counting sort of the points by center; within a center, ascending index,
// the order means and errors are summed in.
void AdaptiveKMeansSolver::BuildMembers() {
  member_start_.assign(k_ + 1, 0);
  for (int i = 0; i < n_; ++i) ++member_start_[assignment_[i] + 1];
  std::partial_sum(member_start_.begin(), member_start_.end(), member_start_.begin());
  members_.resize(n_);
  std::vector<int> fill(member_start_.begin(), member_start_.end() - 1);
  for (int i = 0; i < n_; ++i) members_[fill[assignment_[i]]++] = i;
}

void AdaptiveKMeansSolver::ComputePointErrors() {
  ForEachPoint([&](int i) { point_sq_[i] = SquaredDistanceDouble(Point(i), Center(assignment_[i]), d_); });
}

// One Lloyd update: each changed cluster's center becomes its members' mean,
// each empty one is re-seeded. Returns whether any center moved.
bool AdaptiveKMeansSolver::UpdateCenters() {
  BuildMembers();
  std::fill(drift_.begin(), drift_.end(), 0.0);
  const bool reseeded = ReseedEmptyClusters();
  std::vector<char> moved((k_ + kCentersPerTask - 1) / kCentersPerTask, 0);
  runner_.Run(static_cast<int>(moved.size()), [&](int task) {
    std::vector<double> sum(d_);
    const int end = std::min(k_, (task + 1) * kCentersPerTask);
    for (int j = task * kCentersPerTask; j < end; ++j) {
      if (UpdateMean(j, sum)) moved[task] = 1;
    }
  });
  std::fill(dirty_.begin(), dirty_.end(), 0);
  AccumulateDrifts();
  return reseeded || std::find(moved.begin(), moved.end(), 1) != moved.end();
}

// Recomputes a dirty, non-empty cluster's mean (double sums in member order,
// so unchanged clusters would get the same bits: skipping them is exact).
bool AdaptiveKMeansSolver::UpdateMean(int j, std::vector<double>& sum) {
  const int begin = member_start_[j];
  const int end = member_start_[j + 1];
  if (!dirty_[j] || begin == end) return false;
  SumMembers(j, sum);
  float* c = Center(j);
  double moved_sq = 0;
  for (int t = 0; t < d_; ++t) {
    const float mean = static_cast<float>(sum[t] / (end - begin));
    const double delta = static_cast<double>(mean) - c[t];
    moved_sq += delta * delta;
    c[t] = mean;
  }
  drift_[j] = Up(std::sqrt(moved_sq));
  return moved_sq > 0;
}

// Per dimension, the sum of cluster j's members in member order; eight
// dimensions at a time, kept in registers across the members.
void AdaptiveKMeansSolver::SumMembers(int j, std::vector<double>& sum) const {
  using Block = Eigen::Array<double, 8, 1>;
  using FloatBlock = Eigen::Array<float, 8, 1>;
  int t = 0;
  for (; t + 8 <= d_; t += 8) {
    Block block = Block::Zero();
    for (int m = member_start_[j]; m < member_start_[j + 1]; ++m) {
      block += Eigen::Map<const FloatBlock>(Point(members_[m]) + t).cast<double>();
    }
    Eigen::Map<Block>(sum.data() + t) = block;
  }
  for (; t < d_; ++t) {
    sum[t] = 0;
    for (int m = member_start_[j]; m < member_start_[j + 1]; ++m) sum[t] += Point(members_[m])[t];
  }
}

// Moves each empty cluster's center (in index order) onto the point farthest
// from its current center (lowest index on ties), skipping points already at
// a center and copies of points just chosen. Distances are taken before the
// update, to the centers the points were assigned to.
bool AdaptiveKMeansSolver::ReseedEmptyClusters() {
  std::vector<int> empty;
  for (int j = 0; j < k_; ++j) {
    if (member_start_[j] == member_start_[j + 1]) empty.push_back(j);
  }
  if (empty.empty()) return false;
  ComputePointErrors();
  std::vector<int> order(n_);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return point_sq_[a] > point_sq_[b]; });
  std::vector<int> chosen;
  for (int candidate : order) {
    if (chosen.size() == empty.size() || point_sq_[candidate] == 0) break;
    const float* x = Point(candidate);
    const bool copy = std::any_of(chosen.begin(), chosen.end(),
                                  [&](int p) { return std::equal(x, x + d_, Point(p)); });
    if (!copy) chosen.push_back(candidate);
  }
  for (size_t e = 0; e < chosen.size(); ++e) {
    float* c = Center(empty[e]);
    drift_[empty[e]] = Up(std::sqrt(SquaredDistanceDouble(Point(chosen[e]), c, d_)));
    std::copy(Point(chosen[e]), Point(chosen[e]) + d_, c);
  }
  return !chosen.empty();
}

// A group's bounds fall by the largest move among its centers, the global
// lower bound by the largest move of all.
void AdaptiveKMeansSolver::AccumulateDrifts() {
  largest_drift_ = 0;
  for (int g = 0; g < num_groups(); ++g) {
    double largest = 0;
    for (int j : group_centers_[g]) largest = std::max(largest, drift_[j]);
    group_drift_sum_[g] += largest;
    largest_drift_ = std::max(largest_drift_, largest);
  }
}

// Lloyd iterations from the current centers and (nearest) assignment, until
// no center moves or max_iterations; then the errors of the result.
void AdaptiveKMeansSolver::Lloyd() {
  for (int iteration = 0; iteration < params_.max_iterations; ++iteration) {
    if (!UpdateCenters()) break;
    Assign();
  }
  MaterializeBounds();
  DropEmptyClusters();
  ComputeClusterErrors();
}

// Folds the accumulated group drifts into the stored group bounds, so that
// centers and groups can be renumbered, added and split.
void AdaptiveKMeansSolver::MaterializeBounds() {
  const int groups = num_groups();
  ForEachPoint([&](int i) {
    float* bounds = GroupBounds(i);
    for (int g = 0; g < groups; ++g) bounds[g] = FloatBelow(GroupLower(bounds[g], g));
  });
  std::fill(group_drift_sum_.begin(), group_drift_sum_.end(), 0.0);
}

// Reached when max_iterations stops Lloyd right after a cluster lost its last
// point, or when no point was left to re-seed an empty cluster with (every
// point at a center). Keeps the order of the others, so ties still resolve
// the same way and every bound stays valid. A group left without centers
// stays, harmless.
void AdaptiveKMeansSolver::DropEmptyClusters() {
  BuildMembers();
  std::vector<int> renumber(k_, -1);
  int kept = 0;
  for (int j = 0; j < k_; ++j) {
    if (member_start_[j] == member_start_[j + 1]) continue;
    if (kept != j) {
      std::copy(Center(j), Center(j) + d_, Center(kept));
      dirty_[kept] = dirty_[j];
      group_of_[kept] = group_of_[j];
    }
    renumber[j] = kept++;
  }
  if (kept == k_) return;
  k_ = kept;
  centers_.resize(static_cast<size_t>(k_) * d_);
  dirty_.resize(k_);
  drift_.assign(k_, 0.0);
  group_of_.resize(k_);
  for (std::vector<int>& centers : group_centers_) {
    std::erase_if(centers, [&](int j) { return renumber[j] < 0; });
    for (int& j : centers) j = renumber[j];
  }
  for (int i = 0; i < n_; ++i) {
    assignment_[i] = renumber[assignment_[i]];
    previous_assignment_[i] = assignment_[i];
  }
  BuildMembers();
}

// RMS distance of each cluster's members to its center: the members' mean
// when Lloyd converged, else the center they were last assigned by.
void AdaptiveKMeansSolver::ComputeClusterErrors() {
  ComputePointErrors();
  errors_.assign(k_, 0.0);
  for (int j = 0; j < k_; ++j) {
    double sum = 0;
    for (int m = member_start_[j]; m < member_start_[j + 1]; ++m) sum += point_sq_[members_[m]];
    errors_[j] = std::sqrt(sum / (member_start_[j + 1] - member_start_[j]));
  }
}

// Up to `limit` of a cluster's members away from its center, farthest first
// (lowest index on ties), without repeating a point already listed.
std::vector<int> AdaptiveKMeansSolver::FarthestMembers(int cluster, int limit) const {
  std::vector<int> order;
  for (int m = member_start_[cluster]; m < member_start_[cluster + 1]; ++m) {
    if (point_sq_[members_[m]] > 0) order.push_back(members_[m]);
  }
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return point_sq_[a] > point_sq_[b]; });
  std::vector<int> distinct;
  for (int i : order) {
    if (distinct.size() == static_cast<size_t>(limit)) break;
    const float* x = Point(i);
    const bool copy = std::any_of(distinct.begin(), distinct.end(),
                                  [&](int p) { return std::equal(x, x + d_, Point(p)); });
    if (!copy) distinct.push_back(i);
  }
  return distinct;
}

// Adds up to `wanted` centers: the clusters over the bound, worst first, take
// turns giving their farthest remaining member. Returns how many were added.
int AdaptiveKMeansSolver::Grow(int wanted) {
  std::vector<int> bad;
  for (int j = 0; j < k_; ++j) {
    if (errors_[j] > params_.max_error) bad.push_back(j);
  }
  if (bad.empty()) return 0;
  std::stable_sort(bad.begin(), bad.end(), [&](int a, int b) { return errors_[a] > errors_[b]; });
  const int rounds = (wanted + static_cast<int>(bad.size()) - 1) / static_cast<int>(bad.size());
  std::vector<std::vector<int>> candidates;
  for (int j : bad) candidates.push_back(FarthestMembers(j, rounds));

  const int first_new = k_;
  for (int round = 0; round < rounds; ++round) {
    for (size_t b = 0; b < bad.size() && k_ - first_new < wanted; ++b) {
      if (round < static_cast<int>(candidates[b].size())) AddCenter(Point(candidates[b][round]), group_of_[bad[b]]);
    }
  }
  if (k_ == first_new) return 0;
  SplitLargeGroups();
  AssignToNewCenters(first_new);
  return k_ - first_new;
}

// Lower bounds of the distances from every old center to every new one
// (old-major), for the triangle inequality in AssignToNewCenter.
std::vector<double> AdaptiveKMeansSolver::NewCenterGaps(int first_new) const {
  const int added = k_ - first_new;
  std::vector<double> gaps(static_cast<size_t>(first_new) * added);
  runner_.Run((first_new + kCentersPerTask - 1) / kCentersPerTask, [&](int task) {
    const int end = std::min(first_new, (task + 1) * kCentersPerTask);
    for (int o = task * kCentersPerTask; o < end; ++o) {
      for (int j = first_new; j < k_; ++j) {
        const double gap = std::sqrt(SquaredDistanceDouble(Center(o), Center(j), d_));
        gaps[static_cast<size_t>(o) * added + j - first_new] = Down(gap);
      }
    }
  });
  return gaps;
}

// The old centers have not moved since the last assignment, so each point
// only needs comparing its own center with the new ones (which have higher
// indices, so lose ties); the new centers then enter their groups' bounds.
void AdaptiveKMeansSolver::AssignToNewCenters(int first_new) {
  const std::vector<double> gaps = NewCenterGaps(first_new);
  runner_.Run(num_point_tasks(), [&](int task) {
    std::vector<float> new_sq(k_ - first_new);
    const int end = std::min(n_, (task + 1) * kPointsPerTask);
    for (int i = task * kPointsPerTask; i < end; ++i) AssignToNewCenter(i, first_new, gaps, new_sq);
  });
  MarkChanges();
}

// `new_sq`: scratch for the squared distances to the new centers.
void AdaptiveKMeansSolver::AssignToNewCenter(int i, int first_new, const std::vector<double>& gaps,
                                             std::vector<float>& new_sq) {
  const float* x = Point(i);
  float* bounds = GroupBounds(i);
  const int own = assignment_[i];
  const float own_sq = SquaredDistanceUpTo(x, Center(own), d_, kInfinity);
  const double own_upper = Up(std::sqrt(own_sq));
  const double* gap = gaps.data() + static_cast<size_t>(own) * new_sq.size();
  int best = own;
  float best_sq = own_sq;
  double best_distance = std::sqrt(own_sq);
  for (int j = first_new; j < k_; ++j) {
    const int g = group_of_[j];
    const double group_lower = std::max(0.0, GroupLower(bounds[g], g));
    // Far from the own center (triangle inequality): neither the nearest
    // nor able to lower the group's bound.
    const double lower = gap[j - first_new] - own_upper;
    if (Down(lower) > best_distance && lower >= group_lower) {
      new_sq[j - first_new] = kInfinity;
      continue;
    }
    // Past both the best and the group's bound, a partial sum is as good.
    const float limit = std::max(best_sq, static_cast<float>(group_lower * group_lower));
    new_sq[j - first_new] = SquaredDistanceUpTo(x, Center(j), d_, limit);
    if (new_sq[j - first_new] < best_sq) {
      best = j;
      best_sq = new_sq[j - first_new];
      best_distance = std::sqrt(best_sq);
    }
  }
  for (int j = first_new; j < k_; ++j) {
    if (j != best) LowerGroupBound(bounds, group_of_[j], Down(std::sqrt(new_sq[j - first_new])));
  }
  if (best != own) LowerGroupBound(bounds, group_of_[own], Down(std::sqrt(own_sq)));
  double lower = std::numeric_limits<double>::infinity();
  for (int g = 0; g < num_groups(); ++g) lower = std::min(lower, GroupLower(bounds[g], g));
  assignment_[i] = best;
  upper_[i] = Up(best_distance);
  lower_[i] = lower;
}

Clustering AdaptiveKMeansSolver::Result() const {
  Clustering result;
  result.centers = Eigen::Map<const RowMatrixXf>(centers_.data(), k_, d_);
  result.assignment = assignment_;
  result.errors = errors_;
  result.max_error = *std::max_element(errors_.begin(), errors_.end());
  result.steps = steps_;
  return result;
}

}  // namespace

Clustering AdaptiveKMeans(const Eigen::Ref<const RowMatrixXf>& points, const AdaptiveKMeansParams& params) {
  MS_CHECK(points.rows() >= 1 && points.cols() >= 1) << "clustering " << points.rows() << " x " << points.cols() << " points";
  return AdaptiveKMeansSolver(points, params).Run();
}

namespace kmeans_internal {

Clustering LloydFrom(const Eigen::Ref<const RowMatrixXf>& points, const RowMatrixXf& centers,
                     const AdaptiveKMeansParams& params) {
  MS_CHECK(points.rows() >= 1 && centers.rows() >= 1 && centers.cols() == points.cols())
      << points.rows() << " x " << points.cols() << " points, " << centers.rows() << " x " << centers.cols() << " centers";
  return AdaptiveKMeansSolver(points, params).LloydFrom(centers);
}

}  // namespace kmeans_internal

}  // namespace motionsearch
