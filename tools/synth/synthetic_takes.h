// Deterministic synthetic motion-capture takes with known labels, on the
// CMU 31-joint BVH skeleton ("CMU31": same joint names, topology, channels and
// units as the CMU files in data/cmu; Y up, the character faces +Z at rest,
// its left is +X). They give tests and experiments labeled data of any size
// without the real recordings.
//
// A take is one activity class (walk, run, jump, kick, punch, wave, squat)
// performed for a few seconds: several cycles or repetitions of the class's
// joint-angle curves, varied per take in speed, size, timing, heading, lead
// side and small per-joint noise. Everything is drawn from one 64-bit seed
// with std::mt19937_64 and this file's own distributions, so a seed gives the
// same take, to the byte, on every run. Thread-safe: no shared mutable state.
#ifndef MOTIONSEARCH_TOOLS_SYNTH_SYNTHETIC_TAKES_H_
#define MOTIONSEARCH_TOOLS_SYNTH_SYNTHETIC_TAKES_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/motion/motion.h"

namespace motionsearch::synth {

// The class names, in the order the tool writes them.
const std::vector<std::string>& SyntheticClassNames();

// The CMU31 skeleton with this generator's own proportions: a T-pose rest,
// legs slightly apart, hips about 17 units (ASF units, ~0.056 m) above the floor.
Skeleton Cmu31Skeleton();

// Everything that makes one take differ from another of its class.
struct TakeParams {
  std::string class_name;
  uint64_t seed = 0;
  double fps = 120;
  int num_frames = 0;
  double frequency_hz = 1;   // cycles (strides, repetitions, waves) per second
  double size = 1;           // scales joint-angle excursions and airborne height
  double stride = 0;         // root travel per cycle, units (0: in place)
  double phase = 0;          // where in the cycle the take starts, [0, 1)
  double start_s = 0;        // standing still before the activity fades in
  double tail_s = 0;         // standing still after it fades out
  double warp_depth = 0;     // time warp: the cycle rate varies by +-warp_depth
  double warp_hz = 0;        //   at this rate
  double warp_phase = 0;     //   from this phase, radians
  double heading_deg = 0;    // root yaw at the start; 0 faces +Z
  double turn_deg_per_s = 0; // slow turn, also bending the path
  double start_x = 0;        // root position on the floor at the start
  double start_z = 0;
  double noise_deg = 0;      // amplitude of each joint's smooth noise
  bool lead_right = false;   // which side leads: the kicking leg, waving arm, first punch

  double duration_s() const { return num_frames > 1 ? (num_frames - 1) / fps : 0; }
};

// Draws a take's parameters from `seed`. InvalidArgument for an unknown
// class or an fps outside [1, 1000] (the range the BVH reader accepts).
absl::StatusOr<TakeParams> SampleTakeParams(absl::string_view class_name, uint64_t seed, double fps);

// Renders the take; a pure function of `params`. The motion's id is
// "<class>_<seed>" until the caller names it.
absl::StatusOr<Motion> GenerateTake(const TakeParams& params);

// The seed of take `index` of `class_name` in a set made with `set_seed`:
// independent of which other classes or how many takes the set has.
uint64_t TakeSeed(uint64_t set_seed, absl::string_view class_name, int index);

struct SetOptions {
  std::string out_dir;
  int per_class = 5;
  uint64_t seed = 1;
  double fps = 120;
  std::vector<std::string> classes;  // empty: all classes
};

struct WrittenTake {
  std::string file;  // name inside out_dir, "<class>_<NN>.bvh"
  TakeParams params;
};

// Writes per_class takes of each class to out_dir (created if missing) as
// <class>_<NN>.bvh, NN counting from 01, and out_dir/labels.tsv with one row
// per take: file, class, seed and every parameter. Returns the takes in
// the order written.
absl::StatusOr<std::vector<WrittenTake>> WriteSyntheticSet(const SetOptions& options);

// WriteSyntheticSet, returning the takes' paths in the order
// FindMotionFiles gives them: what a build of the folder reads.
absl::StatusOr<std::vector<std::string>> WriteSyntheticFiles(const SetOptions& options);

// WriteSyntheticFiles, then an index of the takes in `index_dir` with
// `num_shards` shards (default build options): the fixture of the cluster
// tests. The takes' paths, in the order FindMotionFiles gives them.
absl::StatusOr<std::vector<std::string>> WriteAndIndexSyntheticSet(const SetOptions& options,
                                                                   const std::string& index_dir, int num_shards);

}  // namespace motionsearch::synth

#endif  // MOTIONSEARCH_TOOLS_SYNTH_SYNTHETIC_TAKES_H_
