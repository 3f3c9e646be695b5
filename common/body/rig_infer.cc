#include "common/body/rig_infer.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <optional>

#include "absl/container/flat_hash_set.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

namespace motionsearch {
namespace {

// ---------------------------------------------------------------------------
// Names: normalized words, a side, a body role, a helper flag.

enum class Role {
  kNone,
  kRoot,
  kHips,
  kSpine,
  kNeck,
  kHead,
  kClavicle,
  kUpperArm,
  kForearm,
  kHand,
  kIndex,
  kFinger,  // a finger that is not known to be the index or the thumb
  kThumb,
  kHipJoint,  // a sided hip bone above the thigh (CMU's LHipJoint)
  kThigh,
  kShin,
  kFoot,
  kToe,
};

enum Side { kLeft = 0, kRight = 1, kNoSide = 2 };

struct NameInfo {
  std::vector<std::string> words;  // lower case, side words and numbers removed
  std::string stem;                // the words joined
  std::string digits;              // the numbers, joined ("01" for index_01_l)
  Side side = kNoSide;
  Role role = Role::kNone;
  bool helper_word = false;  // twist, roll, ik, end, face, ...
  bool base_like = false;    // a finger's base or metacarpal
};

bool Contains(absl::string_view s, std::initializer_list<absl::string_view> words) {
  for (absl::string_view w : words) {
    if (absl::StrContains(s, w)) return true;
  }
  return false;
}

bool HasWord(const std::vector<std::string>& words, std::initializer_list<absl::string_view> options) {
  for (const std::string& w : words) {
    for (absl::string_view o : options) {
      if (w == o) return true;
    }
  }
  return false;
}

// Splits at separators, lower-to-upper case changes, "LHip" -> "L", "Hip",
// and letter/digit changes.
std::vector<std::string> SplitWords(absl::string_view name) {
  std::vector<std::string> words;
  std::string cur;
  auto flush = [&] {
    if (!cur.empty()) words.push_back(absl::AsciiStrToLower(cur));
    cur.clear();
  };
  for (size_t i = 0; i < name.size(); ++i) {
    const unsigned char c = name[i];
    if (!std::isalnum(c)) {
      flush();
      continue;
    }
    if (!cur.empty()) {
      const unsigned char prev = cur.back();
      const bool next_lower = i + 1 < name.size() && std::islower(static_cast<unsigned char>(name[i + 1]));
      if ((std::isupper(c) && std::islower(prev)) || (std::isdigit(c) != 0) != (std::isdigit(prev) != 0) ||
          (std::isupper(c) && std::isupper(prev) && next_lower)) {
        flush();
      }
    }
    cur.push_back(static_cast<char>(c));
  }
  flush();
  return words;
}

// Words that name a body part on their own; "l"/"r" glued before one of them
// is a side (CMU ASF: lfemur, rclavicle).
bool IsBodyWord(absl::string_view w) {
  static const auto* kWords = new absl::flat_hash_set<std::string>{
      "hipjoint", "femur",  "tibia", "foot",    "toes",    "toe",   "clavicle", "humerus", "radius", "wrist",
      "hand",     "fingers", "thumb", "thigh",  "shin",    "calf",  "knee",     "ankle",   "shoulder", "arm",
      "forearm",  "upperarm", "leg", "upleg",  "collar",  "shldr", "index",    "hip",     "elbow",   "ball"};
  return kWords->contains(w);
}

Role RoleOf(const NameInfo& n) {
  const std::string& s = n.stem;
  if (Contains(s, {"toe", "ball"}) || (absl::StrContains(s, "foot") && Contains(s, {"index", "thumb", "finger",
                                                                                    "middle", "ring", "pinky"}))) {
    return Role::kToe;
  }
  if (absl::StrContains(s, "thumb")) return Role::kThumb;
  if (absl::StrContains(s, "index")) return Role::kIndex;
  if (Contains(s, {"middle", "ring", "pinky", "little", "finger", "metacarpal"}) || HasWord(n.words, {"mid"})) {
    return Role::kFinger;
  }
  if (Contains(s, {"hand", "wrist", "palm"})) return Role::kHand;
  if (Contains(s, {"forearm", "lowerarm", "radius", "ulna", "elbow"})) return Role::kForearm;
  if (Contains(s, {"upperarm", "uparm", "humerus", "shldr"})) return Role::kUpperArm;
  if (Contains(s, {"clavicle", "collar", "clav", "shoulder", "scapula"})) return Role::kClavicle;
  if (absl::StrContains(s, "arm")) return Role::kUpperArm;
  if (Contains(s, {"thigh", "upleg", "upperleg", "femur"})) return Role::kThigh;
  if (absl::StrContains(s, "hip") && n.side != kNoSide) return Role::kHipJoint;
  if (Contains(s, {"calf", "shin", "lowerleg", "tibia", "knee", "leg"})) return Role::kShin;
  if (Contains(s, {"foot", "ankle"})) return Role::kFoot;
  if (absl::StrContains(s, "head")) return Role::kHead;
  if (absl::StrContains(s, "neck")) return Role::kNeck;
  if (Contains(s, {"spine", "back", "waist", "chest", "torso", "abdomen", "thorax", "belly"})) return Role::kSpine;
  if (Contains(s, {"hip", "pelvis"})) return Role::kHips;
  if (Contains(s, {"root", "reference", "armature", "cog", "master"})) return Role::kRoot;
  return Role::kNone;
}

NameInfo Normalize(absl::string_view raw) {
  NameInfo n;
  if (const size_t colon = raw.rfind(':'); colon != absl::string_view::npos) raw = raw.substr(colon + 1);
  std::vector<std::string> words = SplitWords(raw);
  // Convention prefixes that say nothing about the body part.
  size_t first = 0;
  if (words.size() > 2 && words[0] == "cc" && words[1] == "base") first = 2;
  while (first < words.size() && (absl::StartsWith(words[first], "mixamorig") || words[first] == "bip" ||
                                  words[first] == "character" || words[first] == "def")) {
    ++first;
    // "Bip01", "Character1", "mixamorig1": the number that follows belongs to the prefix.
    if (first < words.size() && std::isdigit(static_cast<unsigned char>(words[first][0]))) ++first;
  }
  for (size_t i = first; i < words.size(); ++i) {
    std::string w = words[i];
    if (std::isdigit(static_cast<unsigned char>(w[0]))) {
      n.digits += w;
      continue;
    }
    if (w == "l" || w == "left" || w == "lft") {
      n.side = kLeft;
      continue;
    }
    if (w == "r" || w == "right" || w == "rt" || w == "rgt") {
      n.side = kRight;
      continue;
    }
    if (!IsBodyWord(w) && w.size() > 3 && (w[0] == 'l' || w[0] == 'r') && IsBodyWord(w.substr(1))) {
      n.side = w[0] == 'l' ? kLeft : kRight;
      w = w.substr(1);
    } else if (absl::StartsWith(w, "left") && w.size() > 4) {
      n.side = kLeft;
      w = w.substr(4);
    } else if (absl::StartsWith(w, "right") && w.size() > 5) {
      n.side = kRight;
      w = w.substr(5);
    }
    n.words.push_back(w);
  }
  n.stem = absl::StrJoin(n.words, "");
  n.helper_word =
      HasWord(n.words, {"ik", "end", "nub", "tip", "ear", "lip", "lid", "fwd", "bck", "top", "prop", "ctrl"}) ||
      Contains(n.stem, {"twist", "roll", "share", "helper", "face", "facial", "eye", "brow", "jaw", "tongue",
                        "teeth", "tooth", "cheek", "breast", "corrective", "target", "pole", "weapon", "socket",
                        "attach"});
  n.base_like = Contains(n.stem, {"metacarpal", "carpal", "inhand", "palm"}) ||
                (absl::StrContains(n.stem, "base") && !absl::StrContains(n.stem, "toe"));
  n.role = RoleOf(n);
  return n;
}

// ---------------------------------------------------------------------------
// The skeleton as inference sees it.

class Body {
 public:
  explicit Body(const Skeleton& skeleton) : sk_(skeleton), n_(skeleton.num_joints()) {
    names_.reserve(n_);
    for (int j = 0; j < n_; ++j) names_.push_back(Normalize(sk_.joint(j).name));
    NumberFingers();
    children_.assign(n_, {});
    depth_.assign(n_, 0);
    rest_ = RestPositions(sk_);
    for (int j = 1; j < n_; ++j) {
      const int p = sk_.joint(j).parent;
      children_[p].push_back(j);
      depth_[j] = depth_[p] + 1;
    }
    // Core joints: the root, joints not named as helpers, and helpers that
    // lead to such joints (iClone's NeckTwist01 carries the neck).
    core_.assign(n_, false);
    for (int j = n_ - 1; j >= 0; --j) {
      const bool tip = children_[j].empty() && sk_.joint(j).channels.empty() && names_[j].role == Role::kNone;
      bool core = j == 0 || (!names_[j].helper_word && !tip);
      for (int c : children_[j]) core = core || core_[c];
      core_[j] = core;
    }
    size_.assign(n_, 0);
    for (int j = n_ - 1; j >= 0; --j) {
      if (!core_[j]) continue;
      size_[j] += 1;
      if (j > 0) size_[sk_.joint(j).parent] += size_[j];
    }
  }

