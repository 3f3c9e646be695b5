#include "common/import/asf_amc_reader.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/string_view.h"
#include "common/motion/rotation.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;

constexpr double kDeg = std::numbers::pi / 180.0;

// root ─┬─ hip ── thigh ── shin
//       └─ spine
// thigh's axis turns its dofs by 90° about Z; shin and spine are leaves.
constexpr absl::string_view kAsf = R"(# a tiny skeleton
:version 1.10
:name test
:units
  mass 1.0
  length 0.45
  angle deg
:documentation
  Free text: numbers 1 2 3, colons : and keywords begin end are ignored here.
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name hip
     direction 1 0 0
     length 2
     axis 0 0 0 XYZ
  end
  begin
     id 2
     name thigh
     direction 0 -1 0
     length 3
     axis 0 0 90 XYZ
    dof rx ry rz
    limits (-160.0 20.0)
           (-70.0 70.0)
           (-inf inf)
  end
  begin
     id 3
     name shin
     direction 0 -1 0
     length 4
     axis 0 0 0 XYZ
    dof rx
    limits (-10.0 170.0)
  end
  begin
     id 4
     name spine
     direction 0 1 0
     length 5
     axis 0 0 0 XYZ
    dof rz
  end
:hierarchy
  begin
    root hip spine
    hip thigh
    thigh shin
  end
)";

// Two frames; the second lists its bones in another order, which is allowed.
constexpr absl::string_view kAmc = R"(#!OML:ASF test.asf
:FULLY-SPECIFIED
:DEGREES
1
root 1 2 3 0 0 0
thigh 30 0 0
shin 45
spine 0
2
root 1 2 4 0 0 90
spine 10
shin 0
thigh 0 0 0
)";

// `text` with its first `from` replaced by `to`; fails the test if absent.
std::string Replace(absl::string_view text, absl::string_view from, absl::string_view to) {
  std::string s(text);
  const size_t at = s.find(from.data(), 0, from.size());
  if (at == std::string::npos) {
    ADD_FAILURE() << "fixture has no '" << from << "'";
    return s;
  }
  return s.replace(at, from.size(), to.data(), to.size());
}

// 1-based line of the first `needle` in `text`.
int LineOf(absl::string_view text, absl::string_view needle) {
  const size_t at = text.find(needle);
  EXPECT_NE(at, absl::string_view::npos) << needle;
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + at, '\n'));
}

absl::StatusOr<Motion> Parse(absl::string_view asf, absl::string_view amc, const ImportLimits& limits = {}) {
  return ParseAsfAmc(asf, "test.asf", amc, "dir/test.amc", kCmuAmcFps, limits);
}

// The error message of a parse that must fail.
std::string ErrorOf(absl::string_view asf, absl::string_view amc, const ImportLimits& limits = {}) {
  absl::StatusOr<Motion> m = Parse(asf, amc, limits);
  EXPECT_FALSE(m.ok());
  if (m.ok()) return "";
  EXPECT_EQ(m.status().code(), absl::StatusCode::kInvalidArgument);
  return std::string(m.status().message());
}

std::string At(absl::string_view file, int line) { return absl::StrCat(file, ":", line, ": "); }

void ExpectRotationNear(const Eigen::Quaterniond& actual, const Eigen::Quaterniond& expected) {
  EXPECT_LT(AngleBetween(actual, expected), 1e-12) << actual.coeffs().transpose() << " vs "
                                                   << expected.coeffs().transpose();
}

Eigen::Quaterniond Rot(int axis, double degrees) { return AxisRotation(axis, degrees * kDeg); }

// Round-trip exact text for a double.
std::string Exact(double v) { return absl::StrFormat("%.17g", v); }

// ---------------------------------------------------------------------------
// Well-formed input

