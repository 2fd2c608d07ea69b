#include "stages/synth/building.h"

#include <cmath>
#include <cstdio>

#include "common/render/raycaster.h"
#include "common/util/error.h"
#include "common/util/random.h"
#include "stages/synth/textures.h"

namespace vloc::synth {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

int Textured(SceneMesh* mesh, const cv::Mat& texture, BuildingLabel label, bool unlit = false) {
  Material m;
  m.texture = mesh->AddTexture(texture);
  m.unlit = unlit;
  m.label = static_cast<int>(label);
  return mesh->AddMaterial(m);
}

int Plain(SceneMesh* mesh, const Eigen::Vector3f& colour, BuildingLabel label, bool unlit = false) {
  Material m;
  m.color = colour;
  m.unlit = unlit;
  m.label = static_cast<int>(label);
  return mesh->AddMaterial(m);
}

// The same material under another label (no new texture: the pixels do not change).
int Relabelled(SceneMesh* mesh, int material, BuildingLabel label) {
  Material m = mesh->materials()[material];
  m.label = static_cast<int>(label);
  return mesh->AddMaterial(m);
}

// A vertical wall from (a) to (b) on the floor plane between heights z0 and z1, texture tiling.
void Wall(SceneMesh* mesh, const Vector2d& a, const Vector2d& b, double z0, double z1, int material,
          float tpm) {
  mesh->AddQuad({a.x(), a.y(), z1}, {b.x() - a.x(), b.y() - a.y(), 0}, {0, 0, z0 - z1}, material,
                tpm);
}

// Furniture pieces, modelled at the origin facing +y and placed by a 2D pose.
struct Piece {
  enum Kind { kDesk, kChair, kShelf, kCabinet } kind;
  Vector2d position;
  double angle;  // radians about z
};

void AddPiece(SceneMesh* mesh, const Piece& piece, double z0, const int materials[4]) {
  // Boxes in the piece's own frame (x right, y back, z up), material index into `materials`.
  struct B {
    Vector3d lo, hi;
    int material;
  };
  std::vector<B> boxes;
  switch (piece.kind) {
    case Piece::kDesk:
      boxes.push_back({{-0.7, -0.35, 0.72}, {0.7, 0.35, 0.76}, 0});
      for (double sx : {-0.65, 0.61}) {
        for (double sy : {-0.3, 0.26})
          boxes.push_back({{sx, sy, 0}, {sx + 0.04, sy + 0.04, 0.72}, 2});
      }
      boxes.push_back({{-0.3, 0.0, 0.76}, {0.3, 0.05, 1.12}, 3});  // monitor
      break;
    case Piece::kChair:
      boxes.push_back({{-0.23, -0.23, 0.43}, {0.23, 0.23, 0.48}, 1});
      boxes.push_back({{-0.23, 0.19, 0.48}, {0.23, 0.23, 0.95}, 1});
      boxes.push_back({{-0.03, -0.03, 0}, {0.03, 0.03, 0.43}, 2});
      break;
    case Piece::kShelf:
      boxes.push_back({{-0.45, -0.18, 0}, {0.45, 0.18, 1.9}, 0});
      break;
    case Piece::kCabinet:
      boxes.push_back({{-0.4, -0.25, 0}, {0.4, 0.25, 1.05}, 2});
      break;
  }
  const double c = std::cos(piece.angle), s = std::sin(piece.angle);
  auto place = [&](const Vector3d& p) {
    return Vector3d(piece.position.x() + c * p.x() - s * p.y(),
                    piece.position.y() + s * p.x() + c * p.y(), z0 + p.z());
  };
  for (const B& b : boxes) {
    // Six faces of the rotated box.
    const Vector3d o = place(b.lo);
    const Vector3d ex = place({b.hi.x(), b.lo.y(), b.lo.z()}) - o;
    const Vector3d ey = place({b.lo.x(), b.hi.y(), b.lo.z()}) - o;
    const Vector3d ez = place({b.lo.x(), b.lo.y(), b.hi.z()}) - o;
    const int m = materials[b.material];
    const int faces[6] = {m, m, m, m, m, m};
    mesh->AddParallelepiped(o, ex, ey, ez, faces, 64.0f);
  }
}

// The walls of one office that its belongings hang on (BuildBuilding's names): the divider wall
// at x = xb from the corridor wall (y_wall) to the outer wall (y_out), the room on the -x side;
// the door from door_x to door_x + 1 m in the corridor wall; `sign` points from the corridor
// into the room; side 0 or 1 of the corridor.
struct OfficeWalls {
  double xb, y_wall, y_out, sign, door_x, z0;
  int side;
};

// An office's own belongings, the same at database and query time (BuildingOptions::belongings):
// a whiteboard on the divider wall, between the corridor wall and the shelf, and a picture on
// the corridor wall beside the door where there is room for it. Quads from their top-left
// corner as seen from the room, along u (left to right) and down.
void AddBelongings(const OfficeWalls& o, Random& rng, SceneMesh* database, SceneMesh* query) {
  const float tpm = 160.0f;
  auto persistent = [&](const cv::Mat& picture, const Vector3d& origin, const Vector3d& u,
                        double height_m) {
    for (SceneMesh* mesh : {database, query}) {
      Material m;
      m.texture = mesh->AddTexture(picture);
      m.label = static_cast<int>(BuildingLabel::kPoster);
      mesh->AddQuad(origin, u, {0, 0, -height_m}, mesh->AddMaterial(m), tpm);
    }
  };
  // Seen from the room, left is +y on the divider wall.
  const double mid = (o.y_wall + o.y_out) / 2;
  const double ya = std::min(o.y_wall + o.sign * 0.4, mid - o.sign * 0.55);
  const double yb = std::max(o.y_wall + o.sign * 0.4, mid - o.sign * 0.55);
  const double bw = std::min(yb - ya, rng.Uniform(1.0, 1.6));
  const double bh = rng.Uniform(0.8, 1.1);
  const double yc = (ya + yb) / 2;
  persistent(MakeWhiteboard(static_cast<int>(bw * tpm), static_cast<int>(bh * tpm), rng),
             {o.xb - 0.01, yc + bw / 2, o.z0 + 0.95 + bh}, {0, -bw, 0}, bh);
  const double x0 = o.door_x + 1.15, x1 = o.xb - 0.15;
  if (x1 - x0 < 0.5) return;
  const double pw = std::min(x1 - x0, rng.Uniform(0.4, 0.7));
  const double ph = pw * rng.Uniform(0.7, 1.3);
  const double xc = (x0 + x1) / 2;
  const cv::Mat picture = MakePoster(static_cast<int>(pw * tpm), static_cast<int>(ph * tpm), rng);
  const double y = o.y_wall + o.sign * 0.01;
  if (o.side == 0)
    persistent(picture, {xc - pw / 2, y, o.z0 + 1.3 + ph}, {pw, 0, 0}, ph);
  else
    persistent(picture, {xc + pw / 2, y, o.z0 + 1.3 + ph}, {-pw, 0, 0}, ph);
}

}  // namespace

