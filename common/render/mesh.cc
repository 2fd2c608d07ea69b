#include "common/render/mesh.h"

#include <array>

#include "common/util/error.h"

namespace vloc {

int SceneMesh::AddTexture(const cv::Mat& rgb) {
  textures_.push_back(std::make_shared<Texture>(rgb));
  return static_cast<int>(textures_.size()) - 1;
}

int SceneMesh::AddMaterial(const Material& material) {
  if (material.texture >= static_cast<int>(textures_.size()))
    throw Error("material refers to a missing texture");
  materials_.push_back(material);
  return static_cast<int>(materials_.size()) - 1;
}

void SceneMesh::AddQuad(const Eigen::Vector3d& origin, const Eigen::Vector3d& u_axis,
                        const Eigen::Vector3d& v_axis, int material, float texels_per_metre,
                        const Eigen::Vector2f& uv_origin) {
  if (material < 0 || material >= static_cast<int>(materials_.size()))
    throw Error("quad refers to a missing material");
  const float lu = static_cast<float>(u_axis.norm()) * texels_per_metre;
  const float lv = static_cast<float>(v_axis.norm()) * texels_per_metre;
  const Eigen::Vector3d p[4] = {origin, origin + u_axis, origin + u_axis + v_axis, origin + v_axis};
  const Eigen::Vector2f t[4] = {uv_origin, uv_origin + Eigen::Vector2f(lu, 0),
                                uv_origin + Eigen::Vector2f(lu, lv),
                                uv_origin + Eigen::Vector2f(0, lv)};
  for (const auto& idx : {std::array<int, 3>{0, 1, 2}, std::array<int, 3>{0, 2, 3}}) {
    Triangle tri;
    for (int k = 0; k < 3; ++k) {
      tri.v[k] = p[idx[k]];
      tri.uv[k] = t[idx[k]];
    }
    tri.material = material;
    tri.texel_density = texels_per_metre;
    triangles_.push_back(tri);
  }
}

void SceneMesh::AddParallelepiped(const Eigen::Vector3d& o, const Eigen::Vector3d& ex,
                                  const Eigen::Vector3d& ey, const Eigen::Vector3d& ez,
                                  const int materials[6], float texels_per_metre) {
  // Side faces have u horizontal and v along ez.
  if (materials[0] >= 0) AddQuad(o, ey, ez, materials[0], texels_per_metre);
  if (materials[1] >= 0) AddQuad(o + ex, ey, ez, materials[1], texels_per_metre);
  if (materials[2] >= 0) AddQuad(o, ex, ez, materials[2], texels_per_metre);
  if (materials[3] >= 0) AddQuad(o + ey, ex, ez, materials[3], texels_per_metre);
  if (materials[4] >= 0) AddQuad(o, ex, ey, materials[4], texels_per_metre);
  if (materials[5] >= 0) AddQuad(o + ez, ex, ey, materials[5], texels_per_metre);
}

void SceneMesh::AddBox(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, const int materials[6],
                       float texels_per_metre) {
  const Eigen::Vector3d d = hi - lo;
  AddParallelepiped(lo, {d.x(), 0, 0}, {0, d.y(), 0}, {0, 0, d.z()}, materials, texels_per_metre);
}

void SceneMesh::Append(const SceneMesh& other) {
  const int texture_offset = static_cast<int>(textures_.size());
  const int material_offset = static_cast<int>(materials_.size());
  textures_.insert(textures_.end(), other.textures_.begin(), other.textures_.end());
  for (Material m : other.materials_) {
    if (m.texture >= 0) m.texture += texture_offset;
    materials_.push_back(m);
  }
  for (Triangle t : other.triangles_) {
    t.material += material_offset;
    triangles_.push_back(t);
  }
}

size_t SceneMesh::TextureBytes() const {
  size_t bytes = 0;
  for (const auto& t : textures_) {
    for (int i = 0; i < t->num_levels(); ++i) bytes += t->level(i).total() * 3;
  }
  return bytes;
}

}  // namespace vloc
