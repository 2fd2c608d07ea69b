#include "stages/synth/synth.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <memory>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include <opencv2/imgproc.hpp>

#include "common/image/image_io.h"
#include "common/io/format.h"
#include "common/io/kapture.h"
#include "common/io/provenance.h"
#include "common/io/text_artifacts.h"
#include "common/util/atomic_file.h"
#include "common/util/cli.h"
#include "common/util/error.h"
#include "common/util/logging.h"
#include "common/util/parallel.h"
#include "common/util/progress.h"
#include "common/util/random.h"
#include "common/util/resources.h"
#include "common/util/text.h"
#include "stages/synth/building.h"
#include "stages/synth/city.h"
#include "stages/synth/city_plan.h"
#include "stages/synth/query_maps.h"
#include "stages/synth/special.h"

namespace vloc::synth {
namespace {

namespace fs = std::filesystem;

inline constexpr FormatId kSynthFormat{"synth", 1};
const char kStateDir[] = ".vloc-synth";

bool IsNonEmptyDirectory(const fs::path& path) {
  std::error_code ec;
  return fs::is_directory(path, ec) && fs::directory_iterator(path, ec) != fs::directory_iterator();
}

std::string PartRoot(ViewPart part) { return part == ViewPart::kMapping ? "mapping" : "query"; }

fs::path ImagePath(const fs::path& root, const View& v) {
  return RecordsDataDir(root / PartRoot(v.part)) / v.name;
}
fs::path DepthPath(const fs::path& root, const View& v) {
  return RecordsDataDir(root / PartRoot(v.part)) / v.depth_name;
}
fs::path NormalMapPath(const fs::path& root, const View& v) {
  return RecordMapPath(root / PartRoot(v.part) / "normals", v.name, ".normal.png");
}
fs::path LabelMapPath(const fs::path& root, const View& v) {
  return RecordMapPath(root / PartRoot(v.part) / "labels", v.name, ".label.png");
}
// Everything a view writes besides its image (written first: the image marks it done).
bool ViewExtrasExist(const fs::path& root, const View& v) {
  return (!v.depth || fs::exists(DepthPath(root, v))) &&
         (!v.maps || (fs::exists(NormalMapPath(root, v)) && fs::exists(LabelMapPath(root, v))));
}

}  // namespace

const NameTable<DepthFormat>& DepthFormatNames() {
  static const NameTable<DepthFormat> table = {{"png", DepthFormat::kPng},
                                               {"kapture", DepthFormat::kKapture}};
  return table;
}

void SetDepthFormat(GeneratedScene* scene, DepthFormat format) {
  const std::string png = ".depth.png";
  for (View& v : scene->views) {
    if (!v.depth || format == DepthFormat::kPng) continue;
    if (v.depth_name.size() > png.size() &&
        v.depth_name.compare(v.depth_name.size() - png.size(), png.size(), png) == 0)
      v.depth_name = v.depth_name.substr(0, v.depth_name.size() - png.size()) + ".depth";
  }
}

// The database geotag noise of SynthOptions: one draw per capture group, seeded by the group
// name, so a view's noise does not depend on which views are rendered (shards).
class DatabaseNoise {
 public:
  explicit DatabaseNoise(const SynthOptions& o) : o_(o) {}
  bool Active() const {
    return o_.db_gps_sigma_m > 0 || o_.db_heading_sigma_deg > 0 || o_.db_tilt_sigma_deg > 0;
  }
  // The view's pose as its geotag and noisy orientation give it.
  Rigid3d Apply(const View& v) const {
    if (!Active()) return v.cam_from_world;
    Random r(DeriveSeed(o_.seed, Fnv1a(v.group.empty() ? v.name : v.group)));
    const Eigen::Vector3d offset(r.Normal(0, o_.db_gps_sigma_m), r.Normal(0, o_.db_gps_sigma_m),
                                 r.Normal(0, o_.db_gps_sigma_m / 2));
    const double deg = M_PI / 180;
    const Eigen::Quaterniond turn(
        Eigen::AngleAxisd(r.Normal(0, o_.db_heading_sigma_deg) * deg, Eigen::Vector3d::UnitZ()) *
        Eigen::AngleAxisd(r.Normal(0, o_.db_tilt_sigma_deg) * deg, Eigen::Vector3d::UnitX()) *
        Eigen::AngleAxisd(r.Normal(0, o_.db_tilt_sigma_deg) * deg, Eigen::Vector3d::UnitY()));
    // world_from_cam turned in the world frame about the camera, the centre moved.
    return CamFromWorldFromCenter(v.cam_from_world.rotation * turn.conjugate(),
                                  CameraCenter(v.cam_from_world) + offset);
  }

