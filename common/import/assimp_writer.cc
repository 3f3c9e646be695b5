#include "common/import/assimp_writer.h"

#include <assimp/Exporter.hpp>
#include <assimp/scene.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "absl/container/flat_hash_set.h"
#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace motionsearch {
namespace {

const char* FormatId(AssimpExportFormat format) {
  switch (format) {
    case AssimpExportFormat::kFbxAscii:
      return "fbxa";
    case AssimpExportFormat::kFbxBinary:
      return "fbx";
    case AssimpExportFormat::kGlb:
      return "glb2";
    case AssimpExportFormat::kGltf:
      return "gltf2";
  }
  return "fbxa";
}

aiMatrix4x4 Translation(const Eigen::Vector3d& t) {
  aiMatrix4x4 m;
  aiMatrix4x4::Translation(aiVector3D(static_cast<ai_real>(t.x()), static_cast<ai_real>(t.y()),
                                      static_cast<ai_real>(t.z())),
                           m);
  return m;
}

aiNode* NewNode(const std::string& name, const Eigen::Vector3d& translation, int children) {
  auto* node = new aiNode(name);
  node->mTransformation = Translation(translation);
  node->mNumChildren = 0;
  if (children > 0) node->mChildren = new aiNode*[children];
  return node;
}

void AddChild(aiNode* parent, aiNode* child) {
  child->mParent = parent;
  parent->mChildren[parent->mNumChildren++] = child;
}

}  // namespace

absl::Status WriteAssimpFile(const Motion& motion, const std::string& path, AssimpExportFormat format) {
  const Skeleton& sk = motion.skeleton;
  const int nj = sk.num_joints();
  const int nf = motion.num_frames;
  if (nj == 0 || nf < 2 || motion.fps <= 0) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": expected a motion of two or more frames to write"));
  }
  // The numbers as they are, for glTF too (read back as metres: x100):
  // assimp 5.2's glTF exporter drops a node's transform when it is within
  // 0.01 of identity (aiMatrix4x4::IsIdentity), which centimetres turned to
  // metres would make of every bone shorter than a centimetre.
  const double unit = 1.0;

  std::vector<int> child_count(nj, 0);
  for (int j = 1; j < nj; ++j) ++child_count[sk.joint(j).parent];
  absl::flat_hash_set<std::string> names;
  for (const Joint& joint : sk.joints()) names.insert(joint.name);

  auto scene = std::make_unique<aiScene>();
  scene->mRootNode = NewNode("Scene", Eigen::Vector3d::Zero(), 1);
  std::vector<aiNode*> nodes(nj);
  for (int j = 0; j < nj; ++j) {
    const Joint& joint = sk.joint(j);
    nodes[j] = NewNode(joint.name, unit * joint.offset, child_count[j] + (joint.end_site ? 1 : 0));
    AddChild(j == 0 ? scene->mRootNode : nodes[joint.parent], nodes[j]);
    if (joint.end_site) {
      std::string end_name = joint.name + "_End";
      while (names.contains(end_name)) end_name += "_";
      names.insert(end_name);
      AddChild(nodes[j], NewNode(end_name, unit * *joint.end_site, 0));
    }
  }

  // Times in seconds, ticks per second 1: assimp 5.2's FBX exporter writes a
  // key's mTime as seconds whatever mTicksPerSecond says.
  auto* anim = new aiAnimation();
  anim->mName = aiString(motion.id);
  anim->mTicksPerSecond = 1.0;
  // Its FBX exporter also writes the stack's end (LocalStop) as whole
  // seconds, cut down, and its reader drops the keys after that end: a
  // second more keeps them all.
  anim->mDuration = std::ceil((nf - 1) / motion.fps) + 1;
  anim->mNumChannels = nj;
  anim->mChannels = new aiNodeAnim*[nj];
  for (int j = 0; j < nj; ++j) {
    auto* ch = new aiNodeAnim();
    ch->mNodeName = aiString(sk.joint(j).name);
    ch->mNumRotationKeys = nf;
    ch->mRotationKeys = new aiQuatKey[nf];
    ch->mNumPositionKeys = nf;
    ch->mPositionKeys = new aiVectorKey[nf];
    ch->mNumScalingKeys = 1;
    ch->mScalingKeys = new aiVectorKey[1];
    ch->mScalingKeys[0] = aiVectorKey(0.0, aiVector3D(1, 1, 1));
    for (int f = 0; f < nf; ++f) {
      const double t = f / motion.fps;
      const Eigen::Quaterniond& q = motion.rotation(f, j);
      const Eigen::Vector3d p = unit * motion.translation(f, j);
      ch->mRotationKeys[f] = aiQuatKey(t, aiQuaternion(static_cast<ai_real>(q.w()), static_cast<ai_real>(q.x()),
                                                       static_cast<ai_real>(q.y()), static_cast<ai_real>(q.z())));
      ch->mPositionKeys[f] = aiVectorKey(t, aiVector3D(static_cast<ai_real>(p.x()), static_cast<ai_real>(p.y()),
                                                       static_cast<ai_real>(p.z())));
    }
    anim->mChannels[j] = ch;
  }
  scene->mNumAnimations = 1;
  scene->mAnimations = new aiAnimation*[1];
  scene->mAnimations[0] = anim;

  Assimp::Exporter exporter;
  if (exporter.Export(scene.get(), FormatId(format), path) != aiReturn_SUCCESS) {
    return absl::InternalError(absl::StrCat(path, ": assimp could not write ", FormatId(format), ": ",
                                            exporter.GetErrorString()));
  }
  return absl::OkStatus();
}

}  // namespace motionsearch
