#include "stages/dataset_info/dataset_info.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <limits>
#include <map>
#include <sstream>

#include "common/image/image_io.h"
#include "common/io/dataset_options.h"
#include "common/io/provenance.h"
#include "common/util/error.h"
#include "common/util/logging.h"
#include "common/util/progress.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

// Axis-aligned bounds of a set of points, as JSON {"min": [...], "max": [...]}.
class Bounds {
 public:
  explicit Bounds(int dims)
      : min_(dims, std::numeric_limits<double>::infinity()),
        max_(dims, -std::numeric_limits<double>::infinity()) {}
  void Add(const std::vector<double>& p) {
    for (size_t i = 0; i < p.size(); ++i) {
      min_[i] = std::min(min_[i], p[i]);
      max_[i] = std::max(max_[i], p[i]);
    }
    ++count_;
  }
  nlohmann::json ToJson() const {
    if (count_ == 0) return nullptr;
    return {{"min", min_}, {"max", max_}, {"count", count_}};
  }

 private:
  std::vector<double> min_, max_;
  int count_ = 0;
};

nlohmann::json DepthStats(const Kapture& kapture, const fs::path& root,
                          const DatasetInfoOptions& options) {
  std::vector<const KaptureRecord*> records;
  for (const KaptureRecord& r : kapture.records_depth) records.push_back(&r);
  if (options.max_depth_maps > 0 && static_cast<int>(records.size()) > options.max_depth_maps) {
    std::vector<const KaptureRecord*> spread;
    for (int i = 0; i < options.max_depth_maps; ++i) {
      spread.push_back(records[i * records.size() / options.max_depth_maps]);
    }
    records = spread;
  }
  double valid_fraction_sum = 0, min_depth = INFINITY, max_depth = 0;
  int read = 0, unreadable = 0;
  Progress progress("depth maps", records.size());
  for (const KaptureRecord* r : records) {
    progress.Tick();
    const KaptureSensor& sensor = kapture.sensors.at(r->device_id);
    const int width = sensor.camera ? sensor.camera->width : 0;
    const int height = sensor.camera ? sensor.camera->height : 0;
    try {
      const cv::Mat depth = ReadDepthMap(RecordsDataDir(root) / r->path, width, height);
      int valid = 0;
      for (int y = 0; y < depth.rows; ++y) {
        const float* row = depth.ptr<float>(y);
        for (int x = 0; x < depth.cols; ++x) {
          if (row[x] > 0) {
            ++valid;
            min_depth = std::min<double>(min_depth, row[x]);
            max_depth = std::max<double>(max_depth, row[x]);
          }
        }
      }
      valid_fraction_sum += static_cast<double>(valid) / depth.total();
      ++read;
    } catch (const Error& e) {
      VLOC_LOG(Warning) << e.what();
      ++unreadable;
    }
  }
  progress.Finish();
  nlohmann::json stats = {{"maps_read", read}, {"maps_unreadable", unreadable}};
  if (read > 0) {
    stats["mean_valid_pixel_fraction"] = valid_fraction_sum / read;
    if (std::isfinite(min_depth)) stats["depth_range_m"] = {min_depth, max_depth};
  }
  return stats;
}

std::string Fixed(double value, int digits) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", digits, value);
  return buffer;
}

std::string BoundsText(const nlohmann::json& bounds, int digits, const char* unit) {
  if (bounds.is_null()) return "none";
  std::string text;
  const auto& lo = bounds["min"];
  const auto& hi = bounds["max"];
  for (size_t i = 0; i < lo.size(); ++i) {
    text += (i ? " x " : "") + std::string("[") + Fixed(lo[i].get<double>(), digits) + ", " +
            Fixed(hi[i].get<double>(), digits) + "]";
  }
  return text + unit;
}