TEST(AsfAmcReaderTest, BuildsSkeletonInDepthFirstHierarchyOrder) {
  absl::StatusOr<Motion> m = Parse(kAsf, kAmc);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->id, "test");
  EXPECT_EQ(m->source_path, "dir/test.amc");
  EXPECT_EQ(m->format, "asf/amc");
  EXPECT_EQ(m->fps, 120);
  EXPECT_EQ(m->num_frames, 2);

  const Skeleton& s = m->skeleton;
  ASSERT_EQ(s.num_joints(), 5);
  const char* names[] = {"root", "hip", "thigh", "shin", "spine"};
  const int parents[] = {-1, 0, 1, 2, 0};
  for (int j = 0; j < 5; ++j) {
    EXPECT_EQ(s.joint(j).name, names[j]);
    EXPECT_EQ(s.joint(j).parent, parents[j]) << names[j];
  }
  // A joint sits at its bone's start: offset = the parent bone's vector.
  EXPECT_EQ(s.joint(0).offset, Eigen::Vector3d::Zero());
  EXPECT_EQ(s.joint(1).offset, Eigen::Vector3d::Zero());  // the root position
  EXPECT_EQ(s.joint(2).offset, Eigen::Vector3d(2, 0, 0));
  EXPECT_EQ(s.joint(3).offset, Eigen::Vector3d(0, -3, 0));
  EXPECT_EQ(s.joint(4).offset, Eigen::Vector3d::Zero());
  // Leaf bones carry their own vector as the end site.
  EXPECT_FALSE(s.joint(0).end_site || s.joint(1).end_site || s.joint(2).end_site);
  EXPECT_EQ(s.joint(3).end_site, Eigen::Vector3d(0, -4, 0));
  EXPECT_EQ(s.joint(4).end_site, Eigen::Vector3d(0, 5, 0));
  // Channels: the root's order, then each bone's dofs in dof order.
  using C = Channel;
  EXPECT_EQ(s.joint(0).channels, (std::vector<C>{C::kXposition, C::kYposition, C::kZposition, C::kXrotation,
                                                 C::kYrotation, C::kZrotation}));
  EXPECT_TRUE(s.joint(1).channels.empty());
  EXPECT_EQ(s.joint(2).channels, (std::vector<C>{C::kXrotation, C::kYrotation, C::kZrotation}));
  EXPECT_EQ(s.joint(3).channels, (std::vector<C>{C::kXrotation}));
  EXPECT_EQ(s.joint(4).channels, (std::vector<C>{C::kZrotation}));
}

TEST(AsfAmcReaderTest, StoresRootPathAndRestTranslations) {
  absl::StatusOr<Motion> m = Parse(kAsf, kAmc);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->translation(0, 0), Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(m->translation(1, 0), Eigen::Vector3d(1, 2, 4));
  ExpectRotationNear(m->rotation(1, 0), Rot(2, 90));
  // Bones without translation dofs keep their offsets; a dofless bone does not turn.
  EXPECT_EQ(m->translation(1, 3), Eigen::Vector3d(0, -3, 0));
  ExpectRotationNear(m->rotation(0, 1), Eigen::Quaterniond::Identity());
  ExpectRotationNear(m->rotation(1, 4), Rot(2, 10));
}

TEST(AsfAmcReaderTest, LocalRotationIsAxisConjugatedDofRotation) {
  absl::StatusOr<Motion> m = Parse(kAsf, kAmc);
  ASSERT_TRUE(m.ok()) << m.status();
  // thigh: axis 0 0 90 XYZ, so C = Rz(90); rx = 30 gives L = C·Rx(30)·C⁻¹.
  const Eigen::Quaterniond c = Rot(2, 90);
  ExpectRotationNear(m->rotation(0, 2), c * Rot(0, 30) * c.conjugate());
  // Numerically: Rz(90) carries X onto Y, so this is 30° about +Y.
  ExpectRotationNear(m->rotation(0, 2), Rot(1, 30));
}

