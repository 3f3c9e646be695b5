// Tests of Algorithm 2 (ScoreList, QuasiFailure), the propagation and the
// shard searcher. The core is a plain reference implementation, written from
// the paper and scoring.h's closures rather than from scoring.cc, that the
// fast code must agree with on many random inputs; then one test per case
// scoring.h closes, and a few properties of the score itself.
#include "common/search/scoring.h"

#include <algorithm>
#include <array>
#include <climits>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/types/span.h"
#include "common/body/features.h"
#include "common/body/hierarchy.h"
#include "common/index/encoded_motion.h"
#include "common/index/shard_index.h"
#include "common/library/pattern_library.h"
#include "common/library/salience.h"
#include "common/search/filter.h"
#include "common/search/query.h"
#include "common/search/searcher.h"
#include "gtest/gtest.h"

namespace motionsearch {

// What the tests read of a ShardSearcher beyond its answers.
class ShardSearcherPeer {
 public:
  // How many motions it has scored exactly, over every search so far.
  static uint64_t NumScored(const ShardSearcher& s) { return s.num_scored_.load(); }
  // Every motion's node bounds for a query, loose (posting lists) or tight.
  static std::vector<std::array<float, kNumBodyNodes>> NodeBounds(const ShardSearcher& s, const PreparedQuery& q,
                                                                   const SearchOptions& o, bool tight) {
    return s.NodeBoundsForTests(q, o, tight);
  }
  // Every motion's tight sum on each node that tightens (0 elsewhere), by
  // the reference scan of each list or by the batch pass over the node's
  // marked entries.
  static std::vector<std::array<double, kNumBodyNodes>> TightSums(const ShardSearcher& s, const PreparedQuery& q,
                                                                  const SearchOptions& o, bool batch) {
    return s.TightSumsForTests(q, o, batch);
  }
};

namespace {

using List = std::vector<int32_t>;

// ---------------------------------------------------------------------------
// The reference.
// ---------------------------------------------------------------------------

// A dissimilarity map that owns its values.
struct OwnedMap {
  int size = 0;
  std::vector<float> values;
  DissimilarityMap view() const { return {values.data(), size}; }
  float at(int a, int b) const { return values[static_cast<size_t>(a) * size + b]; }
};

bool QuasiEqual(const OwnedMap& map, int a, int b, float tolerance) { return map.at(a, b) <= tolerance; }

// Whether q[0, k) quasi-equals q[j - k, j) element by element.
bool IsQuasiBorder(const List& q, int j, int k, const OwnedMap& map, float tolerance) {
  for (int t = 0; t < k; ++t) {
    if (!QuasiEqual(map, q[t], q[j - k + t], tolerance)) return false;
  }
  return true;
}

// The KMP failure function by its definition: fail[j] is the length of the
// longest proper prefix of q[0, j) that is also (quasi-equal to) its suffix;
// fail[0] = -1. Brute force over every candidate length, longest first.
std::vector<int> ReferenceFailure(const List& q, const OwnedMap& map, float tolerance) {
  const int m = static_cast<int>(q.size());
  std::vector<int> fail(m + 1, 0);
  fail[0] = -1;
  for (int j = 1; j <= m; ++j) {
    for (int k = j - 1; k >= 1; --k) {
      if (IsQuasiBorder(q, j, k, map, tolerance)) {
        fail[j] = k;
        break;
      }
    }
  }
  return fail;
}

// The longest run of consecutive matches, from a log of the loop's steps:
// the motion position of every match, kMismatch for every mismatch.
constexpr int kMismatch = -1;
void LongestRun(const std::vector<int>& steps, int* begin, int* end) {
  *begin = *end = 0;
  for (size_t a = 0; a < steps.size();) {
    if (steps[a] == kMismatch) {
      ++a;
      continue;
    }
    size_t b = a;
    while (b < steps.size() && steps[b] != kMismatch) ++b;
    // steps[a, b) are matches at consecutive motion positions.
    if (static_cast<int>(b - a) > *end - *begin) {
      *begin = steps[a];
      *end = steps[b - 1] + 1;
    }
    a = b;
  }
}

// Algorithm 2, line by line (numbers are the paper's), with scoring.h's
// closures marked. Scores accumulate in double, in the same order of
// operations as the loop prescribes, so the result is exactly comparable.
ListScore ReferenceScoreList(const List& S, const List& Q, const OwnedMap& DM, float Weight, const MatchParams& p) {
  ListScore out;
  if (S.empty() || Q.empty()) return out;  // closure: no evidence scores 0
  const std::vector<int> nextval = ReferenceFailure(Q, DM, p.max_tolerance);  // 1
  const int length_s = static_cast<int>(S.size()), length_q = static_cast<int>(Q.size());
  // Closure: a query shorter than MinConNum needs only its own length.
  const int min_con_num = std::min(p.min_con_num, length_q);
  double Score = 0;                    // 2
  int MatchCount = 0, i = 0, j = 0;    // 2
  std::vector<int> steps;
  while (i < length_s) {                                  // 3
    if (DM.at(S[i], Q[j]) <= p.max_tolerance) {           // 4
      steps.push_back(i);
      MatchCount = MatchCount + 1, i = i + 1, j = j + 1;  // 5
      // Closure: past the end of the query, go on from its border; the
      // run (MatchCount) is not interrupted.
      if (j == length_q) j = nextval[length_q];
    } else {                                              // 6
      steps.push_back(kMismatch);
      MatchCount = 0;                                     // 7
      Score = Score - DM.at(S[i], Q[j]);                  // 8
      if (nextval[j] == -1) {                             // 9
        i = i + 1, j = 0;                                 // 10
      } else {                                            // 11
        j = nextval[j];                                   // 12
      }
    }
    if (MatchCount >= min_con_num) Score = Score + Weight;  // 15-16
  }
  Score = Score / length_s;  // 19
  out.score = static_cast<float>(Score);
  LongestRun(steps, &out.run_begin, &out.run_end);
  return out;
}

// kSubsequence the slow way: the same loop with a reward of 1 (with
// salience: the salience of the query pattern matched), each step's gain
// booked to the motion entry it compares (a reward to the entry just
// matched), then every region [a, b) tried. `matched_at[i]` is the query
// position entry i matched, or -1.
struct ReferenceRegions {
  std::vector<double> gains;
  std::vector<int> matched_at;
  double best = 0;
  int best_begin = 0, best_end = 0;
  double score = 0;  // min(1, best / self-gain)
};

// The reward of a match with query pattern `q`: its salience, or 1.
double ReferenceReward(int32_t q, const std::vector<double>& salience, const MatchParams& p) {
  return p.salience ? salience.at(q) : 1.0;
}

// By its definition: what a run over the whole query from its start gains,
// the rewards of the positions from the run's MinConNum-th match on.
double ReferenceSelfGain(const List& Q, const std::vector<double>& salience, const MatchParams& p) {
  if (Q.empty()) return 1;
  const int length_q = static_cast<int>(Q.size());
  double sum = 0;
  for (int j = std::min(p.min_con_num, length_q) - 1; j < length_q; ++j) sum += ReferenceReward(Q[j], salience, p);
  return sum;
}

ReferenceRegions ReferenceSubsequence(const List& S, const List& Q, const OwnedMap& DM, const MatchParams& p,
                                      const std::vector<double>& salience) {
  ReferenceRegions out;
  if (S.empty() || Q.empty()) return out;
  const std::vector<int> nextval = ReferenceFailure(Q, DM, p.max_tolerance);
  const int length_s = static_cast<int>(S.size()), length_q = static_cast<int>(Q.size());
  const int min_con_num = std::min(p.min_con_num, length_q);
  out.gains.assign(length_s, 0.0);
  out.matched_at.assign(length_s, -1);
  int MatchCount = 0, i = 0, j = 0;
  while (i < length_s) {
    int booked = i, compared = j;
    if (DM.at(S[i], Q[j]) <= p.max_tolerance) {
      out.matched_at[i] = j;
      MatchCount = MatchCount + 1, i = i + 1, j = j + 1;
      if (j == length_q) j = nextval[length_q];
    } else {
      MatchCount = 0;
      out.gains[i] -= DM.at(S[i], Q[j]);
      if (nextval[j] == -1) {
        i = i + 1, j = 0;
      } else {
        j = nextval[j];
      }
    }
    if (MatchCount >= min_con_num) out.gains[booked] += ReferenceReward(Q[compared], salience, p);
  }
  for (int a = 0; a < length_s; ++a) {
    double sum = 0;
    for (int b = a; b < length_s; ++b) {
      sum += out.gains[b];
      if (sum > out.best + 1e-12) {
        out.best = sum;
        out.best_begin = a;
        out.best_end = b + 1;
      }
    }
  }
  out.score = std::min(1.0, out.best / ReferenceSelfGain(Q, salience, p));
  return out;
}

// Propagation by explicit recursion over the tree: a leaf keeps its own
// score; a parent mixes its own with the mean of its (propagated) children.
// In double, so it differs from the float implementation by rounding only.
double ReferencePropagated(BodyNode node, const std::array<float, kNumBodyNodes>& own, double alpha) {
  double sum = 0;
  int count = 0;
  for (int c = 0; c < kNumBodyNodes; ++c) {
    if (NodeParent(NodeAt(c)) == node) {
      sum += ReferencePropagated(NodeAt(c), own, alpha);
      ++count;
    }
  }
  const double mine = own[NodeIndex(node)];
  return count == 0 ? mine : alpha * mine + (1 - alpha) * sum / count;
}

std::array<double, kNumBodyNodes> ReferencePropagate(const std::array<float, kNumBodyNodes>& own, float alpha) {
  std::array<double, kNumBodyNodes> out;
  for (int n = 0; n < kNumBodyNodes; ++n) out[n] = ReferencePropagated(NodeAt(n), own, alpha);
  return out;
}

// Float against double: the implementation sums children in float, in
// another order, and divides differently; scores are O(1), so a few float
// ulps are well under this.
constexpr double kPropagationTolerance = 1e-6;

// ---------------------------------------------------------------------------
// Random inputs.
// ---------------------------------------------------------------------------

// Symmetric, zero diagonal, values in [0, 1]; about `near` of the
// off-diagonal pairs are quasi-equal (some exactly at the tolerance, to
// exercise "<="). Quasi-equality so made is rarely transitive.
OwnedMap RandomMap(int k, double near, float tolerance, std::mt19937& rng) {
  OwnedMap map;
  map.size = k;
  map.values.assign(static_cast<size_t>(k) * k, 0.f);
  std::uniform_real_distribution<float> unit(0.f, 1.f);
  for (int a = 0; a < k; ++a) {
    for (int b = a + 1; b < k; ++b) {
      float d;
      const float r = unit(rng);
      if (r < near * 0.2) {
        d = tolerance;
      } else if (r < near) {
        d = unit(rng) * tolerance;
      } else {
        d = tolerance + unit(rng) * (1 - tolerance);
        if (d <= tolerance) d = 1;  // stay out of the quasi-equal range
      }
      map.values[static_cast<size_t>(a) * k + b] = map.values[static_cast<size_t>(b) * k + a] = d;
    }
  }
  return map;
}

int Uniform(std::mt19937& rng, int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); }

// A query of up to `max_len` patterns out of `k`; sometimes periodic, so it
// has long borders.
List RandomQuery(int k, int max_len, std::mt19937& rng) {
  const int len = Uniform(rng, 0, max_len);
  List q(len);
  const int period = Uniform(rng, 1, 4);
  const bool periodic = Uniform(rng, 0, 2) == 0;
  for (int t = 0; t < len; ++t) q[t] = periodic && t >= period ? q[t - period] : Uniform(rng, 0, k - 1);
  return q;
}

// A motion of up to `max_len` patterns made of random patterns and pieces
// of the query (prefixes and whole copies), so that runs, whole matches and
// repeats all happen.
List RandomMotion(const List& q, int k, int max_len, std::mt19937& rng) {
  const int len = Uniform(rng, 0, max_len);
  List s;
  while (static_cast<int>(s.size()) < len) {
    const int what = Uniform(rng, 0, 3);
    if (what == 0 || q.empty()) {
      s.push_back(Uniform(rng, 0, k - 1));
    } else {
      const int piece = what == 1 ? Uniform(rng, 1, static_cast<int>(q.size())) : static_cast<int>(q.size());
      s.insert(s.end(), q.begin(), q.begin() + piece);
    }
  }
  s.resize(len);
  return s;
}

MatchParams RandomParams(std::mt19937& rng, MatchMode mode = MatchMode::kWhole) {
  MatchParams p;
  p.mode = mode;
  p.min_con_num = Uniform(rng, 1, 7);
  p.alpha = std::uniform_real_distribution<float>(0.f, 1.f)(rng);
  return p;  // max_tolerance stays the paper's 0.02
}

// Salience weights of `k` patterns as a library gives them: PatternSalience
// of skewed counts (some patterns common, some rare).
std::vector<double> RandomSalience(int k, std::mt19937& rng) {
  std::vector<uint32_t> counts(k);
  for (uint32_t& c : counts) c = Uniform(rng, 0, 2) == 0 ? Uniform(rng, 200, 1000) : Uniform(rng, 1, 20);
  return PatternSalience(counts);
}

float RandomWeight(std::mt19937& rng) {
  const int r = Uniform(rng, 0, 4);
  if (r == 0) return 0.f;
  if (r == 1) return 1.f;
  return std::uniform_real_distribution<float>(0.f, 2.f)(rng);
}

std::string Show(const List& l) {
  std::string s = "[";
  for (size_t t = 0; t < l.size(); ++t) s += absl::StrFormat("%s%d", t ? " " : "", l[t]);
  return s + "]";
}

// The score in hexadecimal, so that equal strings mean equal bits.
std::string Show(const ListScore& s) { return absl::StrFormat("%a over [%d, %d)", s.score, s.run_begin, s.run_end); }

// ---------------------------------------------------------------------------
// Property tests of the scorer against the reference.
// ---------------------------------------------------------------------------

TEST(QuasiFailureTest, MatchesBruteForceBordersOnRandomQueries) {
  std::mt19937 rng(11);
  const float tol = MatchParams().max_tolerance;
  for (int trial = 0; trial < 5000; ++trial) {
    const OwnedMap map = RandomMap(Uniform(rng, 1, 6), 0.4, tol, rng);
    const List q = RandomQuery(map.size, 30, rng);
    ASSERT_EQ(QuasiFailure(q, map.view(), tol), ReferenceFailure(q, map, tol)) << "query " << Show(q);
  }
}

// The smallest case where KMP's incremental construction goes wrong under
// quasi-equality: 0~1 and 1~2 but not 0~2. Extending the border [0 1] of
// [0 1 2] fails at 2 vs 0, the construction falls back to the border of that
// border, [0], and extends it with 1~0 into [0 1] — which is no border of
// [0 1 2 0]: its suffix [2 0] starts 0.9 away from 0.
TEST(QuasiFailureTest, LinksOnlyToTrueBordersWhenQuasiEqualityIsNotTransitive) {
  OwnedMap map{3, {0.f, 0.01f, 0.9f,  //
                   0.01f, 0.f, 0.015f,  //
                   0.9f, 0.015f, 0.f}};
  const List q = {0, 1, 2, 0};
  EXPECT_EQ(QuasiFailure(q, map.view(), 0.02f), (std::vector<int>{-1, 0, 1, 2, 1}));
}

TEST(ScoreListTest, MatchesReferenceOnRandomInputs) {
  std::mt19937 rng(7);
  int rewarded = 0, wrapped = 0, mismatched = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    const MatchParams params = RandomParams(rng);
    const OwnedMap map = RandomMap(Uniform(rng, 1, 6), Uniform(rng, 0, 1) ? 0.3 : 0.0, params.max_tolerance, rng);
    const List q = RandomQuery(map.size, 30, rng);
    const List s = RandomMotion(q, map.size, 60, rng);
    const float weight = RandomWeight(rng);
    const std::vector<int> fail = QuasiFailure(q, map.view(), params.max_tolerance);
    const ListScore ref = ReferenceScoreList(s, q, map, weight, params);
    const std::string input = absl::StrFormat("motion %s query %s weight %g min_con_num %d", Show(s), Show(q), weight,
                                              params.min_con_num);
    // The loop alone, given the reference's links: tells a loop bug from a
    // QuasiFailure bug.
    ASSERT_EQ(Show(ScoreList(s, q, ReferenceFailure(q, map, params.max_tolerance), map.view(), weight, params)),
              Show(ref))
        << input;
    // Same operations in the same order as the reference: equal to the bit.
    const ListScore fast = ScoreList(s, q, fail, map.view(), weight, params);
    ASSERT_EQ(Show(fast), Show(ref)) << input;
    // The table-driven entry point the searcher uses.
    const ListScore table = ScoreListWithTable(s, MakeQueryTable(q, map.view()), {}, fail, weight, params);
    ASSERT_EQ(Show(table), Show(ref)) << input;
    const int run = ref.run_end - ref.run_begin;
    if (run >= std::min<int>(params.min_con_num, q.size()) && run > 0) ++rewarded;
    if (!q.empty() && run > static_cast<int>(q.size())) ++wrapped;
    if (run < static_cast<int>(s.size())) ++mismatched;
  }
  // The inputs did exercise what matters.
  EXPECT_GT(rewarded, 5000);
  EXPECT_GT(wrapped, 1000);
  EXPECT_GT(mismatched, 5000);
}

