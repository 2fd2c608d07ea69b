#include "common/localize/pose_prior_ba.h"

#include <gtest/gtest.h>

#include "common/util/random.h"

namespace vloc {
namespace {

// Eight cameras along a street looking at a facade of 300 points, observed exactly at the true
// poses (plus 0.3 px noise); the model starts at poses 3 m and 2 deg off (GPS-noisy geotags)
// with points triangulated from them (here: the true points 1 m off). The adjustment brings the
// reprojection error to the noise, makes the cameras' layout consistent again (relative to the
// first camera, within centimetres of the truth) and keeps the absolute error at the level
// the averaged priors allow; thin points are dropped.
TEST(PosePriorBa, NoisyDatabasePosesBecomeConsistent) {
  Random rng(7);
  ColmapModel model;
  model.cameras[1] = Camera::CreatePinhole(1024, 768, 800, 800, 512, 384);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 300; ++i)
    points.emplace_back(rng.Uniform(-15, 25), 20 + rng.Uniform(-1, 1), rng.Uniform(0, 12));
  std::vector<Rigid3d> truth;
  for (int c = 0; c < 8; ++c) {
    // Looking north (+y) from the street at x = 2.5 c, height 1.6 m.
    Eigen::Matrix3d world_from_cam;
    world_from_cam << 1, 0, 0, 0, 0, 1, 0, -1, 0;
    const Eigen::Quaterniond q(world_from_cam.transpose());
    truth.push_back(CamFromWorldFromCenter(q, Eigen::Vector3d(2.5 * c, 0, 1.6)));
  }
  for (int c = 0; c < 8; ++c) {
    ColmapImage image;
    image.image_id = c + 1;
    image.camera_id = 1;
    image.name = "db" + std::to_string(c);
    const Eigen::Quaterniond turn(
        Eigen::AngleAxisd(rng.Normal(0, 2) * M_PI / 180, Eigen::Vector3d::UnitZ()) *
        Eigen::AngleAxisd(rng.Normal(0, 1) * M_PI / 180, Eigen::Vector3d::UnitX()));
    const Eigen::Vector3d offset(rng.Normal(0, 3), rng.Normal(0, 3), rng.Normal(0, 1.5));
    image.cam_from_world = CamFromWorldFromCenter(truth[c].rotation * turn.conjugate(),
                                                  CameraCenter(truth[c]) + offset);
    for (size_t p = 0; p < points.size(); ++p) {
      const auto pixel = model.cameras[1].Project(truth[c] * points[p]);
      if (!pixel || pixel->x() < 0 || pixel->x() > 1024 || pixel->y() < 0 || pixel->y() > 768)
        continue;
      image.points2d.push_back(*pixel + Eigen::Vector2d(rng.Normal(0, 0.3), rng.Normal(0, 0.3)));
      image.point3d_ids.push_back(static_cast<int64_t>(p));
    }
    model.images[image.image_id] = image;
  }
  for (size_t p = 0; p < points.size(); ++p)
    model.points[static_cast<int64_t>(p)] = {
        points[p] + Eigen::Vector3d(rng.Normal(0, 1), rng.Normal(0, 1), rng.Normal(0, 1)), 0, 0};
  model.points[1000] = {Eigen::Vector3d(0, 30, 0), 0, 0};  // seen by nobody: dropped

  const PosePriorBaResult r = RefineWithPosePriors(&model, PosePriorBaOptions());
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_GT(r.rms_before_px, 20);
  EXPECT_LT(r.rms_after_px, 1.0);
  EXPECT_LT(r.points_after, r.points_before);
  EXPECT_GT(r.points_after, 200);
  // The layout relative to camera 0, up to scale (the gauge the priors average out: the GPS
  // fixes give the scale to a few percent), is the true one.
  const Rigid3d first = model.images.at(1).cam_from_world;
  auto relative = [&](const Rigid3d& origin, const Rigid3d& pose) {
    return Eigen::Vector3d(origin.rotation * (CameraCenter(pose) - CameraCenter(origin)));
  };
  const double scale = relative(first, model.images.at(8).cam_from_world).norm() /
                       relative(truth[0], truth[7]).norm();
  EXPECT_NEAR(scale, 1.0, 0.1);
  double absolute = 0;
  for (int c = 0; c < 8; ++c) {
    const Rigid3d& estimate = model.images.at(c + 1).cam_from_world;
    EXPECT_LT((relative(first, estimate) / scale - relative(truth[0], truth[c])).norm(), 0.05) << c;
    absolute += (CameraCenter(estimate) - CameraCenter(truth[c])).norm() / 8;
  }
  EXPECT_LT(absolute, 3.0);  // mean error below the GPS noise
  for (const auto& [id, point] : model.points) EXPECT_GE(point.track_length, 2);

  ColmapModel empty;
  empty.cameras[1] = model.cameras[1];
  EXPECT_FALSE(RefineWithPosePriors(&empty, PosePriorBaOptions()).ok);
}

}  // namespace
}  // namespace vloc
