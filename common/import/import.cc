#include "common/import/import.h"

#include <algorithm>
#include <filesystem>
#include <system_error>

#include "absl/status/status.h"
#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/import/asf_amc_reader.h"
#include "common/import/assimp_reader.h"
#include "common/import/bvh_reader.h"
#include "common/util/quote.h"

namespace motionsearch {
namespace {

namespace fs = std::filesystem;

std::string LowerExtension(const fs::path& path) { return absl::AsciiStrToLower(path.extension().string()); }

bool IsMotionFile(const fs::path& path) {
  const std::string ext = LowerExtension(path);
  return ext == ".bvh" || ext == ".amc" || IsAssimpExtension(ext);
}

// Adds the motion files under `folder`, at any depth.
absl::Status AddFolder(const fs::path& folder, std::vector<std::string>* files) {
  std::error_code ec;
  fs::recursive_directory_iterator it(folder, ec), end;
  for (; !ec && it != end; it.increment(ec)) {
    // Its own error code: a dangling link is skipped, it does not end the listing.
    std::error_code entry_ec;
    if (it->is_regular_file(entry_ec) && IsMotionFile(it->path())) {
      files->push_back(it->path().lexically_normal().string());
    }
  }
  if (ec) return absl::InvalidArgumentError(absl::StrCat(folder.string(), ": cannot list folder: ", ec.message()));
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::string> FindAsfForAmc(const std::string& amc_path) {
  const fs::path amc(amc_path);
  const fs::path folder = amc.parent_path().empty() ? fs::path(".") : amc.parent_path();
  // CMU names trials "SS_TT.amc" after subject SS, whose skeleton is "SS.asf".
  const std::string stem = amc.stem().string();
  const std::string subject = stem.substr(0, stem.find('_'));
  const fs::path named = amc.parent_path() / (subject + ".asf");
  std::error_code ec;
  if (fs::is_regular_file(named, ec)) return named.string();

  std::vector<std::string> asfs;
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
    std::error_code entry_ec;  // a dangling link is skipped, it does not end the listing
    if (it->is_regular_file(entry_ec) && LowerExtension(it->path()) == ".asf") asfs.push_back(it->path().string());
  }
  if (ec) return absl::NotFoundError(absl::StrCat(amc_path, ": cannot list its folder for an ASF: ", ec.message()));
  if (asfs.size() == 1) return asfs[0];
  return absl::NotFoundError(absl::StrCat(amc_path, ": expected ", named.string(),
                                          " or exactly one .asf file in its folder, found ", asfs.size()));
}

absl::StatusOr<std::vector<Motion>> LoadMotions(const std::string& path, const ImportLimits& limits) {
  if (IsAssimpExtension(LowerExtension(path))) return ReadAssimpFile(path, limits);
  absl::StatusOr<Motion> motion = LoadMotion(path, limits);
  if (!motion.ok()) return motion.status();
  std::vector<Motion> motions;
  motions.push_back(*std::move(motion));
  return motions;
}

absl::StatusOr<Motion> OnlyTake(absl::StatusOr<std::vector<Motion>> motions, absl::string_view file) {
  if (!motions.ok()) return motions.status();
  if (motions->size() == 1) return std::move(motions->front());
  std::vector<std::string> ids;
  // Names from the file: bounded, and at most the first ten of them.
  for (size_t i = 0; i < motions->size() && i < 10; ++i) {
    ids.push_back(absl::StrCat("'", QuoteForError((*motions)[i].id, 60), "'"));
  }
  if (motions->size() > 10) ids.push_back("...");
  return absl::InvalidArgumentError(absl::StrCat(file, ": expected one animation (take), found ", motions->size(), ": ",
                                                 absl::StrJoin(ids, ", "), "; split them into one file each"));
}

absl::StatusOr<Motion> LoadMotion(const std::string& path, const ImportLimits& limits) {
  const std::string ext = LowerExtension(path);
  if (ext == ".bvh") return ReadBvhFile(path, limits);
  if (IsAssimpExtension(ext)) return OnlyTake(ReadAssimpFile(path, limits), path);
  if (ext == ".amc") {
    absl::StatusOr<std::string> asf = FindAsfForAmc(path);
    if (!asf.ok()) return asf.status();
    return ReadAsfAmcFiles(*asf, path, kCmuAmcFps, limits);
  }
  return absl::InvalidArgumentError(absl::StrCat(path, ": expected a ", kMotionFileExtensions, " file"));
}

absl::StatusOr<std::vector<std::string>> FindMotionFiles(const std::vector<std::string>& inputs) {
  std::vector<std::string> files;
  for (const std::string& input : inputs) {
    std::error_code ec;
    const fs::file_status status = fs::status(input, ec);
    if (!fs::exists(status)) return absl::NotFoundError(absl::StrCat(input, ": no such file or folder"));
    if (fs::is_directory(status)) {
      if (absl::Status s = AddFolder(input, &files); !s.ok()) return s;
    } else if (IsMotionFile(input)) {
      files.push_back(fs::path(input).lexically_normal().string());
    } else {
      return absl::InvalidArgumentError(absl::StrCat(input, ": expected a ", kMotionFileExtensions, " file, or a folder"));
    }
  }
  std::sort(files.begin(), files.end());
  files.erase(std::unique(files.begin(), files.end()), files.end());
  return files;
}

absl::StatusOr<Motion> ParseMotionFile(absl::string_view name, absl::string_view content, absl::string_view asf_content,
                                       const ImportLimits& limits) {
  const std::string quoted = QuoteForError(name);
  const std::string ext = LowerExtension(fs::path(std::string(name)));
  if (ext == ".bvh") return ParseBvh(content, quoted, limits);
  if (ext == ".amc") {
    if (asf_content.empty()) {
      return absl::InvalidArgumentError(absl::StrCat(quoted, ": an .amc file needs its .asf skeleton in asf_content"));
    }
    return ParseAsfAmc(asf_content, absl::StrCat(quoted, " (asf_content)"), content, quoted, kCmuAmcFps, limits);
  }
  if (IsAssimpExtension(ext)) return OnlyTake(ParseAssimp(content, name, limits), quoted);
  return absl::InvalidArgumentError(absl::StrCat(quoted, ": expected a ", kMotionFileExtensions, " file"));
}

}  // namespace motionsearch
