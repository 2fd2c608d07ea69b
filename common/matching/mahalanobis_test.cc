#include "common/matching/mahalanobis.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>

#include "common/features/chunklets.h"
#include "common/util/error.h"
#include "common/util/random.h"
#include "tests/support/temp_dir.h"

namespace vloc {
namespace {

// A target of n chunklets in dimension d: means, members varying along a few directions.
struct Target {
  DescriptorMatrix means;
  DescriptorVariation variation;
  std::vector<Eigen::MatrixXd> sigma;  // Eq. 2.7 per chunklet
};

Target MakeTarget(int n, int d, uint64_t seed, int singleton_every = 0, double spread = 1) {
  Random rng(seed);
  ViewFeatures views;
  std::vector<Eigen::VectorXf> descriptors;
  for (int i = 0; i < n; ++i) {
    Eigen::VectorXf centre(d);
    for (int k = 0; k < d; ++k) centre[k] = static_cast<float>(spread * rng.Uniform());
    Eigen::VectorXf direction(d);
    for (int k = 0; k < d; ++k) direction[k] = static_cast<float>(rng.Normal());
    direction.normalize();
    const int members = singleton_every > 0 && i % singleton_every == 0 ? 1 : 4;
    for (int j = 0; j < members; ++j) {
      ViewFeature f;
      f.position = {100.0 * i, 0};  // far apart: one chunklet each
      f.ellipse = Eigen::Matrix2d::Identity();
      f.orientation = {1, 0};
      f.score = static_cast<float>(members - j);
      Eigen::VectorXf x = centre + direction * static_cast<float>(rng.Normal(0, 0.3));
      for (int k = 0; k < d; ++k) x[k] += static_cast<float>(rng.Normal(0, 0.01));
      descriptors.push_back(x);
      views.features.push_back(f);
    }
  }
  views.descriptors.resize(d, static_cast<Eigen::Index>(descriptors.size()));
  for (size_t i = 0; i < descriptors.size(); ++i)
    views.descriptors.col(static_cast<Eigen::Index>(i)) = descriptors[i];
  const Chunklets c = GroupChunklets(views, ChunkletOptions());
  Target t{c.features.descriptors, c.variation, {}};
  for (int i = 0; i < c.variation.size(); ++i) {
    Eigen::MatrixXd s = Eigen::MatrixXd::Zero(d, d);
    for (int k = c.variation.offsets[i]; k < c.variation.offsets[i + 1]; ++k) {
      const Eigen::VectorXd u = c.variation.basis.col(k).cast<double>();
      s += c.variation.eigenvalues[k] * u * u.transpose();
    }
    t.sigma.push_back(s);
  }
  return t;
}

Eigen::MatrixXd Floored(const Eigen::MatrixXd& s, double floor) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(s);
  return eig.eigenvectors() * eig.eigenvalues().cwiseMax(floor).asDiagonal() *
         eig.eigenvectors().transpose();
}

// Nearest target under explicit inverse covariances, with the ratio test.
std::vector<int> BruteForce(const DescriptorMatrix& target, const DescriptorMatrix& query,
                            const std::vector<Eigen::MatrixXd>& inverses, double ratio) {
  std::vector<int> out;
  for (int j = 0; j < query.cols(); ++j) {
    double best = 1e300, second = 1e300;
    int best_i = -1;
    for (int i = 0; i < target.cols(); ++i) {
      const Eigen::VectorXd dx = (query.col(j) - target.col(i)).cast<double>();
      const double dist = dx.dot(inverses[i] * dx);
      if (dist < best) {
        second = best;
        best = dist, best_i = i;
      } else if (dist < second) {
        second = dist;
      }
    }
    out.push_back(best < ratio * ratio * second ? best_i : -1);
  }
  return out;
}

DescriptorMatrix Queries(const Target& t, uint64_t seed) {
  // Each query: a target's mean moved along its chunklet's variation, plus noise.
  Random rng(seed);
  const int n = static_cast<int>(t.means.cols()), d = static_cast<int>(t.means.rows());
  DescriptorMatrix q(d, n);
  for (int i = 0; i < n; ++i) {
    q.col(i) = t.means.col(i);
    const int first = t.variation.offsets[i];
    if (t.variation.offsets[i + 1] > first)
      q.col(i) += t.variation.basis.col(first) * static_cast<float>(rng.Normal(0, 0.6));
    for (int k = 0; k < d; ++k) q(k, i) += static_cast<float>(rng.Normal(0, 0.02));
  }
  return q;
}

TEST(Mahalanobis, WhiteningInvertsTheCovariance) {
  Random rng(1);
  Eigen::MatrixXd A(6, 6);
  for (int i = 0; i < 36; ++i) A(i / 6, i % 6) = rng.Normal();
  const Eigen::MatrixXd C = A * A.transpose() + 0.1 * Eigen::MatrixXd::Identity(6, 6);
  const Eigen::MatrixXd W = WhiteningTransform(C, 1e-9);
  EXPECT_LT((W * C * W.transpose() - Eigen::MatrixXd::Identity(6, 6)).norm(), 1e-9);
  EXPECT_THROW(WhiteningTransform(Eigen::MatrixXd(2, 3), 1e-5), Error);
}

TEST(Mahalanobis, PerFeatureIsEquation29WithTheFloor) {
  const Target t = MakeTarget(40, 8, 2);
  const DescriptorMatrix q = Queries(t, 3);
  TargetMatchOptions o;
  o.metric = DescriptorMetric::kPerFeature;
  o.prior_weight = 0;
  o.exact = true;
  o.ratio = 0.9;
  const TargetMatcher matcher(t.means, &t.variation, nullptr, o);
  const double floor = o.eigenvalue_floor * t.means.colwise().squaredNorm().mean();
  std::vector<Eigen::MatrixXd> inverses;
  for (const Eigen::MatrixXd& s : t.sigma) inverses.push_back(Floored(s, floor).inverse());
  const std::vector<int> expected = BruteForce(t.means, q, inverses, o.ratio);
  const Matches m = matcher.Match(q);
  EXPECT_EQ(m.matches0, expected);
  int correct = 0;
  for (int j = 0; j < q.cols(); ++j) correct += m.matches0[j] == j;
  EXPECT_GT(correct, 30);
  // FLANN proposals over all 40 targets find the same.
  o.exact = false;
  o.candidates = 40;
  EXPECT_EQ(TargetMatcher(t.means, &t.variation, nullptr, o).Match(q).matches0, expected);
}

TEST(Mahalanobis, ShrinkageAndCommonMetricsMatchTheirDefinitions) {
  const Target t = MakeTarget(30, 6, 4, /*singleton_every=*/5);
  const DescriptorMatrix q = Queries(t, 5);
  const int n = static_cast<int>(t.means.cols());
  CommonCovariance own(6);
  own.Add(t.variation);
  const Eigen::MatrixXd C = own.Covariance();
  TargetMatchOptions o;
  o.exact = true;
  o.ratio = 0.95;
  o.eigenvalue_floor = 1e-12;  // C is full rank here: the floor must not matter
  // Per-feature with kappa: Sigma_i' = (N_i Sigma_i + kappa C) / (N_i + kappa).
  o.metric = DescriptorMetric::kPerFeature;
  o.prior_weight = 2;
  std::vector<Eigen::MatrixXd> inverses;
  for (int i = 0; i < n; ++i) {
    const double size = t.variation.sizes[i];
    inverses.push_back(((size * t.sigma[i] + 2 * C) / (size + 2)).inverse());
  }
  const TargetMatcher shrunk(t.means, &t.variation, &C, o);
  EXPECT_EQ(shrunk.Match(q).matches0, BruteForce(t.means, q, inverses, o.ratio));
  EXPECT_EQ(shrunk.common_fallbacks(), 6);  // the singletons are counted
  // Common: C for every feature; the variation is not needed when C is given.
  o.metric = DescriptorMetric::kCommon;
  o.exact = false;
  const TargetMatcher common(t.means, nullptr, &C, o);
  EXPECT_EQ(common.Match(q).matches0,
            BruteForce(t.means, q, std::vector<Eigen::MatrixXd>(n, C.inverse()), o.ratio));
}

TEST(Mahalanobis, BeatsEuclideanWhenQueriesMoveAlongTheVariation) {
  const Target t = MakeTarget(60, 16, 6, 0, /*spread=*/0.25);  // means closer than the variation
  const DescriptorMatrix q = Queries(t, 7);
  auto correct = [&](DescriptorMetric metric) {
    TargetMatchOptions o;
    o.metric = metric;
    const Matches m = TargetMatcher(t.means, &t.variation, nullptr, o).Match(q);
    int c = 0;
    for (int j = 0; j < q.cols(); ++j) c += m.matches0[j] == j;
    return c;
  };
  EXPECT_GT(correct(DescriptorMetric::kPerFeature), correct(DescriptorMetric::kEuclidean) + 5);
}

// The reverse nearest neighbour under explicit inverse covariances: for each query's forward
// match i, the query nearest to target i under i's own metric must be that query.
std::vector<int> MutualBruteForce(const DescriptorMatrix& target, const DescriptorMatrix& query,
                                  const std::vector<Eigen::MatrixXd>& inverses,
                                  std::vector<int> forward) {
  for (int j = 0; j < query.cols(); ++j) {
    const int i = forward[j];
    if (i < 0) continue;
    double best = 1e300;
    int best_j = -1;
    for (int k = 0; k < query.cols(); ++k) {
      const Eigen::VectorXd dx = (query.col(k) - target.col(i)).cast<double>();
      const double dist = dx.dot(inverses[i] * dx);
      if (dist < best) best = dist, best_j = k;
    }
    if (best_j != j) forward[j] = -1;
  }
  return forward;
}

TEST(Mahalanobis, MutualKeepsTheReverseNearestNeighbourUnderEachFeaturesMetric) {
  const Target t = MakeTarget(40, 8, 2);
  const int n = static_cast<int>(t.means.cols());
  // Every target's query, then noisier second queries of the first 20: one of each pair at
  // most can be its target's mutual match.
  const DescriptorMatrix first = Queries(t, 3), second = Queries(t, 13);
  DescriptorMatrix q(first.rows(), n + 20);
  q << first, second.leftCols(20);
  TargetMatchOptions o;
  o.metric = DescriptorMetric::kPerFeature;
  o.prior_weight = 0;
  o.exact = true;
  o.ratio = 0;  // no ratio test: the mutual check alone decides
  const double floor = o.eigenvalue_floor * t.means.colwise().squaredNorm().mean();
  std::vector<Eigen::MatrixXd> inverses;
  for (const Eigen::MatrixXd& s : t.sigma) inverses.push_back(Floored(s, floor).inverse());
  const std::vector<int> forward =
      TargetMatcher(t.means, &t.variation, nullptr, o).Match(q).matches0;
  const std::vector<int> expected = MutualBruteForce(t.means, q, inverses, forward);
  const int dropped = static_cast<int>(std::count(expected.begin(), expected.end(), -1));
  EXPECT_GE(dropped, 20);  // a pair's two queries cannot both be mutual
  o.mutual = true;
  const Matches m = TargetMatcher(t.means, &t.variation, nullptr, o).Match(q);
  EXPECT_EQ(m.matches0, expected);
  for (int j = 0; j < q.cols(); ++j) EXPECT_EQ(m.matching_scores0[j] > 0, m.matches0[j] >= 0);
  // The proposals (every query here) re-scored with Sigma_i give the same.
  o.exact = false;
  o.candidates = static_cast<int>(q.cols());
  EXPECT_EQ(TargetMatcher(t.means, &t.variation, nullptr, o).Match(q).matches0, expected);
  // Common and Euclidean: the reverse nearest neighbour in the one whitened space.
  CommonCovariance own(8);
  own.Add(t.variation);
  const Eigen::MatrixXd C = own.Covariance();
  for (const DescriptorMetric metric : {DescriptorMetric::kCommon, DescriptorMetric::kEuclidean}) {
    o.metric = metric;
    o.mutual = false;
    const Eigen::MatrixXd inverse = metric == DescriptorMetric::kCommon
                                        ? Eigen::MatrixXd(Floored(C, floor).inverse())
                                        : Eigen::MatrixXd(Eigen::MatrixXd::Identity(8, 8));
    const std::vector<int> plain = TargetMatcher(t.means, nullptr, &C, o).Match(q).matches0;
    o.mutual = true;
    EXPECT_EQ(TargetMatcher(t.means, nullptr, &C, o).Match(q).matches0,
              MutualBruteForce(t.means, q, std::vector<Eigen::MatrixXd>(n, inverse), plain));
  }
}

TEST(Mahalanobis, BadInput) {
  const Target t = MakeTarget(5, 4, 8);
  TargetMatchOptions o;
  EXPECT_THROW(TargetMatcher(t.means, nullptr, nullptr, o), Error);  // per-feature, no variation
  const TargetMatcher m(t.means, &t.variation, nullptr, o);
  EXPECT_THROW(m.Match(DescriptorMatrix::Zero(5, 3)), Error);  // dimension
  EXPECT_EQ(m.Match(DescriptorMatrix(4, 0)).matches0.size(), 0u);
  const Eigen::MatrixXd wrong = Eigen::MatrixXd::Identity(3, 3);
  EXPECT_THROW(TargetMatcher(t.means, &t.variation, &wrong, o), Error);
  DescriptorVariation broken = t.variation;
  broken.offsets[1] = 100;
  EXPECT_THROW(TargetMatcher(t.means, &broken, nullptr, o), Error);
  o.candidates = 1;
  EXPECT_THROW(o.Check(), Error);
}

TEST(Mahalanobis, RcaModelRoundTrip) {
  testing::TempDir dir;
  RcaModel model{Eigen::MatrixXd::Identity(4, 4) * 0.5, 123};
  model.covariance(0, 1) = model.covariance(1, 0) = 0.25;
  WriteRcaModel(dir.path() / "rca.h5", model);
  const RcaModel back = ReadRcaModel(dir.path() / "rca.h5");
  EXPECT_EQ(back.features, 123);
  EXPECT_LT((back.covariance - model.covariance).norm(), 1e-7);
  { std::ofstream(dir.path() / "junk.h5") << "not hdf5"; }
  EXPECT_THROW(ReadRcaModel(dir.path() / "junk.h5"), Error);
}

TEST(Knn, IndexAgreesWithBruteForce) {
  Random rng(9);
  DescriptorRows ref(500, 16), q(50, 16);
  for (int i = 0; i < ref.size(); ++i) ref.data()[i] = static_cast<float>(rng.Uniform());
  for (int i = 0; i < q.size(); ++i) q.data()[i] = static_cast<float>(rng.Uniform());
  std::vector<int> bi, fi;
  std::vector<float> bd, fd;
  BruteForceKnn(ref, q, 5, &bi, &bd);
  KnnIndex(ref, KnnIndex::Params()).Search(q, 5, 2000, &fi, &fd);  // checks >= size: exact
  EXPECT_EQ(bi, fi);
  for (int j = 0; j < 50; ++j)
    for (int k = 1; k < 5; ++k) EXPECT_LE(bd[5 * j + k - 1], bd[5 * j + k]);
}

}  // namespace
}  // namespace vloc
