#include "stages/synth/special.h"

#include <cmath>
#include <cstdio>
#include <fstream>

#include "common/camera/camera.h"
#include "common/image/image_io.h"
#include "common/io/kapture.h"
#include "common/io/text_artifacts.h"
#include "common/render/photometric.h"
#include "common/render/raycaster.h"
#include "common/util/atomic_file.h"
#include "common/util/progress.h"
#include "common/util/random.h"
#include "common/util/text.h"
#include "stages/synth/city.h"
#include "stages/synth/textures.h"
#include "stages/synth/views.h"

namespace vloc::synth {
namespace {

namespace fs = std::filesystem;

// Pixel shift between the COLMAP convention (pixel centre at +0.5) and OpenCV's.
Eigen::Matrix3d ShiftToOpenCv() {
  Eigen::Matrix3d s = Eigen::Matrix3d::Identity();
  s(0, 2) = s(1, 2) = -0.5;
  return s;
}

}  // namespace

Eigen::Matrix3d PlaneHomography(const Eigen::Matrix3d& K_a, const Eigen::Matrix3d& R_a,
                                const Eigen::Vector3d& t_a, const Eigen::Matrix3d& K_b,
                                const Eigen::Matrix3d& R_b, const Eigen::Vector3d& t_b,
                                const Eigen::Vector3d& n, double d) {
  // X_b = R X_a + t with R = R_b R_a^T, t = t_b - R t_a. The plane in frame a: n_a^T X_a = d_a.
  const Eigen::Matrix3d R = R_b * R_a.transpose();
  const Eigen::Vector3d t = t_b - R * t_a;
  const Eigen::Vector3d n_a = R_a * n;
  const double d_a = d + n_a.dot(t_a);
  const Eigen::Matrix3d H = K_b * (R + t * n_a.transpose() / d_a) * K_a.inverse();
  // In COLMAP pixels; convert both sides to OpenCV pixels.
  const Eigen::Matrix3d shift = ShiftToOpenCv();
  const Eigen::Matrix3d out = shift * H * shift.inverse();
  return out / out(2, 2);
}

nlohmann::json WritePanoramas(const fs::path& root, const std::string& size, uint64_t seed,
                              int num_pairs_asked, int width_asked) {
  const int width = width_asked > 0   ? width_asked
                    : size == "tiny"  ? 512
                    : size == "small" ? 1024
                                      : 2048;
  const int num_pairs = num_pairs_asked > 0 ? num_pairs_asked
                        : size == "tiny"    ? 6
                        : size == "small"   ? 20
                                            : 50;
  CityOptions city_options;
  const City city = BuildCity(city_options, DeriveSeed(seed, 1));
  SceneMesh mesh = city.static_mesh;
  mesh.Append(city.database_extras);
  const RayCaster caster(mesh);
  Random rng(DeriveSeed(seed, 3));
  Kapture kapture;
  KaptureSensor sensor{"pano",
                       "spherical",
                       "camera",
                       {"EQUIRECTANGULAR", std::to_string(width), std::to_string(width / 2)},
                       std::nullopt};
  kapture.sensors["pano"] = sensor;
  std::vector<RetrievalPair> pairs;
  Progress progress("panoramas", 2 * num_pairs);
  RenderOptions options;
  for (int p = 0; p < num_pairs; ++p) {
    const StreetLine& street = city.streets[rng.Int(static_cast<int>(city.streets.size()))];
    const Eigen::Vector2d dir = (street.b - street.a).normalized();
    const double length = (street.b - street.a).norm();
    const double t0 = rng.Uniform(5, length - 15), baseline = rng.Uniform(2, 10);
    std::string names[2];
    for (int k = 0; k < 2; ++k) {
      const Eigen::Vector2d pos = street.a + dir * (t0 + k * baseline) +
                                  Eigen::Vector2d(-dir.y(), dir.x()) * rng.Uniform(-2, 2);
      const Rigid3d pose = CamFromWorldFromCenter(
          CamFromWorldRotation(rng.Uniform(0, 360), rng.Uniform(-10, 10), rng.Uniform(-5, 5)),
          {pos.x(), pos.y(), 2.5});
      char name[64];
      std::snprintf(name, sizeof(name), "pano/pair%02d_%c.jpg", p, k == 0 ? 'a' : 'b');
      names[k] = name;
      const uint32_t timestamp = static_cast<uint32_t>(2 * p + k);
      kapture.records_camera.push_back({timestamp, "pano", name});
      kapture.trajectories[{timestamp, "pano"}] = pose;
      const RenderResult r = RenderEquirectangular(caster, width, width / 2, pose, options);
      PhotometricOptions photometric;
      photometric.noise_sigma = 1.0f;
      WriteImage(RecordsDataDir(root) / name,
                 ToPhotograph(r.rgb, photometric, DeriveSeed(seed, timestamp)), 92);
      progress.Tick();
    }
    pairs.push_back({names[0], names[1], baseline});
  }
  WriteKapture(root, kapture);
  WritePairs(root / "pairs.txt", pairs);
  return {
      {"panoramas", 2 * num_pairs}, {"pairs", num_pairs}, {"width", width}, {"height", width / 2}};
}

nlohmann::json WriteSlants(const fs::path& root, const std::string& size, uint64_t seed) {
  const int width = size == "tiny" ? 400 : 800, height = width * 3 / 4;
  const int views = size == "tiny" ? 6 : 8;  // 0, 10, ..., deg
  Random rng(DeriveSeed(seed, 4));
  // A graffiti-like wall: a large poster texture on a 2 m x 1.5 m plane at z = 0 (facing -z...
  // the plane's normal is +z; cameras look at it from z > 0 towards -z).
  const float tpm = 640.0f;
  cv::Mat texture = MakePoster(static_cast<int>(2.0 * tpm), static_cast<int>(1.5 * tpm), rng);
  for (int k = 0; k < 3; ++k) {  // more structure: overlay further posters
    const cv::Mat inset =
        MakePoster(static_cast<int>(0.6 * tpm), static_cast<int>(0.45 * tpm), rng);
    inset.copyTo(texture(cv::Rect(rng.Int(texture.cols - inset.cols),
                                  rng.Int(texture.rows - inset.rows), inset.cols, inset.rows)));
  }
  SceneMesh mesh;
  Material m;
  m.texture = mesh.AddTexture(texture);
  m.unlit = true;
  const int material = mesh.AddMaterial(m);
  mesh.AddQuad({-1.0, 0.75, 0}, {2.0, 0, 0}, {0, -1.5, 0}, material, tpm);
  const double focal = 1.1 * width;
  const Camera camera =
      Camera::CreatePinhole(width, height, focal, focal, width / 2.0, height / 2.0);
  const double distance = 2.4;
  Eigen::Matrix3d R1;
  Eigen::Vector3d t1;
  std::ofstream readme;
  for (int k = 0; k < views; ++k) {
    // Camera on a circle around the plane's vertical axis, looking at its centre.
    const double angle = k * 10.0 * M_PI / 180;
    const Eigen::Vector3d centre(distance * std::sin(angle), 0, distance * std::cos(angle));
    const Eigen::Vector3d forward = -centre.normalized();
    const Eigen::Vector3d down(0, -1, 0);  // world y up on the plane: image y down
    const Eigen::Vector3d right = down.cross(forward).normalized();
    Eigen::Matrix3d world_from_cam;
    world_from_cam << right, down, forward;
    const Rigid3d pose =
        CamFromWorldFromCenter(Eigen::Quaterniond(world_from_cam.transpose()), centre);
    RenderOptions options;
    options.lighting.sky_horizon = options.lighting.sky_zenith = {0.5f, 0.5f, 0.5f};
    const RenderResult r = RenderPerspective(mesh, camera, pose, options);
    PhotometricOptions photometric;
    photometric.noise_sigma = 1.0f;
    WriteImage(root / ("img" + std::to_string(k + 1) + ".png"),
               ToPhotograph(r.rgb, photometric, DeriveSeed(seed, k)));
    const Eigen::Matrix3d R = pose.rotation.toRotationMatrix();
    if (k == 0) {
      R1 = R;
      t1 = pose.translation;
      continue;
    }
    const Eigen::Matrix3d K = camera.CalibrationMatrix();
    const Eigen::Matrix3d H = PlaneHomography(K, R1, t1, K, R, pose.translation, {0, 0, 1}, 0.0);
    WriteTextFileAtomic(root / ("H1to" + std::to_string(k + 1) + "p"), [&](std::ostream& out) {
      for (int i = 0; i < 3; ++i) {
        out << FormatDouble(H(i, 0)) << " " << FormatDouble(H(i, 1)) << " " << FormatDouble(H(i, 2))
            << "\n";
      }
    });
  }
  return {
      {"images", views}, {"max_slant_deg", 10 * (views - 1)}, {"width", width}, {"height", height}};
}

}  // namespace vloc::synth
