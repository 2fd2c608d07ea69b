#pragma once
// Shard selection for per-item stages (docs/ARCHITECTURE.md, "Shards"): `--shard K/N` (0-based K)
// splits the sorted work list into N contiguous ranges; shard K gets
// [floor(size*K/N), floor(size*(K+1)/N)). Every item lands in exactly one shard, and shard
// sizes differ by at most one. SLURM_ARRAY_TASK_ID is mapped to K by the job-array wrapper.

#include <algorithm>
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

namespace vloc {

struct Shard {
  int index = 0;  // K, 0 <= K < N
  int count = 1;  // N >= 1

  // Parses "K/N"; throws UsageError with the accepted form otherwise.
  static Shard Parse(const std::string& text);
  std::string ToString() const;  // "K/N"
  bool IsWhole() const { return count == 1; }
  // Suffix for per-shard outputs: ".shard-K-of-N", empty for the whole list.
  std::string Suffix() const;
};

// "out/features.h5" -> "out/features.shard-3-of-8.h5"; unchanged for the whole list.
std::string ShardedPath(const std::string& path, const Shard& shard);

// Half-open index range [begin, end) of the shard within a list of `size` items.
std::pair<size_t, size_t> ShardRange(size_t size, const Shard& shard);

// The shard's part of `items` after sorting (the input order does not matter).
template <typename T>
std::vector<T> SelectShard(std::vector<T> items, const Shard& shard) {
  std::sort(items.begin(), items.end());
  const auto [begin, end] = ShardRange(items.size(), shard);
  return std::vector<T>(items.begin() + begin, items.begin() + end);
}

}  // namespace vloc
