#include "common/import/assimp_reader.h"

#include <assimp/BaseImporter.h>
#include <assimp/IOSystem.hpp>
#include <assimp/Importer.hpp>
#include <assimp/MemoryIOWrapper.h>
#include <assimp/ProgressHandler.hpp>
#include <assimp/DefaultIOSystem.h>
#include <assimp/config.h>
#include <assimp/importerdesc.h>
#include <assimp/scene.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/container/flat_hash_set.h"
#include "absl/status/status.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/util/files.h"
#include "common/util/quote.h"

namespace motionsearch {
namespace {

// Deeper node nesting than this is refused before any recursion-free walk
// could still be slow; far beyond any rig (BVH allows 256).
constexpr int kMaxNodeDepth = 1024;
// Nodes in the whole scene (skeleton, meshes, helpers): bounds the walk.
constexpr int64_t kMaxSceneNodes = 1'000'000;
// A scale this far from 1 is a real scale, not rounding.
constexpr double kScaleTolerance = 1e-3;
// glTF lengths are metres; the reader's unit is the centimetre (FBX's).
constexpr double kCentimetresPerMetre = 100.0;

std::string Quoted(absl::string_view s) { return absl::StrCat("'", QuoteForError(s), "'"); }

absl::Status Invalid(absl::string_view file, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat(file, ": ", what));
}

std::string LowerExtensionOf(absl::string_view name) {
  return absl::AsciiStrToLower(std::filesystem::path(std::string(name)).extension().string());
}

std::string StemOf(absl::string_view name) { return std::filesystem::path(std::string(name)).stem().string(); }

// ---- the scene's conventions ------------------------------------------------

// Source coordinates to the reader's: target = scale * axes * source.
struct Conversion {
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
  bool axes_identity = true;
  double scale = 1.0;
};

bool MetaInt(const aiScene& scene, const char* key, int* out) {
  if (scene.mMetaData == nullptr) return false;
  int32_t v = 0;
  if (!scene.mMetaData->Get(key, v)) return false;
  *out = v;
  return true;
}

bool MetaReal(const aiScene& scene, const char* key, double* out) {
  if (scene.mMetaData == nullptr) return false;
  float f = 0;
  if (scene.mMetaData->Get(key, f)) {
    *out = f;
    return true;
  }
  double d = 0;
  if (scene.mMetaData->Get(key, d)) {
    *out = d;
    return true;
  }
  return false;
}

// FBX's GlobalSettings as assimp keeps them: which source axis (0, 1, 2 for
// X, Y, Z) and sign is up, front and right ("Coord"); UnitScaleFactor is
// centimetres per file unit. Missing keys take FBX's defaults (Y-up, Z
// front, X right, cm).
absl::StatusOr<Conversion> FbxConversion(const aiScene& scene, absl::string_view file) {
  int up = 1, up_sign = 1, front = 2, front_sign = 1, coord = 0, coord_sign = 1;
  MetaInt(scene, "UpAxis", &up);
  MetaInt(scene, "UpAxisSign", &up_sign);
  MetaInt(scene, "FrontAxis", &front);
  MetaInt(scene, "FrontAxisSign", &front_sign);
  MetaInt(scene, "CoordAxis", &coord);
  MetaInt(scene, "CoordAxisSign", &coord_sign);
  auto axis_ok = [](int a) { return a >= 0 && a <= 2; };
  auto sign_ok = [](int s) { return s == 1 || s == -1; };
  if (!axis_ok(up) || !axis_ok(front) || !axis_ok(coord) || up == front || up == coord || front == coord ||
      !sign_ok(up_sign) || !sign_ok(front_sign) || !sign_ok(coord_sign)) {
    return Invalid(file, absl::StrCat("expected UpAxis, FrontAxis and CoordAxis to be three different axes (0-2) "
                                      "with signs of +1 or -1, found up ", up, "*", up_sign, ", front ", front, "*",
                                      front_sign, ", coord ", coord, "*", coord_sign));
  }
  Conversion c;
  c.axes.setZero();
  c.axes(0, coord) = coord_sign;  // target X: right
  c.axes(1, up) = up_sign;        // target Y: up
  c.axes(2, front) = front_sign;  // target Z: front (towards the viewer)
  c.axes_identity = c.axes.isIdentity();
  double unit = 1.0;
  if (MetaReal(scene, "UnitScaleFactor", &unit) && !(std::isfinite(unit) && unit >= 1e-6 && unit <= 1e6)) {
    return Invalid(file, absl::StrCat("expected a UnitScaleFactor (centimetres per unit) between 1e-6 and 1e6, found ",
                                      unit));
  }
  c.scale = unit;
  return c;
}

// ---- the node tree ----------------------------------------------------------

struct SceneNode {
  const aiNode* node = nullptr;
  int parent = -1;
  std::vector<int> children;
};

// Every node, parents before children (depth-first, the scene's child order).
absl::StatusOr<std::vector<SceneNode>> FlattenNodes(const aiScene& scene, absl::string_view file) {
  if (scene.mRootNode == nullptr) return Invalid(file, "expected a node hierarchy, found none");
  std::vector<SceneNode> nodes;
  // (node, parent index, depth); children pushed in reverse to keep order.
  struct Pending {
    const aiNode* node;
    int parent;
    int depth;
  };
  std::vector<Pending> stack = {{scene.mRootNode, -1, 0}};
  while (!stack.empty()) {
    const Pending p = stack.back();
    stack.pop_back();
    if (p.depth > kMaxNodeDepth) {
      return Invalid(file, absl::StrCat("expected nodes nested at most ", kMaxNodeDepth, " deep, found deeper"));
    }
    if (static_cast<int64_t>(nodes.size()) >= kMaxSceneNodes) {
      return Invalid(file, absl::StrCat("expected at most ", kMaxSceneNodes, " nodes, found more"));
    }
    const int index = static_cast<int>(nodes.size());
    nodes.push_back({p.node, p.parent, {}});
    if (p.parent >= 0) nodes[p.parent].children.push_back(index);
    if (p.node->mNumChildren > 0 && p.node->mChildren == nullptr) {
      return Invalid(file, absl::StrCat("node ", Quoted(p.node->mName.C_Str()), " lists children it does not hold"));
    }
    for (unsigned i = p.node->mNumChildren; i-- > 0;) {
      const aiNode* child = p.node->mChildren[i];
      if (child == nullptr) return Invalid(file, absl::StrCat("node ", Quoted(p.node->mName.C_Str()), " has a null child"));
      stack.push_back({child, index, p.depth + 1});
    }
  }
  return nodes;
}

// A node's rest transform, split; false when the matrix is not finite.
struct Rest {
  Eigen::Vector3d translation;
  Eigen::Quaterniond rotation;
  Eigen::Vector3d scale;
};

bool Decompose(const aiMatrix4x4& m, Rest* out) {
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) {
      if (!std::isfinite(m[r][c])) return false;
    }
  }
  Eigen::Matrix3d linear;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) linear(r, c) = m[r][c];
  }
  out->translation = Eigen::Vector3d(m.a4, m.b4, m.c4);
  out->scale = Eigen::Vector3d(linear.col(0).norm(), linear.col(1).norm(), linear.col(2).norm());
  if (out->scale.minCoeff() <= 0) return false;
  Eigen::Matrix3d rot = linear;
  for (int c = 0; c < 3; ++c) rot.col(c) /= out->scale[c];
  if (rot.determinant() < 0) {  // a mirroring node: keep it a rotation, with a negative scale
    rot.col(0) = -rot.col(0);
    out->scale[0] = -out->scale[0];
  }
  out->rotation = Eigen::Quaterniond(rot).normalized();
  return true;
}

