// Concurrency of image reads (docs/THREADS.md): OpenImageIO 2.4 crashes when two threads open
// JPEG files that carry an ICC profile at once (upstream issue #3756). These tests open the 48
// ICC-profile JPEGs of tests/data/icc_jpegs (each profile with its own tag names, see
// tests/support/make_icc_jpegs.py) from many threads through image_io.h, and check every decode
// against a single-threaded one. Without the open lock in image_io.cc this test crashed
// (SIGSEGV) in 10 of 10 runs; bench/image/run.sh measures the unguarded crash rate.

#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <thread>
#include <vector>

#include "common/image/image_io.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

std::vector<fs::path> IccJpegs() {
  std::vector<fs::path> paths;
  for (const auto& entry :
       fs::directory_iterator(fs::path(VLOC_SOURCE_DIR) / "tests/data/icc_jpegs"))
    if (entry.path().extension() == ".jpg") paths.push_back(entry.path());
  std::sort(paths.begin(), paths.end());
  return paths;
}

// Every thread opens and decodes every file once, in its own order; returns the number of
// decodes that differ from a single-threaded one.
int ConcurrentReadMismatches(const std::vector<fs::path>& paths) {
  const int threads = std::max(8u, 4 * std::thread::hardware_concurrency());
  const int rounds = static_cast<int>(paths.size());
  std::vector<std::vector<cv::Mat>> decoded(threads, std::vector<cv::Mat>(paths.size()));
  std::vector<std::thread> workers;
  for (int t = 0; t < threads; ++t) {
    workers.emplace_back([&, t] {
      for (int r = 0; r < rounds; ++r) {
        const size_t i = (t * 7 + r) % paths.size();
        if (ReadImageSize(paths[i]).width <= 0) continue;
        decoded[t][i] = ReadImage(paths[i], ColorMode::kGray);
      }
    });
  }
  for (std::thread& w : workers) w.join();
  int mismatches = 0;
  for (size_t i = 0; i < paths.size(); ++i) {
    const cv::Mat reference = ReadImage(paths[i], ColorMode::kGray);
    for (int t = 0; t < threads; ++t)
      if (decoded[t][i].empty() || cv::norm(decoded[t][i], reference, cv::NORM_INF) != 0)
        ++mismatches;
  }
  return mismatches;
}

TEST(ImageIoThreads, ConcurrentIccJpegReadsAreSafeAndExact) {
  // The race is in the first open of each profile (its new tag names are inserted into OIIO's
  // static map then), so each attempt runs in a fresh child process, before anything in it
  // opened the files. Unguarded, one attempt crashed in about half of the runs: six attempts
  // all survive by chance with probability ~1/64.
  const std::vector<fs::path> paths = IccJpegs();
  ASSERT_GE(paths.size(), 40u);
  for (int attempt = 0; attempt < 6; ++attempt) {
    const pid_t child = fork();
    ASSERT_GE(child, 0);
    if (child == 0) _exit(std::min(ConcurrentReadMismatches(paths), 100));
    int status = 0;
    ASSERT_EQ(waitpid(child, &status, 0), child);
    ASSERT_TRUE(WIFEXITED(status)) << "attempt " << attempt << " died with signal "
                                   << (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
    EXPECT_EQ(WEXITSTATUS(status), 0) << "decodes differing from the single-threaded ones";
  }
}

TEST(ImageIoThreads, ConcurrentWritesAndReadsAreSafe) {
  const std::vector<fs::path> paths = IccJpegs();
  const fs::path dir = fs::temp_directory_path() / ("vloc_icc_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::vector<std::thread> workers;
  std::atomic<int> failures{0};
  for (int t = 0; t < 8; ++t) {
    workers.emplace_back([&, t] {
      for (int r = 0; r < 10; ++r) {
        const cv::Mat image = ReadImage(paths[(t + r) % paths.size()]);
        const fs::path out = dir / ("w" + std::to_string(t) + ".jpg");
        WriteImage(out, image, 90);
        if (ReadImage(out).size() != image.size()) ++failures;
      }
    });
  }
  for (std::thread& w : workers) w.join();
  fs::remove_all(dir);
  EXPECT_EQ(failures.load(), 0);
}

}  // namespace
}  // namespace vloc
