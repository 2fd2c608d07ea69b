#include "common/render/photometric.h"

#include <gtest/gtest.h>

namespace vloc {
namespace {

TEST(Photometric, ExposureWhiteBalanceAndGamma) {
  const cv::Mat linear(4, 4, CV_32FC3, cv::Scalar(0.25, 0.25, 0.25));
  PhotometricOptions options;
  options.gamma = 1.0f;
  EXPECT_EQ(ToPhotograph(linear, options, 1).at<cv::Vec3b>(0, 0)[0], 64);
  options.exposure = 2.0f;
  options.white_balance = {1.0f, 1.0f, 0.5f};
  const cv::Vec3b p = ToPhotograph(linear, options, 1).at<cv::Vec3b>(0, 0);
  EXPECT_EQ(p[0], 128);
  EXPECT_EQ(p[2], 64);
  options = PhotometricOptions();  // gamma 2.2 brightens mid-tones
  EXPECT_GT(ToPhotograph(linear, options, 1).at<cv::Vec3b>(0, 0)[0], 128);
}

TEST(Photometric, NoiseIsDeterministicPerSeed) {
  const cv::Mat linear(16, 16, CV_32FC3, cv::Scalar(0.3, 0.4, 0.5));
  PhotometricOptions options;
  options.noise_sigma = 3.0f;
  const cv::Mat a = ToPhotograph(linear, options, 7), b = ToPhotograph(linear, options, 7);
  const cv::Mat c = ToPhotograph(linear, options, 8);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(a, c, cv::NORM_INF), 0.0);
}

}  // namespace
}  // namespace vloc
