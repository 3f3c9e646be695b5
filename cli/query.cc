// motionsearch query: the most similar takes in an index, or in a cluster,
// to a query motion.
#include <iostream>
#include <optional>

#include <nlohmann/json.hpp>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "common/util/flags.h"
#include "cli/match_flags.h"
#include "cli/query_plan.h"
#include "cli/remote.h"
#include "cli/verbs.h"
#include "common/import/import.h"
#include "common/search/match_defaults.h"
#include "common/search/searcher.h"
#include "common/search/weights.h"
#include "proto/wire.h"

namespace motionsearch::cli {
namespace {

const flags::VerbSpec kSpec = WithMatchFlags({
    "query",
    "(--index DIR | --server HOST:PORT) QUERY [--top N] [--weights NODE=W,...] [--preset NAME]\n"
    "  [--where EXPR]... [--exclude ID]... [--json]\n"
    "  QUERY: --bvh FILE [--frames A:B] | --motion ID [--frames A:B] | --part NODE=SOURCE ...\n"
    "  with --server: [--tls-ca FILE] [--tls-cert FILE --tls-key FILE] [--token-file FILE] [--insecure]",
    "Ranks the takes of an index by similarity to a query motion (the paper's section 4), in this\n"
    "process (--index) or on a cluster's coordinator (--server, which also says how many shards\n"
    "answered and whether the answer is PARTIAL).\n"
    "--bvh takes a .bvh, .amc, .fbx, .glb or .gltf file; --motion a take already in the index, by id; --frames\n"
    "A:B (end exclusive) a part of either. A hybrid query gives each body node its own source:\n"
    "--part upper_body=walk.bvh --part lower_body=motion:16_15@100:400 (SOURCE is FILE or\n"
    "motion:ID, either with an optional @A:B); a part covers its node and every node below it.\n"
    "Presets: upper-body, lower-body, arms, legs. A weight of 0 switches a node off.\n"
    "--where ranks only the takes whose metadata matches (docs/metadata.md): category=kick,\n"
    "performer=135, tag=a,b, duration<5, description~jump; every --where must hold, and the top N\n"
    "is exact among the matching takes.",
    {{"index", "DIR", "the index folder (motionsearch index --out)"},
     {"server", "HOST:PORT", "a cluster's coordinator (motionsearch-coordinator)"},
     {"deadline-ms", "N", "with --server: the call's deadline (default 10000)"},
     {"strict", "", "with --server: fail rather than answer without every shard"},
     {"bvh", "FILE", "query motion file (.bvh, .amc, .fbx, .glb, .gltf)"},
     {"motion", "ID", "query by a take already in the index"},
     {"frames", "A:B", "frame range of the query take (end exclusive)"},
     {"part", "NODE=SOURCE", "one node of a hybrid query; repeatable"},
     {"top", "N", "how many results (default 10)"},
     {"weights", "NODE=W,...", "per-node weights (default 1 each)"},
     {"preset", "NAME", "weights preset: upper-body, lower-body, arms, legs"},
     {"include-self", "", "with --motion, keep the query's own frames in the results (by default hits\n"
                          "overlapping them are left out; the take's other parts can be found)"},
     {"no-refine", "", "rank by the pattern stage alone, without frame-level refinement (docs/refinement.md)"},
     {"rig-map", "MAP", "a rig map file for a query on another rig; repeatable"},
     {"where", "EXPR", "only takes matching FIELD OP VALUE (= != < <= > >= ~, docs/metadata.md); repeatable,\n"
                       "all must hold"},
     {"exclude", "ID", "leave this take out of the results; repeatable"},
     {"mirror", "", "also match the query's left/right mirror image (docs/mirror.md); each hit says\n"
                    "whether the mirror matched. A --motion query is mirrored from its source file"},
     {"no-mirror", "", "match the query as given only (the default is the index's, docs/mirror.md)"},
     {"json", "", "print the results as JSON"}}});

constexpr flags::Failure Fail{"motionsearch query"};

// ---- Flags ----

// The query plan the flags describe; InvalidArgument (exit 2) for bad usage.
absl::StatusOr<QueryPlan> PlanFromFlags(const flags::Args& args) {
  QueryPlan plan;
  const int forms = args.Has("bvh") + args.Has("motion") + args.Has("part");
  if (forms != 1) {
    return absl::InvalidArgumentError("give exactly one query form: --bvh FILE, --motion ID, or --part NODE=SOURCE...");
  }
  if (args.Has("frames") && args.Has("part")) {
    return absl::InvalidArgumentError("--frames goes with --bvh or --motion; use SOURCE@A:B");
  }
  absl::StatusOr<MatchOverrides> match = ParseMatchFlags(args);
  if (!match.ok()) return match.status();
  plan.match = *match;
  if (std::optional<std::string> v = args.Get("top");
      v && (!absl::SimpleAtoi(*v, &plan.options.top_n) || plan.options.top_n < 1 || plan.options.top_n > 100000)) {
    return absl::InvalidArgumentError("--top takes a whole number from 1 to 100000");
  }
  if (std::optional<std::string> v = args.Get("preset")) {
    absl::StatusOr<NodeWeights> w = WeightsPreset(*v);
    if (!w.ok()) return w.status();
    plan.options.weights = *w;
  }
  for (const std::string& w : args.GetAll("weights")) {
    if (absl::Status st = ApplyWeightsText(w, &plan.options.weights); !st.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("--weights: ", st.message()));
    }
  }
  if (absl::Status st = CheckSomeWeight(plan.options.weights); !st.ok()) return st;
  std::optional<FrameRange> range;
  if (std::optional<std::string> v = args.Get("frames")) {
    absl::StatusOr<FrameRange> r = ParseFrameRange(*v);
    if (!r.ok()) return r.status();
    range = *r;
  }
  if (std::optional<std::string> f = args.Get("bvh")) plan.single = QuerySource{false, *f, range};
  if (std::optional<std::string> id = args.Get("motion")) plan.single = QuerySource{true, *id, range};
  for (const std::string& p : args.GetAll("part")) {
    const size_t eq = p.find('=');
    const std::optional<BodyNode> node = eq == std::string::npos ? std::nullopt : NodeFromName(p.substr(0, eq));
    if (!node) return absl::InvalidArgumentError(absl::StrCat("--part: expected NODE=SOURCE with a body node name, found '", p, "'"));
    absl::StatusOr<QuerySource> source = ParseQuerySource(p.substr(eq + 1));
    if (!source.ok()) return source.status();
    plan.parts.emplace_back(*node, *std::move(source));
  }
  // The cluster's rule for hybrid parts (query.h), checked before any file is read.
  if (!plan.parts.empty()) {
    std::vector<BodyNode> nodes;
    for (const auto& part : plan.parts) nodes.push_back(part.first);
    if (absl::Status st = CheckHybridNodes(nodes, "--part"); !st.ok()) return st;
  }
  absl::StatusOr<MotionFilter> filter = ParseFilter(args.GetAll("where"));
  if (!filter.ok()) return absl::InvalidArgumentError(absl::StrCat("--where: ", filter.status().message()));
  plan.options.filter = *std::move(filter);
  plan.options.exclude_ids = args.GetAll("exclude");
  plan.include_self = args.Has("include-self");
  plan.options.refine = !args.Has("no-refine");
  plan.rig_map_paths = args.GetAll("rig-map");
  if (args.Has("mirror") && args.Has("no-mirror")) {
    return absl::InvalidArgumentError("give at most one of --mirror and --no-mirror");
  }
  if (args.Has("mirror")) plan.mirror = true;
  if (args.Has("no-mirror")) plan.mirror = false;
  return plan;
}

// ---- Output, the same for both backends ----

nlohmann::json HitJson(int rank, const SearchHit& h) {
  nlohmann::json nodes;
  for (int n = 0; n < kNumBodyNodes; ++n) nodes[std::string(NodeName(NodeAt(n)))] = h.node_scores[n];
  nlohmann::json j = {{"rank", rank},
                      {"motion_id", h.motion_id},
                      {"source", h.source_path},
                      {"score", h.score},
                      {"frames", {h.frames.begin, h.frames.end}},
                      {"query_frames", {h.query_frames.begin, h.query_frames.end}},
                      {"shard", h.shard},
                      {"mirrored", h.mirrored},
                      {"node_scores", nodes}};
  if (h.frame_similarity) j["frame_similarity"] = *h.frame_similarity;
  if (h.pattern_score) j["pattern_score"] = *h.pattern_score;
  return j;
}

nlohmann::json MatchJson(const MatchParams& m) {
  return {{"mode", std::string(MatchModeName(m.mode))},
          {"max_tolerance", m.max_tolerance},
          {"min_con_num", m.min_con_num},
          {"alpha", m.alpha},
          {"salience", m.salience},
          {"mirror", m.mirror}};
}

nlohmann::json ResultsJson(const std::vector<SearchHit>& hits, int searched, const MatchParams& match) {
  nlohmann::json out = {{"searched", searched}, {"match", MatchJson(match)}, {"results", nlohmann::json::array()}};
  for (size_t i = 0; i < hits.size(); ++i) out["results"].push_back(HitJson(static_cast<int>(i) + 1, hits[i]));
  return out;
}

std::string RangeText(const FrameRange& r) { return absl::StrFormat("%d:%d", r.begin, r.end); }

void PrintHits(const std::vector<SearchHit>& hits, int searched, const MatchParams& match) {
  absl::PrintF(
      "%d results of %d takes (match %s, max-tolerance %g, min-con-num %d, alpha %g, salience %s, mirror %s)\n",
      hits.size(), searched, MatchModeName(match.mode), match.max_tolerance, match.min_con_num, match.alpha,
      match.salience ? "on" : "off", match.mirror ? "on" : "off");
  // A refined hit's score blends its pattern stage's score with its frame
  // similarity (docs/refinement.md): both are shown ("pattern", "similar"),
  // "-" when the hit was not refined.
  absl::PrintF("%4s  %-22s %7s %7s %7s %13s %13s %6s %6s %5s %6s  %s\n", "rank", "motion", "score", "pattern",
               "similar", "frames", "query frames", "upper", "lower", "shard", "mirror", "source");
  const auto part = [](const std::optional<float>& v) { return v ? absl::StrFormat("%.4f", *v) : std::string("-"); };
  for (size_t i = 0; i < hits.size(); ++i) {
    const SearchHit& h = hits[i];
    absl::PrintF("%4d  %-22s %7.4f %7s %7s %13s %13s %6.3f %6.3f %5d %6s  %s\n", i + 1, h.motion_id, h.score,
                 part(h.pattern_score), part(h.frame_similarity), RangeText(h.frames), RangeText(h.query_frames),
                 h.node_scores[NodeIndex(BodyNode::kUpperBody)], h.node_scores[NodeIndex(BodyNode::kLowerBody)],
                 h.shard, h.mirrored ? "yes" : "no", h.source_path);
  }
}

// ---- Embedded: an index folder in this process ----

struct QueryContext {
  const EmbeddedIndex* index;
  std::vector<RigMap> rig_maps;
};

// The query of `source`, or with `mirror` its mirror image. The index keeps
// no motion, only its encoding, so a stored take is mirrored from the file
// it was indexed from (its source path).
absl::StatusOr<EncodedQuery> FromSource(const QueryContext& ctx, const QuerySource& source, bool mirror = false) {
  std::string path = source.name;
  if (source.stored) {
    const EncodedMotion* m = ctx.index->FindMotion(source.name);
    if (m == nullptr) return absl::NotFoundError(absl::StrCat("no motion '", source.name, "' in the index"));
    if (!mirror) return QueryFromEncoded(*m, source.range);
    path = m->info.source_path;
  }
  absl::StatusOr<Motion> motion = LoadMotion(path);
  if (!motion.ok()) {
    if (!source.stored) return motion.status();
    return absl::FailedPreconditionError(absl::StrCat("mirroring stored take '", source.name,
                                                      "' needs the file it was indexed from: ",
                                                      motion.status().message()));
  }
  absl::StatusOr<ResolvedRig> rig = ResolveRigFor(motion->skeleton, ctx.rig_maps);
  if (!rig.ok()) return absl::InvalidArgumentError(absl::StrCat(path, ": ", rig.status().message()));
  return mirror ? MirroredQueryFromMotion(*motion, *rig, ctx.index->library(), source.range)
                : QueryFromMotion(*motion, *rig, ctx.index->library(), source.range);
}

// The mirror image of the plan's query (single or hybrid).
absl::StatusOr<EncodedQuery> MirroredQuery(const QueryContext& ctx, const QueryPlan& plan) {
  if (plan.single) return FromSource(ctx, *plan.single, /*mirror=*/true);
  std::vector<QueryPart> parts;
  std::vector<EncodedQuery> mirrored;
  for (const auto& [node, source] : plan.parts) {
    absl::StatusOr<EncodedQuery> q = FromSource(ctx, source, /*mirror=*/true);
    if (!q.ok()) return q.status();
    parts.push_back({node, {}});
    mirrored.push_back(*std::move(q));
  }
  return HybridQuery(MirrorParts(parts, std::move(mirrored)), FeatureLayoutOf(ctx.index->library()));
}

int RunEmbedded(const std::string& dir, QueryPlan plan, bool json) {
  absl::StatusOr<std::unique_ptr<EmbeddedIndex>> index = EmbeddedIndex::Load(dir);
  if (!index.ok()) return Fail(index.status().message());
  absl::StatusOr<std::vector<RigMap>> rig_maps = ReadRigMapFiles(plan.rig_map_paths);
  if (!rig_maps.ok()) return Fail(rig_maps.status().message());
  QueryContext ctx{index->get(), *std::move(rig_maps)};
  plan.options.match = plan.match.Over((*index)->match_defaults());
  if (plan.mirror) plan.options.match.mirror = *plan.mirror;
  absl::StatusOr<EncodedQuery> query;
  if (plan.single) {
    query = FromSource(ctx, *plan.single);
    if (plan.single->stored && !plan.include_self) {
      plan.options.exclude_regions.push_back(OwnRegion(plan.single->name, plan.single->range));
    }
  } else {
    std::vector<QueryPart> parts;
    for (const auto& [node, source] : plan.parts) {
      absl::StatusOr<EncodedQuery> q = FromSource(ctx, source);
      if (!q.ok()) return Fail(q.status().message());
      parts.push_back({node, *std::move(q)});
    }
    query = HybridQuery(parts, FeatureLayoutOf((*index)->library()));
  }
  if (!query.ok()) return Fail(query.status().message());
  if (plan.options.match.mirror) {
    absl::StatusOr<EncodedQuery> mirrored = MirroredQuery(ctx, plan);
    if (mirrored.ok()) {
      plan.options.mirrored_query = std::make_shared<const EncodedQuery>(*std::move(mirrored));
    } else if (plan.mirror) {
      return Fail(mirrored.status().message());
    } else {
      // Only the index's default asked for it: answer unmirrored, and say so (as the coordinator does).
      absl::FPrintF(stderr, "motionsearch query: mirror search off for this query: %s\n", mirrored.status().message());
      plan.options.match.mirror = false;
    }
  }

  const std::vector<SearchHit> hits = (*index)->Search(*query, plan.options);
  // The takes ranked: with --where, the matching ones, as the cluster counts them.
  int searched = 0;
  for (const auto& shard : (*index)->shards()) searched += shard->num_matching(plan.options.filter);
  if (json) {
    std::cout << ResultsJson(hits, searched, plan.options.match).dump(2) << "\n";
  } else {
    PrintHits(hits, searched, plan.options.match);
  }
  return 0;
}

// ---- Remote: a cluster's coordinator ----

int RunRemote(const RemoteOptions& remote, bool strict, const QueryPlan& plan, bool json) {
  absl::StatusOr<v1::SearchRequest> request = SearchRequestFor(plan, strict);
  if (!request.ok()) return Fail(request.status().message());
  absl::StatusOr<v1::SearchResponse> response = SearchRemote(remote, *request);
  if (!response.ok()) return Fail(response.status().message());
  std::vector<SearchHit> hits;
  for (const v1::SearchHit& h : response->hits()) {
    absl::StatusOr<SearchHit> hit = wire::HitFromWire(h);
    if (!hit.ok()) return Fail(absl::StrCat(remote.server, " sent a malformed result: ", hit.status().message()));
    hits.push_back(*std::move(hit));
  }
  absl::StatusOr<MatchParams> match = wire::MatchFromWire(response->match(), MatchParams{});
  if (!match.ok()) return Fail(absl::StrCat(remote.server, " sent malformed match constants: ", match.status().message()));
  for (const std::string& e : response->shard_errors()) absl::FPrintF(stderr, "motionsearch query: %s\n", e);
  if (json) {
    nlohmann::json out = ResultsJson(hits, response->motions_searched(), *match);
    out["shards_total"] = response->shards_total();
    out["shards_answered"] = response->shards_answered();
    out["partial"] = response->partial();
    out["shard_errors"] = std::vector<std::string>(response->shard_errors().begin(), response->shard_errors().end());
    std::cout << out.dump(2) << "\n";
  } else {
    PrintHits(hits, response->motions_searched(), *match);
    absl::PrintF("shards answered %d of %d%s\n", response->shards_answered(), response->shards_total(),
                 response->partial() ? " PARTIAL" : "");
  }
  return 0;
}

}  // namespace

