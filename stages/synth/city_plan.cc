#include "stages/synth/city_plan.h"

#include <cmath>
#include <cstdio>

#include "common/render/raycaster.h"
#include "common/util/random.h"

namespace vloc::synth {
namespace {

double FocalForFov(int width, double fov_deg) {
  return 0.5 * width / std::tan(0.5 * fov_deg * M_PI / 180);
}

Lighting DatabaseLighting() {
  Lighting l;
  l.sun_direction = Eigen::Vector3d(0.45, -0.35, 0.82).normalized();
  l.ambient = 0.45f;
  l.diffuse = 0.6f;
  return l;
}

// A query is usable if most of a coarse ray grid hits the scene within `max_range`, many rays
// hit facades, and the view is not a close-up of a wall (mean range at least `min_mean_range`).
bool SeesTheCity(const RayCaster& caster, const Camera& camera, const Rigid3d& cam_from_world,
                 double max_range, double min_mean_range) {
  const Eigen::Matrix3d world_from_cam = cam_from_world.rotation.toRotationMatrix().transpose();
  const Eigen::Vector3d centre = CameraCenter(cam_from_world);
  int hits = 0, facade_hits = 0;
  double range_sum = 0;
  for (int j = 0; j < 4; ++j) {
    for (int i = 0; i < 4; ++i) {
      const Eigen::Vector3d ray =
          world_from_cam *
          camera.Unproject({(i + 0.5) / 4 * camera.width, (j + 0.5) / 4 * camera.height})
              .normalized();
      const RayCaster::Hit hit = caster.Cast(centre, ray);
      if (hit.triangle < 0 || hit.distance > max_range) continue;
      ++hits;
      range_sum += hit.distance;
      const Eigen::Vector3d p = centre + hit.distance * ray;
      if (p.z() > 1.0) ++facade_hits;
    }
  }
  return hits >= 12 && facade_hits >= 6 && range_sum / hits >= min_mean_range;
}

// A phone camera: SIMPLE_RADIAL, field of view in [min_fov, max_fov], principal point within
// 3 px of the centre, mild barrel distortion.
Camera RandomPhoneCamera(int w, int h, double min_fov_deg, double max_fov_deg, Random& rng) {
  const double focal = FocalForFov(w, rng.Uniform(min_fov_deg, max_fov_deg));
  return Camera::Create(CameraModelId::kSimpleRadial, w, h,
                        {focal, w / 2.0 + rng.Uniform(-3, 3), h / 2.0 + rng.Uniform(-3, 3),
                         rng.Uniform(-0.04, 0.01)});
}

// Another day: the sun elsewhere, other ambient and diffuse light.
Lighting RandomDaylight(Random& rng) {
  const double sun_azimuth = rng.Uniform(0, 2 * M_PI), sun_elevation = rng.Uniform(0.3, 1.2);
  Lighting lighting;
  lighting.sun_direction =
      Eigen::Vector3d(std::cos(sun_elevation) * std::sin(sun_azimuth),
                      std::cos(sun_elevation) * std::cos(sun_azimuth), std::sin(sun_elevation));
  lighting.ambient = static_cast<float>(rng.Uniform(0.35, 0.6));
  lighting.diffuse = static_cast<float>(rng.Uniform(0.4, 0.7));
  return lighting;
}

// The query `index` at `centre` looking at (yaw, pitch, roll) with a random phone camera and
// daylight, added to `views` if it sees the city (70 m, 7 m mean range).
template <typename PlanOptions>
bool AddQuery(const RayCaster& caster, const PlanOptions& options, int index, double yaw,
              double pitch, double roll, const Eigen::Vector3d& centre, Random& rng, uint64_t seed,
              std::vector<View>* views) {
  const Camera camera =
      RandomPhoneCamera(options.query_width, options.query_height, options.query_min_fov_deg,
                        options.query_max_fov_deg, rng);
  const Rigid3d pose = CamFromWorldFromCenter(CamFromWorldRotation(yaw, pitch, roll), centre);
  if (!SeesTheCity(caster, camera, pose, 70.0, 7.0)) return false;
  views->push_back(
      MakeQueryView(index, camera, pose, RandomDaylight(rng), AppearanceRanges(), rng, seed));
  return true;
}

// A point on the sidewalks, uniform in their length: the strip and the position along it.
const SidewalkStrip& RandomSidewalk(const City& city, Random& rng) {
  double total_length = 0;
  for (const SidewalkStrip& s : city.sidewalks) total_length += (s.b - s.a).norm();
  double pick = rng.Uniform(0, total_length);
  for (const SidewalkStrip& s : city.sidewalks) {
    const double length = (s.b - s.a).norm();
    if (pick <= length) return s;
    pick -= length;
  }
  return city.sidewalks.front();
}

}  // namespace

CityOptions CityPreset(const std::string& size) {
  CityOptions o;
  if (size == "tiny") return o;
  o.block_m = 48;
  o.blocks_x = o.blocks_y = size == "large" ? 8 : 3;
  o.facade_texels_per_metre = size == "large" ? 24 : 32;
  return o;
}

CityPlanOptions CityPlanPreset(const std::string& size) {
  CityPlanOptions o;
  if (size == "tiny") return o;
  o.db_width = o.query_width = 640;
  o.db_height = o.query_height = 480;
  if (size == "large") {
    o.pano_spacing_m = 6;
    o.pitches_deg = {5, 25};
    o.num_queries = 1000;
  } else {
    o.pano_spacing_m = 10;
    o.num_queries = 150;
  }
  return o;
}

std::vector<View> PlanCity(const City& city, const CityPlanOptions& options, uint64_t seed) {
  std::vector<View> views;
  // Database: panoramas along the street centre lines.
  std::vector<Eigen::Vector2d> centres;
  for (const StreetLine& street : city.streets) {
    const double length = (street.b - street.a).norm();
    const Eigen::Vector2d dir = (street.b - street.a) / length;
    for (double t = options.pano_spacing_m / 2; t < length; t += options.pano_spacing_m) {
      const Eigen::Vector2d p = street.a + t * dir;
      bool duplicate = false;
      for (const Eigen::Vector2d& q : centres)
        duplicate |= (p - q).norm() < options.pano_spacing_m / 2;
      if (!duplicate) centres.push_back(p);
    }
  }
  const double db_focal = FocalForFov(options.db_width, options.db_fov_deg);
  const Camera db_camera =
      Camera::Create(CameraModelId::kSimplePinhole, options.db_width, options.db_height,
                     {db_focal, options.db_width / 2.0, options.db_height / 2.0});
  uint32_t timestamp = 0;
  for (size_t p = 0; p < centres.size(); ++p) {
    for (double pitch : options.pitches_deg) {
      for (double yaw = 0; yaw < 360 - 1e-6; yaw += options.yaw_step_deg) {
        View v;
        char name[96];
        std::snprintf(name, sizeof(name), "db/p%04zu_y%03d_p%02d.jpg", p,
                      static_cast<int>(std::lround(yaw)), static_cast<int>(std::lround(pitch)));
        v.name = name;
        v.group = "pano" + std::to_string(p);
        v.part = ViewPart::kMapping;
        v.timestamp = timestamp++;
        v.sensor = "streetview";
        v.camera = db_camera;
        v.cam_from_world =
            CamFromWorldFromCenter(CamFromWorldRotation(yaw, pitch),
                                   {centres[p].x(), centres[p].y(), options.car_height_m});
        v.lighting = DatabaseLighting();
        v.photometric.noise_sigma = 1.0f;
        v.seed = DeriveSeed(seed, v.timestamp);
        views.push_back(v);
      }
    }
  }

  // Queries: pedestrians on the sidewalks, facing the buildings more often than not.
  SceneMesh full = city.static_mesh;
  full.Append(city.query_extras);
  const RayCaster caster(full);
  Random rng(DeriveSeed(seed, 0x51));
  int attempts = 0;
  for (int q = 0; q < options.num_queries && attempts < options.num_queries * 200; ++attempts) {
    const SidewalkStrip* strip = &RandomSidewalk(city, rng);
    const Eigen::Vector2d along = (strip->b - strip->a).normalized();
    const Eigen::Vector2d pos = strip->a +
                                along * rng.Uniform(0.5, (strip->b - strip->a).norm() - 0.5) +
                                strip->towards_facade * rng.Uniform(0.3, strip->width_m - 0.3);
    // Heading: across the street at the opposite facades, along the street, or obliquely at
    // the facades of the pedestrian's own side.
    const double choice = rng.Uniform();
    Eigen::Vector2d look = -strip->towards_facade;
    double spread = 50;
    if (choice > 0.9) {
      look = strip->towards_facade;
      spread = 80;
    } else if (choice > 0.65) {
      look = rng.Bernoulli(0.5) ? along : -along;
      spread = 25;
    }
    const double yaw = std::atan2(look.x(), look.y()) * 180 / M_PI + rng.Uniform(-spread, spread);
    const double pitch = rng.Uniform(0, 20), roll = rng.Normal(0, 2);
    const double height = rng.Uniform(1.4, 1.8) + 0.12;  // standing on the kerb-high sidewalk
    if (AddQuery(caster, options, q, yaw, pitch, roll, {pos.x(), pos.y(), height}, rng, seed,
                 &views))
      ++q;
  }
  return views;
}

CityOptions StreetCityPreset(const std::string& size) {
  CityOptions o;
  o.asphalt_texture_px = o.paving_texture_px = 2048;  // no ground repetition within 64 m
  if (size == "tiny") return o;
  o.block_m = 48;
  o.blocks_x = size == "large" ? 8 : 3;
  o.blocks_y = size == "large" ? 8 : 2;
  o.facade_texels_per_metre = 32;
  return o;
}

StreetPlanOptions StreetPlanPreset(const std::string& size) {
  StreetPlanOptions o;
  if (size == "tiny") return o;
  o.db_width = o.query_width = 640;
  o.db_height = o.query_height = 480;
  o.photo_spacing_m = 5;
  o.num_queries = size == "large" ? 1000 : 100;
  return o;
}

std::vector<View> PlanStreet(const City& city, const StreetPlanOptions& options, uint64_t seed) {
  std::vector<View> views;
  Random rng(DeriveSeed(seed, 0x57));
  const int w = options.db_width, h = options.db_height;
  const Camera db_camera =
      Camera::Create(CameraModelId::kSimpleRadial, w, h,
                     {FocalForFov(w, options.db_fov_deg), w / 2.0, h / 2.0, options.db_radial});
  SceneMesh full = city.static_mesh;
  full.Append(city.query_extras);
  const RayCaster caster(full);
  // The sidewalks' middle lines: the street centre line moved half a street width minus half a
  // sidewalk to either side; the walker crosses the side streets on the way.
  uint32_t timestamp = 0;
  int walk = 0;
  const double kerb_h = 0.12;
  for (const StreetLine& street : city.streets) {
    const double length = (street.b - street.a).norm();
    const Eigen::Vector2d dir = (street.b - street.a) / length, left(-dir.y(), dir.x());
    for (int side = -1; side <= 1; side += 2) {
      for (int backwards = 0; backwards < 2; ++backwards, ++walk) {
        const Eigen::Vector2d forward = backwards ? -dir : dir;
        const double phase = rng.Uniform(0.3, 0.7) * options.photo_spacing_m;
        int index = 0;
        for (double s = phase; s < length - 1.0; s += options.photo_spacing_m, ++index) {
          // (index counts positions, so a skipped photo leaves a gap in the names)
          const double t = backwards ? length - s : s;
          const Eigen::Vector2d p =
              street.a + t * dir + side * 0.5 * (city.street_m - city.sidewalk_m) * left;
          View v;
          char name[96];
          std::snprintf(name, sizeof(name), "db/w%02d_%04d.jpg", walk, index);
          v.name = name;
          v.group = v.name;  // every photo its own GPS fix
          v.part = ViewPart::kMapping;
          v.timestamp = timestamp++;
          v.sensor = "phone";
          v.camera = db_camera;
          const double yaw = std::atan2(forward.x(), forward.y()) * 180 / M_PI +
                             rng.Normal(0, options.heading_jitter_deg);
          const double pitch = rng.Normal(options.pitch_deg, options.pitch_jitter_deg);
          const double roll = rng.Normal(0, options.roll_jitter_deg);
          const double height = rng.Uniform(options.min_height_m, options.max_height_m) + kerb_h;
          v.cam_from_world = CamFromWorldFromCenter(CamFromWorldRotation(yaw, pitch, roll),
                                                    {p.x(), p.y(), height});
          // Nobody keeps a photo of the sky over the city's edge: the walker skips it.
          if (!SeesTheCity(caster, db_camera, v.cam_from_world, 70.0, 5.0)) continue;
          v.lighting = DatabaseLighting();
          v.photometric.noise_sigma = 1.5f;
          v.seed = DeriveSeed(seed, v.timestamp);
          views.push_back(v);
        }
      }
    }
  }

  // Queries: other pedestrians on the sidewalks, most looking along the street.
  int attempts = 0;
  for (int q = 0; q < options.num_queries && attempts < options.num_queries * 200; ++attempts) {
    const SidewalkStrip& strip = RandomSidewalk(city, rng);
    const Eigen::Vector2d along = (strip.b - strip.a).normalized();
    const Eigen::Vector2d pos = strip.a +
                                along * rng.Uniform(0.5, (strip.b - strip.a).norm() - 0.5) +
                                strip.towards_facade * rng.Uniform(0.3, strip.width_m - 0.3);
    const bool across = rng.Bernoulli(options.query_across_fraction);
    const Eigen::Vector2d look = across ? Eigen::Vector2d(-strip.towards_facade)
                                        : (rng.Bernoulli(0.5) ? along : Eigen::Vector2d(-along));
    const double yaw = std::atan2(look.x(), look.y()) * 180 / M_PI +
                       rng.Uniform(across ? -50 : -35, across ? 50 : 35);
    const double pitch = rng.Uniform(0, 15), roll = rng.Normal(0, 2);
    const double height = rng.Uniform(1.4, 1.8) + kerb_h;
    if (AddQuery(caster, options, q, yaw, pitch, roll, {pos.x(), pos.y(), height}, rng, seed,
                 &views))
      ++q;
  }
  return views;
}

}  // namespace vloc::synth
