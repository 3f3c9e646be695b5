#include "tools/grow/variation.h"

#include "common/util/random.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <random>
#include <string>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace motionsearch::grow {
namespace {

constexpr double kTwoPi = 2 * std::numbers::pi;
constexpr double kDegToRad = std::numbers::pi / 180;

// Variant parameter ranges (see DrawVariantSpec).
constexpr double kMaxSpeed = 1.25;  // and 1 / 1.25 = 0.8 at the slow end
constexpr double kMaxWarpSlope = 0.25;
constexpr double kMinWarpPeriodS = 2, kMaxWarpPeriodS = 6;
constexpr double kMinNoiseDeg = 1, kMaxNoiseDeg = 2;
constexpr double kMaxHeightChange = 0.02;
// Noise frequencies: well below the few hertz of human movement, so the
// noise bends poses slowly instead of adding jitter.
constexpr double kMinNoiseHz = 0.1, kMaxNoiseHz = 0.7;
// Left/right offsets may differ by this fraction of the rest pose's size.
constexpr double kSymmetryTolerance = 0.05;

double Uniform(std::mt19937_64& rng, double lo, double hi) { return lo + (hi - lo) * UniformFromBits(rng()); }

bool HasPositionChannel(const Joint& joint, int axis) {
  return std::any_of(joint.channels.begin(), joint.channels.end(),
                     [axis](Channel c) { return !IsRotation(c) && ChannelAxis(c) == axis; });
}

bool HasAllRotationAxes(const Joint& joint) {
  std::array<bool, 3> seen{};
  for (Channel c : joint.channels) {
    if (IsRotation(c)) seen[ChannelAxis(c)] = true;
  }
  return seen[0] && seen[1] && seen[2];
}

Eigen::Vector3d ReflectX(const Eigen::Vector3d& v) { return {-v.x(), v.y(), v.z()}; }

// --- Mirror partners ---

bool IsNameSeparator(char c) { return c == '_' || c == '.' || c == ':' || c == '-' || c == ' ' || c == '|'; }

char OtherSideLetter(char c) {
  switch (c) {
    case 'L': return 'R';
    case 'R': return 'L';
    case 'l': return 'r';
    case 'r': return 'l';
    default: return 0;
  }
}

// Names the other side of `name` might have, most specific first: the
// "Left"/"Right" word swapped, then each lone side letter swapped.
std::vector<std::string> OtherSideNames(absl::string_view name) {
  static constexpr std::array<std::pair<absl::string_view, absl::string_view>, 6> kWords = {{
      {"Left", "Right"}, {"Right", "Left"}, {"left", "right"}, {"right", "left"}, {"LEFT", "RIGHT"}, {"RIGHT", "LEFT"},
  }};
  std::vector<std::string> names;
  for (const auto& [from, to] : kWords) {
    if (const size_t at = name.find(from); at != absl::string_view::npos) {
      names.push_back(absl::StrCat(name.substr(0, at), to, name.substr(at + from.size())));
    }
  }
  for (size_t i = 0; i < name.size(); ++i) {
    const char other = OtherSideLetter(name[i]);
    if (other == 0 || (i > 0 && !IsNameSeparator(name[i - 1]))) continue;
    std::string swapped(name);
    swapped[i] = other;
    names.push_back(std::move(swapped));
  }
  return names;
}

int FindPartner(const Skeleton& skeleton, int joint) {
  for (const std::string& candidate : OtherSideNames(skeleton.joint(joint).name)) {
    const int found = skeleton.FindJoint(candidate);
    if (found >= 0 && found != joint) return found;
  }
  return joint;
}

// --- Symmetry check ---

// Diagonal of the rest pose's bounding box, end sites included: the body's size.
double RestPoseSize(const Skeleton& skeleton) {
  std::vector<Eigen::Vector3d> position(skeleton.num_joints());
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = Eigen::Vector3d::Constant(-INFINITY);
  auto extend = [&](const Eigen::Vector3d& p) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  };
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    const Joint& joint = skeleton.joint(j);
    position[j] = joint.offset + (joint.parent < 0 ? Eigen::Vector3d::Zero() : position[joint.parent]);
    extend(position[j]);
    if (joint.end_site) extend(position[j] + *joint.end_site);
  }
  return (hi - lo).norm();
}