void FormatPart(const std::string& title, const nlohmann::json& part, std::ostringstream& out) {
  out << title << "\n";
  out << "  sensors:";
  for (const auto& [type, count] : part["sensor_types"].items())
    out << " " << count.get<int>() << " " << type;
  out << "\n";
  for (const auto& camera : part["cameras"]) {
    out << "  camera " << camera["id"].get<std::string>() << " ("
        << camera["type"].get<std::string>() << "): " << camera["model"].get<std::string>();
    if (camera.contains("width")) {
      out << " " << camera["width"].get<int>() << "x" << camera["height"].get<int>();
      out << " params";
      for (const auto& p : camera["params"]) out << " " << p.get<double>();
    } else {
      out << " (model not supported by vloc)";
    }
    out << "\n";
  }
  const auto& c = part["counts"];
  out << "  images: " << c["images"].get<int>() << " (with pose "
      << c["images_with_pose"].get<int>() << ", with GNSS " << c["images_with_gnss"].get<int>()
      << ", with depth " << c["images_with_depth"].get<int>() << ")\n";
  out << "  records: camera " << c["records_camera"].get<int>() << ", depth "
      << c["records_depth"].get<int>() << ", gnss " << c["records_gnss"].get<int>()
      << ", trajectories " << c["trajectories"].get<int>() << ", rigs " << c["rigs"].get<int>()
      << "\n";
  if (part.contains("missing_files")) {
    out << "  missing files: " << part["missing_files"]["count"].get<int>();
    for (const auto& name : part["missing_files"]["first"]) out << " " << name.get<std::string>();
    out << "\n";
  }
  out << "  camera centres (world frame, m): " << BoundsText(part["camera_centre_bounds"], 2, "")
      << "\n";
  out << "  GNSS lat/lon (deg): " << BoundsText(part["gnss_latlon_bounds"], 6, "") << "\n";
  if (part.contains("gnss_local_bounds")) {
    out << "  GNSS in local frame (m): " << BoundsText(part["gnss_local_bounds"], 2, "") << "\n";
  }
  if (part.contains("depth_stats")) {
    const auto& d = part["depth_stats"];
    out << "  depth maps read: " << d["maps_read"].get<int>() << " (unreadable "
        << d["maps_unreadable"].get<int>() << ")";
    if (d.contains("mean_valid_pixel_fraction")) {
      out << ", valid pixels " << Fixed(100.0 * d["mean_valid_pixel_fraction"].get<double>(), 1)
          << "%";
    }
    if (d.contains("depth_range_m")) {
      out << ", depth " << Fixed(d["depth_range_m"][0].get<double>(), 2) << ".."
          << Fixed(d["depth_range_m"][1].get<double>(), 2) << " m";
    }
    out << "\n";
  }
}

}  // namespace

void DatasetInfoOptions::Check() const {
  CheckOption(!dataset.empty(), "--dataset is required");
  CheckOption(max_depth_maps >= 0, "--max-depth-maps must be >= 0");
  CheckOption(json.empty() || !fs::is_directory(json), "--json must name a file, not a folder");
  CheckOption(write_geo_origin.empty() || !fs::is_directory(write_geo_origin),
              "--write-geo-origin must name a file, not a folder");
}

void AddDatasetInfoOptions(CLI::App& app, DatasetInfoOptions* o) {
  app.add_option("--dataset,dataset", o->dataset,
                 "dataset root (mapping/ + query/ kaptures, or one kapture)")
      ->required();
  AddDatasetPartOptions(app, &o->parts);
  app.add_option("--json", o->json, "also write the summary as JSON to this file");
  app.add_option("--write-geo-origin", o->write_geo_origin,
                 "write the geo origin the stages use (file, --geo-origin or derived from GNSS) "
                 "to this geo_origin.json; nothing when the dataset has none");
  app.add_flag("--skip-file-check", o->skip_file_check,
               "do not check that every record's file exists (faster on huge datasets)");
  app.add_flag("--depth-stats", o->depth_stats, "read depth maps: valid-pixel fraction and range");
  app.add_option("--max-depth-maps", o->max_depth_maps,
                 "with --depth-stats, read at most this many maps per part (0 = all)")
      ->capture_default_str();
}

nlohmann::json SummarizeKapture(const Kapture& kapture, const fs::path& root,
                                const std::optional<GeoOrigin>& origin,
                                const DatasetInfoOptions& options) {
  nlohmann::json part;
  part["root"] = root.string();
  part["kapture_version"] = kapture.version;
  std::map<std::string, int> types;
  nlohmann::json cameras = nlohmann::json::array();
  for (const auto& [id, sensor] : kapture.sensors) {
    ++types[sensor.type];
    if (sensor.type != "camera" && sensor.type != "depth") continue;
    nlohmann::json camera = {{"id", id},
                             {"type", sensor.type},
                             {"model", sensor.params.empty() ? "" : sensor.params[0]}};
    if (sensor.camera) {
      camera["width"] = sensor.camera->width;
      camera["height"] = sensor.camera->height;
      camera["params"] = sensor.camera->params;
    }
    cameras.push_back(camera);
  }
  part["sensor_types"] = types;
  part["cameras"] = cameras;

  int with_pose = 0, with_gnss = 0, with_depth = 0;
  Bounds centres(3);
  for (const KaptureRecord& image : kapture.records_camera) {
    if (auto pose = kapture.SensorFromWorld(image.timestamp, image.device_id)) {
      ++with_pose;
      const Eigen::Vector3d c = CameraCenter(*pose);
      centres.Add({c.x(), c.y(), c.z()});
    }
    if (kapture.GnssForImage(image)) ++with_gnss;
    if (kapture.DepthForImage(image)) ++with_depth;
  }
  Bounds latlon(2), local(3);
  bool gnss_wgs84 = true;
  for (const auto& [id, sensor] : kapture.sensors) {
    if (sensor.type == "gnss" && !sensor.params.empty() && sensor.params[0] != "EPSG:4326")
      gnss_wgs84 = false;
  }
  for (const KaptureGnssRecord& g : kapture.records_gnss) {
    latlon.Add({g.y, g.x});
    if (origin && gnss_wgs84) {
      const Eigen::Vector3d p = origin->LocalFromWgs84({g.y, g.x, g.z});
      local.Add({p.x(), p.y(), p.z()});
    }
  }
  part["counts"] = {{"images", kapture.records_camera.size()},
                    {"images_with_pose", with_pose},
                    {"images_with_gnss", with_gnss},
                    {"images_with_depth", with_depth},
                    {"records_camera", kapture.records_camera.size()},
                    {"records_depth", kapture.records_depth.size()},
                    {"records_gnss", kapture.records_gnss.size()},
                    {"trajectories", kapture.trajectories.size()},
                    {"rigs", kapture.rigs.size()}};
  part["camera_centre_bounds"] = centres.ToJson();
  part["gnss_latlon_bounds"] = latlon.ToJson();
  if (origin && gnss_wgs84) part["gnss_local_bounds"] = local.ToJson();

  if (!options.skip_file_check) {
    int missing = 0;
    nlohmann::json first = nlohmann::json::array();
    for (const auto* records : {&kapture.records_camera, &kapture.records_depth}) {
      for (const KaptureRecord& r : *records) {
        if (fs::exists(RecordsDataDir(root) / r.path)) continue;
        if (missing++ < 5) first.push_back(r.path);
      }
    }
    part["missing_files"] = {{"count", missing}, {"first", first}};
  }
  if (options.depth_stats && !kapture.records_depth.empty()) {
    part["depth_stats"] = DepthStats(kapture, root, options);
  }
  return part;
}

