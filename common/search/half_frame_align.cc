// AlignOnHalfFrames (refine.h): the alignment RefineCandidate runs, made
// fast for its one shape (half-frame rows, steps 1 to 4; docs/refinement.md,
// "Alignment" and "What it costs").
//
// Costs by dot products. A squared distance is |q|^2 + |t|^2 - 2 q.t, and an
// inserted half-frame row h = (a + b) / 2 needs no distance of its own:
// q.h = (q.a + q.b) / 2. So a query frame costs one dot product per
// canonical row of the window, not three operations per dimension per
// half-frame row. Rows are first centred on the query's mean frame (which
// changes no distance) so that the norms, and with them the rounding of the
// difference, stay near the size of the distances that matter.
//
// The program in two lanes. Cell 2j (a canonical row) and cell 2j + 1 (the
// half-frame after it) are kept in separate arrays, so that each of a row's
// four predecessors is the same array at a fixed offset: every cell of row i
// depends only on row i - 1, and the loop over j vectorizes.
//
// Bit for bit on every machine. The alignment is compiled twice, for AVX2
// and for the x86-64 baseline (SSE2), and the CPU picks one at run time
// (no -march: the binaries run anywhere). This file is built with
// -ffp-contract=off (no fused multiply-adds), and each output element is the
// same sequence of float operations in both: element-wise arithmetic on
// GCC's generic vectors, sums over dimensions in order, and minimums, whose
// value does not depend on the order they are taken in. So a shard and the
// embedded engine agree whichever their machines run
// (half_frame_align_test checks both on this machine).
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
// Query frames whose dot products are computed together: each take value
// loaded serves this many of them.
constexpr int kQueryBlock = 6;
// Take rows per register block of the dot products (one AVX register, two
// SSE ones, per query frame: kQueryBlock of them fit the 16 registers).
constexpr int kRowBlock = 8;

// Eight floats, element-wise: GCC's generic vectors, one AVX register in the
// AVX2 clone, two SSE ones in the baseline; the same operations per element
// either way.
typedef float Floats8 __attribute__((vector_size(32)));