std::string FormatVector(const Eigen::Vector3d& v) {
  return absl::StrFormat("(%.4g, %.4g, %.4g)", v.x(), v.y(), v.z());
}

// How far `joint`'s offset (or end site), reflected, misses its partner's.
// Axes with a position channel do not count: Mirror reflects those exactly.
double OffsetMismatch(const Joint& joint, const Eigen::Vector3d& own, const Eigen::Vector3d& partners) {
  Eigen::Vector3d d = ReflectX(own) - partners;
  for (int axis = 0; axis < 3; ++axis) {
    if (HasPositionChannel(joint, axis)) d[axis] = 0;
  }
  return d.norm();
}

absl::Status CheckJointMirrors(const Skeleton& skeleton, const std::vector<int>& partner, int j, double tolerance) {
  const Joint& a = skeleton.joint(j);
  const Joint& b = skeleton.joint(partner[j]);
  const std::string pair = absl::StrCat("joint '", a.name, "' (mirrored by '", b.name, "')");
  if (a.parent >= 0 && b.parent != partner[a.parent]) {
    return absl::FailedPreconditionError(
        absl::StrCat(pair, ": their parents '", skeleton.joint(a.parent).name, "' and '",
                     skeleton.joint(b.parent).name, "' are not mirror partners"));
  }
  if (a.channels != b.channels) return absl::FailedPreconditionError(absl::StrCat(pair, ": channels differ"));
  if (const double miss = OffsetMismatch(a, a.offset, b.offset); miss > tolerance) {
    const std::string what =
        &a == &b ? absl::StrCat("joint '", a.name, "' has no partner, but its offset ", FormatVector(a.offset),
                                " is off the X = 0 plane")
                 : absl::StrCat(pair, ": offset ", FormatVector(a.offset), " mirrored is ",
                                FormatVector(ReflectX(a.offset)), ", but '", b.name, "' has ", FormatVector(b.offset));
    return absl::FailedPreconditionError(absl::StrFormat(
        "%s: off by %.4g, more than %.4g (%.0f%% of the rest pose's size)", what, miss, tolerance,
        100 * kSymmetryTolerance));
  }
  if (a.end_site.has_value() != b.end_site.has_value()) {
    return absl::FailedPreconditionError(absl::StrCat(pair, ": only one of them has an End Site"));
  }
  if (a.end_site && (ReflectX(*a.end_site) - *b.end_site).norm() > tolerance) {
    return absl::FailedPreconditionError(absl::StrCat(pair, ": End Sites do not mirror"));
  }
  return absl::OkStatus();
}

// Keeps the joint's own offset on the axes it has no position channel for:
// there the file cannot carry anything else.
Eigen::Vector3d KeepUnchanneledOffset(const Joint& joint, Eigen::Vector3d t) {
  for (int axis = 0; axis < 3; ++axis) {
    if (!HasPositionChannel(joint, axis)) t[axis] = joint.offset[axis];
  }
  return t;
}

// --- Time warp ---

// Writes frame `dst` of `out` by sampling `source` at fractional frame `at`.
void SampleFrame(const Motion& source, double at, int dst, Motion* out) {
  const int last = source.num_frames - 1;
  const int a = std::clamp(static_cast<int>(std::floor(at)), 0, last);
  const int b = std::min(a + 1, last);
  const double t = std::clamp(at - a, 0.0, 1.0);
  const int nj = source.skeleton.num_joints();
  for (int j = 0; j < nj; ++j) {
    const size_t i = static_cast<size_t>(dst) * nj + j;
    out->rotations[i] = source.rotation(a, j).slerp(t, source.rotation(b, j));
    // a + t (b - a) rather than (1 - t) a + t b: exact where a == b, as for
    // every joint without position channels.
    const Eigen::Vector3d& ta = source.translation(a, j);
    out->translations[i] = ta + t * (source.translation(b, j) - ta);
  }
}

// --- Perturbation ---

struct NoiseTerm {
  Eigen::Vector3d axis;  // unit
  double weight = 0;     // the weights of one joint sum to 1
  double frequency_hz = 0;
  double phase = 0;
};
using JointNoise = std::array<NoiseTerm, 3>;

