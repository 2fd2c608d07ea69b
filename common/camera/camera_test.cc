#include "common/camera/camera.h"
#include "common/camera/equirectangular.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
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
      // A GoPro-like fisheye and a wide FULL_OPENCV lens (coefficients of real calibrations'
      // order of magnitude).
      Camera::Create(CameraModelId::kOpenCVFisheye, 1280, 960,
                     {560, 561, 641, 479, 0.05, -0.01, 0.003, -0.0004}),
      Camera::Create(CameraModelId::kFullOpenCV, 1024, 768,
                     {650, 652, 512, 384, -0.08, 0.01, 5e-4, -3e-4, 0.001, 0.02, 0.004, 5e-4}),
  };
}

// COLMAP 3.8's Distortion() of OpenCVFisheyeCameraModel and FullOpenCVCameraModel
// (src/base/camera_models.h), written out here independently of camera.cc: du, dv are added to
// the normalized coordinates.
Eigen::Vector2d ColmapDistortion(const Camera& camera, double u, double v) {
  const std::vector<double>& p = camera.params;
  double du = 0, dv = 0;
  if (camera.model == CameraModelId::kOpenCVFisheye) {
    const double k1 = p[4], k2 = p[5], k3 = p[6], k4 = p[7];
    const double r = std::sqrt(u * u + v * v);
    if (r > std::numeric_limits<double>::epsilon()) {
      const double theta = std::atan(r);
      const double theta2 = theta * theta, theta4 = theta2 * theta2, theta6 = theta4 * theta2,
                   theta8 = theta4 * theta4;
      const double thetad = theta * (1 + k1 * theta2 + k2 * theta4 + k3 * theta6 + k4 * theta8);
      du = u * thetad / r - u;
      dv = v * thetad / r - v;
    }
  } else {
    const double k1 = p[4], k2 = p[5], p1 = p[6], p2 = p[7], k3 = p[8], k4 = p[9], k5 = p[10],
                 k6 = p[11];
    const double u2 = u * u, uv = u * v, v2 = v * v, r2 = u2 + v2, r4 = r2 * r2, r6 = r4 * r2;
    const double radial = (1 + k1 * r2 + k2 * r4 + k3 * r6) / (1 + k4 * r2 + k5 * r4 + k6 * r6);
    du = u * radial + 2 * p1 * uv + p2 * (r2 + 2 * u2) - u;
    dv = v * radial + 2 * p2 * uv + p1 * (r2 + 2 * v2) - v;
  }
  // ImageFromWorld: x = fx (u + du) + cx.
  return {p[0] * (u + du) + p[2], p[1] * (v + dv) + p[3]};
}

TEST(Camera, FisheyeAndFullOpenCVFollowColmapsFormulas) {
  for (const Camera& camera : AllModels()) {
    if (camera.model != CameraModelId::kOpenCVFisheye && camera.model != CameraModelId::kFullOpenCV)
      continue;
    for (double u = -0.9; u <= 0.9; u += 0.1) {
      for (double v = -0.7; v <= 0.7; v += 0.1) {
        const Eigen::Vector2d expected = ColmapDistortion(camera, u, v);
        EXPECT_LT((camera.ImgFromCam({u, v}) - expected).norm(), 1e-9)
            << camera.ModelName() << " at " << u << ", " << v;
      }
    }
    EXPECT_TRUE(camera.HasDistortion());
    EXPECT_EQ(camera.FocalY(), camera.params[1]);
    EXPECT_EQ(camera.PrincipalY(), camera.params[3]);
    const Camera half = camera.Scaled(0.5);
    EXPECT_EQ(half.params[3], camera.params[3] / 2);
    EXPECT_EQ(half.params[4], camera.params[4]) << "distortion is unchanged";
  }
  // Far off-axis a fisheye keeps mapping monotonically (60 degrees from the axis).
  const Camera fisheye = AllModels()[5];
  const double u = std::tan(60 * M_PI / 180);
  EXPECT_GT(fisheye.ImgFromCam({u, 0}).x(), fisheye.ImgFromCam({u * 0.9, 0}).x());
  EXPECT_LT((fisheye.CamFromImg(fisheye.ImgFromCam({u, 0})) - Eigen::Vector2d(u, 0)).norm(), 1e-9);
}

