#pragma once
// kapture 1.1 datasets (https://github.com/naver/kapture, kapture_format.adoc): the sensor
// part that localization needs — sensors.txt, rigs.txt, trajectories.txt,
// records_camera.txt, records_depth.txt, records_gnss.txt. Other files are left alone.
//
// Conventions kept from the spec:
//  - text: first line "# kapture format: 1.1" (the version is read from sensors.txt; 1.0 and
//    1.1 are accepted), comma-separated values with spaces around commas ignored, '#' lines
//    and blank lines skipped;
//  - trajectories are device_from_world (world -> device, as COLMAP);
//  - rigs.txt poses are sensor_from_rig ("from rig to sensor");
//  - record paths are relative to <root>/sensors/records_data/ and are the image keys used by
//    every other artifact (features, pairs, poses);
//  - GNSS x, y, z with EPSG:4326 are longitude, latitude (degrees), altitude (metres).
//
// A localization dataset (KaptureDataset) is a folder with mapping/ (the database) and
// query/ kaptures, as kapture-localization lays them out, plus vloc's geo_origin.json
// (docs/FORMATS.md) when the world frame is geo-registered.

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "common/camera/camera.h"
#include "common/camera/equirectangular.h"
#include "common/geo/utm.h"
#include "common/geometry/pose.h"
#include "common/util/names.h"

namespace vloc {

struct KaptureSensor {
  std::string id;
  std::string name;                 // may be empty
  std::string type;                 // camera, depth, gnss, lidar, wifi, ...
  std::vector<std::string> params;  // as in the file, after the type
  // For camera/depth sensors whose model vloc supports (camera.h); nullopt otherwise.
  std::optional<Camera> camera;
  // For camera sensors with a spherical model (EQUIRECTANGULAR / SPHERICAL, w, h;
  // common/camera/equirectangular.h); nullopt otherwise. Written back as its raw params.
  std::optional<EquirectangularCamera> spherical;
};

struct KaptureRecord {
  uint64_t timestamp = 0;
  std::string device_id;
  std::string path;  // relative to sensors/records_data/
};

struct KaptureGnssRecord {
  uint64_t timestamp = 0;
  std::string device_id;
  double x = 0, y = 0, z = 0;  // EPSG:4326: longitude deg, latitude deg, altitude m
  uint64_t utc = 0;            // 0 if not available
  double dop = 0;              // 0 if not available
};

// kapture's records_accelerometer.txt: the specific force in the accelerometer's frame, m/s^2.
// At rest it points up (the reaction to gravity), which is what vloc uses it for.
struct KaptureAccelerometerRecord {
  uint64_t timestamp = 0;
  std::string device_id;
  double x = 0, y = 0, z = 0;
};

using TrajectoryKey = std::pair<uint64_t, std::string>;  // (timestamp, device_id)

struct Kapture {
  std::string version = "1.1";
  std::map<std::string, KaptureSensor> sensors;
  std::map<std::string, std::map<std::string, Rigid3d>> rigs;  // rig -> sensor -> sensor_from_rig
  std::map<TrajectoryKey, Rigid3d> trajectories;               // device_from_world
  std::vector<KaptureRecord> records_camera;
  std::vector<KaptureRecord> records_depth;
  std::vector<KaptureGnssRecord> records_gnss;
  std::vector<KaptureAccelerometerRecord> records_accelerometer;

  // sensor_from_world at a timestamp: the sensor's own trajectory, or its rig's composed with
  // the rig calibration. nullopt if neither is known.
  std::optional<Rigid3d> SensorFromWorld(uint64_t timestamp, const std::string& sensor_id) const;
  // The camera record for an image path, or nullptr.
  const KaptureRecord* FindImage(const std::string& image_path) const;
  // Camera of a sensor; throws Error if missing or of an unsupported model.
  const Camera& CameraOf(const std::string& sensor_id) const;
  // Image path -> its sensor's camera, or nullptr where the model is unsupported; built once
  // per lookup table (pointers into `sensors`, valid while the Kapture lives).
  std::map<std::string, const Camera*> CamerasByImage() const;
  // Image path -> its sensor's spherical camera, for the images of spherical sensors only.
  std::map<std::string, const EquirectangularCamera*> SphericalCamerasByImage() const;
  // Throws Error naming the first panorama where any image is spherical (for the stages built
  // on perspective models: COLMAP 3.8 has no spherical camera).
  void RefusePanoramas() const;
  // Rig id containing the sensor, or empty.
  std::string RigOf(const std::string& sensor_id) const;
  // The depth record taken with an image: same timestamp, and the depth sensor is the
  // image's sensor or shares its rig. nullptr if none.
  const KaptureRecord* DepthForImage(const KaptureRecord& image) const;
  // The GNSS record at the image's timestamp from a GNSS sensor of the same rig (or any
  // GNSS sensor if the camera has no rig). nullptr if none.
  const KaptureGnssRecord* GnssForImage(const KaptureRecord& image) const;
  // Per image path, the up direction (unit) in its camera frame from the accelerometer record
  // taken with it: same timestamp, an accelerometer of the image's rig (the rig calibration
  // turns it into the camera frame), or, for a camera in no rig, an accelerometer in no rig,
  // taken as aligned with the camera (phone datasets without rigs.txt). Readings whose
  // magnitude is not within 20% of g (the device was accelerating) are left out and counted
  // in `*rejected`.
  std::map<std::string, Eigen::Vector3d> UpInCameraByImage(int* rejected = nullptr) const;

  // Indexes records_depth and records_gnss by timestamp, so the two lookups above cost
  // O(records at that timestamp) instead of a scan of all records. ReadKapture builds it;
  // after adding records by hand, call it again (until then the lookups scan, still correct).
  void BuildIndex();

