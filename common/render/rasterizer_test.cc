#include "common/render/rasterizer.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "common/util/error.h"

namespace vloc {
namespace {

// Camera at the origin looking along +z (cam_from_world = identity).
const Camera kCamera = Camera::CreatePinhole(160, 120, 150, 150, 80, 60);

int PlainMaterial(SceneMesh* scene, const Eigen::Vector3f& colour) {
  Material m;
  m.color = colour;
  m.unlit = true;
  return scene->AddMaterial(m);
}

// A fronto-parallel square of side `size` centred at `centre`.
void AddSquare(SceneMesh* scene, const Eigen::Vector3d& centre, double size, int material) {
  scene->AddQuad(centre - Eigen::Vector3d(size / 2, size / 2, 0), {size, 0, 0}, {0, size, 0},
                 material, 1.0f);
}

// Black sky, so that only the surfaces contribute to centroids.
RenderOptions BlackSky() {
  RenderOptions options;
  options.lighting.sky_zenith.setZero();
  options.lighting.sky_horizon.setZero();
  return options;
}

// Centroid (COLMAP pixel convention) of pixels whose red channel exceeds 0.5.
Eigen::Vector2d RedCentroid(const cv::Mat& rgb) {
  double sx = 0, sy = 0, n = 0;
  for (int y = 0; y < rgb.rows; ++y) {
    for (int x = 0; x < rgb.cols; ++x) {
      const float r = rgb.at<cv::Vec3f>(y, x)[0];
      sx += r * (x + 0.5);
      sy += r * (y + 0.5);
      n += r;
    }
  }
  return {sx / n, sy / n};
}

TEST(Rasterizer, DepthOfPlanesMatchesGeometry) {
  SceneMesh scene;
  const int grey = PlainMaterial(&scene, {0.5f, 0.5f, 0.5f});
  // A plane slanted about the y axis: z = 4 + 0.5 x.
  scene.AddQuad({-10, -10, -1}, {20, 0, 10}, {0, 20, 0}, grey, 1.0f);
  const RenderResult r = RenderPerspective(scene, kCamera, Rigid3d());
  for (int y = 5; y < 120; y += 17) {
    for (int x = 3; x < 160; x += 13) {
      const Eigen::Vector3d ray = kCamera.Unproject({x + 0.5, y + 0.5});
      const double z = 4.0 / (1.0 - 0.5 * ray.x());  // ray*z on the plane z = 4 + 0.5 x
      EXPECT_NEAR(r.depth.at<float>(y, x), z, 1e-4 * z) << x << "," << y;
    }
  }
}

TEST(Rasterizer, SkyHasNoDepthAndNearerSurfacesOcclude) {
  SceneMesh scene;
  const int red = PlainMaterial(&scene, {1, 0, 0});
  const int blue = PlainMaterial(&scene, {0, 0, 1});
  AddSquare(&scene, {0, 0, 10}, 4, blue);
  AddSquare(&scene, {0, 0, 5}, 1, red);  // in front, smaller
  const RenderResult r = RenderPerspective(scene, kCamera, Rigid3d());
  EXPECT_EQ(r.depth.at<float>(0, 0), 0.0f);
  EXPECT_NEAR(r.depth.at<float>(60, 80), 5.0f, 1e-5);
  EXPECT_NEAR(r.rgb.at<cv::Vec3f>(60, 80)[0], 1.0f, 1e-6);
  EXPECT_NEAR(r.depth.at<float>(60, 80 + 25), 10.0f, 1e-5);  // blue beside the red square
  EXPECT_NEAR(r.rgb.at<cv::Vec3f>(60, 105)[2], 1.0f, 1e-6);
}

TEST(Rasterizer, ProjectedPointLandsAtCamerasProjection) {
  SceneMesh scene;
  const int red = PlainMaterial(&scene, {1, 0, 0});
  const Eigen::Vector3d point(0.73, -0.41, 6.0);
  AddSquare(&scene, point, 0.2, red);
  // A camera rotated and moved away from the world origin.
  const Rigid3d cam_from_world(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.1, Eigen::Vector3d(0.2, 1, 0).normalized())),
      Eigen::Vector3d(0.3, 0.1, 0.5));
  const RenderResult r = RenderPerspective(scene, kCamera, cam_from_world, BlackSky());
  const auto expected = kCamera.Project(cam_from_world * point);
  ASSERT_TRUE(expected.has_value());
  // The square is tilted a little by the rotation; its centroid projects within 0.05 px.
  EXPECT_LT((RedCentroid(r.rgb) - *expected).norm(), 0.05);
}

TEST(Rasterizer, DistortedCameraMatchesItsProjection) {
  SceneMesh scene;
  const int red = PlainMaterial(&scene, {1, 0, 0});
  const Camera camera =
      Camera::Create(CameraModelId::kSimpleRadial, 160, 120, {150, 80, 60, -0.15});
  const Eigen::Vector3d point(2.2, 1.4, 5.0);  // near the image corner, where distortion is large
  AddSquare(&scene, point, 0.15, red);
  const RenderResult r = RenderPerspective(scene, camera, Rigid3d(), BlackSky());
  const auto expected = camera.Project(point);
  const auto undistorted = kCamera.Project(point);
  ASSERT_TRUE(expected && undistorted);
  EXPECT_GT((*expected - *undistorted).norm(), 3.0) << "the test point must see real distortion";
  EXPECT_LT((RedCentroid(r.rgb) - *expected).norm(), 0.2);
}

TEST(Rasterizer, MipMappingRemovesAliasingOfFarTextures) {
  cv::Mat checker(256, 256, CV_8UC3);
  for (int y = 0; y < 256; ++y) {
    for (int x = 0; x < 256; ++x) {
      const uint8_t v = ((x + y) % 2) ? 255 : 0;
      checker.at<cv::Vec3b>(y, x) = cv::Vec3b(v, v, v);
    }
  }
  SceneMesh scene;
  Material m;
  m.texture = scene.AddTexture(checker);
  m.unlit = true;
  const int material = scene.AddMaterial(m);
  // A far plane: one pixel covers ~20 texels.
  scene.AddQuad({-50, -50, 30}, {100, 0, 0}, {0, 100, 0}, material, 100.0f);
  RenderOptions options;
  options.supersample = 1;
  const RenderResult r = RenderPerspective(scene, kCamera, Rigid3d(), options);
  cv::Scalar mean, stddev;
  cv::meanStdDev(r.rgb, mean, stddev);
  EXPECT_NEAR(mean[0], 0.5, 0.02);
  EXPECT_LT(stddev[0], 0.02) << "aliasing would give a noisy black/white pattern";
}

TEST(Rasterizer, SurfaceBehindTheCameraIsClipped) {
  SceneMesh scene;
  const int red = PlainMaterial(&scene, {1, 0, 0});
  // A ground plane crossing the camera plane: only its part in front is drawn.
  scene.AddQuad({-50, 1, -50}, {100, 0, 0}, {0, 0, 100}, red, 1.0f);
  const RenderResult r = RenderPerspective(scene, kCamera, Rigid3d());
  EXPECT_EQ(r.depth.at<float>(10, 80), 0.0f) << "above the horizon: sky";
  const float d = r.depth.at<float>(119, 80);  // bottom row: ray y = 59.5/150
  EXPECT_NEAR(d, 1.0 / (59.5 / 150), 1e-3);
}

TEST(Rasterizer, RejectsBadOptions) {
  SceneMesh scene;
  RenderOptions options;
  options.supersample = 2;
  EXPECT_THROW(RenderPerspective(scene, kCamera, Rigid3d(), options), Error);
}

}  // namespace
}  // namespace vloc
