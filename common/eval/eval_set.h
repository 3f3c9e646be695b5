// The takes and queries of the accuracy experiment (docs/evaluation.md):
// every take of an index, labeled from the data folder's manifest.tsv
// (category), manifest_details.tsv (skeleton) and its id (subject), and the
// category queries, the CMU31 takes of subset_5class.tsv.
// Pure functions over files; thread-safe.
#ifndef MOTIONSEARCH_COMMON_EVAL_EVAL_SET_H_
#define MOTIONSEARCH_COMMON_EVAL_EVAL_SET_H_

#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/index/encoded_motion.h"

namespace motionsearch {

// A tab-separated table with a header line: per row, column name -> cell.
using TsvRow = std::map<std::string, std::string>;
// Reads `path`, checking that every column of `required` is in the header
// and that every row has as many cells as the header.
absl::StatusOr<std::vector<TsvRow>> ReadTsv(const std::string& path, const std::vector<std::string>& required);

// The performer of a take: its id up to the first '_' ("118" of "118_07");
// the whole id when it has none.
std::string SubjectOf(const std::string& id);

struct EvalTake {
  std::string id;        // in the index
  std::string path;      // the file to load, in the data folder
  std::string category;  // "" when manifest.tsv does not list the take
  std::string subject;   // SubjectOf(id)
  bool cmu31 = false;    // on the CMU31 skeleton (manifest_details.tsv)
  double fps = 0;        // the source take's, as the index holds it
  int num_frames = 0;
  double duration_seconds() const { return num_frames > 1 ? (num_frames - 1) / fps : 0; }
};

struct EvalSet {
  std::vector<EvalTake> takes;               // every take of the index, in id order
  std::vector<int> queries;                  // the category queries, indices into takes
  std::map<std::string, int> category_size;  // indexed takes per category
  std::vector<std::string> warnings;         // what was left out, and why
};

// Labels `indexed` (sorted by id or not; the result is in id order) from
// the three tables of `data_dir`. A take the manifest does not list stays
// in (it is a miss for every query); a query whose category has no other
// indexed take is left out. NotFound when no query remains.
absl::StatusOr<EvalSet> MakeEvalSet(std::vector<MotionInfo> indexed, const std::string& data_dir);

// Every n-th query of each category (its 1st, (n+1)-th, ...), in query
// order: a cheaper subset (--fast) that keeps every category with a query.
std::vector<int> EveryNthQueryPerCategory(const EvalSet& set, int n);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_EVAL_EVAL_SET_H_
