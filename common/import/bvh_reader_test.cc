#include "common/import/bvh_reader.h"

#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "common/motion/rotation.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace motionsearch {
namespace {

using ::testing::HasSubstr;

// Line numbers matter: the error tests below name them.
constexpr absl::string_view kBvh =
    "HIERARCHY\n"                                                                 // 1
    "ROOT Hips\n"                                                                 // 2
    "{\n"                                                                         // 3
    "  OFFSET 0 0 0\n"                                                            // 4
    "  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n"  // 5
    "  JOINT Spine\n"                                                             // 6
    "  {\n"                                                                       // 7
    "    OFFSET 0 5 0\n"                                                          // 8
    "    CHANNELS 3 Zrotation Yrotation Xrotation\n"                              // 9
    "    End Site\n"                                                              // 10
    "    {\n"                                                                     // 11
    "      OFFSET 0 3 0\n"                                                        // 12
    "    }\n"                                                                     // 13
    "  }\n"                                                                       // 14
    "}\n"                                                                         // 15
    "MOTION\n"                                                                    // 16
    "Frames: 2\n"                                                                 // 17
    "Frame Time: 0.0083333\n"                                                     // 18
    "1 2 3 10 20 30 0 0 0\n"                                                      // 19
    "4 5 6 0 0 0 90 0 0\n";                                                       // 20

// kBvh with `from` (which must occur) replaced by `to`.
std::string Edit(absl::string_view from, absl::string_view to) {
  const std::string text(kBvh);
  EXPECT_NE(text.find(std::string(from)), std::string::npos) << from;
  return absl::StrReplaceAll(text, {{from, to}});
}

// `text` (a kBvh variant) with its frame lines replaced by `frames`.
std::string WithFrames(std::string text, absl::string_view frames) {
  constexpr absl::string_view kFrameTime = "Frame Time: 0.0083333\n";
  const size_t at = text.find(std::string(kFrameTime));
  EXPECT_NE(at, std::string::npos);
  text.resize(at + kFrameTime.size());
  return absl::StrCat(text, frames);
}

absl::StatusOr<Motion> Parse(absl::string_view text, const ImportLimits& limits = {}) {
  return ParseBvh(text, "t.bvh", limits);
}

// The error must be InvalidArgument and contain `expected` ("t.bvh:LINE: expected ...").
void ExpectError(absl::string_view text, absl::string_view expected, const ImportLimits& limits = {}) {
  absl::StatusOr<Motion> m = Parse(text, limits);
  ASSERT_FALSE(m.ok()) << "parsed, but expected: " << expected;
  EXPECT_EQ(m.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(m.status().message(), HasSubstr(expected));
}

// A hierarchy of one root with the given channels and the frame line `values`.
std::string OneJoint(absl::string_view channels, absl::string_view values) {
  return absl::StrCat("HIERARCHY\nROOT r\n{\nOFFSET 1 2 3\nCHANNELS ", channels,
                      "\n}\nMOTION\nFrames: 1\nFrame Time: 0.01\n", values, "\n");
}

void ExpectSameRotation(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  EXPECT_LT(AngleBetween(a, b), 1e-12) << a.coeffs().transpose() << " vs " << b.coeffs().transpose();
}

// --- What a valid file yields ---

TEST(BvhReaderTest, ParsesHierarchy) {
  absl::StatusOr<Motion> m = ParseBvh(kBvh, "some/dir/walk_01.bvh");
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->id, "walk_01");
  EXPECT_EQ(m->source_path, "some/dir/walk_01.bvh");
  EXPECT_EQ(m->format, "bvh");
  const Skeleton& s = m->skeleton;
  ASSERT_EQ(s.num_joints(), 2);
  EXPECT_EQ(s.joint(0).name, "Hips");
  EXPECT_EQ(s.joint(0).parent, -1);
  EXPECT_EQ(s.joint(0).channels, (std::vector<Channel>{Channel::kXposition, Channel::kYposition, Channel::kZposition,
                                                       Channel::kZrotation, Channel::kYrotation, Channel::kXrotation}));
  EXPECT_FALSE(s.joint(0).end_site.has_value());
  EXPECT_EQ(s.joint(1).name, "Spine");
  EXPECT_EQ(s.joint(1).parent, 0);
  EXPECT_EQ(s.joint(1).offset, Eigen::Vector3d(0, 5, 0));
  EXPECT_EQ(s.joint(1).channels, (std::vector<Channel>{Channel::kZrotation, Channel::kYrotation, Channel::kXrotation}));
  ASSERT_TRUE(s.joint(1).end_site.has_value());
  EXPECT_EQ(*s.joint(1).end_site, Eigen::Vector3d(0, 3, 0));
}

TEST(BvhReaderTest, FpsIsTheExactReciprocalOfFrameTime) {
  absl::StatusOr<Motion> m = Parse(kBvh);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->num_frames, 2);
  EXPECT_EQ(m->fps, 1.0 / 0.0083333);
}

