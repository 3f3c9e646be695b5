// Honest variations of a real take, for growing a benchmark set out of a few
// hundred recordings: a smooth time warp, a left/right mirror and a small
// smooth perturbation. Each is a function on Motion; MakeVariant chains them.
//
// Every random choice comes from std::mt19937_64 (its output sequence is fixed
// by the C++ standard) turned into doubles by our own bit conversion, because
// the standard distributions differ between library implementations. So a
// variant is a function of (source take, variant seed) alone; results are
// byte-identical on one platform (std::sin and friends may differ in the last
// bit between C libraries). Pure functions; thread-safe.
#ifndef MOTIONSEARCH_TOOLS_GROW_VARIATION_H_
#define MOTIONSEARCH_TOOLS_GROW_VARIATION_H_

#include <cstdint>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/motion/motion.h"

namespace motionsearch::grow {

// --- Randomness -------------------------------------------------------------

// The seed of variant `variant` of the take `source_id` in a set grown with
// `seed`: well mixed, so neighbouring variants and takes are unrelated.
uint64_t VariantSeed(uint64_t seed, absl::string_view source_id, int variant);

// --- Time warp ---------------------------------------------------------------

// Output time tau (seconds, frame k at k / fps) samples the source at
//   t(tau) = speed * (tau + amplitude_s * (sin(2 pi tau / period_s + phase) - sin(phase)))
// so t(0) = 0, and t is monotone while |amplitude_s * 2 pi / period_s| < 1.
struct WarpParams {
  double speed = 1;        // > 0; above 1 plays faster, giving fewer frames
  double amplitude_s = 0;  // a, seconds
  double period_s = 1;     // P, seconds, > 0
  double phase = 0;        // radians
};

// The largest relative change of the playback rate, |a * 2 pi / P|.
double WarpSlope(const WarpParams& warp);

// The (fractional) source frame that output frame `k` samples.
double WarpedSourceFrame(const WarpParams& warp, double fps, int k);

// Frames of the warped take: every k whose source frame lies within the
// source's `source_frames` frames. At least 1. For a warp TimeWarp accepts.
int WarpedFrameCount(const WarpParams& warp, double fps, int source_frames);

// Samples the source at the warped times: rotations slerped between the two
// nearest source frames, translations lerped; the fps stays the source's.
// Errors for a take without frames, a non-positive speed or period, or a warp
// that is not monotone (slope >= 1).
absl::StatusOr<Motion> TimeWarp(const Motion& source, const WarpParams& warp);

// --- Mirror ------------------------------------------------------------------

// Per joint, the joint whose data it takes in the mirror image: the joint
// named with the other side ("Left"/"Right" anywhere in the name, or a single
// L/R letter at the start or after a separator, any case: LHipJoint/RHipJoint,
// LThumb/RThumb, lhumerus/rhumerus, CC_Base_L_Thigh/CC_Base_R_Thigh). A joint
// with no such partner in the skeleton is its own.
std::vector<int> MirrorPartners(const Skeleton& skeleton);

// OK when reflecting the skeleton across the X = 0 plane maps it onto itself
// with every joint on its partner: partners' parents are partners, channels
// agree, and offsets and end sites mirror within 5% of the rest pose's size
// (the CMU subjects' own left/right differences reach about 1.3%). The rest
// pose is then left/right symmetric and Mirror gives a true mirror image;
// otherwise a FailedPrecondition names the first joint that does not fit.
absl::Status CheckMirrorSymmetric(const Skeleton& skeleton);

// The take reflected across the X = 0 (sagittal) plane: each joint gets its
// partner's data, rotations q = (w, x, y, z) become (w, x, -y, -z) and
// translations (x, y, z) become (-x, y, z). The skeleton stays as it is: a
// translation axis the joint has no position channel for keeps the joint's
// own offset, so the motion still matches the skeleton it is written with.
// So on a skeleton whose sides differ slightly (CMU's do, see
// CheckMirrorSymmetric) the right arm's reflected motion is played by the
// left arm's own bones, and joints land that little off the exact mirror
// image. Applying it twice gives the take back exactly.
Motion Mirror(const Motion& source);

// --- Perturbation ------------------------------------------------------------

struct NoiseParams {
  double amplitude_deg = 0;  // bound on each joint's rotation change
  double height_scale = 1;   // factor on the root's height (Y translation)
  uint64_t seed = 0;         // for the noise's axes, frequencies and phases
};

// Right-multiplies the rotation of every joint with three rotation channels
// by a smooth noise rotation: its rotation vector is a weighted sum of three
// slow sinusoids (0.1-0.7 Hz) along random axes, scaled so that the angle
// never exceeds `amplitude_deg`. Joints with fewer rotation channels are left
// alone, since a rotation about an axis they lack would be lost when written.
// Scales the root's Y translation when the root has a Yposition channel.
Motion Perturb(const Motion& source, const NoiseParams& noise);

// --- Variants ----------------------------------------------------------------

struct VariantSpec {
  uint64_t seed = 0;
  bool mirror = false;
  WarpParams warp;
  NoiseParams noise;
};

// Draws a variant's parameters from its seed: speed log-uniform in
// [0.8, 1.25], warp slope in [0, 0.25] with period 2-6 s and a random phase,
// noise amplitude 1-2 degrees, root height scale 0.98-1.02.
VariantSpec DrawVariantSpec(uint64_t variant_seed, bool mirror);

// Time warp, then mirror when asked, then perturbation.
absl::StatusOr<Motion> MakeVariant(const Motion& source, const VariantSpec& spec);

}  // namespace motionsearch::grow

#endif  // MOTIONSEARCH_TOOLS_GROW_VARIATION_H_
