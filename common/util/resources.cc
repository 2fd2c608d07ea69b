#include "common/util/resources.h"

#include <sys/resource.h>

#ifdef __GLIBC__  // (defined by the system headers above)
#include <malloc.h>
#endif

namespace vloc {

namespace {

int64_t PeakRss(int who) {
  rusage usage{};
  if (getrusage(who, &usage) != 0) return -1;
  return static_cast<int64_t>(usage.ru_maxrss) * 1024;  // Linux reports KiB
}

double Cpu(int who) {
  rusage usage{};
  if (getrusage(who, &usage) != 0) return -1;
  auto seconds = [](const timeval& tv) { return tv.tv_sec + tv.tv_usec * 1e-6; };
  return seconds(usage.ru_utime) + seconds(usage.ru_stime);
}

}  // namespace

int64_t PeakRssBytes() { return PeakRss(RUSAGE_SELF); }
double CpuSeconds() { return Cpu(RUSAGE_SELF); }
int64_t ChildrenPeakRssBytes() { return PeakRss(RUSAGE_CHILDREN); }
double ChildrenCpuSeconds() { return Cpu(RUSAGE_CHILDREN); }

void ReturnFreedMemory() {
#ifdef __GLIBC__
  malloc_trim(0);
#endif
}

}  // namespace vloc
