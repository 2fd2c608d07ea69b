#include "common/camera/equirectangular.h"

#include <algorithm>
#include <cmath>

#include "common/util/error.h"

namespace vloc {

EquirectangularCamera EquirectangularCamera::Create(int width, int height) {
  if (height <= 0 || width != 2 * height) {
    throw Error("an equirectangular image must be twice as wide as it is high, got " +
                std::to_string(width) + "x" + std::to_string(height));
  }
  return EquirectangularCamera{width, height};
}

std::optional<EquirectangularCamera> EquirectangularCamera::FromModel(
    const std::string& model, const std::vector<std::string>& params) {
  if (!IsSphericalModelName(model)) return std::nullopt;
  if (params.size() != 2) {
    throw Error("camera model " + model + " takes 2 parameters (width, height), got " +
                std::to_string(params.size()));
  }
  int size[2];
  for (int i = 0; i < 2; ++i) {
    try {
      size_t used = 0;
      size[i] = std::stoi(params[i], &used);
      if (used != params[i].size()) throw std::invalid_argument(params[i]);
    } catch (const std::exception&) {
      throw Error("camera model " + model + ": '" + params[i] + "' is not an integer size");
    }
  }
  return Create(size[0], size[1]);
}

Eigen::Vector3d EquirectangularCamera::Bearing(const Eigen::Vector2d& pixel) const {
  const double theta = 2 * M_PI * (pixel.x() / width - 0.5);
  const double phi = M_PI * (pixel.y() / height - 0.5);
  return {std::cos(phi) * std::sin(theta), std::sin(phi), std::cos(phi) * std::cos(theta)};
}

Eigen::Vector2d EquirectangularCamera::Pixel(const Eigen::Vector3d& direction) const {
  const Eigen::Vector3d d = direction.normalized();
  const double theta = std::atan2(d.x(), d.z());
  const double phi = std::asin(std::clamp(d.y(), -1.0, 1.0));
  double x = (theta / (2 * M_PI) + 0.5) * width;
  if (x >= width) x -= width;  // theta = pi exactly
  return {x, (phi / M_PI + 0.5) * height};
}

double EquirectangularCamera::RadiansPerPixel() const { return 2 * M_PI / width; }

}  // namespace vloc
