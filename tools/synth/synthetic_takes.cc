#include "tools/synth/synthetic_takes.h"

#include "common/util/random.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <optional>
#include <random>
#include <utility>

#include "absl/container/flat_hash_set.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/strip.h"
#include "absl/types/span.h"
#include "common/import/import.h"
#include "common/index/index_builder.h"
#include "common/import/bvh_writer.h"
#include "common/motion/rotation.h"

namespace motionsearch::synth {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDegToRad = kPi / 180;
// Seconds over which an activity fades in from, and back out to, standing.
constexpr double kRampS = 0.6;
// Digits after the point in the written files, as in the CMU files.
constexpr int kDecimals = 4;
constexpr double kMinFps = 1, kMaxFps = 1000;

// ---------------------------------------------------------------------------
// Randomness. std::mt19937_64's raw output is fixed by the standard; the
// std:: distributions are not, so uniforms come from common/util/random.h.

struct Range {
  double lo, hi;
};

double Lerp(Range r, double u) { return r.lo + (r.hi - r.lo) * u; }
double Draw(std::mt19937_64& rng, Range r) { return Lerp(r, Uniform01(rng)); }

// Independent streams for one take's parameters and its noise.
enum Stream : uint64_t { kParamsStream = 1, kNoiseStream = 2 };
std::mt19937_64 RngFor(uint64_t seed, Stream stream) { return std::mt19937_64(Mix64(seed ^ Mix64(stream))); }

// ---------------------------------------------------------------------------
// The skeleton.

// "LeftArm" <-> "RightArm", "LHipJoint" <-> "RHipJoint"; central joints map to themselves.
std::string MirrorName(absl::string_view name) {
  if (absl::ConsumePrefix(&name, "Left")) return absl::StrCat("Right", name);
  if (absl::ConsumePrefix(&name, "Right")) return absl::StrCat("Left", name);
  if (name.size() > 1 && (name[0] == 'L' || name[0] == 'R') && std::isupper(static_cast<unsigned char>(name[1]))) {
    return absl::StrCat(name[0] == 'L' ? "R" : "L", name.substr(1));
  }
  return std::string(name);
}

struct Bone {
  const char* name;
  const char* parent;  // listed earlier
  std::array<double, 3> offset;
  std::optional<std::array<double, 3>> end_site = std::nullopt;
};

// Hand-made proportions for an adult of about 1.65 m, in ASF units of
// 0.45 inch (1 unit ~ 0.056 m), in the world-aligned rest frame: Y up, the
// character faces +Z, its left is +X. Arms straight out (T-pose); legs 10°
// apart. Each joint sits where its parent's bone ends, as in the CMU files.
constexpr Bone kLeftLeg[] = {
    {"LHipJoint", "Hips", {0, 0, 0}},
    {"LeftUpLeg", "LHipJoint", {1.6, -1.7, 0.6}},
    {"LeftLeg", "LeftUpLeg", {1.27, -7.19, 0}},  // thigh 7.3 units, 10° out
    {"LeftFoot", "LeftLeg", {1.29, -7.29, 0}},   // shin 7.4
    {"LeftToeBase", "LeftFoot", {0.2, -1.1, 2.4}, std::array<double, 3>{0, 0, 1.2}},
};
constexpr Bone kSpine[] = {
    {"LowerBack", "Hips", {0, 0, 0}},
    {"Spine", "LowerBack", {0, 2.1, -0.15}},
    {"Spine1", "Spine", {0, 2.3, 0}},
    {"Neck", "Spine1", {0, 2.3, 0.1}},
    {"Neck1", "Neck", {0, 1.6, 0.2}},
    {"Head", "Neck1", {0, 1.6, 0.05}, std::array<double, 3>{0, 1.9, 0}},
};
constexpr Bone kLeftArm[] = {
    {"LeftShoulder", "Spine1", {0, 2.3, 0.1}},  // the clavicle starts at the top of the thorax
    {"LeftArm", "LeftShoulder", {3.1, 0.9, -0.3}},
    {"LeftForeArm", "LeftArm", {5.2, 0, 0}},
    {"LeftHand", "LeftForeArm", {4.2, 0, 0}},
    {"LeftFingerBase", "LeftHand", {1.3, 0, 0}},
    {"LeftHandIndex1", "LeftFingerBase", {0.7, 0, 0}, std::array<double, 3>{0.6, 0, 0}},
    {"LThumb", "LeftHand", {0.9, -0.1, 0.35}, std::array<double, 3>{0.5, 0, 0.5}},
};

// Appends the bones as joints, mirrored to the right side (x negated) if asked.
void AddBones(absl::Span<const Bone> bones, bool mirror, std::vector<Joint>* joints) {
  const auto vector = [mirror](const std::array<double, 3>& v) {
    return Eigen::Vector3d(mirror ? -v[0] : v[0], v[1], v[2]);
  };
  for (const Bone& b : bones) {
    Joint j;
    j.name = mirror ? MirrorName(b.name) : b.name;
    const std::string parent = mirror ? MirrorName(b.parent) : b.parent;
    for (int i = 0; i < static_cast<int>(joints->size()); ++i) {
      if ((*joints)[i].name == parent) j.parent = i;
    }
    j.offset = vector(b.offset);
    if (b.end_site) j.end_site = vector(*b.end_site);
    j.channels = {Channel::kZrotation, Channel::kYrotation, Channel::kXrotation};
    joints->push_back(std::move(j));
  }
}

// ---------------------------------------------------------------------------
// Joint angles.
//
// Every joint's rotation, relative to the T-pose rest, is
//   Rx(x) · Rz(z) · Ry(y) · Rx(twist)
// so that for each limb one angle means one anatomical motion. Left side, in
// the rest frames (Y up, facing +Z, left = +X):
//   x:     negative swings a hanging limb forward (hip flexion, forward arm
//          swing); positive bends the knee, points the foot (plantarflexion)
//          and bends the spine, neck or pelvis forward.
//   z:     positive raises the left arm (it hangs at -78), abducts the leg,
//          and side-bends the spine toward the right.
//   y:     turns about the vertical: negative brings the left side forward;
//          for the forearm (along X) negative flexes the elbow.
//   twist: turns an arm about its own length before it is raised.
// The right side mirrors the left: its y and z have the opposite sign.
enum Dof { kX, kZ, kY, kTwist, kNumDofs };
using JointAngles = std::array<double, kNumDofs>;

bool FlipsInMirror(Dof d) { return d == kZ || d == kY; }

Eigen::Quaterniond JointRotation(const JointAngles& a) {
  return EulerToQuaternion({0, 2, 1}, Eigen::Vector3d(a[kX], a[kZ], a[kY])) * AxisRotation(0, a[kTwist] * kDegToRad);
}

struct Key {
  double phase;  // in [0, 1), increasing along a list
  double degrees;
};
using Keys = std::vector<Key>;

// A smooth periodic curve through keys over one cycle: a monotone cubic
// (PCHIP), so it never overshoots the keys; a curve held between two equal
// keys stays put, and its extremes are the keyed ones. No keys: 0.
class PeriodicCurve {
 public:
  explicit PeriodicCurve(const Keys& keys) : keys_(keys), slopes_(keys.size(), 0.0) {
    const int n = static_cast<int>(keys.size());
    if (n < 2) return;
    for (int i = 0; i < n; ++i) {
      const double h_in = Gap(i - 1), h_out = Gap(i);
      const double d_in = (keys_[i].degrees - keys_[(i + n - 1) % n].degrees) / h_in;
      const double d_out = (keys_[(i + 1) % n].degrees - keys_[i].degrees) / h_out;
      if (d_in * d_out <= 0) continue;  // a turning point: flat, so no overshoot
      const double w_in = 2 * h_out + h_in, w_out = h_out + 2 * h_in;
      slopes_[i] = (w_in + w_out) / (w_in / d_in + w_out / d_out);
    }
  }

