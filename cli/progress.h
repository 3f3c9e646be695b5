// A progress line on stderr: stage, done/total, rate and ETA. On a terminal
// it redraws one line; otherwise it prints a line per tenth of each stage, so
// logs stay short. Thread-compatible: call from one thread at a time.
#ifndef MOTIONSEARCH_CLI_PROGRESS_H_
#define MOTIONSEARCH_CLI_PROGRESS_H_

#include <chrono>
#include <cstdint>
#include <string>

#include "absl/strings/string_view.h"

namespace motionsearch::cli {

class ProgressBar {
 public:
  explicit ProgressBar(bool enabled);
  ~ProgressBar();
  void Update(absl::string_view stage, int64_t done, int64_t total);
  // Ends the current line (before other output).
  void Finish();

 private:
  bool enabled_;
  bool tty_;
  std::string stage_;
  std::chrono::steady_clock::time_point stage_start_;
  int last_tenth_ = -1;
  bool line_open_ = false;
};

}  // namespace motionsearch::cli

#endif  // MOTIONSEARCH_CLI_PROGRESS_H_