Eigen::Vector3d RandomUnitVector(std::mt19937_64& rng) {
  const double z = Uniform(rng, -1, 1);
  const double angle = Uniform(rng, 0, kTwoPi);
  const double r = std::sqrt(std::max(0.0, 1 - z * z));
  return {r * std::cos(angle), r * std::sin(angle), z};
}

JointNoise DrawJointNoise(std::mt19937_64& rng) {
  JointNoise terms;
  double total = 0;
  for (NoiseTerm& term : terms) {
    term.axis = RandomUnitVector(rng);
    term.weight = Uniform(rng, 0.5, 1);
    term.frequency_hz = Uniform(rng, kMinNoiseHz, kMaxNoiseHz);
    term.phase = Uniform(rng, 0, kTwoPi);
    total += term.weight;
  }
  for (NoiseTerm& term : terms) term.weight /= total;
  return terms;
}

// The noise's rotation vector at time `t`; its length is at most
// `amplitude_rad` because the weights sum to 1 and |sin| <= 1.
Eigen::Vector3d NoiseVector(const JointNoise& terms, double amplitude_rad, double t) {
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  for (const NoiseTerm& term : terms) {
    v += term.weight * std::sin(kTwoPi * term.frequency_hz * t + term.phase) * term.axis;
  }
  return amplitude_rad * v;
}

Eigen::Quaterniond RotationFromVector(const Eigen::Vector3d& v) {
  const double angle = v.norm();
  if (angle == 0) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, v / angle));
}

}  // namespace

uint64_t VariantSeed(uint64_t seed, absl::string_view source_id, int variant) {
  return Mix64(Mix64(Mix64(seed) ^ HashString(source_id)) ^ static_cast<uint64_t>(variant));
}

double WarpSlope(const WarpParams& warp) { return std::abs(warp.amplitude_s * kTwoPi / warp.period_s); }

double WarpedSourceFrame(const WarpParams& warp, double fps, int k) {
  // In frame units, so that speed 1 without a wave gives exactly frame k.
  const double amplitude = warp.amplitude_s * fps;
  const double period = warp.period_s * fps;
  return warp.speed * (k + amplitude * (std::sin(kTwoPi * k / period + warp.phase) - std::sin(warp.phase)));
}

int WarpedFrameCount(const WarpParams& warp, double fps, int source_frames) {
  // The small margin keeps a last frame that lands on the source's last
  // frame up to rounding.
  const double last = source_frames - 1 + 1e-9;
  int k = 1;
  while (WarpedSourceFrame(warp, fps, k) <= last) ++k;
  return k;
}

absl::StatusOr<Motion> TimeWarp(const Motion& source, const WarpParams& warp) {
  if (source.num_frames < 1) return absl::InvalidArgumentError(absl::StrCat("take '", source.id, "' has no frames"));
  if (!(source.fps > 0)) return absl::InvalidArgumentError(absl::StrCat("take '", source.id, "' has no frame rate"));
  if (!(warp.speed > 0) || !(warp.period_s > 0) || !std::isfinite(warp.speed)) {
    return absl::InvalidArgumentError(
        absl::StrCat("time warp needs a positive speed and period, got ", warp.speed, " and ", warp.period_s));
  }
  if (!(WarpSlope(warp) < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("time warp is not monotone: |a * 2 pi / P| = ", WarpSlope(warp), ", must be below 1"));
  }
  const int frames = WarpedFrameCount(warp, source.fps, source.num_frames);
  Motion out;  // the source's metadata; the frame arrays are rebuilt below
  out.id = source.id;
  out.source_path = source.source_path;
  out.format = source.format;
  out.skeleton = source.skeleton;
  out.fps = source.fps;
  out.num_frames = frames;
  out.rotations.resize(static_cast<size_t>(frames) * source.skeleton.num_joints());
  out.translations.resize(out.rotations.size());
  for (int k = 0; k < frames; ++k) SampleFrame(source, WarpedSourceFrame(warp, source.fps, k), k, &out);
  return out;
}