  double operator()(double phase) const {
    const int n = static_cast<int>(keys_.size());
    if (n == 0) return 0;
    if (n == 1) return keys_[0].degrees;
    phase -= std::floor(phase);
    // The segment starting at the last key at or before `phase`; before the
    // first key, the one from the last key, wrapping around.
    int i = n - 1;
    while (i >= 0 && keys_[i].phase > phase) --i;
    if (i < 0) i = n - 1;
    double start = keys_[i].phase;
    if (start > phase) start -= 1;
    const int j = (i + 1) % n;
    const double h = Gap(i);
    const double s = (phase - start) / h, s2 = s * s, s3 = s2 * s;
    return (2 * s3 - 3 * s2 + 1) * keys_[i].degrees + (s3 - 2 * s2 + s) * h * slopes_[i] +
           (-2 * s3 + 3 * s2) * keys_[j].degrees + (s3 - s2) * h * slopes_[j];
  }

 private:
  // Phase from key i to the next, wrapping around the cycle.
  double Gap(int i) const {
    const int n = static_cast<int>(keys_.size());
    i = (i + n) % n;
    const double gap = keys_[(i + 1) % n].phase - keys_[i].phase;
    return gap > 0 ? gap : gap + 1;
  }

  Keys keys_;
  std::vector<double> slopes_;
};

// Whether a curve also drives the mirrored joint (the other side, or for a
// central joint the same joint with y and z negated): in step, or half a
// cycle later as in gaits and alternating punches.
enum class Mirror { kNone, kInPhase, kAntiphase };

struct Curve {
  const char* joint;  // as for a take led by the left side
  Dof dof;
  double bias;  // degrees, held while the activity is on
  Keys keys;    // degrees over one cycle, scaled by the take's size
  Mirror mirror = Mirror::kNone;
};

// An activity: its joint-angle curves over one cycle and how the root moves.
// Angles are offsets from the neutral standing pose below.
struct ClassSpec {
  const char* name;
  Range frequency_hz;
  Range duration_s;
  Range stride;         // root travel per cycle (units), smallest to largest take
  Keys travel;          // relative root speed over the cycle
  Keys clearance;       // feet above the floor (units): airborne phases
  std::vector<Curve> curves;
};

// Standing: arms down, elbows and knees soft, feet under the hips.
const std::vector<Curve>& NeutralPose() {
  static const std::vector<Curve> pose = {
      {"LeftArm", kZ, -78, {}, Mirror::kInPhase},
      {"LeftForeArm", kY, -12, {}, Mirror::kInPhase},
      {"LeftUpLeg", kZ, -6, {}, Mirror::kInPhase},
      {"LeftLeg", kX, 3, {}, Mirror::kInPhase},
      {"LeftFoot", kX, -3, {}, Mirror::kInPhase},
  };
  return pose;
}

// Hinges that must not bend backwards, whatever size and noise add up to.
struct Limit {
  const char* joint;  // left side; mirrored for the right
  Dof dof;
  double lo, hi;
};
constexpr std::array<Limit, 2> kLimits = {{{"LeftLeg", kX, 0, 150}, {"LeftForeArm", kY, -150, 0}}};

// Walk: one cycle is a stride; the left heel strikes at phase 0 and the left
// foot leaves the ground at about 0.6.
ClassSpec Walk() {
  return {"walk", {0.8, 1.05}, {3, 10}, {22, 28}, {{0, 1}}, {},
          {
              {"LeftUpLeg", kX, 0, {{0, -25}, {0.5, 25}}, Mirror::kAntiphase},
              {"LeftLeg", kX, 0, {{0, 3}, {0.12, 15}, {0.4, 4}, {0.72, 60}, {0.92, 8}}, Mirror::kAntiphase},
              {"LeftFoot", kX, 0, {{0, -3}, {0.08, 6}, {0.4, -10}, {0.6, 15}, {0.75, -3}}, Mirror::kAntiphase},
              {"LeftToeBase", kX, 0, {{0, 0}, {0.45, 0}, {0.58, -25}, {0.7, 0}}, Mirror::kAntiphase},
              // Arms counter-swing the legs.
              {"LeftArm", kX, 0, {{0, 15}, {0.5, -18}}, Mirror::kAntiphase},
              {"LeftForeArm", kY, -8, {{0, 0}, {0.5, -12}}, Mirror::kAntiphase},
              // The pelvis turns with the forward leg and drops on the swing side; the chest turns back.
              {"Hips", kY, 0, {{0, -5}, {0.5, 5}}},
              {"Hips", kZ, 0, {{0.25, 2.5}, {0.75, -2.5}}},
              {"Spine1", kY, 0, {{0, 8}, {0.5, -8}}},
              {"Neck", kY, 0, {{0, -3}, {0.5, 3}}},
              // Slight torso bob, twice a stride.
              {"LowerBack", kX, 2, {{0, 1.5}, {0.25, -1}, {0.5, 1.5}, {0.75, -1}}},
          }};
}

// Run: stance from 0 to about 0.38, then flight until the other foot lands at 0.5.
ClassSpec Run() {
  return {"run", {1.25, 1.55}, {3, 8}, {36, 48}, {{0, 1}},
          {{0, 0}, {0.36, 0}, {0.44, 1.3}, {0.5, 0}, {0.86, 0}, {0.94, 1.3}},
          {
              {"LeftUpLeg", kX, -5, {{0, -30}, {0.38, 20}, {0.75, -55}}, Mirror::kAntiphase},
              {"LeftLeg", kX, 0, {{0, 20}, {0.15, 40}, {0.38, 15}, {0.7, 110}, {0.92, 35}}, Mirror::kAntiphase},
              {"LeftFoot", kX, 0, {{0, -5}, {0.15, -18}, {0.38, 30}, {0.6, 0}, {0.9, -5}}, Mirror::kAntiphase},
              {"LeftToeBase", kX, 0, {{0, 0}, {0.3, -20}, {0.42, 0}}, Mirror::kAntiphase},
              // Elbows bent about 90°, arms pumping against the legs.
              {"LeftArm", kX, 0, {{0, 35}, {0.5, -45}}, Mirror::kAntiphase},
              {"LeftArm", kZ, 8, {}, Mirror::kInPhase},
              {"LeftForeArm", kY, -78, {{0, 10}, {0.5, -15}}, Mirror::kAntiphase},
              {"Hips", kY, 0, {{0, -7}, {0.5, 7}}},
              {"Spine1", kY, 0, {{0, 10}, {0.5, -10}}},
              // Forward lean, head up.
              {"Spine", kX, 8, {{0, 1}, {0.25, -1}, {0.5, 1}, {0.75, -1}}},
              {"Neck", kX, -6, {}},
          }};
}

// Jump: stand, crouch (0.2), take off (0.32), fly, land (0.6), absorb
// (0.72), stand. Forward jumps travel only in the air.
ClassSpec Jump() {
  return {"jump", {0.55, 0.8}, {4, 10}, {0, 9}, {{0, 0}, {0.32, 0}, {0.46, 1}, {0.6, 0}},
          {{0, 0}, {0.32, 0}, {0.46, 4}, {0.6, 0}},
          {
              {"Hips", kX, 0, {{0, 0}, {0.2, 20}, {0.32, -5}, {0.46, 5}, {0.6, 10}, {0.72, 18}, {0.9, 0}}},
              {"LeftUpLeg", kX, 0, {{0, 0}, {0.2, -70}, {0.32, 8}, {0.46, -30}, {0.6, -25}, {0.72, -60}, {0.9, 0}},
               Mirror::kInPhase},
              {"LeftLeg", kX, 0, {{0, 0}, {0.2, 85}, {0.32, 2}, {0.46, 45}, {0.6, 25}, {0.72, 75}, {0.9, 0}},
               Mirror::kInPhase},
              {"LeftFoot", kX, 0, {{0, 0}, {0.2, -30}, {0.32, 35}, {0.46, 15}, {0.6, -5}, {0.72, -28}, {0.9, 0}},
               Mirror::kInPhase},
              // Arms swing back in the crouch, then forward and up to drive the jump.
              {"LeftArm", kX, 0, {{0, 0}, {0.2, 35}, {0.32, -140}, {0.46, -150}, {0.62, -60}, {0.75, -15}, {0.9, 0}},
               Mirror::kInPhase},
              {"LeftForeArm", kY, 0, {{0, 0}, {0.2, -10}, {0.32, -5}, {0.62, -25}, {0.9, 0}}, Mirror::kInPhase},
              {"Spine", kX, 0, {{0, 0}, {0.2, 18}, {0.32, -5}, {0.46, 0}, {0.72, 15}, {0.9, 0}}},
              {"Neck", kX, 0, {{0, 0}, {0.2, -15}, {0.32, 0}, {0.72, -12}, {0.9, 0}}},
          }};
}

// Kick with the lead (left) leg: stand, chamber (0.32), snap the knee
// straight (0.42), re-chamber, put the foot down (0.7); the arms balance.
ClassSpec Kick() {
  return {"kick", {0.45, 0.7}, {5, 10}, {0, 0}, {{0, 1}}, {},
          {
              {"LeftUpLeg", kX, 0, {{0, 0}, {0.2, 0}, {0.32, -60}, {0.42, -85}, {0.52, -65}, {0.68, -5}, {0.78, 0}}},
              {"LeftLeg", kX, 0, {{0, 0}, {0.2, 5}, {0.32, 95}, {0.42, 5}, {0.52, 85}, {0.68, 15}, {0.78, 0}}},
              {"LeftFoot", kX, 0, {{0, 0}, {0.2, 0}, {0.32, 15}, {0.42, 30}, {0.52, 10}, {0.78, 0}}},
              // The support leg bends a little and stays flat on the floor under the tilted pelvis.
              {"RightUpLeg", kX, 0, {{0, 0}, {0.2, -5}, {0.42, 5}, {0.68, -5}, {0.78, 0}}},
              {"RightLeg", kX, 0, {{0, 0}, {0.2, 10}, {0.42, 18}, {0.68, 10}, {0.78, 0}}},
              {"RightFoot", kX, 0, {{0, 0}, {0.2, -5}, {0.42, -11}, {0.68, -5}, {0.78, 0}}},
              // Pelvis and back lean away from the kick.
              {"Hips", kX, 0, {{0, 0}, {0.2, 0}, {0.42, -12}, {0.68, 0}}},
              {"Spine", kX, 0, {{0, 0}, {0.2, 0}, {0.42, -10}, {0.68, 0}}},
              // Arms out for balance, the one opposite the kick forward.
              {"LeftArm", kZ, 0, {{0, 0}, {0.2, 10}, {0.42, 40}, {0.6, 25}, {0.8, 0}}, Mirror::kInPhase},
              {"LeftArm", kX, 0, {{0, 0}, {0.2, 0}, {0.42, 25}, {0.68, 0}}},
              {"RightArm", kX, 0, {{0, 0}, {0.2, 0}, {0.42, -35}, {0.68, 0}}},
              {"LeftForeArm", kY, -20, {}, Mirror::kInPhase},
          }};
}

// Punch: fists up in guard; the lead (left) arm jabs straight forward at
// 0.1 and is back by 0.22, the other arm half a cycle later. The chest
// turns into each punch; knees stay bent in a fighting stance.
ClassSpec Punch() {
  return {"punch", {0.7, 1.1}, {3, 8}, {0, 0}, {{0, 1}}, {},
          {
              {"LeftArm", kX, -45, {{0, 0}, {0.1, -45}, {0.22, 0}}, Mirror::kAntiphase},
              {"LeftArm", kZ, -8, {{0, 0}, {0.1, -20}, {0.22, 0}}, Mirror::kAntiphase},
              {"LeftForeArm", kY, -118, {{0, 0}, {0.1, 118}, {0.22, 0}}, Mirror::kAntiphase},
              {"LeftShoulder", kY, 0, {{0, 0}, {0.1, -10}, {0.22, 0}}, Mirror::kAntiphase},
              {"Spine1", kY, 0, {{0, 0}, {0.1, -15}, {0.22, 0}}, Mirror::kAntiphase},
              {"LeftUpLeg", kX, -12, {}, Mirror::kInPhase},
              {"LeftUpLeg", kZ, 4, {}, Mirror::kInPhase},
              {"LeftLeg", kX, 20, {}, Mirror::kInPhase},
              {"LeftFoot", kX, -8, {}, Mirror::kInPhase},
              {"Head", kX, 8, {}},  // chin down
          }};
}

// Wave with the lead (left) arm: the upper arm out and above the shoulder,
// turned so the elbow bends upward, the forearm swinging side to side.
ClassSpec Wave() {
  return {"wave", {1.6, 2.6}, {3, 8}, {0, 0}, {{0, 1}}, {},
          {
              {"LeftArm", kZ, 108, {{0, 4}, {0.5, -4}}},
              {"LeftArm", kTwist, -90, {}},
              {"LeftForeArm", kY, -78, {{0, -25}, {0.5, 25}}},
              {"LeftHand", kY, 0, {{0.1, -10}, {0.6, 10}}},  // the hand lags the forearm
              {"Spine1", kZ, 3, {}},                          // lean away from the raised arm
          }};
}

// Squat: stand, go down by 0.45, hold, be up again by 0.92. Pelvis, hips,
// knees and ankles share one timing so the feet stay flat; arms held forward.
ClassSpec Squat() {
  const auto down = [](double bottom) { return Keys{{0, 0}, {0.08, 0}, {0.45, bottom}, {0.55, bottom}, {0.92, 0}}; };
  return {"squat", {0.28, 0.42}, {6, 10}, {0, 0}, {{0, 1}}, {},
          {
              {"Hips", kX, 0, down(30)},
              {"LeftUpLeg", kX, 0, down(-115), Mirror::kInPhase},
              {"LeftUpLeg", kZ, 0, down(8), Mirror::kInPhase},  // knees out over the toes
              {"LeftLeg", kX, 0, down(120), Mirror::kInPhase},
              {"LeftFoot", kX, 0, down(-32), Mirror::kInPhase},
              {"LowerBack", kX, 0, down(-10)},  // chest stays up
              {"Neck", kX, 0, down(-12)},
              {"LeftArm", kX, -80, down(-10), Mirror::kInPhase},
              {"LeftArm", kZ, -12, {}, Mirror::kInPhase},
          }};
}

const std::vector<ClassSpec>& Classes() {
  static const std::vector<ClassSpec> classes = {Walk(), Run(), Jump(), Kick(), Punch(), Wave(), Squat()};
  return classes;
}

const ClassSpec* FindClass(absl::string_view name) {
  for (const ClassSpec& c : Classes()) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

absl::Status UnknownClassError(absl::string_view name) {
  return absl::InvalidArgumentError(absl::StrCat("unknown class '", name,
                                                 "'; known: ", absl::StrJoin(SyntheticClassNames(), ", ")));
}

// ---------------------------------------------------------------------------
// Turning curves into per-frame joint angles.

// One curve bound to one joint of the skeleton.
struct Track {
  int joint;
  Dof dof;
  double sign;         // -1 where mirroring negates the angle
  double phase_shift;  // cycles
  double bias;
  PeriodicCurve shape;
};

// The joint of `name`, mirrored when `mirrored`; InternalError for a name
// the skeleton lacks (a mistake in the tables above).
absl::StatusOr<int> ResolveJoint(const Skeleton& skeleton, absl::string_view name, bool mirrored) {
  const std::string resolved = mirrored ? MirrorName(name) : std::string(name);
  const int j = skeleton.FindJoint(resolved);
  if (j < 0) return absl::InternalError(absl::StrCat("synthetic class tables name unknown joint '", resolved, "'"));
  return j;
}

// Binds curves to joints. A right-led take mirrors every curve, so a table
// written for the left side serves both.
absl::StatusOr<std::vector<Track>> MakeTracks(const std::vector<Curve>& curves, const Skeleton& skeleton,
                                              bool lead_right) {
  std::vector<Track> tracks;
  for (const Curve& c : curves) {
    const double flip = FlipsInMirror(c.dof) ? -1 : 1;
    const PeriodicCurve shape(c.keys);
    for (bool mirrored : {false, true}) {
      if (mirrored && c.mirror == Mirror::kNone) continue;
      // Mirroring twice (the other side of a right-led take) is no mirroring.
      const bool other_side = mirrored != lead_right;
      absl::StatusOr<int> joint = ResolveJoint(skeleton, c.joint, other_side);
      if (!joint.ok()) return joint.status();
      const double shift = mirrored && c.mirror == Mirror::kAntiphase ? 0.5 : 0;
      tracks.push_back({*joint, c.dof, other_side ? flip : 1, shift, c.bias, shape});
    }
  }
  return tracks;
}

void AddTracks(const std::vector<Track>& tracks, double phase, double size, double gain,
               std::vector<JointAngles>* angles) {
  for (const Track& t : tracks) {
    (*angles)[t.joint][t.dof] += gain * t.sign * (t.bias + size * t.shape(phase + t.phase_shift));
  }
}

// Smooth per-joint noise: for every joint and axis, two slow sines with
// random rates and phases. Zero-mean, differentiable, cheap.
struct Wobble {
  int joint;
  Dof dof;
  double degrees, hz, phase;
};

std::vector<Wobble> MakeNoise(const TakeParams& p, const Skeleton& skeleton) {
  std::mt19937_64 rng = RngFor(p.seed, kNoiseStream);
  std::vector<Wobble> noise;
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    // The CMU files hold the hip joints at 0: their ASF bones have no degrees of freedom.
    if (absl::EndsWith(skeleton.joint(j).name, "HipJoint")) continue;
    for (Dof d : {kX, kZ, kY}) {
      noise.push_back({j, d, 0.7 * p.noise_deg, Draw(rng, {0.1, 0.8}), Draw(rng, {0, 2 * kPi})});
      noise.push_back({j, d, 0.3 * p.noise_deg, Draw(rng, {0.8, 2.0}), Draw(rng, {0, 2 * kPi})});
    }
  }
  return noise;
}

void AddNoise(const std::vector<Wobble>& noise, double t, std::vector<JointAngles>* angles) {
  for (const Wobble& w : noise) (*angles)[w.joint][w.dof] += w.degrees * std::sin(2 * kPi * w.hz * t + w.phase);
}

struct BoundLimit {
  int joint;
  Dof dof;
  double lo, hi;
};

absl::StatusOr<std::vector<BoundLimit>> MakeLimits(const Skeleton& skeleton) {
  std::vector<BoundLimit> limits;
  for (const Limit& l : kLimits) {
    for (bool mirrored : {false, true}) {
      absl::StatusOr<int> joint = ResolveJoint(skeleton, l.joint, mirrored);
      if (!joint.ok()) return joint.status();
      const bool flip = mirrored && FlipsInMirror(l.dof);
      limits.push_back({*joint, l.dof, flip ? -l.hi : l.lo, flip ? -l.lo : l.hi});
    }
  }
  return limits;
}

// ---------------------------------------------------------------------------
// Timing: where in the activity time t falls.

double Smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}

