#pragma once
// Wall-clock timing and memory use of the running process, for provenance and benchmarks.

#include <chrono>
#include <cstdint>

namespace vloc {

class WallTimer {
 public:
  WallTimer() : start_(std::chrono::steady_clock::now()) {}
  void Restart() { start_ = std::chrono::steady_clock::now(); }
  double Seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  std::chrono::steady_clock::time_point start_;
};

// Peak resident set size of this process so far, in bytes (getrusage ru_maxrss).
int64_t PeakRssBytes();
// User + system CPU time of this process so far, in seconds.
double CpuSeconds();
// The same of the child processes it ran and waited for (COLMAP): the largest child's peak,
// and their CPU time summed. Without children, 0.
int64_t ChildrenPeakRssBytes();
double ChildrenCpuSeconds();

// Hands the pages of freed heap blocks back to the system (glibc's malloc_trim; a no-op
// elsewhere). free() keeps blocks below 32 MB in the heap, so a process that frees many of
// them while it allocates a large block keeps both resident.
void ReturnFreedMemory();

}  // namespace vloc
