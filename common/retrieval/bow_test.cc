#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "common/retrieval/bow.h"
#include "common/util/error.h"
#include "common/util/random.h"
#include "tests/support/temp_dir.h"

namespace vloc {
namespace {

// 128-d unit descriptors around `centres` random centres.
Eigen::MatrixXf Clustered(int n, int centres, double noise, uint64_t seed,
                          std::vector<int>* labels = nullptr) {
  Random rng(seed);
  Random centre_rng(99);
  Eigen::MatrixXf c(128, centres);
  for (int j = 0; j < centres; ++j)
    for (int i = 0; i < 128; ++i) c(i, j) = static_cast<float>(centre_rng.Normal());
  Eigen::MatrixXf out(128, n);
  for (int k = 0; k < n; ++k) {
    const int j = k % centres;
    if (labels) labels->push_back(j);
    for (int i = 0; i < 128; ++i) out(i, k) = c(i, j) + static_cast<float>(rng.Normal(0, noise));
    out.col(k).normalize();
  }
  return out;
}

TEST(Bow, TrainedModelQuantizesAndEmbeds) {
  const Eigen::MatrixXf training = Clustered(4000, 16, 0.3, 1);
  BowTrainOptions options;
  options.words = 16;
  options.iterations = 10;
  const BowModel model = TrainBow(training, options);
  ASSERT_EQ(model.words(), 16);
  // The projection has orthonormal rows.
  const Eigen::MatrixXf ppt = model.projection * model.projection.transpose();
  EXPECT_LT((ppt - Eigen::MatrixXf::Identity(64, 64)).cwiseAbs().maxCoeff(), 1e-4);
  // Thresholds are per-word medians: on the training data every bit is set for about half
  // of each word's descriptors.
  const BowFeatures f = model.Describe(training);
  std::vector<int> per_word(16, 0);
  std::vector<std::vector<int>> ones(16, std::vector<int>(64, 0));
  for (size_t i = 0; i < f.words.size(); ++i) {
    ++per_word[f.words[i]];
    for (int k = 0; k < 64; ++k) ones[f.words[i]][k] += (f.signatures[i] >> k) & 1;
  }
  int populated = 0;
  for (int w = 0; w < 16; ++w) {
    populated += per_word[w] > 100;
    for (int k = 0; k < 64; ++k) EXPECT_NEAR(ones[w][k], per_word[w] / 2.0, 1.0) << w << " " << k;
  }
  EXPECT_GE(populated, 12) << "random seeding may merge a few of the 16 clusters, not most";
  // A slightly perturbed descriptor keeps its word and most of its signature.
  Random rng(3);
  Eigen::MatrixXf noisy = training.leftCols(200);
  for (int k = 0; k < 200; ++k) {
    for (int i = 0; i < 128; ++i) noisy(i, k) += static_cast<float>(rng.Normal(0, 0.01));
    noisy.col(k).normalize();
  }
  const BowFeatures g = model.Describe(noisy);
  int same_word = 0, bits = 0;
  for (int k = 0; k < 200; ++k) {
    same_word += g.words[k] == f.words[k];
    bits += __builtin_popcountll(g.signatures[k] ^ f.signatures[k]);
  }
  EXPECT_GE(same_word, 198);
  // Other descriptors of the same cluster (k and k + 16) differ in ~half of the bits.
  int other_bits = 0;
  for (int k = 0; k < 200; ++k)
    other_bits += __builtin_popcountll(f.signatures[k] ^ f.signatures[k + 16]);
  EXPECT_GT(other_bits / 200.0, 24.0);
  EXPECT_LT(bits, other_bits / 3) << "near-duplicates are close in Hamming space";
  EXPECT_THROW(model.Describe(DescriptorMatrix::Zero(64, 3)), Error);
}

TEST(Bow, ScoreAgainstHandComputedValue) {
  // Image 0: word 0 twice (signature 0), word 1 once; image 1: word 1 once.
  std::vector<BowFeatures> db(2);
  db[0].words = {0, 0, 1};
  db[0].signatures = {0, 0, 0};
  db[1].words = {1};
  db[1].signatures = {0b111};
  InvertedFileOptions options;
  options.density_k = 0;  // sigma = sigma_max = 16
  const InvertedFile file(2, db, options);
  BowFeatures q;
  q.words = {0};
  q.signatures = {1};  // Hamming distance 1 to both features of word 0
  const auto result = file.Search(q, 5);
  // idf_0 = log 2, idf_1 = 0; |image 0| = 2 log 2, |q| = log 2; the two matches of one query
  // feature in one image are divided by sqrt(2) (burstiness):
  // s = log^2 2 * 2 exp(-1/256) / sqrt(2) / (log 2 * 2 log 2) = exp(-1/256) / sqrt(2).
  ASSERT_EQ(result.size(), 1u);
  EXPECT_EQ(result[0].index, 0);
  EXPECT_NEAR(result[0].score, std::exp(-1.0 / 256) / std::sqrt(2.0), 1e-6);
  options.burstiness = false;
  EXPECT_NEAR(InvertedFile(2, db, options).Search(q, 5)[0].score, std::exp(-1.0 / 256), 1e-6);
  // Beyond the Hamming threshold: no match.
  q.signatures = {~uint64_t{0}};
  EXPECT_TRUE(file.Search(q, 5).empty());
  EXPECT_EQ(file.postings(), 4);
  q.words = {7};
  EXPECT_THROW(file.Search(q, 5), Error);
}

TEST(Bow, InvertedFileFindsPlantedImageAndHonoursFilter) {
  const Eigen::MatrixXf training = Clustered(6000, 60, 0.4, 5);
  BowTrainOptions options;
  options.words = 64;
  options.iterations = 8;
  const BowModel model = TrainBow(training, options);
  // 30 database images of 150 features each; the query is image 17 seen again (noise).
  std::vector<BowFeatures> db;
  for (int i = 0; i < 30; ++i) db.push_back(model.Describe(Clustered(150, 60, 0.4, 100 + i)));
  Eigen::MatrixXf again = Clustered(150, 60, 0.4, 117);
  Random rng(4);
  for (int k = 0; k < again.cols(); ++k) {
    for (int i = 0; i < 128; ++i) again(i, k) += static_cast<float>(rng.Normal(0, 0.02));
    again.col(k).normalize();
  }
  const BowFeatures query = model.Describe(again);
  for (int density_k : {0, 10}) {
    InvertedFileOptions ivf;
    ivf.density_k = density_k;
    const InvertedFile file(model.words(), db, ivf);
    const auto top = file.Search(query, 5);
    ASSERT_FALSE(top.empty());
    EXPECT_EQ(top[0].index, 17) << density_k;
    EXPECT_GT(top[0].score, 2 * top[1].score) << density_k;
    const auto filtered = file.Search(query, 30, [](int i) { return i != 17 && i % 2 == 1; });
    for (const Neighbour& n : filtered) EXPECT_TRUE(n.index != 17 && n.index % 2 == 1);
    EXPECT_FALSE(filtered.empty());
  }
  EXPECT_TRUE(InvertedFile(model.words(), db, {}).Search(BowFeatures(), 5).empty());
}

TEST(Bow, ModelAndFeaturesRoundTripAndRejectCorruptFiles) {
  testing::TempDir dir;
  const Eigen::MatrixXf training = Clustered(800, 8, 0.3, 2);
  BowTrainOptions options;
  options.words = 8;
  BowModel model = TrainBow(training, options);
  model.sift.max_keypoints = 1234;
  WriteBowModel(dir / "bow.h5", model);
  const BowModel back = ReadBowModel(dir / "bow.h5");
  EXPECT_EQ(back.sift.max_keypoints, 1234);
  EXPECT_EQ(back.vocabulary, model.vocabulary);
  EXPECT_EQ(back.thresholds, model.thresholds);
  const BowFeatures f = model.Describe(training.leftCols(50));
  {
    H5File h5(dir / "features.h5", H5File::Mode::kCreate);
    h5.StampFormat(kBowFeaturesFormat);
    WriteBowFeatures(h5, "a/b.jpg", f);
  }
  const H5File h5(dir / "features.h5", H5File::Mode::kRead);
  EXPECT_TRUE(HasBowFeatures(h5, "a/b.jpg"));
  EXPECT_EQ(ListBowFeatureImages(h5), std::vector<std::string>{"a/b.jpg"});
  const BowFeatures g = ReadBowFeatures(h5, "a/b.jpg");
  EXPECT_EQ(g.words, f.words);
  EXPECT_EQ(g.signatures, f.signatures);
  EXPECT_THROW(ReadBowFeatures(h5, "missing.jpg"), FormatError);
  EXPECT_THROW(ReadBowModel(dir / "features.h5"), FormatError);
  std::ofstream(dir / "junk.h5") << "not hdf5";
  EXPECT_THROW(ReadBowModel(dir / "junk.h5"), Error);
}

}  // namespace
}  // namespace vloc
