#include "common/render/rasterizer.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "common/util/error.h"

namespace vloc {
namespace {

struct ClipVertex {
  Eigen::Vector3d p;  // camera frame
  Eigen::Vector2d uv;
};

// Screen-space planes of 1/z, u/z, v/z (affine in sample coordinates x, y) of one triangle.
struct ProjectedTriangle {
  double w[3], u[3], v[3];  // coefficients a, b, c of a*x + b*y + c
  const Material* material;
  const Texture* texture;
  Eigen::Vector3f shade;
};

// Solves the affine plane through three (x, y, value) points.
bool PlaneThrough(const Eigen::Vector2d s[3], const double value[3], double out[3]) {
  const double det =
      (s[1].x() - s[0].x()) * (s[2].y() - s[0].y()) - (s[2].x() - s[0].x()) * (s[1].y() - s[0].y());
  if (std::abs(det) < 1e-12) return false;
  const double d1 = value[1] - value[0], d2 = value[2] - value[0];
  const double a = (d1 * (s[2].y() - s[0].y()) - d2 * (s[1].y() - s[0].y())) / det;
  const double b = (d2 * (s[1].x() - s[0].x()) - d1 * (s[2].x() - s[0].x())) / det;
  out[0] = a;
  out[1] = b;
  out[2] = value[0] - a * s[0].x() - b * s[0].y();
  return true;
}

// Clips a polygon against z >= near (Sutherland-Hodgman, one plane).
int ClipNear(const ClipVertex in[3], double near, ClipVertex out[4]) {
  int n = 0;
  for (int i = 0; i < 3; ++i) {
    const ClipVertex& a = in[i];
    const ClipVertex& b = in[(i + 1) % 3];
    const bool a_in = a.p.z() >= near, b_in = b.p.z() >= near;
    if (a_in) out[n++] = a;
    if (a_in != b_in) {
      // Interpolate from the inside vertex, so the two triangles sharing this edge compute
      // bit-identical intersections (no cracks along clipped shared edges).
      const ClipVertex& inside = a_in ? a : b;
      const ClipVertex& outside = a_in ? b : a;
      const double t = (near - inside.p.z()) / (outside.p.z() - inside.p.z());
      out[n++] = {inside.p + t * (outside.p - inside.p), inside.uv + t * (outside.uv - inside.uv)};
    }
  }
  return n;
}

struct SampleBuffers {
  int width, height;
  std::vector<float> inv_depth;  // 1/z, 0 = empty
  std::vector<int32_t> id;       // index into projected triangles, -1 = empty
};

void RasterizeTriangle(const Eigen::Vector2d s[3], const ProjectedTriangle& tri, int32_t id,
                       SampleBuffers* buf) {
  const double area =
      (s[1].x() - s[0].x()) * (s[2].y() - s[0].y()) - (s[2].x() - s[0].x()) * (s[1].y() - s[0].y());
  if (std::abs(area) < 1e-12) return;
  const double sign = area > 0 ? 1.0 : -1.0;
  const int x0 =
      std::max(0, static_cast<int>(std::floor(std::min({s[0].x(), s[1].x(), s[2].x()}) - 0.5)));
  const int x1 = std::min(
      buf->width - 1, static_cast<int>(std::ceil(std::max({s[0].x(), s[1].x(), s[2].x()}) - 0.5)));
  const int y0 =
      std::max(0, static_cast<int>(std::floor(std::min({s[0].y(), s[1].y(), s[2].y()}) - 0.5)));
  const int y1 = std::min(
      buf->height - 1, static_cast<int>(std::ceil(std::max({s[0].y(), s[1].y(), s[2].y()}) - 0.5)));
  if (x0 > x1 || y0 > y1) return;
  // Edge functions E_i(x, y) = A_i x + B_i y + C_i, positive inside (after the sign flip).
  double A[3], B[3], C[3];
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector2d& a = s[(i + 1) % 3];
    const Eigen::Vector2d& b = s[(i + 2) % 3];
    A[i] = sign * (a.y() - b.y());
    B[i] = sign * (b.x() - a.x());
    C[i] = sign * (a.x() * b.y() - a.y() * b.x());
  }
  for (int y = y0; y <= y1; ++y) {
    const double sy = y + 0.5;
    double sx = x0 + 0.5;
    double e[3];
    for (int i = 0; i < 3; ++i) e[i] = A[i] * sx + B[i] * sy + C[i];
    const double w_row = tri.w[1] * sy + tri.w[2];
    for (int x = x0; x <= x1; ++x, sx += 1.0) {
      if (e[0] >= 0 && e[1] >= 0 && e[2] >= 0) {
        const float w = static_cast<float>(tri.w[0] * sx + w_row);
        const size_t index = static_cast<size_t>(y) * buf->width + x;
        if (w > buf->inv_depth[index]) {
          buf->inv_depth[index] = w;
          buf->id[index] = id;
        }
      }
      for (int i = 0; i < 3; ++i) e[i] += A[i];
    }
  }
}

RenderResult RenderPinhole(const SceneMesh& scene, const Camera& camera,
                           const Rigid3d& cam_from_world, const RenderOptions& options) {
  const int s = options.supersample;
  const double fx = camera.FocalX() * s, fy = camera.FocalY() * s;
  const double cx = camera.PrincipalX() * s, cy = camera.PrincipalY() * s;
  SampleBuffers buf{camera.width * s, camera.height * s, {}, {}};
  buf.inv_depth.assign(static_cast<size_t>(buf.width) * buf.height, 0.0f);
  buf.id.assign(buf.inv_depth.size(), -1);

  const Eigen::Matrix3d R = cam_from_world.rotation.toRotationMatrix();
  const Eigen::Vector3d t = cam_from_world.translation;
  const Eigen::Vector3d centre = CameraCenter(cam_from_world);
  std::vector<ProjectedTriangle> projected;
  projected.reserve(scene.triangles().size() / 4);

  for (const Triangle& tri : scene.triangles()) {
    ClipVertex in[3];
    int behind = 0, left = 0, right = 0, top = 0, bottom = 0;
    for (int k = 0; k < 3; ++k) {
      in[k].p = R * tri.v[k] + t;
      in[k].uv = tri.uv[k].cast<double>();
      const Eigen::Vector3d& p = in[k].p;
      behind += p.z() < options.near;
      // Conservative frustum rejection (x/z outside the image on the same side for all).
      left += p.x() < -cx / fx * p.z() - 1e-9;
      right += p.x() > (buf.width - cx) / fx * p.z() + 1e-9;
      top += p.y() < -cy / fy * p.z() - 1e-9;
      bottom += p.y() > (buf.height - cy) / fy * p.z() + 1e-9;
    }
    if (behind == 3 || left == 3 || right == 3 || top == 3 || bottom == 3) continue;
    ClipVertex clipped[4];
    const int n = ClipNear(in, options.near, clipped);
    if (n < 3) continue;
    Eigen::Vector2d screen[4];
    for (int k = 0; k < n; ++k) {
      screen[k] = {fx * clipped[k].p.x() / clipped[k].p.z() + cx,
                   fy * clipped[k].p.y() / clipped[k].p.z() + cy};
    }
    ProjectedTriangle pt;
    const double inv_z[3] = {1 / clipped[0].p.z(), 1 / clipped[1].p.z(), 1 / clipped[2].p.z()};
    const double uz[3] = {clipped[0].uv.x() * inv_z[0], clipped[1].uv.x() * inv_z[1],
                          clipped[2].uv.x() * inv_z[2]};
    const double vz[3] = {clipped[0].uv.y() * inv_z[0], clipped[1].uv.y() * inv_z[1],
                          clipped[2].uv.y() * inv_z[2]};
    if (!PlaneThrough(screen, inv_z, pt.w) || !PlaneThrough(screen, uz, pt.u) ||
        !PlaneThrough(screen, vz, pt.v)) {
      continue;  // seen edge-on
    }
    const Material& material = scene.materials()[tri.material];
    pt.material = &material;
    pt.texture = scene.TextureOf(material);
    const Eigen::Vector3d normal = (tri.v[1] - tri.v[0]).cross(tri.v[2] - tri.v[0]).normalized();
    pt.shade = material.unlit
                   ? Eigen::Vector3f::Ones()
                   : ShadeFactor(options.lighting, normal, (tri.v[0] - centre).normalized());
    const int32_t id = static_cast<int32_t>(projected.size());
    projected.push_back(pt);
    for (int k = 1; k + 1 < n; ++k) {
      const Eigen::Vector2d fan[3] = {screen[0], screen[k], screen[k + 1]};
      RasterizeTriangle(fan, pt, id, &buf);
    }
  }

  // Deferred shading and the box filter down to pixels.
  RenderResult result;
  result.rgb.create(camera.height, camera.width, CV_32FC3);
  result.depth.create(camera.height, camera.width, CV_32FC1);
  const Eigen::Matrix3d world_from_cam = R.transpose();
  const float inv_samples = 1.0f / (s * s);
  for (int py = 0; py < camera.height; ++py) {
    for (int px = 0; px < camera.width; ++px) {
      Eigen::Vector3f sum = Eigen::Vector3f::Zero();
      for (int j = 0; j < s; ++j) {
        const int y = py * s + j;
        const double sy = y + 0.5;
        for (int i = 0; i < s; ++i) {
          const int x = px * s + i;
          const double sx = x + 0.5;
          const int32_t id = buf.id[static_cast<size_t>(y) * buf.width + x];
          if (id < 0) {
            const Eigen::Vector3d ray((sx - cx) / fx, (sy - cy) / fy, 1.0);
            sum += SkyColor(options.lighting, world_from_cam * ray);
            continue;
          }
          const ProjectedTriangle& pt = projected[id];
          Eigen::Vector3f colour = pt.material->color;
          if (pt.texture != nullptr) {
            const double w = pt.w[0] * sx + pt.w[1] * sy + pt.w[2];
            const double u = (pt.u[0] * sx + pt.u[1] * sy + pt.u[2]) / w;
            const double v = (pt.v[0] * sx + pt.v[1] * sy + pt.v[2]) / w;
            const double dudx = (pt.u[0] - u * pt.w[0]) / w, dudy = (pt.u[1] - u * pt.w[1]) / w;
            const double dvdx = (pt.v[0] - v * pt.w[0]) / w, dvdy = (pt.v[1] - v * pt.w[1]) / w;
            const double footprint =
                std::sqrt(std::max(dudx * dudx + dvdx * dvdx, dudy * dudy + dvdy * dvdy));
            colour = colour.cwiseProduct(pt.texture->Sample(
                static_cast<float>(u), static_cast<float>(v), static_cast<float>(footprint)));
          }
          sum += colour.cwiseProduct(pt.shade);
        }
      }
      sum *= inv_samples;
      result.rgb.at<cv::Vec3f>(py, px) = cv::Vec3f(sum.x(), sum.y(), sum.z());
      const size_t centre_index =
          static_cast<size_t>(py * s + s / 2) * buf.width + (px * s + s / 2);
      const int32_t id = buf.id[centre_index];
      float depth = 0.0f;
      if (id >= 0) {
        const ProjectedTriangle& pt = projected[id];
        const double sx = px * s + s / 2 + 0.5, sy = py * s + s / 2 + 0.5;
        depth = static_cast<float>(1.0 / (pt.w[0] * sx + pt.w[1] * sy + pt.w[2]));
      }
      result.depth.at<float>(py, px) = depth;
    }
  }
  return result;
}

}  // namespace