TEST(AsfAmcReaderTest, AxisAndDofsApplyInListedOrder) {
  // "XYZ" turns about X first: C = Rz·Ry·Rx, and "dof rx ry rz" gives M = Rz·Ry·Rx.
  const std::string asf = Replace(kAsf, "axis 0 0 90 XYZ", "axis 10 20 30 XYZ");
  const std::string amc = Replace(kAmc, "thigh 30 0 0", "thigh 40 50 60");
  absl::StatusOr<Motion> m = Parse(asf, amc);
  ASSERT_TRUE(m.ok()) << m.status();
  const Eigen::Quaterniond c = Rot(2, 30) * Rot(1, 20) * Rot(0, 10);
  const Eigen::Quaterniond dofs = Rot(2, 60) * Rot(1, 50) * Rot(0, 40);
  ExpectRotationNear(m->rotation(0, 2), c * dofs * c.conjugate());

  // Another listed order changes the product accordingly.
  const std::string zyx = Replace(Replace(asf, "axis 10 20 30 XYZ", "axis 10 20 30 ZYX"), "dof rx ry rz",
                                  "dof rz rx ry");
  m = Parse(zyx, amc);  // the values now mean rz=40 rx=50 ry=60
  ASSERT_TRUE(m.ok()) << m.status();
  const Eigen::Quaterniond c2 = Rot(0, 10) * Rot(1, 20) * Rot(2, 30);
  const Eigen::Quaterniond dofs2 = Rot(1, 60) * Rot(0, 50) * Rot(2, 40);
  ExpectRotationNear(m->rotation(0, 2), c2 * dofs2 * c2.conjugate());
}

TEST(AsfAmcReaderTest, RootValuesFollowItsOrder) {
  const std::string asf =
      Replace(Replace(kAsf, "order TX TY TZ RX RY RZ", "order RZ RX TY TX RY TZ"), "axis XYZ", "axis ZXY");
  const std::string amc = Replace(kAmc, "root 1 2 3 0 0 0", "root 30 20 5 6 10 7");
  absl::StatusOr<Motion> m = Parse(asf, amc);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->translation(0, 0), Eigen::Vector3d(6, 5, 7));
  // Applied in order rz, rx, ry; the root's C is the identity here.
  ExpectRotationNear(m->rotation(0, 0), Rot(1, 10) * Rot(0, 20) * Rot(2, 30));
  using C = Channel;
  EXPECT_EQ(m->skeleton.joint(0).channels, (std::vector<C>{C::kZrotation, C::kXrotation, C::kYposition,
                                                           C::kXposition, C::kYrotation, C::kZposition}));
}

TEST(AsfAmcReaderTest, RootOrientationConjugatesRootRotation) {
  const std::string asf = Replace(kAsf, "orientation 0 0 0", "orientation 0 90 0");
  const std::string amc = Replace(kAmc, "root 1 2 3 0 0 0", "root 1 2 3 30 0 0");
  absl::StatusOr<Motion> m = Parse(asf, amc);
  ASSERT_TRUE(m.ok()) << m.status();
  // C = Ry(90) carries X onto -Z.
  ExpectRotationNear(m->rotation(0, 0), Rot(2, -30));
  EXPECT_EQ(m->translation(0, 0), Eigen::Vector3d(1, 2, 3));  // world coordinates, not turned by C
}

TEST(AsfAmcReaderTest, RadiansFromAmcHeaderOrAsfUnits) {
  const std::string amc_rad = Replace(Replace(kAmc, ":DEGREES", ":RADIANS"), "thigh 30 0 0",
                                      absl::StrCat("thigh ", Exact(std::numbers::pi / 6), " 0 0"));
  absl::StatusOr<Motion> m = Parse(kAsf, amc_rad);
  ASSERT_TRUE(m.ok()) << m.status();
  ExpectRotationNear(m->rotation(0, 2), Rot(1, 30));
  // shin 45 is now 45 radians.
  ExpectRotationNear(m->rotation(0, 3), AxisRotation(0, 45));

  // Without a unit line the AMC uses the ASF's; the ASF's axis is then in radians too.
  const std::string asf_rad = Replace(Replace(kAsf, "angle deg", "angle rad"), "axis 0 0 90 XYZ",
                                      absl::StrCat("axis 0 0 ", Exact(std::numbers::pi / 2), " XYZ"));
  m = Parse(asf_rad, Replace(amc_rad, ":RADIANS\n", ""));
  ASSERT_TRUE(m.ok()) << m.status();
  ExpectRotationNear(m->rotation(0, 2), Rot(1, 30));

  // An explicit :DEGREES wins over the ASF's radians.
  m = Parse(Replace(kAsf, "angle deg", "angle rad"), kAmc);
  ASSERT_TRUE(m.ok()) << m.status();
  ExpectRotationNear(m->rotation(0, 3), Rot(0, 45));
}