 private:
  static uint64_t Fnv1a(const std::string& text) {  // the same on every platform
    uint64_t h = 1469598103934665603ull;
    for (unsigned char c : text) h = (h ^ c) * 1099511628211ull;
    return h;
  }
  const SynthOptions& o_;
};

void WriteDatasetFiles(const fs::path& root, const GeneratedScene& scene,
                       const SynthOptions& options) {
  KaptureDataset dataset;
  dataset.root = root;
  const GeoOrigin origin = GeoOrigin::FromWgs84(
      {options.origin_latitude, options.origin_longitude, options.origin_altitude});
  dataset.geo_origin = origin;
  Kapture query;
  std::vector<NamedPose> reference, database_truth;
  Random gps_noise(DeriveSeed(options.seed, 0x6e55));
  Random accel_noise(DeriveSeed(options.seed, 0xacce1));
  const DatabaseNoise db_noise(options);
  for (const View& v : scene.views) {
    Kapture& k = v.part == ViewPart::kMapping ? dataset.mapping : query;
    if (!k.sensors.count(v.sensor)) k.sensors[v.sensor] = {v.sensor, "", "camera", {}, v.camera};
    k.records_camera.push_back({v.timestamp, v.sensor, v.name});
    Eigen::Vector3d centre = CameraCenter(v.cam_from_world);
    if (v.part == ViewPart::kMapping) {
      // Database: a rig of camera, GNSS receiver (and depth sensor) moved together; the
      // geotag noise moves both.
      const std::string rig = "rig_" + v.sensor;
      k.rigs[rig][v.sensor] = Rigid3d();
      const Rigid3d tagged = db_noise.Apply(v);
      database_truth.push_back({v.name, v.cam_from_world});
      k.trajectories[{v.timestamp, rig}] = tagged;
      centre = CameraCenter(tagged);
      if (!k.sensors.count("gnss"))
        k.sensors["gnss"] = {"gnss", "", "gnss", {"EPSG:4326"}, std::nullopt};
      k.rigs[rig]["gnss"] = Rigid3d();
      if (options.accelerometer_sigma_deg >= 0) {
        // At rest the specific force points up: the true up in the camera frame, tilted about
        // a random horizontal axis, times g. The rig's accelerometer is aligned with its camera.
        if (!k.sensors.count("accelerometer"))
          k.sensors["accelerometer"] = {"accelerometer", "", "accelerometer", {}, std::nullopt};
        k.rigs[rig]["accelerometer"] = Rigid3d();
        const double axis_angle = accel_noise.Uniform(0, 2 * M_PI);
        const double tilt = accel_noise.Normal(0, options.accelerometer_sigma_deg) * M_PI / 180;
        const Eigen::Vector3d up_world =
            Eigen::AngleAxisd(tilt,
                              Eigen::Vector3d(std::cos(axis_angle), std::sin(axis_angle), 0)) *
            Eigen::Vector3d::UnitZ();
        const Eigen::Vector3d reading = 9.80665 * (v.cam_from_world.rotation * up_world);
        k.records_accelerometer.push_back(
            {v.timestamp, "accelerometer", reading.x(), reading.y(), reading.z()});
      }
      const LatLonAlt geo = origin.Wgs84FromLocal(centre);
      k.records_gnss.push_back(
          {v.timestamp, "gnss", geo.longitude_deg, geo.latitude_deg, geo.altitude_m, 0, 0});
      if (v.depth) {
        const std::string depth_sensor = "depth_" + v.sensor;
        if (!k.sensors.count(depth_sensor))
          k.sensors[depth_sensor] = {depth_sensor, "", "depth", {}, v.camera};
        k.rigs[rig][depth_sensor] = Rigid3d();
        k.records_depth.push_back({v.timestamp, depth_sensor, v.depth_name});
      }
    } else {
      reference.push_back({v.name, v.cam_from_world});
      if (options.gps_sigma_m >= 0) {
        if (!k.sensors.count("gnss_prior")) {
          k.sensors["gnss_prior"] = {
              "gnss_prior", "phone GPS", "gnss", {"EPSG:4326"}, std::nullopt};
        }
        Eigen::Vector3d offset(gps_noise.Normal(0, options.gps_sigma_m),
                               gps_noise.Normal(0, options.gps_sigma_m),
                               gps_noise.Normal(0, options.gps_sigma_m / 2));
        if (options.gps_prior_disc) {  // uniform in the disc: radius R sqrt(u)
          const double r = options.gps_sigma_m * std::sqrt(gps_noise.Uniform());
          const double a = gps_noise.Uniform(0, 2 * M_PI);
          offset = Eigen::Vector3d(r * std::cos(a), r * std::sin(a), 0);
        }
        const Eigen::Vector3d noisy = centre + offset;
        const LatLonAlt geo = origin.Wgs84FromLocal(noisy);
        k.records_gnss.push_back({v.timestamp, "gnss_prior", geo.longitude_deg, geo.latitude_deg,
                                  geo.altitude_m, 0, options.gps_sigma_m});
      }
    }
  }
  if (!query.records_camera.empty()) dataset.query = query;
  WriteKaptureDataset(dataset);
  WritePoses(root / "ground_truth" / "query_poses.txt", reference);
  if (db_noise.Active()) WritePoses(root / "ground_truth" / "database_poses.txt", database_truth);
  if (!scene.label_classes.empty())
    WriteJsonArtifact(root / "query" / "labels" / "classes.json", kLabelClassesFormat,
                      {{"classes", scene.label_classes}});
}

namespace {

nlohmann::json GenerationParameters(const SynthOptions& options) {
  nlohmann::json parameters = {
      {"scene", options.scene},
      {"size", options.size},
      {"seed", options.seed},
      {"gps_sigma_m", options.gps_sigma_m},
      {"gps_prior", options.gps_prior_disc ? "disc" : "gaussian"},
      {"database_noise",
       {{"gps_sigma_m", options.db_gps_sigma_m},
        {"heading_sigma_deg", options.db_heading_sigma_deg},
        {"tilt_sigma_deg", options.db_tilt_sigma_deg}}},
      {"origin", {options.origin_latitude, options.origin_longitude, options.origin_altitude}},
      {"vloc_version", VersionString()}};
  if (options.depth_format != DepthFormat::kPng)
    parameters["depth_format"] = NameOf(DepthFormatNames(), options.depth_format);
  if (options.accelerometer_sigma_deg >= 0)
    parameters["accelerometer_sigma_deg"] = options.accelerometer_sigma_deg;
  if (options.queries > 0) parameters["queries"] = options.queries;
  if (options.scene == "panoramas") {
    parameters["panorama_pairs"] = options.panorama_pairs;
    parameters["panorama_width"] = options.panorama_width;
  }
  return parameters;
}

void WriteReadme(const fs::path& root, const GeneratedScene& scene, const SynthOptions& options,
                 const nlohmann::json& counts) {
  WriteTextFileAtomic(root / "README.md", [&](std::ostream& out) {
    out << "# Synthetic " << options.scene << " dataset (vloc-synth)\n\n"
        << "Generated by " << VersionString() << " with\n\n"
        << "    vloc-synth --scene " << options.scene << " --size " << options.size << " --seed "
        << options.seed << " --gps-sigma-m " << options.gps_sigma_m
        << (options.gps_prior_disc ? " --gps-prior-disc" : "")
        << (DatabaseNoise(options).Active()
                ? " --db-gps-sigma-m " + FormatDouble(options.db_gps_sigma_m) +
                      " --db-heading-sigma-deg " + FormatDouble(options.db_heading_sigma_deg) +
                      " --db-tilt-sigma-deg " + FormatDouble(options.db_tilt_sigma_deg)
                : std::string())
        << (options.accelerometer_sigma_deg >= 0
                ? " --accelerometer-sigma-deg " + FormatDouble(options.accelerometer_sigma_deg)
                : std::string())
        << (options.queries > 0 ? " --queries " + std::to_string(options.queries) : std::string())
        << " --output <folder>\n\n"
        << "The same command gives byte-identical files.\n\n"
        << "| part | what |\n|---|---|\n"
        << "| `mapping/` | kapture 1.1 database: " << counts["mapping_images"].get<int>()
        << " images"
        << (counts["depth_maps"].get<int>() > 0
                ? ", " + std::to_string(counts["depth_maps"].get<int>()) +
                      (options.depth_format == DepthFormat::kPng
                           ? " depth maps (16-bit PNG, millimetres)"
                           : " depth maps (kapture .depth, float32 metres)")
                : std::string())
        << ", poses (trajectories.txt), GNSS tags (records_gnss.txt)"
        << (DatabaseNoise(options).Active()
                ? " with geotag noise (per panorama, scan or photo; true poses in "
                  "`ground_truth/database_poses.txt`)"
                : "")
        << " |\n"
        << "| `query/` | kapture 1.1 queries: " << counts["query_images"].get<int>()
        << " images, per-image intrinsics"
        << (options.gps_sigma_m >= 0
                ? ", GPS prior with sigma " + std::to_string(options.gps_sigma_m) + " m"
                : "")
        << "; no poses |\n"
        << "| `ground_truth/query_poses.txt` | exact reference poses of the queries (vloc.poses, "
           "cam_from_world) |\n"
        << "| `ground_truth/query_points.txt` | reference 2D-3D correspondences of the queries "
           "(vloc.reference_points: the scene point at the centre of each cell of a 16 x 12 "
           "grid), for vloc-evaluate's reprojection error |\n"
        << (scene.label_classes.empty()
                ? std::string()
                : "| `query/normals/`, `query/labels/` | exact per-pixel surface normals (16-bit "
                  "PNG, camera frame) and semantic labels of the queries (classes.json); for "
                  "vloc-verify's DenseNV/DensePNV and +S |\n")
        << "| `geo_origin.json` | origin of the local frame (x east, y north, z up, metres) |\n"
        << "| `synth.json` | generation parameters |\n| `contact_sheet.jpg` | database images "
           "(top) and queries (bottom) at a glance |\n\n"
        << "Scene: " << scene.summary.dump() << "\n";
  });
}

// contact_sheet.jpg: 4 rows of 6 thumbnails, database images on top, queries below.
void WriteContactSheet(const fs::path& root, const GeneratedScene& scene) {
  std::vector<const View*> db, queries;
  for (const View& v : scene.views) (v.part == ViewPart::kMapping ? db : queries).push_back(&v);
  const int columns = 6, thumb_w = 240, thumb_h = 180;
  cv::Mat sheet(4 * thumb_h, columns * thumb_w, CV_8UC3, cv::Scalar(255, 255, 255));
  auto place = [&](const std::vector<const View*>& list, int first_row) {
    const int count = std::min<int>(2 * columns, static_cast<int>(list.size()));
    for (int i = 0; i < count; ++i) {
      const View& v = *list[i * list.size() / count];  // spread over the list
      cv::Mat thumb;
      cv::resize(ReadImage(ImagePath(root, v)), thumb, cv::Size(thumb_w - 4, thumb_h - 4), 0, 0,
                 cv::INTER_AREA);
      thumb.copyTo(
          sheet(cv::Rect((i % columns) * thumb_w + 2, (first_row + i / columns) * thumb_h + 2,
                         thumb_w - 4, thumb_h - 4)));
    }
  };
  place(db, 0);
  place(queries, 2);
  WriteImage(root / "contact_sheet.jpg", sheet, 90);
}

// Reference 2D-3D correspondences of the queries, for vloc-evaluate's reprojection error
// (thesis Sec. 3.5.1, Tab. 3.3): the scene point seen at the centre of each cell of a 16 x 12
// grid, ray cast in the query-time scene at the query's true pose; cells that see the sky
// have none. The thesis uses the correspondences of its reference SfM; a grid covers the image
// evenly and does not depend on a feature detector.
void WriteQueryReferencePoints(const fs::path& root, const GeneratedScene& scene) {
  constexpr int kColumns = 16, kRows = 12;
  std::map<std::string, std::vector<ReferencePoint>> points;
  std::unique_ptr<RayCaster> caster;
  for (const View& v : scene.views) {
    if (v.part != ViewPart::kQuery) continue;
    if (!caster) caster = std::make_unique<RayCaster>(scene.query_mesh);
    const Eigen::Matrix3d world_from_cam = v.cam_from_world.rotation.toRotationMatrix().transpose();
    const Eigen::Vector3d centre = CameraCenter(v.cam_from_world);
    std::vector<ReferencePoint>& list = points[v.name];
    for (int row = 0; row < kRows; ++row) {
      for (int column = 0; column < kColumns; ++column) {
        const Eigen::Vector2d pixel((column + 0.5) * v.camera.width / kColumns,
                                    (row + 0.5) * v.camera.height / kRows);
        const Eigen::Vector3d ray_cam = v.camera.Unproject(pixel);
        if (!ray_cam.allFinite()) continue;
        const Eigen::Vector3d ray = (world_from_cam * ray_cam).normalized();
        const RayCaster::Hit hit = caster->Cast(centre, ray);
        if (hit.triangle >= 0) list.push_back({pixel, centre + hit.distance * ray});
      }
    }
  }
  if (!points.empty()) WriteReferencePoints(root / "ground_truth" / "query_points.txt", points);
}

}  // namespace

void RenderViews(const fs::path& root, const GeneratedScene& scene,
                 const std::vector<const View*>& todo, int threads) {
  Progress progress("render", todo.size());
  // Exact normal and label maps are ray cast in the query-time scene.
  std::unique_ptr<RayCaster> caster;
  for (const View* v : todo)
    if (v->maps && !caster) caster = std::make_unique<RayCaster>(scene.query_mesh);
  std::atomic<size_t> next{0};
  std::mutex error_mutex;
  std::string first_error;
  auto worker = [&] {
    while (true) {
      const size_t i = next++;
      if (i >= todo.size()) return;
      {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!first_error.empty()) return;
      }
      const View& v = *todo[i];
      try {
        cv::Mat image, depth;
        RenderView(scene, v, &image, &depth);
        // Depth first: the image's presence marks the view as done for resume.
        if (v.depth) WriteDepthMap(DepthPath(root, v), depth, 0.001);
        if (v.maps) {
          const QueryMaps maps = RenderQueryMaps(*caster, v.camera, v.cam_from_world);
          WriteNormalMap(NormalMapPath(root, v), maps.normals);
          WriteImage(LabelMapPath(root, v), maps.labels);
        }
        WriteImage(ImagePath(root, v), image, v.jpeg_quality);
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (first_error.empty()) first_error = v.name + ": " + e.what();
      }
      progress.Tick();
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) pool.emplace_back(worker);
  for (std::thread& t : pool) t.join();
  progress.Finish();
  if (!first_error.empty()) throw Error("rendering failed: " + first_error);
}

void SynthOptions::ResolveSceneDefaults() {
  // Only the sentinel -1 means "unset": other negative values stay, for Check() to refuse.
  const bool street = scene == "street";
  if (db_gps_sigma_m == -1) db_gps_sigma_m = street ? 3.0 : 0.0;
  if (db_heading_sigma_deg == -1) db_heading_sigma_deg = street ? 2.0 : 0.0;
  if (db_tilt_sigma_deg == -1) db_tilt_sigma_deg = street ? 1.0 : 0.0;
}

void SynthOptions::Check() const {
  CheckOption(scene == "city" || scene == "street" || scene == "building" || scene == "panoramas" ||
                  scene == "slants",
              "unknown --scene '" + scene + "' (use city, street, building, panoramas or slants)");
  CheckOption(shard.IsWhole() || scene == "city" || scene == "street" || scene == "building",
              "--shard applies to the city, street and building scenes only");
  CheckOption(size == "tiny" || size == "small" || size == "large",
              "unknown --size '" + size + "' (use tiny, small or large)");
  CheckOption(panorama_pairs >= 0 && (panorama_pairs == 0 || scene == "panoramas"),
              "--panorama-pairs must be >= 0 and applies to --scene panoramas");
  CheckOption(panorama_width == 0 || (scene == "panoramas" && panorama_width >= 64 &&
                                      panorama_width <= 8192 && panorama_width % 2 == 0),
              "--panorama-width must be an even number of pixels in [64, 8192] and applies to "
              "--scene panoramas");
  CheckOption(!output.empty(), "--output is required");
  CheckOption(std::isfinite(db_gps_sigma_m) && db_gps_sigma_m >= 0 && db_gps_sigma_m <= 1000 &&
                  std::isfinite(db_heading_sigma_deg) && db_heading_sigma_deg >= 0 &&
                  db_heading_sigma_deg <= 90 && std::isfinite(db_tilt_sigma_deg) &&
                  db_tilt_sigma_deg >= 0 && db_tilt_sigma_deg <= 90,
              "--db-gps-sigma-m must be in [0, 1000], --db-heading-sigma-deg and "
              "--db-tilt-sigma-deg in [0, 90]");
  CheckOption(threads >= 0 && threads <= 256, "--threads must be 0..256");
  CheckOption(queries >= 0 && queries <= 100000 &&
                  (queries == 0 || scene == "city" || scene == "street" || scene == "building"),
              "--queries must be in [0, 100000] and applies to the city, street and building "
              "scenes");
  CheckOption(std::isfinite(accelerometer_sigma_deg) && accelerometer_sigma_deg <= 90,
              "--accelerometer-sigma-deg must be <= 90 (negative: no accelerometer)");
  CheckOption(std::abs(origin_latitude) <= 80 && std::abs(origin_longitude) <= 180,
              "--origin-latitude/--origin-longitude must lie in UTM's domain (|lat| <= 80)");
  if (!overwrite && IsNonEmptyDirectory(output)) {
    throw UsageError("output folder " + output.string() +
                     " exists and is not empty; pass --overwrite to replace it");
  }
  std::error_code ec;
  CheckOption(!fs::exists(output, ec) || fs::is_directory(output, ec),
              "--output " + output.string() + " exists and is not a folder");
}

void AddSynthOptions(CLI::App& app, SynthOptions* o) {
  app.add_option("--scene", o->scene, "city | street | building | panoramas | slants")
      ->capture_default_str();
  app.add_option("--size", o->size, "tiny | small | large")->capture_default_str();
  app.add_option("--output,-o", o->output, "dataset folder to create")->required();
  app.add_option("--seed", o->seed, "random seed")->capture_default_str();
  app.add_flag("--overwrite", o->overwrite, "replace a non-empty output folder");
  AddShardOption(app, &o->shard);
  app.add_option("--threads", o->threads, "rendering threads (0 = all cores)")
      ->capture_default_str();
  AddNamedOption(app, "--depth-format", &o->depth_format, DepthFormatNames(),
                 "depth maps as 16-bit PNG (mm) or kapture's raw float32 (m)");
  app.add_option("--panorama-pairs", o->panorama_pairs,
                 "panoramas: pairs rendered (0 = the size's: 6, 20, 50)")
      ->capture_default_str();
  app.add_option("--panorama-width", o->panorama_width,
                 "panoramas: width in pixels, height half of it (0 = the size's: 512, 1024, "
                 "2048; the thesis's are 2896)")
      ->capture_default_str();
  app.add_option("--queries", o->queries,
                 "city, street, building: queries generated (0 = the size's: building small "
                 "100, city small 150); the database does not depend on it")
      ->capture_default_str();
  app.add_option("--gps-sigma-m", o->gps_sigma_m,
                 "query GPS prior sigma (or disc radius), metres (negative: none)")
      ->capture_default_str();
  app.add_flag("--gps-prior-disc", o->gps_prior_disc,
               "query GPS prior uniform in a disc of radius --gps-sigma-m (thesis Sec. 3.5.2)");
  app.add_option("--db-gps-sigma-m", o->db_gps_sigma_m,
                 "database geotag noise: GPS sigma per horizontal axis, metres (0 = exact; "
                 "default: 3 for the street scene, 0 otherwise)")
      ->capture_default_str();
  app.add_option("--db-heading-sigma-deg", o->db_heading_sigma_deg,
                 "database geotag noise: heading sigma, degrees (default: street 2, others 0)")
      ->capture_default_str();
  app.add_option("--db-tilt-sigma-deg", o->db_tilt_sigma_deg,
                 "database geotag noise: pitch and roll sigma, degrees (default: street 1, "
                 "others 0)")
      ->capture_default_str();
  app.add_option("--accelerometer-sigma-deg", o->accelerometer_sigma_deg,
                 "database rigs carry an accelerometer whose up is tilted by this sigma, "
                 "degrees (negative: none)")
      ->capture_default_str();
  app.add_option("--origin-latitude", o->origin_latitude, "latitude of the local origin, degrees")
      ->capture_default_str();
  app.add_option("--origin-longitude", o->origin_longitude,
                 "longitude of the local origin, degrees")
      ->capture_default_str();
  app.add_option("--origin-altitude", o->origin_altitude, "altitude of the local origin, metres")
      ->capture_default_str();
}

GeneratedScene GenerateScene(const std::string& scene, const std::string& size, uint64_t seed,
                             int num_queries) {
  GeneratedScene out;
  if (scene == "city" || scene == "street") {
    const CityOptions city_options = scene == "city" ? CityPreset(size) : StreetCityPreset(size);
    const City city = BuildCity(city_options, DeriveSeed(seed, 1));
    out.database_mesh = city.static_mesh;
    out.database_mesh.Append(city.database_extras);
    out.query_mesh = city.static_mesh;
    out.query_mesh.Append(city.query_extras);
    out.summary = {{"blocks", {city_options.blocks_x, city_options.blocks_y}},
                   {"block_m", city_options.block_m},
                   {"buildings", city.num_buildings},
                   {"streets", city.streets.size()}};
    if (scene == "city") {
      CityPlanOptions plan = CityPlanPreset(size);
      if (num_queries > 0) plan.num_queries = num_queries;
      out.views = PlanCity(city, plan, DeriveSeed(seed, 2));
      out.summary["pano_spacing_m"] = plan.pano_spacing_m;
      out.summary["cutouts_per_pano"] =
          static_cast<int>(360 / plan.yaw_step_deg) * plan.pitches_deg.size();
    } else {
      StreetPlanOptions plan = StreetPlanPreset(size);
      if (num_queries > 0) plan.num_queries = num_queries;
      out.views = PlanStreet(city, plan, DeriveSeed(seed, 2));
      out.summary["photo_spacing_m"] = plan.photo_spacing_m;
      out.summary["heading_jitter_deg"] = plan.heading_jitter_deg;
    }
  } else {
    BuildingOptions building_options = BuildingPreset(size);
    const Building building = BuildBuilding(building_options, DeriveSeed(seed, 1));
    BuildingPlanOptions plan = BuildingPlanPreset(size);
    if (num_queries > 0) plan.num_queries = num_queries;
    out.views = PlanBuilding(building, plan, DeriveSeed(seed, 2));
    out.database_mesh = building.database_mesh;
    out.query_mesh = building.query_mesh;
    out.summary = building.summary;
    out.label_classes = BuildingLabelClasses();
  }
  std::sort(out.views.begin(), out.views.end(), [](const View& a, const View& b) {
    return std::tie(a.part, a.name) < std::tie(b.part, b.name);
  });
  if (num_queries > 0) {
    const auto made = std::count_if(out.views.begin(), out.views.end(),
                                    [](const View& v) { return v.part == ViewPart::kQuery; });
    // The planners stop after a bounded number of rejected positions: say so, not fewer queries.
    if (made < num_queries)
      throw Error("--queries " + std::to_string(num_queries) + ": the scene has room for only " +
                  std::to_string(made) + " query positions");
  }
  out.summary["triangles"] = out.database_mesh.triangles().size();
  out.summary["texture_mb"] = out.database_mesh.TextureBytes() / 1e6;
  return out;
}

void RenderView(const GeneratedScene& scene, const View& view, cv::Mat* image, cv::Mat* depth) {
  RenderOptions options;
  options.lighting = view.lighting;
  const RenderResult r = RenderPerspective(view.query_time ? scene.query_mesh : scene.database_mesh,
                                           view.camera, view.cam_from_world, options);
  *image = ToPhotograph(r.rgb, view.photometric, view.seed);
  *depth = r.depth;
}

namespace {

// Moves a finished partial folder to the output name (replacing it under --overwrite).
uintmax_t Publish(const fs::path& partial, const fs::path& output) {
  std::error_code ec;
  if (fs::exists(output)) fs::remove_all(output);  // --overwrite was checked
  fs::rename(partial, output, ec);
  if (ec)
    throw Error("cannot rename " + partial.string() + " to " + output.string() + ": " +
                ec.message());
  uintmax_t bytes = 0;
  for (const auto& entry : fs::recursive_directory_iterator(output)) {
    if (entry.is_regular_file()) bytes += entry.file_size();
  }
  return bytes;
}

// Panoramas and slants: small, unsharded, written in one go.
int RunSpecial(const SynthOptions& options, Provenance& provenance) {
  const fs::path partial = PartialPath(options.output);
  fs::remove_all(partial);
  fs::create_directories(partial);
  const nlohmann::json counts = options.scene == "panoramas"
                                    ? WritePanoramas(partial, options.size, options.seed,
                                                     options.panorama_pairs, options.panorama_width)
                                    : WriteSlants(partial, options.size, options.seed);
  std::string panorama_flags;
  if (options.panorama_pairs > 0)
    panorama_flags += " --panorama-pairs " + std::to_string(options.panorama_pairs);
  if (options.panorama_width > 0)
    panorama_flags += " --panorama-width " + std::to_string(options.panorama_width);
  WriteJsonArtifact(partial / "synth.json", kSynthFormat, GenerationParameters(options));
  WriteTextFileAtomic(partial / "README.md", [&](std::ostream& out) {
    out << "# Synthetic " << options.scene << " (vloc-synth)\n\nGenerated by " << VersionString()
        << " with\n\n    vloc-synth --scene " << options.scene << " --size " << options.size
        << " --seed " << options.seed << panorama_flags << " --output <folder>\n\n";
    if (options.scene == "panoramas") {
      out << "Pairs of equirectangular panoramas (thesis Sec. 2.2.3) in a kapture (sensor model "
             "`EQUIRECTANGULAR, w, h`; poses cam_from_world in `sensors/trajectories.txt`; column "
             "x is longitude "
             "2 pi ((x + 0.5) / w - 0.5), row y latitude pi (0.5 - (y + 0.5) / h), camera x right, "
             "y down, z "
             "forward). `pairs.txt` lists the pairs with their baseline in metres.\n";
    } else {
      out << "A textured plane seen frontally (`img1.png`) and from slanted viewpoints 10 deg "
             "apart (thesis "
             "Sec. 2.3.5). `H1toKp`: the exact homography from img1 to imgK (3x3, row-major), "
             "pixels in the "
             "OpenCV convention (top-left pixel centre at (0, 0)).\n";
    }
    out << "\nContents: " << counts.dump() << "\n";
  });
  const uintmax_t bytes = Publish(partial, options.output);
  VLOC_LOG(Info) << "wrote " << options.output.string() << ": " << counts.dump() << ", "
                 << bytes / 1000 << " kB";
  provenance.SetCount("bytes", static_cast<int64_t>(bytes));
  provenance.AddOutput(options.output);
  provenance.WriteFor(options.output / "synth");
  return kExitOk;
}

}  // namespace

int RunSynth(const SynthOptions& options, const nlohmann::json& resolved_options) {
  Provenance provenance("vloc-synth", resolved_options);
  if (options.scene == "panoramas" || options.scene == "slants")
    return RunSpecial(options, provenance);
  WallTimer timer;
  const fs::path partial = PartialPath(options.output);
  const fs::path state = partial / kStateDir;
  const nlohmann::json parameters = GenerationParameters(options);
  // A partial folder from a killed run is resumed if it was made with the same parameters.
  if (fs::exists(partial / "synth.json")) {
    try {
      nlohmann::json previous = ReadJsonArtifact(partial / "synth.json", kSynthFormat);
      previous.erase("format");
      previous.erase("version");
      if (previous != parameters) {
        VLOC_LOG(Warning) << partial.string() << " was made with other parameters; starting afresh";
        fs::remove_all(partial);
      }
    } catch (const Error&) {
      fs::remove_all(partial);
    }
  }
  fs::create_directories(state);

  VLOC_LOG(Info) << "building " << options.scene << " (" << options.size << ", seed "
                 << options.seed << ")";
  GeneratedScene scene = GenerateScene(options.scene, options.size, options.seed, options.queries);
  SetDepthFormat(&scene, options.depth_format);
  provenance.AddPhaseSeconds("scene", timer.Seconds());
  VLOC_LOG(Info) << scene.views.size() << " views, " << scene.database_mesh.triangles().size()
                 << " triangles, " << static_cast<int>(scene.database_mesh.TextureBytes() / 1e6)
                 << " MB of textures";

  timer.Restart();
  WriteDatasetFiles(partial, scene, options);
  WriteJsonArtifact(partial / "synth.json", kSynthFormat, parameters);

  const auto [begin, end] = ShardRange(scene.views.size(), options.shard);
  std::vector<const View*> todo;
  int skipped = 0;
  for (size_t i = begin; i < end; ++i) {
    const View& v = scene.views[i];
    if (fs::exists(ImagePath(partial, v)) && ViewExtrasExist(partial, v)) {
      ++skipped;
      continue;
    }
    todo.push_back(&v);
  }
  if (skipped > 0) VLOC_LOG(Info) << "resuming: " << skipped << " views already rendered";
  const int threads = ResolveThreads(options.threads);
  RenderViews(partial, scene, todo, threads);
  provenance.AddPhaseSeconds("render", timer.Seconds());

  // Shard bookkeeping; the shard that completes the set renames the folder.
  const std::string marker = "shard-" + std::to_string(options.shard.index) + "-of-" +
                             std::to_string(options.shard.count) + ".done";
  WriteTextFileAtomic(state / marker, [](std::ostream& out) { out << "done\n"; });
  for (int k = 0; k < options.shard.count; ++k) {
    const std::string other =
        "shard-" + std::to_string(k) + "-of-" + std::to_string(options.shard.count) + ".done";
    if (!fs::exists(state / other)) {
      VLOC_LOG(Info) << "shard " << options.shard.ToString()
                     << " done; waiting for the others to finish";
      return kExitOk;
    }
  }
  std::error_code ec;
  if (!fs::create_directory(state / "finalizing", ec))
    return kExitOk;  // another shard is finalizing

  int mapping_images = 0, query_images = 0, depth_maps = 0;
  for (const View& v : scene.views) {
    (v.part == ViewPart::kMapping ? mapping_images : query_images)++;
    depth_maps += v.depth;
  }
  const nlohmann::json counts = {{"mapping_images", mapping_images},
                                 {"query_images", query_images},
                                 {"depth_maps", depth_maps}};
  // Killed writers of earlier runs may have left private temporaries: not part of the dataset.
  if (const int stale = RemoveStaleTemporaries(partial)) {
    VLOC_LOG(Info) << "removed " << stale << " temporary files left by an interrupted run";
  }
  WriteQueryReferencePoints(partial, scene);
  WriteReadme(partial, scene, options, counts);
  WriteContactSheet(partial, scene);
  fs::remove_all(state);
  const uintmax_t bytes = Publish(partial, options.output);
  VLOC_LOG(Info) << "wrote " << options.output.string() << ": " << mapping_images
                 << " database images, " << query_images << " queries, " << depth_maps
                 << " depth maps, " << bytes / 1000000 << " MB";
  provenance.SetCount("mapping_images", mapping_images);
  provenance.SetCount("query_images", query_images);
  provenance.SetCount("depth_maps", depth_maps);
  provenance.SetCount("bytes", static_cast<int64_t>(bytes));
  provenance.AddOutput(options.output);
  provenance.WriteFor(options.output / "synth");
  return kExitOk;
}

}  // namespace vloc::synth
