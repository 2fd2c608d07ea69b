#include "common/matching/knn.h"

#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace vloc {
namespace {

namespace fs = std::filesystem;

DescriptorRows RandomRows(int n, int dims, std::mt19937* rng) {
  std::uniform_real_distribution<float> u(0, 1);
  DescriptorRows r(n, dims);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < dims; ++j) r(i, j) = u(*rng) * u(*rng);
  return r;
}

class SavedKnnIndex : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("vloc_knn_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

// A loaded index answers as the one saved (the same trees, not only the same neighbours), and
// one that does not fit — other data, other parameters, damaged or missing bytes — is refused
// with a reason before FLANN reads it.
TEST_F(SavedKnnIndex, LoadsWhatWasSavedAndRefusesWhatDoesNotFit) {
  std::mt19937 rng(5);
  const DescriptorRows reference = RandomRows(3000, 32, &rng);
  const DescriptorRows queries = RandomRows(200, 32, &rng);
  const KnnIndex::Params params;
  const KnnIndex built(reference, params);
  const fs::path path = dir_ / "model.flann";
  built.Save(path);
  ASSERT_TRUE(fs::exists(path));
  for (const auto& e : fs::directory_iterator(dir_))  // no temporaries left behind
    EXPECT_EQ(e.path().filename(), "model.flann");

  std::string why;
  const std::unique_ptr<KnnIndex> loaded = KnnIndex::Load(reference, params, path, &why);
  ASSERT_TRUE(loaded) << why;
  // A few checks: the approximate search depends on the trees, so equal results at low checks
  // mean equal trees.
  std::vector<int> bi, li;
  std::vector<float> bd, ld;
  built.Search(queries, 3, 16, &bi, &bd);
  loaded->Search(queries, 3, 16, &li, &ld);
  EXPECT_EQ(bi, li);
  EXPECT_EQ(bd, ld);

  DescriptorRows other = reference;
  other(1234, 7) += 0.5f;
  EXPECT_FALSE(KnnIndex::Load(other, params, path, &why));
  EXPECT_NE(why.find("over other data"), std::string::npos) << why;
  const DescriptorRows fewer = reference.topRows(2999);
  EXPECT_FALSE(KnnIndex::Load(fewer, params, path, &why));
  EXPECT_NE(why.find("over other data"), std::string::npos) << why;
  KnnIndex::Params wider = params;
  wider.branching = 32;
  EXPECT_FALSE(KnnIndex::Load(reference, wider, path, &why));
  EXPECT_NE(why.find("other parameters"), std::string::npos) << why;

  EXPECT_FALSE(KnnIndex::Load(reference, params, dir_ / "absent.flann", &why));
  EXPECT_NE(why.find("no index"), std::string::npos) << why;

  // One byte of the trees flipped, then the file cut short, then not an index at all.
  const std::string bytes = [&] {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }();
  auto write = [&](const std::string& b) {
    std::ofstream(path, std::ios::binary | std::ios::trunc) << b;
  };
  std::string flipped = bytes;
  flipped[flipped.size() - 100] ^= 0x20;
  write(flipped);
  EXPECT_FALSE(KnnIndex::Load(reference, params, path, &why));
  EXPECT_NE(why.find("damaged"), std::string::npos) << why;
  write(bytes.substr(0, bytes.size() / 2));
  EXPECT_FALSE(KnnIndex::Load(reference, params, path, &why));
  EXPECT_NE(why.find("damaged"), std::string::npos) << why;
  write(bytes.substr(0, 5));
  EXPECT_FALSE(KnnIndex::Load(reference, params, path, &why));
  EXPECT_NE(why.find("not a vloc index"), std::string::npos) << why;
  write("VLOCKNN\n" + std::string(8, '\xff'));
  EXPECT_FALSE(KnnIndex::Load(reference, params, path, &why));
  EXPECT_NE(why.find("not a vloc index"), std::string::npos) << why;

  // A header whose values have other types.
  {
    const std::string header = R"({"format": 1, "version": "one"})";
    const uint64_t length = header.size();
    write("VLOCKNN\n" + std::string(reinterpret_cast<const char*>(&length), 8) + header);
  }
  EXPECT_FALSE(KnnIndex::Load(reference, params, path, &why));
  EXPECT_NE(why.find("damaged header"), std::string::npos) << why;

  // Saved again over the damaged file: loadable.
  built.Save(path);
  EXPECT_TRUE(KnnIndex::Load(reference, params, path, &why)) << why;
}

TEST_F(SavedKnnIndex, SavingWhereNothingCanBeWrittenThrows) {
  std::mt19937 rng(6);
  const DescriptorRows reference = RandomRows(100, 8, &rng);
  const KnnIndex built(reference, KnnIndex::Params());
  std::ofstream(dir_ / "a-file") << "x";  // a file where the folder would be
  EXPECT_ANY_THROW(built.Save(dir_ / "a-file" / "x.flann"));
}

}  // namespace
}  // namespace vloc