bool IsUnitScale(const Eigen::Vector3d& s) { return (s.array() - 1.0).abs().maxCoeff() <= kScaleTolerance; }
bool IsUniformScale(const Eigen::Vector3d& s) {
  return s.minCoeff() > 0 && (s.maxCoeff() - s.minCoeff()) <= kScaleTolerance * s.maxCoeff();
}

// The global transform of node `index` (its ancestors' and its own).
aiMatrix4x4 GlobalTransform(const std::vector<SceneNode>& nodes, int index) {
  aiMatrix4x4 m;
  for (int i = index; i >= 0; i = nodes[i].parent) m = nodes[i].node->mTransformation * m;
  return m;
}

// ---- one animation ----------------------------------------------------------

// Checks a channel's keys: finite, in increasing time order.
template <typename Key>
absl::Status CheckKeys(const Key* keys, unsigned count, absl::string_view what, absl::string_view where,
                       absl::string_view file) {
  if (count > 0 && keys == nullptr) return Invalid(file, absl::StrCat(where, ": ", count, " ", what, " keys, not held"));
  for (unsigned k = 0; k < count; ++k) {
    const double t = keys[k].mTime;
    bool finite = std::isfinite(t);
    if constexpr (std::is_same_v<Key, aiQuatKey>) {
      const aiQuaternion& q = keys[k].mValue;
      finite = finite && std::isfinite(q.w) && std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z);
      if (finite && q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z < 1e-12) {
        return Invalid(file, absl::StrCat(where, ": expected a rotation in ", what, " key ", k + 1, ", found a zero quaternion"));
      }
    } else {
      const aiVector3D& v = keys[k].mValue;
      finite = finite && std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
    }
    if (!finite) {
      return Invalid(file, absl::StrCat(where, ": expected finite numbers in ", what, " key ", k + 1, " of ", count,
                                        ", found NaN or infinity"));
    }
    if (k > 0 && !(t > keys[k - 1].mTime)) {
      return Invalid(file, absl::StrCat(where, ": expected ", what, " key times in increasing order, found key ", k + 1,
                                        " at ", t, " after ", keys[k - 1].mTime));
    }
  }
  return absl::OkStatus();
}

// The times of the track with the most keys, and the first and last time
// of any track.
struct TimeScan {
  double first = HUGE_VAL;
  double last = -HUGE_VAL;
  std::vector<double> densest;  // the key times of the track with the most keys
};

