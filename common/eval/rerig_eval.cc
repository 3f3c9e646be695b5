#include "common/eval/rerig_eval.h"

#include <cmath>
#include <limits>
#include <mutex>

#include "absl/strings/str_cat.h"
#include "common/import/import.h"
#include "common/search/query.h"
#include "common/util/parallel.h"

namespace motionsearch {
namespace {

using rerig::Naming;
using rerig::RerigSpec;
using rerig::RestPose;

rerig::BoneLengths EvalLengths() {
  return {.scale = 1.15, .arms = 0.92, .legs = 1.06, .spine = 1.1, .head = 0.9, .jitter = 0.05};
}

// One take in every variant: the original's rank for each.
absl::Status RunTake(const EvalSet& set, int take, const EmbeddedIndex& index, const std::vector<RigMap>& rig_maps,
                     const std::vector<RerigVariant>& variants, const MatchParams& match,
                     std::vector<RerigOutcome>* out) {
  out->assign(variants.size(), RerigOutcome());
  const EvalTake& t = set.takes[take];
  absl::StatusOr<Motion> motion = LoadMotion(t.path);
  if (!motion.ok()) return motion.status();
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, rig_maps);
  if (!rig.ok()) return absl::InvalidArgumentError(absl::StrCat(t.path, ": ", rig.status().message()));
  SearchOptions options;
  options.top_n = kRerigHits;
  options.match = match;
  for (size_t v = 0; v < variants.size(); ++v) {
    auto fail = [&](const absl::Status& s) {
      return absl::Status(s.code(), absl::StrCat(t.path, " re-rigged (", variants[v].name, "): ", s.message()));
    };
    absl::StatusOr<rerig::RerigResult> moved = rerig::Rerig(*motion, *rig, variants[v].spec);
    if (!moved.ok()) return fail(moved.status());
    absl::StatusOr<ResolvedRig> new_rig = ResolveRig(moved->rig_map, moved->motion.skeleton);
    if (!new_rig.ok()) return fail(new_rig.status());
    absl::StatusOr<EncodedQuery> query = QueryFromMotion(moved->motion, *new_rig, index.library(), std::nullopt);
    if (!query.ok()) return fail(query.status());
    const std::vector<SearchHit> hits = index.Search(*query, options);
    RerigOutcome& o = (*out)[v];
    o.take = take;
    o.first = hits.empty() ? "" : hits[0].motion_id;
    for (size_t h = 0; h < hits.size(); ++h) {
      if (hits[h].motion_id == t.id) {
        o.rank = static_cast<int>(h) + 1;
        break;
      }
    }
  }
  return absl::OkStatus();
}

}  // namespace

std::vector<RerigVariant> RerigEvalVariants() {
  std::vector<RerigVariant> v;
  auto add = [&v](std::string name, std::string description, auto edit) {
    RerigSpec spec;
    edit(spec);
    v.push_back({std::move(name), std::move(description), spec});
  };
  add("names", "Mixamo's joint names", [](RerigSpec& s) { s.naming = Naming::kMixamo; });
  add("bone_lengths", "bones x1.15, arms x0.92, legs x1.06, spine x1.1, head x0.9, each +-5%",
      [](RerigSpec& s) { s.lengths = EvalLengths(); });
  add("twist", "twist joints in and beside the limb chains, three fingers per hand",
      [](RerigSpec& s) { s.twist_in_chain = s.twist_leaves = s.fingers = true; });
  add("a_pose", "arms 45 degrees down at rest", [](RerigSpec& s) { s.rest = RestPose::kAPose; });
  add("bones_along_y", "every bone along +Y in the zero pose", [](RerigSpec& s) { s.rest = RestPose::kBonesAlongY; });
  add("all", "Unreal's names and root, A-pose, the bone lengths, twist and finger joints", [](RerigSpec& s) {
    s.naming = Naming::kUnreal;
    s.rest = RestPose::kAPose;
    s.lengths = EvalLengths();
    s.twist_in_chain = s.twist_leaves = s.fingers = true;
  });
  return v;
}

std::vector<int> Cmu31Takes(const EvalSet& set) {
  std::vector<int> takes;
  for (size_t t = 0; t < set.takes.size(); ++t) {
    if (set.takes[t].cmu31) takes.push_back(static_cast<int>(t));
  }
  return takes;
}

double RerigVariantRun::rank1() const {
  if (outcomes.empty()) return std::numeric_limits<double>::quiet_NaN();
  int hits = 0;
  for (const RerigOutcome& o : outcomes) hits += o.rank == 1;
  return static_cast<double>(hits) / outcomes.size();
}

absl::StatusOr<std::vector<RerigVariantRun>> RunRerigEval(const EvalSet& set, const std::vector<int>& takes,
                                                          const EmbeddedIndex& index,
                                                          const std::vector<RigMap>& rig_maps,
                                                          const std::vector<RerigVariant>& variants,
                                                          const MatchParams& match, int threads,
                                                          const RerigProgressFn& progress) {
  // per take, per variant
  std::vector<std::vector<RerigOutcome>> outcomes(takes.size());
  std::mutex mu;
  int64_t done = 0;
  const absl::Status status = ParallelForStatus(static_cast<int64_t>(takes.size()), threads, [&](int64_t i) {
    absl::Status s = RunTake(set, takes[i], index, rig_maps, variants, match, &outcomes[i]);
    if (progress) {
      std::lock_guard<std::mutex> lock(mu);  // the callback is called from one thread at a time
      progress(++done, static_cast<int64_t>(takes.size()));
    }
    return s;
  });
  if (!status.ok()) return status;
  std::vector<RerigVariantRun> runs;
  for (size_t v = 0; v < variants.size(); ++v) {
    RerigVariantRun run{variants[v].name, variants[v].description, {}};
    for (size_t i = 0; i < takes.size(); ++i) run.outcomes.push_back(outcomes[i][v]);
    runs.push_back(std::move(run));
  }
  return runs;
}

}  // namespace motionsearch