  const Skeleton& skeleton() const { return sk_; }
  int size() const { return n_; }
  const NameInfo& name(int j) const { return names_[j]; }
  Role role(int j) const { return names_[j].role; }
  bool core(int j) const { return core_[j]; }
  int subtree(int j) const { return size_[j]; }
  const Eigen::Vector3d& rest(int j) const { return rest_[j]; }
  const std::string& joint_name(int j) const { return sk_.joint(j).name; }

  std::vector<int> CoreChildren(int j) const {
    std::vector<int> out;
    for (int c : children_[j]) {
      if (core_[c]) out.push_back(c);
    }
    return out;
  }

  bool IsAncestor(int a, int d) const {
    while (d >= 0 && depth_[d] > depth_[a]) d = sk_.joint(d).parent;
    return d == a;
  }

  int Lca(int a, int b) const {
    while (a != b) {
      if (depth_[a] >= depth_[b]) {
        a = sk_.joint(a).parent;
      } else {
        b = sk_.joint(b).parent;
      }
    }
    return a;
  }

  // The child of `a` on the way to its descendant `d`.
  int ChildToward(int a, int d) const {
    while (sk_.joint(d).parent != a) d = sk_.joint(d).parent;
    return d;
  }

  // From `from` down to `to` (its descendant), both included.
  std::vector<int> PathDown(int from, int to) const {
    std::vector<int> path;
    for (int j = to; j != from; j = sk_.joint(j).parent) path.push_back(j);
    path.push_back(from);
    std::reverse(path.begin(), path.end());
    return path;
  }

  // From `start`, always into the core child with the largest subtree.
  std::vector<int> MainPath(int start) const {
    std::vector<int> path = {start};
    for (;;) {
      const std::vector<int> kids = CoreChildren(path.back());
      if (kids.empty()) return path;
      path.push_back(*std::max_element(kids.begin(), kids.end(),
                                       [&](int a, int b) { return size_[a] < size_[b]; }));
    }
  }

  // The length of the bone from `j` to the next joint of `path` (or its end site).
  double BoneLength(const std::vector<int>& path, size_t i) const {
    if (i + 1 < path.size()) return (rest_[path[i + 1]] - rest_[path[i]]).norm();
    const std::optional<Eigen::Vector3d>& end = sk_.joint(path[i]).end_site;
    return end ? end->norm() : 0.0;
  }

  bool SubtreeHas(int j, Role role) const {
    if (core_[j] && names_[j].role == role) return true;
    for (int c : children_[j]) {
      if (SubtreeHas(c, role)) return true;
    }
    return false;
  }

 private:
  // Numbered fingers (3ds Max Biped "Finger0".."Finger4"; some rigs count
  // from 1): the lowest number per side is the thumb, the next the index.
  void NumberFingers() {
    std::array<int, 2> lowest = {10, 10};
    for (const NameInfo& n : names_) {
      if (n.stem == "finger" && !n.digits.empty() && n.side != kNoSide) {
        lowest[n.side] = std::min(lowest[n.side], n.digits[0] - '0');
      }
    }
    for (NameInfo& n : names_) {
      if (n.stem != "finger" || n.digits.empty() || n.side == kNoSide) continue;
      const int id = n.digits[0] - '0';
      if (id == lowest[n.side]) n.role = Role::kThumb;
      if (id == lowest[n.side] + 1) n.role = Role::kIndex;
    }
  }

  const Skeleton& sk_;
  const int n_;
  std::vector<NameInfo> names_;
  std::vector<std::vector<int>> children_;
  std::vector<int> depth_;
  std::vector<Eigen::Vector3d> rest_;
  std::vector<bool> core_;
  std::vector<int> size_;
};

// ---------------------------------------------------------------------------
// The body plan: where the legs, spine, arms and neck start.

struct Trunk {
  int top = -1;  // where the spine leaves the pelvis chain
  int hub = -1;  // where the legs leave it (top or a joint below it)
  std::array<int, 2> legs = {-1, -1};
  int spine_start = -1;
  int chest = -1;
  std::array<int, 2> arms = {-1, -1};
  int neck = -1;
  std::string failure;

