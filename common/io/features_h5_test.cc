#include "common/io/features_h5.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <iterator>

#include "common/util/atomic_file.h"
#include "common/util/error.h"
#include "tests/support/temp_dir.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

LocalFeatures MakeFeatures(int n, int dims, float offset) {
  LocalFeatures f;
  f.keypoints.resize(n, 2);
  f.descriptors.resize(dims, n);
  f.scores.resize(n);
  f.scales.resize(n);
  f.orientations.resize(n);
  for (int i = 0; i < n; ++i) {
    f.keypoints(i, 0) = offset + i;
    f.keypoints(i, 1) = offset + 2 * i + 0.25f;
    f.scores[i] = 0.5f * i;
    f.scales[i] = 1.5f + i;
    f.orientations[i] = -0.1f * i;
    for (int d = 0; d < dims; ++d) f.descriptors(d, i) = offset + d * 1000 + i;
  }
  f.image_width = 640;
  f.image_height = 480;
  return f;
}

TEST(FeaturesH5, LocalFeaturesRoundTripWithNestedNames) {
  testing::TempDir dir;
  const LocalFeatures a = MakeFeatures(7, 128, 1.0f);
  const LocalFeatures b = MakeFeatures(3, 4, 100.0f);
  {
    H5File file = OpenFeatureFile(dir / "f.h5", kLocalFeaturesFormat, H5File::Mode::kCreate);
    WriteLocalFeatures(file, "mapping/cam0/0001.jpg", a);
    WriteLocalFeatures(file, "query/q.jpg", b);
  }
  const H5File file = OpenFeatureFile(dir / "f.h5", kLocalFeaturesFormat);
  EXPECT_EQ(ListLocalFeatureImages(file),
            (std::vector<std::string>{"mapping/cam0/0001.jpg", "query/q.jpg"}));
  const LocalFeatures back = ReadLocalFeatures(file, "mapping/cam0/0001.jpg");
  EXPECT_EQ(back.keypoints, a.keypoints);
  EXPECT_EQ(back.descriptors, a.descriptors);
  EXPECT_EQ(back.scores, a.scores);
  EXPECT_EQ(back.scales, a.scales);
  EXPECT_EQ(back.orientations, a.orientations);
  EXPECT_EQ(back.image_width, 640);
  EXPECT_EQ(back.image_height, 480);
  EXPECT_EQ(ReadLocalFeatures(file, "query/q.jpg").descriptors.rows(), 4);
  EXPECT_TRUE(HasLocalFeatures(file, "query/q.jpg"));
  EXPECT_FALSE(HasLocalFeatures(file, "query/none.jpg"));
  EXPECT_FALSE(HasLocalFeatures(file, "nothing/at/all.jpg"));
  EXPECT_THROW(ReadLocalFeatures(file, "query/none.jpg"), FormatError);
}

TEST(FeaturesH5, DescriptorVariationRoundTripAndValidation) {
  testing::TempDir dir;
  const LocalFeatures f = MakeFeatures(3, 4, 1.0f);
  DescriptorVariation v;
  v.sizes = Eigen::Vector3i(1, 3, 2);
  v.offsets = Eigen::Vector4i(0, 0, 2, 3);
  v.basis = DescriptorMatrix::Identity(4, 3);
  v.eigenvalues = Eigen::Vector3f(0.5f, 0.25f, 0.125f);
  {
    H5File file = OpenFeatureFile(dir / "f.h5", kLocalFeaturesFormat, H5File::Mode::kCreate);
    WriteLocalFeatures(file, "db/a.jpg", f);
    WriteDescriptorVariation(file, "db/a.jpg", v);
    WriteLocalFeatures(file, "db/plain.jpg", f);
    WriteLocalFeatures(file, "db/bad.jpg", f);
    DescriptorVariation bad = v;
    bad.offsets[1] = 1;  // a singleton cannot have a covariance direction
    WriteDescriptorVariation(file, "db/bad.jpg", bad);
  }
  const H5File file = OpenFeatureFile(dir / "f.h5", kLocalFeaturesFormat);
  const DescriptorVariation back = ReadDescriptorVariation(file, "db/a.jpg");
  EXPECT_EQ(back.sizes, v.sizes);
  EXPECT_EQ(back.offsets, v.offsets);
  EXPECT_EQ(back.basis, v.basis);
  EXPECT_EQ(back.eigenvalues, v.eigenvalues);
  EXPECT_EQ(ReadLocalFeatures(file, "db/a.jpg").keypoints, f.keypoints);  // still plain features
  EXPECT_FALSE(HasDescriptorVariation(file, "db/plain.jpg"));
  EXPECT_THROW(ReadDescriptorVariation(file, "db/plain.jpg"), FormatError);
  EXPECT_THROW(ReadDescriptorVariation(file, "db/bad.jpg"), FormatError);
  DescriptorVariation negative = v;
  negative.eigenvalues[0] = -1;
  EXPECT_THROW(negative.Check(3, 4), Error);
}