TEST(BvhReaderTest, FillsRotationsAndTranslationsFrameMajor) {
  absl::StatusOr<Motion> m = Parse(kBvh);
  ASSERT_TRUE(m.ok()) << m.status();
  ASSERT_EQ(m->rotations.size(), 4u);
  ASSERT_EQ(m->translations.size(), 4u);
  EXPECT_EQ(m->translation(0, 0), Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(m->translation(1, 0), Eigen::Vector3d(4, 5, 6));
  EXPECT_EQ(m->translation(0, 1), Eigen::Vector3d(0, 5, 0));  // no position channels: the offset
  ExpectSameRotation(m->rotation(0, 0), EulerToQuaternion({2, 1, 0}, Eigen::Vector3d(10, 20, 30)));
  ExpectSameRotation(m->rotation(0, 1), Eigen::Quaterniond::Identity());
  ExpectSameRotation(m->rotation(1, 1), AxisRotation(2, M_PI / 2));
}

TEST(BvhReaderTest, PositionChannelsAddToTheOffset) {
  // iClone roots have a non-zero OFFSET and small position channels.
  absl::StatusOr<Motion> m = Parse(OneJoint("3 Xposition Yposition Zposition", "0.5 -1 10"));
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->translation(0, 0), Eigen::Vector3d(1.5, 1, 13));
}

TEST(BvhReaderTest, SixChannelNonRootJoint) {
  absl::StatusOr<Motion> m =
      Parse(WithFrames(Edit("CHANNELS 3 Zrotation Yrotation Xrotation",
                            "CHANNELS 6 Xrotation Yrotation Zrotation Xposition Yposition Zposition"),
                       "1 2 3 10 20 30 5 6 7 0.5 0.25 -1\n4 5 6 0 0 0 0 0 0 0 0 0\n"));
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->skeleton.num_channels(), 12);
  EXPECT_EQ(m->translation(0, 1), Eigen::Vector3d(0.5, 5.25, -1));
  ExpectSameRotation(m->rotation(0, 1), EulerToQuaternion({0, 1, 2}, Eigen::Vector3d(5, 6, 7)));
  EXPECT_EQ(m->translation(1, 1), Eigen::Vector3d(0, 5, 0));
}

TEST(BvhReaderTest, RotationChannelsMultiplyInListedOrder) {
  // Independent of EulerToQuaternion: with R = Rx(90)·Ry(90), the X axis goes to +Y;
  // with R = Ry(90)·Rx(90) it goes to -Z.
  absl::StatusOr<Motion> xy = Parse(OneJoint("3 Xrotation Yrotation Zrotation", "90 90 0"));
  absl::StatusOr<Motion> yx = Parse(OneJoint("2 Yrotation Xrotation", "90 90"));
  ASSERT_TRUE(xy.ok()) << xy.status();
  ASSERT_TRUE(yx.ok()) << yx.status();
  EXPECT_TRUE((xy->rotation(0, 0) * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d::UnitY(), 1e-12));
  EXPECT_TRUE((yx->rotation(0, 0) * Eigen::Vector3d::UnitX()).isApprox(-Eigen::Vector3d::UnitZ(), 1e-12));
}

