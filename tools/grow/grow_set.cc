#include "tools/grow/grow_set.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <system_error>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_replace.h"
#include "absl/strings/str_split.h"
#include "absl/types/span.h"
#include "common/import/bvh_reader.h"
#include "common/import/bvh_writer.h"
#include "common/import/import.h"
#include "common/util/files.h"
#include "common/util/parallel.h"
#include "tools/grow/variation.h"

namespace motionsearch::grow {
namespace {

namespace fs = std::filesystem;

constexpr int64_t kMaxManifestBytes = int64_t{64} << 20;
constexpr char kListName[] = "variants.tsv";

// --- Inputs ---

using Manifest = absl::flat_hash_map<std::string, std::string>;  // file -> category

absl::StatusOr<int> ColumnIndex(const std::vector<std::string>& header, absl::string_view name,
                                const std::string& path) {
  const auto it = std::find(header.begin(), header.end(), name);
  if (it == header.end()) return absl::InvalidArgumentError(absl::StrCat(path, ": header has no '", name, "' column"));
  return static_cast<int>(it - header.begin());
}

// The manifest.tsv in `folder`, or an empty one when there is none.
absl::StatusOr<Manifest> ReadManifest(const fs::path& folder) {
  const std::string path = (folder / "manifest.tsv").string();
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return Manifest{};
  absl::StatusOr<std::string> text = ReadFileToString(path, kMaxManifestBytes);
  if (!text.ok()) return text.status();
  std::vector<std::string> lines = absl::StrSplit(*text, '\n');
  for (std::string& line : lines) {
    if (!line.empty() && line.back() == '\r') line.pop_back();  // CRLF files
  }
  const std::vector<std::string> header = absl::StrSplit(lines[0], '\t');
  absl::StatusOr<int> file_column = ColumnIndex(header, "file", path);
  absl::StatusOr<int> category_column = ColumnIndex(header, "category", path);
  if (!file_column.ok()) return file_column.status();
  if (!category_column.ok()) return category_column.status();
  Manifest manifest;
  for (size_t i = 1; i < lines.size(); ++i) {
    if (lines[i].empty()) continue;
    const std::vector<std::string> fields = absl::StrSplit(lines[i], '\t');
    if (static_cast<int>(fields.size()) <= std::max(*file_column, *category_column)) {
      return absl::InvalidArgumentError(absl::StrCat(path, ":", i + 1, ": ", fields.size(), " columns, header has ",
                                                     header.size()));
    }
    manifest[fields[*file_column]] = fields[*category_column];
  }
  return manifest;
}

bool IsBvh(const fs::path& path) { return absl::AsciiStrToLower(path.extension().string()) == ".bvh"; }

// "iclone_cc/06_01.bvh" -> "iclone_cc-06_01": unique per input folder, and a
// plain file name.
std::string SourceId(const fs::path& relative) {
  return absl::StrReplaceAll(fs::path(relative).replace_extension().generic_string(), {{"/", "-"}});
}

// Adds the BVH takes of one input (a file or a folder) to `takes`.
absl::Status AddInput(const std::string& input, std::vector<SourceTake>* takes, std::vector<std::string>* notes) {
  absl::StatusOr<std::vector<std::string>> files = FindMotionFiles({input});
  if (!files.ok()) return files.status();
  std::error_code ec;
  const bool folder = fs::is_directory(input, ec);
  fs::path base = fs::path(input).lexically_normal();
  if (folder && base.filename().empty()) base = base.parent_path();  // "dir/" -> "dir"
  if (!folder) base = base.parent_path();
  absl::StatusOr<Manifest> manifest = ReadManifest(base.empty() ? fs::path(".") : base);
  if (!manifest.ok()) return manifest.status();
  int skipped = 0;
  for (const std::string& file : *files) {
    if (!IsBvh(file)) {
      if (!folder) return absl::InvalidArgumentError(absl::StrCat(input, ": not a BVH file; only BVH takes are grown"));
      ++skipped;
      continue;
    }
    const fs::path relative = folder ? fs::path(file).lexically_relative(base) : fs::path(file).filename();
    SourceTake take;
    take.id = SourceId(relative);
    take.path = file;
    if (const auto it = manifest->find(relative.generic_string()); it != manifest->end()) take.category = it->second;
    takes->push_back(std::move(take));
  }
  if (skipped > 0) notes->push_back(absl::StrCat(input, ": skipped ", skipped, " motion file(s) that are not BVH"));
  return absl::OkStatus();
}

absl::StatusOr<std::vector<SourceTake>> CollectTakes(const std::vector<std::string>& inputs,
                                                     std::vector<std::string>* notes) {
  std::vector<SourceTake> takes;
  for (const std::string& input : inputs) {
    if (absl::Status s = AddInput(input, &takes, notes); !s.ok()) return s;
  }
  if (takes.empty()) return absl::InvalidArgumentError("no BVH takes found in the inputs");
  std::sort(takes.begin(), takes.end(), [](const SourceTake& a, const SourceTake& b) { return a.id < b.id; });
  for (size_t i = 1; i < takes.size(); ++i) {
    if (takes[i].id == takes[i - 1].id) {
      return absl::InvalidArgumentError(absl::StrCat("two takes have the source id '", takes[i].id, "': ",
                                                     takes[i - 1].path, " and ", takes[i].path));
    }
  }
  return takes;
}

// One note per reason, naming the takes (a rig's takes share their reason).
void NoteUnmirrored(const std::vector<SourceTake>& takes, const std::vector<std::string>& reasons,
                    std::vector<std::string>* notes) {
  std::vector<std::pair<std::string, std::vector<std::string>>> groups;  // reason, ids; in take order
  for (size_t i = 0; i < takes.size(); ++i) {
    if (reasons[i].empty()) continue;
    auto it = std::find_if(groups.begin(), groups.end(), [&](const auto& g) { return g.first == reasons[i]; });
    if (it == groups.end()) it = groups.insert(groups.end(), {reasons[i], {}});
    it->second.push_back(takes[i].id);
  }
  for (const auto& [reason, ids] : groups) {
    notes->push_back(
        absl::StrCat("never mirrored (", ids.size(), " take(s): ", absl::StrJoin(ids, ", "), "): ", reason));
  }
}

// Reads each take once for what planning needs: length, rate, symmetry.
absl::Status ScanTakes(int threads, std::vector<SourceTake>* takes, std::vector<std::string>* notes) {
  std::vector<std::string> unmirrored_reasons(takes->size());
  absl::Status s = ParallelForStatus(static_cast<int>(takes->size()), threads, [&](int i) {
    SourceTake& take = (*takes)[i];
    absl::StatusOr<Motion> motion = ReadBvhFile(take.path);
    if (!motion.ok()) return motion.status();
    if (motion->num_frames < 1) return absl::InvalidArgumentError(absl::StrCat(take.path, ": has no frames"));
    take.frames = motion->num_frames;
    take.fps = motion->fps;
    const absl::Status symmetric = CheckMirrorSymmetric(motion->skeleton);
    take.can_mirror = symmetric.ok();
    unmirrored_reasons[i] = std::string(symmetric.message());
    return absl::OkStatus();
  });
  NoteUnmirrored(*takes, unmirrored_reasons, notes);
  return s;
}

// --- Planning ---

PlannedVariant PlanVariant(const std::vector<SourceTake>& takes, int source, int number, uint64_t seed) {
  const SourceTake& take = takes[source];
  PlannedVariant v;
  v.source = source;
  v.number = number;
  v.spec = DrawVariantSpec(VariantSeed(seed, take.id, number), take.can_mirror && number % 2 == 1);
  v.frames = WarpedFrameCount(v.spec.warp, take.fps, take.frames);
  v.file = absl::StrFormat("%s__v%03d.bvh", take.id, number);
  return v;
}

// Variant r of every take in turn, r = 0, 1, ..., until the budget is met;
// returned grouped by take, in variant order.
std::vector<PlannedVariant> PlanVariants(const std::vector<SourceTake>& takes, int64_t target_frames,
                                         uint64_t seed) {
  std::vector<PlannedVariant> plan;
  int64_t total = 0;
  for (int round = 0; total < target_frames; ++round) {
    for (int s = 0; s < static_cast<int>(takes.size()) && total < target_frames; ++s) {
      plan.push_back(PlanVariant(takes, s, round, seed));
      total += plan.back().frames;
    }
  }
  std::stable_sort(plan.begin(), plan.end(),
                   [](const PlannedVariant& a, const PlannedVariant& b) { return a.source < b.source; });
  return plan;
}

// --- Output ---

absl::Status CheckOutputDir(const std::string& dir, bool force) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) return absl::OkStatus();
  if (!fs::is_directory(dir, ec)) return absl::InvalidArgumentError(absl::StrCat(dir, ": exists and is not a folder"));
  if (!force && !fs::is_empty(dir, ec)) {
    return absl::FailedPreconditionError(
        absl::StrCat(dir, ": folder is not empty; use --force to write into it anyway"));
  }
  return absl::OkStatus();
}

