#include "cli/progress.h"

#include <unistd.h>

#include <cstdio>

#include "absl/strings/str_format.h"

namespace motionsearch::cli {

ProgressBar::ProgressBar(bool enabled) : enabled_(enabled), tty_(isatty(STDERR_FILENO) != 0) {}

ProgressBar::~ProgressBar() { Finish(); }

void ProgressBar::Update(absl::string_view stage, int64_t done, int64_t total) {
  if (!enabled_ || total <= 0) return;
  const auto now = std::chrono::steady_clock::now();
  if (stage != stage_) {
    Finish();
    stage_ = std::string(stage);
    stage_start_ = now;
    last_tenth_ = -1;
  }
  const double elapsed = std::chrono::duration<double>(now - stage_start_).count();
  const double rate = elapsed > 0 ? done / elapsed : 0;
  const double eta = rate > 0 ? (total - done) / rate : 0;
  const int width = 30;
  const int filled = static_cast<int>(width * done / total);
  const std::string bar = std::string(filled, '#') + std::string(width - filled, '.');
  const std::string line = absl::StrFormat("%-8s [%s] %d/%d  %.1f/s  ETA %.0f s", stage_, bar, done, total, rate, eta);
  if (tty_) {
    absl::FPrintF(stderr, "\r%s\x1b[K", line);
    line_open_ = done < total;
    if (!line_open_) absl::FPrintF(stderr, "\n");
    return;
  }
  const int tenth = static_cast<int>(10 * done / total);
  if (tenth != last_tenth_) {
    last_tenth_ = tenth;
    absl::FPrintF(stderr, "%s\n", line);
  }
}

void ProgressBar::Finish() {
  if (line_open_) absl::FPrintF(stderr, "\n");
  line_open_ = false;
}

}  // namespace motionsearch::cli
