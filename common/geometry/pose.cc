#include "common/geometry/pose.h"

#include <algorithm>
#include <cmath>

#include "common/util/error.h"

namespace vloc {

Rigid3d Rigid3d::Inverse() const {
  const Eigen::Quaterniond inverse_rotation = rotation.conjugate();
  return Rigid3d(inverse_rotation, -(inverse_rotation * translation));
}

Eigen::Matrix<double, 3, 4> Rigid3d::ToMatrix() const {
  Eigen::Matrix<double, 3, 4> m;
  m.leftCols<3>() = rotation.toRotationMatrix();
  m.col(3) = translation;
  return m;
}

Rigid3d operator*(const Rigid3d& a_from_b, const Rigid3d& b_from_c) {
  return Rigid3d(a_from_b.rotation * b_from_c.rotation,
                 a_from_b.translation + a_from_b.rotation * b_from_c.translation);
}

Sim3d Sim3d::Inverse() const {
  const Eigen::Quaterniond inverse_rotation = rotation.conjugate();
  const double inverse_scale = 1.0 / scale;
  return Sim3d(inverse_scale, inverse_rotation, -inverse_scale * (inverse_rotation * translation));
}

Eigen::Matrix<double, 3, 4> Sim3d::ToMatrix() const {
  Eigen::Matrix<double, 3, 4> m;
  m.leftCols<3>() = scale * rotation.toRotationMatrix();
  m.col(3) = translation;
  return m;
}

Sim3d operator*(const Sim3d& a_from_b, const Sim3d& b_from_c) {
  return Sim3d(a_from_b.scale * b_from_c.scale, a_from_b.rotation * b_from_c.rotation,
               a_from_b * b_from_c.translation);
}

Rigid3d TransformPose(const Sim3d& b_from_a, const Rigid3d& cam_from_a) {
  // x_cam' = s * (R_ca * R^T (x_b - t) / s + t_ca) = R_ca R^T x_b + s t_ca - R_ca R^T t.
  const Eigen::Quaterniond rotation = cam_from_a.rotation * b_from_a.rotation.conjugate();
  return Rigid3d(rotation,
                 b_from_a.scale * cam_from_a.translation - rotation * b_from_a.translation);
}

Eigen::Vector3d CameraCenter(const Rigid3d& cam_from_world) {
  return -(cam_from_world.rotation.conjugate() * cam_from_world.translation);
}

Rigid3d CamFromWorldFromCenter(const Eigen::Quaterniond& cam_from_world_rotation,
                               const Eigen::Vector3d& center) {
  const Eigen::Quaterniond r = cam_from_world_rotation.normalized();
  return Rigid3d(r, -(r * center));
}

Eigen::Quaterniond QuaternionFromWxyz(double qw, double qx, double qy, double qz) {
  Eigen::Quaterniond q(qw, qx, qy, qz);
  const double norm = q.norm();
  if (!std::isfinite(norm) || norm < 1e-12) {
    throw Error("invalid quaternion (zero or non-finite)");
  }
  q.coeffs() /= norm;
  return q;
}

std::array<double, 4> QuaternionToWxyz(const Eigen::Quaterniond& q) {
  return {q.w(), q.x(), q.y(), q.z()};
}

double RotationErrorDeg(const Eigen::Matrix3d& rotation_ref, const Eigen::Matrix3d& rotation_est) {
  const double cos_alpha = 0.5 * ((rotation_ref.transpose() * rotation_est).trace() - 1.0);
  return std::acos(std::clamp(cos_alpha, -1.0, 1.0)) * 180.0 / M_PI;
}

double RotationErrorDeg(const Rigid3d& cam_from_world_ref, const Rigid3d& cam_from_world_est) {
  return RotationErrorDeg(cam_from_world_ref.rotation.toRotationMatrix(),
                          cam_from_world_est.rotation.toRotationMatrix());
}

double PositionError(const Rigid3d& cam_from_world_ref, const Rigid3d& cam_from_world_est) {
  return (CameraCenter(cam_from_world_ref) - CameraCenter(cam_from_world_est)).norm();
}

double PositionError2d(const Rigid3d& cam_from_world_ref, const Rigid3d& cam_from_world_est) {
  return (CameraCenter(cam_from_world_ref) - CameraCenter(cam_from_world_est)).head<2>().norm();
}

}  // namespace vloc