// Adds up finished files and reports them, one thread at a time.
class ProgressTracker {
 public:
  ProgressTracker(int files, int64_t frames, const std::function<void(const GrowProgress&)>& report)
      : report_(report) {
    progress_.files_total = files;
    progress_.frames_total = frames;
  }
  void FileDone(int frames, int64_t bytes) {
    std::lock_guard<std::mutex> lock(mutex_);
    ++progress_.files_done;
    progress_.frames_done += frames;
    bytes_ += bytes;
    if (report_) report_(progress_);
  }
  int64_t bytes() const { return bytes_; }

 private:
  const std::function<void(const GrowProgress&)>& report_;
  std::mutex mutex_;
  GrowProgress progress_;
  int64_t bytes_ = 0;
};

// Writes the variants of one take, reading the take once.
absl::Status WriteVariantsOf(const SourceTake& take, absl::Span<const PlannedVariant> variants, const fs::path& dir,
                             ProgressTracker* tracker) {
  absl::StatusOr<Motion> source = ReadBvhFile(take.path);
  if (!source.ok()) return source.status();
  for (const PlannedVariant& v : variants) {
    absl::StatusOr<Motion> variant = MakeVariant(*source, v.spec);
    if (!variant.ok()) return variant.status();
    if (variant->num_frames != v.frames) {
      return absl::InternalError(absl::StrCat(take.path, ": changed while being grown (variant ", v.file, " has ",
                                              variant->num_frames, " frames, planned ", v.frames, ")"));
    }
    const fs::path path = dir / v.file;
    if (absl::Status s = WriteBvhFile(*variant, path.string()); !s.ok()) return s;
    std::error_code ec;
    const uintmax_t bytes = fs::file_size(path, ec);
    if (ec) return absl::InternalError(absl::StrCat(path.string(), ": cannot stat the written file: ", ec.message()));
    tracker->FileDone(v.frames, static_cast<int64_t>(bytes));
  }
  return absl::OkStatus();
}