template <typename Key>
void ScanTimes(const Key* keys, unsigned count, TimeScan* scan) {
  if (count == 0) return;
  scan->first = std::min(scan->first, static_cast<double>(keys[0].mTime));
  scan->last = std::max(scan->last, static_cast<double>(keys[count - 1].mTime));
  if (count > scan->densest.size()) {
    scan->densest.resize(count);
    for (unsigned k = 0; k < count; ++k) scan->densest[k] = keys[k].mTime;
  }
}

// The median gap between successive times (at least two times).
double MedianGap(const std::vector<double>& times) {
  std::vector<double> gaps(times.size() - 1);
  for (size_t k = 1; k < times.size(); ++k) gaps[k - 1] = times[k] - times[k - 1];
  std::nth_element(gaps.begin(), gaps.begin() + gaps.size() / 2, gaps.end());
  return gaps[gaps.size() / 2];
}

// Samples a key track at increasing times: a cursor that only moves forward.
class VectorTrack {
 public:
  VectorTrack(const aiVectorKey* keys, unsigned count) : keys_(keys), count_(count) {}
  Eigen::Vector3d At(double t) {
    while (next_ < count_ && keys_[next_].mTime <= t) ++next_;
    if (next_ == 0) return Get(0);
    if (next_ == count_) return Get(count_ - 1);
    const double t0 = keys_[next_ - 1].mTime, t1 = keys_[next_].mTime;
    const double a = (t - t0) / (t1 - t0);
    return (1 - a) * Get(next_ - 1) + a * Get(next_);
  }

 private:
  Eigen::Vector3d Get(unsigned k) const { return {keys_[k].mValue.x, keys_[k].mValue.y, keys_[k].mValue.z}; }
  const aiVectorKey* keys_;
  unsigned count_;
  unsigned next_ = 0;
};

class RotationTrack {
 public:
  RotationTrack(const aiQuatKey* keys, unsigned count) : keys_(keys), count_(count) {}
  Eigen::Quaterniond At(double t) {
    while (next_ < count_ && keys_[next_].mTime <= t) ++next_;
    if (next_ == 0) return Get(0);
    if (next_ == count_) return Get(count_ - 1);
    const double t0 = keys_[next_ - 1].mTime, t1 = keys_[next_].mTime;
    return Get(next_ - 1).slerp((t - t0) / (t1 - t0), Get(next_));  // Eigen's slerp takes the short way
  }

 private:
  Eigen::Quaterniond Get(unsigned k) const {
    const aiQuaternion& q = keys_[k].mValue;
    return Eigen::Quaterniond(q.w, q.x, q.y, q.z).normalized();
  }
  const aiQuatKey* keys_;
  unsigned count_;
  unsigned next_ = 0;
};

struct AnimationPlan {
  int root = -1;                    // scene node index of the skeleton root
  std::vector<int> joints;          // scene node indices, depth-first
  std::vector<int> joint_parent;    // index into joints, -1 for the root
  std::vector<const aiNodeAnim*> channel;  // per joint, null when not animated
  std::vector<std::optional<int>> end_site;  // per joint: a scene node index
};