nlohmann::json BuildingLabelClasses() {
  using L = BuildingLabel;
  const std::vector<std::tuple<L, const char*, const char*>> classes = {
      {L::kWall, "wall", "fixed"},       {L::kFloor, "floor", "fixed"},
      {L::kCeiling, "ceiling", "fixed"}, {L::kDoor, "door", "fixed"},
      {L::kWindow, "window", "fixed"},   {L::kLight, "light", "fixed"},
      {L::kDesk, "desk", "stable"},      {L::kChair, "chair", "transient"},
      {L::kShelf, "shelf", "stable"},    {L::kCabinet, "cabinet", "stable"},
      {L::kPoster, "poster", "stable"},  {L::kPerson, "person", "people"}};
  nlohmann::json out = nlohmann::json::array();
  for (const auto& [label, name, superclass] : classes)
    out.push_back({{"id", static_cast<int>(label)}, {"name", name}, {"superclass", superclass}});
  return out;
}

BuildingOptions BuildingPreset(const std::string& size) {
  BuildingOptions o;
  if (size == "small") {
    o.floors = 3;
    o.rooms_per_side = 4;
  } else if (size == "large") {
    o.floors = 8;
    o.confuser_floors = 3;
    o.rooms_per_side = 8;
  }
  return o;
}

