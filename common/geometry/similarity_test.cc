#include "common/geometry/similarity.h"

#include <random>

#include <gtest/gtest.h>

namespace vloc {
namespace {

const Sim3d kPlanted(2.5,
                     Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()) *
                                        Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX())),
                     Eigen::Vector3d(500, -300, 12));

// Model cameras (src), their geo positions (dst = planted * src + noise), and the model-frame
// gravity implied by the planted rotation. `line`: all on the model's x axis.
struct Scene {
  std::vector<Eigen::Vector3d> src, dst;
  Eigen::Vector3d gravity;
};

Scene MakeScene(int n, int outliers, double noise, bool line, std::mt19937* rng) {
  std::uniform_real_distribution<double> u(-10, 10);
  std::normal_distribution<double> g(0, noise);
  Scene s;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p =
        line ? Eigen::Vector3d(u(*rng), 0, 0) : Eigen::Vector3d(u(*rng), u(*rng), 0.3 * u(*rng));
    Eigen::Vector3d q = kPlanted * p + Eigen::Vector3d(g(*rng), g(*rng), g(*rng));
    if (i < outliers) q += Eigen::Vector3d(25 + u(*rng), 30, 0);
    s.src.push_back(p);
    s.dst.push_back(q);
  }
  s.gravity = kPlanted.rotation.inverse() * Eigen::Vector3d(0, 0, -1);
  return s;
}

double Error(const Sim3d& t, const Eigen::Vector3d& p) { return (t * p - kPlanted * p).norm(); }

TEST(Similarity, UmeyamaRecoversPlantedTransformExactly) {
  std::mt19937 rng(1);
  const Scene s = MakeScene(10, 0, 0, false, &rng);
  const auto t = EstimateSim3Umeyama(s.src, s.dst);
  ASSERT_TRUE(t);
  EXPECT_NEAR(t->scale, 2.5, 1e-9);
  EXPECT_LT(Error(*t, {3, 4, 5}), 1e-8);
  EXPECT_FALSE(EstimateSim3Umeyama({s.src[0], s.src[1]}, {s.dst[0], s.dst[1]}));
  const Scene line = MakeScene(10, 0, 0, true, &rng);
  EXPECT_FALSE(EstimateSim3Umeyama(line.src, line.dst)) << "collinear: rotation undetermined";
}

TEST(Similarity, UprightClosedFormAndGravity) {
  std::mt19937 rng(2);
  const Scene s = MakeScene(8, 0, 0, false, &rng);
  const Eigen::Quaterniond up = UprightRotation(s.gravity);
  EXPECT_LT((up * s.gravity - Eigen::Vector3d(0, 0, -1)).norm(), 1e-12);
  std::vector<Eigen::Vector3d> src;
  for (const auto& p : s.src) src.push_back(up * p);
  const auto t = EstimateSim3Upright(src, s.dst);
  ASSERT_TRUE(t);
  const Sim3d full = *t * Sim3d(1, up, Eigen::Vector3d::Zero());
  EXPECT_NEAR(full.scale, 2.5, 1e-9);
  EXPECT_LT(Error(full, {3, -4, 5}), 1e-8);
  // Gravity from cameras: cam_from_model = cam_from_world * world_from_model (rotations).
  std::vector<Eigen::Quaterniond> cm, cw;
  std::uniform_real_distribution<double> yaw(-3, 3), tilt(-0.05, 0.05);
  for (int i = 0; i < 5; ++i) {
    const Eigen::Quaterniond w(Eigen::AngleAxisd(tilt(rng), Eigen::Vector3d::UnitX()) *
                               Eigen::AngleAxisd(yaw(rng), Eigen::Vector3d::UnitY()));
    cw.push_back(w);
    cm.push_back(w * kPlanted.rotation);
  }
  EXPECT_LT((MedianGravity(cm, cw) - s.gravity).norm(), 1e-9);

  // The upright prior: cameras looking about horizontally (image y down = world -z), any
  // heading, pitch and roll of a few degrees: the model's gravity within 2 degrees.
  const Eigen::Matrix3d level = (Eigen::Matrix3d() << 1, 0, 0, 0, 0, -1, 0, 1, 0).finished();
  std::normal_distribution<double> jitter(0, 3 * M_PI / 180);
  std::vector<Eigen::Quaterniond> upright;
  for (int i = 0; i < 12; ++i) {
    const Eigen::Quaterniond w(Eigen::AngleAxisd(jitter(rng), Eigen::Vector3d::UnitX()) *
                               Eigen::AngleAxisd(jitter(rng), Eigen::Vector3d::UnitZ()) *
                               Eigen::Quaterniond(level) *
                               Eigen::AngleAxisd(yaw(rng), Eigen::Vector3d::UnitZ()));
    EXPECT_LT(std::acos((w.conjugate() * Eigen::Vector3d::UnitY()).dot(Eigen::Vector3d(0, 0, -1))),
              0.3);
    upright.push_back(w * kPlanted.rotation);
  }
  const Eigen::Vector3d prior = UprightGravity(upright);
  EXPECT_LT(std::acos(std::min(1.0, prior.dot(s.gravity))) * 180 / M_PI, 2.0);
  EXPECT_EQ(UprightGravity({}), Eigen::Vector3d(0, 0, -1));
}

