#include "stages/synth/city.h"

#include <cmath>

#include "common/util/random.h"
#include "stages/synth/textures.h"

namespace vloc::synth {
namespace {

int PlainMaterial(SceneMesh* mesh, const Eigen::Vector3f& colour) {
  Material m;
  m.color = colour;
  return mesh->AddMaterial(m);
}

int TexturedMaterial(SceneMesh* mesh, const cv::Mat& texture) {
  Material m;
  m.texture = mesh->AddTexture(texture);
  return mesh->AddMaterial(m);
}

// A building with its street facade on one edge of a block. `origin` is the facade's
// top-left corner seen from the street, `along` the unit vector to the viewer's right,
// `inward` the unit vector from the street into the block.
void AddBuilding(SceneMesh* mesh, const CityOptions& options, const Eigen::Vector3d& bottom_left,
                 const Eigen::Vector3d& along, const Eigen::Vector3d& inward, double width,
                 double height, Random& rng) {
  const Eigen::Vector3d up(0, 0, 1);
  FacadeSpec spec = RandomFacade(rng, width, height);
  const int front = TexturedMaterial(mesh, MakeFacade(spec, options.facade_texels_per_metre, rng));
  FacadeSpec side_spec = spec;
  side_spec.side = true;
  side_spec.shop = false;
  side_spec.width_m = options.building_depth_m;
  const int side =
      TexturedMaterial(mesh, MakeFacade(side_spec, options.side_texels_per_metre, rng));
  const Eigen::Vector3d top_left = bottom_left + height * up;
  const double d = options.building_depth_m;
  mesh->AddQuad(top_left, width * along, -height * up, front, options.facade_texels_per_metre);
  // Left side (seen from the street: its face points away from the facade's right).
  mesh->AddQuad(top_left + d * inward, -d * inward, -height * up, side,
                options.side_texels_per_metre);
  // Right side.
  mesh->AddQuad(top_left + width * along, d * inward, -height * up, side,
                options.side_texels_per_metre);
  // Back (courtyard) and roof: plain.
  const int back = PlainMaterial(mesh, {0.6f, 0.58f, 0.55f});
  mesh->AddQuad(top_left + d * inward + width * along, -width * along, -height * up, back, 1.0f);
  const int roof = PlainMaterial(mesh, {0.35f, 0.33f, 0.32f});
  mesh->AddQuad(top_left, width * along, d * inward, roof, 1.0f);
}

void AddCar(SceneMesh* mesh, const Eigen::Vector2d& centre, const Eigen::Vector2d& direction,
            Random& rng) {
  static const Eigen::Vector3f kColours[] = {{0.8f, 0.1f, 0.1f},  {0.1f, 0.2f, 0.6f},
                                             {0.9f, 0.9f, 0.9f},  {0.1f, 0.1f, 0.1f},
                                             {0.5f, 0.5f, 0.55f}, {0.2f, 0.5f, 0.3f}};
  const int body =
      PlainMaterial(mesh, kColours[rng.Int(6)] * static_cast<float>(rng.Uniform(0.8, 1.1)));
  const int glass = PlainMaterial(mesh, {0.12f, 0.14f, 0.18f});
  const Eigen::Vector3d f(direction.x(), direction.y(), 0), s(-direction.y(), direction.x(), 0),
      up(0, 0, 1);
  const Eigen::Vector3d c(centre.x(), centre.y(), 0);
  auto box = [&](double length, double width, double z0, double z1, int material) {
    const int faces[6] = {material, material, material, material, -1, material};
    mesh->AddParallelepiped(c - 0.5 * length * f - 0.5 * width * s + z0 * up, length * f, width * s,
                            (z1 - z0) * up, faces, 1.0f);
  };

  const double length = rng.Uniform(3.8, 4.8);
  box(length, 1.8, 0.3, 1.05, body);
  box(length * 0.5, 1.6, 1.05, 1.55, glass);
}

void AddPerson(SceneMesh* mesh, const Eigen::Vector2d& p, Random& rng) {
  const int clothes = PlainMaterial(
      mesh, {static_cast<float>(rng.Uniform(0.1, 0.9)), static_cast<float>(rng.Uniform(0.1, 0.9)),
             static_cast<float>(rng.Uniform(0.1, 0.9))});
  const int skin = PlainMaterial(mesh, {0.85f, 0.65f, 0.5f});
  const int body[6] = {clothes, clothes, clothes, clothes, clothes, clothes};
  const int head[6] = {skin, skin, skin, skin, skin, skin};
  const double h = rng.Uniform(1.55, 1.85);
  mesh->AddBox({p.x() - 0.22, p.y() - 0.15, 0.12}, {p.x() + 0.22, p.y() + 0.15, 0.12 + h - 0.25},
               body, 1.0f);
  mesh->AddBox({p.x() - 0.1, p.y() - 0.1, 0.12 + h - 0.25}, {p.x() + 0.1, p.y() + 0.1, 0.12 + h},
               head, 1.0f);
}

}  // namespace

City BuildCity(const CityOptions& options, uint64_t seed) {
  City city;
  Random rng(seed);
  SceneMesh& mesh = city.static_mesh;
  const double B = options.block_m, S = options.street_m, W = options.sidewalk_m;
  const double pitch = B + S;
  const double length_x = options.blocks_x * pitch + S, length_y = options.blocks_y * pitch + S;
  city.min_corner = {-20.0, -20.0};
  city.max_corner = {length_x + 20.0, length_y + 20.0};
  city.street_m = S, city.sidewalk_m = W;

  const int asphalt = TexturedMaterial(&mesh, MakeAsphalt(options.asphalt_texture_px, rng));
  const int paving = TexturedMaterial(&mesh, MakePaving(options.paving_texture_px, 32.0f, rng));
  const int marking = PlainMaterial(&mesh, {0.92f, 0.92f, 0.88f});
  const int kerb = PlainMaterial(&mesh, {0.55f, 0.55f, 0.52f});
  const int pole = PlainMaterial(&mesh, {0.2f, 0.22f, 0.2f});
  const int lamp = [&] {
    Material m;
    m.color = {1.0f, 0.95f, 0.8f};
    m.unlit = true;
    return mesh.AddMaterial(m);
  }();
  const int courtyard = PlainMaterial(&mesh, {0.4f, 0.42f, 0.35f});
  const Eigen::Vector3d up(0, 0, 1);

  // Ground: one large road surface (asphalt tiles 8 m), lane markings on street centre lines.
  mesh.AddQuad({city.min_corner.x(), city.min_corner.y(), 0},
               {city.max_corner.x() - city.min_corner.x(), 0, 0},
               {0, city.max_corner.y() - city.min_corner.y(), 0}, asphalt, 32.0f);
  for (int i = 0; i <= options.blocks_x; ++i) {
    const double x = i * pitch + S / 2;
    city.streets.push_back({{x, 0.0}, {x, length_y}});
    for (double y = 1.0; y + 3 < length_y; y += 6.0) {
      mesh.AddQuad({x - 0.08, y, 0.01}, {0.16, 0, 0}, {0, 3.0, 0}, marking, 1.0f);
    }
  }
  for (int j = 0; j <= options.blocks_y; ++j) {
    const double y = j * pitch + S / 2;
    city.streets.push_back({{0.0, y}, {length_x, y}});
    for (double x = 1.0; x + 3 < length_x; x += 6.0) {
      mesh.AddQuad({x, y - 0.08, 0.011}, {3.0, 0, 0}, {0, 0.16, 0}, marking, 1.0f);
    }
  }

  // Blocks: sidewalk ring, buildings along the four edges, courtyard.
  for (int bi = 0; bi < options.blocks_x; ++bi) {
    for (int bj = 0; bj < options.blocks_y; ++bj) {
      const double x0 = bi * pitch + S, x1 = x0 + B, y0 = bj * pitch + S, y1 = y0 + B;
      const double kerb_h = 0.12;
      // Sidewalk slab around the block (between road edge and facades) and kerb faces.
      const double sx0 = x0 - W, sx1 = x1 + W, sy0 = y0 - W, sy1 = y1 + W;
      mesh.AddQuad({sx0, sy0, kerb_h}, {sx1 - sx0, 0, 0}, {0, sy1 - sy0, 0}, paving, 32.0f);
      mesh.AddQuad({sx0, sy0, 0}, {sx1 - sx0, 0, 0}, {0, 0, kerb_h}, kerb, 1.0f);
      mesh.AddQuad({sx0, sy1, 0}, {sx1 - sx0, 0, 0}, {0, 0, kerb_h}, kerb, 1.0f);
      mesh.AddQuad({sx0, sy0, 0}, {0, sy1 - sy0, 0}, {0, 0, kerb_h}, kerb, 1.0f);
      mesh.AddQuad({sx1, sy0, 0}, {0, sy1 - sy0, 0}, {0, 0, kerb_h}, kerb, 1.0f);
      mesh.AddQuad({x0, y0, kerb_h + 0.01}, {B, 0, 0}, {0, B, 0}, courtyard, 1.0f);

      struct Edge {
        Eigen::Vector3d start, along, inward;
        double length;
        Eigen::Vector2d towards_facade;
      };
      const double d = options.building_depth_m;
      // Each edge starts at the facade's left end as seen from its street. The x-edges span
      // the full block; the y-edges fill the gap between them.
      const Edge edges[4] = {
          {{x0, y0, kerb_h}, {1, 0, 0}, {0, 1, 0}, B, {0, 1}},                 // south, faces -y
          {{x1, y1, kerb_h}, {-1, 0, 0}, {0, -1, 0}, B, {0, -1}},              // north, faces +y
          {{x0, y1 - d, kerb_h}, {0, -1, 0}, {1, 0, 0}, B - 2 * d, {1, 0}},    // west, faces -x
          {{x1, y0 + d, kerb_h}, {0, 1, 0}, {-1, 0, 0}, B - 2 * d, {-1, 0}}};  // east, faces +x
      for (const Edge& e : edges) {
        // Sidewalk strip along this edge (for query positions): kerb-side line.
        const Eigen::Vector2d start2(e.start.x(), e.start.y()), along2(e.along.x(), e.along.y());
        const Eigen::Vector2d out = -e.towards_facade;
        const Eigen::Vector2d kerb_start = start2 + out * W,
                              kerb_end = kerb_start + along2 * e.length;
        city.sidewalks.push_back({kerb_start, kerb_end, e.towards_facade, W});
        // Lamp posts on the kerb every ~18 m.
        for (double t = 4.0; t < e.length - 2.0; t += 18.0) {
          const Eigen::Vector2d p = start2 + along2 * t + out * (W - 0.4);
          const int pm[6] = {pole, pole, pole, pole, -1, pole};
          mesh.AddBox({p.x() - 0.08, p.y() - 0.08, kerb_h}, {p.x() + 0.08, p.y() + 0.08, 5.0}, pm,
                      1.0f);
          const int lm[6] = {lamp, lamp, lamp, lamp, lamp, pole};
          mesh.AddBox({p.x() - 0.3, p.y() - 0.3, 5.0}, {p.x() + 0.3, p.y() + 0.3, 5.25}, lm, 1.0f);
        }
        if (e.length <= 1.0) continue;
        // Buildings.
        double t = 0;
        while (t < e.length - 1e-6) {
          double width = rng.Uniform(options.min_width_m, options.max_width_m);
          if (e.length - t - width < options.min_width_m) width = e.length - t;
          const double height = rng.Uniform(options.min_height_m, options.max_height_m);
          AddBuilding(&mesh, options, e.start + t * e.along, e.along, e.inward, width, height, rng);
          ++city.num_buildings;
          t += width;
        }
      }
    }
  }

  // Parked cars along the kerbs (different at database and query time) and pedestrians.
  for (int variant = 0; variant < 2; ++variant) {
    SceneMesh& extras = variant == 0 ? city.database_extras : city.query_extras;
    Random vrng(DeriveSeed(seed, 1000 + variant));
    for (const SidewalkStrip& strip : city.sidewalks) {
      const Eigen::Vector2d dir = (strip.b - strip.a).normalized();
      const double length = (strip.b - strip.a).norm();
      for (double t = 3.0; t < length - 3.0; t += 5.5) {
        if (!vrng.Bernoulli(options.parked_car_fraction)) continue;
        AddCar(&extras, strip.a + dir * t - strip.towards_facade * 1.2, dir, vrng);
      }
      if (variant == 1) {
        for (int k = 0; k < options.pedestrians_per_block_edge; ++k) {
          const Eigen::Vector2d p = strip.a + dir * vrng.Uniform(0, length) +
                                    strip.towards_facade * vrng.Uniform(0.4, strip.width_m - 0.4);
          AddPerson(&extras, p, vrng);
        }
      }
    }
  }
  return city;
}

}  // namespace vloc::synth
