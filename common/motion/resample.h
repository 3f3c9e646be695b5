// Resampling a motion to another frame rate, rotation-aware: each joint's
// rotation is slerped between the two nearest source frames (never Euler
// angles lerped, which jump at wrap-around and distort at large angles);
// translations are lerped. Frame k of the result is at time k / fps.
#ifndef MOTIONSEARCH_COMMON_MOTION_RESAMPLE_H_
#define MOTIONSEARCH_COMMON_MOTION_RESAMPLE_H_

#include "common/motion/motion.h"

namespace motionsearch {

// Takes `fps` > 0. The result covers [0, duration] of the source: frame
// count floor(duration * fps + 1e-9) + 1. Returns a copy when fps is equal.
Motion Resample(const Motion& motion, double fps);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_MOTION_RESAMPLE_H_