 private:
  // Record positions per timestamp, in file order; valid while the sizes match.
  std::map<uint64_t, std::vector<size_t>> depth_by_time_, gnss_by_time_;
  size_t indexed_depth_ = static_cast<size_t>(-1), indexed_gnss_ = static_cast<size_t>(-1);
  std::vector<size_t> DepthAt(uint64_t timestamp) const;
  std::vector<size_t> GnssAt(uint64_t timestamp) const;
};

// Reads <root>/sensors/*.txt. Throws FormatError with file and line for malformed lines,
// unknown versions and dangling references (a record whose device is not in sensors.txt).
Kapture ReadKapture(const std::filesystem::path& root);
// Writes the files that have content (sensors.txt always), each atomically.
void WriteKapture(const std::filesystem::path& root, const Kapture& kapture);
std::filesystem::path RecordsDataDir(const std::filesystem::path& root);

// Which folders of a dataset hold its database and its queries. kapture-localization's layout
// is mapping/ + query/; real datasets also come as mapping/ + query_day/ + query_night/
// (Aachen), or with training/ or other parts (vloc-* --mapping-part, --query-part).
struct DatasetParts {
  std::string mapping = "mapping";
  // Empty: query/ if it is a kapture, else the only query_* kapture; several query_* are an
  // error that lists them.
  std::string query;
  // A geo_origin.json to use instead of <root>/geo_origin.json or the derived one (--geo-origin).
  std::filesystem::path geo_origin;
};

// Where a dataset's geo origin came from.
enum class GeoOriginSource { kNone, kFile, kOverride, kDerived };
const NameTable<GeoOriginSource>& GeoOriginSources();  // none, file, override, derived

struct KaptureDataset {
  std::filesystem::path root;
  DatasetParts parts;            // as resolved: both names set (query empty without a query part)
  Kapture mapping;               // the database
  std::optional<Kapture> query;  // absent for a mapping-only dataset
  std::optional<GeoOrigin> geo_origin;
  GeoOriginSource geo_origin_source = GeoOriginSource::kNone;

  std::filesystem::path MappingRoot() const;
  std::filesystem::path QueryRoot() const;
};

// Reads <root>/<parts.mapping>, the query part (DatasetParts) and the geo origin: parts.geo_origin
// if given, else <root>/geo_origin.json if present, else — when the kaptures have GNSS records —
// one derived from them (DeriveGeoOrigin; logged, so a real kapture dataset with GNSS and no
// vloc file is placed by its GNSS, never silently by its trajectories). With an origin, mapping
// images whose GNSS and trajectory positions disagree (median over the images with both above
// kGnssTrajectoryWarnM) are reported in a warning: geotags come from GNSS. A <root> that is
// itself a kapture (has sensors/) is read as mapping-only. A part named but absent is an error
// naming the kaptures the folder has.
KaptureDataset ReadKaptureDataset(const std::filesystem::path& root,
                                  const DatasetParts& parts = {});
// Writes <root>/mapping, <root>/query and <root>/geo_origin.json.
void WriteKaptureDataset(const KaptureDataset& dataset);

// The database or the query part, by name (--part of vloc-extract and vloc-convert).
enum class DatasetPart { kMapping, kQuery };
const NameTable<DatasetPart>& DatasetPartNames();  // mapping, query

// Sorted, unique image keys (record paths) of a dataset part, and the folder they are
// relative to. Throws Error if the dataset has no such part.
std::vector<std::string> DatasetImages(const std::filesystem::path& dataset,
                                       const DatasetParts& parts, DatasetPart part,
                                       std::filesystem::path* records_root);

// Where an image was taken, in the local world frame — the one rule every stage uses for
// database geotags (the GPS prior of vloc-retrieve, the selection of vloc-local-reconstruct,
// the geotags vloc-geo-register aligns to):
//   1. its GNSS record (GnssForImage), placed in the local frame by the geo origin — what a
//      geotagged collection provides, and what geo-registration is defined against
//      (thesis Sec. 3.4.3);
//   2. else, when `use_trajectory`, the camera centre of its trajectory pose (SensorFromWorld);
//   3. else none.
// A GNSS record without a geo origin cannot be placed, so rule 2 applies to it; a dataset read
// by ReadKaptureDataset has an origin whenever it has GNSS records (derived if need be).
// Queries use GNSS only (`use_trajectory` false): their trajectories are the reference.
enum class PositionSource { kGnss, kTrajectory };
struct ImagePosition {
  Eigen::Vector3d local;  // x east, y north, z up, metres
  PositionSource source = PositionSource::kGnss;
};
std::optional<ImagePosition> PositionOfImage(const Kapture& kapture, const KaptureRecord& image,
                                             const std::optional<GeoOrigin>& origin,
                                             bool use_trajectory = true);

// The origin of a dataset without geo_origin.json: the standard UTM zone of the GNSS records'
// mean latitude/longitude, easting and northing of that mean rounded to 100 m, altitude the
// records' median rounded to 1 m — deterministic, so every stage derives the same frame.
// nullopt without records; throws Error naming the record outside UTM's domain.
std::optional<GeoOrigin> DeriveGeoOrigin(const std::vector<const KaptureGnssRecord*>& records);
inline constexpr double kGnssTrajectoryWarnM = 20.0;

// geo_origin.json (format "vloc.geo_origin", version 1).
GeoOrigin ReadGeoOrigin(const std::filesystem::path& path);
void WriteGeoOrigin(const std::filesystem::path& path, const GeoOrigin& origin);

}  // namespace vloc
