#include "common/features/sift.h"

#include <gtest/gtest.h>

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "common/features/dense.h"
#include "common/util/random.h"

namespace vloc {
namespace {

// Gaussian blobs at known sub-pixel centres (hloc convention: pixel centres at integers).
cv::Mat Blobs(std::vector<Eigen::Vector2d>* centres, uint64_t seed) {
  Random rng(seed);
  cv::Mat image(480, 640, CV_32F, cv::Scalar(0.2));
  for (int by = 30; by < 460; by += 40) {
    for (int bx = 30; bx < 620; bx += 40) {
      const Eigen::Vector2d c(bx + rng.Uniform(), by + rng.Uniform());
      centres->push_back(c);
      const double s = rng.Uniform(2.5, 4.5);
      for (int y = by - 20; y < by + 20; ++y) {
        for (int x = bx - 20; x < bx + 20; ++x) {
          image.at<float>(y, x) += static_cast<float>(
              0.7 *
              std::exp(-((x - c.x()) * (x - c.x()) + (y - c.y()) * (y - c.y())) / (2 * s * s)));
        }
      }
    }
  }
  cv::Mat out;
  image.convertTo(out, CV_8U, 255);
  return out;
}

Eigen::Vector2d MeanOffset(const LocalFeatures& f, const std::vector<Eigen::Vector2d>& centres,
                           int* matched) {
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  *matched = 0;
  for (int i = 0; i < f.size(); ++i) {
    const Eigen::Vector2d k(f.keypoints(i, 0), f.keypoints(i, 1));
    double best = 1e9;
    Eigen::Vector2d nearest;
    for (const Eigen::Vector2d& c : centres) {
      if ((k - c).norm() < best) {
        best = (k - c).norm();
        nearest = c;
      }
    }
    if (best < 1.5 && f.scales[i] > 2.0) {
      sum += k - nearest;
      ++*matched;
    }
  }
  return sum / std::max(1, *matched);
}

TEST(Sift, OpenCvOffsetIsMeasuredAndCorrected) {
  std::vector<Eigen::Vector2d> centres;
  const cv::Mat image = Blobs(&centres, 1);
  SiftOptions raw;
  raw.offset_correction_px = 0.0;
  int matched = 0;
  const Eigen::Vector2d bias = MeanOffset(ExtractSift(image, raw), centres, &matched);
  EXPECT_GT(matched, 400);
  EXPECT_NEAR(bias.x(), 0.25, 0.03) << "OpenCV 4.6's known bias";
  EXPECT_NEAR(bias.y(), 0.25, 0.03);
  const Eigen::Vector2d corrected =
      MeanOffset(ExtractSift(image, SiftOptions()), centres, &matched);
  EXPECT_LT(corrected.norm(), 0.03);
}

TEST(Sift, DownscaledExtractionMapsBackToInputPixels) {
  std::vector<Eigen::Vector2d> centres;
  const cv::Mat image = Blobs(&centres, 2);
  cv::Mat big;
  cv::resize(image, big, cv::Size(), 2.0, 2.0, cv::INTER_CUBIC);
  for (Eigen::Vector2d& c : centres)
    c = 2.0 * (c + Eigen::Vector2d(0.5, 0.5)) - Eigen::Vector2d(0.5, 0.5);
  SiftOptions options;
  options.max_image_side = 640;  // extraction at half size
  int matched = 0;
  const LocalFeatures f = ExtractSift(big, options);
  EXPECT_EQ(f.image_width, 1280);
  const Eigen::Vector2d offset = MeanOffset(f, centres, &matched);
  EXPECT_GT(matched, 300);
  EXPECT_LT(offset.norm(), 0.08) << "in input pixels";
}

TEST(Sift, RootSiftBudgetAndUpright) {
  std::vector<Eigen::Vector2d> centres;
  const cv::Mat image = Blobs(&centres, 3);
  SiftOptions options;
  options.max_keypoints = 100;
  options.upright = true;
  const LocalFeatures f = ExtractSift(image, options);
  EXPECT_EQ(f.size(), 100);
  for (int i = 0; i < f.size(); ++i) {
    EXPECT_NEAR(f.descriptors.col(i).squaredNorm(), 1.0f, 1e-4) << "RootSIFT has unit L2 norm";
    EXPECT_EQ(f.orientations[i], 0.0f);
    if (i > 0) EXPECT_GE(f.scores[i - 1], f.scores[i]) << "strongest first";
  }
}

TEST(Sift, FlatImageHasNoFeatures) {
  const cv::Mat flat(100, 120, CV_8UC1, cv::Scalar(128));
  const LocalFeatures f = ExtractSift(flat, SiftOptions());
  EXPECT_EQ(f.size(), 0);
  EXPECT_EQ(f.descriptors.rows(), 128);
  EXPECT_EQ(DenseRootSift(flat, DenseSiftOptions()).cols(), 0) << "flat regions are dropped";
}

cv::Mat Texture(int width, int height, uint64_t seed) {
  Random rng(seed);
  cv::Mat noise(height / 4, width / 4, CV_8UC1);
  for (int y = 0; y < noise.rows; ++y) {
    for (int x = 0; x < noise.cols; ++x)
      noise.at<uint8_t>(y, x) = static_cast<uint8_t>(rng.Int(256));
  }
  cv::Mat image;
  cv::resize(noise, image, cv::Size(width, height), 0, 0, cv::INTER_CUBIC);
  return image;
}

TEST(DenseSift, GridSizeAndNormalization) {
  const cv::Mat image = Texture(320, 240, 4);
  DenseSiftOptions options;
  options.stride_px = 8;
  options.region_widths_px = {16, 32};
  const DescriptorMatrix d = DenseRootSift(image, options);
  // Grid points with the whole region inside: x in [2b, W - 2b] every 8 px.
  const int expected =
      ((320 - 16) / 8 + 1) * ((240 - 16) / 8 + 1) + ((320 - 32) / 8 + 1) * ((240 - 32) / 8 + 1);
  EXPECT_EQ(d.cols(), expected) << "textured everywhere: nothing dropped";
  for (Eigen::Index i = 0; i < d.cols(); i += 97) EXPECT_NEAR(d.col(i).squaredNorm(), 1.0f, 1e-4);
}

TEST(DenseSift, ShiftedImageGivesShiftedDescriptors) {
  // Shifting the image by one stride shifts the grid by one point: descriptors agree exactly
  // away from the border.
  const cv::Mat image = Texture(200, 120, 5);
  const cv::Mat shifted = image(cv::Rect(8, 0, 192, 120)).clone();
  DenseSiftOptions options;
  options.stride_px = 8;
  options.region_widths_px = {16};
  options.max_image_side = 0;
  const DescriptorMatrix a = DenseRootSift(image, options), b = DenseRootSift(shifted, options);
  const int cols_a = (200 - 16) / 8 + 1, cols_b = (192 - 16) / 8 + 1;
  for (int row = 2; row < 8; ++row) {
    for (int col = 2; col < cols_b - 2; ++col) {
      EXPECT_LT((a.col(row * cols_a + col + 1) - b.col(row * cols_b + col)).norm(), 1e-4)
          << row << "," << col;
    }
  }
}

TEST(DenseSift, FieldDescribesTheGridAndEveryPixel) {
  // The field gives the grid's descriptors at the grid points, unit RootSIFT anywhere inside,
  // and nothing where the region leaves the image.
  const cv::Mat image = Texture(160, 120, 6);
  const DenseSiftField field(image, 16);
  const LocalFeatures grid = DenseRootSiftFeatures(image, 4, 16);
  ASSERT_GT(grid.size(), 100);
  float d[128];
  for (Eigen::Index i = 0; i < grid.size(); i += 37) {
    ASSERT_TRUE(field.Describe(static_cast<int>(grid.keypoints(i, 0)),
                               static_cast<int>(grid.keypoints(i, 1)), 5e-5, d));
    const Eigen::VectorXf at = Eigen::Map<const Eigen::VectorXf>(d, 128);
    EXPECT_LT((at - Eigen::VectorXf(grid.descriptors.col(i))).norm(), 1e-5) << i;
  }
  ASSERT_TRUE(field.Describe(41, 37, 5e-5, d));
  EXPECT_NEAR(Eigen::Map<const Eigen::VectorXf>(d, 128).squaredNorm(), 1.0f, 1e-4);
  EXPECT_FALSE(field.Describe(7, 60, 5e-5, d));    // x < 8: the region leaves the image
  EXPECT_FALSE(field.Describe(80, 113, 5e-5, d));  // y + 8 > 120
}

TEST(DenseSift, EdgeEnergyIsInTheGradientOrientation) {
  cv::Mat edge(64, 64, CV_8UC1, cv::Scalar(40));
  edge(cv::Rect(32, 0, 32, 64)).setTo(220);  // vertical step: gradient along +x
  DenseSiftOptions options;
  options.stride_px = 4;
  options.region_widths_px = {16};
  options.max_image_side = 0;
  const DescriptorMatrix d = DenseRootSift(edge, options);
  ASSERT_GT(d.cols(), 0) << "regions on the edge are kept";
  Eigen::VectorXf per_orientation = Eigen::VectorXf::Zero(8);
  for (Eigen::Index i = 0; i < d.cols(); ++i) {
    for (int b = 0; b < 128; ++b) per_orientation[b % 8] += d(b, i) * d(b, i);
  }
  Eigen::Index best;
  per_orientation.maxCoeff(&best);
  EXPECT_EQ(best, 0) << "orientation bin 0 = gradient along +x";
  EXPECT_GT(per_orientation[0] / per_orientation.sum(), 0.8);
}

}  // namespace
}  // namespace vloc