std::vector<int> MirrorPartners(const Skeleton& skeleton) {
  std::vector<int> partner(skeleton.num_joints());
  for (int j = 0; j < skeleton.num_joints(); ++j) partner[j] = FindPartner(skeleton, j);
  // Only mutual pairs count, so that mirroring twice is the identity.
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    if (partner[partner[j]] != j) partner[j] = j;
  }
  return partner;
}

absl::Status CheckMirrorSymmetric(const Skeleton& skeleton) {
  const std::vector<int> partner = MirrorPartners(skeleton);
  const double tolerance = kSymmetryTolerance * RestPoseSize(skeleton);
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    if (absl::Status s = CheckJointMirrors(skeleton, partner, j, tolerance); !s.ok()) {
      return absl::FailedPreconditionError(
          absl::StrCat("skeleton is not left/right symmetric across X: ", s.message()));
    }
  }
  return absl::OkStatus();
}

Motion Mirror(const Motion& source) {
  Motion out = source;
  const Skeleton& skeleton = source.skeleton;
  const std::vector<int> partner = MirrorPartners(skeleton);
  const int nj = skeleton.num_joints();
  for (int f = 0; f < source.num_frames; ++f) {
    for (int j = 0; j < nj; ++j) {
      const size_t i = static_cast<size_t>(f) * nj + j;
      // Reflection M = diag(-1, 1, 1) turns rotation R into M R M: the axis,
      // a pseudo-vector, becomes (x, -y, -z) and the angle is kept.
      const Eigen::Quaterniond& q = source.rotation(f, partner[j]);
      out.rotations[i] = Eigen::Quaterniond(q.w(), q.x(), -q.y(), -q.z());
      out.translations[i] = KeepUnchanneledOffset(skeleton.joint(j), ReflectX(source.translation(f, partner[j])));
    }
  }
  return out;
}

Motion Perturb(const Motion& source, const NoiseParams& noise) {
  Motion out = source;
  const Skeleton& skeleton = source.skeleton;
  const int nj = skeleton.num_joints();
  const double amplitude = noise.amplitude_deg * kDegToRad;
  std::mt19937_64 rng(noise.seed);
  for (int j = 0; j < nj; ++j) {
    // Drawn for every joint, so that a joint's noise does not depend on
    // which other joints take noise.
    const JointNoise terms = DrawJointNoise(rng);
    if (!HasAllRotationAxes(skeleton.joint(j))) continue;
    for (int f = 0; f < source.num_frames; ++f) {
      Eigen::Quaterniond& q = out.rotations[static_cast<size_t>(f) * nj + j];
      q = q * RotationFromVector(NoiseVector(terms, amplitude, f / source.fps));
    }
  }
  if (nj > 0 && HasPositionChannel(skeleton.joint(0), 1)) {
    for (int f = 0; f < source.num_frames; ++f) out.translations[static_cast<size_t>(f) * nj].y() *= noise.height_scale;
  }
  return out;
}

VariantSpec DrawVariantSpec(uint64_t variant_seed, bool mirror) {
  std::mt19937_64 rng(variant_seed);
  VariantSpec spec;
  spec.seed = variant_seed;
  spec.mirror = mirror;
  // Log-uniform, so slowing down and speeding up are equally likely.
  spec.warp.speed = std::exp(Uniform(rng, -std::log(kMaxSpeed), std::log(kMaxSpeed)));
  const double slope = Uniform(rng, 0, kMaxWarpSlope);
  spec.warp.period_s = Uniform(rng, kMinWarpPeriodS, kMaxWarpPeriodS);
  spec.warp.amplitude_s = slope * spec.warp.period_s / kTwoPi;
  spec.warp.phase = Uniform(rng, 0, kTwoPi);
  spec.noise.amplitude_deg = Uniform(rng, kMinNoiseDeg, kMaxNoiseDeg);
  spec.noise.height_scale = Uniform(rng, 1 - kMaxHeightChange, 1 + kMaxHeightChange);
  spec.noise.seed = rng();
  return spec;
}

absl::StatusOr<Motion> MakeVariant(const Motion& source, const VariantSpec& spec) {
  absl::StatusOr<Motion> warped = TimeWarp(source, spec.warp);
  if (!warped.ok()) return warped.status();
  return Perturb(spec.mirror ? Mirror(*warped) : *warped, spec.noise);
}

}  // namespace motionsearch::grow
