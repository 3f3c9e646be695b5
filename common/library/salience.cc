#include "common/library/salience.h"

#include <cmath>

namespace motionsearch {

std::vector<double> PatternSalience(absl::Span<const uint32_t> counts) {
  double total = 0;
  for (uint32_t c : counts) total += c;
  std::vector<double> salience(counts.size());
  double weighted_sum = 0;  // sum over segments of s(p), before scaling
  for (size_t p = 0; p < counts.size(); ++p) {
    salience[p] = std::log1p(total / counts[p]);
    weighted_sum += counts[p] * salience[p];
  }
  const double mean = weighted_sum / total;
  for (double& s : salience) s /= mean;
  return salience;
}

}  // namespace motionsearch
