// motionsearch query: the most similar takes in an index to a query motion.
#include <iostream>
#include <optional>

#include <nlohmann/json.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "absl/strings/match.h"
#include "cli/args.h"
#include "cli/match_flags.h"
#include "cli/verbs.h"
#include "common/import/import.h"
#include "common/search/searcher.h"

namespace motionsearch::cli {
namespace {

const VerbSpec kSpec = WithMatchFlags({
    "query",
    "--index DIR QUERY [--top N] [--weights NODE=W,...] [--preset NAME] [--json]\n"
    "  QUERY: --bvh FILE [--frames A:B] | --motion ID [--frames A:B] | --part NODE=SOURCE ...",
    "Ranks the takes of an index by similarity to a query motion (the paper's section 4).\n"
    "--bvh takes a .bvh or .amc file; --motion a take already in the index, by id; --frames\n"
    "A:B (end exclusive) a part of either. A hybrid query gives each body node its own source:\n"
    "--part upper_body=walk.bvh --part lower_body=motion:16_15@100:400 (SOURCE is FILE or\n"
    "motion:ID, either with an optional @A:B); a part covers its node and every node below it.\n"
    "Presets: upper-body, lower-body, arms, legs. A weight of 0 switches a node off.",
    {{"index", "DIR", "the index folder (motionsearch index --out)"},
     {"bvh", "FILE", "query motion file (.bvh or .amc)"},
     {"motion", "ID", "query by a take already in the index"},
     {"frames", "A:B", "frame range of the query take (end exclusive)"},
     {"part", "NODE=SOURCE", "one node of a hybrid query; repeatable"},
     {"top", "N", "how many results (default 10)"},
     {"weights", "NODE=W,...", "per-node weights (default 1 each)"},
     {"preset", "NAME", "weights preset: upper-body, lower-body, arms, legs"},
     {"include-self", "", "with --motion, keep the query's own take in the results"},
     {"rig-map", "MAP", "a rig map file for a query on another rig; repeatable"},
     {"json", "", "print the results as JSON"}}});

int Fail(absl::string_view message, int code = 1) {
  absl::FPrintF(stderr, "motionsearch query: %s\n", message);
  return code;
}

// Sets every node at or below one of `roots` to 1 and all others to 0.
std::array<float, kNumBodyNodes> OnlyBelow(std::initializer_list<BodyNode> roots) {
  std::array<float, kNumBodyNodes> w{};
  for (int n = 0; n < kNumBodyNodes; ++n) {
    for (std::optional<BodyNode> a = NodeAt(n); a; a = NodeParent(*a)) {
      if (std::find(roots.begin(), roots.end(), *a) != roots.end()) w[n] = 1;
    }
  }
  return w;
}

absl::StatusOr<std::array<float, kNumBodyNodes>> Preset(const std::string& name) {
  if (name == "upper-body") return OnlyBelow({BodyNode::kUpperBody});
  if (name == "lower-body") return OnlyBelow({BodyNode::kLowerBody});
  if (name == "arms") return OnlyBelow({BodyNode::kLeftArmHand, BodyNode::kRightArmHand});
  if (name == "legs") return OnlyBelow({BodyNode::kLeftLegFoot, BodyNode::kRightLegFoot});
  return absl::InvalidArgumentError(absl::StrCat("unknown preset '", name, "' (upper-body, lower-body, arms, legs)"));
}

absl::Status ApplyWeights(const std::string& text, std::array<float, kNumBodyNodes>* weights) {
  for (absl::string_view item : absl::StrSplit(text, ',', absl::SkipEmpty())) {
    const std::pair<std::string, std::string> kv = absl::StrSplit(item, absl::MaxSplits('=', 1));
    const std::optional<BodyNode> node = NodeFromName(kv.first);
    float w = 0;
    if (!node) return absl::InvalidArgumentError(absl::StrCat("--weights: unknown body node '", kv.first, "'"));
    if (!absl::SimpleAtof(kv.second, &w) || !(w >= 0) || w > 1e6) {
      return absl::InvalidArgumentError(absl::StrCat("--weights: expected ", kv.first, "=W with W >= 0, found '", item, "'"));
    }
    (*weights)[NodeIndex(*node)] = w;
  }
  return absl::OkStatus();
}

struct QueryContext {
  const EmbeddedIndex* index;
  std::vector<RigMap> rig_maps;
};

absl::StatusOr<EncodedQuery> FromFile(const QueryContext& ctx, const std::string& path,
                                      const std::optional<FrameRange>& range) {
  absl::StatusOr<Motion> motion = LoadMotion(path);
  if (!motion.ok()) return motion.status();
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, ctx.rig_maps);
  if (!rig.ok()) return absl::InvalidArgumentError(absl::StrCat(path, ": ", rig.status().message()));
  return QueryFromMotion(*motion, *rig, ctx.index->library(), range);
}

absl::StatusOr<EncodedQuery> FromStored(const QueryContext& ctx, const std::string& id,
                                        const std::optional<FrameRange>& range) {
  const EncodedMotion* m = ctx.index->FindMotion(id);
  if (m == nullptr) return absl::NotFoundError(absl::StrCat("no motion '", id, "' in the index"));
  return QueryFromEncoded(*m, range);
}

// SOURCE of --part: FILE or motion:ID, with an optional @A:B.
absl::StatusOr<EncodedQuery> FromSource(const QueryContext& ctx, std::string source) {
  std::optional<FrameRange> range;
  if (const size_t at = source.rfind('@'); at != std::string::npos) {
    absl::StatusOr<FrameRange> r = ParseFrameRange(source.substr(at + 1));
    if (!r.ok()) return r.status();
    range = *r;
    source.resize(at);
  }
  constexpr absl::string_view kStored = "motion:";
  if (absl::StartsWith(source, kStored)) return FromStored(ctx, source.substr(kStored.size()), range);
  return FromFile(ctx, source, range);
}

nlohmann::json HitJson(int rank, const SearchHit& h) {
  nlohmann::json nodes;
  for (int n = 0; n < kNumBodyNodes; ++n) nodes[std::string(NodeName(NodeAt(n)))] = h.node_scores[n];
  return {{"rank", rank},         {"motion_id", h.motion_id}, {"source", h.source_path},
          {"score", h.score},     {"frames", {h.frames.begin, h.frames.end}}, {"shard", h.shard},
          {"node_scores", nodes}};
}

void PrintHits(const std::vector<SearchHit>& hits, int searched) {
  absl::PrintF("%d results of %d takes\n", hits.size(), searched);
  absl::PrintF("%4s  %-22s %9s %13s %9s %9s %5s  %s\n", "rank", "motion", "score", "frames", "upper", "lower", "shard",
               "source");
  for (size_t i = 0; i < hits.size(); ++i) {
    const SearchHit& h = hits[i];
    absl::PrintF("%4d  %-22s %9.4f %13s %9.4f %9.4f %5d  %s\n", i + 1, h.motion_id, h.score,
                 absl::StrFormat("%d:%d", h.frames.begin, h.frames.end), h.node_scores[NodeIndex(BodyNode::kUpperBody)],
                 h.node_scores[NodeIndex(BodyNode::kLowerBody)], h.shard, h.source_path);
  }
}

}  // namespace