std::string VariantsTsv(const std::vector<SourceTake>& takes, const std::vector<PlannedVariant>& plan) {
  std::string out =
      "file\tsource_id\tsource_category\tmirror\tspeed_factor\twarp_amplitude_s\tnoise_amplitude_deg\tframes\tseed\t"
      "warp_period_s\theight_scale\n";
  for (const PlannedVariant& v : plan) {
    const SourceTake& take = takes[v.source];
    absl::StrAppendFormat(&out, "%s\t%s\t%s\t%s\t%.6f\t%.6f\t%.6f\t%d\t%d\t%.6f\t%.6f\n", v.file, take.id,
                          take.category, v.spec.mirror ? "yes" : "no", v.spec.warp.speed, v.spec.warp.amplitude_s,
                          v.spec.noise.amplitude_deg, v.frames, v.spec.seed, v.spec.warp.period_s,
                          v.spec.noise.height_scale);
  }
  return out;
}

// Temporary file, then rename, so a reader never sees half a list.
absl::Status WriteTextFile(const fs::path& path, const std::string& text) {
  const fs::path temp = fs::path(path).concat(".tmp");
  {
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
    out.close();
    if (!out) return absl::InternalError(absl::StrCat("cannot write ", temp.string()));
  }
  std::error_code ec;
  fs::rename(temp, path, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot rename ", temp.string(), " to ", path.string(), ": ",
                                                  ec.message()));
  return absl::OkStatus();
}

