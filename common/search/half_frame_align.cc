// AlignOnHalfFrames (refine.h): the alignment RefineCandidate runs, made
// fast for its one shape (half-frame rows, steps 1 to 4; docs/refinement.md,
// "Alignment" and "What it costs").
//
// Distances to canonical rows only. An inserted half-frame row
// h = (a + b) / 2 needs no distance of its own: by the parallelogram law
// |q - h|^2 = (|q - a|^2 + |q - b|^2) / 2 - |a - b|^2 / 4. So a query frame
// costs one squared distance per canonical row of the window, not per
// half-frame row, computed for four query frames at a time (each take value
// loaded serves all four) in registers. (Dot products, |q|^2 + |t|^2 - 2 q.t,
// are 15% faster still but lose precision relative to the rows' norms: up to
// 3e-4 of a near match's cost in floats, and doubles cost more than they
// save; half_frame_align_test holds the cost to 1e-5 of the reference's.)
//
// The program in two lanes, in floats. Cell 2j (a canonical row) and cell
// 2j + 1 (the half-frame after it) are kept in separate arrays, so that each
// of a row's four predecessors is the same array at a fixed offset: every
// cell of row i depends only on row i - 1, and the loop vectorizes. Floats
// suffice: a cell's cost is a sum of squares in frame-PCA units, all of the
// same sign, and a path sums at most kMaxRefineQueryFrames of them, so the
// rounding is at most about 1800 x 6e-8 = 1e-4 of the cost and in practice
// (independent roundings) near 1e-6; the similarity exp(-mean cost / scale)
// only needs the mean cost to a small fraction of the scale.
//
// Bit for bit on every machine. The alignment is compiled twice, for AVX2
// and for the x86-64 baseline (SSE2), and the CPU picks one at run time
// (no -march: the binaries run anywhere). This file is built with
// -ffp-contract=off (no fused multiply-adds), and each output element is the
// same sequence of float operations in both: element-wise arithmetic on
// GCC's generic vectors, sums over dimensions in order, and minimums, whose
// value does not depend on the order they are taken in; only the blocking
// (how many take rows at a time) differs, which changes no element's
// operations. So a shard and the embedded engine agree whichever their
// machines run (half_frame_align_test checks both builds on this machine).
#include <algorithm>
#include <bit>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

#include "common/search/half_frame_align.h"

