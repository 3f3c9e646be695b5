// The iClone takes of the real data index without a map file: the inferred
// map places every joint as rigs/iclone_cc.rigmap does, so the features are
// the same. The CMU takes keep their built-in maps. Skips when the data is absent.
#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include "common/body/rig_infer.h"
#include "common/import/import.h"
#include "common/library/params.h"
#include "common/library/segment_vectors.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace motionsearch {
namespace {

namespace fs = std::filesystem;

std::vector<std::string> Takes(const std::string& folder, const std::string& ext) {
  std::vector<std::string> files;
  for (const fs::directory_entry& e : fs::directory_iterator(folder)) {
    if (e.path().extension() == ext) files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  return files;
}

TEST(RigInferDataTest, IcloneTakesInferTheHandWrittenMap) {
  MS_CMU_DATA_OR_SKIP(data);
  const std::vector<std::string> files = Takes(data + "/iclone_cc", ".bvh");
  if (files.empty()) GTEST_SKIP() << "no iClone takes under " << data << "/iclone_cc; skipping";
  absl::StatusOr<RigMap> hand_written = ReadRigMapFile(std::string(MS_SOURCE_DIR) + "/rigs/iclone_cc.rigmap");
  ASSERT_TRUE(hand_written.ok()) << hand_written.status();
  for (const std::string& file : files) {
    SCOPED_TRACE(file);
    absl::StatusOr<Motion> motion = LoadMotion(file);
    ASSERT_TRUE(motion.ok()) << motion.status();
    absl::StatusOr<RigChoice> inferred = ChooseRigFor(motion->skeleton, {});
    ASSERT_TRUE(inferred.ok()) << inferred.status();
    EXPECT_TRUE(inferred->inferred);
    EXPECT_EQ(inferred->rig.map_name, "inferred(iclone)");
    EXPECT_EQ(inferred->inference.confidence, InferConfidence::kCertain) << FormatInferredRig(inferred->inference);
    absl::StatusOr<ResolvedRig> manual = ResolveRig(*hand_written, motion->skeleton);
    ASSERT_TRUE(manual.ok()) << manual.status();
    for (int s = 0; s < kNumSlots; ++s) EXPECT_EQ(inferred->rig.chains[s], manual->chains[s]) << SlotName(s);
    EXPECT_EQ(inferred->rig.joint_slot, manual->joint_slot);
    // The map file stays a complete override and is chosen over inference.
    absl::StatusOr<RigChoice> with_file = ChooseRigFor(motion->skeleton, {*hand_written});
    ASSERT_TRUE(with_file.ok()) << with_file.status();
    EXPECT_FALSE(with_file->inferred);
    EXPECT_EQ(with_file->rig.map_name, "iclone_cc");
    if (file == files.front()) {
      const IndexParams params;
      const FeatureMatrix a = CanonicalFeatures(*motion, inferred->rig, params);
      const FeatureMatrix b = CanonicalFeatures(*motion, with_file->rig, params);
      ASSERT_EQ(a.rows(), b.rows());
      EXPECT_TRUE(a == b) << "the inferred map's features differ from the map file's";
    }
  }
}

TEST(RigInferDataTest, CmuTakesKeepTheBuiltInMapAndInferenceAgrees) {
  MS_CMU_DATA_OR_SKIP(data);
  std::vector<std::string> files = Takes(data, ".bvh");
  for (const std::string& amc : Takes(data + "/asfamc_samples", ".amc")) files.push_back(amc);
  if (files.empty()) GTEST_SKIP() << "no CMU takes under " << data << "; skipping";
  // One BVH take, and the ASF/AMC samples.
  files.erase(files.begin() + 1, files.end() - std::min<size_t>(files.size() - 1, 2));
  for (const std::string& file : files) {
    SCOPED_TRACE(file);
    absl::StatusOr<Motion> motion = LoadMotion(file);
    ASSERT_TRUE(motion.ok()) << motion.status();
    absl::StatusOr<RigChoice> choice = ChooseRigFor(motion->skeleton, {});
    ASSERT_TRUE(choice.ok()) << choice.status();
    EXPECT_FALSE(choice->inferred);
    const std::string built_in = motion->format == "bvh" ? "cmu-bvh" : "cmu-asf";
    EXPECT_EQ(choice->rig.map_name, built_in);
    // Inference alone finds the same chains as the built-in map.
    const InferredRig inferred = InferRigMap(motion->skeleton);
    EXPECT_EQ(inferred.convention, built_in);
    absl::StatusOr<ResolvedRig> rig = ResolveRig(inferred.map, motion->skeleton);
    ASSERT_TRUE(rig.ok()) << rig.status() << "\n" << FormatInferredRig(inferred);
    for (int s = 0; s < kNumSlots; ++s) EXPECT_EQ(rig->chains[s], choice->rig.chains[s]) << SlotName(s);
    if (motion->format == "bvh") EXPECT_EQ(inferred.confidence, InferConfidence::kCertain) << FormatInferredRig(inferred);
  }
}

}  // namespace
}  // namespace motionsearch
