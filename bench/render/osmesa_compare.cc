// Renderer choice benchmark (issue: "write the rasterizer yourself or use Mesa's software
// OpenGL — measure both speed and image quality"). Renders the same views of the synthetic
// city with vloc's rasterizer and with Mesa's OSMesa (legacy OpenGL, trilinear mip-mapping),
// each at 1 and 3x3 samples per pixel, and compares them with a 7x7-supersampled vloc
// reference: PSNR over surface pixels (sky excluded), and milliseconds per image on one
// thread. Build: optional target `bench_render_osmesa` (needs libosmesa6-dev).
//
//   build/bench/render/bench_render_osmesa [num_views]
#include <GL/osmesa.h>
#include <GL/gl.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "common/image/image_io.h"
#include "common/render/photometric.h"
#include "stages/synth/synth.h"

using namespace vloc;

namespace {

double Seconds(std::chrono::steady_clock::time_point a) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count();
}

// Renders with OSMesa at `s` x the camera's size and box-filters down. Returns linear RGB.
class OsMesaRenderer {
 public:
  OsMesaRenderer(const SceneMesh& scene, int max_width, int max_height)
      : scene_(scene), stride_(max_width) {
    context_ = OSMesaCreateContextExt(OSMESA_RGBA, 24, 0, 0, nullptr);
    buffer_.resize(static_cast<size_t>(max_width) * max_height * 4);
    OSMesaMakeCurrent(context_, buffer_.data(), GL_FLOAT, max_width, max_height);
    glEnable(GL_DEPTH_TEST);
    glEnable(GL_TEXTURE_2D);
    for (const auto& texture : scene.textures()) {
      GLuint id;
      glGenTextures(1, &id);
      glBindTexture(GL_TEXTURE_2D, id);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR_MIPMAP_LINEAR);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_REPEAT);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_REPEAT);
      // The same box-filtered pyramid vloc uses, uploaded level by level.
      for (int l = 0; l < texture->num_levels(); ++l) {
        const cv::Mat& level = texture->level(l);
        glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
        glTexImage2D(GL_TEXTURE_2D, l, GL_RGB8, level.cols, level.rows, 0, GL_RGB, GL_UNSIGNED_BYTE,
                     level.data);
      }
      ids_.push_back(id);
    }
  }
  ~OsMesaRenderer() { OSMesaDestroyContext(context_); }

  cv::Mat Render(const Camera& camera, const Rigid3d& cam_from_world, const Lighting& lighting,
                 int s) {
    const int w = camera.width * s, h = camera.height * s;
    glViewport(0, 0, w, h);
    glClearColor(0, 0, 0, 1);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    // Projection from the intrinsics (COLMAP pixels, y down -> GL y up).
    const double n = 0.05, f = 2000;
    const double fx = camera.FocalX() * s, fy = camera.FocalY() * s, cx = camera.PrincipalX() * s,
                 cy = camera.PrincipalY() * s;
    glMatrixMode(GL_PROJECTION);
    glLoadIdentity();
    glFrustum(-cx / fx * n, (w - cx) / fx * n, -(h - cy) / fy * n, cy / fy * n, n, f);
    // View: camera frame x right, y down, z forward -> GL x right, y up, z backward.
    Eigen::Matrix4d view = Eigen::Matrix4d::Identity();
    view.topRows<3>() = cam_from_world.ToMatrix();
    view.row(1) *= -1;
    view.row(2) *= -1;
    glMatrixMode(GL_MODELVIEW);
    glLoadMatrixd(view.data());  // column-major, as Eigen stores it
    const Eigen::Vector3d centre = CameraCenter(cam_from_world);
    for (size_t i = 0; i < scene_.triangles().size(); ++i) {
      const Triangle& tri = scene_.triangles()[i];
      const Material& m = scene_.materials()[tri.material];
      const Texture* texture = scene_.TextureOf(m);
      const Eigen::Vector3d normal = (tri.v[1] - tri.v[0]).cross(tri.v[2] - tri.v[0]).normalized();
      const Eigen::Vector3f shade =
          m.unlit ? Eigen::Vector3f::Ones()
                  : ShadeFactor(lighting, normal, (tri.v[0] - centre).normalized());
      const Eigen::Vector3f colour = m.color.cwiseProduct(shade);
      if (texture != nullptr) {
        glEnable(GL_TEXTURE_2D);
        glBindTexture(GL_TEXTURE_2D, ids_[m.texture]);
      } else {
        glDisable(GL_TEXTURE_2D);
      }
      glBegin(GL_TRIANGLES);
      glColor3f(colour.x(), colour.y(), colour.z());
      for (int k = 0; k < 3; ++k) {
        if (texture != nullptr) {
          // vloc texel coordinates (texel centres at +0.5) -> GL normalized coordinates.
          glTexCoord2f(tri.uv[k].x() / texture->width(), tri.uv[k].y() / texture->height());
        }
        glVertex3d(tri.v[k].x(), tri.v[k].y(), tri.v[k].z());
      }
      glEnd();
    }
    glFinish();
    cv::Mat big(h, w, CV_32FC3);
    for (int y = 0; y < h; ++y) {
      const float* src =
          buffer_.data() + static_cast<size_t>(h - 1 - y) * stride_ * 4;  // GL rows bottom-up
      for (int x = 0; x < w; ++x)
        big.at<cv::Vec3f>(y, x) = cv::Vec3f(src[4 * x], src[4 * x + 1], src[4 * x + 2]);
    }
    cv::Mat out;
    cv::resize(big, out, cv::Size(camera.width, camera.height), 0, 0, cv::INTER_AREA);
    return out;
  }

 private:
  const SceneMesh& scene_;
  int stride_;
  OSMesaContext context_;
  std::vector<float> buffer_;
  std::vector<GLuint> ids_;
};

