#include "common/eval/excerpts.h"

#include <algorithm>
#include <cmath>

#include "common/motion/resample.h"

namespace motionsearch {

namespace {

// SplitMix64: a small generator whose output is fixed by its definition,
// unlike std::uniform_*_distribution, whose mapping differs between
// standard libraries. The excerpts must be the same everywhere.
class SplitMix64 {
 public:
  explicit SplitMix64(uint64_t seed) : state_(seed) {}
  uint64_t Next() {
    uint64_t z = (state_ += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  // Uniform in [0, 1).
  double Unit() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  // Uniform in [0, n), n >= 1.
  int Below(int n) { return std::min(n - 1, static_cast<int>(Unit() * n)); }

 private:
  uint64_t state_;
};

// FNV-1a of the id, so each take has a stream of its own.
uint64_t HashId(const std::string& id) {
  uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : id) h = (h ^ c) * 0x100000001b3ULL;
  return h;
}

}  // namespace

std::vector<Excerpt> DrawExcerpts(const std::vector<EvalTake>& takes, const ExcerptPlan& plan) {
  std::vector<Excerpt> out;
  for (int t = 0; t < static_cast<int>(takes.size()); ++t) {
    const EvalTake& take = takes[t];
    if (!take.cmu31 || take.fps <= 0 || take.duration_seconds() < plan.min_take_seconds) continue;
    SplitMix64 rng(plan.seed ^ HashId(take.id));
    for (int k = 0; k < plan.per_take; ++k) {
      const double seconds = plan.min_seconds + rng.Unit() * (plan.max_seconds - plan.min_seconds);
      const int length = std::clamp(static_cast<int>(std::lround(seconds * take.fps)) + 1, 2, take.num_frames);
      const int begin = rng.Below(take.num_frames - length + 1);
      out.push_back({t, {begin, begin + length}});
    }
  }
  return out;
}

double FrameIou(const FrameRange& a, const FrameRange& b) {
  const int inter = std::max(0, std::min(a.end, b.end) - std::max(a.begin, b.begin));
  const int uni = std::max(0, a.end - a.begin) + std::max(0, b.end - b.begin) - inter;
  return uni > 0 ? static_cast<double>(inter) / uni : 0.0;
}

Motion ChangeTempo(const Motion& motion, double tempo) {
  // Sampling the motion at fps / tempo and playing the samples at fps
  // stretches time by 1 / tempo.
  Motion out = Resample(motion, motion.fps / tempo);
  out.fps = motion.fps;
  return out;
}

}  // namespace motionsearch
