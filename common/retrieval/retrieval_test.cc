#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "common/retrieval/densevlad.h"
#include "common/retrieval/kmeans.h"
#include "common/retrieval/pca.h"
#include "common/retrieval/search.h"
#include "common/retrieval/vlad.h"
#include "common/io/h5_file.h"
#include "common/util/error.h"
#include "common/util/random.h"
#include "tests/support/temp_dir.h"

namespace vloc {
namespace {

TEST(Vlad, ToyDescriptorsAgainstHandComputedValues) {
  // Two 2-d codewords, three descriptors.
  RowMatrixXf centroids(2, 2);
  centroids << 0, 0, 10, 0;
  DescriptorMatrix d(2, 3);
  d << 1, 2, 9,  // x
      1, -3, 2;  // y
  // Residuals: word 0 gets (1,1) + (2,-3) = (3,-2); word 1 gets (9,2) - (10,0) = (-1,2).
  const Eigen::VectorXf raw = Vlad(d, centroids, /*intra_normalize=*/false);
  const float n = std::sqrt(9 + 4 + 1 + 4.0f);
  EXPECT_NEAR(raw[0], 3 / n, 1e-6);
  EXPECT_NEAR(raw[1], -2 / n, 1e-6);
  EXPECT_NEAR(raw[2], -1 / n, 1e-6);
  EXPECT_NEAR(raw[3], 2 / n, 1e-6);
  // Intra-normalized: each block unit length, then the whole vector: each block 1/sqrt(2).
  const Eigen::VectorXf intra = Vlad(d, centroids, true);
  EXPECT_NEAR(intra[0], 3 / std::sqrt(13.0f) / std::sqrt(2.0f), 1e-6);
  EXPECT_NEAR(intra[3], 2 / std::sqrt(5.0f) / std::sqrt(2.0f), 1e-6);
  EXPECT_NEAR(intra.norm(), 1.0f, 1e-6);
  EXPECT_EQ(Vlad(DescriptorMatrix(2, 0), centroids).norm(), 0.0f);
}

TEST(KMeans, RecoversSeparatedClustersDeterministically) {
  Random rng(2);
  const Eigen::Vector3f truth[3] = {{0, 0, 0}, {10, 0, 0}, {0, 10, 5}};
  Eigen::MatrixXf data(3, 300);
  for (int i = 0; i < 300; ++i) {
    data.col(i) =
        truth[i % 3] + Eigen::Vector3f(rng.Normal(0, 0.3), rng.Normal(0, 0.3), rng.Normal(0, 0.3));
  }
  KMeansOptions options;
  options.clusters = 3;
  const RowMatrixXf c = KMeans(data, options);
  for (const Eigen::Vector3f& t : truth) {
    double best = 1e9;
    for (int k = 0; k < 3; ++k) best = std::min<double>(best, (c.row(k).transpose() - t).norm());
    EXPECT_LT(best, 0.15);
  }
  EXPECT_EQ(KMeans(data, options), c) << "seeded";
  options.clusters = 301;
  EXPECT_THROW(KMeans(data, options), Error);
}

TEST(Pca, WhitenedTrainingDataHasIdentityCovarianceAndGramTrickAgrees) {
  Random rng(3);
  // 40 vectors in 10-d with very different variances (low rank + noise).
  Eigen::MatrixXf data(10, 40);
  for (int i = 0; i < 40; ++i) {
    for (int d = 0; d < 10; ++d) data(d, i) = static_cast<float>(rng.Normal(0, 1.0 + 3 * d));
  }
  const PcaWhitening pca = TrainPcaWhitening(data, 5, 0.0);
  EXPECT_EQ(pca.output_dims(), 5);
  Eigen::MatrixXd projected(5, 40);
  for (int i = 0; i < 40; ++i)
    projected.col(i) = (pca.projection * (data.col(i) - pca.mean)).cast<double>();
  const Eigen::MatrixXd cov = projected * projected.transpose() / 39;
  EXPECT_LT((cov - Eigen::MatrixXd::Identity(5, 5)).norm(), 1e-3);
  // Same data with more dimensions than vectors goes through the Gram matrix.
  Eigen::MatrixXf wide(60, 20);
  for (int i = 0; i < 20; ++i) {
    for (int d = 0; d < 60; ++d) wide(d, i) = static_cast<float>(rng.Normal(0, 1.0 + d % 7));
  }
  const PcaWhitening gram = TrainPcaWhitening(wide, 100, 0.0);
  EXPECT_EQ(gram.output_dims(), 19) << "rank N - 1";
  Eigen::MatrixXd p(19, 20);
  for (int i = 0; i < 20; ++i)
    p.col(i) = (gram.projection * (wide.col(i) - gram.mean)).cast<double>();
  EXPECT_LT((p * p.transpose() / 19 - Eigen::MatrixXd::Identity(19, 19)).norm(), 1e-2);
  EXPECT_NEAR(gram.Apply(wide.col(3)).norm(), 1.0f, 1e-5);
}

TEST(Search, ReturnsThePlantedNeighbourAndHonoursTheFilter) {
  Random rng(4);
  RowMatrixXf db(500, 64);
  for (int i = 0; i < 500; ++i) {
    for (int d = 0; d < 64; ++d) db(i, d) = static_cast<float>(rng.Normal());
    db.row(i).normalize();
  }
  RowMatrixXf queries(3, 64);
  for (int q = 0; q < 3; ++q) {
    queries.row(q) = db.row(100 * q + 7);
    for (int d = 0; d < 64; ++d) queries(q, d) += static_cast<float>(rng.Normal(0, 0.05));
    queries.row(q).normalize();
  }
  const auto results = SearchTopK(db, queries, 10);
  for (int q = 0; q < 3; ++q) {
    ASSERT_EQ(results[q].size(), 10u);
    EXPECT_EQ(results[q][0].index, 100 * q + 7);
    for (int r = 1; r < 10; ++r) EXPECT_GE(results[q][r - 1].score, results[q][r].score);
  }
  const auto filtered = SearchTopK(db, queries, 10, [](int, int i) { return i % 2 == 0; });
  for (const auto& r : filtered[0]) EXPECT_EQ(r.index % 2, 0);
  EXPECT_NE(filtered[0][0].index, 7);
  const auto none = SearchTopK(db, queries, 10, [](int, int) { return false; });
  EXPECT_TRUE(none[1].empty()) << "an empty shortlist, not a crash";
}

TEST(DenseVlad, ModelRoundTripAndRejection) {
  testing::TempDir dir;
  DenseVladModel model;
  model.dense.stride_px = 6;
  model.codebook = RowMatrixXf::Random(4, 128);
  Eigen::MatrixXf training = Eigen::MatrixXf::Random(512, 10);
  model.pca = TrainPcaWhitening(training, 8);
  WriteDenseVladModel(dir / "model.h5", model);
  const DenseVladModel back = ReadDenseVladModel(dir / "model.h5");
  EXPECT_EQ(back.dense.stride_px, 6);
  EXPECT_EQ(back.codebook, model.codebook);
  EXPECT_EQ(back.pca.projection, model.pca.projection);
  EXPECT_EQ(back.dims(), 8);
  { H5File other(dir / "other.h5", H5File::Mode::kCreate); }
  EXPECT_THROW(ReadDenseVladModel(dir / "other.h5"), FormatError);
}

}  // namespace
}  // namespace vloc