TEST(AsfAmcReaderTest, BoneTranslationDofsMoveAlongTheBoneAxes) {
  const std::string asf = Replace(kAsf, "dof rx ry rz", "dof rx tx ty");
  const std::string amc = Replace(kAmc, "thigh 30 0 0", "thigh 0 1 0.5");
  absl::StatusOr<Motion> m = Parse(asf, amc);
  ASSERT_TRUE(m.ok()) << m.status();
  // offset (2, 0, 0) + C·(1, 0.5, 0) with C = Rz(90).
  EXPECT_LT((m->translation(0, 2) - Eigen::Vector3d(1.5, 1, 0)).norm(), 1e-12);
}

TEST(AsfAmcReaderTest, AcceptsCrlfTabsAndComments) {
  std::string asf, amc;
  for (char c : kAsf) {
    if (c == '\n') asf += '\r';
    asf += c == ' ' ? '\t' : c;
  }
  for (char c : kAmc) {
    if (c == '\n') amc += '\r';
    amc += c;
  }
  amc = Replace(amc, "shin 45", "shin 45   # trailing comment\r\n# a comment line\r\n\r\n");
  absl::StatusOr<Motion> m = Parse(asf, amc);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->num_frames, 2);
  ExpectRotationNear(m->rotation(0, 3), Rot(0, 45));
}

TEST(AsfAmcReaderTest, ReadsFiles) {
  testing::TempDir dir;
  testing::WriteFileOrDie(dir.File("07.asf"), std::string(kAsf));
  testing::WriteFileOrDie(dir.File("07_02.amc"), std::string(kAmc));
  absl::StatusOr<Motion> m = ReadAsfAmcFiles(dir.File("07.asf"), dir.File("07_02.amc"), 60);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->id, "07_02");
  EXPECT_EQ(m->source_path, dir.File("07_02.amc"));
  EXPECT_EQ(m->fps, 60);
  EXPECT_FALSE(ReadAsfAmcFiles(dir.File("missing.asf"), dir.File("07_02.amc")).ok());
}

// ---------------------------------------------------------------------------
// Bad input: one test per case, each checking where and what.

TEST(AsfAmcReaderTest, RejectsTruncatedAsf) {
  const std::string asf(kAsf.substr(0, kAsf.find("    dof rx\n")));  // inside shin's block
  const int last_line = static_cast<int>(std::count(asf.begin(), asf.end(), '\n'));
  EXPECT_THAT(ErrorOf(asf, kAmc), HasSubstr(At("test.asf", last_line) +
                                            absl::StrCat("expected 'end' closing the bone begun at line ",
                                                         LineOf(asf, "     id 3") - 1, ", found end of file")));
}

TEST(AsfAmcReaderTest, RejectsTruncatedAmc) {
  const std::string amc(kAmc.substr(0, kAmc.find("shin 0\n")));
  const std::string e = ErrorOf(kAsf, amc);
  EXPECT_THAT(e, HasSubstr(At("dir/test.amc", LineOf(amc, "spine 10"))));
  EXPECT_THAT(e, HasSubstr(absl::StrCat("frame 2 (line ", LineOf(amc, "2\n"),
                                        "): expected a line for bone 'thigh', found end of file")));
}

TEST(AsfAmcReaderTest, RejectsTruncatedValueLine) {
  const std::string amc(kAmc.substr(0, kAmc.find("0 0\n", kAmc.find("thigh 0"))));  // "thigh 0"
  EXPECT_THAT(ErrorOf(kAsf, amc), HasSubstr(At("dir/test.amc", LineOf(amc, "thigh 0")) +
                                            "frame 2: bone 'thigh' expected 3 values (rx ry rz), found 1"));
}