double Psnr(const cv::Mat& a, const cv::Mat& reference, const cv::Mat& mask) {
  double se = 0;
  int n = 0;
  for (int y = 0; y < a.rows; ++y) {
    for (int x = 0; x < a.cols; ++x) {
      if (mask.at<float>(y, x) <= 0) continue;
      for (int c = 0; c < 3; ++c) {
        const double d = std::min(1.0f, a.at<cv::Vec3f>(y, x)[c]) -
                         std::min(1.0f, reference.at<cv::Vec3f>(y, x)[c]);
        se += d * d;
        ++n;
      }
    }
  }
  return 10 * std::log10(1.0 / (se / n));
}

}  // namespace

int main(int argc, char** argv) {
  const int num_views = argc > 1 ? std::atoi(argv[1]) : 12;
  const synth::GeneratedScene scene = synth::GenerateScene("city", "small", 1);
  std::vector<const synth::View*> views;
  for (size_t i = 0; i < scene.views.size() && static_cast<int>(views.size()) < num_views;
       i += 97) {
    views.push_back(&scene.views[i]);
  }
  const int max_w = 640 * 3, max_h = 480 * 3;
  OsMesaRenderer gl(scene.database_mesh, max_w, max_h);
  struct Stat {
    double seconds = 0, psnr = 0;
  };
  std::map<std::string, Stat> stats;
  for (const synth::View* v : views) {
    RenderOptions reference_options;
    reference_options.supersample = 7;
    reference_options.lighting = v->lighting;
    const RenderResult reference =
        RenderPerspective(scene.database_mesh, v->camera, v->cam_from_world, reference_options);
    for (int s : {1, 3}) {
      RenderOptions options = reference_options;
      options.supersample = s;
      auto t0 = std::chrono::steady_clock::now();
      const RenderResult ours =
          RenderPerspective(scene.database_mesh, v->camera, v->cam_from_world, options);
      stats["vloc " + std::to_string(s) + "x" + std::to_string(s)].seconds += Seconds(t0);
      stats["vloc " + std::to_string(s) + "x" + std::to_string(s)].psnr +=
          Psnr(ours.rgb, reference.rgb, reference.depth);
      t0 = std::chrono::steady_clock::now();
      const cv::Mat theirs = gl.Render(v->camera, v->cam_from_world, v->lighting, s);
      stats["osmesa " + std::to_string(s) + "x" + std::to_string(s)].seconds += Seconds(t0);
      stats["osmesa " + std::to_string(s) + "x" + std::to_string(s)].psnr +=
          Psnr(theirs, reference.rgb, reference.depth);
      if (v == views.front() && s == 3) {
        PhotometricOptions p;
        cv::Mat pair;
        cv::hconcat(ToPhotograph(ours.rgb, p, 0), ToPhotograph(theirs, p, 0), pair);
        WriteImage("render_compare.png", pair);
      }
    }
  }
  std::printf(
      "renderer        ms/image  PSNR(dB) vs vloc 7x7   (%zu views of the small city, 640x480, 1 "
      "thread)\n",
      views.size());
  for (const auto& [name, stat] : stats) {
    std::printf("%-14s %9.1f  %8.2f\n", name.c_str(), 1000 * stat.seconds / views.size(),
                stat.psnr / views.size());
  }
  return 0;
}
