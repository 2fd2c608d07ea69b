#include "common/util/shard.h"

#include <cstdlib>

#include "common/util/error.h"

namespace vloc {
namespace {

bool ParseNonNegative(const std::string& text, long* value) {
  if (text.empty() || text.size() > 9) return false;
  for (char c : text) {
    if (c < '0' || c > '9') return false;
  }
  *value = std::strtol(text.c_str(), nullptr, 10);
  return true;
}

}  // namespace

Shard Shard::Parse(const std::string& text) {
  const size_t slash = text.find('/');
  long k = -1, n = -1;
  if (slash == std::string::npos || !ParseNonNegative(text.substr(0, slash), &k) ||
      !ParseNonNegative(text.substr(slash + 1), &n) || n < 1 || k >= n) {
    throw UsageError("invalid shard '" + text +
                     "': expected K/N with 0 <= K < N (0-based), e.g. --shard 0/4");
  }
  return Shard{static_cast<int>(k), static_cast<int>(n)};
}

std::string Shard::ToString() const { return std::to_string(index) + "/" + std::to_string(count); }

std::string Shard::Suffix() const {
  if (IsWhole()) return "";
  return ".shard-" + std::to_string(index) + "-of-" + std::to_string(count);
}

std::string ShardedPath(const std::string& path, const Shard& shard) {
  const size_t slash = path.rfind('/');
  const size_t dot = path.rfind('.');
  const bool has_extension =
      dot != std::string::npos && (slash == std::string::npos || dot > slash + 1);
  if (!has_extension) return path + shard.Suffix();
  return path.substr(0, dot) + shard.Suffix() + path.substr(dot);
}

std::pair<size_t, size_t> ShardRange(size_t size, const Shard& shard) {
  const auto n = static_cast<unsigned long long>(shard.count);
  const auto k = static_cast<unsigned long long>(shard.index);
  const auto s = static_cast<unsigned long long>(size);
  return {static_cast<size_t>(s * k / n), static_cast<size_t>(s * (k + 1) / n)};
}

}  // namespace vloc
