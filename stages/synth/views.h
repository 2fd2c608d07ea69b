#pragma once
// Capture plans: where the database and query cameras of a synthetic dataset are, how they
// look and how each photograph is developed. Pure functions of the scene and the seed.

#include <string>
#include <vector>

#include "common/camera/camera.h"
#include "common/geometry/pose.h"
#include "common/render/photometric.h"
#include "common/render/rasterizer.h"
#include "common/util/random.h"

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
  bool maps = false;        // also write exact normal and label maps (stages/synth/query_maps.h)
  Lighting lighting;
  PhotometricOptions photometric;
  int jpeg_quality = 92;
  uint64_t seed = 0;  // noise seed
  std::string group;  // capture group (panorama / scan id) for the README and tests
};

// How much a query photograph may differ from the database's (another day, another phone):
// uniform ranges of exposure, white-balance gain, colour temperature of the light, noise,
// blur and vignetting.
struct AppearanceRanges {
  double exposure_min = 0.75, exposure_max = 1.3;
  double white_balance = 0.12;  // gains in [1 - wb, 1 + wb] for red and blue
  double warmth = 0.12;         // light colour (1 + w, 1, 1 - w), w in [-warmth, warmth]
  double noise_min = 1.0, noise_max = 3.0;
  double blur_max = 0.7;
  double vignetting_min = 0.0, vignetting_max = 0.25;
};

// A query view "query/qNNNN.jpg" of its own phone sensor "phoneNNNN", rendered at query time,
// lit by `lighting` tinted at random and developed with random appearance changes.
View MakeQueryView(int index, const Camera& camera, const Rigid3d& cam_from_world,
                   const Lighting& lighting, const AppearanceRanges& ranges, Random& rng,
                   uint64_t seed);

// Rotation cam_from_world for a camera at compass heading `yaw_deg` (clockwise from north,
// +y), pitch `pitch_deg` (up positive) and roll `roll_deg`, in an x-east, y-north, z-up world.
Eigen::Quaterniond CamFromWorldRotation(double yaw_deg, double pitch_deg, double roll_deg = 0);

}  // namespace vloc::synth
