#include "common/util/progress.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "common/util/logging.h"

namespace vloc {
namespace {

std::string Clock(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "--:--";
  const long s = std::lround(seconds);
  char buffer[32];
  if (s >= 3600) {
    std::snprintf(buffer, sizeof(buffer), "%ld:%02ld:%02ld", s / 3600, (s / 60) % 60, s % 60);
  } else {
    std::snprintf(buffer, sizeof(buffer), "%02ld:%02ld", s / 60, s % 60);
  }
  return buffer;
}

}  // namespace

Progress::Progress(std::string label, size_t total, ProgressOptions options)
    : label_(std::move(label)),
      total_(total),
      mode_(options.mode),
      interval_s_(options.interval_s) {
  if (const char* env = std::getenv("VLOC_PROGRESS_INTERVAL")) {
    interval_s_ = std::atof(env);
  }
  if (mode_ == ProgressOptions::Mode::kAuto) {
    mode_ = ::isatty(STDERR_FILENO) ? ProgressOptions::Mode::kBar : ProgressOptions::Mode::kLines;
  }
}

Progress::~Progress() { Finish(); }

std::string Progress::StatusText() const {
  const size_t done = done_.load();
  const double elapsed = timer_.Seconds();
  const double rate = elapsed > 0 ? done / elapsed : 0.0;
  const double eta = rate > 0 && total_ >= done ? (total_ - done) / rate : NAN;
  char buffer[160];
  const int percent = total_ > 0 ? static_cast<int>(100.0 * done / total_) : 100;
  std::snprintf(buffer, sizeof(buffer), "%zu/%zu %d%% %.1f/s elapsed %s ETA %s", done, total_,
                percent, rate, Clock(elapsed).c_str(), Clock(eta).c_str());
  return label_ + " " + buffer;
}

void Progress::Tick(size_t n) {
  done_ += n;
  if (mode_ == ProgressOptions::Mode::kSilent) return;
  const double now = timer_.Seconds();
  const double min_gap = mode_ == ProgressOptions::Mode::kBar ? 0.1 : interval_s_;
  if (min_gap <= 0 || now - last_print_s_ < min_gap) return;
  std::unique_lock<std::mutex> lock(mutex_, std::try_to_lock);
  if (!lock.owns_lock() || finished_ || now - last_print_s_ < min_gap) return;
  last_print_s_ = now;
  Print(false);
}

void Progress::Finish() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (finished_) return;
  finished_ = true;
  if (mode_ != ProgressOptions::Mode::kSilent) Print(true);
}

void Progress::Print(bool final_line) {
  if (mode_ == ProgressOptions::Mode::kLines) {
    VLOC_LOG(Info) << StatusText();
    return;
  }
  constexpr int kWidth = 24;
  const size_t done = done_.load();
  const int filled =
      total_ > 0 ? static_cast<int>(kWidth * std::min<size_t>(done, total_) / total_) : kWidth;
  std::string bar = "[" + std::string(filled, '#') + std::string(kWidth - filled, '.') + "]";
  std::string text = "\r" + label_ + " " + bar + " " + StatusText().substr(label_.size() + 1) +
                     "\x1b[K" + (final_line ? "\n" : "");
  std::fwrite(text.data(), 1, text.size(), stderr);
  std::fflush(stderr);
}

}  // namespace vloc