absl::Status CheckOptions(const GrowOptions& o) {
  if (o.inputs.empty()) return absl::InvalidArgumentError("no inputs: name BVH files or folders");
  if (o.out_dir.empty()) return absl::InvalidArgumentError("no output folder given");
  if (o.target_frames < 1 || o.target_frames > kMaxTargetFrames) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame budget must be 1 to ", kMaxTargetFrames, ", got ", o.target_frames));
  }
  if (o.threads < 1 || o.threads > kMaxThreads) {
    return absl::InvalidArgumentError(absl::StrCat("threads must be 1 to ", kMaxThreads, ", got ", o.threads));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<GrowPlan> PlanGrowSet(const std::vector<std::string>& inputs, int64_t target_frames, uint64_t seed,
                                     int threads) {
  if (inputs.empty()) return absl::InvalidArgumentError("no inputs: name BVH files or folders");
  if (target_frames < 1 || target_frames > kMaxTargetFrames) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame budget must be 1 to ", kMaxTargetFrames, ", got ", target_frames));
  }
  if (threads < 1 || threads > kMaxThreads) {
    return absl::InvalidArgumentError(absl::StrCat("threads must be 1 to ", kMaxThreads, ", got ", threads));
  }
  GrowPlan plan;
  absl::StatusOr<std::vector<SourceTake>> takes = CollectTakes(inputs, &plan.notes);
  if (!takes.ok()) return takes.status();
  if (absl::Status s = ScanTakes(threads, &*takes, &plan.notes); !s.ok()) return s;
  plan.variants = PlanVariants(*takes, target_frames, seed);
  for (const PlannedVariant& v : plan.variants) plan.frames += v.frames;
  plan.takes = *std::move(takes);
  return plan;
}

absl::StatusOr<GrowSummary> GrowSet(const GrowOptions& options,
                                    const std::function<void(const GrowProgress&)>& progress) {
  if (absl::Status s = CheckOptions(options); !s.ok()) return s;
  if (absl::Status s = CheckOutputDir(options.out_dir, options.force); !s.ok()) return s;
  absl::StatusOr<GrowPlan> planned = PlanGrowSet(options.inputs, options.target_frames, options.seed, options.threads);
  if (!planned.ok()) return planned.status();
  GrowSummary summary;
  summary.notes = planned->notes;
  const std::vector<SourceTake>* takes = &planned->takes;
  const std::vector<PlannedVariant>& plan = planned->variants;
  summary.frames = planned->frames;
  // One unit of work per take: its variants, contiguous in the plan.
  std::vector<absl::Span<const PlannedVariant>> units;
  for (size_t begin = 0, end; begin < plan.size(); begin = end) {
    for (end = begin; end < plan.size() && plan[end].source == plan[begin].source;) ++end;
    units.push_back(absl::MakeConstSpan(plan).subspan(begin, end - begin));
  }

  std::error_code ec;
  fs::create_directories(options.out_dir, ec);
  if (ec) return absl::InternalError(absl::StrCat(options.out_dir, ": cannot create folder: ", ec.message()));
  ProgressTracker tracker(static_cast<int>(plan.size()), summary.frames, progress);
  absl::Status written = ParallelForStatus(static_cast<int>(units.size()), options.threads, [&](int u) {
    return WriteVariantsOf((*takes)[units[u].front().source], units[u], options.out_dir, &tracker);
  });
  if (!written.ok()) return written;
  const std::string list = VariantsTsv(*takes, plan);
  if (absl::Status s = WriteTextFile(fs::path(options.out_dir) / kListName, list); !s.ok()) return s;

  summary.sources = static_cast<int>(takes->size());
  summary.files = static_cast<int>(plan.size());
  summary.bytes = tracker.bytes() + static_cast<int64_t>(list.size());
  return summary;
}

}  // namespace motionsearch::grow
