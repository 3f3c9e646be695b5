// `motionsearch export` end to end (docs/export.md): an index of real takes
// (BVH and ASF/AMC) built here, ranges exported by the command, and the files
// read back compared with SliceFrames of the original; bad inputs give clear
// errors. Skips when the CMU data is absent.
#include <sys/wait.h>

#include <cstdio>
#include <tuple>
#include <filesystem>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/body/mirror.h"
#include "common/body/rig_map.h"
#include "common/import/bvh_reader.h"
#include "common/import/import.h"
#include "common/index/index_builder.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace motionsearch {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

struct CommandResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr
};

// Runs the motionsearch binary with `args` (each quoted for the shell).
CommandResult RunExport(const std::vector<std::string>& args) {
  std::string command = absl::StrCat("'", MS_MOTIONSEARCH_BINARY, "' export");
  for (const std::string& a : args) absl::StrAppend(&command, " '", a, "'");
  absl::StrAppend(&command, " 2>&1");
  CommandResult r;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return r;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof(buf), pipe)) > 0) r.output.append(buf, n);
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

// The largest difference of any joint's world position over all frames.
double WorstPositionError(const Motion& a, const Motion& b) {
  double worst = 0;
  std::vector<Eigen::Vector3d> pa, pb;
  std::vector<Eigen::Quaterniond> qa, qb;
  for (int f = 0; f < a.num_frames; ++f) {
    ForwardKinematics(a, f, &pa, &qa);
    ForwardKinematics(b, f, &pb, &qb);
    for (size_t j = 0; j < pa.size(); ++j) worst = std::max(worst, (pa[j] - pb[j]).norm());
  }
  return worst;
}

class ExportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::optional<std::string> data = testing::CmuDataDir();
    if (!data) GTEST_SKIP() << "CMU data not found: set MS_CMU_DATA or place it at ../shared/data/cmu; skipping";
    // Copies, so that one can go missing or change without touching the data.
    fs::create_directories(dir_.File("takes"));
    for (const char* name : {"16_15.bvh", "02_01.bvh", "asfamc_samples/35_01.amc", "asf/35.asf"}) {
      fs::copy_file(fs::path(*data) / name, fs::path(dir_.File("takes")) / fs::path(name).filename());
    }
    IndexBuildOptions options;
    options.threads = 2;
    absl::StatusOr<IndexBuildReport> report =
        BuildIndex({Take("16_15.bvh"), Take("02_01.bvh"), Take("35_01.amc")}, dir_.File("index"), options);
    ASSERT_TRUE(report.ok()) << report.status();
  }
  std::string Take(const std::string& name) const { return dir_.File("takes/" + name); }
  std::string Index() const { return dir_.File("index"); }

  testing::TempDir dir_;
};

TEST_F(ExportTest, RangesReadBackAsTheOriginalsFrames) {
  for (const auto& [id, frames, begin, end] : std::vector<std::tuple<std::string, std::string, int, int>>{
           {"16_15", "100:220", 100, 220}, {"02_01", ":50", 0, 50}, {"35_01", "30:90", 30, 90}}) {
    const std::string out = dir_.File(id + ".bvh");
    const CommandResult r = RunExport({"--index", Index(), "--motion", id, "--frames", frames, "--out", out});
    ASSERT_EQ(r.exit_code, 0) << r.output;
    EXPECT_THAT(r.output, HasSubstr(absl::StrCat("frames ", begin, ":", end)));
    absl::StatusOr<Motion> original = LoadMotion(Take(id == "35_01" ? "35_01.amc" : id + ".bvh"));
    ASSERT_TRUE(original.ok()) << original.status();
    const Motion want = SliceFrames(*original, begin, end);
    absl::StatusOr<Motion> got = ReadBvhFile(out);
    ASSERT_TRUE(got.ok()) << got.status();
    ASSERT_EQ(got->num_frames, end - begin) << id;
    EXPECT_DOUBLE_EQ(got->fps, original->fps) << id;
    ASSERT_EQ(got->skeleton.num_joints(), want.skeleton.num_joints()) << id;
    for (int j = 0; j < want.skeleton.num_joints(); ++j) {
      EXPECT_EQ(got->skeleton.joint(j).name, want.skeleton.joint(j).name) << id;
    }
    // BVH text keeps 5 decimals: of degrees and of the file's length unit.
    EXPECT_LT(WorstPositionError(*got, want), 1e-3) << id;
  }
  // The whole take without --frames.
  const CommandResult all = RunExport({"--index", Index(), "--motion", "02_01", "--out", dir_.File("all.bvh")});
  ASSERT_EQ(all.exit_code, 0) << all.output;
  absl::StatusOr<Motion> original = LoadMotion(Take("02_01.bvh"));
  absl::StatusOr<Motion> got = ReadBvhFile(dir_.File("all.bvh"));
  ASSERT_TRUE(original.ok() && got.ok());
  EXPECT_EQ(got->num_frames, original->num_frames);
}