TEST(AsfAmcReaderTest, RejectsFrameMissingABone) {
  const std::string amc = Replace(kAmc, "shin 45\n", "");
  EXPECT_THAT(ErrorOf(kAsf, amc), HasSubstr(At("dir/test.amc", LineOf(amc, "2\n")) +
                                            "frame 1 (line 4): expected a line for bone 'shin', found the next "
                                            "frame number"));
}

TEST(AsfAmcReaderTest, RejectsFramesNotConsecutive) {
  const std::string amc = Replace(kAmc, "\n2\n", "\n3\n");
  EXPECT_THAT(ErrorOf(kAsf, amc),
              HasSubstr(At("dir/test.amc", LineOf(amc, "3\n")) + "expected frame number 2, found 3"));
}

TEST(AsfAmcReaderTest, RejectsFramesOutOfOrder) {
  const std::string amc = Replace(Replace(kAmc, "\n1\n", "\n2\n"), "\n2\nroot 1 2 4", "\n1\nroot 1 2 4");
  EXPECT_THAT(ErrorOf(kAsf, amc),
              HasSubstr(At("dir/test.amc", LineOf(amc, "1\nroot 1 2 4")) + "expected frame number 3, found 1"));
}

TEST(AsfAmcReaderTest, RejectsBoneTwiceInAFrame) {
  const std::string amc = Replace(kAmc, "spine 0\n", "spine 0\nshin 46\n");
  EXPECT_THAT(ErrorOf(kAsf, amc), HasSubstr(At("dir/test.amc", LineOf(amc, "shin 46")) +
                                            "frame 1: expected each bone once, found 'shin' again (first at line 7)"));
}

TEST(AsfAmcReaderTest, RejectsAmcBoneUnknownToAsf) {
  const std::string amc = Replace(kAmc, "spine 0\n", "spine 0\ntail 1 2\n");
  EXPECT_THAT(ErrorOf(kAsf, amc), HasSubstr(At("dir/test.amc", LineOf(amc, "tail")) +
                                            "frame 1: expected a bone named in the ASF, found 'tail'"));
}

TEST(AsfAmcReaderTest, RejectsBoneLineBeforeFirstFrame) {
  const std::string amc = Replace(kAmc, "\n1\n", "\n");
  EXPECT_THAT(ErrorOf(kAsf, amc), HasSubstr(At("dir/test.amc", LineOf(amc, "root")) +
                                            "expected a frame number alone on its line, found 'root'"));
}

TEST(AsfAmcReaderTest, RejectsHierarchyNamingUnknownBone) {
  const std::string asf = Replace(kAsf, "thigh shin\n", "thigh shin tail\n");
  EXPECT_THAT(ErrorOf(asf, kAmc), HasSubstr(At("test.asf", LineOf(asf, "thigh shin tail")) +
                                            "expected a bone defined in :bonedata, found 'tail'"));
}

TEST(AsfAmcReaderTest, RejectsBoneNotReachedFromRoot) {
  const std::string asf = Replace(kAsf, "root hip spine", "root hip");
  EXPECT_THAT(ErrorOf(asf, kAmc),
              HasSubstr(At("test.asf", LineOf(asf, "name spine")) +
                        "expected bone 'spine' to be reachable from root through :hierarchy, found no path"));
}

TEST(AsfAmcReaderTest, RejectsBoneWithTwoParents) {
  const std::string asf = Replace(kAsf, "thigh shin\n", "thigh shin\n    spine shin\n");
  EXPECT_THAT(ErrorOf(asf, kAmc), HasSubstr(At("test.asf", LineOf(asf, "spine shin")) +
                                            "bone 'shin' already has parent 'thigh' (line " +
                                            std::to_string(LineOf(asf, "thigh shin")) + ")"));
}