#include "common/retrieval/faiss_index.h"

namespace vloc {
namespace {

TEST(FaissIndex, IvfPqFindsPlantedNeighboursAndRoundTrips) {
  Random rng(6);
  // Clustered data: 2000 vectors around 40 centres in 64-d.
  RowMatrixXf centres(40, 64), db(2000, 64), queries(20, 64);
  for (int c = 0; c < 40; ++c) {
    for (int d = 0; d < 64; ++d) centres(c, d) = static_cast<float>(rng.Normal());
  }
  for (int i = 0; i < 2000; ++i) {
    for (int d = 0; d < 64; ++d)
      db(i, d) = centres(i % 40, d) + static_cast<float>(rng.Normal(0, 0.3));
    db.row(i).normalize();
  }
  for (int q = 0; q < 20; ++q) {
    for (int d = 0; d < 64; ++d)
      queries(q, d) = db(q * 97, d) + static_cast<float>(rng.Normal(0, 0.02));
    queries.row(q).normalize();
  }
  FaissOptions options;
  options.factory = "IVF16,Flat";  // exact inside the visited lists: checks ids, scores, nprobe
  options.nprobe = 16;
  const FaissIndex index(db, db, options);
  EXPECT_EQ(index.size(), 2000);
  const auto results = index.Search(queries, 10);
  int found = 0;
  for (int q = 0; q < 20; ++q) {
    for (const Neighbour& n : results[q]) found += n.index == q * 97;
  }
  EXPECT_GE(found, 19) << "the planted neighbour is in the top 10";
  testing::TempDir dir;
  index.Write(dir / "index.faiss");
  const FaissIndex back(dir / "index.faiss", 16);
  EXPECT_EQ(back.Search(queries, 10)[3][0].index, results[3][0].index);
  std::ofstream(dir / "bad.faiss") << "nope";
  EXPECT_THROW(FaissIndex(dir / "bad.faiss", 1), FormatError);
  // Product quantization trades accuracy for memory: it still returns k candidates.
  FaissOptions pq = options;
  pq.factory = "IVF16,PQ16x4";
  const FaissIndex compressed(db, db, pq);
  EXPECT_EQ(compressed.Search(queries, 10)[0].size(), 10u);
  EXPECT_LT(compressed.MemoryBytes(), index.MemoryBytes() / 4);
  FaissOptions bad;
  bad.factory = "NoSuchIndex";
  EXPECT_THROW(FaissIndex(db, db, bad), Error);
}

// Rows of independent standard normal entries, each normalized.
RowMatrixXf RandomUnitRows(int rows, int dims, Random* rng) {
  RowMatrixXf m(rows, dims);
  for (int i = 0; i < rows; ++i) {
    for (int d = 0; d < dims; ++d) m(i, d) = static_cast<float>(rng->Normal());
    m.row(i).normalize();
  }
  return m;
}

// The GPS prior with FAISS: the selector is applied while scanning, so every result is
// allowed and the shortlist is the exact top k among the allowed rows (IVF,Flat with all lists
// visited is exact), also through a PCA pre-transform and with an HNSW coarse quantizer; HNSW,
// fast-scan codes and a Refine stage cannot restrict in FAISS 1.7: one-line error.
TEST(FaissIndex, FilteredSearchIsTopKAmongAllowedRows) {
  Random rng(8);
  const RowMatrixXf db = RandomUnitRows(1500, 32, &rng), queries = RandomUnitRows(12, 32, &rng);
  // Query q may see rows i with i % 7 == q % 7 (a stand-in for "within the radius").
  const auto allowed = [](int q, int i) { return i % 7 == q % 7; };
  const auto exact = SearchTopK(db, queries, 15, allowed);
  for (const std::string factory : {"IVF8,Flat", "PCA16,IVF8,Flat", "IVF8_HNSW8,Flat"}) {
    FaissOptions options;
    options.factory = factory;
    options.nprobe = 8;
    const FaissIndex index(db, db, options);
    const auto results = index.Search(queries, 15, allowed);
    for (int q = 0; q < queries.rows(); ++q) {
      ASSERT_EQ(results[q].size(), 15u) << factory;
      for (const Neighbour& n : results[q]) EXPECT_EQ(n.index % 7, q % 7) << factory;
      if (factory == "IVF8,Flat") {
        for (int r = 0; r < 15; ++r) EXPECT_EQ(results[q][r].index, exact[q][r].index);
      }
    }
  }
  for (const std::string factory : {"HNSW8", "IVF8,PQ8x4fs", "IVF8,Flat,RFlat"}) {
    FaissOptions options;
    options.factory = factory;
    const FaissIndex index(db, db, options);
    EXPECT_THROW(index.Search(queries, 5, allowed), Error) << factory;
    EXPECT_EQ(index.Search(queries, 5).size(), 12u) << factory;
  }
}

// Search settings by name (FAISS's ParameterSpace): nprobe through the string equals the
// option; a Refine stage re-scoring k_factor_rf * k candidates exactly recovers what coarse codes
// lose; a name the index has no use for is a one-line error, not ignored.
TEST(FaissIndex, SearchSettingsByName) {
  Random rng(9);
  const RowMatrixXf db = RandomUnitRows(3000, 32, &rng), queries = RandomUnitRows(40, 32, &rng);
  const auto exact = SearchTopK(db, queries, 10);
  const auto overlap = [&exact](const std::vector<std::vector<Neighbour>>& r) {
    int same = 0;
    for (size_t q = 0; q < r.size(); ++q) {
      for (const Neighbour& a : r[q]) {
        for (const Neighbour& b : exact[q]) same += a.index == b.index;
      }
    }
    return same;
  };
  const auto options = [](const std::string& factory, const std::string& params) {
    FaissOptions o;
    o.factory = factory;
    o.nprobe = 1;
    o.params = params;
    return o;
  };
  EXPECT_EQ(overlap(FaissIndex(db, db, options("IVF8,Flat", "nprobe=8")).Search(queries, 10)), 400)
      << "all lists: exact";
  FaissIndex index(db, db, options("IVF8,PQ16x4,RFlat", "nprobe=8"));
  const int coarse = overlap(index.Search(queries, 10));
  index.SetParameters("k_factor_rf=50");
  const int refined = overlap(index.Search(queries, 10));
  EXPECT_LT(coarse, 300);
  EXPECT_GE(refined, 390) << "500 re-scored candidates hold the exact top 10";
  EXPECT_THROW(index.SetParameters("no_such_setting=3"), Error);
  EXPECT_THROW(index.SetParameters("efSearch=16"), Error) << "no HNSW in this index";
  FaissIndex hnsw(db, db, options("HNSW16", "efSearch=8"));
  const int narrow = overlap(hnsw.Search(queries, 10));
  hnsw.SetParameters("efSearch=200");
  EXPECT_GT(overlap(hnsw.Search(queries, 10)), narrow);
}

}  // namespace
}  // namespace vloc

