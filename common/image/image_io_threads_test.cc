// Concurrency of image reads (docs/THREADS.md): OpenImageIO 2.4 crashes when two threads open
// JPEG files that carry an ICC profile at once (upstream issue #3756). These tests open the
// ICC-profile JPEGs of tests/data/icc_jpegs from many threads many times through image_io.h,
// and check every decode against a single-threaded one. Before the open lock in image_io.cc,
// the same reads crashed this binary (SIGSEGV in decode_icc_profile); bench/image/
// oiio_open_race reproduces the unguarded crash rate.

#include <gtest/gtest.h>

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
  for (const auto& entry : fs::directory_iterator(fs::path(VLOC_SOURCE_DIR) / "tests/data/icc_jpegs"))
    if (entry.path().extension() == ".jpg") paths.push_back(entry.path());
  std::sort(paths.begin(), paths.end());
  return paths;
}

TEST(ImageIoThreads, ConcurrentIccJpegReadsAreSafeAndExact) {
  const std::vector<fs::path> paths = IccJpegs();
  ASSERT_GE(paths.size(), 4u);
  std::vector<cv::Mat> reference;
  for (const fs::path& p : paths) reference.push_back(ReadImage(p, ColorMode::kGray));
  const int threads = std::max(8u, 4 * std::thread::hardware_concurrency());
  constexpr int kRounds = 60;
  std::atomic<int> mismatches{0}, reads{0};
  std::vector<std::thread> workers;
  for (int t = 0; t < threads; ++t) {
    workers.emplace_back([&, t] {
      for (int r = 0; r < kRounds; ++r) {
        const size_t i = (t + r) % paths.size();
        const ImageSize size = ReadImageSize(paths[i]);
        const cv::Mat image = ReadImage(paths[i], ColorMode::kGray);
        if (size.width != image.cols || cv::norm(image, reference[i], cv::NORM_INF) != 0)
          ++mismatches;
        ++reads;
      }
    });
  }
  for (std::thread& w : workers) w.join();
  EXPECT_EQ(reads.load(), threads * kRounds);
  EXPECT_EQ(mismatches.load(), 0);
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