struct Timing {
  double envelope;  // 0 standing still .. 1 fully active
  double phase;     // cycle position (unwrapped)
  double rate;      // d(phase)/dt, cycles per second
};

// The activity fades in after start_s and has faded out tail_s before the
// end of the take. Its clock runs
// at a smoothly varying rate, 1 + warp_depth·cos(...), which stays positive
// (warp_depth < 1) so time never runs backwards.
Timing TimingAt(const TakeParams& p, double t) {
  const double end = p.duration_s() - p.tail_s;
  Timing timing;
  timing.envelope = Smoothstep((t - p.start_s) / kRampS) * Smoothstep((end - t) / kRampS);
  const double u = std::max(0.0, t - p.start_s);
  const double w = 2 * kPi * p.warp_hz;
  const double warped = u + p.warp_depth / w * (std::sin(w * u + p.warp_phase) - std::sin(p.warp_phase));
  timing.phase = p.phase + p.frequency_hz * warped;
  timing.rate = t > p.start_s ? p.frequency_hz * (1 + p.warp_depth * std::cos(w * u + p.warp_phase)) : 0;
  return timing;
}

// ---------------------------------------------------------------------------
// Root motion.

// Points of the feet that can touch the floor, each with how far above the
// floor it is when standing at rest (the ankle stands in for the heel).
struct Contact {
  int joint;
  Eigen::Vector3d local;  // from the joint, in its frame
  double rest_height;
};

