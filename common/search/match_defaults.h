// The match constants a query uses when it names none: the index's own
// defaults, stored in its folder as query-defaults.json (written by
// `motionsearch tune`, docs/scoring.md), else the built-in ones. Every entry
// point (the CLI, the embedded engine, the coordinator, and through it the
// Python client) reads them from here, so one index answers alike however
// it is asked. Pure functions but for the file I/O; thread-safe.
#ifndef MOTIONSEARCH_COMMON_SEARCH_MATCH_DEFAULTS_H_
#define MOTIONSEARCH_COMMON_SEARCH_MATCH_DEFAULTS_H_

#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/search/scoring.h"

namespace motionsearch {

// Subsequence mode with the paper's constants and salience on (measured on
// the CMU data: docs/scoring.md, "Salience"); mirror search as measured in
// docs/mirror.md, "The default".
MatchParams BuiltInMatchDefaults();
// The paper's constants (0.02, 5, 0.5) in whole-take mode: its reproduction.
MatchParams PaperMatchParams();

// "subsequence" / "whole".
absl::string_view MatchModeName(MatchMode mode);
std::optional<MatchMode> MatchModeFromName(absl::string_view name);

// Checks ranges: max_tolerance and alpha in [0, 1], min_con_num >= 1; and
// that salience is asked for only in subsequence mode.
absl::Status ValidateMatchParams(const MatchParams& params);

// Salience belongs to subsequence mode: where a caller picks whole mode
// without naming salience, the default's salience is dropped rather than
// refused. `salience_named`: the caller set salience itself.
void DropSalienceOutsideSubsequence(bool salience_named, MatchParams* params);

// `index_dir`/query-defaults.json.
std::string MatchDefaultsPath(const std::string& index_dir);
// The index's defaults: BuiltInMatchDefaults() when the folder has no
// query-defaults.json; an error naming the file when it is unreadable or
// malformed (a missing key keeps the built-in value; "mode": "whole"
// without "salience" turns salience off; "mirror": true|false sets mirror
// search).
absl::StatusOr<MatchParams> ReadMatchDefaults(const std::string& index_dir);
// Parses the file's text; `file` names it in errors.
absl::StatusOr<MatchParams> ParseMatchDefaults(absl::string_view text, absl::string_view file);
// Writes the file atomically; `note` (e.g. how tune chose them) is kept in it.
absl::Status WriteMatchDefaults(const std::string& index_dir, const MatchParams& params, absl::string_view note);

}  // namespace motionsearch

#endif  // MOTIONSEARCH_COMMON_SEARCH_MATCH_DEFAULTS_H_
