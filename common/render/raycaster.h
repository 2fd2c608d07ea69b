#pragma once
// Ray casting over a bounding-volume hierarchy, for cameras that rasterization cannot draw
// exactly: the equirectangular (spherical panorama) camera of thesis Sec. 2.2 projects
// straight lines to curves, so every sample is its own ray. Same shading, texture filtering
// (mip level from the ray's footprint) and supersampling as the rasterizer.
//
// Equirectangular convention: the camera model of common/camera/equirectangular.h (thesis
// Eq. 2.1): column x covers longitude 2 pi ((x + 0.5) / W - 0.5) (left to right), row y
// latitude pi ((y + 0.5) / H - 0.5) (top to bottom, zenith first).
// Its depth map holds the range (distance along the ray), not z.

#include <vector>

#include "common/render/rasterizer.h"

namespace vloc {

class RayCaster {
 public:
  explicit RayCaster(const SceneMesh& scene);

  struct Hit {
    int triangle = -1;
    double distance = 0;
    double b1 = 0, b2 = 0;  // barycentrics of vertices 1 and 2
  };
  // Nearest hit along origin + t dir, t > t_min; triangle = -1 if none.
  Hit Cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_min = 1e-6) const;
  const SceneMesh& scene() const { return scene_; }

 private:
  struct Node {
    Eigen::Vector3d lo, hi;
    int left = -1, right = -1;  // children; -1 for leaves
    int first = 0, count = 0;   // triangle range of leaves in order_
  };
  int Build(int first, int count);

  const SceneMesh& scene_;
  std::vector<int> order_;
  std::vector<Node> nodes_;
  std::vector<Eigen::Vector3d> centroids_;
};

// Ray direction of an equirectangular pixel position (x, y in pixels, COLMAP convention):
// EquirectangularCamera::Bearing.
Eigen::Vector3d EquirectangularRay(double x, double y, int width, int height);
// Inverse: pixel position of a camera-frame direction.
Eigen::Vector2d EquirectangularPixel(const Eigen::Vector3d& ray, int width, int height);

RenderResult RenderEquirectangular(const RayCaster& caster, int width, int height,
                                   const Rigid3d& cam_from_world,
                                   const RenderOptions& options = RenderOptions());

}  // namespace vloc
