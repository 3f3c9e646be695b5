// The excerpt experiment behind docs/refinement.md: excerpts of indexed
// takes, cut from their source files and encoded afresh (as an uploaded file
// is), at 1x, 0.75x and 1.33x tempo, searched for their source. Per setting
// it reports how often the source ranks first and in the top 5, and the IoU
// of the source hit's frames with the excerpt's true place; and, for
// choosing K, where the source ranks in its own shard's pattern stage.
//   build/bench/excerpt_eval --index DIR [--rig-map MAP]... [--every N] [--seconds S]
// Takes whose source file cannot be read are skipped, saying so.
#include <algorithm>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "common/body/rig_map.h"
#include "common/eval/excerpts.h"
#include "common/import/import.h"
#include "common/search/searcher.h"

namespace motionsearch {
namespace {

struct Args {
  std::string index;
  std::vector<std::string> rig_maps;
  int every = 4;         // every N-th take long enough
  double seconds = 4;    // excerpt length
};

bool ParseArgs(int argc, char** argv, Args* a) {
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string flag = argv[i], value = argv[i + 1];
    if (flag == "--index") {
      a->index = value;
    } else if (flag == "--rig-map") {
      a->rig_maps.push_back(value);
    } else if (flag == "--every") {
      if (!absl::SimpleAtoi(value, &a->every) || a->every < 1) return false;
    } else if (flag == "--seconds") {
      if (!absl::SimpleAtod(value, &a->seconds) || a->seconds <= 0) return false;
    } else {
      return false;
    }
  }
  return !a->index.empty() && argc % 2 == 1;
}

Motion Excerpt(const Motion& motion, FrameRange frames, double tempo) {
  Motion out = SliceFrames(motion, frames.begin, frames.end);
  out.fps = motion.fps * tempo;  // the same frames played faster or slower
  return out;
}

// The embedded engine's search with a given blend and K: per shard, the
// pattern stage's top K refined (what ShardSearcher::SearchPart does with
// kDefaultScoreBlend and RefineCandidateCount), then merged as the engine
// merges (MergeShardAnswers with the same K).
struct Setting {
  bool refine = true;
  int k = kRefineCandidates;
  ScoreBlend blend = kDefaultScoreBlend;
  double cost_share = kSimilarityCostShare;
};

std::vector<SearchHit> SearchWith(const EmbeddedIndex& index, const EncodedQuery& query, SearchOptions options,
                                  const Setting& setting) {
  const bool refine = setting.refine;
  const int k = setting.k;
  options.refine = false;
  PreparedQuery prepared = PrepareQuery(index.library(), query, options);
  prepared.refine.similarity_scale = setting.cost_share * prepared.refine.unrelated_cost;
  std::vector<ShardAnswer> parts;
  for (const auto& shard : index.shards()) {
    SearchOptions wide = options;
    wide.top_n = refine ? std::max(options.top_n, k) : options.top_n;
    ShardAnswer part;
    part.hits = shard->Search(prepared, wide);
    if (refine) {
      part = RefineCandidates(prepared.refine, std::move(part.hits), options,
                              [&](const std::string& id) { return shard->FindMotion(id); }, setting.blend);
    }
    parts.push_back(std::move(part));
  }
  return MergeShardAnswers(std::move(parts), options.top_n, refine ? k : options.top_n);
}

// Every setting compared: the pattern stage alone, then refinement by
// blend, similarity scale and K.
std::vector<std::pair<std::string, Setting>> Settings() {
  std::vector<std::pair<std::string, Setting>> out;
  out.push_back({"0 pattern stage only", {false}});
  const std::pair<const char*, ScoreBlend> blends[] = {
      {"product", ScoreBlend::kProduct}, {"mean", ScoreBlend::kMean}, {"frame-weighted", ScoreBlend::kFrameWeighted}};
  for (const auto& [name, blend] : blends) {
    for (const double share : {0.25, 0.05, 0.01}) {
      out.push_back({absl::StrFormat("1 %s, share %.2f, K=32", name, share), {true, 32, blend, share}});
    }
  }
  for (const int k : {10, 64}) {
    out.push_back({absl::StrFormat("2 default blend and share, K=%d", k), {true, k, kDefaultScoreBlend, kSimilarityCostShare}});
  }
  return out;
}

struct Tally {
  int queries = 0, first = 0, top5 = 0, iou_half = 0;
  double iou_sum = 0;
  void Add(const std::vector<SearchHit>& hits, const std::string& source, FrameRange truth) {
    ++queries;
    for (size_t i = 0; i < hits.size(); ++i) {
      if (hits[i].motion_id != source) continue;
      first += i == 0;
      top5 += i < 5;
      const double iou = FrameIou(hits[i].frames, truth);
      iou_sum += iou;
      iou_half += iou >= 0.5;
      return;
    }
  }
  void Print(const char* name) const {
    std::printf("%-40s first %5.1f%%  top5 %5.1f%%  IoU>=0.5 %5.1f%%  mean IoU %.3f  (%d queries)\n", name,
                100.0 * first / queries, 100.0 * top5 / queries, 100.0 * iou_half / queries, iou_sum / queries,
                queries);
  }
};

int Run(const Args& args) {
  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> loaded = EmbeddedIndex::Load(args.index);
  if (!loaded.ok()) {
    std::fprintf(stderr, "%s\n", std::string(loaded.status().message()).c_str());
    return 1;
  }
  const EmbeddedIndex& index = **loaded;
  absl::StatusOr<std::vector<RigMap>> rig_maps = ReadRigMapFiles(args.rig_maps);
  if (!rig_maps.ok()) {
    std::fprintf(stderr, "%s\n", std::string(rig_maps.status().message()).c_str());
    return 1;
  }
  std::map<std::string, Tally> tallies;
  std::vector<int> shard_ranks;  // the source's rank in its shard's pattern stage
  int eligible = 0;
  for (const auto& shard : index.shards()) {
    for (const EncodedMotion& m : shard->shard().motions) {
      if (m.info.num_frames < 2 * args.seconds * m.info.fps || eligible++ % args.every != 0) continue;
      absl::StatusOr<Motion> take = LoadMotion(m.info.source_path);
      absl::StatusOr<ResolvedRig> rig = take.ok() ? ResolveRigFor(take->skeleton, *rig_maps)
                                                  : absl::StatusOr<ResolvedRig>(take.status());
      if (!rig.ok()) {
        std::fprintf(stderr, "skipping %s: %s\n", m.info.id.c_str(), std::string(rig.status().message()).c_str());
        continue;
      }
      // An excerpt from the middle of the take.
      const int length = static_cast<int>(args.seconds * take->fps);
      const FrameRange truth{(take->num_frames - length) / 2, (take->num_frames - length) / 2 + length};
      for (const double tempo : {1.0, 0.75, 4.0 / 3.0}) {
        absl::StatusOr<EncodedQuery> query =
            QueryFromMotion(Excerpt(*take, truth, tempo), *rig, index.library(), std::nullopt);
        if (!query.ok()) continue;
        SearchOptions options;
        options.top_n = 10;
        for (const auto& [name, setting] : Settings()) tallies[name].Add(SearchWith(index, *query, options, setting), m.info.id, truth);
        SearchOptions all = options;
        all.top_n = shard->num_motions();
        all.refine = false;
        const std::vector<SearchHit> ranking = shard->Search(*query, all);
        for (size_t i = 0; i < ranking.size(); ++i) {
          if (ranking[i].motion_id == m.info.id) shard_ranks.push_back(static_cast<int>(i));
        }
      }
    }
  }
  if (shard_ranks.empty()) {
    std::fprintf(stderr, "no take long enough, or no source file readable\n");
    return 1;
  }
  std::printf("%zu excerpts of %.1f s (3 tempos each) from %s\n", shard_ranks.size(), args.seconds,
              args.index.c_str());
  for (const auto& [name, t] : tallies) t.Print(name.c_str());
  std::sort(shard_ranks.begin(), shard_ranks.end());
  const auto at = [&](double q) { return shard_ranks[std::min(shard_ranks.size() - 1, size_t(q * shard_ranks.size()))]; };
  std::printf("source's rank in its shard's pattern stage (0 = first): median %d, 90%% %d, 95%% %d, max %d\n", at(0.5),
              at(0.9), at(0.95), shard_ranks.back());
  for (const int k : {10, 32, 64}) {
    const auto within = std::count_if(shard_ranks.begin(), shard_ranks.end(), [k](int r) { return r < k; });
    std::printf("  within the shard's top %d: %.1f%%\n", k, 100.0 * within / shard_ranks.size());
  }
  return 0;
}

}  // namespace
}  // namespace motionsearch

int main(int argc, char** argv) {
  motionsearch::Args args;
  if (!motionsearch::ParseArgs(argc, argv, &args)) {
    std::fprintf(stderr, "usage: excerpt_eval --index DIR [--rig-map MAP]... [--every N] [--seconds S]\n");
    return 2;
  }
  return motionsearch::Run(args);
}