TEST(BvhReaderTest, XyzAndZyxOrdersMatchEulerToQuaternion) {
  const Eigen::Vector3d angles(-37.5, 61.25, 142.0);
  absl::StatusOr<Motion> xyz = Parse(OneJoint("3 Xrotation Yrotation Zrotation", "-37.5 61.25 142"));
  absl::StatusOr<Motion> zyx = Parse(OneJoint("3 Zrotation Yrotation Xrotation", "-37.5 61.25 142"));
  ASSERT_TRUE(xyz.ok()) << xyz.status();
  ASSERT_TRUE(zyx.ok()) << zyx.status();
  ExpectSameRotation(xyz->rotation(0, 0), EulerToQuaternion({0, 1, 2}, angles));
  ExpectSameRotation(zyx->rotation(0, 0), EulerToQuaternion({2, 1, 0}, angles));
  EXPECT_GT(AngleBetween(xyz->rotation(0, 0), zyx->rotation(0, 0)), 0.1);
  EXPECT_NEAR(xyz->rotation(0, 0).norm(), 1.0, 1e-12);
}

TEST(BvhReaderTest, EveryProperAxisOrderMatchesEulerToQuaternion) {
  const std::array<std::array<int, 3>, 6> orders = {{{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}}};
  const char* kNames[3] = {"Xrotation", "Yrotation", "Zrotation"};
  for (const auto& order : orders) {
    const std::string channels = absl::StrCat("3 ", kNames[order[0]], " ", kNames[order[1]], " ", kNames[order[2]]);
    absl::StatusOr<Motion> m = Parse(OneJoint(channels, "12.5 -170 33"));
    ASSERT_TRUE(m.ok()) << m.status();
    ExpectSameRotation(m->rotation(0, 0), EulerToQuaternion(order, Eigen::Vector3d(12.5, -170, 33)));
  }
}

TEST(BvhReaderTest, MixedChannelSubsetInAnyOrder) {
  absl::StatusOr<Motion> m = Parse(OneJoint("4 Zrotation Yposition Xrotation Xposition", "30 7 -45 2"));
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->translation(0, 0), Eigen::Vector3d(3, 9, 3));
  ExpectSameRotation(m->rotation(0, 0), AxisRotation(2, M_PI / 6) * AxisRotation(0, -M_PI / 4));
}

TEST(BvhReaderTest, JointWithoutChannels) {
  absl::StatusOr<Motion> m = Parse(
      WithFrames(Edit("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 0"), "1 2 3 10 20 30\n4 5 6 0 0 0\n"));
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_TRUE(m->skeleton.joint(1).channels.empty());
  EXPECT_EQ(m->translation(1, 1), Eigen::Vector3d(0, 5, 0));
  ExpectSameRotation(m->rotation(1, 1), Eigen::Quaterniond::Identity());
}

TEST(BvhReaderTest, BranchingHierarchyIsDepthFirst) {
  const std::string text =
      "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Yrotation Xrotation\n"
      "JOINT b\n{\nOFFSET 1 0 0\nCHANNELS 0\nJOINT c\n{\nOFFSET 1 0 0\nCHANNELS 0\nEnd Site\n{\nOFFSET 1 0 0\n}\n}\n}\n"
      "JOINT d\n{\nOFFSET -1 0 0\nCHANNELS 0\nEnd Site\n{\nOFFSET -1 0 0\n}\n}\n"
      "}\nMOTION\nFrames: 1\nFrame Time: 0.04\n0 0 0\n";
  absl::StatusOr<Motion> m = Parse(text);
  ASSERT_TRUE(m.ok()) << m.status();
  ASSERT_EQ(m->skeleton.num_joints(), 4);
  EXPECT_EQ(m->skeleton.joint(1).parent, 0);
  EXPECT_EQ(m->skeleton.joint(2).parent, 1);
  EXPECT_EQ(m->skeleton.joint(3).name, "d");
  EXPECT_EQ(m->skeleton.joint(3).parent, 0);
  EXPECT_DOUBLE_EQ(m->fps, 25);
}

