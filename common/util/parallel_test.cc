#include "common/util/parallel.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <string>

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

TEST(ResolveThreads, FollowsTheSlurmAllocationThenTheAffinityMask) {
  EXPECT_EQ(ResolveThreads(3), 3);
  const char* saved = std::getenv("SLURM_CPUS_PER_TASK");
  const std::string previous = saved ? saved : "";
  ::unsetenv("SLURM_CPUS_PER_TASK");
  cpu_set_t set;
  CPU_ZERO(&set);
  ASSERT_EQ(sched_getaffinity(0, sizeof(set), &set), 0);
  EXPECT_EQ(ResolveThreads(0), CPU_COUNT(&set));
  ::setenv("SLURM_CPUS_PER_TASK", "5", 1);
  EXPECT_EQ(ResolveThreads(0), 5);
  EXPECT_EQ(ResolveThreads(2), 2);  // an explicit --threads wins
  for (const char* bad : {"", "0", "-2", "4x", "many"}) {
    ::setenv("SLURM_CPUS_PER_TASK", bad, 1);
    EXPECT_EQ(ResolveThreads(0), CPU_COUNT(&set)) << "'" << bad << "' is not an allocation";
  }
  if (saved) {
    ::setenv("SLURM_CPUS_PER_TASK", previous.c_str(), 1);
  } else {
    ::unsetenv("SLURM_CPUS_PER_TASK");
  }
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
