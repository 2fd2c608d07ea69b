#include "common/localize/view_synthesis.h"

#include <gtest/gtest.h>

#include <random>

#include <opencv2/imgproc.hpp>

namespace vloc {
namespace {

double Psnr(const cv::Mat& a, const cv::Mat& b) {
  const double mse = cv::norm(a, b, cv::NORM_L2SQR) / (a.total() * a.channels());
  return mse == 0 ? 99.0 : 10 * std::log10(255.0 * 255.0 / mse);
}

// A textured fronto-parallel plane at depth `z` seen by `camera` at the origin: coloured
// points of every pixel (the scan), and the image itself.
ColouredPoints PlanePoints(const Camera& camera, double z, const cv::Mat& rgb) {
  ColouredPoints p;
  for (int y = 0; y < rgb.rows; ++y)
    for (int x = 0; x < rgb.cols; ++x) {
      p.xyz.push_back((camera.Unproject({x + 0.5, y + 0.5}) * z).cast<float>());
      p.rgb.push_back(rgb.at<cv::Vec3b>(y, x));
    }
  return p;
}

cv::Mat Texture(int w, int h) {
  std::mt19937 rng(3);
  cv::Mat noise(h, w, CV_8UC3);
  cv::randu(noise, 0, 255);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 2.0);
  return noise;
}

TEST(ViewSynthesis, RenderingAtTheDatabasePoseReproducesTheView) {
  const Camera camera = Camera::CreatePinhole(160, 120, 150, 150, 80, 60);
  const cv::Mat rgb = Texture(160, 120);
  const ColouredPoints points = PlanePoints(camera, 3.0, rgb);
  ViewSynthesisOptions o;
  o.splat_px = 1;
  const Rendering exact = RenderPoints(points, camera, Rigid3d(), o);
  EXPECT_GT(Psnr(exact.rgb, rgb), 60.0);  // every pixel lands on itself
  EXPECT_NEAR(exact.coverage, 1.0, 1e-9);
  // Splats of 2 px from every pixel: neighbours overwrite by depth order, still near-exact.
  o.splat_px = 2;
  EXPECT_GT(Psnr(RenderPoints(points, camera, Rigid3d(), o).rgb, rgb), 20.0);
}

TEST(ViewSynthesis, NearerSurfacesHideFartherOnes) {
  const Camera camera = Camera::CreatePinhole(80, 60, 70, 70, 40, 30);
  ColouredPoints points = PlanePoints(camera, 5.0, cv::Mat(60, 80, CV_8UC3, cv::Scalar(0, 0, 255)));
  // A red square at 2 m in front of the blue wall, covering the image centre; added last, so
  // only the z-buffer keeps the blue wall from showing through.
  const ColouredPoints front =
      PlanePoints(camera, 2.0, cv::Mat(60, 80, CV_8UC3, cv::Scalar(255, 0, 0)));
  for (size_t i = 0; i < front.xyz.size(); ++i) {
    const int x = static_cast<int>(i % 80), y = static_cast<int>(i / 80);
    if (x < 20 || x >= 60 || y < 15 || y >= 45) continue;
    points.xyz.insert(points.xyz.begin(), front.xyz[i]);  // nearer points drawn first
    points.rgb.insert(points.rgb.begin(), front.rgb[i]);
  }
  ViewSynthesisOptions o;
  o.splat_px = 1;
  const Rendering r = RenderPoints(points, camera, Rigid3d(), o);
  EXPECT_EQ(r.rgb.at<cv::Vec3b>(30, 40), cv::Vec3b(255, 0, 0));
  EXPECT_EQ(r.rgb.at<cv::Vec3b>(5, 5), cv::Vec3b(0, 0, 255));
}

TEST(ViewSynthesis, DensePvPrefersTheTruePose) {
  const Camera camera = Camera::CreatePinhole(160, 120, 150, 150, 80, 60);
  const cv::Mat rgb = Texture(160, 120);
  const ColouredPoints points = PlanePoints(camera, 3.0, rgb);
  ViewSynthesisOptions o;
  const DensePvScore at_truth = ScoreDensePv(rgb, RenderPoints(points, camera, Rigid3d(), o), o);
  const Rigid3d off(Eigen::Quaterniond(Eigen::AngleAxisd(0.03, Eigen::Vector3d::UnitY())),
                    Eigen::Vector3d(0.15, 0.05, 0));
  const DensePvScore moved = ScoreDensePv(rgb, RenderPoints(points, camera, off, o), o);
  EXPECT_GT(at_truth.cells, 100);
  EXPECT_GT(at_truth.score, 2 * moved.score) << at_truth.score << " vs " << moved.score;
  // Behind the camera: nothing rendered, no score.
  const Rigid3d behind(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, -10));
  const DensePvScore none = ScoreDensePv(rgb, RenderPoints(points, camera, behind, o), o);
  EXPECT_EQ(none.cells, 0);
  EXPECT_EQ(none.score, 0);
}

}  // namespace
}  // namespace vloc
