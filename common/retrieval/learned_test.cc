#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>

#include "common/retrieval/learned.h"
#include "common/util/error.h"
#include "common/util/random.h"
#include "tests/support/temp_dir.h"

namespace vloc {
namespace {

// The tiny network of tests/support/make_tiny_onnx.py: 2 * channel means + (0, 0, 1).
std::filesystem::path TinyModel(const testing::TempDir& dir) {
  const std::filesystem::path path = dir / "tiny.onnx";
  const std::string command = std::string("/usr/bin/python3 ") + VLOC_SOURCE_DIR +
                              "/tests/support/make_tiny_onnx.py " + path.string();
  EXPECT_EQ(std::system(command.c_str()), 0) << "needs python3-onnx (scripts/packages.txt)";
  return path;
}

LearnedOptions Raw() {
  LearnedOptions o;
  o.max_image_side = 0;
  o.mean = {0, 0, 0};
  o.std = {1, 1, 1};
  o.l2_normalize = false;
  return o;
}

TEST(Learned, TinyOnnxNetworkGivesHandComputedDescriptor) {
  testing::TempDir dir;
  const auto model = TinyModel(dir);
  const cv::Mat rgb(48, 64, CV_8UC3, cv::Scalar(200, 100, 50));  // R, G, B
  LearnedDescriptor raw(model, Raw());
  const Eigen::VectorXf d = raw.Describe(rgb);
  ASSERT_EQ(d.size(), 3);
  EXPECT_NEAR(d[0], 2 * 200 / 255.0, 1e-4);
  EXPECT_NEAR(d[1], 2 * 100 / 255.0, 1e-4);
  EXPECT_NEAR(d[2], 2 * 50 / 255.0 + 1, 1e-4);
  // (OpenCV DNN convolves in float with its own summation order: ~1e-5 off.)
  // Mean / std per channel, then BGR order.
  LearnedOptions o = Raw();
  o.mean = {0.5f, 0.25f, 0.125f};
  o.std = {0.5f, 0.5f, 0.25f};
  const Eigen::VectorXf n = LearnedDescriptor(model, o).Describe(rgb);
  EXPECT_NEAR(n[0], 2 * (200 / 255.0 - 0.5) / 0.5, 1e-4);
  EXPECT_NEAR(n[2], 2 * (50 / 255.0 - 0.125) / 0.25 + 1, 1e-4);
  o.bgr = true;
  const Eigen::VectorXf b = LearnedDescriptor(model, o).Describe(rgb);
  EXPECT_NEAR(b[0], n[2] - 1, 1e-4);
  EXPECT_NEAR(b[2], n[0] + 1, 1e-4);
  // L2 normalization.
  LearnedOptions unit = Raw();
  unit.l2_normalize = true;
  const Eigen::VectorXf u = LearnedDescriptor(model, unit).Describe(rgb);
  EXPECT_NEAR(u.norm(), 1.0, 1e-6);
  EXPECT_NEAR(u[0] / u[2], d[0] / d[2], 1e-4);
}

TEST(Learned, ResizeKeepsTheImageMean) {
  testing::TempDir dir;
  const auto model = TinyModel(dir);
  Random rng(2);
  cv::Mat rgb(300, 400, CV_8UC3);
  for (int y = 0; y < rgb.rows; ++y)
    for (int x = 0; x < rgb.cols; ++x)
      rgb.at<cv::Vec3b>(y, x) = cv::Vec3b(rng.Int(256), rng.Int(256), rng.Int(256));
  const cv::Scalar mean = cv::mean(rgb);
  for (const auto& [w, h, side] : {std::tuple{224, 224, 0}, std::tuple{0, 0, 160}}) {
    LearnedOptions o = Raw();
    o.width = w;
    o.height = h;
    o.max_image_side = side;
    LearnedDescriptor net(model, o);
    const cv::Mat blob = net.Blob(rgb);
    EXPECT_EQ(blob.size[2], w > 0 ? 224 : 120);
    EXPECT_EQ(blob.size[3], w > 0 ? 224 : 160);
    const Eigen::VectorXf d = net.Describe(rgb);
    EXPECT_NEAR(d[1], 2 * mean[1] / 255.0, 2e-3) << w << " " << side;
  }
}

TEST(Learned, BadModelsGiveClearErrors) {
  testing::TempDir dir;
  EXPECT_THROW(LearnedDescriptor(dir / "missing.onnx", Raw()), Error);
  std::ofstream(dir / "junk.onnx") << "definitely not a network";
  EXPECT_THROW(LearnedDescriptor(dir / "junk.onnx", Raw()), FormatError);
  const auto model = TinyModel(dir);
  LearnedDescriptor net(model, Raw());
  EXPECT_THROW(net.Describe(cv::Mat(10, 10, CV_8UC1, cv::Scalar(3))), Error);
  LearnedOptions bad = Raw();
  bad.output_layer = "no_such_layer";
  LearnedDescriptor wrong(model, bad);
  EXPECT_THROW(wrong.Describe(cv::Mat(10, 10, CV_8UC3, cv::Scalar(3, 3, 3))), Error);
}

}  // namespace
}  // namespace vloc
