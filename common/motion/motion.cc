#include "common/motion/motion.h"

#include "absl/container/flat_hash_set.h"
#include "absl/strings/str_cat.h"

namespace motionsearch {

absl::string_view ChannelName(Channel c) {
  switch (c) {
    case Channel::kXposition: return "Xposition";
    case Channel::kYposition: return "Yposition";
    case Channel::kZposition: return "Zposition";
    case Channel::kXrotation: return "Xrotation";
    case Channel::kYrotation: return "Yrotation";
    case Channel::kZrotation: return "Zrotation";
  }
  return "?";
}

bool IsRotation(Channel c) { return c >= Channel::kXrotation; }

int ChannelAxis(Channel c) { return static_cast<int>(c) % 3; }

absl::StatusOr<Skeleton> Skeleton::Create(std::vector<Joint> joints) {
  if (joints.empty()) return absl::InvalidArgumentError("skeleton has no joints");
  if (joints[0].parent != -1) return absl::InvalidArgumentError("joint 0 must be the root");
  absl::flat_hash_set<std::string> names;
  for (int i = 0; i < static_cast<int>(joints.size()); ++i) {
    const Joint& j = joints[i];
    if (j.name.empty()) return absl::InvalidArgumentError(absl::StrCat("joint ", i, " has no name"));
    if (!names.insert(j.name).second) {
      return absl::InvalidArgumentError(absl::StrCat("duplicate joint name '", j.name, "'"));
    }
    if (i > 0 && (j.parent < 0 || j.parent >= i)) {
      return absl::InvalidArgumentError(
          absl::StrCat("joint '", j.name, "' must come after its parent (parent index ", j.parent, ")"));
    }
  }
  Skeleton s;
  s.joints_ = std::move(joints);
  return s;
}

int Skeleton::FindJoint(absl::string_view name) const {
  for (int i = 0; i < num_joints(); ++i) {
    if (joints_[i].name == name) return i;
  }
  return -1;
}

int Skeleton::num_channels() const {
  int n = 0;
  for (const Joint& j : joints_) n += static_cast<int>(j.channels.size());
  return n;
}

Motion MakeRestMotion(Skeleton skeleton, int num_frames, double fps) {
  Motion m;
  m.fps = fps;
  m.num_frames = num_frames;
  const int nj = skeleton.num_joints();
  m.rotations.assign(static_cast<size_t>(num_frames) * nj, Eigen::Quaterniond::Identity());
  m.translations.resize(static_cast<size_t>(num_frames) * nj);
  for (int f = 0; f < num_frames; ++f) {
    for (int j = 0; j < nj; ++j) m.translations[static_cast<size_t>(f) * nj + j] = skeleton.joint(j).offset;
  }
  m.skeleton = std::move(skeleton);
  return m;
}

std::vector<Eigen::Vector3d> RestPositions(const Skeleton& skeleton) {
  std::vector<Eigen::Vector3d> pos(skeleton.num_joints(), Eigen::Vector3d::Zero());
  for (int j = 1; j < skeleton.num_joints(); ++j) pos[j] = pos[skeleton.joint(j).parent] + skeleton.joint(j).offset;
  return pos;
}

void ForwardKinematics(const Motion& motion, int frame, std::vector<Eigen::Vector3d>* positions,
                       std::vector<Eigen::Quaterniond>* orientations) {
  const int nj = motion.skeleton.num_joints();
  positions->resize(nj);
  orientations->resize(nj);
  for (int j = 0; j < nj; ++j) {
    const int p = motion.skeleton.joint(j).parent;
    const Eigen::Quaterniond& q = motion.rotation(frame, j);
    const Eigen::Vector3d& t = motion.translation(frame, j);
    if (p < 0) {
      (*positions)[j] = t;
      (*orientations)[j] = q;
    } else {
      (*positions)[j] = (*positions)[p] + (*orientations)[p] * t;
      (*orientations)[j] = (*orientations)[p] * q;
    }
  }
}

Motion SliceFrames(const Motion& motion, int begin, int end) {
  Motion out;
  out.id = motion.id;
  out.source_path = motion.source_path;
  out.format = motion.format;
  out.skeleton = motion.skeleton;
  out.fps = motion.fps;
  out.num_frames = end - begin;
  const size_t nj = motion.skeleton.num_joints();
  out.rotations.assign(motion.rotations.begin() + begin * nj, motion.rotations.begin() + end * nj);
  out.translations.assign(motion.translations.begin() + begin * nj, motion.translations.begin() + end * nj);
  return out;
}

}  // namespace motionsearch