// kSubsequence against brute force: the similarity, and a region whose gains
// sum to the best any region reaches, with the query positions it met.
// With and without salience.
TEST(ScoreListTest, SubsequenceMatchesBruteForceRegionsOnRandomInputs) {
  std::mt19937 rng(23);
  int perfect = 0, partial = 0, none = 0, salient = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    MatchParams params = RandomParams(rng, MatchMode::kSubsequence);
    params.salience = Uniform(rng, 0, 1) == 1;
    const OwnedMap map = RandomMap(Uniform(rng, 1, 6), Uniform(rng, 0, 1) ? 0.3 : 0.0, params.max_tolerance, rng);
    const std::vector<double> salience = RandomSalience(map.size, rng);
    const List q = RandomQuery(map.size, 30, rng);
    const List s = RandomMotion(q, map.size, 60, rng);
    const float weight = RandomWeight(rng);  // no effect on the similarity
    const std::vector<int> fail = QuasiFailure(q, map.view(), params.max_tolerance);
    const ReferenceRegions ref = ReferenceSubsequence(s, q, map, params, salience);
    const ListScore fast =
        ScoreListWithTable(s, MakeQueryTable(q, map.view()), QueryRewards(q, salience, params), fail, weight, params);
    const std::string input = absl::StrFormat("motion %s query %s min_con_num %d salience %d", Show(s), Show(q),
                                              params.min_con_num, params.salience);
    ASSERT_NEAR(fast.score, ref.score, 1e-6) << input;
    ASSERT_EQ(Show(ScoreList(s, q, fail, map.view(), weight, params, salience)), Show(fast)) << input;
    ASSERT_GE(fast.score, 0.f);
    ASSERT_LE(fast.score, 1.f);
    if (ref.best <= 0) {
      EXPECT_EQ(fast.region_end, fast.region_begin) << input;
      ++none;
      continue;
    }
    double sum = 0;
    int qb = INT_MAX, qe = 0;
    for (int i = fast.region_begin; i < fast.region_end; ++i) {
      sum += ref.gains[i];
      if (ref.matched_at[i] >= 0) {
        qb = std::min(qb, ref.matched_at[i]);
        qe = std::max(qe, ref.matched_at[i] + 1);
      }
    }
    ASSERT_NEAR(sum, ref.best, 1e-9) << input << " region " << fast.region_begin << ":" << fast.region_end;
    EXPECT_EQ(fast.query_begin, qb) << input;
    EXPECT_EQ(fast.query_end, qe) << input;
    ++(fast.score == 1.f ? perfect : partial);
    if (params.salience && fast.score > 0 && fast.score < 1) ++salient;
  }
  EXPECT_GT(perfect, 2000);
  EXPECT_GT(partial, 2000);
  EXPECT_GT(none, 500);
  EXPECT_GT(salient, 1000);
}

