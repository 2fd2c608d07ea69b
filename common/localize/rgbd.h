#pragma once
// Database RGB-D images for indoor localization (thesis Sec. 4.3.3: "As images in the database
// have depth values, and hence associated 3D points, the query camera pose can be estimated by
// finding pixel-to-pixel correspondences ... followed by P3P-RANSAC").
//
// A database image's depth comes from its kapture depth record (Kapture::DepthForImage: the
// same timestamp, the image's own sensor or a depth sensor of its rig). Depth is z-depth in
// metres along the optical axis of the depth sensor (kapture's convention). Formats
// (common/image/image_io.h): kapture's raw float32 `.depth`, the same bytes under the
// `.depth.reg` name of kapture's 7-Scenes importer (depth registered to the colour camera),
// and vloc-synth's 16-bit PNG in millimetres.
//
// Registration: when the depth sensor has the camera's intrinsics and size and sits where the
// camera is (same rig pose, or its own trajectory equal to the camera's), depth pixels are the
// image's pixels. Otherwise every depth pixel is back-projected with the depth sensor's model
// and pose and splatted into the camera (nearest surface wins), giving a depth map in the
// camera's pixels: a depth sensor of another resolution or mounted beside the camera works.

#include <filesystem>
#include <optional>
#include <string>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "common/camera/camera.h"
#include "common/geometry/pose.h"
#include "common/io/kapture.h"

namespace vloc {

struct LiftOptions {
  double min_depth_m = 0.05;  // depths at or below are invalid
  double max_depth_m = 0;     // depths beyond are invalid (0 = no limit)
  double png_scale = 0.001;   // metres per unit of 16-bit PNG depth maps (vloc-synth: mm)

  void Check() const;  // throws UsageError
};

// A database image with depth in its own pixels (CV_32FC1, the camera's size; 0 = none).
struct RgbdImage {
  std::string name;
  Camera camera;
  Rigid3d cam_from_world;
  cv::Mat depth;
  bool registered = false;  // depth was reprojected from another sensor
};

// The world point seen at a keypoint (hloc pixel convention), from the depth at the nearest
// pixel; nullopt where the depth is missing, non-finite or out of [min, max].
std::optional<Eigen::Vector3d> LiftKeypoint(const RgbdImage& image, const Eigen::Vector2d& keypoint,
                                            const LiftOptions& options);

// Depth of another sensor (its camera model and pose) splatted into `camera` at
// `cam_from_world`: a z-buffer of the nearest surface per pixel.
cv::Mat RegisterDepth(const cv::Mat& sensor_depth, const Camera& sensor_camera,
                      const Rigid3d& sensor_from_world, const Camera& camera,
                      const Rigid3d& cam_from_world, const LiftOptions& options);

// Why a database image cannot be lifted, as a recorded outcome (not an error): "no_pose",
// "no_depth" (no depth record), "depth_size" (size neither the camera's nor the depth
// sensor's), "depth_empty" (no valid depth pixel).
struct RgbdLoad {
  std::optional<RgbdImage> image;
  std::string status = "ok";
  std::string message;
};
// Loads a mapping image's depth. A missing or corrupt depth file throws Error naming it.
RgbdLoad LoadRgbdImage(const Kapture& mapping, const std::filesystem::path& mapping_root,
                       const std::string& image_name, const LiftOptions& options);

}  // namespace vloc