TEST(AsfAmcReaderTest, RejectsDuplicateBoneName) {
  const std::string asf = Replace(kAsf, "name spine", "name hip");
  EXPECT_THAT(ErrorOf(asf, kAmc), HasSubstr(At("test.asf", LineOf(asf, "id 4") + 1) +
                                            "expected a new bone name, found 'hip' again (first at line " +
                                            std::to_string(LineOf(asf, "name hip")) + ")"));
}

TEST(AsfAmcReaderTest, RejectsBoneNamedRoot) {
  const std::string asf = Replace(kAsf, "name spine", "name root");
  EXPECT_THAT(ErrorOf(asf, kAmc), HasSubstr(At("test.asf", LineOf(asf, "name root")) +
                                            "expected a bone name, found 'root' (the root's name)"));
}

TEST(AsfAmcReaderTest, RejectsTooManyValues) {
  const std::string amc = Replace(kAmc, "shin 45", "shin 45 0");
  EXPECT_THAT(ErrorOf(kAsf, amc), HasSubstr(At("dir/test.amc", LineOf(amc, "shin 45 0")) +
                                            "frame 1: bone 'shin' expected 1 values (rx), found 2"));
}

TEST(AsfAmcReaderTest, RejectsNonNumericValue) {
  const std::string amc = Replace(kAmc, "thigh 30 0 0", "thigh 30 x 0");
  EXPECT_THAT(ErrorOf(kAsf, amc), HasSubstr(At("dir/test.amc", LineOf(amc, "thigh 30 x")) +
                                            "frame 1: bone 'thigh' expected a finite number for ry, found 'x'"));
}

TEST(AsfAmcReaderTest, RejectsNanAndInfinity) {
  for (const char* bad : {"nan", "-inf", "inf", "1e999"}) {
    const std::string amc = Replace(kAmc, "shin 45", absl::StrCat("shin ", bad));
    EXPECT_THAT(ErrorOf(kAsf, amc), HasSubstr(At("dir/test.amc", LineOf(amc, "shin ")) +
                                              "frame 1: bone 'shin' expected a finite number for rx, found '" + bad +
                                              "'"));
  }
}

TEST(AsfAmcReaderTest, RejectsNonNumericAsfValue) {
  const std::string asf = Replace(kAsf, "length 3", "length nan");
  EXPECT_THAT(ErrorOf(asf, kAmc), HasSubstr(At("test.asf", LineOf(asf, "length nan")) +
                                            "expected length (a finite number), found 'nan'"));
}

TEST(AsfAmcReaderTest, RejectsUnknownDof) {
  const std::string asf = Replace(kAsf, "dof rx ry rz", "dof rx rw rz");
  EXPECT_THAT(ErrorOf(asf, kAmc), HasSubstr(At("test.asf", LineOf(asf, "dof rx rw")) +
                                            "expected a dof among rx ry rz tx ty tz, found 'rw'"));
}

TEST(AsfAmcReaderTest, RejectsLengthDof) {
  const std::string asf = Replace(kAsf, "dof rx\n", "dof rx l\n");
  EXPECT_THAT(ErrorOf(asf, kAmc), HasSubstr(At("test.asf", LineOf(asf, "dof rx l")) +
                                            "dof 'l' (bone stretch) is not supported"));
}

TEST(AsfAmcReaderTest, RejectsWrongLimitCount) {
  const std::string asf = Replace(kAsf, "           (-inf inf)\n", "");
  EXPECT_THAT(ErrorOf(asf, kAmc), HasSubstr(At("test.asf", LineOf(asf, "limits (-160")) +
                                            "expected 3 limit pairs (one per dof), found 2"));
}

TEST(AsfAmcReaderTest, RejectsZeroFrames) {
  const std::string amc(kAmc.substr(0, kAmc.find("1\n")));
  EXPECT_THAT(ErrorOf(kAsf, amc), HasSubstr(At("dir/test.amc", 3) + "expected at least one frame, found none"));
}

