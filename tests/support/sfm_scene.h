#pragma once
// A synthetic SfM scene for tests: 300 points in a facade-like volume, cameras on a line
// looking at it, exact keypoints (hloc convention) and one descriptor per point, so that
// matching finds the true correspondences.

#include <random>
#include <vector>

#include "common/camera/camera.h"
#include "common/geometry/pose.h"
#include "common/io/features_h5.h"

namespace vloc::testing {

// A synthetic scene: 300 points on a facade-like volume, cameras on a line looking at it.
struct Scene {
  Camera camera = Camera::CreatePinhole(640, 480, 500, 500, 320, 240);
  std::vector<Eigen::Vector3d> points;
  DescriptorMatrix descriptors;  // 128 x points
  std::vector<Rigid3d> poses;    // cam_from_world
  std::vector<LocalFeatures> features;
  std::vector<std::vector<int>> point_of_keypoint;
};

inline Scene MakeScene(int cameras) {
  Scene s;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> ux(-6, 6), uy(-3, 3), uz(9, 13);
  for (int i = 0; i < 300; ++i) s.points.emplace_back(ux(rng), uy(rng), uz(rng));
  std::uniform_real_distribution<float> ud(0, 1);
  s.descriptors.resize(128, 300);
  for (int i = 0; i < 300; ++i) {
    for (int d = 0; d < 128; ++d) s.descriptors(d, i) = ud(rng);
    s.descriptors.col(i).normalize();
  }
  for (int c = 0; c < cameras; ++c) {
    const Eigen::Vector3d centre(-2.0 + c * 0.8, 0.1 * c, 0);
    const Eigen::Quaterniond r(Eigen::AngleAxisd(0.03 * c, Eigen::Vector3d::UnitY()));
    s.poses.push_back(CamFromWorldFromCenter(r, centre));
    LocalFeatures f;
    std::vector<int> which;
    std::vector<Eigen::Vector2f> kps;
    for (size_t p = 0; p < s.points.size(); ++p) {
      const auto px = s.camera.Project(s.poses.back() * s.points[p]);
      if (!px || !s.camera.IsInside(*px)) continue;
      kps.push_back((*px - Eigen::Vector2d(0.5, 0.5)).cast<float>());  // hloc convention
      which.push_back(static_cast<int>(p));
    }
    f.keypoints.resize(static_cast<Eigen::Index>(kps.size()), 2);
    for (size_t k = 0; k < kps.size(); ++k) f.keypoints.row(k) = kps[k].transpose();
    // Each point's descriptor, the same in every view: unit RootSIFT-like vectors.
    f.descriptors.resize(128, static_cast<Eigen::Index>(kps.size()));
    for (size_t k = 0; k < kps.size(); ++k) f.descriptors.col(k) = s.descriptors.col(which[k]);
    f.image_width = 640, f.image_height = 480;
    s.features.push_back(f);
    s.point_of_keypoint.push_back(which);
  }
  return s;
}

inline std::vector<int32_t> TrueMatches(const Scene& s, int a, int b) {
  std::vector<int32_t> m(s.point_of_keypoint[a].size(), -1);
  for (size_t i = 0; i < m.size(); ++i)
    for (size_t j = 0; j < s.point_of_keypoint[b].size(); ++j)
      if (s.point_of_keypoint[a][i] == s.point_of_keypoint[b][j]) m[i] = static_cast<int32_t>(j);
  return m;
}

}  // namespace vloc::testing
