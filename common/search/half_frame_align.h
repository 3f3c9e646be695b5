// The two builds of AlignOnHalfFrames (refine.h): for AVX2 and for the
// x86-64 baseline, the same bits (half_frame_align.cc says why). The search
// calls AlignOnHalfFrames, which picks by the CPU; this header is for the
// test that compares them and for the benchmark.
#ifndef MOTIONSEARCH_COMMON_SEARCH_HALF_FRAME_ALIGN_H_
#define MOTIONSEARCH_COMMON_SEARCH_HALF_FRAME_ALIGN_H_

#include "absl/types/span.h"
#include "common/search/refine.h"

namespace motionsearch {

enum class AlignCode { kBaseline, kAvx2 };
// Whether this CPU runs the AVX2 build (false off x86-64).
bool CpuHasAvx2();
// AlignOnHalfFrames with the build `code` (the baseline when the CPU has no AVX2).
FrameAlignment AlignOnHalfFramesWith(AlignCode code, absl::Span<const float> query, absl::Span<const float> rows,
                                     int dims, double give_up_above);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_SEARCH_HALF_FRAME_ALIGN_H_