TEST(Similarity, LoRansacWithOutliersBothModels) {
  std::mt19937 rng(3);
  const Scene s = MakeScene(30, 9, 0.05, false, &rng);
  for (const char* model : {"7dof", "5dof"}) {
    GeoRegisterOptions o;
    o.model = FromName(GeoModelNames(), model, "model");
    const GeoRegistration r = GeoRegister(s.src, s.dst, s.gravity, o);
    ASSERT_TRUE(r.ok) << model << ": " << r.message;
    EXPECT_EQ(r.num_inliers, 21) << model;
    for (int i = 0; i < 9; ++i) EXPECT_FALSE(r.inliers[i]) << model;
    EXPECT_LT(Error(r.world_from_model, {0, 10, 3}), 0.15) << model;
    EXPECT_LT(r.rms_residual_m, 0.15) << model;
  }
}

// Geotags with 3 m noise on cameras spread over 20 m: the angle they give is off by degrees;
// 4dof takes the rotation from the cameras' known orientations (1 degree noise, one of them
// wrong by 40 degrees: the medoid ignores it) and is within 1.5 degrees where 5dof is not.
TEST(Similarity, KnownRotationSurvivesNoisyGeotags) {
  std::mt19937 rng(7);
  std::normal_distribution<double> gps(0, 3.0), tilt(0, M_PI / 180);
  std::uniform_real_distribution<double> u(-10, 10);
  std::vector<Eigen::Quaterniond> cam_from_model, cam_from_world;
  for (int i = 0; i < 9; ++i) {
    const Eigen::Quaterniond w(Eigen::AngleAxisd(u(rng), Eigen::Vector3d::UnitZ()));
    const Eigen::Quaterniond noise(
        i == 0 ? Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitX()))
               : Eigen::AngleAxisd(tilt(rng), Eigen::Vector3d::UnitX()) *
                     Eigen::AngleAxisd(tilt(rng), Eigen::Vector3d::UnitZ()));
    cam_from_world.push_back(w * noise);
    cam_from_model.push_back(w * kPlanted.rotation);  // the model's cameras are exact
  }
  const Eigen::Quaterniond rotation = MedianRotation(cam_from_model, cam_from_world);
  EXPECT_LT(rotation.angularDistance(kPlanted.rotation) * 180 / M_PI, 1.5);
  EXPECT_TRUE(MedianRotation({}, {}).isApprox(Eigen::Quaterniond::Identity()));

  double worst4 = 0, worst5 = 0;
  for (int trial = 0; trial < 10; ++trial) {
    std::vector<Eigen::Vector3d> src, dst;
    for (int i = 0; i < 6; ++i) {
      const Eigen::Vector3d p(u(rng), u(rng) / 5, 0.1 * u(rng));
      src.push_back(p);
      dst.push_back(kPlanted * p + Eigen::Vector3d(gps(rng), gps(rng), gps(rng) / 2));
    }
    GeoRegisterOptions o;
    o.threshold_m = 10;
    o.model = GeoModel::k4Dof;
    const GeoRegistration r4 = GeoRegister(src, dst, {}, o, rotation);
    o.model = GeoModel::k5Dof;
    const Eigen::Vector3d gravity = kPlanted.rotation.inverse() * Eigen::Vector3d(0, 0, -1);
    const GeoRegistration r5 = GeoRegister(src, dst, gravity, o);
    ASSERT_TRUE(r4.ok && r5.ok) << r4.message << r5.message;
    worst4 = std::max(worst4, r4.world_from_model.rotation.angularDistance(kPlanted.rotation));
    worst5 = std::max(worst5, r5.world_from_model.rotation.angularDistance(kPlanted.rotation));
  }
  EXPECT_LT(worst4 * 180 / M_PI, 1.5);
  EXPECT_GT(worst5 * 180 / M_PI, 5.0);
}

