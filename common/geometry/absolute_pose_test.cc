#include "common/geometry/absolute_pose.h"

#include <gtest/gtest.h>

#include <random>

#include "common/util/error.h"

namespace vloc {
namespace {

struct Problem {
  Rigid3d truth;
  std::vector<Eigen::Vector2d> p2;
  std::vector<Eigen::Vector3d> p3;
  std::vector<char> is_inlier;
};

// Points in front of a camera at a known pose; a fraction replaced by random 2D points.
Problem MakeProblem(int n, double outlier_fraction, double noise_px, double focal, uint64_t seed,
                    bool planar = false) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::normal_distribution<double> noise(0, noise_px / focal);
  Problem p;
  p.truth = CamFromWorldFromCenter(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d(0.2, 1, 0.1).normalized())),
      Eigen::Vector3d(1.0, -2.0, 0.5));
  const Rigid3d world_from_cam = p.truth.Inverse();
  for (int i = 0; i < n; ++i) {
    const double depth = planar ? 4.0 : 2.0 + 4.0 * (u(rng) + 1);
    const Eigen::Vector3d in_cam(u(rng) * 0.5 * depth, u(rng) * 0.4 * depth, depth);
    p.p3.push_back(world_from_cam * in_cam);
    const bool outlier = (i % 100) < outlier_fraction * 100;
    p.is_inlier.push_back(!outlier);
    if (outlier) {
      p.p2.emplace_back(u(rng) * 0.5, u(rng) * 0.4);
    } else {
      p.p2.emplace_back(in_cam.x() / in_cam.z() + noise(rng), in_cam.y() / in_cam.z() + noise(rng));
    }
  }
  return p;
}

TEST(AbsolutePose, RecoversPlantedPoseExactlyWithOutliers) {
  for (const auto& [solver, solver_value] : PnpSolverNames()) {
    const Problem p = MakeProblem(300, 0.5, 0.0, 500, 7);
    AbsolutePoseOptions o;
    o.solver = solver_value;
    const AbsolutePoseResult r = EstimateAbsolutePose(p.p2, p.p3, 500, o);
    ASSERT_EQ(r.status, "ok") << solver;
    EXPECT_LT(PositionError(p.truth, r.cam_from_world), 1e-6) << solver;
    EXPECT_LT(RotationErrorDeg(p.truth, r.cam_from_world), 1e-6) << solver;
    int wrong = 0;
    for (size_t i = 0; i < p.p2.size(); ++i) wrong += (r.inliers[i] != 0) != (p.is_inlier[i] != 0);
    EXPECT_LE(wrong, 2) << solver;  // a random outlier may fall within 8 px by chance
    EXPECT_LT(r.mean_error_px, 1e-6);
  }
}

TEST(AbsolutePose, NoisyPointsGiveAnAccuratePose) {
  const Problem p = MakeProblem(400, 0.6, 1.0, 500, 11);
  const AbsolutePoseResult r = EstimateAbsolutePose(p.p2, p.p3, 500, AbsolutePoseOptions{});
  ASSERT_EQ(r.status, "ok");
  EXPECT_LT(PositionError(p.truth, r.cam_from_world), 0.05);
  EXPECT_LT(RotationErrorDeg(p.truth, r.cam_from_world), 0.3);
  EXPECT_GE(r.num_inliers, 150);
}

TEST(AbsolutePose, PlanarSceneWorks) {
  const Problem p = MakeProblem(100, 0.3, 0.0, 500, 3, /*planar=*/true);
  const AbsolutePoseResult r = EstimateAbsolutePose(p.p2, p.p3, 500, AbsolutePoseOptions{});
  ASSERT_EQ(r.status, "ok");
  EXPECT_LT(PositionError(p.truth, r.cam_from_world), 1e-5);
}

TEST(AbsolutePose, SeededAndReproducible) {
  const Problem p = MakeProblem(200, 0.5, 1.0, 500, 5);
  const AbsolutePoseResult a = EstimateAbsolutePose(p.p2, p.p3, 500, AbsolutePoseOptions{});
  const AbsolutePoseResult b = EstimateAbsolutePose(p.p2, p.p3, 500, AbsolutePoseOptions{});
  EXPECT_EQ(a.cam_from_world.translation, b.cam_from_world.translation);
  EXPECT_EQ(a.inliers, b.inliers);
}

TEST(AbsolutePose, BadInputIsAnOutcomeNotACrash) {
  AbsolutePoseOptions o;
  // Too few.
  std::vector<Eigen::Vector2d> p2(3, Eigen::Vector2d::Zero());
  std::vector<Eigen::Vector3d> p3(3, Eigen::Vector3d(0, 0, 1));
  EXPECT_EQ(EstimateAbsolutePose(p2, p3, 500, o).status, "too_few_correspondences");
  // Collinear world points: every sample degenerate.
  p2.clear(), p3.clear();
  for (int i = 0; i < 20; ++i) {
    p3.emplace_back(0.1 * i, 0, 5);
    p2.emplace_back(0.02 * i, 0.01 * i);
  }
  EXPECT_EQ(EstimateAbsolutePose(p2, p3, 500, o).status, "degenerate");
  // Pure noise: no pose explains four points.
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-1, 1);
  p2.clear(), p3.clear();
  for (int i = 0; i < 8; ++i) {
    p3.emplace_back(u(rng), u(rng), 5 + u(rng));
    p2.emplace_back(u(rng), u(rng));
  }
  o.max_error_px = 0.01;
  EXPECT_EQ(EstimateAbsolutePose(p2, p3, 500, o).status, "no_model");
  EXPECT_THROW(EstimateAbsolutePose(p2, {}, 500, o), Error);
}

}  // namespace
}  // namespace vloc
