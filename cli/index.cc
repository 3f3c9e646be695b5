// motionsearch index: build a pattern library and N shard indexes from
// motion files and folders, with progress on stderr and a summary set beside
// the paper's Tables 1-3.
#include <cmath>
#include <iostream>
#include <optional>
#include <thread>

#include <nlohmann/json.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/flags.h"
#include "cli/progress.h"
#include "cli/verbs.h"
#include "common/import/import.h"
#include "common/index/index_builder.h"

namespace motionsearch::cli {
namespace {

const flags::VerbSpec kSpec = {
    "index",
    "--out DIR [--shards N] [--params FILE] [--features KIND] [--library-sample-frames N] [--rig-map MAP]... "
    "[--metadata FILE] [--threads T]\n"
    "  [--skip-bad] [--json] INPUT...",
    "Builds the pattern library and N disjoint shard indexes from motion files and folders\n"
    "(recursively: *.bvh, *.amc with their .asf, *.fbx, *.glb, *.gltf). Files that fail to read or map stop the\n"
    "build with a list of them, unless --skip-bad leaves them out (and lists them).\n"
    "--metadata gives each take its description, category, performer, tags and attributes from a TSV\n"
    "(header row) or JSON sidecar whose rows name takes by `file` (01_01.bvh) or `id`, as CMU's\n"
    "manifest.tsv does (docs/metadata.md).",
    {{"out", "DIR", "the index folder to write (created; an index there is replaced)"},
     {"shards", "N", "number of shard indexes (default 1)"},
     {"params", "FILE", "index parameters as JSON (docs/calibration.md); defaults otherwise"},
     {"features", "KIND", "joint_angles or bone_directions (docs/features.md); overrides --params"},
     {"library-sample-frames", "N",
      "fit the library on a sample of takes of about N canonical frames (docs/scale.md); overrides --params"},
     {"rig-map", "MAP", "a rig map file, complete or partial; most rigs need none (docs/rig-map.md); repeatable"},
     {"metadata", "FILE", "per-take metadata: a TSV or JSON sidecar (docs/metadata.md)"},
     {"threads", "T", "worker threads (default: all cores)"},
     {"skip-bad", "", "leave out files that cannot be indexed instead of failing"},
     {"quiet", "", "no progress on stderr"},
     {"json", "", "print the summary as JSON"}}};

// The paper's Table 1 (average segment frames ± sd) for the nodes it lists.
struct PaperSegmentLength {
  BodyNode node;
  double mean, sd;
};
constexpr PaperSegmentLength kPaperTable1[] = {
    {BodyNode::kHead, 18.32, 2.32},     {BodyNode::kLeftHand, 8.43, 6.43}, {BodyNode::kLeftArm, 11.39, 6.54},
    {BodyNode::kRightArm, 12.75, 7.34}, {BodyNode::kTorso, 13.43, 5.65},   {BodyNode::kRightLeg, 11.24, 5.12},
    {BodyNode::kLeftFoot, 6.75, 5.35},  {BodyNode::kRightFoot, 6.05, 5.88}};
// The paper's Table 2: pattern counts per node for its 68k- and 556k-frame sets.
constexpr int kPaperTable2[kNumBodyNodes][2] = {{315, 447}, {196, 314}, {282, 402}, {86, 167},  {242, 356}, {213, 372},
                                                {301, 441}, {288, 408}, {42, 102},  {121, 256}, {133, 275}, {277, 645},
                                                {116, 308}, {234, 667}, {115, 245}, {392, 778}, {123, 272}, {342, 802}};

std::optional<PaperSegmentLength> PaperLength(BodyNode n) {
  for (const PaperSegmentLength& p : kPaperTable1) {
    if (p.node == n) return p;
  }
  return std::nullopt;
}

double Mb(int64_t bytes) { return bytes / 1e6; }

void PrintSummary(const IndexBuildReport& r, const IndexBuildOptions& options, const std::string& out) {
  const double total = r.import_seconds + r.library_seconds + r.encode_seconds + r.write_seconds;
  absl::PrintF("indexed %d motions (%d frames, %.1f MB of motion files) into %s\n", r.motions, r.source_frames,
               Mb(r.source_bytes), out);
  absl::PrintF("library %s (%s features), %d shard(s):", r.library_id, FeatureKindName(options.params.features),
               options.num_shards);
  for (int n : r.shard_motions) absl::PrintF(" %d", n);
  absl::PrintF(" motions\n");
  absl::PrintF("library fitted on %d of %d takes (%d of %d canonical frames; budget %d, docs/scale.md)\n",
               r.sample_takes, r.motions, r.sample_frames, r.canonical_frames, options.params.library_sample_frames);
  absl::PrintF("time: import %.1f s, library %.1f s, encode %.1f s, write %.1f s; total %.1f s on %d threads\n",
               r.import_seconds, r.library_seconds, r.encode_seconds, r.write_seconds, total, options.threads);
  for (const std::string& s : r.skipped) absl::PrintF("skipped: %s\n", s);
  for (const std::string& s : r.renamed) absl::PrintF("id: %s (file stems collide)\n", s);
  if (!options.metadata.path.empty()) {
    absl::PrintF("metadata: %d of %d takes described by %s\n", r.with_metadata, r.motions, options.metadata.path);
  }
  // A sidecar for a whole repository names many takes an index of part of it lacks: the first
  // lines here, every one in --json.
  constexpr size_t kShownWarnings = 20;
  for (size_t i = 0; i < std::min(r.metadata_warnings.size(), kShownWarnings); ++i) {
    absl::PrintF("metadata warning: %s\n", r.metadata_warnings[i]);
  }
  if (r.metadata_warnings.size() > kShownWarnings) {
    absl::PrintF("metadata warning: ... and %d more (--json lists them all)\n",
                 r.metadata_warnings.size() - kShownWarnings);
  }

  absl::PrintF("\nper node (segment lengths in frames at %g fps; paper's Table 1 beside; patterns beside its Table 2\n"
               "for its 68k- and 556k-frame sets; this set has %d frames at %g fps)\n",
               options.params.canonical_fps, r.canonical_frames, options.params.canonical_fps);
  absl::PrintF("%-15s %5s %9s %15s %15s %8s %12s %7s %9s\n", "node", "level", "segments", "length", "paper T1",
               "patterns", "paper T2", "dims", "error deg");
  for (int i = 0; i < kNumBodyNodes; ++i) {
    const BodyNode n = NodeAt(i);
    const NodeBuildStats& s = r.library.nodes[i];
    const std::optional<PaperSegmentLength> p = PaperLength(n);
    absl::PrintF("%-15s %5d %9d %15s %15s %8d %12s %3d/%-3d %9.1f\n", NodeName(n), NodeLevel(n), s.segments,
                 absl::StrFormat("%.2f ± %.2f", s.mean_length, s.sd_length),
                 p ? absl::StrFormat("%.2f ± %.2f", p->mean, p->sd) : "-", s.patterns,
                 absl::StrFormat("%d / %d", kPaperTable2[i][0], kPaperTable2[i][1]), s.frame_dims, s.segment_dims,
                 s.max_error_degrees);
  }
  absl::PrintF("\nsizes beside the paper's Table 3 (its 68k / 1.77M-frame sets):\n");
  absl::PrintF("  pattern library  %8.2f MB   (paper MPL 0.45 / 4.28 MB)\n", Mb(r.library_bytes));
  absl::PrintF("  pattern lists    %8.2f MB   (paper MPIL 0.37 / 18.6 MB)\n", Mb(r.shard_bytes));
  absl::PrintF("  dissimilarity    derived from the patterns on load (paper PDM 0.72 / 49.9 MB)\n");
  absl::PrintF("  build time       %8.1f s    (paper 2 / 121 min)\n", total);
}

nlohmann::json SummaryJson(const IndexBuildReport& r, const IndexBuildOptions& options, const std::string& out) {
  nlohmann::json nodes = nlohmann::json::array();
  for (int i = 0; i < kNumBodyNodes; ++i) {
    const NodeBuildStats& s = r.library.nodes[i];
    nodes.push_back({{"node", std::string(NodeName(NodeAt(i)))},
                     {"level", NodeLevel(NodeAt(i))},
                     {"segments", s.segments},
                     {"mean_length", s.mean_length},
                     {"sd_length", s.sd_length},
                     {"clustered_segments", s.clustered_segments},
                     {"patterns", s.patterns},
                     {"paper_patterns", {kPaperTable2[i][0], kPaperTable2[i][1]}},
                     {"frame_dims", s.frame_dims},
                     {"segment_dims", s.segment_dims},
                     {"kmeans_steps", s.kmeans_steps},
                     {"max_error_degrees", s.max_error_degrees},
                     {"seconds", s.seconds}});
  }
  return {{"out", out},
          {"library_id", r.library_id},
          {"features", std::string(FeatureKindName(options.params.features))},
          {"motions", r.motions},
          {"source_frames", r.source_frames},
          {"canonical_frames", r.canonical_frames},
          {"source_bytes", r.source_bytes},
          {"library_sample", {{"takes", r.sample_takes}, {"canonical_frames", r.sample_frames},
                              {"budget", options.params.library_sample_frames}}},
          {"shards", r.shard_motions},
          {"skipped", r.skipped},
          {"renamed", r.renamed},
          {"with_metadata", r.with_metadata},
          {"metadata_warnings", r.metadata_warnings},
          {"library_bytes", r.library_bytes},
          {"shard_bytes", r.shard_bytes},
          {"seconds",
           {{"import", r.import_seconds}, {"library", r.library_seconds}, {"encode", r.encode_seconds},
            {"write", r.write_seconds}}},
          {"threads", options.threads},
          {"nodes", nodes}};
}

constexpr flags::Failure Fail{"motionsearch index"};

}  // namespace

int RunIndex(const std::vector<std::string>& argv) {
  int exit_code = 0;
  std::optional<flags::Args> args = flags::ParseOrExit(kSpec, argv, &exit_code, /*allow_positional=*/true);
  if (!args) return exit_code;
  const std::optional<std::string> out = args->Get("out");
  if (!out) return Fail("--out DIR is required (see --help)", 2);
  if (args->positional().empty()) return Fail("name at least one INPUT file or folder", 2);
  IndexBuildOptions options;
  options.threads = std::max(1u, std::thread::hardware_concurrency());
  if (std::optional<std::string> v = args->Get("shards"); v && (!absl::SimpleAtoi(*v, &options.num_shards) ||
                                                                options.num_shards < 1 || options.num_shards > 4096)) {
    return Fail("--shards takes a whole number from 1 to 4096", 2);
  }
  if (std::optional<std::string> v = args->Get("threads");
      v && (!absl::SimpleAtoi(*v, &options.threads) || options.threads < 1 || options.threads > 256)) {
    return Fail("--threads takes a whole number from 1 to 256", 2);
  }
  if (std::optional<std::string> v = args->Get("params")) {
    absl::StatusOr<IndexParams> params = ReadIndexParamsFile(*v);
    if (!params.ok()) return Fail(params.status().message());
    options.params = *params;
  }
  if (std::optional<std::string> v = args->Get("features")) {
    std::optional<FeatureKind> kind = FeatureKindFromName(*v);
    if (!kind) return Fail(absl::StrCat("--features takes joint_angles or bone_directions (found '", *v, "')"), 2);
    options.params.features = *kind;
  }
  if (std::optional<std::string> v = args->Get("library-sample-frames")) {
    if (!absl::SimpleAtoi(*v, &options.params.library_sample_frames)) {
      return Fail(absl::StrCat("--library-sample-frames takes a whole number (found '", *v, "')"), 2);
    }
    if (absl::Status st = ValidateIndexParams(options.params); !st.ok()) return Fail(st.message(), 2);
  }
  absl::StatusOr<std::vector<RigMap>> rig_maps = ReadRigMapFiles(args->GetAll("rig-map"));
  if (!rig_maps.ok()) return Fail(rig_maps.status().message());
  options.rig_maps = *std::move(rig_maps);
  options.skip_bad_files = args->Has("skip-bad");
  if (std::optional<std::string> v = args->Get("metadata")) {
    absl::StatusOr<MetadataTable> table = ReadMetadataSidecar(*v);
    if (!table.ok()) return Fail(table.status().message());
    options.metadata = *std::move(table);
  }
  absl::StatusOr<std::vector<std::string>> files = FindMotionFiles(args->positional());
  if (!files.ok()) return Fail(files.status().message());
  if (files->empty()) return Fail(absl::StrCat("no motion files (", kMotionFileExtensions, ") found in the inputs"));

  ProgressBar bar(!args->Has("quiet"));
  options.progress = [&bar](absl::string_view stage, int64_t done, int64_t total) { bar.Update(stage, done, total); };
  absl::StatusOr<IndexBuildReport> report = BuildIndex(*files, *out, options);
  bar.Finish();
  if (!report.ok()) return Fail(report.status().message());
  if (args->Has("json")) {
    std::cout << SummaryJson(*report, options, *out).dump(2) << "\n";
  } else {
    PrintSummary(*report, options, *out);
  }
  return 0;
}

}  // namespace motionsearch::cli
