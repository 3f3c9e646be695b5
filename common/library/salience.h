// Pattern salience: how much a quasi-match on a pattern should count, from
// how often the pattern occurs in the repository the library was built from.
// What a kick shares with another kick (the swing of the leg) is rare; what
// it shares with a walk (the steps up to the ball) is everywhere, so shared
// rare structure is stronger evidence of the same motion (docs/scoring.md,
// "Salience"). Pure functions; thread-safe.
#ifndef MOTIONSEARCH_COMMON_LIBRARY_SALIENCE_H_
#define MOTIONSEARCH_COMMON_LIBRARY_SALIENCE_H_

#include <cstdint>
#include <vector>

#include "absl/types/span.h"

namespace motionsearch {

// Inverse pattern frequency: s(p) = log(1 + total / count(p)), scaled so
// that its mean over the counted segments, sum count(p) s(p) / total, is 1
// (a typical segment keeps the weight 1 it has without salience). Every
// count must be at least 1; the result is positive, one value per pattern.
std::vector<double> PatternSalience(absl::Span<const uint32_t> counts);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_LIBRARY_SALIENCE_H_
