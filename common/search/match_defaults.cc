#include "common/search/match_defaults.h"

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/files.h"

namespace motionsearch {
namespace {

// Mirror search by default: see docs/mirror.md, "The default", for the
// figures that decided it.
constexpr bool kBuiltInMirror = false;

}  // namespace

MatchParams BuiltInMatchDefaults() {
  MatchParams p;
  p.mode = MatchMode::kSubsequence;
  p.salience = true;  // measured on the CMU data: docs/scoring.md, "Salience"
  p.mirror = kBuiltInMirror;
  return p;
}

MatchParams PaperMatchParams() {
  MatchParams p;
  p.max_tolerance = 0.02f;
  p.min_con_num = 5;
  p.alpha = 0.5f;
  p.mode = MatchMode::kWhole;
  p.salience = false;
  p.mirror = false;
  return p;
}

absl::string_view MatchModeName(MatchMode mode) { return mode == MatchMode::kWhole ? "whole" : "subsequence"; }

std::optional<MatchMode> MatchModeFromName(absl::string_view name) {
  if (name == "subsequence") return MatchMode::kSubsequence;
  if (name == "whole") return MatchMode::kWhole;
  return std::nullopt;
}

absl::Status ValidateMatchParams(const MatchParams& p) {
  if (!(p.max_tolerance >= 0 && p.max_tolerance <= 1)) {
    return absl::InvalidArgumentError(absl::StrCat("max_tolerance must be from 0 to 1, found ", p.max_tolerance));
  }
  if (!(p.alpha >= 0 && p.alpha <= 1)) {
    return absl::InvalidArgumentError(absl::StrCat("alpha must be from 0 to 1, found ", p.alpha));
  }
  if (p.min_con_num < 1) {
    return absl::InvalidArgumentError(absl::StrCat("min_con_num must be at least 1, found ", p.min_con_num));
  }
  if (p.salience && p.mode != MatchMode::kSubsequence) {
    return absl::InvalidArgumentError("salience applies to subsequence mode only, not to whole mode");
  }
  return absl::OkStatus();
}

void DropSalienceOutsideSubsequence(bool salience_named, MatchParams* params) {
  if (!salience_named && params->mode != MatchMode::kSubsequence) params->salience = false;
}

std::string MatchDefaultsPath(const std::string& index_dir) {
  return (std::filesystem::path(index_dir) / "query-defaults.json").string();
}

absl::StatusOr<MatchParams> ParseMatchDefaults(absl::string_view text, absl::string_view file) {
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  const auto bad = [&](absl::string_view what) {
    return absl::InvalidArgumentError(absl::StrCat(file, ": ", what));
  };
  if (!j.is_object()) return bad("expected a JSON object of match constants");
  MatchParams p = BuiltInMatchDefaults();
  bool salience_named = false;
  for (const auto& [key, value] : j.items()) {
    if (key == "mode") {
      const std::optional<MatchMode> mode = value.is_string() ? MatchModeFromName(value.get<std::string>()) : std::nullopt;
      if (!mode) return bad("\"mode\" must be \"subsequence\" or \"whole\"");
      p.mode = *mode;
    } else if (key == "max_tolerance" || key == "alpha") {
      if (!value.is_number()) return bad(absl::StrCat("\"", key, "\" must be a number"));
      (key == "alpha" ? p.alpha : p.max_tolerance) = value.get<float>();
    } else if (key == "min_con_num") {
      if (!value.is_number_integer()) return bad("\"min_con_num\" must be an integer");
      p.min_con_num = value.get<int>();
    } else if (key == "salience") {
      if (!value.is_boolean()) return bad("\"salience\" must be true or false");
      p.salience = value.get<bool>();
      salience_named = true;
    } else if (key == "mirror") {
      if (!value.is_boolean()) return bad("\"mirror\" must be true or false");
      p.mirror = value.get<bool>();
    } else if (key != "note") {
      return bad(absl::StrCat("unknown key \"", key,
                              "\" (expected mode, max_tolerance, min_con_num, alpha, salience, mirror, note)"));
    }
  }
  DropSalienceOutsideSubsequence(salience_named, &p);
  if (absl::Status st = ValidateMatchParams(p); !st.ok()) return bad(st.message());
  return p;
}

absl::StatusOr<MatchParams> ReadMatchDefaults(const std::string& index_dir) {
  const std::string path = MatchDefaultsPath(index_dir);
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return BuiltInMatchDefaults();
  absl::StatusOr<std::string> text = ReadFileToString(path, int64_t{1} << 16);
  if (!text.ok()) return text.status();
  return ParseMatchDefaults(*text, path);
}

namespace {

// The float as the shortest decimal that reads back to it (0.08, not
// 0.07999999821186066), so the file reads as it was meant.
double ShortestDecimal(float x) {
  for (int digits = 1; digits < 10; ++digits) {
    const double d = std::stod(absl::StrFormat("%.*g", digits, x));
    if (static_cast<float>(d) == x) return d;
  }
  return x;
}

}  // namespace

absl::Status WriteMatchDefaults(const std::string& index_dir, const MatchParams& params, absl::string_view note) {
  if (absl::Status st = ValidateMatchParams(params); !st.ok()) return st;
  nlohmann::json j = {{"mode", std::string(MatchModeName(params.mode))},
                      {"max_tolerance", ShortestDecimal(params.max_tolerance)},
                      {"min_con_num", params.min_con_num},
                      {"alpha", ShortestDecimal(params.alpha)},
                      {"salience", params.salience},
                      {"mirror", params.mirror}};
  if (!note.empty()) j["note"] = std::string(note);
  return WriteFileAtomically(MatchDefaultsPath(index_dir), j.dump(2) + "\n");
}

}  // namespace motionsearch
