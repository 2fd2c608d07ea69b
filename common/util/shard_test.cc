#include "common/util/shard.h"

#include <gtest/gtest.h>

#include <numeric>
#include <set>

#include "common/util/error.h"

namespace vloc {
namespace {

TEST(Shard, ParsesAndFormats) {
  const Shard shard = Shard::Parse("3/8");
  EXPECT_EQ(shard.index, 3);
  EXPECT_EQ(shard.count, 8);
  EXPECT_EQ(shard.ToString(), "3/8");
  EXPECT_EQ(shard.Suffix(), ".shard-3-of-8");
  EXPECT_EQ(Shard::Parse("0/1").Suffix(), "");
}

TEST(Shard, ShardedPathInsertsBeforeExtension) {
  EXPECT_EQ(ShardedPath("out/features.h5", Shard{3, 8}), "out/features.shard-3-of-8.h5");
  EXPECT_EQ(ShardedPath("out/poses", Shard{0, 2}), "out/poses.shard-0-of-2");
  EXPECT_EQ(ShardedPath("out.d/.hidden", Shard{1, 2}), "out.d/.hidden.shard-1-of-2");
  EXPECT_EQ(ShardedPath("out/features.h5", Shard{0, 1}), "out/features.h5");
}

TEST(Shard, RejectsMalformed) {
  for (const char* bad : {"", "3", "8/8", "-1/4", "1/0", "a/b", "1/2/3", " 1/2", "1/ 2"}) {
    EXPECT_THROW(Shard::Parse(bad), UsageError) << bad;
  }
}

TEST(Shard, EveryItemExactlyOnceForNUpTo7) {
  for (size_t size : {0, 1, 2, 5, 7, 13, 100}) {
    for (int n = 1; n <= 7; ++n) {
      std::vector<int> hits(size, 0);
      size_t expected_begin = 0;
      size_t min_len = size, max_len = 0;
      for (int k = 0; k < n; ++k) {
        const auto [begin, end] = ShardRange(size, Shard{k, n});
        EXPECT_EQ(begin, expected_begin) << "contiguous, size " << size << " n " << n;
        expected_begin = end;
        for (size_t i = begin; i < end; ++i) ++hits[i];
        min_len = std::min(min_len, end - begin);
        max_len = std::max(max_len, end - begin);
      }
      EXPECT_EQ(expected_begin, size);
      for (size_t i = 0; i < size; ++i) EXPECT_EQ(hits[i], 1) << "item " << i;
      EXPECT_LE(max_len - min_len, 1u) << "balanced";
    }
  }
}

TEST(Shard, SelectShardSortsFirst) {
  std::vector<std::string> items = {"d", "a", "c", "b", "e"};
  std::set<std::string> all;
  for (int k = 0; k < 3; ++k) {
    for (const std::string& item : SelectShard(items, Shard{k, 3})) {
      EXPECT_TRUE(all.insert(item).second);
    }
  }
  EXPECT_EQ(all.size(), 5u);
  EXPECT_EQ(SelectShard(items, Shard{0, 3}), (std::vector<std::string>{"a"}));
  EXPECT_EQ(SelectShard(items, Shard{2, 3}), (std::vector<std::string>{"d", "e"}));
}

}  // namespace
}  // namespace vloc
