#include "common/image/image_io.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "common/util/error.h"
#include "tests/support/temp_dir.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

cv::Mat Gradient(int width, int height) {
  cv::Mat image(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      image.at<cv::Vec3b>(y, x) = cv::Vec3b(x * 255 / width, y * 255 / height, (x + y) % 256);
    }
  }
  return image;
}

TEST(ImageIo, PngRoundTripIsExact) {
  testing::TempDir dir;
  const cv::Mat image = Gradient(37, 21);
  WriteImage(dir / "a.png", image);
  const cv::Mat back = ReadImage(dir / "a.png");
  ASSERT_EQ(back.type(), CV_8UC3);
  EXPECT_EQ(cv::norm(image, back, cv::NORM_INF), 0.0);
  const ImageSize size = ReadImageSize(dir / "a.png");
  EXPECT_EQ(size.width, 37);
  EXPECT_EQ(size.height, 21);
  EXPECT_EQ(testing::CountEntries(dir.path()), 1) << "no temporary left";
}

TEST(ImageIo, JpegRoundTripIsClose) {
  testing::TempDir dir;
  const cv::Mat image = Gradient(64, 48);
  WriteImage(dir / "a.jpg", image, 98);
  const cv::Mat back = ReadImage(dir / "a.jpg");
  EXPECT_LT(cv::norm(image, back, cv::NORM_L1) / image.total() / 3, 3.0);
  const cv::Mat gray = ReadImage(dir / "a.jpg", ColorMode::kGray);
  EXPECT_EQ(gray.type(), CV_8UC1);
}

TEST(ImageIo, GreyIsTheRoundedLumaOfTheRgbRead) {
  testing::TempDir dir;
  WriteImage(dir / "a.jpg", Gradient(64, 48), 90);
  const cv::Mat rgb = ReadImage(dir / "a.jpg");
  const cv::Mat gray = ReadImage(dir / "a.jpg", ColorMode::kGray);
  int wrong = 0;
  for (int y = 0; y < rgb.rows; ++y)
    for (int x = 0; x < rgb.cols; ++x) {
      const cv::Vec3b p = rgb.at<cv::Vec3b>(y, x);
      wrong += gray.at<uint8_t>(y, x) != std::lround(0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2]);
    }
  EXPECT_EQ(wrong, 0);
  // GrayFromRgb of the RGB read is the grey read, byte for byte (one decode for both).
  EXPECT_EQ(cv::norm(GrayFromRgb(rgb), gray, cv::NORM_INF), 0);
  EXPECT_THROW(GrayFromRgb(gray), Error);
}

