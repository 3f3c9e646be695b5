#include "common/eval/eval_set.h"

#include <algorithm>
#include <filesystem>
#include <map>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/util/files.h"

namespace motionsearch {

namespace fs = std::filesystem;

absl::StatusOr<std::vector<TsvRow>> ReadTsv(const std::string& path, const std::vector<std::string>& required) {
  absl::StatusOr<std::string> text = ReadFileToString(path, int64_t{1} << 24);
  if (!text.ok()) return text.status();
  std::vector<std::string> lines = absl::StrSplit(*text, '\n', absl::SkipWhitespace());
  if (lines.empty()) return absl::InvalidArgumentError(absl::StrCat(path, ": empty"));
  for (std::string& line : lines) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
  }
  const std::vector<std::string> header = absl::StrSplit(lines[0], '\t');
  for (const std::string& column : required) {
    if (std::find(header.begin(), header.end(), column) == header.end()) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": no column '", column, "'"));
    }
  }
  std::vector<TsvRow> rows;
  for (size_t i = 1; i < lines.size(); ++i) {
    const std::vector<std::string> cells = absl::StrSplit(lines[i], '\t');
    if (cells.size() != header.size()) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ":", i + 1, ": ", cells.size(), " columns, the header has ", header.size()));
    }
    TsvRow row;
    for (size_t c = 0; c < header.size(); ++c) row[header[c]] = cells[c];
    rows.push_back(std::move(row));
  }
  return rows;
}

std::string SubjectOf(const std::string& id) { return id.substr(0, id.find('_')); }

namespace {

// The row naming `source_path`: the longest `file` that is a path suffix of
// it, so that iclone_cc/06_01.bvh is told from a 06_01.bvh at the top.
const TsvRow* RowFor(const std::string& source_path, const std::vector<TsvRow>& rows) {
  const std::string path = "/" + fs::path(source_path).lexically_normal().generic_string();
  const TsvRow* best = nullptr;
  size_t best_size = 0;
  for (const TsvRow& row : rows) {
    const std::string file = "/" + row.at("file");
    if (file.size() > best_size && absl::EndsWith(path, file)) {
      best = &row;
      best_size = file.size();
    }
  }
  return best;
}

}  // namespace

absl::StatusOr<EvalSet> MakeEvalSet(std::vector<MotionInfo> indexed, const std::string& data_dir) {
  const fs::path dir(data_dir);
  absl::StatusOr<std::vector<TsvRow>> manifest = ReadTsv((dir / "manifest.tsv").string(), {"file", "category"});
  if (!manifest.ok()) return manifest.status();
  absl::StatusOr<std::vector<TsvRow>> subset =
      ReadTsv((dir / "subset_5class.tsv").string(), {"file", "skeleton"});
  if (!subset.ok()) return subset.status();
  absl::StatusOr<std::vector<TsvRow>> details =
      ReadTsv((dir / "manifest_details.tsv").string(), {"file", "skeleton"});
  if (!details.ok()) return details.status();
  std::map<std::string, std::string> skeleton_of;
  for (const TsvRow& row : *details) skeleton_of[row.at("file")] = row.at("skeleton");

  std::sort(indexed.begin(), indexed.end(), [](const MotionInfo& a, const MotionInfo& b) { return a.id < b.id; });
  EvalSet set;
  std::map<std::string, int> take_of_file;  // manifest file -> take
  for (const MotionInfo& info : indexed) {
    EvalTake take{info.id, info.source_path, "", SubjectOf(info.id), false, info.fps, info.num_frames};
    if (const TsvRow* row = RowFor(info.source_path, *manifest)) {
      // Load from the data folder, wherever a prebuilt index was built from.
      take.path = (dir / row->at("file")).string();
      take.category = row->at("category");
      const auto sk = skeleton_of.find(row->at("file"));
      take.cmu31 = sk != skeleton_of.end() && sk->second == "CMU31";
      take_of_file[row->at("file")] = static_cast<int>(set.takes.size());
      ++set.category_size[take.category];
    } else {
      set.warnings.push_back(
          absl::StrCat(info.source_path, " is not in manifest.tsv: it counts as a miss for every query"));
    }
    set.takes.push_back(std::move(take));
  }
  for (const TsvRow& row : *subset) {
    if (row.at("skeleton") != "CMU31") continue;
    const auto it = take_of_file.find(row.at("file"));
    if (it == take_of_file.end()) {
      set.warnings.push_back(absl::StrCat(row.at("file"), " of subset_5class.tsv is not in the index: not queried"));
    } else if (set.category_size[set.takes[it->second].category] < 2) {
      set.warnings.push_back(absl::StrCat(row.at("file"), ": no other take of its category is indexed: not queried"));
    } else {
      set.queries.push_back(it->second);
    }
  }
  if (set.queries.empty()) return absl::NotFoundError("no CMU31 take of subset_5class.tsv is in the index");
  return set;
}

std::vector<int> EveryNthQueryPerCategory(const EvalSet& set, int n) {
  std::map<std::string, int> seen;
  std::vector<int> out;
  for (int q : set.queries) {
    if (seen[set.takes[q].category]++ % std::max(1, n) == 0) out.push_back(q);
  }
  return out;
}

}  // namespace motionsearch
