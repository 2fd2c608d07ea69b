#pragma once
// Rigid (6DoF) and similarity (7DoF) transforms. Names say which way a transform goes:
// `cam_from_world` maps world coordinates into the camera frame (x_cam = R x_world + t), as
// COLMAP's images.txt and kapture's trajectories.txt store it. Quaternions are written and
// read w first (qw, qx, qy, qz), Hamilton convention, as in COLMAP and kapture.

#include <array>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace vloc {

struct Rigid3d {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3d() = default;
  Rigid3d(const Eigen::Quaterniond& r, const Eigen::Vector3d& t)
      : rotation(r.normalized()), translation(t) {}

  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const { return rotation * x + translation; }
  Rigid3d Inverse() const;
  Eigen::Matrix<double, 3, 4> ToMatrix() const;
};

// a_from_c = a_from_b * b_from_c.
Rigid3d operator*(const Rigid3d& a_from_b, const Rigid3d& b_from_c);

struct Sim3d {
  double scale = 1.0;
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Sim3d() = default;
  Sim3d(double s, const Eigen::Quaterniond& r, const Eigen::Vector3d& t)
      : scale(s), rotation(r.normalized()), translation(t) {}

  // b = scale * R a + t.
  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const {
    return scale * (rotation * x) + translation;
  }
  Sim3d Inverse() const;
  Eigen::Matrix<double, 3, 4> ToMatrix() const;
};

Sim3d operator*(const Sim3d& a_from_b, const Sim3d& b_from_c);

// A camera pose expressed in frame `a`, moved into frame `b` by a similarity b_from_a:
// returns cam_from_b (metric in b's units; the camera centre moves as b_from_a * C).
Rigid3d TransformPose(const Sim3d& b_from_a, const Rigid3d& cam_from_a);

// Camera centre in world coordinates: C = -R^T t.
Eigen::Vector3d CameraCenter(const Rigid3d& cam_from_world);
// cam_from_world from a world->camera rotation and the camera centre in the world.
Rigid3d CamFromWorldFromCenter(const Eigen::Quaterniond& cam_from_world_rotation,
                               const Eigen::Vector3d& center);

// Quaternion from (qw, qx, qy, qz), normalized. Throws Error for a zero or non-finite one.
Eigen::Quaterniond QuaternionFromWxyz(double qw, double qx, double qy, double qz);
std::array<double, 4> QuaternionToWxyz(const Eigen::Quaterniond& q);

// Orientation error |alpha| in degrees between a reference and an estimated rotation (both
// cam_from_world or both world_from_cam), thesis Sec. 3.5.1:
//   2 cos|alpha| = trace(R_ref^T R_est) - 1,
// with the cosine clamped to [-1, 1] against rounding.
double RotationErrorDeg(const Eigen::Matrix3d& rotation_ref, const Eigen::Matrix3d& rotation_est);
double RotationErrorDeg(const Rigid3d& cam_from_world_ref, const Rigid3d& cam_from_world_est);
// Distance in metres (world units) between the two camera centres.
double PositionError(const Rigid3d& cam_from_world_ref, const Rigid3d& cam_from_world_est);
// Same in the ground plane only (x, y of the world frame; east/north in a geo frame), the
// thesis' outdoor measure when altitude is unknown.
double PositionError2d(const Rigid3d& cam_from_world_ref, const Rigid3d& cam_from_world_est);

}  // namespace vloc