Eigen::Vector3f SkyColor(const Lighting& lighting, const Eigen::Vector3d& direction) {
  const double elevation = direction.normalized().dot(lighting.up.normalized());
  const float t = static_cast<float>(std::clamp(elevation, 0.0, 1.0));
  const float blend = std::sqrt(t);
  return lighting.sky_horizon + blend * (lighting.sky_zenith - lighting.sky_horizon);
}

Eigen::Vector3f ShadeFactor(const Lighting& lighting, const Eigen::Vector3d& normal,
                            const Eigen::Vector3d& view_dir) {
  Eigen::Vector3d n = normal;
  if (n.dot(view_dir) > 0) n = -n;  // two-sided: the face towards the viewer
  const double lambert = std::max(0.0, n.dot(lighting.sun_direction.normalized()));
  return Eigen::Vector3f::Constant(lighting.ambient) +
         static_cast<float>(lighting.diffuse * lambert) * lighting.sun_color;
}

RenderResult RenderPerspective(const SceneMesh& scene, const Camera& camera,
                               const Rigid3d& cam_from_world, const RenderOptions& options) {
  if (options.supersample < 1 || options.supersample > 7 || options.supersample % 2 == 0) {
    throw Error("render supersample must be odd, 1..7");
  }
  if (!(options.near > 0)) throw Error("render near plane must be positive");
  if (!camera.HasDistortion()) return RenderPinhole(scene, camera, cam_from_world, options);

  // Distorted camera: find where its pixels land in the pinhole image, render that region,
  // then resample through the distortion.
  cv::Mat map_x(camera.height, camera.width, CV_32FC1),
      map_y(camera.height, camera.width, CV_32FC1);
  double min_x = std::numeric_limits<double>::infinity(), min_y = min_x, max_x = -min_x,
         max_y = -min_x;
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      const Eigen::Vector2d q = camera.UndistortPixel({x + 0.5, y + 0.5});
      map_x.at<float>(y, x) = static_cast<float>(q.x());
      map_y.at<float>(y, x) = static_cast<float>(q.y());
      min_x = std::min(min_x, q.x());
      max_x = std::max(max_x, q.x());
      min_y = std::min(min_y, q.y());
      max_y = std::max(max_y, q.y());
    }
  }
  const int ox = static_cast<int>(std::floor(min_x)) - 2,
            oy = static_cast<int>(std::floor(min_y)) - 2;
  const int w = static_cast<int>(std::ceil(max_x)) + 2 - ox,
            h = static_cast<int>(std::ceil(max_y)) + 2 - oy;
  if (w > 4 * camera.width || h > 4 * camera.height)
    throw Error("camera distortion too strong to render");
  const Camera pinhole = Camera::CreatePinhole(w, h, camera.FocalX(), camera.FocalY(),
                                               camera.PrincipalX() - ox, camera.PrincipalY() - oy);
  const RenderResult wide = RenderPinhole(scene, pinhole, cam_from_world, options);
  map_x -= ox + 0.5f;  // to OpenCV's pixel-centre-at-integer convention
  map_y -= oy + 0.5f;
  RenderResult result;
  cv::remap(wide.rgb, result.rgb, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  cv::remap(wide.depth, result.depth, map_x, map_y, cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
  return result;
}

}  // namespace vloc
