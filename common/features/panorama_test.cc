#include "common/features/panorama.h"

#include <gtest/gtest.h>

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "common/util/error.h"
#include "common/util/random.h"

namespace vloc {
namespace {

// A textured panorama: blurred noise at several scales (corners and blobs for SIFT).
cv::Mat Texture(int width, uint64_t seed) {
  Random rng(seed);
  cv::Mat sum(width / 2, width, CV_32F, cv::Scalar(0));
  for (int cell : {24, 12, 6}) {
    cv::Mat small(width / 2 / cell + 1, width / cell + 1, CV_32F);
    for (int y = 0; y < small.rows; ++y)
      for (int x = 0; x < small.cols; ++x)
        small.at<float>(y, x) = static_cast<float>(rng.Uniform());
    cv::Mat big;
    cv::resize(small, big, cv::Size(small.cols * cell, small.rows * cell), 0, 0, cv::INTER_CUBIC);
    sum += big(cv::Rect(0, 0, width, width / 2));
  }
  cv::Mat out;
  sum.convertTo(out, CV_8U, 255.0 / 3);
  return out;
}

TEST(PanoramaRectification, BandsCoverTheSphereOnce) {
  Random rng(5);
  for (int n = 1; n <= 4; ++n) {
    for (int k = 0; k < 2000; ++k) {
      const Eigen::Vector3d d =
          Eigen::Vector3d(rng.Normal(), rng.Normal(), rng.Normal()).normalized();
      int owners = 0;
      for (int m = 0; m < n; ++m)  // the bearing d seen by the camera rotated by alpha_m
        owners += InRectificationBand(RotationAboutX(m * M_PI / n).transpose() * d, n);
      EXPECT_EQ(owners, 1) << "n " << n << " d " << d.transpose();
    }
  }
}

TEST(PanoramaRectification, RotationResamplesTheSphere) {
  const cv::Mat image = Texture(256, 1);
  cv::Mat same = RotatePanorama(image, Eigen::Matrix3d::Identity());
  EXPECT_LT(cv::norm(same, image, cv::NORM_INF), 2);
  // There and back: equal up to two resamplings (ignore the rows near the poles).
  const Eigen::Matrix3d R = RotationAboutX(0.7);
  const cv::Mat back = RotatePanorama(RotatePanorama(image, R), R.transpose());
  const cv::Rect band(0, 32, 256, 64);
  EXPECT_LT(cv::norm(back(band), image(band), cv::NORM_L1) / band.area(), 6.0);
  EXPECT_THROW(RotatePanorama(cv::Mat(100, 150, CV_8UC1), R), Error);
}

TEST(PanoramaRectification, KeypointsLandWhereTheRotatedScenePutsThem) {
  // Features of a panorama and of the same panorama rotated by 90 deg about the forward axis
  // (what PR does not rotate about): mutual nearest neighbours must agree on the direction.
  const cv::Mat image = Texture(512, 2);
  Eigen::Matrix3d R;
  R << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  const cv::Mat rotated = RotatePanorama(image, R);
  SiftOptions sift;
  sift.max_image_side = 0;
  PanoramaRectificationOptions pr;
  pr.rotations = 3;
  const LocalFeatures a = ExtractPanoramaSift(image, sift, pr);
  const LocalFeatures b = ExtractPanoramaSift(rotated, sift, pr);
  ASSERT_GT(a.size(), 100);
  const EquirectangularCamera cam = EquirectangularCamera::Create(512, 256);
  int mutual = 0, agree = 0;
  for (int j = 0; j < b.size(); ++j) {
    Eigen::Index i = 0, back = 0;
    (a.descriptors.colwise() - b.descriptors.col(j)).colwise().squaredNorm().minCoeff(&i);
    (b.descriptors.colwise() - a.descriptors.col(i)).colwise().squaredNorm().minCoeff(&back);
    if (back != j) continue;
    ++mutual;
    const Eigen::Vector3d da = cam.Bearing({a.keypoints(i, 0) + 0.5, a.keypoints(i, 1) + 0.5});
    const Eigen::Vector3d db = R * cam.Bearing({b.keypoints(j, 0) + 0.5, b.keypoints(j, 1) + 0.5});
    agree += std::acos(std::clamp(da.dot(db), -1.0, 1.0)) < 0.5 * M_PI / 180;
  }
  EXPECT_GT(mutual, 50);
  EXPECT_GT(agree, 0.8 * mutual) << agree << " of " << mutual;
  // Every keypoint lies inside the original panorama.
  for (int i = 0; i < a.size(); ++i) {
    EXPECT_GE(a.keypoints(i, 0), -0.5);
    EXPECT_LT(a.keypoints(i, 0), 511.5);
  }
}

TEST(PanoramaRectification, RefusesWhatIsNotAPanorama) {
  PanoramaRectificationOptions pr;
  EXPECT_THROW(ExtractPanoramaSift(cv::Mat(480, 640, CV_8UC1, cv::Scalar(0)), SiftOptions(), pr),
               Error);
  pr.rotations = 0;
  EXPECT_THROW(ExtractPanoramaSift(Texture(256, 3), SiftOptions(), pr), Error);
}

}  // namespace
}  // namespace vloc
