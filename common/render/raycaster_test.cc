#include "common/render/raycaster.h"

#include <gtest/gtest.h>

#include "common/util/random.h"

namespace vloc {
namespace {

// A textured room (box seen from inside) with random noise texture.
SceneMesh Room() {
  SceneMesh scene;
  cv::Mat noise(64, 64, CV_8UC3);
  Random rng(5);
  for (int y = 0; y < 64; ++y) {
    for (int x = 0; x < 64; ++x) {
      noise.at<cv::Vec3b>(y, x) = cv::Vec3b(rng.Int(256), rng.Int(256), rng.Int(256));
    }
  }
  Material m;
  m.texture = scene.AddTexture(noise);
  const int material = scene.AddMaterial(m);
  const int faces[6] = {material, material, material, material, material, material};
  scene.AddBox({-4, -3, -2}, {5, 6, 3}, faces, 8.0f);
  return scene;
}

TEST(RayCaster, HitsMatchRasterizedDepth) {
  const SceneMesh scene = Room();
  const RayCaster caster(scene);
  const Camera camera = Camera::CreatePinhole(80, 60, 70, 70, 40, 30);
  const Rigid3d cam_from_world(Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitY())),
                               Eigen::Vector3d(0.5, -0.2, 0.3));
  const RenderResult raster = RenderPerspective(scene, camera, cam_from_world);
  const Eigen::Vector3d centre = CameraCenter(cam_from_world);
  const Eigen::Matrix3d world_from_cam = cam_from_world.rotation.toRotationMatrix().transpose();
  for (int y = 1; y < 60; y += 7) {
    for (int x = 1; x < 80; x += 9) {
      const Eigen::Vector3d ray = camera.Unproject({x + 0.5, y + 0.5});
      const RayCaster::Hit hit = caster.Cast(centre, world_from_cam * ray.normalized());
      ASSERT_GE(hit.triangle, 0);
      EXPECT_NEAR(hit.distance / ray.norm(), raster.depth.at<float>(y, x), 1e-4);
    }
  }
}

TEST(RayCaster, EquirectangularPixelRayRoundTrip) {
  for (double x = 0.5; x < 64; x += 3.3) {
    for (double y = 0.5; y < 32; y += 2.1) {
      const Eigen::Vector2d back = EquirectangularPixel(EquirectangularRay(x, y, 64, 32), 64, 32);
      EXPECT_LT((back - Eigen::Vector2d(x, y)).norm(), 1e-9);
    }
  }
  // Centre column looks forward (+z), the top row up (-y).
  EXPECT_LT((EquirectangularRay(32, 16, 64, 32) - Eigen::Vector3d(0, 0, 1)).norm(), 1e-12);
  EXPECT_LT((EquirectangularRay(48, 16, 64, 32) - Eigen::Vector3d(1, 0, 0)).norm(), 1e-12);
  EXPECT_NEAR(EquirectangularRay(10, 0, 64, 32).y(), -1.0, 1e-12);
}

TEST(RayCaster, PanoramaAgreesWithPerspectiveView) {
  const SceneMesh scene = Room();
  const RayCaster caster(scene);
  const Rigid3d cam_from_world(
      Eigen::Quaterniond(Eigen::AngleAxisd(-0.4, Eigen::Vector3d::UnitY())),
      Eigen::Vector3d(-0.5, 0.2, 0.1));
  RenderOptions options;
  options.supersample = 1;
  const RenderResult pano = RenderEquirectangular(caster, 720, 360, cam_from_world, options);
  const Camera camera = Camera::CreatePinhole(100, 80, 90, 90, 50, 40);
  const RenderResult view = RenderPerspective(scene, camera, cam_from_world, options);
  double error = 0;
  int n = 0;
  for (int y = 5; y < 80; y += 6) {
    for (int x = 5; x < 100; x += 6) {
      const Eigen::Vector3d ray = camera.Unproject({x + 0.5, y + 0.5});
      const Eigen::Vector2d p = EquirectangularPixel(ray, 720, 360);
      const int px = static_cast<int>(p.x()), py = static_cast<int>(p.y());
      // Range in the panorama = z * |ray| in the view.
      EXPECT_NEAR(pano.depth.at<float>(py, px), view.depth.at<float>(y, x) * ray.norm(),
                  0.05 * view.depth.at<float>(y, x));
      error += cv::norm(pano.rgb.at<cv::Vec3f>(py, px) - view.rgb.at<cv::Vec3f>(y, x));
      ++n;
    }
  }
  EXPECT_LT(error / n, 0.15) << "mean colour difference between panorama and perspective view";
}

TEST(RayCaster, EmptySceneIsAllSky) {
  SceneMesh scene;
  const RayCaster caster(scene);
  EXPECT_EQ(caster.Cast({0, 0, 0}, {0, 0, 1}).triangle, -1);
  RenderOptions options;
  options.supersample = 1;
  const RenderResult r = RenderEquirectangular(caster, 16, 8, Rigid3d(), options);
  EXPECT_EQ(cv::countNonZero(r.depth), 0);
}

}  // namespace
}  // namespace vloc
