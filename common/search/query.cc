#include "common/search/query.h"

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"

namespace motionsearch {
namespace {

// Whether `node` is `ancestor` or lies below it.
bool IsUnder(BodyNode node, BodyNode ancestor) {
  for (std::optional<BodyNode> n = node; n; n = NodeParent(*n)) {
    if (*n == ancestor) return true;
  }
  return false;
}

// Frames [begin, end) of `motion` as a motion of their own.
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

}  // namespace

absl::StatusOr<FrameRange> ParseFrameRange(const std::string& text) {
  const size_t colon = text.find(':');
  FrameRange r{0, -1};
  const std::string a = text.substr(0, colon), b = colon == std::string::npos ? "" : text.substr(colon + 1);
  if (colon == std::string::npos || (!a.empty() && !absl::SimpleAtoi(a, &r.begin)) ||
      (!b.empty() && !absl::SimpleAtoi(b, &r.end)) || r.begin < 0 || (!b.empty() && r.end <= r.begin)) {
    return absl::InvalidArgumentError(
        absl::StrCat("expected a frame range A:B with 0 <= A < B (end exclusive), found '", text, "'"));
  }
  return r;
}

absl::StatusOr<FrameRange> ResolveFrameRange(const std::optional<FrameRange>& range, int num_frames,
                                             const std::string& what) {
  if (!range) return FrameRange{0, num_frames};
  FrameRange r = *range;
  if (r.end < 0) r.end = num_frames;
  if (r.begin < 0 || r.begin >= num_frames || r.end > num_frames || r.end <= r.begin) {
    return absl::OutOfRangeError(absl::StrCat("frames ", r.begin, ":", r.end, " are outside ", what, ", which has ",
                                              num_frames, " frames (0:", num_frames, ")"));
  }
  return r;
}

absl::StatusOr<EncodedQuery> QueryFromMotion(const Motion& motion, const ResolvedRig& rig,
                                             const PatternLibrary& library, const std::optional<FrameRange>& range) {
  absl::StatusOr<FrameRange> r = ResolveFrameRange(range, motion.num_frames, motion.source_path);
  if (!r.ok()) return r.status();
  const bool whole = r->begin == 0 && r->end == motion.num_frames;
  absl::StatusOr<EncodedMotion> encoded =
      EncodeMotion(whole ? motion : SliceFrames(motion, r->begin, r->end), rig, library);
  if (!encoded.ok()) return encoded.status();
  absl::StatusOr<EncodedQuery> query = QueryFromEncoded(*encoded, std::nullopt);
  if (!query.ok()) return query.status();
  // Segment frames count from the slice's start; report them in the file's.
  for (std::vector<FrameRange>& frames : query->frames) {
    for (FrameRange& f : frames) f = {f.begin + r->begin, f.end + r->begin};
  }
  return query;
}

absl::StatusOr<EncodedQuery> QueryFromEncoded(const EncodedMotion& motion, const std::optional<FrameRange>& range) {
  absl::StatusOr<FrameRange> r = ResolveFrameRange(range, motion.info.num_frames, absl::StrCat("motion ", motion.info.id));
  if (!r.ok()) return r.status();
  EncodedQuery q;
  for (int n = 0; n < kNumBodyNodes; ++n) {
    for (const PatternEntry& e : motion.lists[n]) {
      if (e.end > r->begin && e.begin < r->end) {
        q.lists[n].push_back(e.pattern);
        q.frames[n].push_back({e.begin, e.end});
      }
    }
  }
  return q;
}

EncodedQuery HybridQuery(const std::vector<QueryPart>& parts) {
  EncodedQuery q;
  for (int n = 0; n < kNumBodyNodes; ++n) {
    const QueryPart* best = nullptr;
    for (const QueryPart& p : parts) {
      if (IsUnder(NodeAt(n), p.node) && (best == nullptr || NodeLevel(p.node) > NodeLevel(best->node))) best = &p;
    }
    if (best != nullptr) {
      q.lists[n] = best->query.lists[n];
      q.frames[n] = best->query.frames[n];
    }
  }
  return q;
}

}  // namespace motionsearch