TEST(BvhReaderTest, CrlfTabsAndExtraSpacesParseTheSame) {
  std::string messy = absl::StrReplaceAll(kBvh, {{"\n", " \r\n"}, {"  ", "\t"}, {" 0 ", " \t 0  "}});
  messy += "\r\n\t\r\n";  // blank lines after the last frame are fine
  absl::StatusOr<Motion> a = Parse(kBvh);
  absl::StatusOr<Motion> b = Parse(messy);
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_TRUE(b.ok()) << b.status();
  ASSERT_EQ(a->skeleton.num_joints(), b->skeleton.num_joints());
  EXPECT_EQ(b->skeleton.joint(1).offset, a->skeleton.joint(1).offset);
  EXPECT_EQ(b->skeleton.joint(1).end_site, a->skeleton.joint(1).end_site);
  EXPECT_EQ(a->translations, b->translations);
  for (size_t i = 0; i < a->rotations.size(); ++i) EXPECT_EQ(a->rotations[i].coeffs(), b->rotations[i].coeffs());
}

TEST(BvhReaderTest, CrlfErrorsNameTheRightLine) {
  ExpectError(absl::StrReplaceAll(Edit("4 5 6 0 0 0 90 0 0", "4 5 6 0 0 0 90 0 x"), {{"\n", "\r\n"}}),
              "t.bvh:20: expected a finite number for value 9 of frame 2 (joint 'Spine' Xrotation), found 'x'");
}

TEST(BvhReaderTest, LastFrameWithoutLineFeed) {
  std::string text(kBvh);
  text.pop_back();
  absl::StatusOr<Motion> m = Parse(text);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->num_frames, 2);
}

TEST(BvhReaderTest, Utf8ByteOrderMarkIsSkipped) { EXPECT_TRUE(Parse(absl::StrCat("\xEF\xBB\xBF", kBvh)).ok()); }

TEST(BvhReaderTest, NestingOf256IsAccepted) {
  std::string text = "HIERARCHY\nROOT j0\n{\nOFFSET 0 0 0\nCHANNELS 1 Zrotation\n";
  for (int d = 1; d < 256; ++d) absl::StrAppend(&text, "JOINT j", d, "\n{\nOFFSET 0 1 0\nCHANNELS 0\n");
  for (int d = 0; d < 256; ++d) text += "}\n";
  text += "MOTION\nFrames: 1\nFrame Time: 0.01\n5\n";
  absl::StatusOr<Motion> m = Parse(text);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->skeleton.num_joints(), 256);
}

TEST(BvhReaderTest, ReadBvhFileReadsAndNamesTheFile) {
  testing::TempDir dir;
  testing::WriteFileOrDie(dir.File("run.bvh"), std::string(kBvh));
  absl::StatusOr<Motion> m = ReadBvhFile(dir.File("run.bvh"));
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->id, "run");
  EXPECT_EQ(m->source_path, dir.File("run.bvh"));
}

// --- Bad input: one test per case; each names the line and what was expected ---

TEST(BvhReaderErrorTest, TruncatedMidHierarchy) {
  const std::string text(kBvh);
  ExpectError(text.substr(0, text.find("    CHANNELS 3")),
              "t.bvh:9: expected 'CHANNELS' after OFFSET in joint 'Spine', found end of file");
}

TEST(BvhReaderErrorTest, TruncatedMidOffset) {
  const std::string text(kBvh);
  ExpectError(text.substr(0, text.find("5 0\n    CHANNELS")),
              "t.bvh:8: expected OFFSET y of joint 'Spine', found end of line");
}

TEST(BvhReaderErrorTest, TruncatedAfterMotion) {
  const std::string text(kBvh);
  ExpectError(text.substr(0, text.find("Frames:")), "t.bvh:17: expected 'Frames:' after MOTION, found end of file");
}

TEST(BvhReaderErrorTest, TruncatedMidFrame) {
  const std::string text(kBvh);
  ExpectError(text.substr(0, text.find("0 90 0 0")),
              "t.bvh:20: expected 9 values in frame 2, found 5 before end of file");
}

TEST(BvhReaderErrorTest, FewerFrameLinesThanFrames) {
  ExpectError(Edit("Frames: 2", "Frames: 3"), "t.bvh:21: expected frame 3 of 3 (Frames: 3), found end of file");
}

TEST(BvhReaderErrorTest, MissingHierarchy) {
  ExpectError(Edit("HIERARCHY\n", ""), "t.bvh:1: expected 'HIERARCHY' at the start of the file, found 'ROOT'");
}

