#include "stages/synth/views.h"

#include <cmath>

namespace vloc::synth {

Eigen::Quaterniond CamFromWorldRotation(double yaw_deg, double pitch_deg, double roll_deg) {
  const double yaw = yaw_deg * M_PI / 180, pitch = pitch_deg * M_PI / 180,
               roll = roll_deg * M_PI / 180;
  const Eigen::Vector3d forward(std::cos(pitch) * std::sin(yaw), std::cos(pitch) * std::cos(yaw),
                                std::sin(pitch));
  const Eigen::Vector3d right = forward.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d down = forward.cross(right);
  Eigen::Matrix3d world_from_cam;
  world_from_cam << right, down, forward;
  // Roll about the optical axis.
  const Eigen::Matrix3d rolled =
      world_from_cam * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return Eigen::Quaterniond(rolled.transpose()).normalized();
}

}  // namespace vloc::synth
