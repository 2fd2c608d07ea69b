#pragma once
// ParallelFor: work(i) for i in [0, n) on up to `threads` threads (0 = all cores, as
// ResolveThreads) pulling the next index; after all finish, the failure of the lowest index (if
// any) is rethrown as Error with its message, so errors do not depend on thread timing.

#include <sched.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <exception>
#include <string>
#include <thread>
#include <vector>

#include "common/util/error.h"

namespace vloc {

// The cores this process may use: a Slurm task's allocation (SLURM_CPUS_PER_TASK, set when the
// job asked for --cpus-per-task), else the CPU affinity mask (cgroups, taskset), else all cores.
inline int AvailableCores() {
  if (const char* slurm = std::getenv("SLURM_CPUS_PER_TASK")) {
    char* end = nullptr;
    const long n = std::strtol(slurm, &end, 10);
    if (end != slurm && *end == '\0' && n > 0 && n < 1 << 16) return static_cast<int>(n);
  }
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof(set), &set) == 0 && CPU_COUNT(&set) > 0) return CPU_COUNT(&set);
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

// A --threads value: itself when positive, else (0) every available core (AvailableCores).
inline int ResolveThreads(int requested) { return requested > 0 ? requested : AvailableCores(); }

template <typename F>
void ParallelFor(int n, int threads, F work) {
  std::atomic<int> next{0};
  std::vector<std::string> errors(std::max(n, 0));
  auto run = [&] {
    for (int i = next++; i < n; i = next++) {
      try {
        work(i);
      } catch (const std::exception& e) {
        errors[i] = e.what();
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < std::min(ResolveThreads(threads), n); ++t) pool.emplace_back(run);
  for (std::thread& t : pool) t.join();
  for (const std::string& e : errors)
    if (!e.empty()) throw Error(e);
}

}  // namespace vloc
