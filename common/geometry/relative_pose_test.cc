#include "common/geometry/relative_pose.h"

#include <gtest/gtest.h>

#include <random>

#include <Eigen/Geometry>

#include "common/util/error.h"

namespace vloc {
namespace {

Eigen::Matrix3d Skew(const Eigen::Vector3d& t) {
  Eigen::Matrix3d s;
  s << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  return s;
}

struct Problem {
  Rigid3d cam1_from_cam0;
  std::vector<Eigen::Vector3d> f0, f1;
  std::vector<char> is_inlier;
};

// Two spherical cameras 5 m apart seeing points in every direction (half of them behind
// either camera's z axis), the bearings of a fraction replaced by random directions that are
// far from their epipolar planes.
Problem MakeProblem(int n, double outlier_fraction, double noise_rad, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss(0, 1), noise(0, noise_rad);
  std::uniform_real_distribution<double> distance(2, 30);
  Problem p;
  p.cam1_from_cam0 = Rigid3d(
      Eigen::Quaterniond(Eigen::AngleAxisd(2.1, Eigen::Vector3d(0.3, 1, -0.4).normalized())),
      Eigen::Vector3d(3.0, -1.0, 4.0));
  const Eigen::Matrix3d truth =
      Skew(p.cam1_from_cam0.translation) * p.cam1_from_cam0.rotation.toRotationMatrix();
  auto jitter = [&](const Eigen::Vector3d& f) {
    return (f.normalized() + Eigen::Vector3d(noise(rng), noise(rng), noise(rng))).normalized();
  };
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d x =
        Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng)).normalized() * distance(rng);
    const bool outlier = (i % 100) < outlier_fraction * 100;
    Eigen::Vector3d f1 = p.cam1_from_cam0 * x;
    if (outlier) {
      do f1 = Eigen::Vector3d(gauss(rng), gauss(rng), gauss(rng));
      while (EpipolarAngle(truth, x, f1) < 0.05);
    }
    p.f0.push_back(jitter(x));
    p.f1.push_back(jitter(f1));
    p.is_inlier.push_back(!outlier);
  }
  return p;
}

// Distance between two essential matrices up to sign and scale.
double EssentialDistance(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  const Eigen::Matrix3d an = a.normalized(), bn = b.normalized();
  return std::min((an - bn).norm(), (an + bn).norm());
}

TEST(EssentialFromBearings, RecoversAPlantedPoseExactlyWithOutliers) {
  const Problem p = MakeProblem(300, 0.4, 0, 3);
  EssentialOptions o;
  o.max_error_rad = 1e-3;
  const EssentialResult r = EstimateEssentialFromBearings(p.f0, p.f1, o);
  ASSERT_EQ(r.status, "ok");
  EXPECT_EQ(r.inliers, p.is_inlier);
  EXPECT_EQ(r.num_inliers, 180);
  const Eigen::Matrix3d truth =
      Skew(p.cam1_from_cam0.translation) * p.cam1_from_cam0.rotation.toRotationMatrix();
  EXPECT_LT(EssentialDistance(r.essential, truth), 1e-6);
  EXPECT_NEAR(r.essential.norm(), std::sqrt(2.0), 1e-9);

  int in_front = 0;
  const Rigid3d pose = RelativePoseFromEssential(r.essential, p.f0, p.f1, r.inliers, &in_front);
  EXPECT_EQ(in_front, 180);
  EXPECT_LT(pose.rotation.angularDistance(p.cam1_from_cam0.rotation), 1e-6);
  EXPECT_LT((pose.translation - p.cam1_from_cam0.translation.normalized()).norm(), 1e-6);
  EXPECT_LT(r.cam1_from_cam0.rotation.angularDistance(p.cam1_from_cam0.rotation), 1e-6);
  EXPECT_LT((r.cam1_from_cam0.translation - p.cam1_from_cam0.translation.normalized()).norm(),
            1e-6);
}

TEST(EssentialFromBearings, NoisyBearingsStayCloseAndDeterministic) {
  const Problem p = MakeProblem(400, 0.3, 2e-4, 5);
  EssentialOptions o;
  o.max_error_rad = 1.5e-3;
  const EssentialResult a = EstimateEssentialFromBearings(p.f0, p.f1, o);
  const EssentialResult b = EstimateEssentialFromBearings(p.f0, p.f1, o);
  ASSERT_EQ(a.status, "ok");
  EXPECT_EQ(a.inliers, b.inliers);
  EXPECT_EQ(a.essential, b.essential);
  int wrong = 0;
  for (size_t i = 0; i < p.f0.size(); ++i) wrong += a.inliers[i] != p.is_inlier[i];
  EXPECT_LE(wrong, 8);  // inliers beyond the threshold by their noise
  // The refinement (geometric error) is kept; here, isotropic noise on well-spread points, the
  // eight-point solution is about as close (6.7e-5 against 6.8e-5 rad).
  EXPECT_TRUE(a.refined);
  const Rigid3d linear = RelativePoseFromEssential(a.essential, p.f0, p.f1, a.inliers);
  EssentialOptions unrefined = o;
  unrefined.refine = false;
  const EssentialResult c = EstimateEssentialFromBearings(p.f0, p.f1, unrefined);
  const double rotation_refined =
      a.cam1_from_cam0.rotation.angularDistance(p.cam1_from_cam0.rotation);
  const double rotation_linear =
      c.cam1_from_cam0.rotation.angularDistance(p.cam1_from_cam0.rotation);
  std::printf("rotation error: eight-point %.2e rad, refined %.2e rad\n", rotation_linear,
              rotation_refined);
  EXPECT_LT(rotation_refined, 5e-4);
  EXPECT_LT((a.cam1_from_cam0.translation - p.cam1_from_cam0.translation.normalized()).norm(),
            5e-3);
  EXPECT_LT(linear.rotation.angularDistance(a.cam1_from_cam0.rotation), 1e-9);  // E matches pose
}

TEST(EssentialFromBearings, TooFewDegenerateAndBadInput) {
  const Problem p = MakeProblem(7, 0, 0, 1);
  EXPECT_EQ(EstimateEssentialFromBearings(p.f0, p.f1, {}).status, "too_few_matches");
  // Twenty copies of one correspondence: every sample is degenerate.
  const std::vector<Eigen::Vector3d> same0(20, p.f0[0]), same1(20, p.f1[0]);
  const EssentialResult r = EstimateEssentialFromBearings(same0, same1, {});
  EXPECT_EQ(r.status, "no_model");
  EXPECT_EQ(r.num_inliers, 0);
  std::vector<Eigen::Vector3d> zero = p.f0;
  zero.push_back(Eigen::Vector3d::Zero());
  std::vector<Eigen::Vector3d> more = p.f1;
  more.push_back(p.f1[0]);
  EXPECT_THROW(EstimateEssentialFromBearings(zero, more, {}), Error);
  EXPECT_THROW(EstimateEssentialFromBearings(p.f0, more, {}), Error);
  EssentialOptions bad;
  bad.max_error_rad = 0;
  EXPECT_THROW(EstimateEssentialFromBearings(p.f0, p.f1, bad), UsageError);
}

}  // namespace
}  // namespace vloc