TEST(BvhReaderErrorTest, MissingMotion) {
  ExpectError(Edit("MOTION\n", ""), "t.bvh:16: expected 'MOTION' after the root joint's closing '}', found 'Frames:'");
}

TEST(BvhReaderErrorTest, MissingClosingBrace) {
  ExpectError(Edit("  }\n}\n", "  }\n"), "t.bvh:15: expected JOINT, End Site or '}' in joint 'Hips', found 'MOTION'");
}

TEST(BvhReaderErrorTest, ExtraClosingBrace) {
  ExpectError(Edit("  }\n}\n", "  }\n}\n}\n"),
              "t.bvh:16: expected 'MOTION' after the root joint's closing '}', found '}'");
}

TEST(BvhReaderErrorTest, MissingOpeningBrace) {
  ExpectError(Edit("  JOINT Spine\n  {\n", "  JOINT Spine\n"),
              "t.bvh:7: expected '{' after joint 'Spine', found 'OFFSET'");
}

TEST(BvhReaderErrorTest, TooFewValuesOnFrameLine) {
  ExpectError(Edit("1 2 3 10 20 30 0 0 0\n", "1 2 3 10 20 30 0 0\n"),
              "t.bvh:19: expected 9 values in frame 1, found 8");
}

TEST(BvhReaderErrorTest, TooManyValuesOnFrameLine) {
  ExpectError(Edit("1 2 3 10 20 30 0 0 0\n", "1 2 3 10 20 30 0 0 0 7\n"),
              "t.bvh:19: expected 9 values in frame 1, found more: '7'");
}

TEST(BvhReaderErrorTest, FrameSplitOverTwoLines) {
  ExpectError(Edit("1 2 3 10 20 30 0 0 0\n", "1 2 3 10 20\n30 0 0 0\n"),
              "t.bvh:19: expected 9 values in frame 1, found 5");
}

TEST(BvhReaderErrorTest, NonNumericValue) {
  ExpectError(Edit("4 5 6 0 0 0 90 0 0", "4 5 6 0 0 0 ninety 0 0"),
              "t.bvh:20: expected a finite number for value 7 of frame 2 (joint 'Spine' Zrotation), found 'ninety'");
}

TEST(BvhReaderErrorTest, NanValue) {
  ExpectError(Edit("1 2 3 10 20 30", "1 2 3 nan 20 30"),
              "t.bvh:19: expected a finite number for value 4 of frame 1 (joint 'Hips' Zrotation), found 'nan'");
}

TEST(BvhReaderErrorTest, InfiniteValue) {
  ExpectError(Edit("1 2 3 10 20 30", "1 -inf 3 10 20 30"),
              "t.bvh:19: expected a finite number for value 2 of frame 1 (joint 'Hips' Yposition), found '-inf'");
}

TEST(BvhReaderErrorTest, OverflowingValue) {
  ExpectError(Edit("1 2 3 10 20 30", "1 2 3 1e999 20 30"),
              "t.bvh:19: expected a finite number for value 4 of frame 1 (joint 'Hips' Zrotation), found '1e999'");
}

TEST(BvhReaderErrorTest, NonNumericOffset) {
  ExpectError(Edit("OFFSET 0 5 0", "OFFSET 0 five 0"),
              "t.bvh:8: expected OFFSET y of joint 'Spine' (a finite number), found 'five'");
}

TEST(BvhReaderErrorTest, FrameTimeZero) {
  ExpectError(Edit("Frame Time: 0.0083333", "Frame Time: 0"),
              "t.bvh:18: expected a Frame Time from 0.001 to 1 seconds (ImportLimits), found 0");
}

TEST(BvhReaderErrorTest, FrameTimeNegative) {
  ExpectError(Edit("Frame Time: 0.0083333", "Frame Time: -0.0083333"),
              "t.bvh:18: expected a Frame Time from 0.001 to 1 seconds (ImportLimits), found -0.0083333");
}

TEST(BvhReaderErrorTest, FrameTimeTooLong) {
  ExpectError(Edit("Frame Time: 0.0083333", "Frame Time: 120"),
              "t.bvh:18: expected a Frame Time from 0.001 to 1 seconds (ImportLimits), found 120");
}