std::vector<Contact> MakeContacts(const Skeleton& skeleton) {
  std::vector<Contact> contacts;
  for (const char* name : {"LeftFoot", "LeftToeBase", "RightFoot", "RightToeBase"}) {
    const int j = skeleton.FindJoint(name);
    contacts.push_back({j, Eigen::Vector3d::Zero(), 0});
    if (skeleton.joint(j).end_site) contacts.push_back({j, *skeleton.joint(j).end_site, 0});
  }
  std::vector<Eigen::Vector3d> positions;
  std::vector<Eigen::Quaterniond> orientations;
  ForwardKinematics(MakeRestMotion(skeleton, 1, 1), 0, &positions, &orientations);
  double lowest = std::numeric_limits<double>::infinity();
  for (Contact& c : contacts) {
    c.rest_height = (positions[c.joint] + orientations[c.joint] * c.local).y();
    lowest = std::min(lowest, c.rest_height);
  }
  for (Contact& c : contacts) c.rest_height -= lowest;
  return contacts;
}

// How high the root must be for the lowest foot point to touch the floor
// (y = 0), given the frame's rotations and the root at height 0.
double GroundedRootHeight(const Motion& m, int frame, const std::vector<Contact>& contacts) {
  std::vector<Eigen::Vector3d> positions;
  std::vector<Eigen::Quaterniond> orientations;
  ForwardKinematics(m, frame, &positions, &orientations);
  double lowest = std::numeric_limits<double>::infinity();
  for (const Contact& c : contacts) {
    lowest = std::min(lowest, (positions[c.joint] + orientations[c.joint] * c.local).y() - c.rest_height);
  }
  return -lowest;
}

