// ASF/AMC reader. Both files are read line by line: '#' starts a comment that
// runs to the end of its line, blank lines are skipped, and every line is
// split into whitespace-separated tokens. The ASF becomes an AsfSkeleton (root
// at index 0, then the bones in file order); the joint order of the Motion is
// a depth-first walk of its :hierarchy. The AMC is then read frame by frame.
//
// Conventions beyond the header's:
// - An axis order ("axis 0 0 20 XYZ", root "axis XYZ") and a dof list name
//   the order in which the rotations are applied to a vector: "XYZ" turns
//   about X first, so C = Rz(az)·Ry(ay)·Rx(ax), and "dof rx ry rz" gives
//   M = Rz·Ry·Rx. This is how CMU's tools read them (docs/import.md); in
//   EulerToQuaternion terms it is the reversed list.
// - The root's C comes from its "orientation" in its "axis" order; its
//   translation dofs are world coordinates, as CMU's AMC root position is.
// - A bone's tx ty tz are in its axis frame, like its rotations: the joint's
//   translation is offset + C·t.
// - The "l" dof (bone stretch) is rejected: the motion model has fixed bone
//   lengths, and silently dropping it would misplace every child.
// - Limits are checked for form ("(lo hi)", one pair per dof, ±inf allowed)
//   and otherwise ignored.
// - A line holding only an integer starts a frame. The first frame number is
//   free (CMU starts at 1); the following ones must count up by one.
#include "common/import/asf_amc_reader.h"

#include <array>
#include <cmath>
#include <filesystem>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/import/acclaim_lines.h"
#include "common/import/asf_skeleton.h"
#include "common/import/text_scanner.h"
#include "common/motion/rotation.h"
#include "common/util/files.h"

namespace motionsearch {
namespace {

using acclaim::AsfBone;
using acclaim::AsfSkeleton;
using acclaim::JointPlan;
using acclaim::kDegToRad;
using acclaim::Line;
using acclaim::LineReader;
using acclaim::Quote;

// Each stored joint-frame sample (a quaternion and a vector, 56 bytes) must be
// backed by this many bytes of AMC text. Bones without dofs have no AMC line,
// so a skeleton of many such bones turns a few bytes per frame into kilobytes
// of memory: ImportLimits::max_joint_frames caps the total, this keeps it in
// proportion to the input. A bone with one dof takes at least 4 bytes
// ("b 0\n"), so only skeletons made mostly of dofless bones hit it.
constexpr size_t kMinAmcBytesPerSample = 4;

class AmcReader {
 public:
  AmcReader(LineReader& r, const AsfSkeleton& asf, std::vector<JointPlan> plans, size_t amc_bytes,
            const ImportLimits& limits, Motion* motion)
      : r_(r), asf_(asf), plans_(std::move(plans)), amc_bytes_(amc_bytes), limits_(limits), motion_(motion),
        values_(asf.bones.size()), seen_line_(asf.bones.size(), 0), angle_to_radians_(asf.angle_to_radians) {}

  absl::Status Read() {
    if (absl::Status s = ReadHeader(); !s.ok()) return s;
    const StopToken* stop = limits_.stop;
    while (r_.Next()) {
      if (stop != nullptr && stop->ShouldStop()) return stop->StopStatus("reading the AMC frames");
      const Line& line = r_.line();
      long long number;
      absl::Status s = line.tokens.size() == 1 && ParseInt(line.tokens[0], &number) ? StartFrame(number)
                                                                                     : ReadBoneLine();
      if (!s.ok()) return s;
    }
    if (!in_frame_) return r_.Error("expected at least one frame, found none");
    return FinishFrame(/*at_end=*/true);
  }

 private:
  // ":FULLY-SPECIFIED" and the angle unit, before the first frame.
  absl::Status ReadHeader() {
    while (r_.Next()) {
      const Line& line = r_.line();
      if (!IsSectionLine(line)) {
        r_.PutBack();
        break;
      }
      const std::string keyword = absl::AsciiStrToUpper(line.tokens[0]);
      if (keyword == ":DEGREES") {
        angle_to_radians_ = kDegToRad;
      } else if (keyword == ":RADIANS") {
        angle_to_radians_ = 1.0;
      } else if (keyword != ":FULLY-SPECIFIED") {
        return r_.Error(absl::StrCat("expected :FULLY-SPECIFIED, :DEGREES or :RADIANS, found ",
                                     Quote(line.tokens[0])));
      }
    }
    return absl::OkStatus();
  }