TEST(BvhReaderErrorTest, FrameTimeTooShort) {
  ExpectError(Edit("Frame Time: 0.0083333", "Frame Time: 1e-9"),
              "t.bvh:18: expected a Frame Time from 0.001 to 1 seconds (ImportLimits), found 1e-09");
}

TEST(BvhReaderErrorTest, FrameTimeNotANumber) {
  ExpectError(Edit("Frame Time: 0.0083333", "Frame Time: nan"),
              "t.bvh:18: expected the Frame Time in seconds (a finite number), found 'nan'");
}

TEST(BvhReaderErrorTest, FrameTimeLineMissing) {
  ExpectError(Edit("Frame Time: 0.0083333\n", ""),
              "t.bvh:18: expected 'Frame Time:' after the Frames: line, found '1'");
}

TEST(BvhReaderErrorTest, ZeroFrames) {
  ExpectError(Edit("Frames: 2", "Frames: 0"), "t.bvh:17: expected a positive frame count after Frames:, found '0'");
}

TEST(BvhReaderErrorTest, NegativeFrames) {
  ExpectError(Edit("Frames: 2", "Frames: -2"), "t.bvh:17: expected a positive frame count after Frames:, found '-2'");
}

TEST(BvhReaderErrorTest, FramesAboveLimit) {
  ImportLimits limits;
  limits.max_frames = 1;
  ExpectError(kBvh, "t.bvh:17: expected at most 1 frames (ImportLimits::max_frames), found Frames: 2", limits);
}

TEST(BvhReaderErrorTest, JointFramesAboveLimit) {
  ImportLimits limits;
  limits.max_joint_frames = 3;
  ExpectError(kBvh, "t.bvh:17: expected at most 3 joint-frames (ImportLimits::max_joint_frames), found 2 frames of",
              limits);
}

TEST(BvhReaderErrorTest, LyingFramesCountFailsWithoutHugeAllocation) {
  // 2 million frames claimed, two present: the reservation is capped by the text size.
  ExpectError(Edit("Frames: 2", "Frames: 2000000"),
              "t.bvh:21: expected frame 3 of 2000000 (Frames: 2000000), found end of file");
}

TEST(BvhReaderErrorTest, DuplicateJointName) {
  ExpectError(Edit("JOINT Spine", "JOINT Hips"),
              "t.bvh:6: expected a unique joint name, found 'Hips' again (first declared on line 2)");
}

TEST(BvhReaderErrorTest, UnknownChannelName) {
  ExpectError(Edit("Zrotation Yrotation Xrotation\n    End", "Zrotation Wrotation Xrotation\n    End"),
              "t.bvh:9: expected a channel name (Xposition, Yposition, Zposition, Xrotation, Yrotation, Zrotation) "
              "in joint 'Spine', found 'Wrotation'");
}

TEST(BvhReaderErrorTest, DuplicateChannel) {
  ExpectError(Edit("Zrotation Yrotation Xrotation\n    End", "Zrotation Yrotation Zrotation\n    End"),
              "t.bvh:9: expected distinct channels in joint 'Spine', found 'Zrotation' twice");
}

TEST(BvhReaderErrorTest, ChannelCountAboveNamesListed) {
  ExpectError(Edit("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 3 Zrotation Yrotation"),
              "t.bvh:9: expected 3 channel names after CHANNELS 3 in joint 'Spine', found only 2");
}

TEST(BvhReaderErrorTest, ChannelCountBelowNamesListed) {
  ExpectError(Edit("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 2 Zrotation Yrotation Xrotation"),
              "t.bvh:9: expected end of line after CHANNELS 2 and its 2 names in joint 'Spine', found 'Xrotation'");
}

TEST(BvhReaderErrorTest, ChannelCountOutOfRange) {
  ExpectError(Edit("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 7 Zrotation Yrotation Xrotation"),
              "t.bvh:9: expected a channel count from 0 to 6 after CHANNELS in joint 'Spine', found '7'");
}

TEST(BvhReaderErrorTest, NoChannelsAtAll) {
  ExpectError(absl::StrReplaceAll(
                  kBvh, {{"CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation", "CHANNELS 0"},
                         {"CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 0"}}),
              "t.bvh:16: expected at least one channel in the hierarchy, found none");
}