TEST(PropagateTest, MatchesRecursiveReference) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> score(-1.f, 2.f), unit(0.f, 1.f);
  for (int trial = 0; trial < 2000; ++trial) {
    std::array<float, kNumBodyNodes> own;
    for (float& v : own) v = Uniform(rng, 0, 4) == 0 ? 0.f : score(rng);
    const float alpha = trial == 0 ? 0.5f : unit(rng);
    const std::array<float, kNumBodyNodes> fast = Propagate(own, alpha);
    const std::array<double, kNumBodyNodes> ref = ReferencePropagate(own, alpha);
    for (int n = 0; n < kNumBodyNodes; ++n) {
      ASSERT_NEAR(fast[n], ref[n], kPropagationTolerance) << NodeName(NodeAt(n)) << " alpha " << alpha;
    }
  }
}

TEST(PropagateTest, LeavesKeepTheirScoreAndParentsMixEvenly) {
  std::array<float, kNumBodyNodes> own{};
  own[NodeIndex(BodyNode::kRightLeg)] = 0.4f;
  own[NodeIndex(BodyNode::kRightFoot)] = 0.8f;
  own[NodeIndex(BodyNode::kRightLegFoot)] = 1.0f;
  const std::array<float, kNumBodyNodes> out = Propagate(own, 0.5f);
  EXPECT_FLOAT_EQ(out[NodeIndex(BodyNode::kRightLeg)], 0.4f);
  EXPECT_FLOAT_EQ(out[NodeIndex(BodyNode::kRightFoot)], 0.8f);
  // The paper's example: 0.5 * own + 0.5 * (1/2 * foot + 1/2 * leg).
  EXPECT_FLOAT_EQ(out[NodeIndex(BodyNode::kRightLegFoot)], 0.5f * 1.0f + 0.5f * 0.6f);
  // lower_body: 0.5 * 0 + 0.5 * mean(left_leg_foot = 0, right_leg_foot = 0.8).
  EXPECT_FLOAT_EQ(out[NodeIndex(BodyNode::kLowerBody)], 0.2f);
  // whole_body: 0.5 * 0 + 0.5 * mean(upper_body = 0, lower_body = 0.2).
  EXPECT_FLOAT_EQ(out[NodeIndex(BodyNode::kWholeBody)], 0.05f);
}

// ---------------------------------------------------------------------------
// End to end: a synthetic library and shard, searched, against a ranking
// computed from the reference.
// ---------------------------------------------------------------------------

// A projection with the given dims (the searcher never applies it; the
// library only checks the dims fit).
Pca FakePca(int in, int out) {
  Pca p;
  p.mean = Eigen::VectorXf::Zero(in);
  p.components = Eigen::MatrixXf::Identity(in, out);
  p.variances = Eigen::VectorXf::Ones(out);
  p.total_variance = in;
  return p;
}

// Per node, 3..8 patterns in 2-D: short chains of points about one
// quasi-tolerance apart, so neighbours in a chain are often quasi-equal
// and their ends are not.
// `min_k` to `max_k` patterns per node: the few of the default make most
// patterns quasi-match some query position; many make most match none.
PatternLibrary SyntheticLibrary(std::mt19937& rng, int min_k = 3, int max_k = 8) {
  std::uniform_real_distribution<float> unit(0.f, 1.f);
  std::array<NodeModel, kNumBodyNodes> nodes;
  for (int n = 0; n < kNumBodyNodes; ++n) {
    NodeModel& m = nodes[n];
    m.frame_pca = FakePca(NodeColumns(NodeAt(n), IndexParams().features).count, 2);
    m.reference_length = 4;
    m.segment_pca = FakePca(m.reference_length * 2, 2);
    const int k = Uniform(rng, min_k, max_k);
    m.patterns.resize(k, 2);
    for (int p = 0; p < k;) {
      const float x = unit(rng), y = unit(rng);
      for (int c = Uniform(rng, 1, 3); c > 0 && p < k; --c, ++p) {
        m.patterns(p, 0) = x + 0.015f * c;
        m.patterns(p, 1) = y;
      }
    }
    // Skewed counts, so salience weighs patterns very differently.
    for (int p = 0; p < k; ++p) m.pattern_counts.push_back(Uniform(rng, 0, 1) ? Uniform(rng, 100, 900) : Uniform(rng, 1, 9));
  }
  absl::StatusOr<PatternLibrary> lib = PatternLibrary::Create(IndexParams(), std::move(nodes));
  EXPECT_TRUE(lib.ok()) << lib.status();
  return *std::move(lib);
}

// Segments of random lengths covering the take, one pattern each.
std::vector<PatternEntry> Segments(const List& patterns, int num_frames, std::mt19937& rng) {
  std::vector<PatternEntry> out;
  const int n = static_cast<int>(patterns.size());
  // n - 1 distinct cut points in (0, num_frames).
  std::vector<int> cuts(num_frames - 1);
  std::iota(cuts.begin(), cuts.end(), 1);
  std::shuffle(cuts.begin(), cuts.end(), rng);
  cuts.resize(std::max(0, n - 1));
  std::sort(cuts.begin(), cuts.end());
  cuts.insert(cuts.begin(), 0);
  cuts.push_back(num_frames);
  for (int t = 0; t < n; ++t) out.push_back({patterns[t], cuts[t], cuts[t + 1]});
  return out;
}

// ~50 takes, sorted by id. Every node's list mixes random patterns with
// pieces of `source`'s lists, so some takes resemble the source strongly.
std::vector<EncodedMotion> SyntheticMotions(const PatternLibrary& lib, std::mt19937& rng) {
  const int count = Uniform(rng, 45, 55);
  std::array<List, kNumBodyNodes> source;
  for (int n = 0; n < kNumBodyNodes; ++n) source[n] = RandomQuery(lib.num_patterns(NodeAt(n)), 20, rng);
  std::vector<EncodedMotion> motions(count);
  for (int i = 0; i < count; ++i) {
    EncodedMotion& m = motions[i];
    m.info.id = absl::StrFormat("take-%03d", i);
    m.info.source_path = "/data/" + m.info.id + ".bvh";
    m.info.fps = 30;
    m.info.num_frames = 200;
    for (int n = 0; n < kNumBodyNodes; ++n) {
      const int k = lib.num_patterns(NodeAt(n));
      const List l = Uniform(rng, 0, 9) == 0 ? List{} : RandomMotion(source[n], k, 40, rng);
      m.lists[n] = Segments(l, m.info.num_frames, rng);
    }
  }
  return motions;
}

