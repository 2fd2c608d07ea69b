#include "common/localize/dense_match.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <set>

#include <opencv2/imgproc.hpp>

#include "common/features/dense.h"
#include "common/localize/dense_network.h"
#include "common/util/error.h"

namespace vloc {
namespace {

// A textured grey image: blurred noise blobs at several scales.
cv::Mat Texture(int width, int height, uint64_t seed) {
  std::mt19937_64 rng(seed);
  cv::Mat acc(height, width, CV_32F, cv::Scalar(0));
  for (int scale : {3, 7, 15}) {
    cv::Mat noise(height, width, CV_32F);
    std::normal_distribution<float> n(0, 1);
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) noise.at<float>(y, x) = n(rng);
    cv::GaussianBlur(noise, noise, cv::Size(0, 0), scale);
    cv::normalize(noise, noise, -1, 1, cv::NORM_MINMAX);
    acc += noise;
  }
  cv::Mat out;
  cv::normalize(acc, acc, 0, 255, cv::NORM_MINMAX);
  acc.convertTo(out, CV_8U);
  return out;
}

TEST(DenseMatch, MutualNearestNeighboursAreMutual) {
  DescriptorMatrix a(2, 3), b(2, 2);
  a << 1, 0, 0.7071f, 0, 1, 0.7071f;
  b << 0, 1, 1, 0;
  const MutualMatches m = MutualNearestNeighbours(a, b);
  // a0 <-> b1 and a1 <-> b0 are mutual; a2 is nobody's nearest.
  ASSERT_EQ(m.pairs.size(), 2u);
  EXPECT_EQ(m.pairs[0], std::make_pair(0, 1));
  EXPECT_EQ(m.pairs[1], std::make_pair(1, 0));
  EXPECT_TRUE(MutualNearestNeighbours(a, DescriptorMatrix(2, 0)).pairs.empty());
}

TEST(DenseMatch, CoarseToFineFindsTheTrueShift) {
  const cv::Mat big = Texture(360, 280, 3);
  // The database image is the query shifted by (13, 6) px: a pixel (x, y) of the query is
  // (x - 13, y - 6) in the database.
  const cv::Mat q = big(cv::Rect(13, 6, 320, 240)).clone();
  const cv::Mat database = big(cv::Rect(0, 0, 320, 240)).clone();
  DenseMatchOptions o;
  const LocalFeatures qc = DenseRootSiftFeatures(q, o.coarse_stride_px, o.coarse_width_px);
  const LocalFeatures qf = DenseRootSiftFeatures(q, o.fine_stride_px, o.fine_width_px);
  const LocalFeatures dc = DenseRootSiftFeatures(database, o.coarse_stride_px, o.coarse_width_px);
  const LocalFeatures df = DenseRootSiftFeatures(database, o.fine_stride_px, o.fine_width_px);
  const DenseMatchResult m = CoarseToFineMatch(qc, qf, dc, df, o);
  EXPECT_GT(m.coarse_matches, 50);
  ASSERT_GT(m.fine.size(), 500u);
  int correct = 0;
  for (const auto& [qi, di] : m.fine) {
    const Eigen::Vector2f expected = qf.keypoints.row(qi).transpose() + Eigen::Vector2f(13, 6);
    // The grids are 4 px apart and the shift is not a multiple of 4: within 2.5 px is exact.
    if ((df.keypoints.row(di).transpose() - expected).norm() <= 2.9) ++correct;
  }
  EXPECT_GT(correct, 0.9 * m.fine.size()) << correct << " of " << m.fine.size();
  // One-to-one.
  std::set<int> qs, ds;
  for (const auto& [qi, di] : m.fine) qs.insert(qi), ds.insert(di);
  EXPECT_EQ(qs.size(), m.fine.size());
  EXPECT_EQ(ds.size(), m.fine.size());
}

TEST(DenseNetwork, FeatureMapCellsAreKeypointsAtTheirFootprintCentres) {
  // A 1 x 2 x 3 x 4 map over a 40 x 30 image: cells of 10 x 10 pixels.
  const int size[4] = {1, 2, 3, 4};
  cv::Mat blob(4, size, CV_32F, cv::Scalar(0));
  float* d = blob.ptr<float>();
  for (int p = 0; p < 12; ++p) {
    d[p] = static_cast<float>(p);  // channel 0
    d[12 + p] = 1.0f;              // channel 1
  }
  d[0] = d[12] = 0;  // cell (0, 0) is all zero: dropped
  const LocalFeatures f = FeatureMapToLocalFeatures(blob, 40, 30);
  ASSERT_EQ(f.size(), 11);
  EXPECT_FLOAT_EQ(f.keypoints(0, 0), 14.5f);  // cell (0, 1): x = 1.5 * 10 - 0.5
  EXPECT_FLOAT_EQ(f.keypoints(0, 1), 4.5f);
  EXPECT_FLOAT_EQ(f.keypoints(10, 0), 34.5f);  // cell (2, 3)
  EXPECT_FLOAT_EQ(f.keypoints(10, 1), 24.5f);
  EXPECT_NEAR(f.descriptors.col(0).norm(), 1.0, 1e-6);
  EXPECT_NEAR(f.descriptors(0, 0), 1 / std::sqrt(2.0), 1e-6);  // (1, 1) normalized
  EXPECT_THROW(FeatureMapToLocalFeatures(cv::Mat(3, 3, CV_32F), 10, 10), Error);
}

TEST(DenseNetwork, BlankRegionsOfAFeatureMapAreDropped) {
  // A 1 x 1 x 6 x 8 map over a 128 x 96 image (16 px cells); the image is textured on its left
  // half and blank on its right half.
  const int size[4] = {1, 1, 6, 8};
  cv::Mat blob(4, size, CV_32F, cv::Scalar(1));
  const LocalFeatures all = FeatureMapToLocalFeatures(blob, 128, 96);
  ASSERT_EQ(all.size(), 48);
  cv::Mat gray(96, 128, CV_8U, cv::Scalar(128));
  Texture(64, 96, 3).copyTo(gray(cv::Rect(0, 0, 64, 96)));
  const LocalFeatures kept = KeepTexturedRegions(all, gray, 16, 0.003);
  // Kept: cells whose 16 px region lies inside the image and touches the texture; the cells of
  // the blank half whose region sees no gradient are dropped.
  ASSERT_GT(kept.size(), 12);
  ASSERT_LT(kept.size(), 48);
  ASSERT_EQ(kept.descriptors.cols(), kept.size());
  ASSERT_EQ(kept.scales.size(), kept.size());
  for (int k = 0; k < kept.size(); ++k) EXPECT_LT(kept.keypoints(k, 0), 72.0f);
  // A 48 px region: the cells within 24 px of the border are dropped too.
  const LocalFeatures wide = KeepTexturedRegions(all, gray, 48, 0.003);
  for (int k = 0; k < wide.size(); ++k) {
    EXPECT_GE(wide.keypoints(k, 0), 23.5f);
    EXPECT_GE(wide.keypoints(k, 1), 23.5f);
    EXPECT_LE(wide.keypoints(k, 1), 72.5f);
  }
  EXPECT_GT(wide.size(), 0);
}

TEST(DenseNetwork, NormalOutputsBecomeUnitNormalMapsOfTheImage) {
  // A 1 x 3 x 2 x 2 output over a 20 x 10 image: left cells (0, 0, -2) (a wall, unnormalized),
  // right cells (0, -1, 0) (the floor); the bottom-right cell is zero.
  const int size[4] = {1, 3, 2, 2};
  cv::Mat blob(4, size, CV_32F, cv::Scalar(0));
  float* d = blob.ptr<float>();
  for (int p : {0, 2}) d[8 + p] = -2.0f;  // channel z, cells (0, 0) and (1, 0)
  d[4 + 1] = -1.0f;                       // channel y, cell (0, 1)
  const cv::Mat n = NormalMapFromBlob(blob, 20, 10);
  ASSERT_EQ(n.size(), cv::Size(20, 10));
  ASSERT_EQ(n.type(), CV_32FC3);
  EXPECT_LT(cv::norm(n.at<cv::Vec3f>(2, 1) - cv::Vec3f(0, 0, -1)), 1e-6);   // inside a wall cell
  EXPECT_LT(cv::norm(n.at<cv::Vec3f>(2, 18) - cv::Vec3f(0, -1, 0)), 1e-6);  // inside the floor
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 20; ++x) {
      const double norm = cv::norm(n.at<cv::Vec3f>(y, x));
      EXPECT_TRUE(norm == 0 || std::abs(norm - 1) < 1e-5) << x << "," << y;
    }
  EXPECT_THROW(NormalMapFromBlob(cv::Mat(4, std::vector<int>{1, 2, 2, 2}.data(), CV_32F), 4, 4),
               Error);
}

}  // namespace
}  // namespace vloc
