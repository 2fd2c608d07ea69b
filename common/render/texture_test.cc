#include "common/render/texture.h"

#include <gtest/gtest.h>

namespace vloc {
namespace {

cv::Mat Checker(int size, int cell) {
  cv::Mat image(size, size, CV_8UC3);
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      const uint8_t v = ((x / cell + y / cell) % 2) ? 255 : 0;
      image.at<cv::Vec3b>(y, x) = cv::Vec3b(v, v, v);
    }
  }
  return image;
}

TEST(Texture, PyramidDownToOnePixel) {
  const Texture texture(Checker(64, 8));
  EXPECT_EQ(texture.num_levels(), 7);
  EXPECT_EQ(texture.level(6).cols, 1);
  EXPECT_NEAR(texture.level(6).at<cv::Vec3b>(0, 0)[0], 128, 1);
}

TEST(Texture, TexelCentresAreExactAndCoordinatesWrap) {
  const Texture texture(Checker(64, 8));
  EXPECT_FLOAT_EQ(texture.Sample(4.5f, 4.5f, 1.0f)[0], 0.0f);
  EXPECT_FLOAT_EQ(texture.Sample(12.5f, 4.5f, 1.0f)[0], 1.0f);
  EXPECT_FLOAT_EQ(texture.Sample(12.5f + 64, 4.5f - 128, 1.0f)[0], 1.0f);
  // Half-way between two texels of different value.
  EXPECT_NEAR(texture.Sample(8.0f, 4.5f, 1.0f)[0], 0.5f, 1e-6);
}

TEST(Texture, LargeFootprintAveragesTheTexture) {
  const Texture texture(Checker(64, 1));
  for (float u = 0; u < 64; u += 3.7f) {
    EXPECT_NEAR(texture.Sample(u, 2 * u, 16.0f)[1], 0.5f, 0.01f);
  }
}

}  // namespace
}  // namespace vloc