// Relative root speed over the cycle, scaled to average 1 so that a cycle
// covers exactly one stride.
class TravelProfile {
 public:
  explicit TravelProfile(const Keys& keys) : curve_(keys) {
    constexpr int kSamples = 1000;
    double sum = 0;
    for (int i = 0; i < kSamples; ++i) sum += curve_((i + 0.5) / kSamples);
    mean_ = sum / kSamples;
  }
  double operator()(double phase) const { return curve_(phase) / mean_; }

 private:
  PeriodicCurve curve_;
  double mean_;
};

absl::Status ValidateParams(const TakeParams& p) {
  if (FindClass(p.class_name) == nullptr) return UnknownClassError(p.class_name);
  if (!(p.fps >= kMinFps && p.fps <= kMaxFps)) {
    return absl::InvalidArgumentError(absl::StrCat("fps must be in [", kMinFps, ", ", kMaxFps, "], got ", p.fps));
  }
  if (p.num_frames < 2) return absl::InvalidArgumentError("a take needs at least 2 frames");
  if (!(p.frequency_hz > 0) || !(p.warp_hz > 0) || !(p.warp_depth >= 0 && p.warp_depth < 1)) {
    return absl::InvalidArgumentError("frequency_hz and warp_hz must be > 0 and warp_depth in [0, 1)");
  }
  return absl::OkStatus();
}

}  // namespace