  bool ok() const { return failure.empty(); }
  bool SameAs(const Trunk& o) const {
    auto same_pair = [](std::array<int, 2> a, std::array<int, 2> b) {
      return (a[0] == b[0] && a[1] == b[1]) || (a[0] == b[1] && a[1] == b[0]);
    };
    return ok() && o.ok() && top == o.top && hub == o.hub && chest == o.chest && neck == o.neck &&
           spine_start == o.spine_start && same_pair(legs, o.legs) && same_pair(arms, o.arms);
  }
};

std::string JointList(const Body& body, const std::vector<int>& joints) {
  std::vector<std::string> names;
  for (int j : joints) names.push_back(body.joint_name(j));
  return absl::StrJoin(names, ", ");
}

// The topmost core joints with one of `roles` on `side`, excluding those
// below another of them.
std::vector<int> TopmostWith(const Body& body, std::initializer_list<Role> roles, Side side) {
  std::vector<int> found;
  for (int j = 0; j < body.size(); ++j) {
    if (!body.core(j) || body.name(j).side != side) continue;
    if (std::find(roles.begin(), roles.end(), body.role(j)) == roles.end()) continue;
    bool below = false;
    for (int f : found) below = below || body.IsAncestor(f, j);
    if (!below) found.push_back(j);
  }
  return found;
}

Trunk TrunkFromNames(const Body& body) {
  Trunk t;
  std::array<int, 2> thigh{}, arm{};
  for (int side : {kLeft, kRight}) {
    const char* side_name = side == kLeft ? "left" : "right";
    std::vector<int> legs = TopmostWith(body, {Role::kHipJoint, Role::kThigh}, static_cast<Side>(side));
    std::vector<int> arms = TopmostWith(body, {Role::kClavicle, Role::kUpperArm}, static_cast<Side>(side));
    if (legs.size() != 1) {
      t.failure = legs.empty() ? absl::StrCat("no joint is named as a ", side_name, " thigh")
                               : absl::StrCat("several joints are named as ", side_name, " thighs: ",
                                              JointList(body, legs));
      return t;
    }
    if (arms.size() != 1) {
      t.failure = arms.empty() ? absl::StrCat("no joint is named as a ", side_name, " arm")
                               : absl::StrCat("several joints are named as ", side_name, " arms: ",
                                              JointList(body, arms));
      return t;
    }
    thigh[side] = legs[0];
    arm[side] = arms[0];
  }
  std::vector<int> heads = TopmostWith(body, {Role::kHead}, kNoSide);
  if (heads.size() != 1) {
    t.failure = heads.empty() ? "no joint is named as the head"
                              : absl::StrCat("several joints are named as heads: ", JointList(body, heads));
    return t;
  }
  t.hub = body.Lca(thigh[kLeft], thigh[kRight]);
  t.chest = body.Lca(arm[kLeft], arm[kRight]);
  t.top = body.Lca(t.hub, t.chest);
  if (t.hub == thigh[kLeft] || t.hub == thigh[kRight] || t.chest == arm[kLeft] || t.chest == arm[kRight] ||
      t.top == t.chest || !body.IsAncestor(t.chest, heads[0]) || t.chest == heads[0]) {
    t.failure = absl::StrCat("the named thighs (", body.joint_name(thigh[kLeft]), ", ",
                             body.joint_name(thigh[kRight]), "), arms (", body.joint_name(arm[kLeft]), ", ",
                             body.joint_name(arm[kRight]), ") and head (", body.joint_name(heads[0]),
                             ") do not form a body: legs and spine from the hips, arms and neck from the chest");
    return t;
  }
  for (int side : {kLeft, kRight}) {
    t.legs[side] = body.ChildToward(t.hub, thigh[side]);
    t.arms[side] = body.ChildToward(t.chest, arm[side]);
  }
  t.spine_start = body.ChildToward(t.top, t.chest);
  t.neck = body.ChildToward(t.chest, heads[0]);
  if (t.neck == t.arms[kLeft] || t.neck == t.arms[kRight] || t.arms[kLeft] == t.arms[kRight]) {
    t.failure = absl::StrCat("the head ", body.joint_name(heads[0]), " and the arms do not branch apart at ",
                             body.joint_name(t.chest));
  }
  return t;
}

// Limb-like children: core children with at least `min_size` joints below and including them.
std::vector<int> Limbs(const Body& body, int j, int min_size) {
  std::vector<int> out;
  for (int c : body.CoreChildren(j)) {
    if (body.subtree(c) >= min_size) out.push_back(c);
  }
  std::stable_sort(out.begin(), out.end(), [&](int a, int b) { return body.subtree(a) > body.subtree(b); });
  return out;
}

// The same plan from the hierarchy alone: from the root down to where a
// spine (the largest branch) and two legs (chains of 3 or more joints, maybe
// under a joint of their own, as iClone's Pelvis) part; up the spine to the
// first joint with three branches: two arms (the largest) and the neck.
Trunk TrunkFromTopology(const Body& body) {
  Trunk t;
  int cur = 0;
  for (;;) {
    const std::vector<int> limbs = Limbs(body, cur, 3);
    if (limbs.empty()) {
      t.failure = absl::StrCat("no branching into a spine and two legs below the root ", body.joint_name(0));
      return t;
    }
    if (limbs.size() >= 3) {
      t.top = t.hub = cur;
      t.legs = {limbs[1], limbs[2]};
      break;
    }
    if (limbs.size() == 2) {
      const std::vector<int> below = Limbs(body, limbs[1], 3);
      if (below.size() >= 2) {
        t.top = cur;
        t.hub = limbs[1];
        t.legs = {below[0], below[1]};
        break;
      }
      t.failure = absl::StrCat("below ", body.joint_name(cur), " the body splits in two (",
                               body.joint_name(limbs[0]), ", ", body.joint_name(limbs[1]),
                               "), not into a spine and two legs");
      return t;
    }
    cur = limbs[0];
  }
  t.spine_start = Limbs(body, t.top, 3)[0];
  for (int j = t.spine_start;;) {
    const std::vector<int> branches = Limbs(body, j, 1);
    if (branches.size() >= 3) {
      t.chest = j;
      t.arms = {branches[0], branches[1]};
      t.neck = branches[2];
      break;
    }
    if (branches.empty()) {
      t.failure = absl::StrCat("the spine from ", body.joint_name(t.spine_start),
                               " never branches into a neck and two arms");
      return t;
    }
    j = branches[0];
  }
  return t;
}

// ---------------------------------------------------------------------------
// Slots along one limb.

using Chain = std::vector<int>;

struct Placement {
  std::array<Chain, kNumSlots> slots;
};

int FirstWith(const Body& body, const Chain& path, Role role, size_t from = 0) {
  for (size_t i = from; i < path.size(); ++i) {
    if (body.role(path[i]) == role) return static_cast<int>(i);
  }
  return -1;
}

Chain Range(const Chain& path, int begin, int end) {
  return Chain(path.begin() + begin, path.begin() + std::min<int>(end, static_cast<int>(path.size())));
}

// The consecutive pair of bones with the largest total length: thigh and
// shin, or upper arm and forearm. `last` is the highest first index allowed.
int LongestPair(const Body& body, const Chain& path, int last) {
  int best = 0;
  double best_len = -1;
  for (int i = 0; i <= last && i + 1 < static_cast<int>(path.size()); ++i) {
    const double len = body.BoneLength(path, i) + body.BoneLength(path, i + 1);
    if (len > best_len + 1e-9) {
      best_len = len;
      best = i;
    }
  }
  return best;
}

// Leg slots (thigh, shin, foot, toes) of `path` by names; false if they don't tell.
bool LegByNames(const Body& body, const Chain& path, std::array<Chain, 4>* out) {
  const int t = std::max(FirstWith(body, path, Role::kThigh), FirstWith(body, path, Role::kHipJoint));
  if (t < 0) return false;
  const int s = FirstWith(body, path, Role::kShin, t);
  if (s < 0) return false;
  const int f = FirstWith(body, path, Role::kFoot, s);
  if (f < 0) return false;
  const int o = FirstWith(body, path, Role::kToe, f);
  (*out)[0] = Range(path, 0, s);
  (*out)[1] = Range(path, s, f);
  (*out)[2] = Range(path, f, o < 0 ? f + 1 : o);
  (*out)[3] = o < 0 ? Chain{} : Chain{path[o]};
  return true;
}

bool LegByTopology(const Body& body, const Chain& path, std::array<Chain, 4>* out) {
  if (path.size() < 3) return false;
  const int i = LongestPair(body, path, static_cast<int>(path.size()) - 3);
  (*out)[0] = Range(path, 0, i + 1);
  (*out)[1] = {path[i + 1]};
  (*out)[2] = {path[i + 2]};
  (*out)[3] = i + 3 < static_cast<int>(path.size()) ? Chain{path[i + 3]} : Chain{};
  return true;
}

// Arm slots (clavicle, upper arm, forearm, wrist) by names.
bool ArmByNames(const Body& body, const Chain& path, std::array<Chain, 4>* out) {
  const int u = FirstWith(body, path, Role::kUpperArm);
  if (u < 0) return false;
  const int f = FirstWith(body, path, Role::kForearm, u);
  if (f < 0) return false;
  const int h = FirstWith(body, path, Role::kHand, f);
  if (h < 0) return false;
  (*out)[0] = Range(path, 0, u);
  (*out)[1] = Range(path, u, f);
  (*out)[2] = Range(path, f, h);
  (*out)[3] = {path[h]};
  return true;
}

// By the hierarchy: the hand is the first joint (after an upper arm and a
// forearm) where the fingers branch; without fingers, the joint after the
// longest pair of bones.
bool ArmByTopology(const Body& body, const Chain& path, std::array<Chain, 4>* out) {
  if (path.size() < 3) return false;
  int h = -1;
  for (size_t i = 2; i < path.size() && h < 0; ++i) {
    if (body.CoreChildren(path[i]).size() >= 2) h = static_cast<int>(i);
  }
  if (h < 0) h = LongestPair(body, path, static_cast<int>(path.size()) - 3) + 2;
  (*out)[0] = Range(path, 0, h - 2);
  (*out)[1] = {path[h - 2]};
  (*out)[2] = {path[h - 1]};
  (*out)[3] = {path[h]};
  return true;
}

// The first joints of a finger: base-like joints (metacarpals) and then two
// phalanges (`phalanges` of them when names are unknown: base_like unused).
Chain FingerChain(const Body& body, int start, bool use_names) {
  Chain chain;
  int phalanges = 0;
  for (int j : body.MainPath(start)) {
    chain.push_back(j);
    if (!use_names || !body.name(j).base_like) ++phalanges;
    if (phalanges == 2) break;
  }
  return chain;
}

Eigen::Vector3d Direction(const Body& body, int from, int child) {
  // A finger's first joint may sit at the hand (zero offset): look one further.
  int j = child;
  while ((body.rest(j) - body.rest(from)).norm() < 1e-9) {
    const std::vector<int> kids = body.CoreChildren(j);
    if (kids.empty()) break;
    j = kids[0];
  }
  const Eigen::Vector3d d = body.rest(j) - body.rest(from);
  return d.norm() > 1e-12 ? Eigen::Vector3d(d.normalized()) : Eigen::Vector3d::Zero();
}

// Fingers and thumb below the wrist: {fingers, thumb}.
void HandByNames(const Body& body, int wrist, std::array<Chain, 2>* out, bool* decided) {
  Chain prefix;
  int branch = wrist;
  for (;;) {
    const std::vector<int> kids = body.CoreChildren(branch);
    if (kids.size() != 1) break;
    const NameInfo& n = body.name(kids[0]);
    if (n.role != Role::kHand && !(n.base_like && n.role != Role::kThumb)) break;
    prefix.push_back(kids[0]);
    branch = kids[0];
  }
  int index = -1, thumb = -1, other = -1;
  for (int c : body.CoreChildren(branch)) {
    if (thumb < 0 && body.SubtreeHas(c, Role::kThumb) && !body.SubtreeHas(c, Role::kIndex)) {
      thumb = c;
    } else if (index < 0 && body.SubtreeHas(c, Role::kIndex)) {
      index = c;
    } else if (other < 0 && body.SubtreeHas(c, Role::kFinger)) {
      other = c;
    }
  }
  if (index < 0) index = other;
  *decided = index >= 0 || thumb >= 0;
  if (index >= 0) {
    (*out)[0] = prefix;
    const Chain f = FingerChain(body, index, true);
    (*out)[0].insert((*out)[0].end(), f.begin(), f.end());
  }
  if (thumb >= 0) (*out)[1] = {thumb};
}

// By geometry: the thumb points away from the other fingers; the index is
// the finger nearest the thumb.
void HandByTopology(const Body& body, int wrist, std::array<Chain, 2>* out) {
  Chain prefix;
  int branch = wrist;
  for (std::vector<int> kids = body.CoreChildren(branch); kids.size() == 1; kids = body.CoreChildren(branch)) {
    prefix.push_back(kids[0]);
    branch = kids[0];
  }
  const std::vector<int> kids = body.CoreChildren(branch);
  if (kids.empty()) {
    if (!prefix.empty()) (*out)[0] = Range(prefix, 0, 2);
    return;
  }
  int thumb = -1, index = kids[0];
  if (kids.size() >= 3) {
    // Degenerate directions (all zero) give NaN angles: keep the last and first then.
    thumb = kids.back();
    double worst = -1;
    for (int c : kids) {
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (int o : kids) {
        if (o != c) mean += Direction(body, branch, o);
      }
      const double angle = std::acos(std::clamp(Direction(body, branch, c).dot(mean.normalized()), -1.0, 1.0));
      if (angle > worst + 1e-9) {
        worst = angle;
        thumb = c;
      }
    }
    double nearest = 1e300;
    for (int c : kids) {
      const double d = (Direction(body, branch, c) - Direction(body, branch, thumb)).norm();
      if (c != thumb && d < nearest) {
        nearest = d;
        index = c;
      }
    }
    if (index == thumb) index = thumb == kids[0] ? kids[1] : kids[0];
  } else if (kids.size() == 2) {
    // The thumb is the shorter branch (CMU: LThumb beside FingerBase/HandIndex1).
    const bool first_shorter = body.subtree(kids[0]) < body.subtree(kids[1]);
    thumb = first_shorter ? kids[0] : kids[1];
    index = first_shorter ? kids[1] : kids[0];
  }
  (*out)[0] = prefix;
  const Chain f = FingerChain(body, index, false);
  (*out)[0].insert((*out)[0].end(), f.begin(), f.end());
  if (thumb >= 0) (*out)[1] = {thumb};
}

// k joints over up to `slots` slots, the earlier slots taking the extra ones.
std::vector<Chain> Distribute(const Chain& joints, int slots) {
  std::vector<Chain> out(slots);
  const int k = static_cast<int>(joints.size());
  int at = 0;
  for (int s = 0; s < slots; ++s) {
    const int take = (k - at + (slots - s) - 1) / (slots - s);
    out[s] = Range(joints, at, at + take);
    at += take;
  }
  return out;
}

int Slot(absl::string_view name) { return *SlotFromName(name); }

constexpr std::array<std::array<absl::string_view, 4>, 2> kLegSlots = {
    {{"left_thigh", "left_shin", "left_foot", "left_toes"}, {"right_thigh", "right_shin", "right_foot", "right_toes"}}};
constexpr std::array<std::array<absl::string_view, 4>, 2> kArmSlots = {
    {{"left_clavicle", "left_upper_arm", "left_forearm", "left_wrist"},
     {"right_clavicle", "right_upper_arm", "right_forearm", "right_wrist"}}};
constexpr std::array<std::array<absl::string_view, 2>, 2> kHandSlots = {
    {{"left_fingers", "left_thumb"}, {"right_fingers", "right_thumb"}}};

// Both placements of one skeleton and its trunk; `by_names` false for the
// topology placement.
struct Limbs4 {
  std::array<std::array<Chain, 4>, 2> legs, arms;
  std::array<std::array<Chain, 2>, 2> hands;
  std::array<bool, 2> legs_ok{}, arms_ok{}, hands_ok{};
};

// Runs a topology rule on `path` without its helper-named joints (a twist
// inside the chain), then gives each of those to the slot of the joint above it.
bool WithoutInlineHelpers(const Body& body, const Chain& path,
                          bool (*rule)(const Body&, const Chain&, std::array<Chain, 4>*), std::array<Chain, 4>* out) {
  Chain kept;
  for (size_t i = 0; i < path.size(); ++i) {
    if (i == 0 || !body.name(path[i]).helper_word) kept.push_back(path[i]);
  }
  if (!rule(body, kept, out)) return false;
  for (size_t i = 1; i < path.size(); ++i) {
    if (!body.name(path[i]).helper_word) continue;
    for (Chain& slot : *out) {
      if (!slot.empty() && slot.back() == path[i - 1]) {
        slot.push_back(path[i]);
        break;
      }
    }
  }
  return true;
}

Limbs4 PlaceLimbs(const Body& body, const Trunk& t, bool by_names) {
  Limbs4 out;
  for (int i = 0; i < 2; ++i) {
    const Chain leg = body.MainPath(t.legs[i]);
    out.legs_ok[i] = by_names ? LegByNames(body, leg, &out.legs[i])
                              : WithoutInlineHelpers(body, leg, LegByTopology, &out.legs[i]);
    const Chain arm = body.MainPath(t.arms[i]);
    out.arms_ok[i] = by_names ? ArmByNames(body, arm, &out.arms[i])
                              : WithoutInlineHelpers(body, arm, ArmByTopology, &out.arms[i]);
    if (out.arms_ok[i]) {
      const int wrist = out.arms[i][3][0];
      if (by_names) {
        HandByNames(body, wrist, &out.hands[i], &out.hands_ok[i]);
      } else {
        HandByTopology(body, wrist, &out.hands[i]);
        out.hands_ok[i] = true;
      }
    }
  }
  return out;
}

// Left/right of a pair of limbs from the rest pose: +1 if `a` is the left
// one, -1 if `b` is, 0 when the geometry cannot tell.
int GeometricSide(const Body& body, const Eigen::Vector3d& left, int center, int a, int b) {
  auto lateral = [&](int start) {
    double sum = 0;
    const Chain path = body.MainPath(start);
    for (int j : path) sum += (body.rest(j) - body.rest(center)).dot(left);
    return sum / path.size();
  };
  const double da = lateral(a), db = lateral(b);
  const double scale = std::max(1e-9, (body.rest(a) - body.rest(b)).norm() + std::abs(da) + std::abs(db));
  if (std::abs(da - db) < 1e-6 * scale) return 0;
  return da > db ? 1 : -1;
}

// The facing direction from the feet (heel to toes), or nullopt when the
// rest pose does not show it (iClone's zero pose has the feet along the legs).
std::optional<Eigen::Vector3d> Facing(const Body& body, const Eigen::Vector3d& up, const Limbs4& limbs) {
  Eigen::Vector3d forward = Eigen::Vector3d::Zero();
  double length = 0;
  for (int i = 0; i < 2; ++i) {
    if (!limbs.legs_ok[i] || limbs.legs[i][2].empty()) continue;
    const int foot = limbs.legs[i][2].front();
    int tip = -1;
    if (!limbs.legs[i][3].empty()) tip = limbs.legs[i][3].front();
    Eigen::Vector3d d;
    if (tip >= 0) {
      d = body.rest(tip) - body.rest(foot);
    } else if (const auto& end = body.skeleton().joint(foot).end_site; end) {
      d = *end;
    } else {
      continue;
    }
    length += d.norm();
    forward += d - d.dot(up) * up;
  }
  if (length <= 0 || forward.norm() < 0.25 * length) return std::nullopt;
  return forward.normalized();
}

std::string Convention(const Skeleton& skeleton) {
  int iclone = 0, mixamo = 0, biped = 0, unreal = 0, humanik = 0, rokoko = 0, cmu_bvh = 0, cmu_asf = 0;
  static const auto* kUnreal = new absl::flat_hash_set<std::string>{
      "pelvis", "spine_01", "spine_02", "spine_03", "neck_01", "clavicle_l", "upperarm_l", "lowerarm_l", "hand_l",
      "thigh_l", "calf_l", "foot_l", "ball_l", "clavicle_r", "upperarm_r", "lowerarm_r", "hand_r", "thigh_r",
      "calf_r", "foot_r", "ball_r"};
  static const auto* kHumanIk = new absl::flat_hash_set<std::string>{
      "LeftUpLeg", "RightUpLeg", "LeftToeBase", "RightToeBase", "LeftHandIndex1", "RightHandIndex1",
      "LeftHandThumb1", "RightHandThumb1", "LeftArmRoll", "RightArmRoll", "LeftForeArmRoll", "RightForeArmRoll",
      "LeftUpLegRoll", "RightUpLegRoll", "LeftLegRoll", "RightLegRoll", "Reference"};
  static const auto* kRokoko = new absl::flat_hash_set<std::string>{"LeftThigh", "RightThigh", "LeftShin",
                                                                     "RightShin", "LeftToe", "RightToe"};
  static const auto* kCmuBvh = new absl::flat_hash_set<std::string>{"LHipJoint", "RHipJoint", "LowerBack",
                                                                     "LThumb", "RThumb", "LeftFingerBase"};
  static const auto* kCmuAsf = new absl::flat_hash_set<std::string>{"lfemur", "rfemur", "ltibia", "rtibia",
                                                                     "lhumerus", "rhumerus", "upperback", "thorax"};
  for (const Joint& j : skeleton.joints()) {
    const std::string lower = absl::AsciiStrToLower(j.name);
    iclone += absl::StartsWith(lower, "cc_base_");
    mixamo += absl::StrContains(lower, "mixamorig");
    biped += absl::StartsWith(lower, "bip0");
    unreal += kUnreal->contains(j.name);
    humanik += kHumanIk->contains(j.name);
    rokoko += kRokoko->contains(j.name);
    cmu_bvh += kCmuBvh->contains(j.name);
    cmu_asf += kCmuAsf->contains(j.name);
  }
  const std::vector<std::pair<int, const char*>> scores = {
      {iclone, "iclone"}, {mixamo, "mixamo"},   {biped, "biped"},     {cmu_bvh, "cmu-bvh"},
      {cmu_asf, "cmu-asf"}, {rokoko, "rokoko"}, {unreal, "unreal"},   {humanik, "humanik"}};
  for (const auto& [score, name] : scores) {
    if (score >= 2) return name;
  }
  return "";
}

}  // namespace

absl::string_view SlotSourceName(SlotSource source) {
  switch (source) {
    case SlotSource::kEmpty: return "empty";
    case SlotSource::kNameAndTopology: return "names+topology";
    case SlotSource::kName: return "names";
    case SlotSource::kTopology: return "topology";
    case SlotSource::kOverride: return "override";
  }
  return "?";
}

absl::string_view ConfidenceName(InferConfidence confidence) {
  switch (confidence) {
    case InferConfidence::kCertain: return "certain";
    case InferConfidence::kLikely: return "likely";
    case InferConfidence::kGuess: return "guess";
  }
  return "?";
}

namespace {

bool IsDistalSlot(int slot) {
  const absl::string_view n = SlotName(slot);
  return absl::EndsWith(n, "wrist") || absl::EndsWith(n, "fingers") || absl::EndsWith(n, "thumb") ||
         absl::EndsWith(n, "foot") || absl::EndsWith(n, "toes") || n == "head";
}

// A leaf on a limb joint that lies along that joint's bone (or at its
// origin) is a twist or roll helper even when its name does not say so.
bool LooksLikeTwistLeaf(const Body& body, const std::vector<int>& slot_of, int j) {
  const int p = body.skeleton().joint(j).parent;
  if (p < 0 || slot_of[p] < 0 || SlotLeaf(slot_of[p]) == BodyNode::kTorso || !body.CoreChildren(j).empty()) {
    return false;
  }
  const Eigen::Vector3d offset = body.rest(j) - body.rest(p);
  for (int c : body.CoreChildren(p)) {
    if (slot_of[c] < 0) continue;
    const Eigen::Vector3d bone = body.rest(c) - body.rest(p);
    if (offset.norm() < 1e-9 * std::max(1.0, bone.norm())) return true;
    return offset.dot(bone) > 0 && offset.cross(bone).norm() <= 0.05 * offset.norm() * bone.norm();
  }
  return false;
}

// Joints in no slot: helpers, and whatever hangs below a hand, foot or head
// slot (the other fingers, the rest of a finger, extra toes), are ignored.
// Other joints (a tail from the hips, a third arm) are reported unplaced.
void Finish(const Body& body, const std::vector<int>& slot_of, InferredRig* out) {
  std::vector<bool> ignored(body.size(), false);
  for (int j = 0; j < body.size(); ++j) {
    if (slot_of[j] >= 0) continue;
    const int p = body.skeleton().joint(j).parent;
    if (!body.core(j) || (p >= 0 && (ignored[p] || (slot_of[p] >= 0 && IsDistalSlot(slot_of[p])))) ||
        LooksLikeTwistLeaf(body, slot_of, j)) {
      ignored[j] = true;
      out->map.ignored.push_back(body.joint_name(j));
    } else {
      out->unplaced.push_back(body.joint_name(j));
    }
  }
}

}  // namespace

InferredRig InferRigMap(const Skeleton& skeleton) {
  InferredRig out;
  const Body body(skeleton);
  const std::string convention = Convention(skeleton);
  int named = 0, core = 0;
  for (int j = 0; j < body.size(); ++j) {
    core += body.core(j);
    named += body.core(j) && body.role(j) != Role::kNone;
  }
  out.convention = !convention.empty() ? convention : (2 * named >= core ? "generic" : "none");
  out.map.name = absl::StrCat("inferred(", out.convention, ")");

  const Trunk by_names = TrunkFromNames(body);
  const Trunk by_topology = TrunkFromTopology(body);
  if (!by_names.ok() && !by_topology.ok()) {
    out.failure = absl::StrCat("names: ", by_names.failure, "; hierarchy: ", by_topology.failure);
    for (int j = 0; j < body.size(); ++j) {
      if (body.core(j)) {
        out.unplaced.push_back(body.joint_name(j));
      } else {
        out.map.ignored.push_back(body.joint_name(j));
      }
    }
    return out;
  }
  const bool names_lead = by_names.ok();
  const Trunk& t = names_lead ? by_names : by_topology;
  const bool trunk_agrees = by_names.SameAs(by_topology);
  if (!by_names.ok()) out.notes.push_back(absl::StrCat("names do not give the body plan (", by_names.failure, ")"));
  if (by_names.ok() && !by_topology.ok()) out.notes.push_back(absl::StrCat("hierarchy alone: ", by_topology.failure));
  if (by_names.ok() && by_topology.ok() && !trunk_agrees) {
    out.notes.push_back("the hierarchy alone would split the body differently; names decided");
  }

  std::array<Chain, kNumSlots> slots;
  std::array<SlotSource, kNumSlots> source;
  source.fill(SlotSource::kEmpty);
  const SlotSource trunk_source =
      trunk_agrees ? SlotSource::kNameAndTopology : (names_lead ? SlotSource::kName : SlotSource::kTopology);

  // Pelvis: the root down to where the spine leaves, then to where the legs do.
  Chain pelvis = body.PathDown(0, t.top);
  if (t.hub != t.top) {
    const Chain rest = body.PathDown(t.top, t.hub);
    pelvis.insert(pelvis.end(), rest.begin() + 1, rest.end());
  }
  slots[kPelvisSlot] = pelvis;
  // Spine: the chest joint alone in `chest`; the joints below it split over
  // lower_back and spine, lower_back taking the odd one.
  const Chain spine = body.PathDown(t.spine_start, t.chest);
  slots[Slot("chest")] = {t.chest};
  const std::vector<Chain> lower = Distribute(Range(spine, 0, static_cast<int>(spine.size()) - 1), 2);
  slots[Slot("lower_back")] = lower[0];
  slots[Slot("spine")] = lower[1];
  for (absl::string_view s : {"pelvis", "lower_back", "spine", "chest"}) source[Slot(s)] = trunk_source;

  // Neck and head.
  const Chain neck_path = body.MainPath(t.neck);
  int head_by_names = names_lead ? FirstWith(body, neck_path, Role::kHead) : -1;
  int head_by_topology = static_cast<int>(neck_path.size()) - 1;
  for (size_t i = 0; i < neck_path.size(); ++i) {
    if (body.CoreChildren(neck_path[i]).size() >= 2) {
      head_by_topology = static_cast<int>(i);
      break;
    }
  }
  const int head = head_by_names >= 0 ? head_by_names : head_by_topology;
  const std::vector<Chain> necks = Distribute(Range(neck_path, 0, head), 2);
  slots[Slot("neck")] = necks[0];
  slots[Slot("upper_neck")] = necks[1];
  slots[Slot("head")] = {neck_path[head]};
  const SlotSource head_source = head_by_names < 0 ? SlotSource::kTopology
                                 : (head_by_names == head_by_topology && trunk_agrees) ? SlotSource::kNameAndTopology
                                                                                       : SlotSource::kName;
  for (absl::string_view s : {"neck", "upper_neck", "head"}) source[Slot(s)] = head_source;

  // Limbs, both ways.
  const Limbs4 named_limbs = PlaceLimbs(body, t, true);
  const Limbs4 topo_limbs = PlaceLimbs(body, t, false);

  // Sides: from names when both limbs of a pair carry opposite side words;
  // from the rest pose otherwise, and checked against it always.
  const Eigen::Vector3d up_raw = body.rest(t.chest) - body.rest(t.hub);
  const Eigen::Vector3d up = up_raw.norm() > 1e-12 ? Eigen::Vector3d(up_raw.normalized()) : Eigen::Vector3d::UnitY();
  const Limbs4& leg_source = names_lead && named_limbs.legs_ok[0] && named_limbs.legs_ok[1] ? named_limbs : topo_limbs;
  std::optional<Eigen::Vector3d> forward = Facing(body, up, leg_source);
  if (!forward) {
    Eigen::Vector3d z = Eigen::Vector3d::UnitZ() - Eigen::Vector3d::UnitZ().dot(up) * up;
    forward = z.norm() > 1e-6 ? Eigen::Vector3d(z.normalized()) : Eigen::Vector3d::UnitX();
  }
  const Eigen::Vector3d left = up.cross(*forward);
  const bool facing_known = Facing(body, up, leg_source).has_value();
  auto side_order = [&](int center, std::array<int, 2> pair, const char* what, bool* agree) -> std::array<int, 2> {
    const int geo = GeometricSide(body, left, center, pair[0], pair[1]);
    const Side s0 = body.name(pair[0]).side;
    std::array<int, 2> order = {0, 1};  // order[side] = index into pair
    const bool names_tell = names_lead;  // TrunkFromNames orders pairs by side words
    if (names_tell) {
      (void)s0;
      *agree = geo == 1 && facing_known;
      if (geo == -1) {
        out.notes.push_back(absl::StrCat("the ", what, " named left lie on the right in the rest pose",
                                         facing_known ? "" : " (facing assumed +Z)", "; names decided"));
      }
      return order;
    }
    *agree = false;
    if (geo == 0) {
      out.notes.push_back(absl::StrCat("left and right ", what, " could not be told apart; guessed"));
    } else if (!facing_known) {
      out.notes.push_back(absl::StrCat("left and right ", what, " from the rest pose, facing assumed +Z"));
    }
    if (geo == -1) order = {1, 0};
    return order;
  };
  bool legs_sided = false, arms_sided = false;
  const std::array<int, 2> leg_order = side_order(t.hub, t.legs, "legs", &legs_sided);
  const std::array<int, 2> arm_order = side_order(t.chest, t.arms, "arms", &arms_sided);
  if (names_lead && !facing_known) {
    // The names decide and agree with the +Z convention; the geometry only half-confirms.
    legs_sided = legs_sided || GeometricSide(body, left, t.hub, t.legs[0], t.legs[1]) == 1;
    arms_sided = arms_sided || GeometricSide(body, left, t.chest, t.arms[0], t.arms[1]) == 1;
  }

  auto place = [&](absl::string_view slot, const Chain* named, const Chain& topo, bool sided) {
    const int s = Slot(slot);
    if (named != nullptr && !(named->empty() && !topo.empty())) {
      slots[s] = *named;
      source[s] = (*named == topo && sided && trunk_agrees) ? SlotSource::kNameAndTopology : SlotSource::kName;
    } else {
      slots[s] = topo;
      source[s] = SlotSource::kTopology;
    }
  };
  for (int side = 0; side < 2; ++side) {
    const int li = leg_order[side], ai = arm_order[side];
    for (int k = 0; k < 4; ++k) {
      place(kLegSlots[side][k], named_limbs.legs_ok[li] ? &named_limbs.legs[li][k] : nullptr,
            topo_limbs.legs[li][k], legs_sided);
      place(kArmSlots[side][k], named_limbs.arms_ok[ai] ? &named_limbs.arms[ai][k] : nullptr,
            topo_limbs.arms[ai][k], arms_sided);
    }
    // The hands follow whichever wrist was chosen.
    const bool named_hand = named_limbs.arms_ok[ai] && named_limbs.hands_ok[ai];
    std::array<Chain, 2> topo_hand;
    const Chain& wrist = slots[Slot(kArmSlots[side][3])];
    if (!wrist.empty()) HandByTopology(body, wrist[0], &topo_hand);
    for (int k = 0; k < 2; ++k) {
      place(kHandSlots[side][k], named_hand ? &named_limbs.hands[ai][k] : nullptr, topo_hand[k], arms_sided);
    }
  }

  std::vector<int> slot_of(body.size(), -1);
  for (int s = 0; s < kNumSlots; ++s) {
    if (slots[s].empty()) source[s] = SlotSource::kEmpty;
    for (int j : slots[s]) {
      slot_of[j] = s;
      out.map.slots[s].push_back(body.joint_name(j));
    }
  }
  out.sources = source;
  Finish(body, slot_of, &out);

  bool any_topology = false, any_name_only = false;
  for (SlotSource s : source) {
    any_topology = any_topology || s == SlotSource::kTopology;
    any_name_only = any_name_only || s == SlotSource::kName;
  }
  out.confidence = any_topology    ? InferConfidence::kGuess
                   : any_name_only ? InferConfidence::kLikely
                                   : InferConfidence::kCertain;
  if (!out.unplaced.empty()) {
    out.failure = by_names.ok() ? "some joints hang from the body where no slot takes them"
                                : absl::StrCat("names: ", by_names.failure,
                                               "; the hierarchy leaves joints where no slot takes them");
  }
  return out;
}

InferredRig ApplyOverride(InferredRig inferred, const RigMap& override_map) {
  absl::flat_hash_set<std::string> named(override_map.ignored.begin(), override_map.ignored.end());
  for (const auto& chain : override_map.slots) named.insert(chain.begin(), chain.end());
  auto drop_named = [&](std::vector<std::string>* list) {
    std::erase_if(*list, [&](const std::string& j) { return named.contains(j); });
  };
  for (int s = 0; s < kNumSlots; ++s) {
    drop_named(&inferred.map.slots[s]);
    if (!override_map.slots[s].empty()) {
      // The joints inference put here make way: ignored.
      inferred.map.ignored.insert(inferred.map.ignored.end(), inferred.map.slots[s].begin(),
                                  inferred.map.slots[s].end());
      inferred.map.slots[s] = override_map.slots[s];
      inferred.sources[s] = SlotSource::kOverride;
    }
  }
  drop_named(&inferred.map.ignored);
  inferred.map.ignored.insert(inferred.map.ignored.end(), override_map.ignored.begin(), override_map.ignored.end());
  drop_named(&inferred.unplaced);
  if (inferred.unplaced.empty()) inferred.failure.clear();
  inferred.map.name = absl::StrCat(inferred.map.name, "+", override_map.name);
  return inferred;
}

std::string FormatInferredRig(const InferredRig& inferred) {
  std::string out = "motionsearch-rig-map 1\n";
  absl::StrAppend(&out, "# Inferred from the skeleton (docs/rig-map.md); naming convention: ", inferred.convention,
                  "; confidence: ", ConfidenceName(inferred.confidence), ".\n");
  for (const std::string& note : inferred.notes) absl::StrAppend(&out, "# note: ", note, "\n");
  if (!inferred.unplaced.empty()) {
    absl::StrAppend(&out, "# not placed (give them a slot or 'ignore'): ", absl::StrJoin(inferred.unplaced, " "),
                    "\n");
  }
  absl::StrAppend(&out, "name ", inferred.map.name, "\n");
  for (int s = 0; s < kNumSlots; ++s) {
    if (inferred.map.slots[s].empty()) {
      absl::StrAppend(&out, "# ", SlotName(s), ": no joint\n");
      continue;
    }
    absl::StrAppend(&out, SlotName(s), " ", absl::StrJoin(inferred.map.slots[s], " "), "  # ",
                    SlotSourceName(inferred.sources[s]), "\n");
  }
  for (size_t i = 0; i < inferred.map.ignored.size(); i += 8) {
    const auto begin = inferred.map.ignored.begin() + i;
    const auto end = inferred.map.ignored.begin() + std::min(i + 8, inferred.map.ignored.size());
    absl::StrAppend(&out, "ignore ", absl::StrJoin(begin, end, " "), "\n");
  }
  return out;
}

absl::StatusOr<RigChoice> ChooseRigFor(const Skeleton& skeleton, const std::vector<RigMap>& user_maps) {
  auto names_a_joint = [&](const RigMap& map) {
    for (const auto& chain : map.slots) {
      for (const std::string& j : chain) {
        if (skeleton.FindJoint(j) >= 0) return true;
      }
    }
    for (const std::string& j : map.ignored) {
      if (skeleton.FindJoint(j) >= 0) return true;
    }
    return false;
  };
  std::vector<std::string> reasons;
  bool complete_map_touched = false;
  for (const RigMap& map : user_maps) {
    if (map.partial) continue;
    absl::StatusOr<ResolvedRig> rig = ResolveRig(map, skeleton);
    if (rig.ok()) return RigChoice{*std::move(rig), false, {}};
    reasons.push_back(std::string(rig.status().message()));
    complete_map_touched = complete_map_touched || names_a_joint(map);
  }
  absl::StatusOr<const RigMap*> built_in = BuiltInRigMapFor(skeleton);
  if (built_in.ok()) {
    // HumanIK and Mixamo share CMU's root and thigh names: a built-in map
    // that does not fit leaves the skeleton to inference.
    absl::StatusOr<ResolvedRig> rig = ResolveRig(**built_in, skeleton);
    if (rig.ok()) return RigChoice{*std::move(rig), false, {}};
    reasons.push_back(std::string(rig.status().message()));
  }
  if (complete_map_touched) {
    // A complete map meant for this rig that does not fit is the user's to
    // fix: inferring silently instead would hide the mistake.
    return absl::InvalidArgumentError(absl::StrJoin(reasons, "; "));
  }
  InferredRig inferred = InferRigMap(skeleton);
  for (const RigMap& map : user_maps) {
    if (map.partial && names_a_joint(map)) {
      inferred = ApplyOverride(std::move(inferred), map);
      break;
    }
  }
  if (!inferred.unplaced.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "cannot infer a rig map for this skeleton (root joint '", skeleton.joint(0).name, "'): ", inferred.failure,
        "; joints not placed: ", absl::StrJoin(inferred.unplaced, ", "),
        ". Place them in a rig map file with the line 'partial' (slots it gives win, inference places the rest; "
        "`motionsearch inspect FILE` prints the inferred map to start from; docs/rig-map.md) and pass it with "
        "--rig-map"));
  }
  absl::StatusOr<ResolvedRig> rig = ResolveRig(inferred.map, skeleton);
  if (!rig.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("the inferred rig map does not fit: ", rig.status().message(),
                     "; correct it with a partial rig map file (docs/rig-map.md) passed with --rig-map"));
  }
  return RigChoice{*std::move(rig), true, std::move(inferred)};
}

absl::StatusOr<ResolvedRig> ResolveRigFor(const Skeleton& skeleton, const std::vector<RigMap>& user_maps) {
  absl::StatusOr<RigChoice> choice = ChooseRigFor(skeleton, user_maps);
  if (!choice.ok()) return choice.status();
  return std::move(choice->rig);
}

}  // namespace motionsearch
