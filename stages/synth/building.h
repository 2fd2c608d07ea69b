#pragma once
// The synthetic building (thesis ch. 4, InLoc-like): several floors of offices along a
// corridor, with mostly weakly textured walls, repeated doors, desks, chairs and shelves
// (self-similarity), posters and furniture that differ between database and query time
// (moved objects), and confuser floors that no query visits. The database is sparse RGB-D
// panoramic scans cut into perspective RGB-D images (thesis Sec. 4.2.1: 60 deg field of view,
// 30 deg yaw stride, pitch 0 and +-30 deg); queries are phone photos far from scan positions
// under other light.

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/render/mesh.h"
#include "stages/synth/views.h"

namespace vloc::synth {

// Semantic classes of the building's surfaces, written as query label maps (class ids;
// BuildingLabelClasses gives names and the thesis's superclasses, Sec. 4.4.2: chairs are
// "transient", desks, shelves, cabinets and posters "stable" (some posters change between
// database and query time, but they carry most of the distinctive texture), the building's
// shell "fixed").
enum class BuildingLabel {
  kNone = 0,
  kWall,
  kFloor,
  kCeiling,
  kDoor,
  kWindow,
  kLight,
  kDesk,
  kChair,
  kShelf,
  kCabinet,
  kPoster,
  kPerson  // no person is rendered; the class completes the label space (superclass "people")
};
// {"id", "name", "superclass"} for every class but kNone.
nlohmann::json BuildingLabelClasses();

struct BuildingOptions {
  int floors = 2;               // total floors
  int confuser_floors = 1;      // of which the top ones have no queries
  int rooms_per_side = 2;       // offices on each side of the corridor
  double floor_height_m = 3.2;  // floor to floor
  double ceiling_m = 2.8;       // floor to ceiling
  double corridor_m = 2.4;      // corridor width
  double room_depth_m = 5.5;
  double min_room_m = 4.5, max_room_m = 6.5;
  double moved_fraction = 0.4;  // furniture moved between database and query time
  double poster_change_fraction = 0.4;
  // Each office's own belongings, the same at database and query time: a whiteboard with its
  // own writing on the divider wall and a picture beside the door (0 = bare offices that
  // differ only by size, door position, posters and furniture placement). Real offices are
  // told apart by such things (InLoc's rooms have their own clutter); without them every room
  // repeats every other one texel for texel. Drawn from their own random stream, so the
  // layout, furniture and posters do not change with this option.
  bool belongings = true;
};

struct BuildingPlanOptions {
  int corridor_scans = 1;  // scans along the corridor per floor (plus one per room)
  double scanner_height_m = 1.6;
  double yaw_step_deg = 30.0;
  std::vector<double> pitches_deg = {-30.0, 0.0, 30.0};
  double fov_deg = 60.0;
  int db_width = 256, db_height = 192;
  int num_queries = 16;
  int query_width = 320, query_height = 240;
  double min_query_scan_distance_m = 1.5;
};

struct Room {
  int floor = 0;
  Eigen::Vector2d min, max;  // interior footprint
};

struct Building {
  SceneMesh database_mesh;
  SceneMesh query_mesh;
  std::vector<Room> rooms;  // offices and corridors (one per floor)
  int floors = 0, query_floors = 0;
  double floor_height_m = 3.2;
  nlohmann::json summary;
};

BuildingOptions BuildingPreset(const std::string& size);
BuildingPlanOptions BuildingPlanPreset(const std::string& size);
Building BuildBuilding(const BuildingOptions& options, uint64_t seed);
std::vector<View> PlanBuilding(const Building& building, const BuildingPlanOptions& options,
                               uint64_t seed);

}  // namespace vloc::synth
