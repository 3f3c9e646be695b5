#include "common/motion/resample.h"

#include <algorithm>
#include <cmath>

namespace motionsearch {

Motion Resample(const Motion& motion, double fps) {
  if (motion.fps == fps || motion.num_frames == 0) {
    Motion copy = motion;
    copy.fps = fps;
    return copy;
  }
  const int nj = motion.skeleton.num_joints();
  const int frames = static_cast<int>(std::floor(motion.duration_seconds() * fps + 1e-9)) + 1;
  Motion out;  // metadata only: the frame arrays are rebuilt below
  out.id = motion.id;
  out.source_path = motion.source_path;
  out.format = motion.format;
  out.skeleton = motion.skeleton;
  out.fps = fps;
  out.num_frames = frames;
  out.rotations.resize(static_cast<size_t>(frames) * nj);
  out.translations.resize(static_cast<size_t>(frames) * nj);
  for (int k = 0; k < frames; ++k) {
    const double src = k * motion.fps / fps;
    const int a = std::min(static_cast<int>(src), motion.num_frames - 1);
    const int b = std::min(a + 1, motion.num_frames - 1);
    const double t = src - a;
    for (int j = 0; j < nj; ++j) {
      const size_t dst = static_cast<size_t>(k) * nj + j;
      out.rotations[dst] = motion.rotation(a, j).slerp(t, motion.rotation(b, j));
      out.translations[dst] = (1 - t) * motion.translation(a, j) + t * motion.translation(b, j);
    }
  }
  return out;
}

}  // namespace motionsearch
