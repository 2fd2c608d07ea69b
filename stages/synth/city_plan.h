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

// Capture plan of the street scene: the geometry of a real hand-held street capture, where the
// city's panorama cutouts give wide baselines for free. The database is photos taken walking
// along the sidewalks (each street, both sidewalks, both directions), one every few metres,
// looking ahead down the street with hand-held heading, pitch and roll jitter (photos of
// nothing but sky and road over the city's edge are skipped), with one phone
// (SIMPLE_RADIAL); consecutive photos differ by forward motion, the case COLMAP's mapper
// initializes worst on. Queries are other pedestrians' photos on the same sidewalks, mostly
// along the street, some across it, under other light. The database GPS noise is the scene's
// default (SynthOptions, stages/synth/synth.h), not part of the plan.
struct StreetPlanOptions {
  double photo_spacing_m = 6.0;      // between consecutive photos of a walk
  double heading_jitter_deg = 12.0;  // sigma about the walking direction
  double pitch_deg = 2.0, pitch_jitter_deg = 3.0, roll_jitter_deg = 3.0;
  double min_height_m = 1.45, max_height_m = 1.75;  // above the sidewalk
  double db_fov_deg = 62.0;
  double db_radial = -0.02;  // the database phone's SIMPLE_RADIAL k
  int db_width = 320, db_height = 240;
  int num_queries = 16;
  int query_width = 400, query_height = 300;
  double query_min_fov_deg = 50.0, query_max_fov_deg = 65.0;
  double query_across_fraction = 0.25;  // queries looking across the street
};

// The size presets of the street scene: its city (tiny 2x2 blocks of 36 m, small 3x2 of 48 m)
// and its capture plan.
CityOptions StreetCityPreset(const std::string& size);
StreetPlanOptions StreetPlanPreset(const std::string& size);

std::vector<View> PlanStreet(const City& city, const StreetPlanOptions& options, uint64_t seed);

}  // namespace vloc::synth