  absl::Status StartFrame(long long number) {
    if (in_frame_) {
      if (absl::Status s = FinishFrame(/*at_end=*/false); !s.ok()) return s;
    }
    if (motion_->num_frames == 0) {
      if (number < 0 || number > INT_MAX) {
        return r_.Error(absl::StrCat("expected a first frame number from 0 to ", INT_MAX, ", found ", number));
      }
      first_frame_ = number;
    } else if (number != first_frame_ + motion_->num_frames) {
      return r_.Error(absl::StrCat("expected frame number ", first_frame_ + motion_->num_frames, ", found ",
                                   number));
    }
    if (motion_->num_frames >= limits_.max_frames) {
      return r_.Error(absl::StrCat("expected at most ", limits_.max_frames,
                                   " frames (ImportLimits::max_frames), found more"));
    }
    if (absl::Status s = CheckSampleBudget(); !s.ok()) return s;
    in_frame_ = true;
    frame_number_ = number;
    frame_line_ = r_.line().number;
    std::fill(seen_line_.begin(), seen_line_.end(), 0);
    return absl::OkStatus();
  }

  // Called as a frame starts: the motion will hold one more frame.
  absl::Status CheckSampleBudget() const {
    const int64_t samples = (static_cast<int64_t>(motion_->num_frames) + 1) * static_cast<int64_t>(plans_.size());
    if (samples > limits_.max_joint_frames) {
      return r_.Error(absl::StrCat("expected at most ", limits_.max_joint_frames,
                                   " joint-frames (ImportLimits::max_joint_frames), found ", motion_->num_frames + 1,
                                   " frames of ", plans_.size(), " joints"));
    }
    if (static_cast<size_t>(samples) > amc_bytes_ / kMinAmcBytesPerSample) {
      return r_.Error(absl::StrCat("expected at least ", kMinAmcBytesPerSample,
                                   " bytes of AMC text per joint-frame, found ", amc_bytes_, " bytes for ",
                                   samples, " joint-frames (too many bones without dofs)"));
    }
    return absl::OkStatus();
  }

  absl::Status ReadBoneLine() {
    const Line& line = r_.line();
    if (!in_frame_) {
      return r_.Error(absl::StrCat("expected a frame number alone on its line, found ", Quote(line.tokens[0])));
    }
    const auto it = asf_.index.find(line.tokens[0]);
    if (it == asf_.index.end()) {
      return r_.Error(absl::StrCat("frame ", frame_number_, ": expected a bone named in the ASF, found ",
                                   Quote(line.tokens[0])));
    }
    const int bone = it->second;
    if (seen_line_[bone] != 0) {
      return r_.Error(absl::StrCat("frame ", frame_number_, ": expected each bone once, found ",
                                   Quote(line.tokens[0]), " again (first at line ", seen_line_[bone], ")"));
    }
    seen_line_[bone] = line.number;
    return ReadValues(bone);
  }

  absl::Status ReadValues(int bone) {
    const Line& line = r_.line();
    const std::vector<Channel>& dofs = asf_.bones[bone].dofs;
    if (line.tokens.size() - 1 != dofs.size()) {
      return r_.Error(absl::StrCat("frame ", frame_number_, ": bone ", Quote(line.tokens[0]), " expected ",
                                   dofs.size(), " values (", DofNames(dofs), "), found ", line.tokens.size() - 1));
    }
    for (size_t k = 0; k < dofs.size(); ++k) {
      if (!ParseFiniteDouble(line.tokens[1 + k], &values_[bone][k])) {
        return r_.Error(absl::StrCat("frame ", frame_number_, ": bone ", Quote(line.tokens[0]),
                                     " expected a finite number for ", DofName(dofs[k]), ", found ",
                                     Quote(line.tokens[1 + k])));
      }
    }
    return absl::OkStatus();
  }

  // Checks that the current frame had every bone with dofs, then stores it.
  // It ends at the end of the text or at the next frame's number (the current line).
  absl::Status FinishFrame(bool at_end) {
    for (const JointPlan& plan : plans_) {
      const AsfBone& bone = asf_.bones[plan.bone];
      if (bone.dofs.empty() || seen_line_[plan.bone] != 0) continue;
      const std::string message =
          absl::StrCat("frame ", frame_number_, " (line ", frame_line_, "): expected a line for bone ",
                       Quote(bone.name), ", found ", at_end ? "end of file" : "the next frame number");
      return r_.Error(message);
    }
    for (const JointPlan& plan : plans_) {
      if (!StoreJoint(plan)) {
        return r_.ErrorAt(seen_line_[plan.bone],
                          absl::StrCat("frame ", frame_number_, ": bone ", Quote(asf_.bones[plan.bone].name),
                                       " expected a finite translation, found an overflow"));
      }
    }
    ++motion_->num_frames;
    in_frame_ = false;
    return absl::OkStatus();
  }