const std::vector<std::string>& SyntheticClassNames() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    for (const ClassSpec& c : Classes()) n.push_back(c.name);
    return n;
  }();
  return names;
}

Skeleton Cmu31Skeleton() {
  std::vector<Joint> joints(1);
  joints[0].name = "Hips";
  joints[0].channels = {Channel::kXposition, Channel::kYposition, Channel::kZposition,
                        Channel::kZrotation, Channel::kYrotation, Channel::kXrotation};
  AddBones(kLeftLeg, false, &joints);
  AddBones(kLeftLeg, true, &joints);
  AddBones(kSpine, false, &joints);
  AddBones(kLeftArm, false, &joints);
  AddBones(kLeftArm, true, &joints);
  // Valid by construction (and checked by the tests).
  return Skeleton::Create(std::move(joints)).value();
}

absl::StatusOr<TakeParams> SampleTakeParams(absl::string_view class_name, uint64_t seed, double fps) {
  const ClassSpec* spec = FindClass(class_name);
  if (spec == nullptr) return UnknownClassError(class_name);
  std::mt19937_64 rng = RngFor(seed, kParamsStream);
  TakeParams p;
  p.class_name = spec->name;
  p.seed = seed;
  p.fps = fps;
  p.frequency_hz = Draw(rng, spec->frequency_hz);
  // One draw sets both: bigger movements go with longer strides.
  const double size = Uniform01(rng);
  p.size = Lerp({0.8, 1.2}, size);
  p.stride = Lerp(spec->stride, size);
  p.phase = Uniform01(rng);
  p.start_s = Draw(rng, {0, 0.8});
  p.tail_s = Draw(rng, {0, 0.5});
  p.warp_depth = Draw(rng, {0, 0.15});
  p.warp_hz = Draw(rng, {0.1, 0.35});
  p.warp_phase = Draw(rng, {0, 2 * kPi});
  p.heading_deg = Draw(rng, {0, 360});
  p.turn_deg_per_s = Draw(rng, {-5, 5});
  p.start_x = Draw(rng, {-30, 30});
  p.start_z = Draw(rng, {-30, 30});
  p.noise_deg = Draw(rng, {0.4, 1.5});
  p.lead_right = Uniform01(rng) < 0.5;
  // Long enough for two full cycles between the fades.
  const double min_duration = p.start_s + p.tail_s + 2 * kRampS + 2 / p.frequency_hz;
  const double duration = std::max(Draw(rng, spec->duration_s), min_duration);
  p.num_frames = static_cast<int>(std::lround(duration * fps)) + 1;
  if (absl::Status s = ValidateParams(p); !s.ok()) return s;
  return p;
}