// The skeleton an animation drives, or an error naming what is wrong.
absl::StatusOr<AnimationPlan> PlanSkeleton(const aiAnimation& anim, const std::vector<SceneNode>& nodes,
                                           absl::string_view where, absl::string_view file, const ImportLimits& limits) {
  // Nodes by name; a name held twice cannot be told apart by a channel.
  absl::flat_hash_map<std::string, int> by_name;
  absl::flat_hash_set<std::string> duplicated;
  for (int i = 0; i < static_cast<int>(nodes.size()); ++i) {
    if (!by_name.emplace(nodes[i].node->mName.C_Str(), i).second) duplicated.insert(nodes[i].node->mName.C_Str());
  }
  std::vector<const aiNodeAnim*> channel_of(nodes.size(), nullptr);
  if (anim.mNumChannels > 0 && anim.mChannels == nullptr) return Invalid(file, absl::StrCat(where, ": channels not held"));
  for (unsigned c = 0; c < anim.mNumChannels; ++c) {
    const aiNodeAnim* ch = anim.mChannels[c];
    if (ch == nullptr) return Invalid(file, absl::StrCat(where, ": channel ", c + 1, " is null"));
    const std::string name = ch->mNodeName.C_Str();
    auto it = by_name.find(name);
    if (it == by_name.end()) {
      return Invalid(file, absl::StrCat(where, ": expected channel ", c + 1, " to drive a node of the scene, found ",
                                        Quoted(name), ", which it does not have"));
    }
    if (duplicated.contains(name)) {
      return Invalid(file, absl::StrCat(where, ": expected unique node names, found two nodes named ", Quoted(name),
                                        ", which a channel drives"));
    }
    if (channel_of[it->second] != nullptr) {
      return Invalid(file, absl::StrCat(where, ": expected one channel per node, found two for ", Quoted(name)));
    }
    channel_of[it->second] = ch;
  }

  // The top-most animated node above each animated node: one skeleton root.
  std::vector<int> roots;
  for (int i = 0; i < static_cast<int>(nodes.size()); ++i) {
    if (channel_of[i] == nullptr) continue;
    int top = i;
    for (int a = nodes[i].parent; a >= 0; a = nodes[a].parent) {
      if (channel_of[a] != nullptr) top = a;
    }
    if (std::find(roots.begin(), roots.end(), top) == roots.end()) roots.push_back(top);
  }
  if (roots.empty()) return Invalid(file, absl::StrCat(where, ": expected channels that drive nodes, found none"));
  if (roots.size() > 1) {
    std::vector<std::string> names;
    for (int r : roots) names.push_back(Quoted(nodes[r].node->mName.C_Str()));
    return Invalid(file, absl::StrCat(where, ": expected one skeleton root (one animated hierarchy), found ",
                                      roots.size(), ": ", absl::StrJoin(names, ", ")));
  }

  // Nodes that are, or lead to, an animated node (children come after parents).
  std::vector<bool> leads(nodes.size(), false);
  for (int i = static_cast<int>(nodes.size()) - 1; i >= 0; --i) {
    if (channel_of[i] != nullptr) leads[i] = true;
    if (leads[i] && nodes[i].parent >= 0) leads[nodes[i].parent] = true;
  }
  AnimationPlan plan;
  plan.root = roots[0];
  std::vector<std::pair<int, int>> stack = {{plan.root, -1}};  // (scene node, parent joint)
  while (!stack.empty()) {
    const auto [n, parent_joint] = stack.back();
    stack.pop_back();
    const int j = static_cast<int>(plan.joints.size());
    if (j >= limits.max_joints) {
      return Invalid(file, absl::StrCat(where, ": expected at most ", limits.max_joints,
                                        " joints (ImportLimits::max_joints), found more"));
    }
    plan.joints.push_back(n);
    plan.joint_parent.push_back(parent_joint);
    plan.channel.push_back(channel_of[n]);
    plan.end_site.push_back(std::nullopt);
    int end_sites = 0;
    for (int c : nodes[n].children) {
      const aiNode* child = nodes[c].node;
      if (!leads[c] && child->mNumChildren == 0 && child->mNumMeshes == 0) {
        ++end_sites;
        plan.end_site[j] = c;
      }
    }
    if (end_sites != 1) plan.end_site[j] = std::nullopt;  // none, or no single one to pick
    for (auto it = nodes[n].children.rbegin(); it != nodes[n].children.rend(); ++it) {
      if (leads[*it]) stack.push_back({*it, j});
    }
  }
  return plan;
}

