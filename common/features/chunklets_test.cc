#include "common/features/chunklets.h"

#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/LU>
#include <opencv2/imgproc.hpp>

#include "common/util/error.h"
#include "common/util/random.h"

namespace vloc {
namespace {

TEST(Chunklets, AsiftSampling) {
  // t = 1 once; then floor(180 / (72 / t)) + 1 longitudes per tilt: 4, 5, 8, 10, 15.
  const auto p = AffineViewParameters(AffineSimulationOptions());
  ASSERT_EQ(p.size(), 43u);
  EXPECT_EQ(p[0], std::make_pair(1.0, 0.0));
  int t4 = 0;
  for (const auto& [t, phi] : p) {
    t4 += t == 4.0;
    EXPECT_LT(phi, 180.0);
  }
  EXPECT_EQ(t4, 10);
}

TEST(Chunklets, ViewsMapPointsByTheirAffineMap) {
  for (const auto& [tilt, phi] : {std::make_pair(2.0, 30.0), std::make_pair(4.0, 120.0),
                                  std::make_pair(1.4142135623730951, 0.0)}) {
    cv::Mat image(160, 200, CV_8UC1, cv::Scalar(0));
    const Eigen::Vector2d x(123, 57);
    cv::circle(image, cv::Point(123, 57), 3, cv::Scalar(255), -1);
    cv::GaussianBlur(image, image, cv::Size(0, 0), 2.0);
    const AffineView v = SynthesizeAffineView(image, tilt, phi, 0.8);
    cv::Point peak;
    cv::minMaxLoc(v.image, nullptr, nullptr, nullptr, &peak);
    const Eigen::Vector2d expected = v.A * x + v.b;
    EXPECT_NEAR(peak.x, expected.x(), 1.0) << tilt << " " << phi;
    EXPECT_NEAR(peak.y, expected.y(), 1.0) << tilt << " " << phi;
    EXPECT_NEAR(v.A.determinant(), 1 / tilt, 0.02 / tilt);
    EXPECT_EQ(v.mask.size(), v.image.size());
    EXPECT_GT(v.mask.at<uchar>(peak), 0);
  }
}

ViewFeature Feature(double x, double y, double scale, double angle, float score, int view) {
  ViewFeature f;
  f.position = {x, y};
  f.ellipse = scale * scale * Eigen::Matrix2d::Identity();
  f.orientation = {std::cos(angle), std::sin(angle)};
  f.score = score;
  f.view = view;
  return f;
}

TEST(Chunklets, GroupingFollowsEquation26) {
  ViewFeatures v;
  v.features = {
      Feature(10, 10, 2.0, 0.1, 5, 0),    // seed of chunklet A
      Feature(11, 11, 2.1, 0.2, 4, 1),    // A: close, similar area and angle
      Feature(12.5, 10, 1.9, 0.0, 3, 2),  // A
      Feature(10, 10, 2.0, 1.6, 2, 3),    // angle off by 1.5 rad: its own chunklet
      Feature(10, 11, 4.0, 0.1, 1, 4),    // area ratio 1/4: its own chunklet
      Feature(20, 10, 2.0, 0.1, 6, 5),    // far away: its own chunklet
  };
  Random rng(3);
  v.descriptors.resize(4, 6);
  for (int i = 0; i < 6; ++i)
    for (int d = 0; d < 4; ++d) v.descriptors(d, i) = static_cast<float>(rng.Uniform());
  const Chunklets c = GroupChunklets(v, ChunkletOptions());
  ASSERT_EQ(c.features.size(), 4);
  EXPECT_EQ(c.singletons, 3);
  // Largest first: chunklet A, centred at its members' mean position.
  EXPECT_EQ(c.variation.sizes[0], 3);
  EXPECT_NEAR(c.features.keypoints(0, 0), (10 + 11 + 12.5) / 3, 1e-5);
  EXPECT_NEAR(c.features.keypoints(0, 1), 31.0 / 3, 1e-5);
  // Eq. 2.7 reproduced by the stored eigenpairs (rank 2 for 3 members).
  Eigen::MatrixXd X(4, 3);
  for (int j = 0; j < 3; ++j) X.col(j) = v.descriptors.col(j).cast<double>();
  const Eigen::VectorXd mean = X.rowwise().mean();
  EXPECT_LT((c.features.descriptors.col(0).cast<double>() - mean).norm(), 1e-6);
  X.colwise() -= mean;
  const Eigen::MatrixXd sigma = X * X.transpose() / 3;
  ASSERT_EQ(c.variation.offsets[1], 2);
  Eigen::MatrixXd rebuilt = Eigen::MatrixXd::Zero(4, 4);
  for (int k = 0; k < 2; ++k) {
    const Eigen::VectorXd u = c.variation.basis.col(k).cast<double>();
    EXPECT_NEAR(u.norm(), 1.0, 1e-5);
    rebuilt += c.variation.eigenvalues[k] * u * u.transpose();
  }
  EXPECT_LT((rebuilt - sigma).norm(), 1e-5);
  EXPECT_NO_THROW(c.variation.Check(4, 4));
  // Eq. 2.8 over one image: (1/N) sum N_i Sigma_i, N counting the singletons too.
  CommonCovariance common(4);
  common.Add(c.variation);
  EXPECT_EQ(common.features(), 6);
  EXPECT_LT((common.Covariance() - 3 * sigma / 6).norm(), 1e-5);
  // A budget keeps the largest.
  ChunkletOptions budget;
  budget.max_chunklets = 1;
  EXPECT_EQ(GroupChunklets(v, budget).variation.sizes[0], 3);
}

TEST(Chunklets, RealViewsGroupIntoChunklets) {
  Random rng(4);
  cv::Mat image(240, 320, CV_8UC1, cv::Scalar(128));
  for (int k = 0; k < 60; ++k)
    cv::circle(image, cv::Point(rng.Int(320), rng.Int(240)), 3 + rng.Int(8),
               cv::Scalar(rng.Int(256)), -1, cv::LINE_AA);
  cv::GaussianBlur(image, image, cv::Size(0, 0), 1.0);
  AffineSimulationOptions few;
  few.tilts = {1.0, 1.4142135623730951, 2.0};
  const ViewFeatures views = ExtractViewFeatures(image, SiftOptions(), few, 2);
  EXPECT_EQ(views.views, 10);
  ASSERT_GT(views.features.size(), 100u);
  for (const ViewFeature& f : views.features) {  // mapped back inside the original image
    EXPECT_GT(f.position.x(), -2);
    EXPECT_LT(f.position.x(), 322);
  }
  const Chunklets c = GroupChunklets(views, ChunkletOptions());
  EXPECT_LT(c.features.size(), 0.7 * views.features.size());
  EXPECT_GE(c.variation.sizes.maxCoeff(), 5);  // some keypoints are seen in many views
  EXPECT_GT(c.variation.basis.cols(), 0);
  EXPECT_NO_THROW(c.variation.Check(c.features.size(), 128));
  EXPECT_THROW(ExtractViewFeatures(cv::Mat(), SiftOptions(), few), Error);
}

}  // namespace
}  // namespace vloc
