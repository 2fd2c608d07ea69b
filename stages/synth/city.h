#pragma once
// The synthetic city (thesis ch. 3, San Francisco-like): a grid of streets lined with
// buildings whose street facades are textured uniquely (brick, stone, plaster, concrete;
// rows of identical windows; doors; shop signs with distinct graphics; some large blank
// walls), sidewalks with lamp posts, roads with lane markings, sky. Parked cars differ between
// database and query time; pedestrians appear at query time only (occluders absent from the
// database).
//
// World frame: the dataset's local geo frame, x east, y north, z up, metres.

#include <vector>

#include <Eigen/Core>

#include "common/render/mesh.h"

namespace vloc::synth {

struct CityOptions {
  int blocks_x = 2;                // city blocks along x
  int blocks_y = 2;                // and along y
  double block_m = 36.0;           // block side, metres
  double street_m = 14.0;          // street width between facades (road + 2 sidewalks)
  double sidewalk_m = 2.5;         // sidewalk width
  double building_depth_m = 12.0;  // footprint depth behind each facade
  double min_width_m = 8.0, max_width_m = 18.0;
  double min_height_m = 7.0, max_height_m = 24.0;
  float facade_texels_per_metre = 24.0f;
  float side_texels_per_metre = 10.0f;
  // Ground texture tiles (32 texels per metre: 8 m and 4 m periods by default). Photos taken
  // every few metres looking ahead see mostly ground, and a tile that repeats within a local
  // problem matches photos 20 m apart as if they were one; the street scene uses 2048 (64 m).
  int asphalt_texture_px = 256, paving_texture_px = 128;
  double parked_car_fraction = 0.35;   // share of kerb length with parked cars
  int pedestrians_per_block_edge = 3;  // at query time
};

struct StreetLine {
  Eigen::Vector2d a, b;  // centre line end points
};

struct SidewalkStrip {
  Eigen::Vector2d a, b;            // along the kerb-side edge of the sidewalk
  Eigen::Vector2d towards_facade;  // unit normal from the road to the buildings
  double width_m = 0;
};

struct City {
  SceneMesh static_mesh;      // buildings, ground, street furniture
  SceneMesh database_extras;  // cars parked at database time
  SceneMesh query_extras;     // cars and pedestrians at query time
  std::vector<StreetLine> streets;
  std::vector<SidewalkStrip> sidewalks;
  Eigen::Vector2d min_corner, max_corner;
  double street_m = 0, sidewalk_m = 0;  // CityOptions'
  int num_buildings = 0;
};

City BuildCity(const CityOptions& options, uint64_t seed);

}  // namespace vloc::synth
