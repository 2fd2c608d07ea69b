#include "stages/synth/views.h"

#include <cmath>
#include <cstdio>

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

View MakeQueryView(int index, const Camera& camera, const Rigid3d& cam_from_world,
                   const Lighting& lighting, const AppearanceRanges& ranges, Random& rng,
                   uint64_t seed) {
  View v;
  char name[64];
  std::snprintf(name, sizeof(name), "query/q%04d.jpg", index);
  v.name = name;
  std::snprintf(name, sizeof(name), "phone%04d", index);
  v.sensor = name;
  v.group = "query";
  v.part = ViewPart::kQuery;
  v.timestamp = static_cast<uint32_t>(index);
  v.camera = camera;
  v.cam_from_world = cam_from_world;
  v.query_time = true;
  v.lighting = lighting;
  const float warm = static_cast<float>(rng.Uniform(-ranges.warmth, ranges.warmth));
  v.lighting.sun_color = {1.0f + warm, 1.0f, 1.0f - warm};
  auto uniform = [&](double lo, double hi) { return static_cast<float>(rng.Uniform(lo, hi)); };
  v.photometric.exposure = uniform(ranges.exposure_min, ranges.exposure_max);
  v.photometric.white_balance = {uniform(1 - ranges.white_balance, 1 + ranges.white_balance), 1.0f,
                                 uniform(1 - ranges.white_balance, 1 + ranges.white_balance)};
  v.photometric.noise_sigma = uniform(ranges.noise_min, ranges.noise_max);
  v.photometric.blur_sigma_px = uniform(0.0, ranges.blur_max);
  v.photometric.vignetting = uniform(ranges.vignetting_min, ranges.vignetting_max);
  v.jpeg_quality = rng.Int(82, 95);
  v.seed = DeriveSeed(seed, 0x100000 + index);
  return v;
}

}  // namespace vloc::synth
