#include "common/camera/camera.h"

#include <gtest/gtest.h>

#include <random>

#include "common/util/error.h"

namespace vloc {
namespace {

std::vector<Camera> AllModels() {
  return {
      Camera::Create(CameraModelId::kSimplePinhole, 640, 480, {500, 320, 240}),
      Camera::Create(CameraModelId::kPinhole, 640, 480, {510, 490, 321, 239}),
      // The Lund door camera (../shared/data/lund_door).
      Camera::Create(CameraModelId::kSimpleRadial, 1296, 1936, {2435.38, 648, 968, -0.0336422}),
      Camera::Create(CameraModelId::kRadial, 1024, 768, {700, 512, 384, -0.12, 0.03}),
      Camera::Create(CameraModelId::kOpenCV, 1024, 768,
                     {700, 705, 510, 380, -0.2, 0.05, 1e-3, -5e-4}),
  };
}

TEST(Camera, ModelIdsAndNamesMatchColmap) {
  EXPECT_EQ(static_cast<int>(CameraModelFromName("SIMPLE_PINHOLE")), 0);
  EXPECT_EQ(static_cast<int>(CameraModelFromName("PINHOLE")), 1);
  EXPECT_EQ(static_cast<int>(CameraModelFromName("SIMPLE_RADIAL")), 2);
  EXPECT_EQ(static_cast<int>(CameraModelFromName("RADIAL")), 3);
  EXPECT_EQ(static_cast<int>(CameraModelFromName("OPENCV")), 4);
  EXPECT_EQ(CameraModelNumParams(CameraModelId::kOpenCV), 8);
  EXPECT_THROW(CameraModelFromName("FISHEYE"), Error);
}

TEST(Camera, ProjectUnprojectInverseEveryModel) {
  std::mt19937 rng(7);
  for (const Camera& camera : AllModels()) {
    std::uniform_real_distribution<double> ux(0, camera.width), uy(0, camera.height);
    for (int i = 0; i < 500; ++i) {
      const Eigen::Vector2d pixel(ux(rng), uy(rng));
      const Eigen::Vector3d ray = camera.Unproject(pixel);
      const double depth = 0.5 + i * 0.1;
      const auto back = camera.Project(ray * depth);
      ASSERT_TRUE(back.has_value());
      EXPECT_LT((*back - pixel).norm(), 1e-9) << camera.ModelName() << " at " << pixel.transpose();
    }
  }
}

TEST(Camera, ImgFromCamInverseOfCamFromImg) {
  for (const Camera& camera : AllModels()) {
    for (double x = -0.5; x <= 0.5; x += 0.05) {
      for (double y = -0.4; y <= 0.4; y += 0.05) {
        const Eigen::Vector2d n(x, y);
        EXPECT_LT((camera.CamFromImg(camera.ImgFromCam(n)) - n).norm(), 1e-12)
            << camera.ModelName();
      }
    }
  }
}

TEST(Camera, PinholeProjectionIsKTimesPoint) {
  const Camera camera = Camera::CreatePinhole(640, 480, 500, 400, 320, 240);
  const auto p = camera.Project({0.2, -0.1, 2.0});
  ASSERT_TRUE(p);
  EXPECT_NEAR(p->x(), 500 * 0.1 + 320, 1e-12);
  EXPECT_NEAR(p->y(), 400 * -0.05 + 240, 1e-12);
  EXPECT_FALSE(camera.Project({0, 0, -1}).has_value());
  EXPECT_FALSE(camera.Project({0, 0, 0}).has_value());
}

TEST(Camera, RadialDistortionMovesPointsInward) {
  const Camera camera = AllModels()[3];  // k1 < 0: barrel
  const Eigen::Vector2d corner_ideal(1000, 700);
  const Eigen::Vector2d distorted = camera.DistortPixel(corner_ideal);
  const Eigen::Vector2d centre(camera.PrincipalX(), camera.PrincipalY());
  EXPECT_LT((distorted - centre).norm(), (corner_ideal - centre).norm());
  EXPECT_LT((camera.UndistortPixel(distorted) - corner_ideal).norm(), 1e-9);
  EXPECT_FALSE(camera.Undistorted().HasDistortion());
  EXPECT_EQ(camera.Undistorted().ModelName(), "PINHOLE");
}

TEST(Camera, ScaledHalvesIntrinsics) {
  const Camera camera = AllModels()[4].Scaled(0.5);
  EXPECT_EQ(camera.width, 512);
  EXPECT_DOUBLE_EQ(camera.FocalX(), 350);
  EXPECT_DOUBLE_EQ(camera.PrincipalY(), 190);
  EXPECT_DOUBLE_EQ(camera.params[4], -0.2) << "distortion unchanged";
}

TEST(Camera, CreateRejectsBadInput) {
  EXPECT_THROW(Camera::Create(CameraModelId::kPinhole, 640, 480, {500, 320, 240}), Error);
  EXPECT_THROW(Camera::Create(CameraModelId::kSimplePinhole, 0, 480, {500, 320, 240}), Error);
  EXPECT_THROW(Camera::Create(CameraModelId::kSimplePinhole, 640, 480, {-5, 320, 240}), Error);
  EXPECT_THROW(Camera::Create(CameraModelId::kSimplePinhole, 640, 480, {NAN, 320, 240}), Error);
}

TEST(Camera, HlocPixelConventionIsHalfPixelShift) {
  EXPECT_EQ(ColmapFromHlocPixel({0, 0}), Eigen::Vector2d(0.5, 0.5));
  EXPECT_EQ(HlocFromColmapPixel({0.5, 0.5}), Eigen::Vector2d(0, 0));
}

}  // namespace
}  // namespace vloc