TEST(AsfAmcReaderTest, RejectsMoreFramesThanLimit) {
  ImportLimits limits;
  limits.max_frames = 1;
  EXPECT_THAT(ErrorOf(kAsf, kAmc, limits),
              HasSubstr(At("dir/test.amc", LineOf(kAmc, "2\n")) +
                        "expected at most 1 frames (ImportLimits::max_frames), found more"));
}

TEST(AsfAmcReaderTest, RejectsMoreJointFramesThanLimit) {
  ImportLimits limits;
  limits.max_joint_frames = 9;  // 5 joints: one frame fits, two do not
  EXPECT_THAT(ErrorOf(kAsf, kAmc, limits),
              HasSubstr(At("dir/test.amc", LineOf(kAmc, "2\n")) +
                        "expected at most 9 joint-frames (ImportLimits::max_joint_frames), found 2 frames of 5 "
                        "joints"));
}

TEST(AsfAmcReaderTest, RejectsMoreJointsThanLimit) {
  ImportLimits limits;
  limits.max_joints = 3;  // root, hip, thigh
  EXPECT_THAT(ErrorOf(kAsf, kAmc, limits),
              HasSubstr(At("test.asf", LineOf(kAsf, "     id 3") - 1) +
                        "expected at most 3 joints (ImportLimits::max_joints, root included), found more"));
}

TEST(AsfAmcReaderTest, RejectsTextOverSizeLimit) {
  ImportLimits limits;
  limits.max_file_bytes = static_cast<int64_t>(kAsf.size()) - 1;
  EXPECT_THAT(ErrorOf(kAsf, kAmc, limits),
              HasSubstr(absl::StrCat("test.asf: expected at most ", kAsf.size() - 1,
                                     " bytes (ImportLimits::max_file_bytes), found ", kAsf.size())));
}

TEST(AsfAmcReaderTest, RejectsFileOverSizeLimitBeforeReading) {
  testing::TempDir dir;
  testing::WriteFileOrDie(dir.File("a.asf"), std::string(kAsf));
  testing::WriteFileOrDie(dir.File("a_01.amc"), std::string(kAmc));
  ImportLimits limits;
  limits.max_file_bytes = static_cast<int64_t>(kAmc.size());
  absl::StatusOr<Motion> m = ReadAsfAmcFiles(dir.File("a.asf"), dir.File("a_01.amc"), kCmuAmcFps, limits);
  ASSERT_FALSE(m.ok());
  EXPECT_THAT(m.status().message(), HasSubstr(dir.File("a.asf")));
  EXPECT_THAT(m.status().message(), HasSubstr("max_file_bytes"));
}

TEST(AsfAmcReaderTest, RejectsManyDoflessBonesPerAmcByte) {
  // 200 bones without dofs would store 201 samples per ~20-byte frame.
  std::string asf(kAsf.substr(0, kAsf.find(":bonedata")));
  std::string bones = ":bonedata\n", hierarchy = ":hierarchy\nbegin\nroot";
  for (int b = 0; b < 200; ++b) {
    absl::StrAppend(&bones, "begin\nname b", b, "\ndirection 1 0 0\nlength 1\naxis 0 0 0 XYZ\nend\n");
    absl::StrAppend(&hierarchy, " b", b);
  }
  asf += bones + hierarchy + "\nend\n";
  const std::string amc = "1\nroot 0 0 0 0 0 0\n2\nroot 0 0 0 0 0 0\n";
  EXPECT_THAT(ErrorOf(asf, amc),
              HasSubstr(At("dir/test.amc", 1) + absl::StrCat("expected at least 4 bytes of AMC text per joint-frame, ",
                                                             "found ", amc.size(), " bytes for 201 joint-frames")));
}

TEST(AsfAmcReaderTest, RejectsBadFps) {
  absl::StatusOr<Motion> m = ParseAsfAmc(kAsf, "test.asf", kAmc, "test.amc", 0);
  ASSERT_FALSE(m.ok());
  EXPECT_THAT(m.status().message(), HasSubstr("expected fps from 1 to 1000, found 0"));
}

}  // namespace
}  // namespace motionsearch