absl::StatusOr<Motion> SampleAnimation(const aiAnimation& anim, const std::vector<SceneNode>& nodes,
                                       const Conversion& conversion, absl::string_view where,
                                       absl::string_view file, const ImportLimits& limits) {
  absl::StatusOr<AnimationPlan> plan_or = PlanSkeleton(anim, nodes, where, file, limits);
  if (!plan_or.ok()) return plan_or.status();
  const AnimationPlan& plan = *plan_or;
  const int nj = static_cast<int>(plan.joints.size());

  // Keys: checked, and the rate they are at.
  TimeScan scan;
  for (int j = 0; j < nj; ++j) {
    const aiNodeAnim* ch = plan.channel[j];
    if (ch == nullptr) continue;
    const std::string at = absl::StrCat(where, ", channel of ", Quoted(ch->mNodeName.C_Str()));
    if (ch->mNumPositionKeys == 0 && ch->mNumRotationKeys == 0 && ch->mNumScalingKeys == 0) {
      return Invalid(file, absl::StrCat(at, ": expected keys, found none"));
    }
    if (absl::Status s = CheckKeys(ch->mPositionKeys, ch->mNumPositionKeys, "position", at, file); !s.ok()) return s;
    if (absl::Status s = CheckKeys(ch->mRotationKeys, ch->mNumRotationKeys, "rotation", at, file); !s.ok()) return s;
    if (absl::Status s = CheckKeys(ch->mScalingKeys, ch->mNumScalingKeys, "scaling", at, file); !s.ok()) return s;
    for (unsigned k = 0; k < ch->mNumScalingKeys; ++k) {
      const aiVector3D& s = ch->mScalingKeys[k].mValue;
      if (!IsUnitScale(Eigen::Vector3d(s.x, s.y, s.z))) {
        return Invalid(file, absl::StrCat(at, ": expected unit scale (the motion model has fixed bone lengths), found (",
                                          s.x, ", ", s.y, ", ", s.z, ") in scaling key ", k + 1));
      }
    }
    ScanTimes(ch->mPositionKeys, ch->mNumPositionKeys, &scan);
    ScanTimes(ch->mRotationKeys, ch->mNumRotationKeys, &scan);
    ScanTimes(ch->mScalingKeys, ch->mNumScalingKeys, &scan);
  }
  if (scan.densest.size() < 2) {
    return Invalid(file, absl::StrCat(where, ": expected a channel with two or more keys (a motion over time), "
                                             "found only single keys"));
  }
  const double ticks_per_second = anim.mTicksPerSecond;
  if (!(std::isfinite(ticks_per_second) && ticks_per_second > 0)) {
    return Invalid(file, absl::StrCat(where, ": expected ticks per second > 0, found ", ticks_per_second));
  }
  // The rate: the median gap between the keys of the track with the most
  // keys, made a whole number of frames over the whole span. The median,
  // because assimp's FBX reader adds keys between two frames where an Euler
  // curve turns by more than 180 degrees; the whole span, so that the rate
  // is exact for evenly spaced keys whatever the rounding of each key's time
  // (glTF keeps times as 32-bit floats).
  const double first = scan.first, last = scan.last;
  const double gap = MedianGap(scan.densest);
  const double frame_time = gap / ticks_per_second;
  if (!(frame_time >= limits.min_frame_time && frame_time <= limits.max_frame_time)) {
    return Invalid(file, absl::StrCat(where, ": expected keys ", limits.min_frame_time, " to ", limits.max_frame_time,
                                      " s apart (ImportLimits frame time), found ", frame_time,
                                      " s between the densest track's keys (median)"));
  }
  const double intervals = std::round((last - first) / gap);
  const double fps = intervals > 0 ? intervals * ticks_per_second / (last - first) : 1.0 / frame_time;
  const double span_frames = intervals;
  if (!(span_frames + 1 <= limits.max_frames)) {
    return Invalid(file, absl::StrCat(where, ": expected at most ", limits.max_frames,
                                      " frames (ImportLimits::max_frames), found ", span_frames + 1, " at ", fps, " fps"));
  }
  // The span in frames is whole but for the keys' rounding.
  const int frames = static_cast<int>(std::floor(span_frames + 1e-2)) + 1;
  if (static_cast<int64_t>(frames) * nj > limits.max_joint_frames) {
    return Invalid(file, absl::StrCat(where, ": expected at most ", limits.max_joint_frames,
                                      " joint-frames (ImportLimits::max_joint_frames), found ", frames, " frames x ",
                                      nj, " joints"));
  }

  // The skeleton root's parent frame, folded into the root; its uniform
  // scale (e.g. an armature in other units) into every length.
  Rest parent{Eigen::Vector3d::Zero(), Eigen::Quaterniond::Identity(), Eigen::Vector3d::Ones()};
  if (nodes[plan.root].parent >= 0 && !Decompose(GlobalTransform(nodes, nodes[plan.root].parent), &parent)) {
    return Invalid(file, absl::StrCat(where, ": expected a finite transform above the skeleton root ",
                                      Quoted(nodes[plan.root].node->mName.C_Str())));
  }
  if (!IsUniformScale(parent.scale)) {
    return Invalid(file, absl::StrCat(where, ": expected a uniform scale above the skeleton root, found (",
                                      parent.scale.x(), ", ", parent.scale.y(), ", ", parent.scale.z(), ")"));
  }
  const double length_scale = parent.scale.x() * conversion.scale;
  // A rotation R in source axes is A R A^T in the reader's (A orthogonal, maybe a mirror).
  auto convert_rotation = [&](const Eigen::Quaterniond& q) -> Eigen::Quaterniond {
    if (conversion.axes_identity) return q;
    return Eigen::Quaterniond(Eigen::Matrix3d(conversion.axes * q.toRotationMatrix() * conversion.axes.transpose()))
        .normalized();
  };
  auto convert_vector = [&](const Eigen::Vector3d& v) -> Eigen::Vector3d {
    return conversion.axes_identity ? Eigen::Vector3d(length_scale * v) : Eigen::Vector3d(length_scale * (conversion.axes * v));
  };
  const double root_scale = conversion.scale;  // the root's translation is in the parent frame, scaled already
  auto root_translation = [&](const Eigen::Vector3d& t) -> Eigen::Vector3d {
    const Eigen::Vector3d world = parent.translation + parent.scale.x() * (parent.rotation * t);
    return conversion.axes_identity ? Eigen::Vector3d(root_scale * world) : Eigen::Vector3d(root_scale * (conversion.axes * world));
  };

  std::vector<Rest> rest(nj);
  std::vector<Joint> joints(nj);
  for (int j = 0; j < nj; ++j) {
    const aiNode* node = nodes[plan.joints[j]].node;
    if (!Decompose(node->mTransformation, &rest[j])) {
      return Invalid(file, absl::StrCat(where, ": expected a finite rest transform on node ", Quoted(node->mName.C_Str())));
    }
    if (!IsUnitScale(rest[j].scale)) {
      return Invalid(file, absl::StrCat(where, ": expected unit scale on joint ", Quoted(node->mName.C_Str()),
                                        " (the motion model has fixed bone lengths), found (", rest[j].scale.x(), ", ",
                                        rest[j].scale.y(), ", ", rest[j].scale.z(), ")"));
    }
    joints[j].name = node->mName.C_Str();
    if (joints[j].name.empty()) joints[j].name = absl::StrCat("joint", j);
    joints[j].parent = plan.joint_parent[j];
    joints[j].offset = j == 0 ? root_translation(rest[j].translation) : convert_vector(rest[j].translation);
    const aiNodeAnim* ch = plan.channel[j];
    if (ch != nullptr && (j == 0 || ch->mNumPositionKeys > 1)) {
      joints[j].channels = {Channel::kXposition, Channel::kYposition, Channel::kZposition};
    }
    if (ch != nullptr && ch->mNumRotationKeys > 0) {
      joints[j].channels.insert(joints[j].channels.end(), {Channel::kZrotation, Channel::kYrotation, Channel::kXrotation});
    }
    if (plan.end_site[j]) {
      Rest end;
      if (Decompose(nodes[*plan.end_site[j]].node->mTransformation, &end)) joints[j].end_site = convert_vector(end.translation);
    }
  }
  absl::StatusOr<Skeleton> skeleton = Skeleton::Create(std::move(joints));
  if (!skeleton.ok()) return Invalid(file, absl::StrCat(where, ": ", skeleton.status().message()));

  Motion motion;
  motion.skeleton = std::move(*skeleton);
  motion.fps = fps;
  motion.num_frames = frames;
  motion.rotations.resize(static_cast<size_t>(frames) * nj);
  motion.translations.resize(static_cast<size_t>(frames) * nj);
  for (int j = 0; j < nj; ++j) {
    const aiNodeAnim* ch = plan.channel[j];
    std::optional<VectorTrack> pos;
    std::optional<RotationTrack> rot;
    if (ch != nullptr && ch->mNumPositionKeys > 0) pos.emplace(ch->mPositionKeys, ch->mNumPositionKeys);
    if (ch != nullptr && ch->mNumRotationKeys > 0) rot.emplace(ch->mRotationKeys, ch->mNumRotationKeys);
    const Eigen::Vector3d rest_t = motion.skeleton.joint(j).offset;
    const Eigen::Quaterniond rest_q = j == 0 ? parent.rotation * rest[j].rotation : rest[j].rotation;
    const Eigen::Quaterniond rest_q_converted = convert_rotation(rest_q);
    for (int f = 0; f < frames; ++f) {
      if (limits.stop != nullptr && limits.stop->ShouldStop()) return limits.stop->StopStatus("reading motion file");
      const double t = first + f * ticks_per_second / fps;
      const size_t at = static_cast<size_t>(f) * nj + j;
      if (pos) {
        motion.translations[at] = j == 0 ? root_translation(pos->At(t)) : convert_vector(pos->At(t));
      } else {
        motion.translations[at] = rest_t;
      }
      if (rot) {
        const Eigen::Quaterniond q = j == 0 ? parent.rotation * rot->At(t) : rot->At(t);
        motion.rotations[at] = convert_rotation(q);
      } else {
        motion.rotations[at] = rest_q_converted;
      }
    }
  }
  return motion;
}