BuildingPlanOptions BuildingPlanPreset(const std::string& size) {
  BuildingPlanOptions o;
  if (size == "small") {
    o.corridor_scans = 2;
    o.db_width = 480;
    o.db_height = 360;
    o.num_queries = 100;
    o.query_width = 640;
    o.query_height = 480;
  } else if (size == "large") {
    o.corridor_scans = 4;
    o.db_width = 640;
    o.db_height = 480;
    o.num_queries = 400;
    o.query_width = 640;
    o.query_height = 480;
  }
  return o;
}

Building BuildBuilding(const BuildingOptions& options, uint64_t seed) {
  if (options.confuser_floors >= options.floors)
    throw Error("a building needs at least one query floor");
  Building building;
  building.floors = options.floors;
  building.query_floors = options.floors - options.confuser_floors;
  building.floor_height_m = options.floor_height_m;
  Random rng(seed);
  SceneMesh base;
  const float wall_tpm = 48.0f;
  // Shared, weakly textured materials: every floor looks alike (self-similarity).
  using L = BuildingLabel;
  const int wall = Textured(&base, MakePlaster(256, {222, 220, 212}, 0.05f, rng), L::kWall);
  const int accent_wall = Textured(&base, MakePlaster(256, {190, 205, 215}, 0.06f, rng), L::kWall);
  const int carpet = Textured(&base, MakeCarpet(256, rng), L::kFloor);
  const int corridor_floor = Textured(&base, MakePaving(256, wall_tpm, rng), L::kFloor);
  const int ceiling = Textured(&base, MakeCeiling(256, wall_tpm, rng), L::kCeiling);
  const int light = Plain(&base, {1.0f, 1.0f, 0.95f}, L::kLight, true);
  const int window = Plain(&base, {0.85f, 0.92f, 1.0f}, L::kWindow, true);
  const int door = Textured(&base, MakeDoor(48, 104, rng), L::kDoor);
  const int desk[4] = {
      Textured(&base, MakeWood(128, rng), L::kDesk), Plain(&base, {0.15f, 0.2f, 0.35f}, L::kDesk),
      Plain(&base, {0.55f, 0.56f, 0.58f}, L::kDesk), Plain(&base, {0.08f, 0.08f, 0.1f}, L::kDesk)};
  // Every piece of furniture shares these four looks; the label follows the piece.
  int furniture[4][4];
  const BuildingLabel piece_labels[4] = {L::kDesk, L::kChair, L::kShelf, L::kCabinet};
  for (int kind = 0; kind < 4; ++kind)
    for (int k = 0; k < 4; ++k)
      furniture[kind][k] = kind == 0 ? desk[k] : Relabelled(&base, desk[k], piece_labels[kind]);
  const double D = options.room_depth_m, C = options.corridor_m / 2;
  SceneMesh database = base, query = base;
  nlohmann::json floors_json = nlohmann::json::array();
  Random belongings(DeriveSeed(seed, 101));

  for (int f = 0; f < options.floors; ++f) {
    const double z0 = f * options.floor_height_m, z1 = z0 + options.ceiling_m;
    // Room widths along the corridor, the same on both sides.
    std::vector<double> xs = {0.0};
    for (int r = 0; r < options.rooms_per_side; ++r)
      xs.push_back(xs.back() + rng.Uniform(options.min_room_m, options.max_room_m));
    const double L = xs.back();
    // Corridor floor, ceiling and its lights.
    base.AddQuad({0, -C, z0}, {L, 0, 0}, {0, 2 * C, 0}, corridor_floor, wall_tpm);
    base.AddQuad({0, -C, z1}, {L, 0, 0}, {0, 2 * C, 0}, ceiling, wall_tpm);
    for (double x = 1.5; x < L - 1; x += 3.0)
      base.AddQuad({x, -0.3, z1 - 0.01}, {1.2, 0, 0}, {0, 0.6, 0}, light, 1.0f);
    // Corridor end walls.
    Wall(&base, {0, -C}, {0, C}, z0, z1, accent_wall, wall_tpm);
    Wall(&base, {L, C}, {L, -C}, z0, z1, accent_wall, wall_tpm);
    building.rooms.push_back({f, {0.3, -C + 0.3}, {L - 0.3, C - 0.3}});
    for (int side = 0; side < 2; ++side) {
      const double sign = side == 0 ? -1.0 : 1.0;
      const double y_wall = sign * C, y_out = sign * (C + D);
      for (int r = 0; r < options.rooms_per_side; ++r) {
        const double xa = xs[r], xb = xs[r + 1];
        const double door_x = rng.Uniform(xa + 0.4, xb - 1.4);
        // Corridor wall with a door opening, and the open door leaf inside the room.
        Wall(&base, {xa, y_wall}, {door_x, y_wall}, z0, z1, wall, wall_tpm);
        Wall(&base, {door_x + 1.0, y_wall}, {xb, y_wall}, z0, z1, wall, wall_tpm);
        Wall(&base, {door_x, y_wall}, {door_x + 1.0, y_wall}, z0 + 2.1, z1, wall, wall_tpm);
        base.AddQuad({door_x, y_wall, z0 + 2.05}, {0, sign * 0.95, 0}, {0, 0, -2.05}, door, 48.0f);
        // Outer wall with windows (bright panes), divider wall, floor, ceiling, light panels.
        Wall(&base, {xa, y_out}, {xb, y_out}, z0, z1, wall, wall_tpm);
        for (double wx = xa + 0.8; wx + 1.2 < xb - 0.3; wx += 2.0) {
          base.AddQuad({wx, y_out - sign * 0.01, z0 + 2.3}, {1.2, 0, 0}, {0, 0, -1.4}, window,
                       1.0f);
        }
        Wall(&base, {xb, y_wall}, {xb, y_out}, z0, z1, wall, wall_tpm);
        if (r == 0) Wall(&base, {xa, y_wall}, {xa, y_out}, z0, z1, accent_wall, wall_tpm);
        base.AddQuad({xa, std::min(y_wall, y_out), z0}, {xb - xa, 0, 0}, {0, D, 0}, carpet,
                     wall_tpm);
        base.AddQuad({xa, std::min(y_wall, y_out), z1}, {xb - xa, 0, 0}, {0, D, 0}, ceiling,
                     wall_tpm);
        base.AddQuad({(xa + xb) / 2 - 0.6, (y_wall + y_out) / 2 - 0.3, z1 - 0.01}, {1.2, 0, 0},
                     {0, 0.6, 0}, light, 1.0f);
        building.rooms.push_back({f,
                                  {xa + 0.4, std::min(y_wall, y_out) + 0.4},
                                  {xb - 0.4, std::max(y_wall, y_out) - 0.4}});

        // Furniture: desks with chairs along the outer wall, a shelf and a cabinet; some moved
        // at query time.
        std::vector<Piece> pieces;
        const double y_desk = y_out - sign * 0.8;
        for (double x = xa + 1.2; x < xb - 1.0; x += 1.9) {
          pieces.push_back({Piece::kDesk, {x, y_desk}, side == 0 ? 0.0 : M_PI});
          pieces.push_back({Piece::kChair, {x, y_desk + sign * -0.75}, side == 0 ? 0.0 : M_PI});
        }
        pieces.push_back({Piece::kShelf, {xb - 0.35, (y_wall + y_out) / 2}, M_PI / 2});
        if (rng.Bernoulli(0.5))
          pieces.push_back({Piece::kCabinet, {xa + 0.45, y_wall + sign * 0.9}, -M_PI / 2});
        for (const Piece& p : pieces) {
          AddPiece(&database, p, z0, furniture[p.kind]);
          Piece moved = p;
          if (rng.Bernoulli(options.moved_fraction)) {
            moved.position += Vector2d(rng.Uniform(-0.5, 0.5), rng.Uniform(-0.4, 0.4));
            moved.angle += rng.Uniform(-0.6, 0.6);
          }
          AddPiece(&query, moved, z0, furniture[moved.kind]);
        }
        // Posters on the divider or corridor wall, unique pictures; some replaced or removed.
        const int posters = rng.Int(1, 2);
        for (int k = 0; k < posters; ++k) {
          const double pw = rng.Uniform(0.5, 0.9), ph = pw * rng.Uniform(1.1, 1.5);
          const double px = rng.Uniform(xa + 0.3, std::max(xa + 0.4, door_x - pw - 0.1));
          const Vector3d origin(px, y_wall + sign * 0.01, z0 + 1.2 + ph);
          const float tpm = 160.0f;
          const cv::Mat picture =
              MakePoster(static_cast<int>(pw * tpm), static_cast<int>(ph * tpm), rng);
          Material m;
          m.texture = database.AddTexture(picture);
          m.label = static_cast<int>(L::kPoster);
          const int db_material = database.AddMaterial(m);
          const Vector3d u = side == 0 ? Vector3d(pw, 0, 0) : Vector3d(pw, 0, 0);
          database.AddQuad(origin, u, {0, 0, -ph}, db_material, tpm);
          const double change = rng.Uniform();
          if (change > options.poster_change_fraction) {
            Material qm;
            qm.texture = query.AddTexture(picture);
            qm.label = static_cast<int>(L::kPoster);
            query.AddQuad(origin, u, {0, 0, -ph}, query.AddMaterial(qm), tpm);
          } else if (change > options.poster_change_fraction / 2) {
            Material qm;
            qm.texture = query.AddTexture(
                MakePoster(static_cast<int>(pw * tpm), static_cast<int>(ph * tpm), rng));
            qm.label = static_cast<int>(L::kPoster);
            query.AddQuad(origin, u, {0, 0, -ph}, query.AddMaterial(qm), tpm);
          }
        }
        if (options.belongings)
          AddBelongings({xb, y_wall, y_out, sign, door_x, z0, side}, belongings, &database, &query);
      }
    }
    floors_json.push_back(
        {{"floor", f}, {"length_m", L}, {"confuser", f >= building.query_floors}});
  }
  building.database_mesh = database;
  building.database_mesh.Append(base);
  building.query_mesh = query;
  building.query_mesh.Append(base);
  building.summary = {{"floors", options.floors},
                      {"query_floors", building.query_floors},
                      {"rooms_per_floor", 2 * options.rooms_per_side},
                      {"floor_plan", floors_json}};
  return building;
}

