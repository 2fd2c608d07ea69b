#include "common/localize/rgbd.h"

#include <cmath>
#include <limits>

#include "common/image/image_io.h"
#include "common/util/error.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

bool ValidDepth(float d, const LiftOptions& o) {
  return std::isfinite(d) && d > o.min_depth_m && (o.max_depth_m <= 0 || d <= o.max_depth_m);
}

bool SameCamera(const Camera& a, const Camera& b) {
  if (a.model != b.model || a.width != b.width || a.height != b.height) return false;
  for (size_t i = 0; i < a.params.size(); ++i)
    if (std::abs(a.params[i] - b.params[i]) > 1e-9 * std::max(1.0, std::abs(a.params[i])))
      return false;
  return true;
}

bool SamePose(const Rigid3d& a, const Rigid3d& b) {
  return (a.ToMatrix() - b.ToMatrix()).norm() < 1e-9;
}

}  // namespace

void LiftOptions::Check() const {
  CheckOption(min_depth_m >= 0, "--min-depth-m must be >= 0");
  CheckOption(max_depth_m >= 0, "--max-depth-m must be >= 0 (0 = no limit)");
  CheckOption(max_depth_m == 0 || max_depth_m > min_depth_m,
              "--max-depth-m must exceed --min-depth-m");
  CheckOption(png_scale > 0, "--depth-png-scale must be > 0");
}

std::optional<Eigen::Vector3d> LiftKeypoint(const RgbdImage& image, const Eigen::Vector2d& keypoint,
                                            const LiftOptions& options) {
  const int x = static_cast<int>(std::lround(keypoint.x()));
  const int y = static_cast<int>(std::lround(keypoint.y()));
  if (x < 0 || y < 0 || x >= image.depth.cols || y >= image.depth.rows) return std::nullopt;
  const float d = image.depth.at<float>(y, x);
  if (!ValidDepth(d, options)) return std::nullopt;
  const Eigen::Vector3d ray = image.camera.Unproject(ColmapFromHlocPixel(keypoint));
  const Eigen::Vector3d in_cam = ray * static_cast<double>(d);  // ray has z = 1
  return image.cam_from_world.Inverse() * in_cam;
}

cv::Mat RegisterDepth(const cv::Mat& sensor_depth, const Camera& sensor_camera,
                      const Rigid3d& sensor_from_world, const Camera& camera,
                      const Rigid3d& cam_from_world, const LiftOptions& options) {
  cv::Mat out(camera.height, camera.width, CV_32FC1, cv::Scalar(0));
  const Rigid3d cam_from_sensor = cam_from_world * sensor_from_world.Inverse();
  for (int y = 0; y < sensor_depth.rows; ++y) {
    const float* row = sensor_depth.ptr<float>(y);
    for (int x = 0; x < sensor_depth.cols; ++x) {
      if (!ValidDepth(row[x], options)) continue;
      const Eigen::Vector3d in_sensor =
          sensor_camera.Unproject(Eigen::Vector2d(x + 0.5, y + 0.5)) * static_cast<double>(row[x]);
      const Eigen::Vector3d in_cam = cam_from_sensor * in_sensor;
      const auto pixel = camera.Project(in_cam);
      if (!pixel) continue;
      const int u = static_cast<int>(std::floor(pixel->x())),
                v = static_cast<int>(std::floor(pixel->y()));
      if (u < 0 || v < 0 || u >= out.cols || v >= out.rows) continue;
      float& z = out.at<float>(v, u);
      if (z == 0 || in_cam.z() < z) z = static_cast<float>(in_cam.z());
    }
  }
  return out;
}

RgbdLoad LoadRgbdImage(const Kapture& mapping, const fs::path& mapping_root,
                       const std::string& image_name, const LiftOptions& options) {
  RgbdLoad load;
  const KaptureRecord* record = mapping.FindImage(image_name);
  if (!record) throw Error(image_name + ": not a mapping image");
  const Camera& camera = mapping.CameraOf(record->device_id);
  const auto pose = mapping.SensorFromWorld(record->timestamp, record->device_id);
  if (!pose) {
    load.status = "no_pose";
    load.message = "the database image has no pose";
    return load;
  }
  const KaptureRecord* depth_record = mapping.DepthForImage(*record);
  if (!depth_record) {
    load.status = "no_depth";
    load.message = "no depth record at the image's timestamp";
    return load;
  }
  const KaptureSensor& sensor = mapping.sensors.at(depth_record->device_id);
  const Camera& depth_camera = sensor.camera ? *sensor.camera : camera;
  const fs::path path = RecordsDataDir(mapping_root) / depth_record->path;
  // PNG maps carry their size (a wrong one is a recorded outcome below); raw float32 maps do
  // not, so a byte count that is not the sensor's size is a corrupt file (an error).
  const bool png = path.extension() == ".png";
  cv::Mat depth = ReadDepthMap(path, png ? 0 : depth_camera.width, png ? 0 : depth_camera.height,
                               options.png_scale);
  const auto depth_pose = mapping.SensorFromWorld(depth_record->timestamp, depth_record->device_id);
  RgbdImage image{image_name, camera, *pose, cv::Mat(), false};
  const bool same_place = !depth_pose || SamePose(*depth_pose, *pose);
  if (same_place && SameCamera(depth_camera, camera) && depth.cols == camera.width &&
      depth.rows == camera.height) {
    image.depth = depth;
  } else if (depth.cols == depth_camera.width && depth.rows == depth_camera.height) {
    image.depth = RegisterDepth(depth, depth_camera, depth_pose ? *depth_pose : *pose, camera,
                                *pose, options);
    image.registered = true;
  } else {
    load.status = "depth_size";
    load.message = path.string() + " is " + std::to_string(depth.cols) + "x" +
                   std::to_string(depth.rows) + ", camera " + std::to_string(camera.width) + "x" +
                   std::to_string(camera.height);
    return load;
  }
  int valid = 0;
  for (int y = 0; y < image.depth.rows && !valid; ++y)
    for (int x = 0; x < image.depth.cols; ++x)
      if (ValidDepth(image.depth.at<float>(y, x), options)) {
        valid = 1;
        break;
      }
  if (!valid) {
    load.status = "depth_empty";
    load.message = path.string() + " has no valid depth";
    return load;
  }
  load.image = std::move(image);
  return load;
}

}  // namespace vloc
