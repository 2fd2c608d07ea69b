#pragma once
// A textured triangle scene for the software renderer (rasterizer.h, raycaster.h): world
// coordinates in metres (double), per-vertex texture coordinates in texels of the material's
// texture, one material per triangle.

#include <memory>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "common/render/texture.h"

namespace vloc {

struct Material {
  int texture = -1;                // index into SceneMesh::textures(), -1 = plain colour
  Eigen::Vector3f color{1, 1, 1};  // multiplies the texture (or is the colour)
  bool unlit = false;              // emissive: ignores lighting (screens, lamps)
  int label = 0;                   // semantic class id for label maps, 0 = unlabelled
};

struct Triangle {
  Eigen::Vector3d v[3];
  Eigen::Vector2f uv[3];  // texels of the material's texture (wrapping)
  int material = 0;
  // Texels per metre along the surface (for the ray caster's mip selection).
  float texel_density = 1.0f;
};

class SceneMesh {
 public:
  int AddTexture(const cv::Mat& rgb);
  int AddMaterial(const Material& material);

  // A parallelogram origin + a u_axis + b v_axis (a, b in [0, 1]). Texture coordinates:
  // uv = uv_origin + (a |u_axis|, b |v_axis|) * texels_per_metre, so a texture made at that
  // density for the quad's size covers it once, and a small tileable one repeats.
  void AddQuad(const Eigen::Vector3d& origin, const Eigen::Vector3d& u_axis,
               const Eigen::Vector3d& v_axis, int material, float texels_per_metre,
               const Eigen::Vector2f& uv_origin = Eigen::Vector2f::Zero());
  // A box spanned by three edge vectors from a corner; `materials` per face in the order
  // -ex, +ex, -ey, +ey, -ez, +ez (-1 = face omitted).
  void AddParallelepiped(const Eigen::Vector3d& corner, const Eigen::Vector3d& ex,
                         const Eigen::Vector3d& ey, const Eigen::Vector3d& ez,
                         const int materials[6], float texels_per_metre);
  // An axis-aligned box; `materials` per face: -x, +x, -y, +y, -z, +z (-1 = face omitted).
  void AddBox(const Eigen::Vector3d& min, const Eigen::Vector3d& max, const int materials[6],
              float texels_per_metre);
  void AddTriangle(const Triangle& triangle) { triangles_.push_back(triangle); }

  const std::vector<Triangle>& triangles() const { return triangles_; }
  const std::vector<Material>& materials() const { return materials_; }
  const std::vector<std::shared_ptr<Texture>>& textures() const { return textures_; }
  const Texture* TextureOf(const Material& m) const {
    return m.texture >= 0 ? textures_[m.texture].get() : nullptr;
  }
  // Appends another mesh (its textures and materials are re-indexed).
  void Append(const SceneMesh& other);
  size_t TextureBytes() const;

 private:
  std::vector<Triangle> triangles_;
  std::vector<Material> materials_;
  std::vector<std::shared_ptr<Texture>> textures_;
};

}  // namespace vloc