  // L = C·M·C⁻¹; translation = offset + C·t (the root's t is global).
  // False if the translation overflows (huge offset plus huge dof values).
  bool StoreJoint(const JointPlan& plan) {
    const std::vector<Channel>& dofs = asf_.bones[plan.bone].dofs;
    Eigen::Quaterniond m = Eigen::Quaterniond::Identity();
    Eigen::Vector3d t = Eigen::Vector3d::Zero();
    for (size_t k = 0; k < dofs.size(); ++k) {
      const double v = values_[plan.bone][k];
      if (IsRotation(dofs[k])) {
        m = AxisRotation(ChannelAxis(dofs[k]), v * angle_to_radians_) * m;
      } else {
        t[ChannelAxis(dofs[k])] = v;
      }
    }
    const Eigen::Vector3d translation = plan.offset + (plan.root ? t : plan.axis * t);
    if (!translation.allFinite()) return false;
    motion_->rotations.push_back((plan.axis * m * plan.axis_inverse).normalized());
    motion_->translations.push_back(translation);
    return true;
  }

  static std::string DofName(Channel dof) {
    std::string name = IsRotation(dof) ? "r" : "t";
    name += static_cast<char>('x' + ChannelAxis(dof));
    return name;
  }
  static std::string DofNames(const std::vector<Channel>& dofs) {
    return absl::StrJoin(dofs, " ", [](std::string* out, Channel c) { out->append(DofName(c)); });
  }

  LineReader& r_;
  const AsfSkeleton& asf_;
  const std::vector<JointPlan> plans_;  // in joint order
  const size_t amc_bytes_;
  const ImportLimits& limits_;
  Motion* motion_;
  std::vector<std::array<double, 6>> values_;  // per bone, the current frame's values in dof order
  std::vector<int> seen_line_;                 // per bone, its line in the current frame (0: none yet)
  double angle_to_radians_;
  bool in_frame_ = false;
  long long first_frame_ = 0;
  long long frame_number_ = 0;
  int frame_line_ = 0;
};

absl::Status CheckSize(absl::string_view file, size_t bytes, const ImportLimits& limits) {
  if (static_cast<int64_t>(bytes) <= limits.max_file_bytes) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat(file, ": expected at most ", limits.max_file_bytes,
                                                 " bytes (ImportLimits::max_file_bytes), found ", bytes));
}

absl::Status CheckFps(double fps, const ImportLimits& limits) {
  if (std::isfinite(fps) && fps > 0 && 1 / fps >= limits.min_frame_time && 1 / fps <= limits.max_frame_time) {
    return absl::OkStatus();
  }
  return absl::InvalidArgumentError(absl::StrCat("expected fps from ", 1 / limits.max_frame_time, " to ",
                                                 1 / limits.min_frame_time, ", found ", fps));
}

}  // namespace

absl::StatusOr<Motion> ParseAsfAmc(absl::string_view asf_text, absl::string_view asf_file,
                                   absl::string_view amc_text, absl::string_view amc_file, double fps,
                                   const ImportLimits& limits) {
  if (absl::Status s = CheckFps(fps, limits); !s.ok()) return s;
  if (absl::Status s = CheckSize(asf_file, asf_text.size(), limits); !s.ok()) return s;
  if (absl::Status s = CheckSize(amc_file, amc_text.size(), limits); !s.ok()) return s;

  acclaim::LineReader asf_reader(asf_text, asf_file);
  absl::StatusOr<acclaim::AsfSkeleton> asf = acclaim::ParseAsf(asf_reader, limits);
  if (!asf.ok()) return asf.status();
  absl::StatusOr<acclaim::AsfJoints> joints = acclaim::MakeJoints(asf_reader, *asf);
  if (!joints.ok()) return joints.status();

  Motion motion;
  motion.id = std::filesystem::path(std::string(amc_file)).stem().string();
  motion.source_path = std::string(amc_file);
  motion.format = "asf/amc";
  motion.fps = fps;
  motion.skeleton = std::move(joints->skeleton);
  acclaim::LineReader amc_reader(amc_text, amc_file);
  AmcReader amc(amc_reader, *asf, std::move(joints->plans), amc_text.size(), limits, &motion);
  if (absl::Status s = amc.Read(); !s.ok()) return s;
  return motion;
}

absl::StatusOr<Motion> ReadAsfAmcFiles(const std::string& asf_path, const std::string& amc_path, double fps,
                                       const ImportLimits& limits) {
  constexpr absl::string_view kLimitName = "ImportLimits::max_file_bytes";
  absl::StatusOr<std::string> asf = ReadFileToString(asf_path, limits.max_file_bytes, kLimitName);
  if (!asf.ok()) return asf.status();
  absl::StatusOr<std::string> amc = ReadFileToString(amc_path, limits.max_file_bytes, kLimitName);
  if (!amc.ok()) return amc.status();
  return ParseAsfAmc(*asf, asf_path, *amc, amc_path, fps, limits);
}

}  // namespace motionsearch
