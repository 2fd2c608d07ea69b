#pragma once
// Camera models of COLMAP (src/colmap/sensor/models.h), with COLMAP's model ids, names and
// parameter order, so cameras round-trip through COLMAP and kapture unchanged:
//
//   id model           params
//   0  SIMPLE_PINHOLE  f, cx, cy
//   1  PINHOLE         fx, fy, cx, cy
//   2  SIMPLE_RADIAL   f, cx, cy, k
//   3  RADIAL          f, cx, cy, k1, k2
//   4  OPENCV          fx, fy, cx, cy, k1, k2, p1, p2
//   5  OPENCV_FISHEYE  fx, fy, cx, cy, k1, k2, k3, k4
//   6  FULL_OPENCV     fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6
//
// Distortion as COLMAP 3.8 computes it (src/base/camera_models.h), on normalized coordinates
// (u, v) = (x/z, y/z), r2 = u^2 + v^2:
//   OPENCV, RADIAL, SIMPLE_RADIAL  u' = u (1 + k1 r2 + k2 r2^2) + 2 p1 u v + p2 (r2 + 2 u^2)
//   FULL_OPENCV    radial factor (1 + k1 r2 + k2 r4 + k3 r6) / (1 + k4 r2 + k5 r4 + k6 r6)
//   OPENCV_FISHEYE theta = atan(r), theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6
//                  + k4 theta^8), u' = u theta_d / r (equidistant fisheye; the point must be
//                  in front of the camera)
//
// Pixel convention (COLMAP's): the centre of the top-left pixel is (0.5, 0.5); the image
// spans [0, width] x [0, height]. Camera frame: x right, y down, z forward (looking direction).
// hloc/kapture keypoints put the top-left pixel centre at (0, 0): use ColmapFromHlocPixel().

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace vloc {

enum class CameraModelId : int {
  kSimplePinhole = 0,
  kPinhole = 1,
  kSimpleRadial = 2,
  kRadial = 3,
  kOpenCV = 4,
  kOpenCVFisheye = 5,
  kFullOpenCV = 6,
};

// "SIMPLE_RADIAL" -> kSimpleRadial; throws Error naming the supported models otherwise.
CameraModelId CameraModelFromName(const std::string& name);
std::string CameraModelName(CameraModelId model);
int CameraModelNumParams(CameraModelId model);

struct Camera {
  CameraModelId model = CameraModelId::kPinhole;
  int width = 0;
  int height = 0;
  std::vector<double> params;  // in COLMAP's order for `model`

  // Validates the parameter count, size and focal lengths; throws Error otherwise.
  static Camera Create(CameraModelId model, int width, int height, std::vector<double> params);
  static Camera CreatePinhole(int width, int height, double fx, double fy, double cx, double cy);

  std::string ModelName() const { return CameraModelName(model); }
  double FocalX() const;
  double FocalY() const;
  double MeanFocal() const { return 0.5 * (FocalX() + FocalY()); }
  double PrincipalX() const;
  double PrincipalY() const;
  bool HasDistortion() const;
  // Intrinsic matrix K of the undistorted (pinhole) part.
  Eigen::Matrix3d CalibrationMatrix() const;

  // Normalized image plane (x/z, y/z) -> pixel, applying distortion.
  Eigen::Vector2d ImgFromCam(const Eigen::Vector2d& normalized) const;
  // Pixel -> normalized image plane, removing distortion (Newton iterations; inverse of
  // ImgFromCam to ~1e-12 inside the region where the distortion is invertible).
  Eigen::Vector2d CamFromImg(const Eigen::Vector2d& pixel) const;
  // A point in the camera frame -> pixel; nullopt when z <= 0 (behind the camera).
  std::optional<Eigen::Vector2d> Project(const Eigen::Vector3d& point_in_cam) const;
  // Pixel -> viewing ray (x, y, 1) in the camera frame.
  Eigen::Vector3d Unproject(const Eigen::Vector2d& pixel) const;
  bool IsInside(const Eigen::Vector2d& pixel) const;

  // The distortion-free PINHOLE camera with the same size, focal lengths and principal point.
  Camera Undistorted() const;
  // Where a pixel of this camera lands in Undistorted().
  Eigen::Vector2d UndistortPixel(const Eigen::Vector2d& pixel) const;
  // Inverse of UndistortPixel: a pixel of Undistorted() -> this camera.
  Eigen::Vector2d DistortPixel(const Eigen::Vector2d& undistorted_pixel) const;
  // Returns a copy with focal lengths, principal point and size scaled by `factor`
  // (for resized images); distortion coefficients are unchanged.
  Camera Scaled(double factor) const;
};

inline Eigen::Vector2d ColmapFromHlocPixel(const Eigen::Vector2d& p) {
  return p + Eigen::Vector2d(0.5, 0.5);
}
inline Eigen::Vector2d HlocFromColmapPixel(const Eigen::Vector2d& p) {
  return p - Eigen::Vector2d(0.5, 0.5);
}

}  // namespace vloc
