#pragma once
// Progress of long loops (docs/ARCHITECTURE.md, "Progress"). On a terminal (stderr is a TTY) a live
// bar "extract [#####.....] 120/400 30% 12.3/s ETA 00:23" is redrawn at most 10 times a second;
// otherwise (logs, job arrays) a plain line is printed every `interval_s` seconds and at the
// end. Tick() may be called from several threads.

#include <atomic>
#include <cstddef>
#include <mutex>
#include <string>

#include "common/util/resources.h"

namespace vloc {

struct ProgressOptions {
  // Seconds between plain progress lines when stderr is not a terminal; the environment
  // variable VLOC_PROGRESS_INTERVAL overrides the default. <= 0 prints only the final line.
  double interval_s = 30.0;
  // Force a mode instead of detecting the terminal (tests).
  enum class Mode { kAuto, kBar, kLines, kSilent } mode = Mode::kAuto;
};

class Progress {
 public:
  Progress(std::string label, size_t total, ProgressOptions options = ProgressOptions());
  ~Progress();  // calls Finish()
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void Tick(size_t n = 1);
  // Prints the final state once; later calls do nothing.
  void Finish();
  size_t done() const { return done_.load(); }

  // "label 120/400 30% 12.3/s ETA 00:23" (no bar), exposed for tests.
  std::string StatusText() const;

 private:
  void Print(bool final_line);

  std::string label_;
  size_t total_;
  ProgressOptions::Mode mode_;
  double interval_s_;
  std::atomic<size_t> done_{0};
  std::mutex mutex_;
  WallTimer timer_;
  double last_print_s_ = 0.0;
  bool finished_ = false;
};

}  // namespace vloc