absl::StatusOr<Motion> GenerateTake(const TakeParams& p) {
  if (absl::Status s = ValidateParams(p); !s.ok()) return s;
  const ClassSpec& spec = *FindClass(p.class_name);
  Motion m = MakeRestMotion(Cmu31Skeleton(), p.num_frames, p.fps);
  m.id = absl::StrCat(p.class_name, "_", p.seed);
  const Skeleton& skeleton = m.skeleton;
  const int nj = skeleton.num_joints();

  absl::StatusOr<std::vector<Track>> neutral = MakeTracks(NeutralPose(), skeleton, false);
  absl::StatusOr<std::vector<Track>> activity = MakeTracks(spec.curves, skeleton, p.lead_right);
  absl::StatusOr<std::vector<BoundLimit>> limits = MakeLimits(skeleton);
  for (const absl::Status& s : {neutral.status(), activity.status(), limits.status()}) {
    if (!s.ok()) return s;
  }
  const std::vector<Wobble> noise = MakeNoise(p, skeleton);
  const std::vector<Contact> contacts = MakeContacts(skeleton);
  const TravelProfile travel(spec.travel);
  const PeriodicCurve clearance(spec.clearance);

  Eigen::Vector3d ground_position(p.start_x, 0, p.start_z);
  std::vector<JointAngles> angles(nj);
  for (int f = 0; f < p.num_frames; ++f) {
    const double t = f / p.fps;
    const Timing timing = TimingAt(p, t);
    std::fill(angles.begin(), angles.end(), JointAngles{});
    AddTracks(*neutral, 0, 0, 1, &angles);
    AddTracks(*activity, timing.phase, p.size, timing.envelope, &angles);
    AddNoise(noise, t, &angles);
    for (const BoundLimit& l : *limits) angles[l.joint][l.dof] = std::clamp(angles[l.joint][l.dof], l.lo, l.hi);

    const double yaw = (p.heading_deg + p.turn_deg_per_s * t) * kDegToRad;
    const size_t row = static_cast<size_t>(f) * nj;
    for (int j = 0; j < nj; ++j) m.rotations[row + j] = JointRotation(angles[j]);
    m.rotations[row] = AxisRotation(1, yaw) * m.rotations[row];

    m.translations[row] = ground_position;
    const double airborne = p.size * timing.envelope * clearance(timing.phase);
    m.translations[row].y() = GroundedRootHeight(m, f, contacts) + airborne;

    // Travel forward (+Z turned by the heading) at the stride's pace.
    const double speed = p.stride * timing.rate * timing.envelope * travel(timing.phase);
    ground_position += Eigen::Vector3d(std::sin(yaw), 0, std::cos(yaw)) * (speed / p.fps);
  }
  return m;
}

uint64_t TakeSeed(uint64_t set_seed, absl::string_view class_name, int index) {
  return Mix64(set_seed ^ Mix64(HashString(class_name) + static_cast<uint64_t>(index)));
}

