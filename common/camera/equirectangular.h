#pragma once
// The equirectangular (spherical panorama) camera of thesis Sec. 2.2.1, Eq. 2.1:
// u = c (theta + pi), v = c (phi + pi/2), c = w / 2 pi = h / pi, theta the longitude and phi
// the latitude. vloc's axes (those of every camera here, camera.h): x right, y down, z forward.
// Longitude theta is measured from +z towards +x, latitude phi from the horizon downwards, so
// the unit bearing of (theta, phi) is (cos phi sin theta, sin phi, cos phi cos theta):
//
//   pixel (COLMAP convention, the image spans [0, w] x [0, h]) <-> bearing
//   theta = 2 pi (x / w - 0.5),  phi = pi (y / h - 0.5)
//
// The centre of the image looks along +z, its top row at the zenith (-y). The renderer of
// vloc-synth (common/render/raycaster.h) draws panoramas with this model.
//
// kapture has no spherical camera model; vloc reads and writes the sensor line
// `EQUIRECTANGULAR, w, h` (vloc-synth's panoramas), and accepts OpenSfM's name `SPHERICAL`.

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace vloc {

struct EquirectangularCamera {
  int width = 0;
  int height = 0;

  // Throws Error unless width == 2 * height > 0 (the 2:1 aspect Eq. 2.1 requires).
  static EquirectangularCamera Create(int width, int height);
  // From a kapture sensor's model name and parameters ("EQUIRECTANGULAR", {"w", "h"});
  // nullopt when the model is not a spherical one; throws Error on bad parameters.
  static std::optional<EquirectangularCamera> FromModel(const std::string& model,
                                                        const std::vector<std::string>& params);

  // Pixel (COLMAP convention) -> unit bearing in the camera frame. Any pixel, also outside
  // [0, w] (longitude wraps).
  Eigen::Vector3d Bearing(const Eigen::Vector2d& pixel) const;
  // Direction (need not be unit; not zero) -> pixel in [0, w) x [0, h]. Exact inverse of
  // Bearing for pixels inside the image (away from the poles, where longitude is undefined).
  Eigen::Vector2d Pixel(const Eigen::Vector3d& direction) const;
  // Radians per pixel (c^-1 = 2 pi / w), the same along both axes.
  double RadiansPerPixel() const;
};

inline bool IsSphericalModelName(const std::string& model) {
  return model == "EQUIRECTANGULAR" || model == "SPHERICAL";
}

}  // namespace vloc
