#include "common/geometry/pose.h"

#include <gtest/gtest.h>

#include <random>

#include "common/util/error.h"

namespace vloc {
namespace {

Eigen::Quaterniond RandomRotation(std::mt19937& rng) {
  std::normal_distribution<double> n;
  return Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized();
}

Eigen::Vector3d RandomVector(std::mt19937& rng) {
  std::normal_distribution<double> n(0, 5);
  return {n(rng), n(rng), n(rng)};
}

TEST(Pose, InverseAndComposition) {
  std::mt19937 rng(1);
  for (int i = 0; i < 50; ++i) {
    const Rigid3d a_from_b(RandomRotation(rng), RandomVector(rng));
    const Rigid3d b_from_c(RandomRotation(rng), RandomVector(rng));
    const Eigen::Vector3d x = RandomVector(rng);
    EXPECT_LT(((a_from_b * b_from_c) * x - a_from_b * (b_from_c * x)).norm(), 1e-9);
    EXPECT_LT((a_from_b.Inverse() * (a_from_b * x) - x).norm(), 1e-9);
  }
}

TEST(Pose, CameraCentreMapsToOrigin) {
  std::mt19937 rng(2);
  const Rigid3d cam_from_world(RandomRotation(rng), RandomVector(rng));
  EXPECT_LT((cam_from_world * CameraCenter(cam_from_world)).norm(), 1e-12);
  const Eigen::Vector3d centre(1, 2, 3);
  const Rigid3d pose = CamFromWorldFromCenter(cam_from_world.rotation, centre);
  EXPECT_LT((CameraCenter(pose) - centre).norm(), 1e-12);
}

TEST(Pose, SimilarityInverseAndTransformPose) {
  std::mt19937 rng(3);
  const Sim3d b_from_a(2.5, RandomRotation(rng), RandomVector(rng));
  const Eigen::Vector3d x = RandomVector(rng);
  EXPECT_LT((b_from_a.Inverse() * (b_from_a * x) - x).norm(), 1e-9);
  const Rigid3d cam_from_a(RandomRotation(rng), RandomVector(rng));
  const Rigid3d cam_from_b = TransformPose(b_from_a, cam_from_a);
  // The centre moves with the similarity; directions to points are preserved.
  EXPECT_LT((CameraCenter(cam_from_b) - b_from_a * CameraCenter(cam_from_a)).norm(), 1e-9);
  const Eigen::Vector3d in_cam_a = cam_from_a * x;
  const Eigen::Vector3d in_cam_b = cam_from_b * (b_from_a * x);
  EXPECT_LT((in_cam_b - b_from_a.scale * in_cam_a).norm(), 1e-9);
}

TEST(Pose, RotationErrorThesisFormula) {
  const Eigen::Matrix3d identity = Eigen::Matrix3d::Identity();
  for (double degrees : {0.0, 0.5, 10.0, 90.0, 179.0}) {
    const Eigen::Matrix3d r =
        Eigen::AngleAxisd(degrees * M_PI / 180, Eigen::Vector3d(1, 2, 3).normalized())
            .toRotationMatrix();
    EXPECT_NEAR(RotationErrorDeg(identity, r), degrees, 1e-6);
    EXPECT_NEAR(RotationErrorDeg(r, identity), degrees, 1e-6) << "symmetric";
  }
  // Rounding can push trace(R^T R) slightly above 3: must not produce NaN.
  Eigen::Matrix3d almost = identity * (1 + 1e-15);
  EXPECT_EQ(RotationErrorDeg(identity, almost), 0.0);
}

TEST(Pose, PositionErrors) {
  const Rigid3d a = CamFromWorldFromCenter(Eigen::Quaterniond::Identity(), {0, 0, 0});
  const Rigid3d b = CamFromWorldFromCenter(Eigen::Quaterniond::Identity(), {3, 4, 12});
  EXPECT_DOUBLE_EQ(PositionError(a, b), 13.0);
  EXPECT_DOUBLE_EQ(PositionError2d(a, b), 5.0);
}

TEST(Pose, QuaternionWFirst) {
  const Eigen::Quaterniond q = QuaternionFromWxyz(2, 0, 0, 0);
  EXPECT_DOUBLE_EQ(q.w(), 1.0);
  const auto wxyz = QuaternionToWxyz(QuaternionFromWxyz(0.5, 0.5, 0.5, 0.5));
  EXPECT_DOUBLE_EQ(wxyz[0], 0.5);
  EXPECT_DOUBLE_EQ(wxyz[3], 0.5);
  EXPECT_THROW(QuaternionFromWxyz(0, 0, 0, 0), Error);
  EXPECT_THROW(QuaternionFromWxyz(NAN, 0, 0, 0), Error);
}

}  // namespace
}  // namespace vloc
