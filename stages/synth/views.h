#pragma once
// Capture plans: where the database and query cameras of a synthetic dataset are, how they
// look and how each photograph is developed. Pure functions of the scene and the seed.

#include <string>
#include <vector>

#include "common/camera/camera.h"
#include "common/geometry/pose.h"
#include "common/render/photometric.h"
#include "common/render/rasterizer.h"

namespace vloc::synth {

enum class ViewPart { kMapping, kQuery };

struct View {
  std::string name;  // kapture record path, e.g. "db/p0012_y030_p10.jpg"
  ViewPart part = ViewPart::kMapping;
  uint32_t timestamp = 0;  // unique within its part
  std::string sensor;      // kapture camera sensor id
  Camera camera;
  Rigid3d cam_from_world;
  bool query_time = false;  // render the query-time variant of the scene (moved objects)
  bool depth = false;       // also write a depth map
  std::string depth_name;   // its record path
  Lighting lighting;
  PhotometricOptions photometric;
  int jpeg_quality = 92;
  uint64_t seed = 0;  // noise seed
  std::string group;  // capture group (panorama / scan id) for the README and tests
};

// Rotation cam_from_world for a camera at compass heading `yaw_deg` (clockwise from north,
// +y), pitch `pitch_deg` (up positive) and roll `roll_deg`, in an x-east, y-north, z-up world.
Eigen::Quaterniond CamFromWorldRotation(double yaw_deg, double pitch_deg, double roll_deg = 0);

}  // namespace vloc::synth