TEST(ImageIo, MissingAndCorruptFilesAreClearErrors) {
  testing::TempDir dir;
  EXPECT_THROW(ReadImage(dir / "missing.jpg"), Error);
  WriteImage(dir / "a.jpg", Gradient(64, 48));
  const std::string bytes = [&] {
    std::ifstream in(dir / "a.jpg", std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }();
  std::ofstream(dir / "garbage.jpg", std::ios::binary) << "this is not a jpeg";
  EXPECT_THROW(ReadImage(dir / "garbage.jpg"), FormatError);
  std::ofstream(dir / "truncated.png", std::ios::binary) << bytes.substr(0, 10);
  EXPECT_THROW(ReadImage(dir / "truncated.png"), Error);
}

TEST(ImageIo, DepthPng16BitWithScale) {
  testing::TempDir dir;
  cv::Mat depth(4, 5, CV_32FC1, cv::Scalar(2.5f));
  depth.at<float>(1, 1) = 0;    // no depth
  depth.at<float>(2, 3) = NAN;  // no depth
  depth.at<float>(3, 4) = 7.123f;
  WriteDepthMap(dir / "d.png", depth, 0.001);
  const cv::Mat back = ReadDepthMap(dir / "d.png", 5, 4, 0.001);
  EXPECT_NEAR(back.at<float>(0, 0), 2.5f, 1e-6);
  EXPECT_EQ(back.at<float>(1, 1), 0.0f);
  EXPECT_EQ(back.at<float>(2, 3), 0.0f);
  EXPECT_NEAR(back.at<float>(3, 4), 7.123f, 5e-4);
  EXPECT_THROW(ReadDepthMap(dir / "d.png", 6, 4, 0.001), FormatError) << "size mismatch";
  cv::Mat far(2, 2, CV_32FC1, cv::Scalar(100.0f));
  EXPECT_THROW(WriteDepthMap(dir / "far.png", far, 0.001), Error) << "66 km at 1 mm does not fit";
  EXPECT_FALSE(fs::exists(dir / "far.png"));
}

TEST(ImageIo, NormalAndLabelMapsRoundTrip) {
  testing::TempDir dir;
  cv::Mat normals(4, 5, CV_32FC3, cv::Scalar(0, 0, 0));  // (0, 0, 0): no normal
  normals.at<cv::Vec3f>(1, 2) = cv::Vec3f(0, 0, -1);
  normals.at<cv::Vec3f>(3, 4) = cv::Vec3f(0.6f, -0.8f, 0);
  normals.at<cv::Vec3f>(0, 0) = cv::Vec3f(3, 0, 4);  // written normalized
  WriteNormalMap(dir / "n.normal.png", normals);
  const cv::Mat back = ReadNormalMap(dir / "n.normal.png", 5, 4);
  ASSERT_EQ(back.type(), CV_32FC3);
  EXPECT_LT(cv::norm(back.at<cv::Vec3f>(1, 2) - cv::Vec3f(0, 0, -1)), 1e-4);
  EXPECT_LT(cv::norm(back.at<cv::Vec3f>(3, 4) - cv::Vec3f(0.6f, -0.8f, 0)), 1e-4);
  EXPECT_LT(cv::norm(back.at<cv::Vec3f>(0, 0) - cv::Vec3f(0.6f, 0, 0.8f)), 1e-4);
  EXPECT_EQ(back.at<cv::Vec3f>(2, 2), cv::Vec3f(0, 0, 0));
  // An 8-bit map (what many tools write) reads the same to within its quantization.
  cv::Mat eight(4, 5, CV_8UC3, cv::Scalar(128, 128, 0));  // (0, 0, -1)
  WriteImage(dir / "e.png", eight);
  EXPECT_LT(cv::norm(ReadNormalMap(dir / "e.png").at<cv::Vec3f>(0, 0) - cv::Vec3f(0, 0, -1)), 0.01);
  EXPECT_THROW(ReadNormalMap(dir / "n.normal.png", 6, 4), FormatError) << "size mismatch";
  cv::Mat labels(4, 5, CV_16UC1, cv::Scalar(0));
  labels.at<uint16_t>(2, 3) = 300;
  WriteImage(dir / "l.png", labels);
  const cv::Mat lb = ReadLabelMap(dir / "l.png", 5, 4);
  EXPECT_EQ(lb.type(), CV_16UC1);
  EXPECT_EQ(lb.at<uint16_t>(2, 3), 300);
  EXPECT_THROW(ReadLabelMap(dir / "n.normal.png"), FormatError) << "3 channels";
  EXPECT_THROW(ReadNormalMap(dir / "l.png"), FormatError) << "1 channel";
}

TEST(ImageIo, KaptureRawDepthRoundTrip) {
  testing::TempDir dir;
  cv::Mat depth(3, 4, CV_32FC1);
  for (int i = 0; i < 12; ++i) depth.at<float>(i / 4, i % 4) = 0.25f * i;
  WriteDepthMap(dir / "d.depth", depth);
  EXPECT_EQ(fs::file_size(dir / "d.depth"), 48u);
  const cv::Mat back = ReadDepthMap(dir / "d.depth", 4, 3);
  EXPECT_EQ(cv::norm(depth, back, cv::NORM_INF), 0.0);
  EXPECT_THROW(ReadDepthMap(dir / "d.depth", 5, 3), FormatError) << "wrong size from sensor";
  EXPECT_THROW(ReadDepthMap(dir / "d.depth"), Error) << "size required";
}

TEST(ImageIo, ExifFocalOfRealPhoto) {
  const fs::path photo = fs::path(VLOC_SOURCE_DIR) / "../shared/data/lund_door/images/DSC_0001.JPG";
  if (!fs::exists(photo)) GTEST_SKIP() << "shared data not present";
  // NIKON D60, 43 mm equivalent on a 1296x1936 image; the reference calibration says 2435 px.
  const auto focal = ExifFocalLengthPx(photo);
  ASSERT_TRUE(focal.has_value());
  EXPECT_NEAR(*focal, 43.0 / 36.0 * 1936, 1e-6);
  EXPECT_NEAR(*focal / 2435.38, 1.0, 0.1);
  testing::TempDir dir;
  WriteImage(dir / "plain.png", Gradient(8, 8));
  EXPECT_FALSE(ExifFocalLengthPx(dir / "plain.png").has_value());
}

}  // namespace
}  // namespace vloc