namespace motionsearch {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
// Query frames whose distances are computed together: each take value
// loaded serves this many of them.
constexpr int kQueryBlock = 4;
// The most take rows BlockDistances handles at a time, in vectors of 8.
constexpr int kMaxVectors = 2;

// Eight floats, element-wise: GCC's generic vectors, one AVX register in
// the AVX2 build, two SSE ones in the baseline; the same operations per
// element either way.
typedef float Floats8 __attribute__((vector_size(32), aligned(4)));

// dist[r * stride + j] = |q_r - t_j|^2 for kQueryBlock query frames `q`
// (kQueryBlock x dims, row-major) and every take row j < stride; `t` is the
// take by dimension (dims x stride), stride a multiple of 8 x kVectors. Each
// distance is summed over dimensions in order, from 0, so its bits do not
// depend on the blocking (kVectors x 8 take rows at a time, as many as the
// build's registers hold).
template <int kVectors>
[[gnu::always_inline]] inline void BlockDistances(const float* __restrict q, const float* __restrict t, int dims,
                                                  int stride, float* __restrict dist) {
  static_assert(kQueryBlock == 4);
  for (int j0 = 0; j0 < stride; j0 += 8 * kVectors) {
    Floats8 a0[kVectors] = {}, a1[kVectors] = {}, a2[kVectors] = {}, a3[kVectors] = {};
    for (int d = 0; d < dims; ++d) {
      const Floats8* column = reinterpret_cast<const Floats8*>(t + static_cast<size_t>(d) * stride + j0);
      const float q0 = q[d], q1 = q[dims + d], q2 = q[2 * dims + d], q3 = q[3 * dims + d];
#pragma GCC unroll 4
      for (int v = 0; v < kVectors; ++v) {
        const Floats8 c = column[v];
        const Floats8 d0 = c - q0, d1 = c - q1, d2 = c - q2, d3 = c - q3;
        a0[v] += d0 * d0;
        a1[v] += d1 * d1;
        a2[v] += d2 * d2;
        a3[v] += d3 * d3;
      }
    }
#pragma GCC unroll 4
    for (int v = 0; v < kVectors; ++v) {
      *reinterpret_cast<Floats8*>(dist + j0 + 8 * v) = a0[v];
      *reinterpret_cast<Floats8*>(dist + stride + j0 + 8 * v) = a1[v];
      *reinterpret_cast<Floats8*>(dist + 2 * static_cast<size_t>(stride) + j0 + 8 * v) = a2[v];
      *reinterpret_cast<Floats8*>(dist + 3 * static_cast<size_t>(stride) + j0 + 8 * v) = a3[v];
    }
  }
}

// The costs of one query frame against every cell of a program row: cell
// 2j is dist[j]; cell 2j + 1, the half-frame h = (a + b) / 2 between rows
// a = t_j and b = t_j+1, needs no distance of its own:
//   |q - h|^2 = (|q - a|^2 + |q - b|^2) / 2 - |a - b|^2 / 4
// (the parallelogram law), with quarter[j] = |a - b|^2 / 4; its rounding is
// relative to the neighbours' distance, the motion in one frame, so a near
// match keeps its precision. Clamped at 0 (rounding can take a zero distance
// just below it). quarter[m - 1] is minus infinity, so cell 2m - 1 (no
// half-frame after the last row) costs infinity. Eight cells at a time, up
// to m rounded up (the arrays are padded).
[[gnu::always_inline]] inline void RowCosts(const float* __restrict dist, const float* __restrict quarter, int m,
                                            float* __restrict even, float* __restrict odd) {
  const Floats8 zero = {};
  for (int j = 0; j < m; j += 8) {
    const Floats8 here = *reinterpret_cast<const Floats8*>(dist + j);
    const Floats8 next = *reinterpret_cast<const Floats8*>(dist + j + 1);
    const Floats8 half = 0.5f * (here + next) - *reinterpret_cast<const Floats8*>(quarter + j);
    *reinterpret_cast<Floats8*>(even + j) = here;
    *reinterpret_cast<Floats8*>(odd + j) = half > zero ? half : zero;
  }
}

// One lane pair of a program row: cost[j] for cell 2j, and for cell 2j + 1;
// where their paths start (as half-frame rows). Two unreachable cells
// precede index 0 in each array, so steps never need a bounds check.
struct Lanes {
  std::vector<float> even_cost, odd_cost;
  std::vector<int32_t> even_start, odd_start;
  explicit Lanes(int m)
      : even_cost(m + 2, kInf), odd_cost(m + 2, kInf), even_start(m + 2, 0), odd_start(m + 2, 0) {}
};

// The cheapest of four predecessors in step order 1, 2, 3, 4, the shortest
// step on a tie (as AlignSubsequence's Extend), without branches.
struct Pick {
  float cost;
  int32_t start;
};
[[gnu::always_inline]] inline Pick Cheapest(float c1, int32_t s1, float c2, int32_t s2, float c3, int32_t s3, float c4, int32_t s4) {
  const bool second = c2 < c1;
  const float near = second ? c2 : c1;
  const int32_t near_start = second ? s2 : s1;
  const bool fourth = c4 < c3;
  const float far = fourth ? c4 : c3;
  const int32_t far_start = fourth ? s4 : s3;
  const bool take_far = far < near;
  return {take_far ? far : near, take_far ? far_start : near_start};
}

// Row 0 (open begin: a path may start on any row) when `first_row`, else
// row i from row i - 1 (previous_*), with the costs of RowCosts. Returns
// the row's least cost.
[[gnu::always_inline]] inline float ProgramRow(const float* __restrict previous_even,
                                              const float* __restrict previous_odd,
                                              const int32_t* __restrict previous_even_start,
                                              const int32_t* __restrict previous_odd_start,
                                              const float* __restrict even_costs, const float* __restrict odd_costs,
                                              int m, float* __restrict even, float* __restrict odd,
                                              int32_t* __restrict even_start, int32_t* __restrict odd_start,
                                              bool first_row) {
  // The least as bits: costs are never negative, and non-negative floats
  // order as their bit patterns do, which keeps the loop vectorizable
  // (a float minimum reduction is not, without -ffast-math).
  int32_t least = std::bit_cast<int32_t>(kInf);
  if (first_row) {
    for (int j = 0; j < m; ++j) {
      even[j] = even_costs[j];
      odd[j] = odd_costs[j];
      even_start[j] = 2 * j;
      odd_start[j] = 2 * j + 1;
      least = std::min(least, std::min(std::bit_cast<int32_t>(even[j]), std::bit_cast<int32_t>(odd[j])));
    }
    return std::bit_cast<float>(least);
  }
  // previous_* point at index 0 of arrays with two cells before it.
  for (int j = 0; j < m; ++j) {
    const float ce = even_costs[j];
    const float co = odd_costs[j];
    // Cell 2j: steps 1-4 come from cells 2j-1, 2j-2, 2j-3, 2j-4.
    const Pick e = Cheapest(previous_odd[j - 1], previous_odd_start[j - 1], previous_even[j - 1],
                            previous_even_start[j - 1], previous_odd[j - 2], previous_odd_start[j - 2],
                            previous_even[j - 2], previous_even_start[j - 2]);
    // Cell 2j + 1: from cells 2j, 2j-1, 2j-2, 2j-3.
    const Pick o = Cheapest(previous_even[j], previous_even_start[j], previous_odd[j - 1], previous_odd_start[j - 1],
                            previous_even[j - 1], previous_even_start[j - 1], previous_odd[j - 2],
                            previous_odd_start[j - 2]);
    even[j] = e.cost + ce;
    odd[j] = o.cost + co;
    even_start[j] = e.start;
    odd_start[j] = o.start;
    least = std::min(least, std::min(std::bit_cast<int32_t>(even[j]), std::bit_cast<int32_t>(odd[j])));
  }
  return std::bit_cast<float>(least);
}

// The whole alignment, inlined into each of the two entry points below, so
// that the AVX2 one compiles all of it for AVX2 (and the baseline for SSE2);
// kVectors is BlockDistances' blocking, which changes no bits.
template <int kVectors>
[[gnu::always_inline]] inline FrameAlignment Align(absl::Span<const float> query, absl::Span<const float> rows,
                                                   int dims, double give_up_above) {
  FrameAlignment best;
  if (dims <= 0) return best;
  const int n = static_cast<int>(query.size() / dims);
  const int m = static_cast<int>(rows.size() / dims);
  if (n == 0 || m == 0) return best;

  // Query frames padded with zero frames to whole blocks.
  const int blocks = (n + kQueryBlock - 1) / kQueryBlock;
  std::vector<float> q(static_cast<size_t>(blocks) * kQueryBlock * dims, 0.0f);
  std::copy(query.begin(), query.begin() + static_cast<size_t>(n) * dims, q.begin());

  // The take by dimension, and a quarter of the squared distance between
  // each two neighbouring rows (minus infinity after the last: no
  // half-frame there, and its cost comes out infinite). Spare zero rows past
  // the last keep dist[j + 1] and the blocks in bounds.
  const int stride = (m + 8 + 8 * kMaxVectors - 1) / (8 * kMaxVectors) * (8 * kMaxVectors);
  std::vector<float> t(static_cast<size_t>(dims) * stride, 0.0f);
  for (int j = 0; j < m; ++j) {
    for (int d = 0; d < dims; ++d) t[static_cast<size_t>(d) * stride + j] = rows[static_cast<size_t>(j) * dims + d];
  }
  std::vector<float> quarter(stride, -kInf);
  for (int j = 0; j + 1 < m; ++j) {
    float sum = 0;
    for (int d = 0; d < dims; ++d) {
      const float step = rows[static_cast<size_t>(j + 1) * dims + d] - rows[static_cast<size_t>(j) * dims + d];
      sum += step * step;
    }
    quarter[j] = 0.25f * sum;
  }

  // The distances of one block of query frames, a row's costs, the
  // program's two rows.
  std::vector<float> dist(static_cast<size_t>(kQueryBlock) * stride);
  std::vector<float> even_costs(stride), odd_costs(stride);
  Lanes previous(m), current(m);
  for (int b = 0; b < blocks; ++b) {
    BlockDistances<kVectors>(q.data() + static_cast<size_t>(b) * kQueryBlock * dims, t.data(), dims, stride,
                             dist.data());
    for (int r = 0; r < kQueryBlock; ++r) {
      const int i = b * kQueryBlock + r;
      if (i >= n) break;
      RowCosts(dist.data() + static_cast<size_t>(r) * stride, quarter.data(), m, even_costs.data(), odd_costs.data());
      const float least =
          ProgramRow(previous.even_cost.data() + 2, previous.odd_cost.data() + 2, previous.even_start.data() + 2,
                     previous.odd_start.data() + 2, even_costs.data(), odd_costs.data(), m,
                     current.even_cost.data() + 2, current.odd_cost.data() + 2, current.even_start.data() + 2,
                     current.odd_start.data() + 2, i == 0);
      if (static_cast<double>(least) > give_up_above) {
        best.gave_up = true;
        return best;
      }
      std::swap(previous, current);
    }
  }
  // Open end: the cheapest cell of the last row, the earliest on a tie.
  float least = kInf;
  for (int j = 0; j < m; ++j) {
    for (const int k : {2 * j, 2 * j + 1}) {
      const float c = (k % 2 == 0 ? previous.even_cost : previous.odd_cost)[j + 2];
      if (c < least) {
        least = c;
        best.found = true;
        best.first = (k % 2 == 0 ? previous.even_start : previous.odd_start)[j + 2];
        best.last = k;
      }
    }
  }
  best.cost = least;
  if (!best.found) best.cost = 0;
  return best;
}

#if defined(__x86_64__) && defined(__GNUC__)
#define MS_HAVE_AVX2_CODE 1
__attribute__((target("avx2"))) FrameAlignment AlignAvx2(absl::Span<const float> query,
                                                         absl::Span<const float> rows, int dims,
                                                         double give_up_above) {
  return Align<2>(query, rows, dims, give_up_above);
}
#endif

FrameAlignment AlignBaseline(absl::Span<const float> query, absl::Span<const float> rows, int dims,
                             double give_up_above) {
  return Align<1>(query, rows, dims, give_up_above);
}

}  // namespace

bool CpuHasAvx2() {
#ifdef MS_HAVE_AVX2_CODE
  static const bool has = __builtin_cpu_supports("avx2");
  return has;
#else
  return false;
#endif
}

FrameAlignment AlignOnHalfFramesWith(AlignCode code, absl::Span<const float> query, absl::Span<const float> rows,
                                     int dims, double give_up_above) {
#ifdef MS_HAVE_AVX2_CODE
  if (code == AlignCode::kAvx2 && CpuHasAvx2()) return AlignAvx2(query, rows, dims, give_up_above);
#endif
  return AlignBaseline(query, rows, dims, give_up_above);
}

FrameAlignment AlignOnHalfFrames(absl::Span<const float> query, absl::Span<const float> rows, int dims,
                                 double give_up_above) {
  return AlignOnHalfFramesWith(AlignCode::kAvx2, query, rows, dims, give_up_above);
}

}  // namespace motionsearch