int RunQuery(const std::vector<std::string>& argv) {
  absl::StatusOr<Args> args = Args::Parse(kSpec, argv);
  if (!args.ok()) return Fail(args.status().message(), 2);
  if (args->help()) {
    std::cout << HelpText(kSpec);
    return 0;
  }
  if (!args->positional().empty()) return Fail(absl::StrCat("unexpected argument '", args->positional()[0], "'"), 2);
  const std::optional<std::string> dir = args->Get("index");
  if (!dir) return Fail("--index DIR is required (see --help)", 2);
  const int forms = args->Has("bvh") + args->Has("motion") + args->Has("part");
  if (forms != 1) return Fail("give exactly one query form: --bvh FILE, --motion ID, or --part NODE=SOURCE...", 2);
  if (args->Has("frames") && args->Has("part")) return Fail("--frames goes with --bvh or --motion; use SOURCE@A:B", 2);

  SearchOptions options;
  if (absl::Status st = ParseMatchFlags(*args, &options.match); !st.ok()) return Fail(st.message(), 2);
  if (std::optional<std::string> v = args->Get("top");
      v && (!absl::SimpleAtoi(*v, &options.top_n) || options.top_n < 1 || options.top_n > 100000)) {
    return Fail("--top takes a whole number from 1 to 100000", 2);
  }
  if (std::optional<std::string> v = args->Get("preset")) {
    absl::StatusOr<std::array<float, kNumBodyNodes>> w = Preset(*v);
    if (!w.ok()) return Fail(w.status().message(), 2);
    options.weights = *w;
  }
  for (const std::string& w : args->GetAll("weights")) {
    if (absl::Status st = ApplyWeights(w, &options.weights); !st.ok()) return Fail(st.message(), 2);
  }
  std::optional<FrameRange> range;
  if (std::optional<std::string> v = args->Get("frames")) {
    absl::StatusOr<FrameRange> r = ParseFrameRange(*v);
    if (!r.ok()) return Fail(r.status().message(), 2);
    range = *r;
  }

  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::Load(*dir);
  if (!index.ok()) return Fail(index.status().message());
  QueryContext ctx{index->get(), {}};
  for (const std::string& path : args->GetAll("rig-map")) {
    absl::StatusOr<RigMap> map = ReadRigMapFile(path);
    if (!map.ok()) return Fail(map.status().message());
    ctx.rig_maps.push_back(*std::move(map));
  }
  absl::StatusOr<EncodedQuery> query;
  if (std::optional<std::string> f = args->Get("bvh")) {
    query = FromFile(ctx, *f, range);
  } else if (std::optional<std::string> id = args->Get("motion")) {
    query = FromStored(ctx, *id, range);
    if (!args->Has("include-self")) options.exclude_ids.push_back(*id);
  } else {
    std::vector<QueryPart> parts;
    for (const std::string& p : args->GetAll("part")) {
      const size_t eq = p.find('=');
      const std::optional<BodyNode> node = eq == std::string::npos ? std::nullopt : NodeFromName(p.substr(0, eq));
      if (!node) return Fail(absl::StrCat("--part: expected NODE=SOURCE with a body node name, found '", p, "'"), 2);
      absl::StatusOr<EncodedQuery> q = FromSource(ctx, p.substr(eq + 1));
      if (!q.ok()) return Fail(q.status().message());
      parts.push_back({*node, *std::move(q)});
    }
    query = HybridQuery(parts);
  }
  if (!query.ok()) return Fail(query.status().message());

  const std::vector<SearchHit> hits = (*index)->Search(*query, options);
  if (args->Has("json")) {
    nlohmann::json out = {{"searched", (*index)->num_motions()}, {"results", nlohmann::json::array()}};
    for (size_t i = 0; i < hits.size(); ++i) out["results"].push_back(HitJson(static_cast<int>(i) + 1, hits[i]));
    std::cout << out.dump(2) << "\n";
  } else {
    PrintHits(hits, (*index)->num_motions());
  }
  return 0;
}

}  // namespace motionsearch::cli