TEST_F(ExportTest, MirrorWritesTheRangeMirroredOnItsOwnRig) {
  const std::string out = dir_.File("16_15-mirrored.bvh");
  const CommandResult r =
      RunExport({"--index", Index(), "--motion", "16_15", "--frames", "100:220", "--mirror", "--out", out});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("frames 100:220 mirrored"));
  absl::StatusOr<Motion> original = LoadMotion(Take("16_15.bvh"));
  ASSERT_TRUE(original.ok()) << original.status();
  const Motion cut = SliceFrames(*original, 100, 220);
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(cut.skeleton, {});
  ASSERT_TRUE(rig.ok()) << rig.status();
  absl::StatusOr<Motion> want = MirrorMotion(cut, *rig);
  ASSERT_TRUE(want.ok()) << want.status();
  absl::StatusOr<Motion> got = ReadBvhFile(out);
  ASSERT_TRUE(got.ok()) << got.status();
  ASSERT_EQ(got->num_frames, 120);
  EXPECT_LT(WorstPositionError(*got, *want), 1e-3);
  // And it is a mirror, not the range itself: the left foot now moves as the right one did.
  EXPECT_GT(WorstPositionError(*got, cut), 1.0);
  EXPECT_EQ(RunExport({"--index", Index(), "--motion", "16_15", "--rig-map", "x.rigmap", "--out", out}).exit_code, 2);
}

TEST_F(ExportTest, BadInputsGiveClearErrors) {
  const std::string out = dir_.File("x.bvh");
  struct Case {
    std::vector<std::string> args;
    int code;
    std::string message;
  };
  const std::vector<Case> cases = {
      {{"--index", Index(), "--motion", "99_99", "--out", out}, 1, "no motion '99_99' in the index"},
      {{"--index", Index(), "--motion", "16_15", "--frames", "400:9999", "--out", out}, 2, "are outside motion 16_15"},
      {{"--index", Index(), "--motion", "16_15", "--frames", "50:10", "--out", out}, 2, "--frames"},
      {{"--index", Index(), "--motion", "16_15", "--frames", "x", "--out", out}, 2, "--frames"},
      {{"--index", Index(), "--motion", "16_15"}, 2, "--out FILE.bvh is required"},
      {{"--motion", "16_15", "--out", out}, 2, "--index DIR is required"},
      {{"--index", Index(), "--motion", "16_15", "--out", out, "--bogus"}, 2, "bogus"},
      {{"--index", dir_.File("nowhere"), "--motion", "16_15", "--out", out}, 1, "nowhere"},
  };
  for (const Case& c : cases) {
    const CommandResult r = RunExport(c.args);
    EXPECT_EQ(r.exit_code, c.code) << r.output;
    EXPECT_THAT(r.output, HasSubstr(c.message));
    EXPECT_FALSE(fs::exists(out)) << r.output;
  }
  // The source changed since it was indexed: fewer frames.
  absl::StatusOr<Motion> take = LoadMotion(Take("16_15.bvh"));
  ASSERT_TRUE(take.ok());
  testing::WriteFileOrDie(Take("16_15.bvh"), testing::ReadFileForTest(Take("02_01.bvh")));
  CommandResult r = RunExport({"--index", Index(), "--motion", "16_15", "--out", out});
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr(absl::StrCat(Take("16_15.bvh"), " changed since it was indexed")));
  // The source is gone.
  fs::remove(Take("16_15.bvh"));
  r = RunExport({"--index", Index(), "--motion", "16_15", "--out", out});
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_THAT(r.output, HasSubstr(Take("16_15.bvh")));
  EXPECT_THAT(r.output, HasSubstr("as the index recorded it"));
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
}  // namespace motionsearch