// dots[r * stride + j] = q_r . t_j for the kQueryBlock query frames `q`
// (kQueryBlock x dims, row-major) and every take row j < stride; `t` is the
// take by dimension (dims x stride), stride a multiple of kRowBlock. Each
// dot product is summed over dimensions in order, from 0.
[[gnu::always_inline]] inline void BlockDots(const float* __restrict q, const float* __restrict t, int dims, int stride,
                         float* __restrict dots) {
  for (int j0 = 0; j0 < stride; j0 += kRowBlock) {
    Floats8 acc[kQueryBlock] = {};
    for (int d = 0; d < dims; ++d) {
      Floats8 column;
      std::memcpy(&column, t + static_cast<size_t>(d) * stride + j0, sizeof column);
      for (int r = 0; r < kQueryBlock; ++r) acc[r] += q[r * dims + d] * column;
    }
    for (int r = 0; r < kQueryBlock; ++r) std::memcpy(dots + static_cast<size_t>(r) * stride + j0, &acc[r], sizeof acc[r]);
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

// Row 0 (open begin: a path may start on any row) when `previous` is null,
// else row i from row i - 1. Costs of cell 2j: qn + tn[j] - 2 dots[j]; of
// cell 2j + 1: qn + hn[j] - (dots[j] + dots[j + 1]), clamped at 0 (rounding
// can take a near-zero distance below it); hn[m - 1] is infinite (no
// half-frame after the last row). Returns the row's least cost.
[[gnu::always_inline]] inline float ProgramRow(const float* __restrict previous_even, const float* __restrict previous_odd,
                           const int32_t* __restrict previous_even_start,
                           const int32_t* __restrict previous_odd_start, const float* __restrict dots,
                           const float* __restrict tn, const float* __restrict hn, float qn, int m,
                           float* __restrict even, float* __restrict odd, int32_t* __restrict even_start,
                           int32_t* __restrict odd_start, bool first_row) {
  // The least as bits: costs are never negative, and non-negative floats
  // order as their bit patterns do, which keeps the loop vectorizable
  // (a float minimum reduction is not, without -ffast-math).
  int32_t least = std::bit_cast<int32_t>(kInf);
  if (first_row) {
    for (int j = 0; j < m; ++j) {
      const float ce = (qn + tn[j]) - 2.0f * dots[j];
      const float co = (qn + hn[j]) - (dots[j] + dots[j + 1]);
      even[j] = ce > 0 ? ce : 0.0f;
      odd[j] = co > 0 ? co : 0.0f;
      even_start[j] = 2 * j;
      odd_start[j] = 2 * j + 1;
      least = std::min(least, std::min(std::bit_cast<int32_t>(even[j]), std::bit_cast<int32_t>(odd[j])));
    }
    return std::bit_cast<float>(least);
  }
  // previous_* point at index 0 of arrays with two cells before it.
  for (int j = 0; j < m; ++j) {
    const float ce_raw = (qn + tn[j]) - 2.0f * dots[j];
    const float co_raw = (qn + hn[j]) - (dots[j] + dots[j + 1]);
    const float ce = ce_raw > 0 ? ce_raw : 0.0f;
    const float co = co_raw > 0 ? co_raw : 0.0f;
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

// Sum of squares over dimensions, in order.
float SquaredNorm(const float* v, int dims) {
  float sum = 0;
  for (int d = 0; d < dims; ++d) sum += v[d] * v[d];
  return sum;
}

// The whole alignment, inlined into each of the two entry points below, so
// that the AVX2 one compiles all of it for AVX2 (and the baseline for SSE2).
[[gnu::always_inline]] inline FrameAlignment Align(absl::Span<const float> query, absl::Span<const float> rows,
                                                   int dims, double give_up_above) {
  FrameAlignment best;
  if (dims <= 0) return best;
  const int n = static_cast<int>(query.size() / dims);
  const int m = static_cast<int>(rows.size() / dims);
  if (n == 0 || m == 0) return best;

  // The query's mean frame, summed in row order: every distance below is
  // between rows centred on it.
  std::vector<double> mean_sum(dims, 0.0);
  for (int i = 0; i < n; ++i) {
    for (int d = 0; d < dims; ++d) mean_sum[d] += query[static_cast<size_t>(i) * dims + d];
  }
  std::vector<float> mean(dims);
  for (int d = 0; d < dims; ++d) mean[d] = static_cast<float>(mean_sum[d] / n);

  // Query frames, centred, padded with zero frames to whole blocks.
  const int blocks = (n + kQueryBlock - 1) / kQueryBlock;
  std::vector<float> q(static_cast<size_t>(blocks) * kQueryBlock * dims, 0.0f);
  std::vector<float> qn(static_cast<size_t>(blocks) * kQueryBlock, 0.0f);
  for (int i = 0; i < n; ++i) {
    float* out = q.data() + static_cast<size_t>(i) * dims;
    for (int d = 0; d < dims; ++d) out[d] = query[static_cast<size_t>(i) * dims + d] - mean[d];
    qn[i] = SquaredNorm(out, dims);
  }

  // The take, centred, by dimension; the norms of its rows and of the
  // half-frames between them. One spare zero row past the last keeps
  // dots[j + 1] in bounds.
  const int stride = (m + 1 + kRowBlock - 1) / kRowBlock * kRowBlock;
  std::vector<float> t(static_cast<size_t>(dims) * stride, 0.0f);
  std::vector<float> tn(m), hn(m + 1, kInf);
  std::vector<float> row(dims), previous_row(dims), half(dims);
  for (int j = 0; j < m; ++j) {
    for (int d = 0; d < dims; ++d) {
      row[d] = rows[static_cast<size_t>(j) * dims + d] - mean[d];
      t[static_cast<size_t>(d) * stride + j] = row[d];
    }
    tn[j] = SquaredNorm(row.data(), dims);
    if (j > 0) {
      for (int d = 0; d < dims; ++d) half[d] = 0.5f * (previous_row[d] + row[d]);
      hn[j - 1] = SquaredNorm(half.data(), dims);
    }
    std::swap(row, previous_row);
  }

  // The dot products of one block of query frames; the program's two rows.
  // q.h for a half-frame is (q.a + q.b) / 2, so its cost uses the sum of
  // the neighbours' dots against 2 q.h: the factor 2 is folded into the
  // costs (qn + hn - (dots[j] + dots[j + 1])).
  std::vector<float> dots(static_cast<size_t>(kQueryBlock) * stride);
  Lanes previous(m), current(m);
  for (int b = 0; b < blocks; ++b) {
    BlockDots(q.data() + static_cast<size_t>(b) * kQueryBlock * dims, t.data(), dims, stride, dots.data());
    for (int r = 0; r < kQueryBlock; ++r) {
      const int i = b * kQueryBlock + r;
      if (i >= n) break;
      const float least =
          ProgramRow(previous.even_cost.data() + 2, previous.odd_cost.data() + 2, previous.even_start.data() + 2,
                     previous.odd_start.data() + 2, dots.data() + static_cast<size_t>(r) * stride, tn.data(),
                     hn.data(), qn[i], m, current.even_cost.data() + 2, current.odd_cost.data() + 2,
                     current.even_start.data() + 2, current.odd_start.data() + 2, i == 0);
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
  return Align(query, rows, dims, give_up_above);
}
#endif

FrameAlignment AlignBaseline(absl::Span<const float> query, absl::Span<const float> rows, int dims,
                             double give_up_above) {
  return Align(query, rows, dims, give_up_above);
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
