#include "common/localize/rgbd.h"

#include <gtest/gtest.h>

#include <fstream>
#include <functional>
#include <limits>

#include "common/image/image_io.h"
#include "common/util/error.h"
#include "tests/support/temp_dir.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

// A camera looking at the plane z_world = 5 from the origin, rotated about y.
struct Scene {
  Camera camera = Camera::CreatePinhole(64, 48, 50, 50, 32, 24);
  Rigid3d cam_from_world = CamFromWorldFromCenter(
      Eigen::Quaterniond(Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitY())).inverse(),
      Eigen::Vector3d(0.3, -0.1, 0));
  // Depth of the plane z_world = 5 at each pixel centre.
  cv::Mat Depth(const Camera& cam, const Rigid3d& pose) const {
    cv::Mat d(cam.height, cam.width, CV_32FC1);
    const Rigid3d world_from_cam = pose.Inverse();
    for (int y = 0; y < cam.height; ++y)
      for (int x = 0; x < cam.width; ++x) {
        const Eigen::Vector3d ray = world_from_cam.rotation * cam.Unproject({x + 0.5, y + 0.5});
        const Eigen::Vector3d c = CameraCenter(pose);
        const double s = (5 - c.z()) / ray.z();  // along the ray with z_cam = 1 per unit
        d.at<float>(y, x) = static_cast<float>(s);
      }
    return d;
  }
};

TEST(Rgbd, LiftingMatchesTheTruth) {
  const Scene s;
  RgbdImage image{"a", s.camera, s.cam_from_world, s.Depth(s.camera, s.cam_from_world), false};
  LiftOptions o;
  for (const Eigen::Vector2d kp :
       {Eigen::Vector2d(0, 0), Eigen::Vector2d(31, 20), Eigen::Vector2d(63, 47)}) {
    const auto p = LiftKeypoint(image, kp, o);
    ASSERT_TRUE(p);
    EXPECT_NEAR(p->z(), 5.0, 1e-5);
    // It projects back onto the keypoint.
    const auto back = s.camera.Project(s.cam_from_world * *p);
    ASSERT_TRUE(back);
    EXPECT_LT((HlocFromColmapPixel(*back) - kp).norm(), 1e-4);
  }
  EXPECT_FALSE(LiftKeypoint(image, {-3, 2}, o));
  image.depth.at<float>(2, 2) = 0;
  EXPECT_FALSE(LiftKeypoint(image, {2, 2}, o));
  image.depth.at<float>(3, 3) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_FALSE(LiftKeypoint(image, {3, 3}, o));
  o.max_depth_m = 4;
  EXPECT_FALSE(LiftKeypoint(image, {10, 10}, o));
}

TEST(Rgbd, RegistersDepthOfAnotherSensor) {
  const Scene s;
  // A depth sensor of half the resolution, 5 cm to the right of the camera.
  const Camera sensor = Camera::CreatePinhole(32, 24, 25, 25, 16, 12);
  const Rigid3d sensor_from_world =
      Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-0.05, 0, 0)) * s.cam_from_world;
  const cv::Mat registered = RegisterDepth(s.Depth(sensor, sensor_from_world), sensor,
                                           sensor_from_world, s.camera, s.cam_from_world, {});
  const cv::Mat truth = s.Depth(s.camera, s.cam_from_world);
  int filled = 0;
  for (int y = 0; y < truth.rows; ++y)
    for (int x = 0; x < truth.cols; ++x) {
      const float d = registered.at<float>(y, x);
      if (d == 0) continue;
      ++filled;
      EXPECT_NEAR(d, truth.at<float>(y, x), 0.05);  // a pixel's depth slope across the plane
    }
  EXPECT_GT(filled, 200);  // a quarter of the pixels receive a splat (half resolution)
}

// A one-image mapping kapture with a depth record; `write_depth` decides what is on disk.
struct Dataset {
  testing::TempDir dir;
  Kapture kapture;
  explicit Dataset(const std::function<void(const fs::path&)>& write_depth,
                   bool with_depth_record = true, const std::string& depth_name = "a.depth") {
    const Scene s;
    kapture.sensors["cam"] = {"cam", "", "camera", {}, s.camera};
    kapture.sensors["depth"] = {"depth", "", "depth", {}, s.camera};
    kapture.rigs["rig"]["cam"] = Rigid3d();
    kapture.rigs["rig"]["depth"] = Rigid3d();
    kapture.trajectories[{1, "rig"}] = s.cam_from_world;
    kapture.records_camera.push_back({1, "cam", "a.png"});
    if (with_depth_record) kapture.records_depth.push_back({1, "depth", depth_name});
    kapture.BuildIndex();
    fs::create_directories(RecordsDataDir(dir.path()));
    write_depth(RecordsDataDir(dir.path()) / depth_name);
  }
};

TEST(Rgbd, LoadsKaptureDepthAndRecordsWhatIsMissing) {
  const Scene s;
  const cv::Mat depth = s.Depth(s.camera, s.cam_from_world);
  for (const std::string name : {"a.depth", "a.depth.reg", "a.png"}) {
    Dataset d([&](const fs::path& p) { WriteDepthMap(p, depth); }, true, name);
    const RgbdLoad load = LoadRgbdImage(d.kapture, d.dir.path(), "a.png", {});
    ASSERT_EQ(load.status, "ok") << name;
    EXPECT_FALSE(load.image->registered);
    EXPECT_NEAR(load.image->depth.at<float>(10, 10), depth.at<float>(10, 10), 1e-3) << name;
  }
  {
    Dataset d([](const fs::path&) {}, /*with_depth_record=*/false);
    EXPECT_EQ(LoadRgbdImage(d.kapture, d.dir.path(), "a.png", {}).status, "no_depth");
  }
  {
    Dataset d([](const fs::path& p) { WriteDepthMap(p, cv::Mat(48, 64, CV_32FC1, 0.0f)); });
    EXPECT_EQ(LoadRgbdImage(d.kapture, d.dir.path(), "a.png", {}).status, "depth_empty");
  }
  {
    Dataset d([](const fs::path& p) { WriteDepthMap(p, cv::Mat(20, 30, CV_32FC1, 2.0f)); }, true,
              "a.png");
    EXPECT_EQ(LoadRgbdImage(d.kapture, d.dir.path(), "a.png", {}).status, "depth_size");
  }
  {
    // A truncated raw depth file is a corrupt file: an error naming it.
    Dataset d([](const fs::path& p) { std::ofstream(p, std::ios::binary) << "short"; });
    try {
      LoadRgbdImage(d.kapture, d.dir.path(), "a.png", {});
      FAIL() << "no error";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("a.depth"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace vloc
