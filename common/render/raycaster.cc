#include "common/render/raycaster.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/camera/equirectangular.h"
#include "common/util/error.h"

namespace vloc {
namespace {

constexpr int kLeafSize = 4;

bool HitBox(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, const Eigen::Vector3d& origin,
            const Eigen::Vector3d& inv_dir, double t_max) {
  double t0 = 0, t1 = t_max;
  for (int a = 0; a < 3; ++a) {
    double near = (lo[a] - origin[a]) * inv_dir[a];
    double far = (hi[a] - origin[a]) * inv_dir[a];
    if (near > far) std::swap(near, far);
    t0 = std::max(t0, near);
    t1 = std::min(t1, far);
    if (t0 > t1) return false;
  }
  return true;
}

}  // namespace

RayCaster::RayCaster(const SceneMesh& scene) : scene_(scene) {
  const auto& tris = scene.triangles();
  order_.resize(tris.size());
  centroids_.resize(tris.size());
  for (size_t i = 0; i < tris.size(); ++i) {
    order_[i] = static_cast<int>(i);
    centroids_[i] = (tris[i].v[0] + tris[i].v[1] + tris[i].v[2]) / 3.0;
  }
  nodes_.reserve(2 * tris.size() / kLeafSize + 2);
  if (!tris.empty()) Build(0, static_cast<int>(tris.size()));
}

int RayCaster::Build(int first, int count) {
  const auto& tris = scene_.triangles();
  Node node;
  node.lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  node.hi = -node.lo;
  Eigen::Vector3d clo = node.lo, chi = node.hi;
  for (int i = first; i < first + count; ++i) {
    for (const Eigen::Vector3d& v : tris[order_[i]].v) {
      node.lo = node.lo.cwiseMin(v);
      node.hi = node.hi.cwiseMax(v);
    }
    clo = clo.cwiseMin(centroids_[order_[i]]);
    chi = chi.cwiseMax(centroids_[order_[i]]);
  }
  const int index = static_cast<int>(nodes_.size());
  nodes_.push_back(node);
  if (count <= kLeafSize) {
    nodes_[index].first = first;
    nodes_[index].count = count;
    return index;
  }
  int axis = 0;
  (chi - clo).maxCoeff(&axis);
  const int mid = first + count / 2;
  std::nth_element(order_.begin() + first, order_.begin() + mid, order_.begin() + first + count,
                   [&](int a, int b) { return centroids_[a][axis] < centroids_[b][axis]; });
  const int left = Build(first, mid - first);
  const int right = Build(mid, first + count - mid);
  nodes_[index].left = left;
  nodes_[index].right = right;
  return index;
}

RayCaster::Hit RayCaster::Cast(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                               double t_min) const {
  Hit best;
  if (nodes_.empty()) return best;
  double t_best = std::numeric_limits<double>::infinity();
  const Eigen::Vector3d inv_dir(1.0 / dir.x(), 1.0 / dir.y(), 1.0 / dir.z());
  const auto& tris = scene_.triangles();
  int stack[128];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes_[stack[--top]];
    if (!HitBox(node.lo, node.hi, origin, inv_dir, t_best)) continue;
    if (node.left < 0) {
      for (int i = node.first; i < node.first + node.count; ++i) {
        const Triangle& tri = tris[order_[i]];
        // Moller-Trumbore.
        const Eigen::Vector3d e1 = tri.v[1] - tri.v[0], e2 = tri.v[2] - tri.v[0];
        const Eigen::Vector3d p = dir.cross(e2);
        const double det = e1.dot(p);
        if (std::abs(det) < 1e-14) continue;
        const double inv_det = 1.0 / det;
        const Eigen::Vector3d s = origin - tri.v[0];
        const double b1 = s.dot(p) * inv_det;
        if (b1 < 0 || b1 > 1) continue;
        const Eigen::Vector3d q = s.cross(e1);
        const double b2 = dir.dot(q) * inv_det;
        if (b2 < 0 || b1 + b2 > 1) continue;
        const double t = e2.dot(q) * inv_det;
        if (t > t_min && t < t_best) {
          t_best = t;
          best = {order_[i], t, b1, b2};
        }
      }
    } else if (top + 2 <= 128) {
      stack[top++] = node.left;
      stack[top++] = node.right;
    }
  }
  return best;
}

Eigen::Vector3d EquirectangularRay(double x, double y, int width, int height) {
  return EquirectangularCamera{width, height}.Bearing({x, y});
}

Eigen::Vector2d EquirectangularPixel(const Eigen::Vector3d& ray, int width, int height) {
  return EquirectangularCamera{width, height}.Pixel(ray);
}

RenderResult RenderEquirectangular(const RayCaster& caster, int width, int height,
                                   const Rigid3d& cam_from_world, const RenderOptions& options) {
  if (width < 2 || height < 1) throw Error("equirectangular image must be at least 2x1");
  const int s = options.supersample;
  if (s < 1 || s > 7 || s % 2 == 0) throw Error("render supersample must be odd, 1..7");
  const SceneMesh& scene = caster.scene();
  const Eigen::Matrix3d world_from_cam = cam_from_world.rotation.toRotationMatrix().transpose();
  const Eigen::Vector3d origin = CameraCenter(cam_from_world);
  const double sample_angle = 2 * M_PI / (width * s);
  RenderResult result;
  result.rgb.create(height, width, CV_32FC3);
  result.depth.create(height, width, CV_32FC1);
  for (int py = 0; py < height; ++py) {
    for (int px = 0; px < width; ++px) {
      Eigen::Vector3f sum = Eigen::Vector3f::Zero();
      float depth = 0.0f;
      for (int j = 0; j < s; ++j) {
        for (int i = 0; i < s; ++i) {
          const double x = px + (i + 0.5) / s, y = py + (j + 0.5) / s;
          const Eigen::Vector3d dir = world_from_cam * EquirectangularRay(x, y, width, height);
          const RayCaster::Hit hit = caster.Cast(origin, dir);
          if (hit.triangle < 0) {
            sum += SkyColor(options.lighting, dir);
            continue;
          }
          if (i == s / 2 && j == s / 2) depth = static_cast<float>(hit.distance);
          const Triangle& tri = scene.triangles()[hit.triangle];
          const Material& material = scene.materials()[tri.material];
          const Eigen::Vector3d normal =
              (tri.v[1] - tri.v[0]).cross(tri.v[2] - tri.v[0]).normalized();
          Eigen::Vector3f colour = material.color;
          if (const Texture* texture = scene.TextureOf(material)) {
            const Eigen::Vector2f uv =
                (1 - hit.b1 - hit.b2) * tri.uv[0] + hit.b1 * tri.uv[1] + hit.b2 * tri.uv[2];
            // Footprint: the sample's angular size at this distance, stretched by the incidence.
            const double cos_incidence = std::max(0.05, std::abs(normal.dot(dir)));
            const double row_scale = std::max(0.05, std::cos(M_PI * (0.5 - y / height)));
            const double footprint = hit.distance * sample_angle / cos_incidence *
                                     tri.texel_density / std::sqrt(row_scale);
            colour =
                colour.cwiseProduct(texture->Sample(uv.x(), uv.y(), static_cast<float>(footprint)));
          }
          if (!material.unlit)
            colour = colour.cwiseProduct(ShadeFactor(options.lighting, normal, dir));
          sum += colour;
        }
      }
      sum /= static_cast<float>(s * s);
      result.rgb.at<cv::Vec3f>(py, px) = cv::Vec3f(sum.x(), sum.y(), sum.z());
      result.depth.at<float>(py, px) = depth;
    }
  }
  return result;
}

}  // namespace vloc