TEST(BvhReaderErrorTest, MoreJointsThanLimit) {
  ImportLimits limits;
  limits.max_joints = 1;
  ExpectError(kBvh, "t.bvh:6: expected at most 1 joints (ImportLimits::max_joints), found more at joint 'Spine'",
              limits);
}

TEST(BvhReaderErrorTest, TextLargerThanLimit) {
  ImportLimits limits;
  limits.max_file_bytes = 100;
  ExpectError(kBvh,
              absl::StrCat("t.bvh: expected at most 100 bytes (ImportLimits::max_file_bytes), found ", kBvh.size()),
              limits);
}

TEST(BvhReaderErrorTest, FileLargerThanLimitIsRefusedBeforeReading) {
  testing::TempDir dir;
  testing::WriteFileOrDie(dir.File("big.bvh"), std::string(kBvh));
  ImportLimits limits;
  limits.max_file_bytes = 100;
  absl::StatusOr<Motion> m = ReadBvhFile(dir.File("big.bvh"), limits);
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(m.status().message(), HasSubstr(dir.File("big.bvh")));
  EXPECT_THAT(m.status().message(),
              HasSubstr(absl::StrCat("file is ", kBvh.size(),
                                     " bytes, more than the limit of 100 bytes (ImportLimits::max_file_bytes)")));
}

TEST(BvhReaderErrorTest, ExtraLinesAfterLastFrame) {
  ExpectError(absl::StrCat(kBvh, "\n7 8 9\n"),
              "t.bvh:22: expected end of file after the 2 frames declared by Frames:, found '7'");
}

TEST(BvhReaderErrorTest, NestingDeeperThan256) {
  std::string text = "HIERARCHY\nROOT j0\n{\nOFFSET 0 0 0\nCHANNELS 1 Zrotation\n";
  for (int d = 1; d <= 256; ++d) absl::StrAppend(&text, "JOINT j", d, "\n{\nOFFSET 0 1 0\nCHANNELS 0\n");
  ExpectError(text, "t.bvh:1026: expected joints nested at most 256 deep, found joint 'j256' at depth 257");
}

TEST(BvhReaderErrorTest, UnknownKeywordInJoint) {
  ExpectError(Edit("    End Site\n", "    Ending Site\n"),
              "t.bvh:10: expected JOINT, End Site or '}' in joint 'Spine', found 'Ending'");
}

TEST(BvhReaderErrorTest, EndWithoutSite) {
  ExpectError(Edit("End Site", "End"), "t.bvh:10: expected 'Site' after 'End' in joint 'Spine', found end of line");
}

TEST(BvhReaderErrorTest, TwoEndSites) {
  ExpectError(Edit("    }\n  }\n", "    }\n    End Site\n    {\n      OFFSET 0 1 0\n    }\n  }\n"),
              "t.bvh:14: expected at most one End Site in joint 'Spine', found a second");
}

TEST(BvhReaderErrorTest, MissingOffset) {
  ExpectError(Edit("    OFFSET 0 5 0\n", ""), "t.bvh:8: expected 'OFFSET' in joint 'Spine', found 'CHANNELS'");
}

TEST(BvhReaderErrorTest, OffsetWithFourValues) {
  ExpectError(Edit("OFFSET 0 5 0", "OFFSET 0 5 0 1"),
              "t.bvh:8: expected end of line after the 3 OFFSET values of joint 'Spine', found '1'");
}

TEST(BvhReaderErrorTest, JointWithoutName) {
  ExpectError(Edit("JOINT Spine", "JOINT"), "t.bvh:6: expected a joint name after JOINT, found end of line");
}

TEST(BvhReaderErrorTest, BinaryJunkIsEscaped) {
  ExpectError(std::string("\x01\xff\0zz", 5),
              "t.bvh:1: expected 'HIERARCHY' at the start of the file, found '\\x01\\xff\\x00zz'");
}

TEST(BvhReaderErrorTest, EmptyText) {
  ExpectError("", "t.bvh:1: expected 'HIERARCHY' at the start of the file, found end of file");
}

}  // namespace
}  // namespace motionsearch
