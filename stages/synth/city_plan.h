#pragma once
// Capture plan of the synthetic city (thesis Sec. 3.2): the database is street-view cutouts —
// panoramas every few metres along street centre lines from a car-mounted camera, each cut
// into perspective views (60 deg field of view, overlapping yaw steps) — and the queries are
// pedestrian photos from the sidewalks at other positions, heights, headings and pitches,
// taken with a phone-like camera under other light, with occluders.

#include <string>
#include <vector>

#include "stages/synth/city.h"
#include "stages/synth/views.h"

namespace vloc::synth {

struct CityPlanOptions {
  double pano_spacing_m = 12.0;  // between panorama centres along a street
  double car_height_m = 2.5;     // database camera height above the road
  double yaw_step_deg = 30.0;    // cutouts per panorama: 360 / step
  std::vector<double> pitches_deg = {10.0};
  double db_fov_deg = 60.0;  // horizontal field of view of the cutouts
  int db_width = 320, db_height = 240;
  int num_queries = 24;
  int query_width = 400, query_height = 300;
  double query_min_fov_deg = 50.0, query_max_fov_deg = 65.0;
};

// The size presets (tiny | small | large) of the city and its capture plan.
CityOptions CityPreset(const std::string& size);
CityPlanOptions CityPlanPreset(const std::string& size);

std::vector<View> PlanCity(const City& city, const CityPlanOptions& options, uint64_t seed);

}  // namespace vloc::synth
