#include "common/util/progress.h"

#include <gtest/gtest.h>

#include <thread>
#include <vector>

namespace vloc {
namespace {

TEST(Progress, CountsFromThreads) {
  ProgressOptions options;
  options.mode = ProgressOptions::Mode::kSilent;
  Progress progress("work", 4000, options);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&] {
      for (int i = 0; i < 1000; ++i) progress.Tick();
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(progress.done(), 4000u);
  EXPECT_NE(progress.StatusText().find("4000/4000 100%"), std::string::npos)
      << progress.StatusText();
}

TEST(Progress, PlainLinesGoToTheLog) {
  ProgressOptions options;
  options.mode = ProgressOptions::Mode::kLines;
  options.interval_s = 0;  // final line only
  ::testing::internal::CaptureStderr();
  {
    Progress progress("images", 3, options);
    progress.Tick(3);
  }
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("images 3/3 100%"), std::string::npos) << err;
  EXPECT_EQ(err.find('\r'), std::string::npos) << "no carriage returns in logs";
}

TEST(Progress, BarOnTerminal) {
  ProgressOptions options;
  options.mode = ProgressOptions::Mode::kBar;
  ::testing::internal::CaptureStderr();
  {
    Progress progress("queries", 10, options);
    progress.Tick(5);
  }
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("[############............]"), std::string::npos) << err;
}

}  // namespace
}  // namespace vloc