TEST(Camera, ModelIdsAndNamesMatchColmap) {
  EXPECT_EQ(static_cast<int>(CameraModelFromName("SIMPLE_PINHOLE")), 0);
  EXPECT_EQ(static_cast<int>(CameraModelFromName("PINHOLE")), 1);
  EXPECT_EQ(static_cast<int>(CameraModelFromName("SIMPLE_RADIAL")), 2);
  EXPECT_EQ(static_cast<int>(CameraModelFromName("RADIAL")), 3);
  EXPECT_EQ(static_cast<int>(CameraModelFromName("OPENCV")), 4);
  EXPECT_EQ(CameraModelNumParams(CameraModelId::kOpenCV), 8);
  EXPECT_EQ(static_cast<int>(CameraModelFromName("OPENCV_FISHEYE")), 5);
  EXPECT_EQ(CameraModelNumParams(CameraModelId::kOpenCVFisheye), 8);
  EXPECT_EQ(static_cast<int>(CameraModelFromName("FULL_OPENCV")), 6);
  EXPECT_EQ(CameraModelNumParams(CameraModelId::kFullOpenCV), 12);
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

namespace vloc {
namespace {

TEST(Equirectangular, PixelBearingRoundTripAndConvention) {
  const EquirectangularCamera c = EquirectangularCamera::Create(400, 200);
  for (double y = 0.5; y < 200; y += 7.3) {
    for (double x = 0.0; x < 400; x += 11.1) {
      const Eigen::Vector3d b = c.Bearing({x, y});
      EXPECT_NEAR(b.norm(), 1.0, 1e-12);
      const Eigen::Vector2d p = c.Pixel(3.0 * b);  // any length
      EXPECT_NEAR(p.x(), x, 1e-9);
      EXPECT_NEAR(p.y(), y, 1e-9);
    }
  }
  // Eq. 2.1 in vloc's axes: the centre looks along +z, a quarter to the right along +x, the
  // top row at the zenith (-y); longitude wraps.
  EXPECT_LT((c.Bearing({200, 100}) - Eigen::Vector3d(0, 0, 1)).norm(), 1e-12);
  EXPECT_LT((c.Bearing({300, 100}) - Eigen::Vector3d(1, 0, 0)).norm(), 1e-12);
  EXPECT_NEAR(c.Bearing({17, 0}).y(), -1.0, 1e-12);
  EXPECT_LT((c.Bearing({-10, 50}) - c.Bearing({390, 50})).norm(), 1e-12);
  EXPECT_NEAR(c.RadiansPerPixel(), M_PI / 200, 1e-15);
}

TEST(Equirectangular, ModelFromKaptureAndBadInput) {
  EXPECT_FALSE(EquirectangularCamera::FromModel("PINHOLE", {"640", "480"}).has_value());
  const auto c = EquirectangularCamera::FromModel("EQUIRECTANGULAR", {"2048", "1024"});
  ASSERT_TRUE(c.has_value());
  EXPECT_EQ(c->width, 2048);
  EXPECT_TRUE(EquirectangularCamera::FromModel("SPHERICAL", {"64", "32"}).has_value());
  EXPECT_THROW(EquirectangularCamera::FromModel("EQUIRECTANGULAR", {"2048"}), Error);
  EXPECT_THROW(EquirectangularCamera::FromModel("EQUIRECTANGULAR", {"2048", "10x"}), Error);
  EXPECT_THROW(EquirectangularCamera::Create(1000, 600), Error);  // not 2:1
  EXPECT_THROW(EquirectangularCamera::Create(0, 0), Error);
}

}  // namespace
}  // namespace vloc