// The query: part of one take, or of none (random lists).
EncodedQuery SyntheticQuery(const PatternLibrary& lib, const std::vector<EncodedMotion>& motions, std::mt19937& rng) {
  if (Uniform(rng, 0, 3) == 0) {
    EncodedQuery q;
    for (int n = 0; n < kNumBodyNodes; ++n) q.lists[n] = RandomQuery(lib.num_patterns(NodeAt(n)), 30, rng);
    return q;
  }
  const EncodedMotion& m = motions[Uniform(rng, 0, static_cast<int>(motions.size()) - 1)];
  const int begin = Uniform(rng, 0, m.info.num_frames - 1);
  absl::StatusOr<EncodedQuery> q = QueryFromEncoded(m, FrameRange{begin, Uniform(rng, begin + 1, m.info.num_frames)});
  EXPECT_TRUE(q.ok()) << q.status();
  return *q;
}

OwnedMap LibraryMap(const PatternLibrary& lib, BodyNode n) {
  OwnedMap map;
  map.size = lib.num_patterns(n);
  for (int a = 0; a < map.size; ++a) {
    for (int b = 0; b < map.size; ++b) map.values.push_back(lib.Dissimilarity(n, a, b));
  }
  return map;
}

struct ReferenceHit {
  std::string id;
  double score = 0;
  std::array<double, kNumBodyNodes> node_scores{};
  FrameRange frames;
  FrameRange query_frames;
};

// kSubsequence's node score of motion list `s`, outside the entries that
// overlap `excluded` when given: the better side, each side scored alone.
// Sets `region` (list positions) and `qrange` (query positions).
double ReferenceNodeSimilarity(const std::vector<PatternEntry>& entries, const List& q, const OwnedMap& map,
                               const std::vector<double>& salience, const MatchParams& p, const FrameRange* excluded,
                               std::pair<int, int>* region, std::pair<int, int>* qrange) {
  List all;
  for (const PatternEntry& e : entries) all.push_back(e.pattern);
  std::vector<std::pair<int, int>> sides = {{0, static_cast<int>(all.size())}};
  if (excluded != nullptr) {
    int a = 0;
    while (a < static_cast<int>(entries.size()) && entries[a].end <= excluded->begin) ++a;
    int b = a;
    while (b < static_cast<int>(entries.size()) && entries[b].begin < excluded->end) ++b;
    sides = {{0, a}, {b, static_cast<int>(all.size())}};
  }
  double best = -1;
  for (auto [from, to] : sides) {
    const ReferenceRegions r = ReferenceSubsequence(List(all.begin() + from, all.begin() + to), q, map, p, salience);
    if (r.score <= best) continue;
    best = r.score;
    *region = {from + r.best_begin, from + r.best_end};
    int qb = INT_MAX, qe = 0;
    for (int i = r.best_begin; i < r.best_end; ++i) {
      if (r.matched_at[i] >= 0) qb = std::min(qb, r.matched_at[i]), qe = std::max(qe, r.matched_at[i] + 1);
    }
    *qrange = {qb, qe};
  }
  return best;
}

// Algorithm 1 the slow way: every take, every active node, the reference
// scorer and propagation; ranked by score, then id.
std::vector<ReferenceHit> ReferenceSearch(const PatternLibrary& lib, const std::vector<EncodedMotion>& motions,
                                          const EncodedQuery& query, const SearchOptions& options) {
  std::array<OwnedMap, kNumBodyNodes> maps;
  for (int n = 0; n < kNumBodyNodes; ++n) maps[n] = LibraryMap(lib, NodeAt(n));
  // Nodes from the top of the tree down: where a hit's frames come from.
  std::vector<int> top_down(kNumBodyNodes);
  std::iota(top_down.begin(), top_down.end(), 0);
  std::stable_sort(top_down.begin(), top_down.end(),
                   [](int a, int b) { return NodeLevel(NodeAt(a)) < NodeLevel(NodeAt(b)); });
  const bool whole = options.match.mode == MatchMode::kWhole;
  // The query's whole extent, over the active nodes that know their frames.
  FrameRange query_extent{0, 0};
  bool any_frames = false;
  for (int n = 0; n < kNumBodyNodes; ++n) {
    const bool active = options.weights[n] > 0 && (whole || !query.lists[n].empty());
    if (!active || query.frames[n].empty()) continue;
    const FrameRange f{query.frames[n].front().begin, query.frames[n].back().end};
    query_extent = any_frames ? FrameRange{std::min(query_extent.begin, f.begin), std::max(query_extent.end, f.end)} : f;
    any_frames = true;
  }
  std::vector<ReferenceHit> hits;
  for (const EncodedMotion& m : motions) {
    if (std::count(options.exclude_ids.begin(), options.exclude_ids.end(), m.info.id)) continue;
    const FrameRange* excluded = nullptr;
    for (const SearchOptions::ExcludedRegion& r : options.exclude_regions) {
      if (r.motion_id == m.info.id) excluded = &r.frames;
    }
    if (whole && excluded != nullptr) continue;
    std::array<float, kNumBodyNodes> own{}, weights{};
    std::array<std::pair<int, int>, kNumBodyNodes> region{}, qrange{};
    for (int n = 0; n < kNumBodyNodes; ++n) {
      if (options.weights[n] <= 0) continue;  // a switched-off node scores 0
      List s;
      for (const PatternEntry& e : m.lists[n]) s.push_back(e.pattern);
      if (whole) {
        const ListScore r = ReferenceScoreList(s, query.lists[n], maps[n], options.weights[n], options.match);
        own[n] = r.score;
        region[n] = {r.run_begin, r.run_end};
        weights[n] = options.weights[n];
      } else {
        own[n] = static_cast<float>(ReferenceNodeSimilarity(m.lists[n], query.lists[n], maps[n],
                                                            lib.Salience(NodeAt(n)), options.match, excluded,
                                                            &region[n], &qrange[n]));
        weights[n] = query.lists[n].empty() ? 0.f : options.weights[n];
      }
    }
    ReferenceHit hit;
    hit.id = m.info.id;
    if (whole) {
      hit.node_scores = ReferencePropagate(own, options.match.alpha);
    } else {
      std::array<float, kNumBodyNodes> weighted;
      for (int n = 0; n < kNumBodyNodes; ++n) weighted[n] = weights[n] * own[n];
      const std::array<double, kNumBodyNodes> reached = ReferencePropagate(weighted, options.match.alpha);
      const std::array<double, kNumBodyNodes> perfect = ReferencePropagate(weights, options.match.alpha);
      for (int n = 0; n < kNumBodyNodes; ++n) hit.node_scores[n] = perfect[n] > 0 ? reached[n] / perfect[n] : 0;
    }
    hit.score = hit.node_scores[NodeIndex(BodyNode::kWholeBody)];
    hit.frames = {0, m.info.num_frames};
    hit.query_frames = query_extent;
    for (int n : top_down) {
      if (weights[n] > 0 && region[n].second > region[n].first) {
        hit.frames = {m.lists[n][region[n].first].begin, m.lists[n][region[n].second - 1].end};
        if (!whole) {
          const auto& qf = query.frames[n];
          hit.query_frames = qf.empty() ? FrameRange{} : FrameRange{qf[qrange[n].first].begin, qf[qrange[n].second - 1].end};
        }
        break;
      }
    }
    hits.push_back(hit);
  }
  std::sort(hits.begin(), hits.end(), [](const ReferenceHit& a, const ReferenceHit& b) {
    return a.score != b.score ? a.score > b.score : a.id < b.id;
  });
  return hits;
}

SearchOptions RandomOptions(const std::vector<EncodedMotion>& motions, std::mt19937& rng) {
  SearchOptions options;
  options.match = RandomParams(rng, Uniform(rng, 0, 1) ? MatchMode::kWhole : MatchMode::kSubsequence);
  // Salience in two of three subsequence searches (kWhole never has it).
  options.match.salience = options.match.mode == MatchMode::kSubsequence && Uniform(rng, 0, 2) > 0;
  if (Uniform(rng, 0, 1)) {
    for (float& w : options.weights) w = RandomWeight(rng);
  }
  if (Uniform(rng, 0, 2) == 0) options.exclude_ids.push_back(motions[Uniform(rng, 0, motions.size() - 1)].info.id);
  if (Uniform(rng, 0, 2) == 0) {
    const EncodedMotion& m = motions[Uniform(rng, 0, motions.size() - 1)];
    const int begin = Uniform(rng, 0, m.info.num_frames - 1);
    options.exclude_regions.push_back({m.info.id, {begin, Uniform(rng, begin + 1, m.info.num_frames)}});
  }
  return options;
}

ShardIndex MakeShard(std::vector<EncodedMotion> motions, int shard, int num_shards) {
  ShardIndex s;
  s.library_id = "synthetic";
  s.shard = shard;
  s.num_shards = num_shards;
  s.motions = std::move(motions);
  return s;
}