namespace vloc {
namespace {

// Compact databases: float16 halves and int8 quarters the memory; the blocked search over the
// store returns what the float matrix search returns (float32: identical; compact: the same
// top neighbour, scores within the quantization error).
TEST(DescriptorStore, CompactPrecisionsSearchLikeFloat) {
  Random rng(12);
  RowMatrixXf db(700, 96), queries(20, 96);
  for (int i = 0; i < db.rows(); ++i) {
    for (int d = 0; d < 96; ++d) db(i, d) = static_cast<float>(rng.Normal());
    db.row(i).normalize();
  }
  for (int q = 0; q < queries.rows(); ++q) {
    for (int d = 0; d < 96; ++d)
      queries(q, d) = db(q * 31, d) + static_cast<float>(rng.Normal(0, 0.05));
    queries.row(q).normalize();
  }
  const auto allowed = [](int q, int i) { return (i + q) % 5 != 0; };
  const auto reference = SearchTopK(db, queries, 10, allowed);
  for (Precision p : {Precision::kFloat32, Precision::kFloat16, Precision::kInt8}) {
    DescriptorStore store(96, p);
    for (int i = 0; i < db.rows(); ++i) store.Append(db.row(i).transpose());
    EXPECT_EQ(store.rows(), 700);
    const auto results = SearchTopK(store, queries, 10, allowed, /*block_rows=*/128);
    for (int q = 0; q < queries.rows(); ++q) {
      ASSERT_EQ(results[q].size(), 10u);
      EXPECT_EQ(results[q][0].index, reference[q][0].index) << PrecisionName(p);
      for (int r = 0; r < 10; ++r) {
        if (p == Precision::kFloat32) {
          EXPECT_EQ(results[q][r].index, reference[q][r].index);
        }
        EXPECT_NEAR(results[q][r].score, reference[q][r].score, p == Precision::kInt8 ? 0.02 : 2e-3)
            << PrecisionName(p);
      }
    }
    const double bytes_per_value = static_cast<double>(store.MemoryBytes()) / (700.0 * 96);
    EXPECT_NEAR(bytes_per_value,
                p == Precision::kFloat32   ? 4
                : p == Precision::kFloat16 ? 2
                                           : 1,
                0.05);
  }
  DescriptorStore store(96, Precision::kInt8);
  EXPECT_THROW(store.Append(Eigen::VectorXf::Zero(5)), Error);
  store.Append(Eigen::VectorXf::Zero(96));  // an all-zero row quantizes without dividing by 0
  RowMatrixXf back;
  store.Decode(0, 1, &back);
  EXPECT_EQ(back.cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_THROW(ParsePrecision("float64"), UsageError);
}

}  // namespace
}  // namespace vloc