// ---- the importer -----------------------------------------------------------

// Serves the file from memory under one name; any other file asked for (a
// .gltf's buffers) comes from disk beside it when reading a path, and is
// refused (and remembered, for the error) when reading an upload.
class OneFileIoSystem : public Assimp::IOSystem {
 public:
  OneFileIoSystem(std::string name, absl::string_view bytes, bool allow_disk)
      : name_(std::move(name)), bytes_(bytes), allow_disk_(allow_disk) {}
  bool Exists(const char* file) const override {
    if (name_ == file) return true;
    if (allow_disk_) return disk_.Exists(file);
    refused_.push_back(file);
    return false;
  }
  char getOsSeparator() const override { return '/'; }
  Assimp::IOStream* Open(const char* file, const char* mode) override {
    if (name_ == file) return new Assimp::MemoryIOStream(reinterpret_cast<const uint8_t*>(bytes_.data()), bytes_.size());
    if (allow_disk_) return disk_.Open(file, mode);
    refused_.push_back(file);
    return nullptr;
  }
  void Close(Assimp::IOStream* stream) override { delete stream; }
  const std::vector<std::string>& refused() const { return refused_; }

 private:
  std::string name_;
  absl::string_view bytes_;
  bool allow_disk_;
  Assimp::DefaultIOSystem disk_;
  mutable std::vector<std::string> refused_;
};

// Ends assimp's parse once the caller's request is no longer wanted.
class StopProgress : public Assimp::ProgressHandler {
 public:
  explicit StopProgress(const StopToken* stop) : stop_(stop) {}
  bool Update(float) override { return stop_ == nullptr || !stop_->CheckNow(); }

 private:
  const StopToken* stop_;
};