TEST(FeaturesH5, EmptyFeatureSetRoundTrips) {
  testing::TempDir dir;
  H5File file = OpenFeatureFile(dir / "f.h5", kLocalFeaturesFormat, H5File::Mode::kCreate);
  LocalFeatures none;
  none.descriptors.resize(128, 0);
  WriteLocalFeatures(file, "blank.jpg", none);
  const LocalFeatures back = ReadLocalFeatures(file, "blank.jpg");
  EXPECT_EQ(back.size(), 0);
  EXPECT_EQ(back.descriptors.rows(), 128);
}

TEST(FeaturesH5, GlobalDescriptorsAndMatchesRoundTrip) {
  testing::TempDir dir;
  {
    H5File g = OpenFeatureFile(dir / "g.h5", kGlobalFeaturesFormat, H5File::Mode::kCreate);
    WriteGlobalDescriptor(g, "db/a.jpg", Eigen::VectorXf::LinSpaced(4096, -1, 1));
    H5File m = OpenFeatureFile(dir / "m.h5", kMatchesFormat, H5File::Mode::kCreate);
    WriteMatches(m, "query/q.jpg", "db/a.jpg", {{3, -1, 0, 2}, {0.9f, 0, 0.5f, 0.7f}});
  }
  const H5File g = OpenFeatureFile(dir / "g.h5", kGlobalFeaturesFormat);
  EXPECT_EQ(ReadGlobalDescriptor(g, "db/a.jpg"), Eigen::VectorXf::LinSpaced(4096, -1, 1));
  EXPECT_EQ(ListGlobalDescriptorImages(g), std::vector<std::string>{"db/a.jpg"});
  const H5File m = OpenFeatureFile(dir / "m.h5", kMatchesFormat);
  EXPECT_EQ(MatchPairKey("query/q.jpg", "db/a.jpg"), "query-q.jpg/db-a.jpg");
  const Matches matches = ReadMatches(m, "query/q.jpg", "db/a.jpg");
  EXPECT_EQ(matches.matches0, (std::vector<int32_t>{3, -1, 0, 2}));
  EXPECT_EQ(matches.NumMatches(), 3);
  EXPECT_FLOAT_EQ(matches.matching_scores0[2], 0.5f);
  EXPECT_FALSE(HasMatches(m, "db/a.jpg", "query/q.jpg")) << "pairs are ordered";
}

TEST(FeaturesH5, RejectsWrongFormatAndFutureVersion) {
  testing::TempDir dir;
  { OpenFeatureFile(dir / "g.h5", kGlobalFeaturesFormat, H5File::Mode::kCreate); }
  EXPECT_THROW(OpenFeatureFile(dir / "g.h5", kLocalFeaturesFormat), FormatError);
  {
    H5File file(dir / "future.h5", H5File::Mode::kCreate);
    file.SetRootAttribute("vloc_format", std::string("vloc.local_features"));
    file.SetRootAttribute("vloc_format_version", int64_t{2});
  }
  try {
    OpenFeatureFile(dir / "future.h5", kLocalFeaturesFormat);
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("version 2 is newer than this vloc reads (up to 1)"),
              std::string::npos);
  }
  { H5File unstamped(dir / "hloc.h5", H5File::Mode::kCreate); }
  EXPECT_NO_THROW(OpenFeatureFile(dir / "hloc.h5", kLocalFeaturesFormat))
      << "hloc files carry no stamp";
}

TEST(FeaturesH5, TruncatedAndGarbageFilesAreFormatErrors) {
  testing::TempDir dir;
  {
    H5File file = OpenFeatureFile(dir / "f.h5", kLocalFeaturesFormat, H5File::Mode::kCreate);
    for (int i = 0; i < 20; ++i)
      WriteLocalFeatures(file, "img" + std::to_string(i), MakeFeatures(500, 128, i));
  }
  const auto size = fs::file_size(dir / "f.h5");
  fs::copy_file(dir / "f.h5", dir / "truncated.h5");
  fs::resize_file(dir / "truncated.h5", size / 2);
  EXPECT_THROW(
      {
        const H5File file = OpenFeatureFile(dir / "truncated.h5", kLocalFeaturesFormat);
        for (const std::string& name : ListLocalFeatureImages(file)) ReadLocalFeatures(file, name);
      },
      FormatError);
  std::ofstream(dir / "garbage.h5") << "not hdf5 at all";
  EXPECT_THROW(OpenFeatureFile(dir / "garbage.h5", kLocalFeaturesFormat), FormatError);
  EXPECT_THROW(OpenFeatureFile(dir / "missing.h5", kLocalFeaturesFormat), Error);
}