// Equal hits: everything but the shard they came from.
void ExpectSameHits(const std::vector<SearchHit>& a, const std::vector<SearchHit>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t r = 0; r < a.size(); ++r) {
    EXPECT_EQ(a[r].motion_id, b[r].motion_id) << "rank " << r;
    EXPECT_EQ(a[r].score, b[r].score) << "rank " << r;
    EXPECT_EQ(a[r].node_scores, b[r].node_scores) << "rank " << r;
    EXPECT_EQ(a[r].frames.begin, b[r].frames.begin) << "rank " << r;
    EXPECT_EQ(a[r].frames.end, b[r].frames.end) << "rank " << r;
    EXPECT_EQ(a[r].query_frames, b[r].query_frames) << "rank " << r;
    EXPECT_EQ(a[r].source_path, b[r].source_path) << "rank " << r;
  }
}

TEST(ShardSearcherTest, RanksAsBruteForceReference) {
  std::mt19937 rng(5);
  int self_matches = 0;
  for (int trial = 0; trial < 40; ++trial) {
    SCOPED_TRACE(trial);
    const PatternLibrary lib = SyntheticLibrary(rng);
    const std::vector<EncodedMotion> motions = SyntheticMotions(lib, rng);
    const EncodedQuery query = SyntheticQuery(lib, motions, rng);
    SearchOptions options = RandomOptions(motions, rng);
    options.top_n = 1000;  // everything
    const ShardSearcher searcher(&lib, MakeShard(motions, 0, 1));
    const std::vector<SearchHit> hits = searcher.Search(query, options);
    const std::vector<ReferenceHit> ref = ReferenceSearch(lib, motions, query, options);
    ASSERT_EQ(hits.size(), ref.size());
    if (ref[0].score > 0) ++self_matches;
    for (size_t r = 0; r < ref.size(); ++r) {
      ASSERT_EQ(hits[r].motion_id, ref[r].id) << "rank " << r;
      EXPECT_NEAR(hits[r].score, ref[r].score, kPropagationTolerance) << ref[r].id;
      EXPECT_EQ(hits[r].score, hits[r].node_scores[NodeIndex(BodyNode::kWholeBody)]);
      for (int n = 0; n < kNumBodyNodes; ++n) {
        EXPECT_NEAR(hits[r].node_scores[n], ref[r].node_scores[n], kPropagationTolerance)
            << ref[r].id << " " << NodeName(NodeAt(n));
      }
      EXPECT_EQ(hits[r].frames.begin, ref[r].frames.begin) << ref[r].id;
      EXPECT_EQ(hits[r].frames.end, ref[r].frames.end) << ref[r].id;
      EXPECT_EQ(hits[r].query_frames, ref[r].query_frames) << ref[r].id;
      EXPECT_EQ(hits[r].source_path, "/data/" + ref[r].id + ".bvh");
    }
    // top_n cuts the same ranking.
    options.top_n = 7;
    const std::vector<SearchHit> top = searcher.Search(query, options);
    ASSERT_EQ(top.size(), 7u);
    for (size_t r = 0; r < top.size(); ++r) EXPECT_EQ(top[r].motion_id, ref[r].id);
  }
  // Most queries are cut from a take, which then matches something well.
  EXPECT_GT(self_matches, 20);
}

// What the cluster coordinator relies on: the top N of every shard's top N
// is the top N of one big shard.
TEST(ShardSearcherTest, MergedShardsGiveTheSameTopNAsOneShard) {
  std::mt19937 rng(9);
  constexpr int kShards = 3;
  for (int trial = 0; trial < 40; ++trial) {
    SCOPED_TRACE(trial);
    const PatternLibrary lib = SyntheticLibrary(rng);
    const std::vector<EncodedMotion> motions = SyntheticMotions(lib, rng);
    const EncodedQuery query = SyntheticQuery(lib, motions, rng);
    SearchOptions options = RandomOptions(motions, rng);
    options.top_n = std::vector<int>{1, 5, 10, 30, 100}[trial % 5];
    const ShardSearcher whole(&lib, MakeShard(motions, 0, 1));
    std::array<std::vector<EncodedMotion>, kShards> parts;
    for (const EncodedMotion& m : motions) parts[ShardOf(m.info.id, kShards)].push_back(m);  // stays sorted
    std::vector<std::vector<SearchHit>> lists;
    for (int s = 0; s < kShards; ++s) {
      const ShardSearcher shard(&lib, MakeShard(parts[s], s, kShards));
      lists.push_back(shard.Search(query, options));
      for (const SearchHit& h : lists.back()) EXPECT_EQ(h.shard, s);
    }
    const std::vector<SearchHit> merged = MergeHits(lists, options.top_n);
    ExpectSameHits(merged, whole.Search(query, options));
    for (const SearchHit& h : merged) EXPECT_EQ(h.shard, ShardOf(h.motion_id, kShards));
  }
}

// The candidate stage (posting lists, loose and tight bounds, the heap)
// prunes motions that cannot enter the top N; the top N must be exactly the
// full ranking's first N (a whole ranking scores every motion), scores and
// ranges included, whatever the options: both modes, weights with zeros,
// filters, excluded ids and regions, alpha inside and outside [0, 1], top N
// from 1 to beyond the shard, with and without a mirror. Many takes resemble
// the query, so bounds are often close to the scores; in half the trials the
// library is large, so most patterns match no query position.
TEST(ShardSearcherTest, PrunedTopNEqualsTheFullRankingsFirstN) {
  std::mt19937 rng(17);
  uint64_t scored_pruned = 0, scored_full = 0;
  for (int trial = 0; trial < 400; ++trial) {
    SCOPED_TRACE(trial);
    const bool large = trial % 2 == 1;
    const PatternLibrary lib = large ? SyntheticLibrary(rng, 20, 60) : SyntheticLibrary(rng);
    const std::vector<EncodedMotion> motions = SyntheticMotions(lib, rng);
    const EncodedQuery query = SyntheticQuery(lib, motions, rng);
    SearchOptions options = RandomOptions(motions, rng);
    if (trial % 4 == 0) options.match.min_con_num = 1;  // every match earns its weight: the tightest bounds
    if (trial % 7 == 3) options.match.alpha = Uniform(rng, 0, 1) ? -0.5f : 1.5f;  // no bound holds: all scored
    if (trial % 5 == 2) {
      std::string ids = "id=";  // a random third of the takes
      for (const EncodedMotion& m : motions) {
        if (Uniform(rng, 0, 2) == 0) absl::StrAppend(&ids, ids.size() > 3 ? "," : "", m.info.id);
      }
      absl::StatusOr<MotionFilter> filter = ParseFilter({ids.size() > 3 ? ids : "id=take-000"});
      ASSERT_TRUE(filter.ok()) << filter.status();
      options.filter = *filter;
    }
    if (trial % 3 == 1) options.mirrored_query = std::make_shared<const EncodedQuery>(SyntheticQuery(lib, motions, rng));
    const ShardSearcher searcher(&lib, MakeShard(motions, 0, 1));
    options.top_n = 1000;
    std::vector<SearchHit> full = searcher.Search(query, options);
    const uint64_t after_full = ShardSearcherPeer::NumScored(searcher);
    options.top_n = Uniform(rng, 1, static_cast<int>(motions.size()) + 5);
    full.resize(std::min(full.size(), static_cast<size_t>(options.top_n)));
    const std::vector<SearchHit> pruned = searcher.Search(query, options);
    ExpectSameHits(pruned, full);
    for (size_t r = 0; r < std::min(pruned.size(), full.size()); ++r) {
      EXPECT_EQ(pruned[r].mirrored, full[r].mirrored) << "rank " << r;
    }
    if (large && options.top_n <= 10 && trial % 7 != 3) {
      scored_full += after_full;
      scored_pruned += ShardSearcherPeer::NumScored(searcher) - after_full;
    }
  }
  // And it prunes: with a large library, a short top N and a bound, a good
  // part of the motions are never scored (most synthetic takes hold pieces
  // of the query, so many can match).
  EXPECT_LT(scored_pruned * 3, scored_full * 2) << scored_pruned << " of " << scored_full;
}

// The bounds the candidate stage prunes by, node by node: every motion's
// exact node score is at most its tight bound, which is at most its loose
// one; and the tight bound is 0 (not just small) on a node where no run of
// matches long enough to earn can end.
TEST(ShardSearcherTest, NodeBoundsHoldTheExactNodeScores) {
  std::mt19937 rng(29);
  int tighter = 0, checked = 0;
  for (int trial = 0; trial < 200; ++trial) {
    SCOPED_TRACE(trial);
    const PatternLibrary lib = trial % 2 ? SyntheticLibrary(rng, 20, 60) : SyntheticLibrary(rng);
    const std::vector<EncodedMotion> motions = SyntheticMotions(lib, rng);
    const EncodedQuery query = SyntheticQuery(lib, motions, rng);
    SearchOptions options = RandomOptions(motions, rng);
    const PreparedQuery prepared = PrepareQuery(lib, query, options);
    const ShardSearcher searcher(&lib, MakeShard(motions, 0, 1));
    const auto loose = ShardSearcherPeer::NodeBounds(searcher, prepared, options, false);
    const auto tight = ShardSearcherPeer::NodeBounds(searcher, prepared, options, true);
    ASSERT_EQ(loose.size(), motions.size());
    for (size_t m = 0; m < motions.size(); ++m) {
      for (int n = 0; n < kNumBodyNodes; ++n) {
        if (prepared.entry_gains[n].empty()) continue;  // the node scores 0, as its bounds say
        List list;
        for (const PatternEntry& e : motions[m].lists[n]) list.push_back(e.pattern);
        const float exact = ScoreListWithTable(list, prepared.tables[n], prepared.rewards[n], prepared.fail[n],
                                               options.weights[n], options.match).score;
        EXPECT_LE(exact, tight[m][n]) << motions[m].info.id << " " << NodeName(NodeAt(n));
        EXPECT_LE(tight[m][n], loose[m][n]) << motions[m].info.id << " " << NodeName(NodeAt(n));
        ++checked;
        tighter += tight[m][n] < loose[m][n];
      }
    }
  }
  // The tight bound is tighter often enough to matter.
  EXPECT_GT(tighter * 10, checked) << tighter << " of " << checked;
}