// Leaves only the importer `wanted` names (aiImporterDesc::mName): a file
// named .fbx is read as FBX or not at all, never by whichever of assimp's
// forty other readers claims it, and fuzzed input reaches only these.
void KeepOnlyImporter(Assimp::Importer* importer, absl::string_view wanted) {
  for (size_t i = importer->GetImporterCount(); i-- > 0;) {
    const aiImporterDesc* desc = importer->GetImporterInfo(i);
    if (desc != nullptr && desc->mName != nullptr && absl::string_view(desc->mName) == wanted) continue;
    Assimp::BaseImporter* loader = importer->GetImporter(i);
    if (loader != nullptr && importer->UnregisterLoader(loader) == aiReturn_SUCCESS) delete loader;
  }
}

// A cheap look at the bytes before assimp sees them: the format the
// extension promises, so that the error for a wrong file is ours and plain.
absl::Status CheckSignature(absl::string_view bytes, absl::string_view ext, absl::string_view file) {
  auto found = [&]() { return QuoteForError(bytes.substr(0, 20), 20); };
  if (ext == ".glb") {
    if (bytes.size() < 12 || bytes.substr(0, 4) != "glTF") {
      return Invalid(file, absl::StrCat("expected a binary glTF (starting 'glTF'), found '", found(), "'"));
    }
    uint32_t version = 0;
    std::memcpy(&version, bytes.data() + 4, 4);
    if (version != 2) return Invalid(file, absl::StrCat("expected glTF version 2, found version ", version));
    // assimp allocates what the header and each chunk declare before reading
    // them (a fuzzed chunk length of 2 GB made it ask for 2 GB): every
    // declared length must fit the bytes there are.
    uint32_t length = 0;
    std::memcpy(&length, bytes.data() + 8, 4);
    if (length != bytes.size()) {
      return Invalid(file, absl::StrCat("expected the binary glTF's declared length to be the file's size, ",
                                        bytes.size(), " bytes, found ", length));
    }
    for (size_t at = 12; at < bytes.size();) {
      if (bytes.size() - at < 8) return Invalid(file, absl::StrCat("expected a chunk header at byte ", at, ", found the end"));
      uint32_t chunk = 0;
      std::memcpy(&chunk, bytes.data() + at, 4);
      if (chunk > bytes.size() - at - 8) {
        return Invalid(file, absl::StrCat("expected the chunk at byte ", at, " to fit the file, found it declares ", chunk,
                                          " bytes where ", bytes.size() - at - 8, " remain"));
      }
      at += 8 + static_cast<size_t>(chunk);
    }
  } else if (ext == ".gltf") {
    absl::string_view rest = bytes;
    if (absl::StartsWith(rest, "\xEF\xBB\xBF")) rest.remove_prefix(3);
    rest = absl::StripLeadingAsciiWhitespace(rest);
    if (rest.empty() || rest[0] != '{') return Invalid(file, absl::StrCat("expected glTF JSON (a '{'), found '", found(), "'"));
  } else {  // .fbx: binary, or the ASCII form (text: no NUL bytes up front)
    const bool binary = absl::StartsWith(bytes, absl::string_view("Kaydara FBX Binary  \0", 21));
    if (!binary && (bytes.empty() || bytes.substr(0, 4096).find('\0') != absl::string_view::npos)) {
      return Invalid(file, absl::StrCat("expected an FBX file (binary 'Kaydara FBX Binary' or ASCII), found '",
                                        found(), "'"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<Motion>> ReadWithAssimp(absl::string_view bytes, const std::string& io_name,
                                                   const std::string& ext, absl::string_view file, bool allow_disk,
                                                   const ImportLimits& limits) {
  if (!IsAssimpExtension(ext)) return Invalid(file, "expected a .fbx, .glb or .gltf file");
  if (static_cast<int64_t>(bytes.size()) > limits.max_file_bytes) {
    return Invalid(file, absl::StrCat("expected at most ", limits.max_file_bytes,
                                      " bytes (ImportLimits::max_file_bytes), found ", bytes.size()));
  }
  if (absl::Status s = CheckSignature(bytes, ext, file); !s.ok()) return s;
  const bool fbx = ext == ".fbx";
  // Sampling can turn a few keys far apart into many frames: a file may not
  // give more joint-frames than it has bytes (real takes give 0.02 to 0.04
  // per byte), so that what a file costs is bounded by its size.
  ImportLimits bounded = limits;
  bounded.max_joint_frames =
      std::min<int64_t>(limits.max_joint_frames, kMaxAssimpJointFramesPerByte * static_cast<int64_t>(bytes.size()));

  Assimp::Importer importer;
  KeepOnlyImporter(&importer, fbx ? "Autodesk FBX Importer" : "glTF2 Importer");
  auto* io = new OneFileIoSystem(io_name, bytes, allow_disk);
  importer.SetIOHandler(io);  // owned by the importer from here on
  importer.SetProgressHandler(new StopProgress(limits.stop));
  // Pivots folded into each node's transform and keys instead of extra
  // "$AssimpFbx$" helper nodes; what the reader never uses is not read.
  importer.SetPropertyBool(AI_CONFIG_IMPORT_FBX_PRESERVE_PIVOTS, false);
  importer.SetPropertyBool(AI_CONFIG_IMPORT_FBX_READ_MATERIALS, false);
  importer.SetPropertyBool(AI_CONFIG_IMPORT_FBX_READ_TEXTURES, false);
  importer.SetPropertyBool(AI_CONFIG_IMPORT_FBX_READ_CAMERAS, false);
  importer.SetPropertyBool(AI_CONFIG_IMPORT_FBX_READ_LIGHTS, false);
  importer.SetPropertyBool(AI_CONFIG_IMPORT_FBX_READ_WEIGHTS, false);
  // No post-processing: every step either rewrites the hierarchy or works on
  // meshes, which the reader ignores; it checks what it reads itself.
  const aiScene* scene = nullptr;
  try {
    scene = importer.ReadFile(io_name, 0);
  } catch (const std::exception& e) {
    return Invalid(file, absl::StrCat("assimp could not read it: ", Quoted(e.what())));
  }
  if (limits.stop != nullptr && limits.stop->CheckNow()) return limits.stop->StopStatus("reading motion file");
  if (scene == nullptr) {
    if (!allow_disk && !io->refused().empty()) {
      return Invalid(file, absl::StrCat("expected a self-contained file (a .glb, or a .gltf with its buffers embedded "
                                        "as data: URIs), found a reference to ",
                                        Quoted(io->refused().front()), ", which an upload cannot carry"));
    }
    return Invalid(file, absl::StrCat("expected a readable ", fbx ? "FBX" : "glTF 2.0", " file, assimp says ",
                                      Quoted(importer.GetErrorString())));
  }
  return MotionsFromScene(*scene, fbx ? SceneConvention::kFbx : SceneConvention::kGltf, file, bounded);
}

}  // namespace

bool IsAssimpExtension(absl::string_view lower_extension) {
  return lower_extension == ".fbx" || lower_extension == ".glb" || lower_extension == ".gltf";
}

absl::StatusOr<std::vector<Motion>> MotionsFromScene(const aiScene& scene, SceneConvention convention,
                                                     absl::string_view file, const ImportLimits& limits) {
  if (scene.mNumAnimations == 0 || scene.mAnimations == nullptr) {
    return Invalid(file, "expected an animation (a take), found none: the file holds no motion");
  }
  absl::StatusOr<Conversion> conversion = Conversion{};
  if (convention == SceneConvention::kFbx) {
    conversion = FbxConversion(scene, file);
  } else {
    conversion->scale = kCentimetresPerMetre;
  }
  if (!conversion.ok()) return conversion.status();
  absl::StatusOr<std::vector<SceneNode>> nodes = FlattenNodes(scene, file);
  if (!nodes.ok()) return nodes.status();

  const std::string stem = StemOf(file);
  const unsigned count = scene.mNumAnimations;
  absl::flat_hash_map<std::string, int> name_uses;
  for (unsigned a = 0; a < count; ++a) {
    if (scene.mAnimations[a] != nullptr) ++name_uses[scene.mAnimations[a]->mName.C_Str()];
  }
  std::vector<Motion> motions;
  for (unsigned a = 0; a < count; ++a) {
    const aiAnimation* anim = scene.mAnimations[a];
    if (anim == nullptr) return Invalid(file, absl::StrCat("animation ", a + 1, " is null"));
    const std::string name = anim->mName.C_Str();
    const std::string where = count == 1 ? std::string("the animation")
                                         : absl::StrCat("animation ", a + 1, " of ", count, " (", Quoted(name), ")");
    absl::StatusOr<Motion> motion = SampleAnimation(*anim, *nodes, *conversion, where, file, limits);
    if (!motion.ok()) return motion.status();
    // An empty or repeated name cannot tell takes apart: its position can.
    const bool name_usable = !name.empty() && name_uses[name] == 1;
    motion->id = count == 1 ? stem : absl::StrCat(stem, kAnimationIdSeparator, name_usable ? name : absl::StrCat(a + 1));
    motion->source_path = std::string(file);
    motion->format = convention == SceneConvention::kFbx ? "fbx" : "gltf";
    motions.push_back(std::move(*motion));
  }
  return motions;
}

absl::StatusOr<std::vector<Motion>> ReadAssimpFile(const std::string& path, const ImportLimits& limits) {
  absl::StatusOr<std::string> bytes = ReadFileToString(path, limits.max_file_bytes, "ImportLimits::max_file_bytes");
  if (!bytes.ok()) return bytes.status();
  return ReadWithAssimp(*bytes, path, LowerExtensionOf(path), path, /*allow_disk=*/true, limits);
}

absl::StatusOr<std::vector<Motion>> ParseAssimp(absl::string_view bytes, absl::string_view file_name,
                                                const ImportLimits& limits) {
  // A fixed name inside assimp: the caller's name never reaches a file system.
  // Client input: quoted and bounded wherever it is echoed.
  const std::string io_name = absl::StrCat("upload", LowerExtensionOf(file_name));
  return ReadWithAssimp(bytes, io_name, LowerExtensionOf(file_name), QuoteForError(file_name), /*allow_disk=*/false,
                        limits);
}

}  // namespace motionsearch