TEST(FeaturesH5, InconsistentFeaturesAreRefused) {
  testing::TempDir dir;
  H5File file = OpenFeatureFile(dir / "f.h5", kLocalFeaturesFormat, H5File::Mode::kCreate);
  LocalFeatures bad = MakeFeatures(5, 8, 0);
  bad.scores.resize(4);
  EXPECT_THROW(WriteLocalFeatures(file, "a.jpg", bad), Error);
  EXPECT_FALSE(HasLocalFeatures(file, "a.jpg"));
}

std::vector<std::string> Items(const fs::path& path) {
  return ListLocalFeatureImages(OpenFeatureFile(path, kLocalFeaturesFormat));
}

TEST(H5ArtifactWriter, SealedChunksSurviveAKillAndResume) {
  testing::TempDir dir;
  const fs::path out = dir / "features.h5";
  {
    H5ArtifactWriter writer(out, kLocalFeaturesFormat, /*resume=*/true);
    WriteLocalFeatures(writer.file(), "a.jpg", MakeFeatures(5, 8, 0));
    writer.Checkpoint();
    WriteLocalFeatures(writer.file(), "b.jpg", MakeFeatures(5, 8, 1));
    // "killed" here: b.jpg is in the open chunk, no Commit.
  }
  EXPECT_FALSE(fs::exists(out));
  EXPECT_TRUE(fs::is_directory(dir / "features.h5.partial"));
  {
    H5ArtifactWriter writer(out, kLocalFeaturesFormat, /*resume=*/true);
    EXPECT_TRUE(writer.Done("a.jpg")) << "sealed chunk kept";
    EXPECT_FALSE(writer.Done("b.jpg")) << "the open chunk is lost";
    WriteLocalFeatures(writer.file(), "b.jpg", MakeFeatures(5, 8, 1));
    WriteLocalFeatures(writer.file(), "c.jpg", MakeFeatures(5, 8, 2));
    writer.Commit();
  }
  EXPECT_FALSE(fs::exists(dir / "features.h5.partial"));
  EXPECT_EQ(Items(out), (std::vector<std::string>{"a.jpg", "b.jpg", "c.jpg"}));
  {  // extending a finished output
    H5ArtifactWriter writer(out, kLocalFeaturesFormat, /*resume=*/true);
    EXPECT_TRUE(writer.Done("c.jpg"));
    WriteLocalFeatures(writer.file(), "d.jpg", MakeFeatures(5, 8, 3));
    writer.Commit();
  }
  EXPECT_EQ(Items(out).size(), 4u);
  {
    H5ArtifactWriter writer(out, kLocalFeaturesFormat, /*resume=*/false);
    EXPECT_FALSE(writer.Done("a.jpg"));
    writer.Commit();
  }
  EXPECT_TRUE(Items(out).empty()) << "overwrite";
}

TEST(H5ArtifactWriter, BytesDoNotDependOnWhereARunWasInterrupted) {
  testing::TempDir dir;
  const std::vector<std::string> names = {"x/3.jpg", "a.jpg", "x/1.jpg", "b/c/d.jpg"};
  for (const bool every_item : {false, true}) {
    H5ArtifactWriter writer(dir / (every_item ? "chunked.h5" : "one.h5"), kLocalFeaturesFormat,
                            true);
    for (size_t i = 0; i < names.size(); ++i) {
      WriteLocalFeatures(writer.file(), names[i], MakeFeatures(4 + i, 8, i));
      if (every_item) writer.Checkpoint();
    }
    writer.Commit();
  }
  std::ifstream one(dir / "one.h5", std::ios::binary),
      chunked(dir / "chunked.h5", std::ios::binary);
  const std::string a((std::istreambuf_iterator<char>(one)), {});
  const std::string b((std::istreambuf_iterator<char>(chunked)), {});
  EXPECT_FALSE(a.empty());
  EXPECT_TRUE(a == b) << "one chunk and four chunks give different bytes";
}