nlohmann::json SummarizeDataset(const KaptureDataset& dataset, const DatasetInfoOptions& options) {
  nlohmann::json summary;
  summary["dataset"] = dataset.root.string();
  if (dataset.geo_origin) {
    const GeoOrigin& o = *dataset.geo_origin;
    const LatLonAlt wgs84 = o.Wgs84FromLocal(Eigen::Vector3d::Zero());
    summary["geo_origin"] = {{"utm", ToString({o.zone, o.northern, o.easting_m, o.northing_m})},
                             {"latitude_deg", wgs84.latitude_deg},
                             {"longitude_deg", wgs84.longitude_deg},
                             {"altitude_m", o.altitude_m},
                             {"source", NameOf(GeoOriginSources(), dataset.geo_origin_source)}};
  }
  summary["mapping"] =
      SummarizeKapture(dataset.mapping, dataset.MappingRoot(), dataset.geo_origin, options);
  if (dataset.query) {
    summary["query"] =
        SummarizeKapture(*dataset.query, dataset.QueryRoot(), dataset.geo_origin, options);
  }
  return summary;
}

std::string FormatDatasetSummary(const nlohmann::json& summary) {
  std::ostringstream out;
  out << "dataset " << summary["dataset"].get<std::string>() << "\n";
  if (summary.contains("geo_origin")) {
    const auto& o = summary["geo_origin"];
    out << "geo origin: UTM " << o["utm"].get<std::string>() << " (lat "
        << Fixed(o["latitude_deg"].get<double>(), 7) << ", lon "
        << Fixed(o["longitude_deg"].get<double>(), 7) << ", alt "
        << Fixed(o["altitude_m"].get<double>(), 2) << " m)";
    const std::string source = o.value("source", "file");
    if (source == "derived") out << ", derived from the GNSS records (no geo_origin.json)";
    if (source == "override") out << ", from --geo-origin";
    out << "\n";
  } else {
    out << "geo origin: none (world frame is not geo-registered)\n";
  }
  FormatPart("mapping (database):", summary["mapping"], out);
  if (summary.contains("query")) {
    FormatPart("query:", summary["query"], out);
  } else {
    out << "query: none\n";
  }
  return out.str();
}

int RunDatasetInfo(const DatasetInfoOptions& options, const nlohmann::json& resolved_options) {
  Provenance provenance("vloc-dataset-info", resolved_options);
  const KaptureDataset dataset = ReadKaptureDataset(options.dataset, options.parts);
  provenance.AddInput(options.dataset);
  const nlohmann::json summary = SummarizeDataset(dataset, options);
  std::cout << FormatDatasetSummary(summary) << std::flush;
  if (!options.json.empty()) {
    WriteJsonArtifact(options.json, kDatasetInfoFormat, summary);
    provenance.AddOutput(options.json);
    provenance.SetCount("images_mapping", dataset.mapping.records_camera.size());
    provenance.SetCount("images_query", dataset.query ? dataset.query->records_camera.size() : 0);
    provenance.WriteFor(options.json);
  }
  if (!options.write_geo_origin.empty()) {
    if (dataset.geo_origin) {
      WriteGeoOrigin(options.write_geo_origin, *dataset.geo_origin);
      VLOC_LOG(Info) << "geo origin (" << NameOf(GeoOriginSources(), dataset.geo_origin_source)
                     << ") written to " << options.write_geo_origin.string();
    } else {
      std::error_code ec;
      fs::remove(options.write_geo_origin, ec);  // a stale one would name a frame the data lacks
      VLOC_LOG(Info) << "no geo origin (no geo_origin.json, no GNSS records): "
                     << options.write_geo_origin.string() << " not written";
    }
  }
  return kExitOk;
}

}  // namespace vloc