// The batch pass of the tight bound (the entries the positional posting
// lists mark, run sets of one word for a query of at most 64 positions)
// adds the same terms in the same order as the reference scan of each whole
// list, so every sum is the same bit for bit: queries short and long (past
// 64 and 128 positions, where the sets take several words), with and
// without salience, MinConNum from 1 to 14.
TEST(ShardSearcherTest, BatchTightSumsEqualTheListScansBitForBit) {
  std::mt19937 rng(31);
  int compared = 0, earning = 0, long_nodes = 0;
  for (int trial = 0; trial < 150; ++trial) {
    SCOPED_TRACE(trial);
    const PatternLibrary lib = trial % 2 ? SyntheticLibrary(rng, 20, 60) : SyntheticLibrary(rng);
    const std::vector<EncodedMotion> motions = SyntheticMotions(lib, rng);
    EncodedQuery query = SyntheticQuery(lib, motions, rng);
    if (trial % 3 == 0) {
      for (int n = 0; n < kNumBodyNodes; ++n) {
        query.lists[n] = RandomQuery(lib.num_patterns(NodeAt(n)), 200, rng);
        query.frames[n].clear();  // no frames: the bounds do not read them
        long_nodes += query.lists[n].size() > 64;
      }
    }
    SearchOptions options = RandomOptions(motions, rng);
    options.match = RandomParams(rng, MatchMode::kSubsequence);
    if (trial % 4 == 1) options.match.min_con_num = Uniform(rng, 9, 14);  // long runs, whose sets often empty
    options.match.salience = Uniform(rng, 0, 1) == 1;
    const PreparedQuery prepared = PrepareQuery(lib, query, options);
    const ShardSearcher searcher(&lib, MakeShard(motions, 0, 1));
    const auto scans = ShardSearcherPeer::TightSums(searcher, prepared, options, false);
    const auto batch = ShardSearcherPeer::TightSums(searcher, prepared, options, true);
    ASSERT_EQ(scans.size(), motions.size());
    ASSERT_EQ(batch.size(), motions.size());
    for (size_t m = 0; m < motions.size(); ++m) {
      for (int n = 0; n < kNumBodyNodes; ++n) {
        EXPECT_EQ(scans[m][n], batch[m][n]) << motions[m].info.id << " " << NodeName(NodeAt(n));
        ++compared;
        earning += scans[m][n] > 0;
      }
    }
  }
  // Many sums are not 0, and many nodes had long queries.
  EXPECT_GT(earning * 4, compared) << earning << " of " << compared;
  EXPECT_GT(long_nodes, 200);
}

// A take none of whose patterns quasi-matches any query position has bound
// 0; once the top N holds N hits above 0 it is never scored, yet the answer
// is the full ranking's.
TEST(ShardSearcherTest, ATakeThatMatchesNothingIsNeverScored) {
  std::mt19937 rng(23);
  const PatternLibrary lib = SyntheticLibrary(rng, 20, 60);
  const float tolerance = MatchParams{}.max_tolerance;
  // Per node, the query repeats pattern 0; `far` is a pattern that
  // quasi-matches it not (-1 when there is none: the node is left out).
  EncodedQuery query;
  std::array<int, kNumBodyNodes> far;
  for (int n = 0; n < kNumBodyNodes; ++n) {
    far[n] = -1;
    for (int p = 1; p < lib.num_patterns(NodeAt(n)) && far[n] < 0; ++p) {
      if (lib.Dissimilarity(NodeAt(n), 0, p) > tolerance) far[n] = p;
    }
    if (far[n] >= 0) query.lists[n] = List(8, 0);
  }
  // 44 takes; every eleventh (4 in all) holds the query's pattern, the
  // others only far ones.
  std::vector<EncodedMotion> motions(44);
  int matching = 0;
  for (int i = 0; i < static_cast<int>(motions.size()); ++i) {
    EncodedMotion& m = motions[i];
    m.info.id = absl::StrFormat("take-%03d", i);
    m.info.source_path = "/data/" + m.info.id + ".bvh";
    m.info.fps = 30;
    m.info.num_frames = 200;
    const bool matches = i % 11 == 5;
    matching += matches;
    for (int n = 0; n < kNumBodyNodes; ++n) {
      if (far[n] < 0) continue;
      m.lists[n] = Segments(List(Uniform(rng, 10, 30), matches ? 0 : far[n]), m.info.num_frames, rng);
    }
  }
  ASSERT_GT(std::count_if(far.begin(), far.end(), [](int p) { return p >= 0; }), kNumBodyNodes / 2);
  const ShardSearcher searcher(&lib, MakeShard(motions, 0, 1));
  SearchOptions options;
  options.top_n = 1000;
  std::vector<SearchHit> full = searcher.Search(query, options);
  ASSERT_EQ(full.size(), motions.size());
  options.top_n = 3;
  full.resize(3);
  for (const SearchHit& h : full) EXPECT_GT(h.score, 0.f) << h.motion_id;
  const uint64_t before = ShardSearcherPeer::NumScored(searcher);
  ExpectSameHits(searcher.Search(query, options), full);
  EXPECT_LE(ShardSearcherPeer::NumScored(searcher) - before, static_cast<uint64_t>(matching))
      << "only the takes that hold the query's pattern are scored";
}

TEST(ShardSearcherTest, ExcludedTakesAreLeftOutAndFindMotionFindsTheRest) {
  std::mt19937 rng(13);
  const PatternLibrary lib = SyntheticLibrary(rng);
  const std::vector<EncodedMotion> motions = SyntheticMotions(lib, rng);
  const ShardSearcher searcher(&lib, MakeShard(motions, 0, 1));
  SearchOptions options;
  options.top_n = 1000;
  options.exclude_ids = {motions[0].info.id, motions[3].info.id};
  const std::vector<SearchHit> hits = searcher.Search(SyntheticQuery(lib, motions, rng), options);
  EXPECT_EQ(hits.size(), motions.size() - 2);
  for (const SearchHit& h : hits) {
    EXPECT_NE(h.motion_id, motions[0].info.id);
    EXPECT_NE(h.motion_id, motions[3].info.id);
  }
  for (size_t i = 0; i < motions.size(); ++i) {
    ASSERT_EQ(searcher.FindMotion(motions[i].info.id), &searcher.shard().motions[i]);
  }
  EXPECT_EQ(searcher.FindMotion("no-such-take"), nullptr);
}

// ---------------------------------------------------------------------------
// The open cases scoring.h closes, and properties of the score.
// ---------------------------------------------------------------------------

// Patterns 0..5 all far apart (1 - 0.1 * |a - b| off the diagonal, so
// every mismatch costs a known, distinct amount).
OwnedMap DistinctMap() {
  OwnedMap map{6, std::vector<float>(36)};
  for (int a = 0; a < 6; ++a) {
    for (int b = 0; b < 6; ++b) map.values[a * 6 + b] = a == b ? 0.f : 1.f - 0.1f * std::abs(a - b);
  }
  return map;
}

ListScore Score(const List& s, const List& q, const OwnedMap& map, float weight = 1.f, int min_con_num = 5,
                MatchMode mode = MatchMode::kWhole) {
  MatchParams p;
  p.min_con_num = min_con_num;
  p.mode = mode;
  return ScoreList(s, q, QuasiFailure(q, map.view(), p.max_tolerance), map.view(), weight, p);
}

TEST(ScoreListTest, EmptyMotionScoresZero) {
  const ListScore s = Score({}, {0, 1, 2}, DistinctMap());
  EXPECT_EQ(s.score, 0.f);
  EXPECT_EQ(s.run_begin, 0);
  EXPECT_EQ(s.run_end, 0);
}

TEST(ScoreListTest, EmptyQueryScoresZero) {
  // Not even the mismatch penalties: there is nothing to compare with.
  const ListScore s = Score({0, 1, 2}, {}, DistinctMap());
  EXPECT_EQ(s.score, 0.f);
  EXPECT_EQ(s.run_end - s.run_begin, 0);
}