absl::StatusOr<QuerySource> ParseQuerySource(std::string text) {
  QuerySource source;
  if (const size_t at = text.rfind('@'); at != std::string::npos) {
    absl::StatusOr<FrameRange> r = ParseFrameRange(text.substr(at + 1));
    if (!r.ok()) return r.status();
    source.range = *r;
    text.resize(at);
  }
  constexpr absl::string_view kStored = "motion:";
  source.stored = absl::StartsWith(text, kStored);
  source.name = source.stored ? text.substr(kStored.size()) : text;
  if (source.name.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("expected SOURCE as FILE or motion:ID (then @A:B), found '", text,
                                                   "' with no ", source.stored ? "motion id" : "file name"));
  }
  return source;
}

int RunQuery(const std::vector<std::string>& argv) {
  int exit_code = 0;
  flags::VerbSpec spec = kSpec;
  for (flags::FlagSpec& f : RemoteSecurityFlags()) spec.flags.push_back(std::move(f));
  std::optional<flags::Args> args = flags::ParseOrExit(spec, argv, &exit_code);
  if (!args) return exit_code;
  if (args->Has("index") == args->Has("server")) return Fail("give exactly one of --index DIR and --server HOST:PORT (see --help)", 2);
  if (args->Has("index") && (args->Has("deadline-ms") || args->Has("strict"))) {
    return Fail("--deadline-ms and --strict go with --server", 2);
  }
  absl::StatusOr<QueryPlan> plan = PlanFromFlags(*args);
  if (!plan.ok()) return Fail(plan.status().message(), 2);
  if (std::optional<std::string> dir = args->Get("index")) return RunEmbedded(*dir, *std::move(plan), args->Has("json"));

  RemoteOptions remote;
  remote.server = *args->Get("server");
  if (absl::Status st = RemoteSecurityFromArgs(*args, &remote); !st.ok()) return Fail(st.message(), 2);
  if (std::optional<std::string> v = args->Get("deadline-ms");
      v && (!absl::SimpleAtoi(*v, &remote.deadline_ms) || remote.deadline_ms < 1)) {
    return Fail("--deadline-ms takes a whole number of milliseconds, at least 1", 2);
  }
  return RunRemote(remote, args->Has("strict"), *plan, args->Has("json"));
}

}  // namespace motionsearch::cli