TEST(H5ArtifactWriter, ARecomputedItemReplacesTheOlderCopy) {
  testing::TempDir dir;
  H5ArtifactWriter writer(dir / "f.h5", kLocalFeaturesFormat, true);
  WriteLocalFeatures(writer.file(), "a.jpg", MakeFeatures(5, 8, 0));
  writer.Checkpoint();
  WriteLocalFeatures(writer.file(), "a.jpg", MakeFeatures(6, 8, 0));
  writer.Commit();
  EXPECT_EQ(ReadLocalFeatures(OpenFeatureFile(dir / "f.h5", kLocalFeaturesFormat), "a.jpg").size(),
            6);
}

TEST(H5ArtifactWriter, OldStylePartialFilesAndAttributes) {
  testing::TempDir dir;
  const fs::path out = dir / "f.h5";
  {  // a partial file of older vloc versions: kept as a chunk when readable
    H5File old = OpenFeatureFile(PartialPath(out), kLocalFeaturesFormat, H5File::Mode::kCreate);
    WriteLocalFeatures(old, "a.jpg", MakeFeatures(5, 8, 0));
  }
  {
    H5ArtifactWriter writer(out, kLocalFeaturesFormat, true);
    EXPECT_TRUE(writer.Done("a.jpg"));
  }
  fs::remove_all(PartialPath(out));
  std::ofstream(PartialPath(out)) << "torn";  // ... and dropped when not
  {
    H5ArtifactWriter writer(out, kLocalFeaturesFormat, true);
    EXPECT_FALSE(writer.Done("a.jpg"));
    writer.RequireRootAttribute("words", 100);
    WriteLocalFeatures(writer.file(), "b.jpg", MakeFeatures(5, 8, 0));
    writer.Checkpoint();
  }
  H5ArtifactWriter writer(out, kLocalFeaturesFormat, true);
  EXPECT_THROW(writer.RequireRootAttribute("words", 200), Error) << "another vocabulary";
  writer.RequireRootAttribute("words", 100);
  writer.Commit();
  EXPECT_EQ(OpenFeatureFile(out, kLocalFeaturesFormat).GetRootIntAttribute("words"), 100);
}

TEST(MergeArtifactFiles, OverlappingShardsAreRefused) {
  testing::TempDir dir;
  for (const char* name : {"s0.h5", "s1.h5"}) {
    H5File f = OpenFeatureFile(dir / name, kLocalFeaturesFormat, H5File::Mode::kCreate);
    WriteLocalFeatures(f, "same.jpg", MakeFeatures(3, 8, 0));
  }
  EXPECT_THROW(
      MergeArtifactFiles({dir / "s0.h5", dir / "s1.h5"}, dir / "m.h5", DuplicateItems::kDisjoint),
      FormatError);
  EXPECT_FALSE(fs::exists(dir / "m.h5"));
}

TEST(FeaturesH5, DamagedFeatureFilesAreRefused) {
  testing::TempDir dir;
  {
    H5File f = OpenFeatureFile(dir / "f.h5", kLocalFeaturesFormat, H5File::Mode::kCreate);
    WriteLocalFeatures(f, "nan.jpg", MakeFeatures(3, 8, std::nanf("")));
    WriteLocalFeatures(f, "nodesc.jpg", MakeFeatures(3, 8, 0));
    f.Delete("nodesc.jpg/descriptors");
  }
  const H5File f = OpenFeatureFile(dir / "f.h5", kLocalFeaturesFormat);
  EXPECT_THROW(ReadLocalFeatures(f, "nan.jpg"), FormatError);
  EXPECT_THROW(ReadLocalFeatures(f, "nodesc.jpg"), FormatError);
}

TEST(H5File, ListingStopsAtPathsDeeperThanAnyArtifactHolds) {
  // A corrupt file can make the link walk descend without end; the listing gives up past 4096
  // characters of path (found by the features_h5 fuzz target as an out-of-memory).
  testing::TempDir dir;
  const std::string level(200, 'g');
  const int32_t zero = 0;
  {
    H5File f(dir / "deep.h5", H5File::Mode::kCreate);
    f.WriteInt32("a/matches0", {1}, &zero);
    std::string deep;
    for (int i = 0; i < 24; ++i) deep += level + "/";
    f.WriteInt32(deep + "matches0", {1}, &zero);
  }
  const H5File f(dir / "deep.h5", H5File::Mode::kRead);
  try {
    f.GroupsWithDataset("matches0");
    FAIL() << "a 4.8k-character path was listed";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("deeper"), std::string::npos) << e.what();
  }
  {
    H5File g(dir / "ok.h5", H5File::Mode::kCreate);
    g.WriteInt32(level + "/" + level + "/matches0", {1}, &zero);
  }
  const H5File g(dir / "ok.h5", H5File::Mode::kRead);
  EXPECT_EQ(g.GroupsWithDataset("matches0").size(), 1u);
}

}  // namespace
}  // namespace vloc