TEST(Similarity, CollinearCamerasBreak7DofNot5Dof) {
  // A car driving down a street: model cameras on one line with 5 cm noise; the query stands
  // 10 m to the side of the line, where the unobservable roll about the line shows.
  std::mt19937 rng(4);
  Scene s = MakeScene(15, 0, 0.05, true, &rng);
  std::normal_distribution<double> g(0, 0.02);
  for (auto& p : s.src) p += Eigen::Vector3d(0, g(rng), g(rng));  // not exactly on the line
  const Eigen::Vector3d query(2, 10, 1.5);
  GeoRegisterOptions o5;
  const GeoRegistration r5 = GeoRegister(s.src, s.dst, s.gravity, o5);
  ASSERT_TRUE(r5.ok) << r5.message;
  EXPECT_LT(Error(r5.world_from_model, query), 0.5);
  GeoRegisterOptions o7;
  o7.model = GeoModel::k7Dof;
  const GeoRegistration r7 = GeoRegister(s.src, s.dst, s.gravity, o7);
  EXPECT_TRUE(!r7.ok || Error(r7.world_from_model, query) > 1.0)
      << "7DoF error " << Error(r7.world_from_model, query);
}

TEST(Similarity, NearlyCollinearCamerasAreRefusedBy7Dof) {
  // Cameras along a 30 m street with 2 cm of sideways scatter: 7DoF refuses, naming why, and
  // 5DoF registers. Spread over a 30 x 10 m area, 7DoF registers too.
  std::mt19937 rng(9);
  Scene line = MakeScene(15, 0, 0.02, true, &rng);
  GeoRegisterOptions o7;
  o7.model = GeoModel::k7Dof;
  const GeoRegistration r7 = GeoRegister(line.src, line.dst, line.gravity, o7);
  EXPECT_FALSE(r7.ok);
  EXPECT_NE(r7.message.find("collinear"), std::string::npos) << r7.message;
  EXPECT_LT(r7.spread_ratio, o7.min_spread_ratio);
  EXPECT_TRUE(GeoRegister(line.src, line.dst, line.gravity, GeoRegisterOptions()).ok);
  Scene area = MakeScene(15, 0, 0.02, false, &rng);
  const GeoRegistration spread = GeoRegister(area.src, area.dst, area.gravity, o7);
  EXPECT_TRUE(spread.ok) << spread.message;
  EXPECT_GT(spread.spread_ratio, 0.1);
  // The ratio itself: a line, a square.
  EXPECT_NEAR(CollinearityRatio({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}), 0.0, 1e-12);
  EXPECT_NEAR(CollinearityRatio({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}}), 1.0, 1e-12);
}

TEST(Similarity, HypothesesWithoutInliersDoNotEndTheSearch) {
  // Geotags so noisy (3 m) against a 0.5 m threshold that most minimal samples explain nothing,
  // not even themselves; the few consistent ones must still be found (the first hypothesis
  // used to be kept with 0 inliers, and log(1 - 0) = 0 in the iteration bound ended the loop).
  std::mt19937 rng(11);
  Scene s = MakeScene(40, 0, 0.0, false, &rng);
  std::normal_distribution<double> g(0, 3.0);
  for (int i = 8; i < 40; ++i) s.dst[i] += Eigen::Vector3d(g(rng), g(rng), g(rng));
  GeoRegisterOptions o;
  o.threshold_m = 0.5;
  o.min_distinct_positions = 2;
  const GeoRegistration r = GeoRegister(s.src, s.dst, s.gravity, o);
  ASSERT_TRUE(r.ok) << r.message;
  int exact = 0;
  for (int i = 0; i < 8; ++i) exact += r.inliers[i];
  EXPECT_EQ(exact, 8);
}

TEST(Similarity, UnknownAltitudeFitsTheGroundPlane) {
  std::mt19937 rng(5);
  Scene s = MakeScene(12, 2, 0.05, false, &rng);
  for (auto& q : s.dst) q.z() = 0;  // altitude unknown
  GeoRegisterOptions o;
  o.use_altitude = false;
  const GeoRegistration r = GeoRegister(s.src, s.dst, s.gravity, o);
  ASSERT_TRUE(r.ok) << r.message;
  const Eigen::Vector3d p(1, 2, 0.5);
  EXPECT_LT((r.world_from_model * p - kPlanted * p).head<2>().norm(), 0.15);
  EXPECT_NEAR(r.world_from_model.scale, 2.5, 0.05);
  EXPECT_FALSE(GeoRegister({s.src[0]}, {s.dst[0]}, s.gravity, o).ok);
}

}  // namespace
}  // namespace vloc