namespace {

// The labels.tsv columns, in order, for one take.
std::vector<std::pair<const char*, std::string>> LabelFields(const WrittenTake& w) {
  const TakeParams& p = w.params;
  const auto num = [](double v) { return absl::StrFormat("%.6g", v); };
  return {
      {"file", w.file},
      {"class", p.class_name},
      {"seed", absl::StrCat(p.seed)},
      {"frames", absl::StrCat(p.num_frames)},
      {"fps", num(p.fps)},
      {"duration_s", num(p.duration_s())},
      {"frequency_hz", num(p.frequency_hz)},
      {"size", num(p.size)},
      {"stride", num(p.stride)},
      {"phase", num(p.phase)},
      {"start_s", num(p.start_s)},
      {"tail_s", num(p.tail_s)},
      {"warp_depth", num(p.warp_depth)},
      {"warp_hz", num(p.warp_hz)},
      {"warp_phase", num(p.warp_phase)},
      {"heading_deg", num(p.heading_deg)},
      {"turn_deg_per_s", num(p.turn_deg_per_s)},
      {"start_x", num(p.start_x)},
      {"start_z", num(p.start_z)},
      {"noise_deg", num(p.noise_deg)},
      {"lead", p.lead_right ? "right" : "left"},
  };
}

std::string LabelsTsv(const std::vector<WrittenTake>& takes) {
  std::vector<std::string> header;
  for (const auto& [name, value] : LabelFields(WrittenTake{})) header.push_back(name);
  std::string out = absl::StrCat(absl::StrJoin(header, "\t"), "\n");
  for (const WrittenTake& w : takes) {
    std::vector<std::string> row;
    for (auto& [name, value] : LabelFields(w)) row.push_back(std::move(value));
    absl::StrAppend(&out, absl::StrJoin(row, "\t"), "\n");
  }
  return out;
}

absl::Status ValidateSetOptions(const SetOptions& o) {
  if (o.out_dir.empty()) return absl::InvalidArgumentError("no output folder given");
  if (o.per_class < 1 || o.per_class > 9999) {
    return absl::InvalidArgumentError(absl::StrCat("takes per class must be in [1, 9999], got ", o.per_class));
  }
  if (!(o.fps >= kMinFps && o.fps <= kMaxFps)) {
    return absl::InvalidArgumentError(absl::StrCat("fps must be in [", kMinFps, ", ", kMaxFps, "], got ", o.fps));
  }
  absl::flat_hash_set<std::string> seen;
  for (const std::string& c : o.classes) {
    if (FindClass(c) == nullptr) return UnknownClassError(c);
    if (!seen.insert(c).second) return absl::InvalidArgumentError(absl::StrCat("class '", c, "' given twice"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::vector<WrittenTake>> WriteSyntheticSet(const SetOptions& options) {
  if (absl::Status s = ValidateSetOptions(options); !s.ok()) return s;
  std::error_code ec;
  std::filesystem::create_directories(options.out_dir, ec);
  if (ec) return absl::ErrnoToStatus(ec.value(), absl::StrCat("cannot create folder '", options.out_dir, "'"));

  const std::vector<std::string>& classes = options.classes.empty() ? SyntheticClassNames() : options.classes;
  const int width = std::max(2, static_cast<int>(std::to_string(options.per_class).size()));
  std::vector<WrittenTake> written;
  for (const std::string& name : classes) {
    for (int i = 1; i <= options.per_class; ++i) {
      absl::StatusOr<TakeParams> params = SampleTakeParams(name, TakeSeed(options.seed, name, i), options.fps);
      if (!params.ok()) return params.status();
      absl::StatusOr<Motion> motion = GenerateTake(*params);
      if (!motion.ok()) return motion.status();
      WrittenTake w{absl::StrFormat("%s_%0*d.bvh", name, width, i), *std::move(params)};
      motion->id = std::filesystem::path(w.file).stem().string();
      const std::string path = (std::filesystem::path(options.out_dir) / w.file).string();
      if (absl::Status s = WriteBvhFile(*motion, path, kDecimals); !s.ok()) return s;
      written.push_back(std::move(w));
    }
  }

  const std::string labels_path = (std::filesystem::path(options.out_dir) / "labels.tsv").string();
  std::ofstream labels(labels_path, std::ios::binary | std::ios::trunc);
  labels << LabelsTsv(written);
  labels.close();
  if (!labels) return absl::InternalError(absl::StrCat("cannot write '", labels_path, "'"));
  return written;
}

absl::StatusOr<std::vector<std::string>> WriteSyntheticFiles(const SetOptions& options) {
  if (absl::StatusOr<std::vector<WrittenTake>> written = WriteSyntheticSet(options); !written.ok()) {
    return written.status();
  }
  return FindMotionFiles({options.out_dir});
}

absl::StatusOr<std::vector<std::string>> WriteAndIndexSyntheticSet(const SetOptions& options,
                                                                   const std::string& index_dir, int num_shards) {
  absl::StatusOr<std::vector<std::string>> files = WriteSyntheticFiles(options);
  if (!files.ok()) return files.status();
  IndexBuildOptions build;
  build.num_shards = num_shards;
  if (absl::StatusOr<IndexBuildReport> report = BuildIndex(*files, index_dir, build); !report.ok()) {
    return report.status();
  }
  return files;
}

}  // namespace motionsearch::synth