std::vector<View> PlanBuilding(const Building& building, const BuildingPlanOptions& options,
                               uint64_t seed) {
  std::vector<View> views;
  Random rng(seed);
  const double focal = 0.5 * options.db_width / std::tan(0.5 * options.fov_deg * M_PI / 180);
  const Camera scan_camera =
      Camera::Create(CameraModelId::kSimplePinhole, options.db_width, options.db_height,
                     {focal, options.db_width / 2.0, options.db_height / 2.0});
  Lighting indoor;
  indoor.sun_direction = Vector3d(0.3, 0.2, 1.0).normalized();
  indoor.ambient = 0.6f;
  indoor.diffuse = 0.4f;
  std::vector<Vector3d> scans;
  uint32_t timestamp = 0;
  for (const Room& room : building.rooms) {
    const double z = room.floor * building.floor_height_m + options.scanner_height_m;
    std::vector<Vector2d> positions;
    const bool corridor = room.max.y() - room.min.y() < 3.0;
    if (corridor) {
      for (int k = 0; k < options.corridor_scans; ++k) {
        const double t = (k + 0.5) / options.corridor_scans;
        positions.push_back({room.min.x() + t * (room.max.x() - room.min.x()),
                             0.5 * (room.min.y() + room.max.y())});
      }
    } else {
      positions.push_back({rng.Uniform(room.min.x() + 0.6, room.max.x() - 0.6),
                           rng.Uniform(room.min.y() + 0.8, room.max.y() - 0.8)});
    }
    for (const Vector2d& p : positions) {
      const int scan = static_cast<int>(scans.size());
      scans.push_back({p.x(), p.y(), z});
      for (double pitch : options.pitches_deg) {
        for (double yaw = 0; yaw < 360 - 1e-6; yaw += options.yaw_step_deg) {
          View v;
          char name[96];
          std::snprintf(name, sizeof(name), "db/floor%d/scan%03d_y%03d_p%+03d", room.floor, scan,
                        static_cast<int>(std::lround(yaw)), static_cast<int>(std::lround(pitch)));
          v.name = std::string(name) + ".jpg";
          v.depth_name = std::string(name) + ".depth.png";
          v.depth = true;
          v.group = "scan" + std::to_string(scan);
          v.timestamp = timestamp++;
          v.sensor = "scanner";
          v.camera = scan_camera;
          v.cam_from_world = CamFromWorldFromCenter(CamFromWorldRotation(yaw, pitch), scans.back());
          v.lighting = indoor;
          v.photometric.noise_sigma = 1.0f;
          v.seed = DeriveSeed(seed, v.timestamp);
          views.push_back(v);
        }
      }
    }
  }
  // Queries: phone photos on the query floors, away from the scan positions.
  const RayCaster caster(building.query_mesh);
  int attempts = 0;
  for (int q = 0; q < options.num_queries && attempts < 500 * options.num_queries; ++attempts) {
    const Room& room = building.rooms[rng.Int(static_cast<int>(building.rooms.size()))];
    if (room.floor >= building.query_floors) continue;
    const Vector3d c(rng.Uniform(room.min.x(), room.max.x()),
                     rng.Uniform(room.min.y(), room.max.y()),
                     room.floor * building.floor_height_m + rng.Uniform(1.3, 1.7));
    bool near_scan = false;
    for (const Vector3d& s : scans) near_scan |= (s - c).norm() < options.min_query_scan_distance_m;
    if (near_scan) continue;
    const int w = options.query_width, h = options.query_height;
    const double qf = 0.5 * w / std::tan(0.5 * rng.Uniform(50, 65) * M_PI / 180);
    const Camera camera = Camera::Create(CameraModelId::kSimpleRadial, w, h,
                                         {qf, w / 2.0, h / 2.0, rng.Uniform(-0.03, 0.01)});
    const Rigid3d pose = CamFromWorldFromCenter(
        CamFromWorldRotation(rng.Uniform(0, 360), rng.Uniform(-10, 15), rng.Normal(0, 2)), c);
    // Not facing a wall at arm's length.
    const Eigen::Matrix3d world_from_cam = pose.rotation.toRotationMatrix().transpose();
    double mean_range = 0;
    int hits = 0;
    for (int j = 0; j < 3; ++j) {
      for (int i = 0; i < 3; ++i) {
        const Vector3d ray =
            world_from_cam * camera.Unproject({(i + 0.5) / 3 * w, (j + 0.5) / 3 * h}).normalized();
        const RayCaster::Hit hit = caster.Cast(c, ray);
        if (hit.triangle >= 0) {
          mean_range += hit.distance;
          ++hits;
        }
      }
    }
    if (hits < 9 || mean_range / hits < 2.0) continue;
    Lighting lighting = indoor;
    lighting.ambient = static_cast<float>(rng.Uniform(0.4, 0.7));
    lighting.sun_direction = Vector3d(rng.Uniform(-1, 1), rng.Uniform(-1, 1), 1.0).normalized();
    AppearanceRanges ranges;
    ranges.exposure_min = 0.7;
    ranges.exposure_max = 1.25;
    ranges.white_balance = ranges.warmth = 0.15;
    ranges.noise_min = 1.5;
    ranges.noise_max = 3.5;
    ranges.blur_max = 0.8;
    ranges.vignetting_min = 0.05;
    ranges.vignetting_max = 0.3;
    views.push_back(MakeQueryView(q, camera, pose, lighting, ranges, rng, seed));
    views.back().maps = true;  // exact normals and labels (DenseNV/DensePNV, +S)
    ++q;
  }
  return views;
}

}  // namespace vloc::synth
