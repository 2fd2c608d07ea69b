#pragma once
// A software rasterizer for textured triangle scenes: near-plane clipping, z-buffered
// visibility on a supersampled grid (s x s samples per pixel, s odd), then deferred shading of
// each sample with perspective-correct texture coordinates and a mip level from their exact
// screen-space derivatives (trilinear filtering), Lambertian lighting, and a box filter down
// to the output resolution. Depth comes from the same z-buffer: the centre sample of each
// pixel (s odd), i.e. the depth at the pixel centre, 0 where no surface is seen.
//
// Used by the synthetic dataset generator (vloc-synth) and by pose verification, which
// renders database geometry from candidate poses (thesis Sec. 4.3.4).

#include <opencv2/core.hpp>

#include "common/camera/camera.h"
#include "common/geometry/pose.h"
#include "common/render/mesh.h"

namespace vloc {

struct Lighting {
  Eigen::Vector3d sun_direction{0.3, -0.5,
                                0.8};  // towards the light, world frame (normalized on use)
  Eigen::Vector3f sun_color{1.0f, 1.0f, 1.0f};
  float ambient = 0.45f;  // fraction of light regardless of orientation
  float diffuse = 0.55f;  // Lambertian fraction
  Eigen::Vector3f sky_zenith{0.35f, 0.55f, 0.9f};
  Eigen::Vector3f sky_horizon{0.8f, 0.87f, 0.95f};
  Eigen::Vector3d up{0, 0, 1};  // world up, for the sky gradient
};

struct RenderOptions {
  int supersample = 3;  // samples per pixel side, odd, 1..7
  double near = 0.05;   // near clipping distance, metres
  Lighting lighting;
};

struct RenderResult {
  cv::Mat rgb;    // CV_32FC3, linear radiance in [0, ~1], RGB
  cv::Mat depth;  // CV_32FC1, metres along the optical axis, 0 = sky / nothing
};

// Renders `scene` seen by `camera` at `cam_from_world`. Cameras with distortion are rendered
// as their pinhole part over the needed field of view, then resampled through the distortion.
// Throws Error for invalid options.
RenderResult RenderPerspective(const SceneMesh& scene, const Camera& camera,
                               const Rigid3d& cam_from_world,
                               const RenderOptions& options = RenderOptions());

// Sky colour for a viewing direction in the world frame.
Eigen::Vector3f SkyColor(const Lighting& lighting, const Eigen::Vector3d& direction);
// Lambertian factor (per colour) of a surface with world normal n (two-sided).
Eigen::Vector3f ShadeFactor(const Lighting& lighting, const Eigen::Vector3d& normal,
                            const Eigen::Vector3d& view_dir);

}  // namespace vloc
