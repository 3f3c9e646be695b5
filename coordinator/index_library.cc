#include "coordinator/index_library.h"

#include <cstdio>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/index/generations.h"

namespace motionsearch::coordinator {

absl::StatusOr<IndexLibrary> LoadIndexLibrary(const std::string& dir, std::shared_ptr<const PatternLibrary> known) {
  absl::StatusOr<std::vector<int64_t>> numbers = ListGenerations(dir);
  if (!numbers.ok()) return numbers.status();
  absl::Status last = absl::NotFoundError(absl::StrCat(dir, ": no generation reads"));
  for (int64_t n : *numbers) {
    absl::StatusOr<Generation> g = ReadGeneration((std::filesystem::path(dir) / GenerationFileName(n)).string());
    if (!g.ok()) {
      last = g.status();
      continue;  // a torn newest commit: the one before it is the index
    }
    if (known != nullptr && known->id() == g->library_id) return IndexLibrary{g->number, std::move(known)};
    absl::StatusOr<PatternLibrary> library =
        PatternLibrary::Load((std::filesystem::path(dir) / g->library_file).string());
    if (!library.ok()) return library.status();
    if (library->id() != g->library_id) {
      return absl::DataLossError(absl::StrCat(dir, ": generation ", g->number, " names library ", g->library_id,
                                              ", but ", g->library_file, " holds ", library->id()));
    }
    return IndexLibrary{g->number, std::make_shared<const PatternLibrary>(*std::move(library))};
  }
  return last;
}

LibraryFollower::LibraryFollower(std::string dir, std::shared_ptr<const PatternLibrary> current,
                                 std::chrono::milliseconds interval,
                                 std::function<void(std::shared_ptr<const PatternLibrary>)> on_switch)
    : dir_(std::move(dir)),
      on_switch_(std::move(on_switch)),
      current_(std::move(current)),
      thread_(interval, [this] { CheckOnce(); }, /*low_priority=*/false) {}

void LibraryFollower::CheckOnce() {
  absl::StatusOr<IndexLibrary> next = LoadIndexLibrary(dir_, current_);
  if (!next.ok()) {
    if (std::string(next.status().message()) != last_error_) {
      last_error_ = std::string(next.status().message());
      absl::FPrintF(stderr, "motionsearch-coordinator: library %s keeps serving: %s\n", current_->id(), last_error_);
    }
  } else if (next->library != current_) {
    absl::FPrintF(stderr, "motionsearch-coordinator: generation %d switches to library %s\n", next->generation,
                  next->library->id());
    current_ = next->library;
    on_switch_(current_);
    last_error_.clear();
  }
}

}  // namespace motionsearch::coordinator
