#pragma once
// ParallelFor: work(i) for i in [0, n) on up to `threads` threads (0 = all cores, as
// ResolveThreads) pulling the next index; after all finish, the failure of the lowest index (if
// any) is rethrown as Error with its message, so errors do not depend on thread timing.

#include <algorithm>
#include <atomic>
#include <exception>
#include <string>
#include <thread>
#include <vector>

#include "common/util/error.h"

namespace vloc {

// A --threads value: itself when positive, else (0) all cores.
inline int ResolveThreads(int requested) {
  return requested > 0 ? requested
                       : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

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
