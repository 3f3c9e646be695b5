// Every motion in the real CMU data set loads, agrees with manifest.tsv, and
// gives sane forward kinematics. Skips when the data is absent.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "common/import/import.h"
#include "common/motion/motion.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace motionsearch {
namespace {

struct ManifestRow {
  std::string file;  // relative to the data folder
  int frames = 0;
  int fps = 0;
};

// Reads the file, frames and fps columns, found by their header names.
std::vector<ManifestRow> ReadManifest(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::vector<ManifestRow> rows;
  if (!std::getline(in, line)) {
    ADD_FAILURE() << "cannot read " << path;
    return rows;
  }
  const std::vector<std::string> header = absl::StrSplit(line, '\t');
  const auto column = [&](const std::string& name) {
    const int i = static_cast<int>(std::find(header.begin(), header.end(), name) - header.begin());
    EXPECT_LT(i, static_cast<int>(header.size())) << "no column " << name << " in " << path;
    return i;
  };
  const int file_col = column("file"), frames_col = column("frames"), fps_col = column("fps");
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    const std::vector<std::string> cells = absl::StrSplit(line, '\t');
    ManifestRow row;
    if (cells.size() != header.size() || !absl::SimpleAtoi(cells[frames_col], &row.frames) ||
        !absl::SimpleAtoi(cells[fps_col], &row.fps)) {
      ADD_FAILURE() << "bad manifest row: " << line;
      continue;
    }
    row.file = cells[file_col];
    rows.push_back(row);
  }
  return rows;
}

// FK at a few frames: every position finite, and each bone as long as its
// offset (the rotations are proper: FK must not stretch bones).
void ExpectSaneForwardKinematics(const Motion& m) {
  std::vector<Eigen::Vector3d> positions;
  std::vector<Eigen::Quaterniond> orientations;
  for (int frame : {0, m.num_frames / 2, m.num_frames - 1}) {
    ForwardKinematics(m, frame, &positions, &orientations);
    for (int j = 0; j < m.skeleton.num_joints(); ++j) {
      ASSERT_TRUE(positions[j].allFinite()) << m.id << " frame " << frame << " joint " << m.skeleton.joint(j).name;
      const int parent = m.skeleton.joint(j).parent;
      if (parent < 0) continue;
      const double bone = (positions[j] - positions[parent]).norm();
      ASSERT_NEAR(bone, m.translation(frame, j).norm(), 1e-9) << m.id << " joint " << m.skeleton.joint(j).name;
    }
  }
}

TEST(CmuDataTest, EveryManifestRowLoadsWithItsFramesAndFps) {
  MS_CMU_DATA_OR_SKIP(data);
  const std::vector<ManifestRow> rows = ReadManifest(data + "/manifest.tsv");
  EXPECT_EQ(rows.size(), 305u);  // docs/import.md: 291 CMU31 + 14 iClone takes
  int64_t total_frames = 0;
  for (const ManifestRow& row : rows) {
    SCOPED_TRACE(row.file);
    absl::StatusOr<Motion> m = LoadMotion(data + "/" + row.file);
    ASSERT_TRUE(m.ok()) << m.status();
    EXPECT_EQ(m->num_frames, row.frames);
    EXPECT_EQ(std::lround(m->fps), row.fps);
    EXPECT_EQ(m->rotations.size(), static_cast<size_t>(m->num_frames) * m->skeleton.num_joints());
    // Two skeletons (docs/import.md): CMU31 with 96 channels, the iClone rig with 100 joints and 303.
    const bool iclone = row.file.rfind("iclone_cc/", 0) == 0;
    EXPECT_EQ(m->skeleton.num_joints(), iclone ? 100 : 31);
    EXPECT_EQ(m->skeleton.num_channels(), iclone ? 303 : 96);
    ExpectSaneForwardKinematics(*m);
    total_frames += m->num_frames;
  }
  EXPECT_EQ(total_frames, 280094);
}

TEST(CmuDataTest, FindMotionFilesSeesEveryBvhInTheManifest) {
  MS_CMU_DATA_OR_SKIP(data);
  absl::StatusOr<std::vector<std::string>> files = FindMotionFiles({data});
  ASSERT_TRUE(files.ok()) << files.status();
  int bvh = 0;
  for (const std::string& f : *files) bvh += f.size() > 4 && f.compare(f.size() - 4, 4, ".bvh") == 0;
  EXPECT_EQ(bvh, 305);
}

TEST(CmuDataTest, CmuRootIsAbsoluteAndIcloneRootAddsToItsOffset) {
  MS_CMU_DATA_OR_SKIP(data);
  absl::StatusOr<Motion> cmu = LoadMotion(data + "/01_01.bvh");
  ASSERT_TRUE(cmu.ok()) << cmu.status();
  // CMU: root OFFSET 0, the position channels are absolute; hips about 17 units up.
  EXPECT_EQ(cmu->skeleton.joint(0).offset, Eigen::Vector3d::Zero());
  EXPECT_NEAR(cmu->translation(0, 0).y(), 17.8693, 1e-12);
  absl::StatusOr<Motion> iclone = LoadMotion(data + "/iclone_cc/06_01.bvh");
  ASSERT_TRUE(iclone.ok()) << iclone.status();
  // iClone: root OFFSET y = 105.214226 cm plus a small Yposition channel (0.243256 in frame 0).
  EXPECT_NEAR(iclone->translation(0, 0).y(), 105.214226 + 0.243256, 1e-9);
}

}  // namespace
}  // namespace motionsearch
