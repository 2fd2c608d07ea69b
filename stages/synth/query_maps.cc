#include "stages/synth/query_maps.h"

namespace vloc::synth {

QueryMaps RenderQueryMaps(const RayCaster& caster, const Camera& camera,
                          const Rigid3d& cam_from_world) {
  QueryMaps maps;
  maps.normals = cv::Mat(camera.height, camera.width, CV_32FC3, cv::Scalar(0, 0, 0));
  maps.labels = cv::Mat(camera.height, camera.width, CV_16UC1, cv::Scalar(0));
  const Eigen::Matrix3d cam_from_world_rot = cam_from_world.rotation.toRotationMatrix();
  const Eigen::Matrix3d world_from_cam_rot = cam_from_world_rot.transpose();
  const Eigen::Vector3d centre = CameraCenter(cam_from_world);
  const auto& triangles = caster.scene().triangles();
  const auto& materials = caster.scene().materials();
  for (int y = 0; y < camera.height; ++y) {
    cv::Vec3f* normal_row = maps.normals.ptr<cv::Vec3f>(y);
    uint16_t* label_row = maps.labels.ptr<uint16_t>(y);
    for (int x = 0; x < camera.width; ++x) {
      const Eigen::Vector3d ray_cam = camera.Unproject({x + 0.5, y + 0.5});
      if (!ray_cam.allFinite()) continue;
      const Eigen::Vector3d ray = (world_from_cam_rot * ray_cam).normalized();
      const RayCaster::Hit hit = caster.Cast(centre, ray);
      if (hit.triangle < 0) continue;
      const Triangle& t = triangles[hit.triangle];
      Eigen::Vector3d n = (t.v[1] - t.v[0]).cross(t.v[2] - t.v[0]).normalized();
      if (n.dot(ray) > 0) n = -n;  // two-sided: the side the camera sees
      const Eigen::Vector3d n_cam = cam_from_world_rot * n;
      normal_row[x] = cv::Vec3f(static_cast<float>(n_cam.x()), static_cast<float>(n_cam.y()),
                                static_cast<float>(n_cam.z()));
      const int label = materials[t.material].label;
      label_row[x] = static_cast<uint16_t>(std::max(0, label));
    }
  }
  return maps;
}

}  // namespace vloc::synth