TEST(ScoreListTest, QueryTwiceInARowScoresBothOccurrences) {
  const OwnedMap map = DistinctMap();
  const List q = {0, 1, 2, 3, 4};
  // Once: the run reaches MinConNum = 5 at the 5th match, one reward.
  EXPECT_FLOAT_EQ(Score({0, 1, 2, 3, 4}, q, map).score, 1.f / 5);
  // Twice: past the end of the query matching goes on from its border (here
  // empty) and the run goes on, so matches 5..10 are all rewarded.
  const ListScore twice = Score({0, 1, 2, 3, 4, 0, 1, 2, 3, 4}, q, map);
  EXPECT_FLOAT_EQ(twice.score, 6.f / 10);
  EXPECT_EQ(twice.run_begin, 0);
  EXPECT_EQ(twice.run_end, 10);
}

TEST(ScoreListTest, PastTheEndMatchingResumesFromTheQuerysBorder) {
  const OwnedMap map = DistinctMap();
  // [0 1 0] has border [0]: after a whole match the next pattern is compared
  // with q[1], so [0 1 0 1 0] is two overlapping occurrences, all matched.
  const ListScore s = Score({0, 1, 0, 1, 0}, {0, 1, 0}, map);
  EXPECT_FLOAT_EQ(s.score, 3.f / 5);  // run of 3 (= query length) reached at matches 3, 4, 5
  EXPECT_EQ(s.run_end - s.run_begin, 5);
}

TEST(ScoreListTest, QueryLongerThanMotionScoresTheMatchedPrefix) {
  const OwnedMap map = DistinctMap();
  const List q = {0, 1, 2, 3, 4, 5, 0, 1};
  // The motion is the first 6 of 8: the run passes MinConNum at matches 5 and 6.
  const ListScore s = Score({0, 1, 2, 3, 4, 5}, q, map);
  EXPECT_FLOAT_EQ(s.score, 2.f / 6);
  EXPECT_EQ(s.run_end, 6);
  // Shorter than MinConNum: matches without mismatches, but no reward.
  EXPECT_EQ(Score({0, 1, 2}, q, map).score, 0.f);
}

TEST(ScoreListTest, OneSegmentQueryRewardsEveryMatch) {
  const OwnedMap map = DistinctMap();
  // Matches at 0, 2, 3 (each a whole query, run >= 1); 4 vs 0 costs 0.6.
  const ListScore s = Score({0, 4, 0, 0}, {0}, map);
  EXPECT_FLOAT_EQ(s.score, (3.f - 0.6f) / 4);
  EXPECT_EQ(s.run_begin, 2);
  EXPECT_EQ(s.run_end, 4);
}

TEST(ScoreListTest, QueryShorterThanMinConNumStillScores) {
  const OwnedMap map = DistinctMap();
  // 3 < MinConNum = 5: a run of 3 suffices.
  EXPECT_FLOAT_EQ(Score({0, 1, 2}, {0, 1, 2}, map).score, 1.f / 3);
  EXPECT_FLOAT_EQ(Score({5, 0, 1, 2}, {0, 1, 2}, map).score, (1.f - 0.5f) / 4);
}

TEST(ScoreListTest, PerfectSelfMatchBeatsAShuffle) {
  const OwnedMap map = DistinctMap();
  const List q = {0, 1, 2, 3, 4, 5, 2, 3};
  List shuffled = q;
  std::mt19937 rng(1);
  for (int t = 0; t < 20; ++t) {
    std::shuffle(shuffled.begin(), shuffled.end(), rng);
    if (shuffled == q) continue;
    EXPECT_GT(Score(q, q, map).score, Score(shuffled, q, map).score) << Show(shuffled);
  }
  EXPECT_FLOAT_EQ(Score(q, q, map).score, 4.f / 8);  // rewards at matches 5..8
}

TEST(ScoreListTest, MismatchesCostTheirDissimilarity) {
  const OwnedMap map = DistinctMap();
  const List q = {0, 1};
  // Same motion but the mismatching pattern: the difference in score is the
  // difference in dissimilarity to q[0] (5 is 0.5 from 0, 1 is 0.9), / length.
  const float near = Score({0, 1, 5, 0, 1}, q, map, 1.f, 2).score;
  const float far = Score({0, 1, 1, 0, 1}, q, map, 1.f, 2).score;
  EXPECT_NEAR(near - far, (0.9f - 0.5f) / 5, 1e-6);
  EXPECT_FLOAT_EQ(near, (2.f - 0.5f) / 5);
  // Without reward, a motion of mismatches scores minus their mean dissimilarity.
  EXPECT_FLOAT_EQ(Score({3, 5}, q, map, 0.f).score, -(0.7f + 0.5f) / 2);
}

TEST(ScoreListTest, QuasiMatchesCountAsMatches) {
  OwnedMap map = DistinctMap();
  map.values[1 * 6 + 2] = map.values[2 * 6 + 1] = 0.02f;  // 1 ~ 2, exactly at MaxTolerance
  EXPECT_FLOAT_EQ(Score({0, 2, 2}, {0, 1, 2}, map, 1.f, 3).score, 1.f / 3);
}

// ---------------------------------------------------------------------------
// kSubsequence: the best region, readable scores, self-exclusion by region.
// ---------------------------------------------------------------------------

ListScore Subsequence(const List& s, const List& q, const OwnedMap& map, int min_con_num = 5) {
  return Score(s, q, map, 1.f, min_con_num, MatchMode::kSubsequence);
}

TEST(SubsequenceTest, TheQueryItselfScoresOneAndSoDoesATakeThatHoldsIt) {
  const OwnedMap map = DistinctMap();
  const List q = {0, 1, 2, 3, 4, 5, 2};
  const ListScore self = Subsequence(q, q, map);
  EXPECT_EQ(self.score, 1.f);
  EXPECT_EQ(self.region_begin, 0);  // the run's first MinConNum - 1 matches gain 0 but belong to it
  EXPECT_EQ(self.region_end, 7);
  EXPECT_EQ(self.query_begin, 0);
  EXPECT_EQ(self.query_end, 7);
  // Inside a long take of other patterns: the same score whatever the
  // take's length, and the region is where the query lies.
  List take(40, 5);
  take.insert(take.begin() + 25, q.begin(), q.end());
  const ListScore inside = Subsequence(take, q, map);
  EXPECT_EQ(inside.score, 1.f);
  EXPECT_EQ(inside.region_begin, 25);
  EXPECT_EQ(inside.region_end, 32);
  // The paper's whole-take score of the same take is diluted by its length.
  EXPECT_LT(Score(take, q, map).score, Score(q, q, map).score);
}

TEST(SubsequenceTest, APartialMatchScoresItsShareOfTheQuery) {
  const OwnedMap map = DistinctMap();
  const List q = {0, 1, 2, 3, 4, 5};
  // The first 4 of 6 with MinConNum 2: rewards at matches 2..4 of the
  // self-gain 6 - 2 + 1 = 5.
  const ListScore half = Subsequence({5, 5, 0, 1, 2, 3, 5}, q, map, 2);
  EXPECT_FLOAT_EQ(half.score, 3.f / 5);
  EXPECT_EQ(half.region_begin, 2);
  EXPECT_EQ(half.region_end, 6);
  EXPECT_EQ(half.query_begin, 0);
  EXPECT_EQ(half.query_end, 4);
  // Nothing matches: 0, and no region.
  const ListScore none = Subsequence({5, 5, 5}, {0, 1}, map, 2);
  EXPECT_EQ(none.score, 0.f);
  EXPECT_EQ(none.region_end, none.region_begin);
}

TEST(SubsequenceTest, ARegionBridgesAShortGapWhenBothSidesGainMore) {
  const OwnedMap map = DistinctMap();
  const List q = {0, 1, 2, 3, 4, 5, 0, 1, 2, 3};
  // Two halves of the query around one foreign pattern: with MinConNum 1
  // each half gains 5 and the gap costs at most 1, so one region spans both.
  List s = {0, 1, 2, 3, 4};
  s.push_back(2);
  s.insert(s.end(), {5, 0, 1, 2, 3});
  const ListScore bridged = Subsequence(s, q, map, 1);
  EXPECT_EQ(bridged.region_begin, 0);
  EXPECT_EQ(bridged.region_end, 11);
  EXPECT_GT(bridged.score, 0.5f);
  EXPECT_LT(bridged.score, 1.f);
}

// ---------------------------------------------------------------------------
// Salience: rare shared structure counts for more than common structure.
// ---------------------------------------------------------------------------

ListScore Salient(const List& s, const List& q, const OwnedMap& map, const std::vector<double>& salience,
                  int min_con_num, bool on = true) {
  MatchParams p;
  p.min_con_num = min_con_num;
  p.mode = MatchMode::kSubsequence;
  p.salience = on;
  return ScoreList(s, q, QuasiFailure(q, map.view(), p.max_tolerance), map.view(), 1.f, p, salience);
}

