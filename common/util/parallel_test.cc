#include "common/util/parallel.h"

#include <gtest/gtest.h>

#include <atomic>

namespace vloc {
namespace {

TEST(ParallelFor, RunsEveryIndexWhateverTheThreadCount) {
  for (int threads : {0, 1, 2, 7}) {  // 0 = all cores, as ResolveThreads
    std::vector<std::atomic<int>> seen(25);
    ParallelFor(25, threads, [&](int i) { ++seen[i]; });
    for (const auto& s : seen) EXPECT_EQ(s.load(), 1) << threads << " threads";
  }
  ParallelFor(0, 2, [](int) { FAIL() << "no work for n = 0"; });
}

TEST(ParallelFor, RethrowsTheLowestFailingIndex) {
  try {
    ParallelFor(10, 3, [](int i) {
      if (i == 4 || i == 7) throw Error("index " + std::to_string(i));
    });
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "index 4");
  }
}

}  // namespace
}  // namespace vloc