TEST(SalienceTest, TheQueryItselfScoresExactlyOneAndEveryScoreStaysInTheUnitRange) {
  std::mt19937 rng(41);
  int compared = 0;
  for (int trial = 0; trial < 5000; ++trial) {
    const OwnedMap map = RandomMap(Uniform(rng, 1, 6), 0.3, 0.02f, rng);
    const std::vector<double> salience = RandomSalience(map.size, rng);
    List q = RandomQuery(map.size, 30, rng);
    if (q.empty()) q = {0};
    const int min_con_num = Uniform(rng, 1, 7);
    ASSERT_EQ(Salient(q, q, map, salience, min_con_num).score, 1.f) << Show(q);
    const List s = RandomMotion(q, map.size, 60, rng);
    const float score = Salient(s, q, map, salience, min_con_num).score;
    ASSERT_GE(score, 0.f) << Show(s) << " " << Show(q);
    ASSERT_LE(score, 1.f) << Show(s) << " " << Show(q);
    compared += score > 0 && score < 1;
  }
  EXPECT_GT(compared, 1000);
}

// The kick's case: the query is a walk-up (common patterns 0 1 2) and a kick
// (rare patterns 3 4 5). A long walk repeats the walk-up and, without
// salience, gains more than the query's own self-gain; a take that holds the
// walk-up and most of the kick ranks above it only with salience.
TEST(SalienceTest, AKickOutranksAWalkOnlyWithSalience) {
  const OwnedMap map = DistinctMap();
  const std::vector<double> salience = PatternSalience(std::vector<uint32_t>{1000, 1000, 1000, 10, 10, 10});
  const List kick_query = {0, 1, 2, 3, 4, 5};
  const List walk = {0, 1, 2, 0, 1, 2, 0, 1, 2};
  const List kick = {0, 1, 2, 3, 4};
  const float walk_plain = Salient(walk, kick_query, map, salience, 1, false).score;
  const float kick_plain = Salient(kick, kick_query, map, salience, 1, false).score;
  // 9 matches less two mismatches of 0 against 3 (0.7 each), against a
  // self-gain of 6: clamped.
  EXPECT_EQ(walk_plain, 1.f);
  EXPECT_FLOAT_EQ(kick_plain, 5.f / 6);   // 5 of 6
  const float walk_salient = Salient(walk, kick_query, map, salience, 1).score;
  const float kick_salient = Salient(kick, kick_query, map, salience, 1).score;
  EXPECT_GT(kick_salient, walk_salient);
  const double c = salience[0], r = salience[3];
  EXPECT_NEAR(walk_salient, (9 * c - 2 * 0.7) / (3 * c + 3 * r), 1e-6);
  EXPECT_NEAR(kick_salient, (3 * c + 2 * r) / (3 * c + 3 * r), 1e-6);
}

TEST(SalienceTest, OffOrUniformCountsScoreAsWithoutIt) {
  std::mt19937 rng(43);
  for (int trial = 0; trial < 2000; ++trial) {
    const OwnedMap map = RandomMap(Uniform(rng, 1, 6), 0.3, 0.02f, rng);
    const List q = RandomQuery(map.size, 30, rng);
    const List s = RandomMotion(q, map.size, 60, rng);
    const int min_con_num = Uniform(rng, 1, 7);
    const std::vector<double> uniform = PatternSalience(std::vector<uint32_t>(map.size, 7));
    const ListScore plain = Salient(s, q, map, RandomSalience(map.size, rng), min_con_num, false);
    // Equal counts give weights of 1 up to rounding.
    ASSERT_NEAR(Salient(s, q, map, uniform, min_con_num).score, plain.score, 1e-6) << Show(s) << " " << Show(q);
    ASSERT_EQ(plain.score, Score(s, q, map, 1.f, min_con_num, MatchMode::kSubsequence).score);
  }
}

TEST(PropagateSimilarityTest, PerfectMatchIsOneUnderAnyWeightsAndScoresStayInUnitRange) {
  std::mt19937 rng(29);
  std::uniform_real_distribution<float> unit(0.f, 1.f);
  for (int trial = 0; trial < 2000; ++trial) {
    std::array<float, kNumBodyNodes> weights, ones, some;
    for (int n = 0; n < kNumBodyNodes; ++n) {
      weights[n] = Uniform(rng, 0, 3) == 0 ? 0.f : RandomWeight(rng);
      ones[n] = 1.f;
      some[n] = unit(rng);
    }
    const float alpha = unit(rng);
    const std::array<float, kNumBodyNodes> perfect = PropagateSimilarity(ones, weights, alpha);
    const std::array<float, kNumBodyNodes> reach = Propagate(weights, alpha);
    const std::array<float, kNumBodyNodes> partial = PropagateSimilarity(some, weights, alpha);
    for (int n = 0; n < kNumBodyNodes; ++n) {
      EXPECT_EQ(perfect[n], reach[n] > 0 ? 1.f : 0.f) << NodeName(NodeAt(n));
      EXPECT_GE(partial[n], 0.f);
      EXPECT_LE(partial[n], 1.f);
    }
  }
  // All weights 1: the paper's propagation of the similarities.
  std::array<float, kNumBodyNodes> ones, sim;
  ones.fill(1.f);
  for (int n = 0; n < kNumBodyNodes; ++n) sim[n] = 0.05f * n;
  const std::array<float, kNumBodyNodes> a = PropagateSimilarity(sim, ones, 0.3f), b = Propagate(sim, 0.3f);
  for (int n = 0; n < kNumBodyNodes; ++n) EXPECT_NEAR(a[n], b[n], 1e-6) << NodeName(NodeAt(n));
}

TEST(ShardSearcherTest, SubsequenceSelfQueryScoresOneAndItsExcludedRegionLeavesTheRestOfTheTake) {
  std::mt19937 rng(31);
  const PatternLibrary lib = SyntheticLibrary(rng);
  std::vector<EncodedMotion> motions = SyntheticMotions(lib, rng);
  // Take 0 holds the same stretch twice: frames 0:100 and 100:200 alike.
  EncodedMotion& twice = motions[0];
  for (int n = 0; n < kNumBodyNodes; ++n) {
    std::vector<PatternEntry> first = Segments(RandomQuery(lib.num_patterns(NodeAt(n)), 12, rng), 100, rng);
    if (first.empty()) first = Segments({0}, 100, rng);
    twice.lists[n] = first;
    for (PatternEntry e : first) twice.lists[n].push_back({e.pattern, e.begin + 100, e.end + 100});
  }
  const ShardSearcher searcher(&lib, MakeShard(motions, 0, 1));
  const EncodedQuery query = QueryFromEncoded(twice, FrameRange{0, 100}).value();
  SearchOptions options;
  options.top_n = 5;
  const std::vector<SearchHit> with_self = searcher.Search(query, options);
  ASSERT_FALSE(with_self.empty());
  EXPECT_EQ(with_self[0].score, 1.f);
  EXPECT_EQ(with_self[0].motion_id, twice.info.id) << "ties at 1 rank by id; take-000 is first";
  for (float s : with_self[0].node_scores) EXPECT_EQ(s, 1.f);
  EXPECT_EQ(with_self[0].query_frames, (FrameRange{0, 100}));

  options.exclude_regions = {OwnRegion(twice.info.id, FrameRange{0, 100})};
  const std::vector<SearchHit> without = searcher.Search(query, options);
  const auto other = std::find_if(without.begin(), without.end(),
                                  [&](const SearchHit& h) { return h.motion_id == twice.info.id; });
  ASSERT_NE(other, without.end()) << "the take's other copy is still found";
  EXPECT_EQ(other->score, 1.f);
  EXPECT_GE(other->frames.begin, 100);
  EXPECT_LE(other->frames.end, 200);
  // A query of the whole take leaves all of it out.
  options.exclude_regions = {OwnRegion(twice.info.id, std::nullopt)};
  for (const SearchHit& h : searcher.Search(QueryFromEncoded(twice, std::nullopt).value(), options)) {
    EXPECT_NE(h.motion_id, twice.info.id);
  }
}

TEST(ShardSearcherTest, ZeroWeightNodeScoresZero) {
  std::mt19937 rng(17);
  const PatternLibrary lib = SyntheticLibrary(rng);
  std::vector<EncodedMotion> motions = SyntheticMotions(lib, rng);
  const EncodedQuery query = QueryFromEncoded(motions[0], std::nullopt).value();
  SearchOptions options;
  options.top_n = 1000;
  const BodyNode off = BodyNode::kLeftHand;
  options.weights[NodeIndex(off)] = 0;
  const ShardSearcher searcher(&lib, MakeShard(motions, 0, 1));
  bool self_seen = false;
  for (const SearchHit& h : searcher.Search(query, options)) {
    EXPECT_EQ(h.node_scores[NodeIndex(off)], 0.f) << h.motion_id;
    if (h.motion_id == motions[0].info.id) {
      self_seen = true;
      // Its own take scores positively elsewhere where it has segments.
      if (!motions[0].lists[NodeIndex(BodyNode::kRightHand)].empty()) {
        EXPECT_GT(h.node_scores[NodeIndex(BodyNode::kRightHand)], 0.f);
      }
    }
  }
  EXPECT_TRUE(self_seen);
}

}  // namespace
}  // namespace motionsearch
