#include "common/io/kapture.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <sstream>

#include "common/io/format.h"
#include "common/util/atomic_file.h"
#include "common/util/error.h"
#include "common/util/logging.h"
#include "common/util/text.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

const char kVersionPrefix[] = "# kapture format:";

fs::path SensorsDir(const fs::path& root) { return root / "sensors"; }

// Reads the version line (if any) and returns the data lines split as CSV.
class KaptureFileReader {
 public:
  explicit KaptureFileReader(const fs::path& path) : reader_(path) {}

  // Returns the version from the first line, or "" if the first line is no version line.
  std::string ReadVersion() {
    std::string line;
    if (!reader_.Next(&line)) return "";
    const std::string trimmed = Trim(line);
    if (StartsWith(trimmed, kVersionPrefix))
      return Trim(trimmed.substr(sizeof(kVersionPrefix) - 1));
    pending_ = trimmed.empty() || trimmed[0] == '#' ? "" : line;
    has_pending_ = !pending_.empty();
    return "";
  }

  bool Next(std::vector<std::string>* fields) {
    std::string line;
    if (has_pending_) {
      has_pending_ = false;
      line = pending_;
    } else if (!reader_.NextData(&line)) {
      return false;
    }
    *fields = SplitCsv(line);
    return true;
  }

  void ExpectFields(const std::vector<std::string>& fields, size_t count, const char* syntax) {
    if (fields.size() != count) {
      reader_.Fail("expected " + std::to_string(count) + " fields (" + syntax + "), got " +
                   std::to_string(fields.size()));
    }
  }

  // Empty fields are what kapture's own reader accepts as "no rotation" (all four quaternion
  // fields empty: identity) and "no translation" (all three empty: zero).
  Rigid3d ParsePose(const std::vector<std::string>& f, size_t first) {
    double v[7] = {1, 0, 0, 0, 0, 0, 0};
    static const char* kNames[] = {"qw", "qx", "qy", "qz", "tx", "ty", "tz"};
    auto all_empty = [&](int from, int to) {
      for (int i = from; i < to; ++i)
        if (!f[first + i].empty()) return false;
      return true;
    };
    const bool no_rotation = all_empty(0, 4), no_translation = all_empty(4, 7);
    for (int i = 0; i < 7; ++i) {
      if ((i < 4 && no_rotation) || (i >= 4 && no_translation)) continue;
      v[i] = reader_.ParseDouble(f[first + i], kNames[i]);
    }
    try {
      return Rigid3d(QuaternionFromWxyz(v[0], v[1], v[2], v[3]), Eigen::Vector3d(v[4], v[5], v[6]));
    } catch (const Error& e) {
      reader_.Fail(e.what());
    }
  }

  LineReader& lines() { return reader_; }

 private:
  LineReader reader_;
  std::string pending_;
  bool has_pending_ = false;
};

void CheckVersion(const fs::path& path, const std::string& version) {
  if (version.empty()) {
    throw FormatError(path.string(), 1, "missing '# kapture format: 1.1' header line");
  }
  if (version != "1.0" && version != "1.1") {
    throw FormatError(path.string(), 1,
                      "kapture format " + version +
                          " is not supported (vloc reads 1.0 and 1.1); convert the dataset with "
                          "kapture's upgrade tool or re-export it as 1.1");
  }
}

std::optional<Camera> ParseCamera(KaptureFileReader& file, const std::vector<std::string>& params) {
  if (params.size() < 3) file.lines().Fail("camera sensor needs model, width, height");
  CameraModelId model;
  try {
    model = CameraModelFromName(params[0]);
  } catch (const Error&) {
    return std::nullopt;  // e.g. THIN_PRISM_FISHEYE: kept as raw params, unusable as a camera
  }
  const int64_t width = file.lines().ParseInt(params[1], "width");
  const int64_t height = file.lines().ParseInt(params[2], "height");
  std::vector<double> values;
  for (size_t i = 3; i < params.size(); ++i)
    values.push_back(file.lines().ParseDouble(params[i], "camera parameter"));
  try {
    return Camera::Create(model, static_cast<int>(width), static_cast<int>(height), values);
  } catch (const Error& e) {
    file.lines().Fail(e.what());
  }
}

void ReadSensors(const fs::path& path, Kapture* kapture) {
  KaptureFileReader file(path);
  const std::string version = file.ReadVersion();
  CheckVersion(path, version);
  kapture->version = version;
  std::vector<std::string> f;
  while (file.Next(&f)) {
    if (f.size() < 3)
      file.ExpectFields(f, 3, "sensor_device_id, name, sensor_type, [sensor_params]+");
    KaptureSensor sensor;
    sensor.id = f[0];
    sensor.name = f[1];
    sensor.type = f[2];
    if (sensor.id.empty()) file.lines().Fail("empty sensor_device_id");
    sensor.params.assign(f.begin() + 3, f.end());
    if (sensor.type == "camera" || sensor.type == "depth")
      sensor.camera = ParseCamera(file, sensor.params);
    if (sensor.type == "camera" && !sensor.params.empty()) {
      try {
        sensor.spherical = EquirectangularCamera::FromModel(
            sensor.params[0], {sensor.params.begin() + 1, sensor.params.end()});
      } catch (const Error& e) {
        file.lines().Fail(e.what());
      }
    }
    if (kapture->sensors.count(sensor.id))
      file.lines().Fail("duplicate sensor '" + sensor.id + "'");
    kapture->sensors[sensor.id] = sensor;
  }
}

// Files other than sensors.txt: the version line is optional; if present it must be valid.
void ReadOptionalVersion(KaptureFileReader& file, const fs::path& path) {
  const std::string version = file.ReadVersion();
  if (!version.empty()) CheckVersion(path, version);
}

void ReadRigs(const fs::path& path, Kapture* kapture) {
  KaptureFileReader file(path);
  ReadOptionalVersion(file, path);
  std::vector<std::string> f;
  while (file.Next(&f)) {
    file.ExpectFields(f, 9, "rig_device_id, sensor_device_id, qw, qx, qy, qz, tx, ty, tz");
    if (kapture->sensors.count(f[0]))
      file.lines().Fail("rig id '" + f[0] + "' is also a sensor id");
    if (!kapture->sensors.count(f[1])) {
      // Real datasets list rig members they do not ship (kapture's reader keeps them): keep it,
      // say so once per sensor; records of it would still be refused.
      static std::set<std::string> warned;
      if (warned.insert(path.string() + "|" + f[1]).second) {
        VLOC_LOG(Warning) << path.string() << ":" << file.lines().line_number() << ": rig sensor '"
                          << f[1] << "' is not in sensors.txt (kept)";
      }
    }
    kapture->rigs[f[0]][f[1]] = file.ParsePose(f, 2);
  }
}

void ReadTrajectories(const fs::path& path, Kapture* kapture) {
  KaptureFileReader file(path);
  ReadOptionalVersion(file, path);
  std::vector<std::string> f;
  int64_t dropped = 0;
  while (file.Next(&f)) {
    file.ExpectFields(f, 9, "timestamp, device_id, qw, qx, qy, qz, tx, ty, tz");
    const uint64_t timestamp = file.lines().ParseUint64(f[0], "timestamp");
    if (!kapture->sensors.count(f[1]) && !kapture->rigs.count(f[1])) {
      // A pose of a device nothing refers to (kapture's reader loads it): dropped, counted.
      ++dropped;
      continue;
    }
    kapture->trajectories[{timestamp, f[1]}] = file.ParsePose(f, 2);
  }
  if (dropped > 0) {
    VLOC_LOG(Warning) << path.string() << ": " << dropped
                      << " poses of devices in neither sensors.txt nor rigs.txt ignored";
  }
}

void ReadRecords(const fs::path& path, const Kapture& kapture, const char* syntax,
                 std::vector<KaptureRecord>* records) {
  KaptureFileReader file(path);
  ReadOptionalVersion(file, path);
  std::vector<std::string> f;
  while (file.Next(&f)) {
    file.ExpectFields(f, 3, syntax);
    KaptureRecord record;
    record.timestamp = file.lines().ParseUint64(f[0], "timestamp");
    record.device_id = f[1];
    record.path = f[2];
    if (!kapture.sensors.count(record.device_id)) {
      file.lines().Fail("device '" + record.device_id + "' is not in sensors.txt");
    }
    if (record.path.empty()) file.lines().Fail("empty path");
    records->push_back(record);
  }
}

void ReadGnss(const fs::path& path, Kapture* kapture) {
  KaptureFileReader file(path);
  ReadOptionalVersion(file, path);
  std::vector<std::string> f;
  while (file.Next(&f)) {
    file.ExpectFields(f, 7, "timestamp, device_id, x, y, z, utc, dop");
    KaptureGnssRecord r;
    r.timestamp = file.lines().ParseUint64(f[0], "timestamp");
    r.device_id = f[1];
    if (!kapture->sensors.count(r.device_id)) {
      file.lines().Fail("device '" + r.device_id + "' is not in sensors.txt");
    }
    r.x = file.lines().ParseDouble(f[2], "x");
    r.y = file.lines().ParseDouble(f[3], "y");
    r.z = file.lines().ParseDouble(f[4], "z");
    r.utc = file.lines().ParseUint64(f[5], "utc");
    r.dop = file.lines().ParseDouble(f[6], "dop");
    kapture->records_gnss.push_back(r);
  }
}

void ReadAccelerometer(const fs::path& path, Kapture* kapture) {
  KaptureFileReader file(path);
  ReadOptionalVersion(file, path);
  std::vector<std::string> f;
  while (file.Next(&f)) {
    file.ExpectFields(f, 5, "timestamp, device_id, x_acc, y_acc, z_acc");
    KaptureAccelerometerRecord r;
    r.timestamp = file.lines().ParseUint64(f[0], "timestamp");
    r.device_id = f[1];
    if (!kapture->sensors.count(r.device_id)) {
      file.lines().Fail("device '" + r.device_id + "' is not in sensors.txt");
    }
    r.x = file.lines().ParseDouble(f[2], "x_acc");
    r.y = file.lines().ParseDouble(f[3], "y_acc");
    r.z = file.lines().ParseDouble(f[4], "z_acc");
    kapture->records_accelerometer.push_back(r);
  }
}

std::string Join(const std::vector<std::string>& fields) {
  std::string out;
  for (size_t i = 0; i < fields.size(); ++i) out += (i ? ", " : "") + fields[i];
  return out;
}

std::string PoseFields(const Rigid3d& pose) {
  const auto q = QuaternionToWxyz(pose.rotation);
  return Join({FormatDouble(q[0]), FormatDouble(q[1]), FormatDouble(q[2]), FormatDouble(q[3]),
               FormatDouble(pose.translation.x()), FormatDouble(pose.translation.y()),
               FormatDouble(pose.translation.z())});
}

void WriteKaptureFile(const fs::path& path, const char* columns,
                      const std::vector<std::string>& lines) {
  WriteTextFileAtomic(path, [&](std::ostream& out) {
    out << kVersionPrefix << " 1.1\n# " << columns << "\n";
    for (const std::string& line : lines) out << line << "\n";
  });
}

void CheckWritable(const std::string& value, const char* what) {
  if (value.find(',') != std::string::npos || value.find('\n') != std::string::npos) {
    throw Error(std::string("kapture ") + what + " '" + value + "' contains a comma or newline");
  }
}

}  // namespace

fs::path RecordsDataDir(const fs::path& root) { return SensorsDir(root) / "records_data"; }

Kapture ReadKapture(const fs::path& root) {
  const fs::path dir = SensorsDir(root);
  Kapture kapture;
  std::error_code ec;
  if (!fs::is_regular_file(dir / "sensors.txt", ec)) {
    throw Error(root.string() + ": not a kapture dataset (no sensors/sensors.txt)");
  }
  ReadSensors(dir / "sensors.txt", &kapture);
  if (fs::exists(dir / "rigs.txt")) ReadRigs(dir / "rigs.txt", &kapture);
  if (fs::exists(dir / "trajectories.txt")) ReadTrajectories(dir / "trajectories.txt", &kapture);
  if (fs::exists(dir / "records_camera.txt")) {
    ReadRecords(dir / "records_camera.txt", kapture, "timestamp, device_id, image_path",
                &kapture.records_camera);
  }
  if (fs::exists(dir / "records_depth.txt")) {
    ReadRecords(dir / "records_depth.txt", kapture, "timestamp, device_id, depth_map_path",
                &kapture.records_depth);
  }
  if (fs::exists(dir / "records_gnss.txt")) ReadGnss(dir / "records_gnss.txt", &kapture);
  if (fs::exists(dir / "records_accelerometer.txt"))
    ReadAccelerometer(dir / "records_accelerometer.txt", &kapture);
  kapture.BuildIndex();
  return kapture;
}

void WriteKapture(const fs::path& root, const Kapture& kapture) {
  const fs::path dir = SensorsDir(root);
  std::vector<std::string> lines;
  for (const auto& [id, sensor] : kapture.sensors) {
    CheckWritable(id, "sensor id");
    CheckWritable(sensor.name, "sensor name");
    std::vector<std::string> fields = {id, sensor.name, sensor.type};
    if (sensor.camera) {
      const Camera& c = *sensor.camera;
      fields.push_back(c.ModelName());
      fields.push_back(std::to_string(c.width));
      fields.push_back(std::to_string(c.height));
      for (double p : c.params) fields.push_back(FormatDouble(p));
    } else {
      fields.insert(fields.end(), sensor.params.begin(), sensor.params.end());
    }
    lines.push_back(Join(fields));
  }
  WriteKaptureFile(dir / "sensors.txt", "sensor_device_id, name, sensor_type, [sensor_params]+",
                   lines);

  if (!kapture.rigs.empty()) {
    lines.clear();
    for (const auto& [rig, sensors] : kapture.rigs) {
      for (const auto& [sensor, pose] : sensors)
        lines.push_back(Join({rig, sensor, PoseFields(pose)}));
    }
    WriteKaptureFile(dir / "rigs.txt",
                     "rig_device_id, sensor_device_id, qw, qx, qy, qz, tx, ty, tz", lines);
  }
  if (!kapture.trajectories.empty()) {
    lines.clear();
    for (const auto& [key, pose] : kapture.trajectories) {
      lines.push_back(Join({std::to_string(key.first), key.second, PoseFields(pose)}));
    }
    WriteKaptureFile(dir / "trajectories.txt", "timestamp, device_id, qw, qx, qy, qz, tx, ty, tz",
                     lines);
  }
  auto write_records = [&](const std::vector<KaptureRecord>& records, const char* file,
                           const char* columns) {
    if (records.empty()) return;
    lines.clear();
    for (const KaptureRecord& r : records) {
      CheckWritable(r.path, "record path");
      lines.push_back(Join({std::to_string(r.timestamp), r.device_id, r.path}));
    }
    WriteKaptureFile(dir / file, columns, lines);
  };
  write_records(kapture.records_camera, "records_camera.txt", "timestamp, device_id, image_path");
  write_records(kapture.records_depth, "records_depth.txt", "timestamp, device_id, depth_map_path");
  if (!kapture.records_gnss.empty()) {
    lines.clear();
    for (const KaptureGnssRecord& r : kapture.records_gnss) {
      lines.push_back(
          Join({std::to_string(r.timestamp), r.device_id, FormatDouble(r.x), FormatDouble(r.y),
                FormatDouble(r.z), std::to_string(r.utc), FormatDouble(r.dop)}));
    }
    WriteKaptureFile(dir / "records_gnss.txt", "timestamp, device_id, x, y, z, utc, dop", lines);
  }
  if (!kapture.records_accelerometer.empty()) {
    lines.clear();
    for (const KaptureAccelerometerRecord& r : kapture.records_accelerometer) {
      lines.push_back(Join({std::to_string(r.timestamp), r.device_id, FormatDouble(r.x),
                            FormatDouble(r.y), FormatDouble(r.z)}));
    }
    WriteKaptureFile(dir / "records_accelerometer.txt", "timestamp, device_id, x_acc, y_acc, z_acc",
                     lines);
  }
}

std::map<std::string, Eigen::Vector3d> Kapture::UpInCameraByImage(int* rejected) const {
  constexpr double kG = 9.80665;
  std::multimap<uint64_t, const KaptureAccelerometerRecord*> by_time;
  for (const KaptureAccelerometerRecord& r : records_accelerometer)
    by_time.emplace(r.timestamp, &r);
  std::multimap<std::string, std::string> rigs_of;  // sensor -> its rigs (may be several)
  for (const auto& [rig, sensors] : rigs)
    for (const auto& [sensor, pose] : sensors) rigs_of.emplace(sensor, rig);
  std::map<std::string, Eigen::Vector3d> up;
  int bad = 0;
  for (const KaptureRecord& image : records_camera) {
    const auto [first, last] = by_time.equal_range(image.timestamp);
    if (first == last) continue;
    // The first accelerometer record at the image's timestamp that shares a rig with its
    // camera (no trajectory needed: the database may have positions from GNSS only), or, for
    // a camera in no rig, one in no rig.
    const auto [rig_first, rig_last] = rigs_of.equal_range(image.device_id);
    const KaptureAccelerometerRecord* a = nullptr;
    const std::map<std::string, Rigid3d>* rig = nullptr;
    for (auto it = first; it != last && !a; ++it) {
      const std::string& device = it->second->device_id;
      if (rig_first == rig_last) {
        if (!rigs_of.count(device)) a = it->second;
        continue;
      }
      for (auto r = rig_first; r != rig_last && !a; ++r) {
        const auto& sensors = rigs.at(r->second);
        if (sensors.count(device)) a = it->second, rig = &sensors;
      }
    }
    if (!a) continue;
    Eigen::Vector3d reading(a->x, a->y, a->z);
    const double g = reading.norm();
    if (!(std::abs(g - kG) <= 0.2 * kG)) {
      ++bad;
      continue;
    }
    reading /= g;
    if (rig) {  // accelerometer frame -> rig -> camera (rigs hold sensor_from_rig)
      const Eigen::Quaterniond& cam_from_rig = rig->at(image.device_id).rotation;
      const Eigen::Quaterniond& accel_from_rig = rig->at(a->device_id).rotation;
      reading = cam_from_rig * (accel_from_rig.conjugate() * reading);
    }
    up[image.path] = reading;
  }
  if (rejected) *rejected = bad;
  return up;
}

std::optional<Rigid3d> Kapture::SensorFromWorld(uint64_t timestamp,
                                                const std::string& sensor_id) const {
  auto it = trajectories.find({timestamp, sensor_id});
  if (it != trajectories.end()) return it->second;
  for (const auto& [rig, sensors] : rigs) {
    auto sensor = sensors.find(sensor_id);
    if (sensor == sensors.end()) continue;
    auto rig_pose = trajectories.find({timestamp, rig});
    if (rig_pose != trajectories.end()) return sensor->second * rig_pose->second;
  }
  return std::nullopt;
}

const KaptureRecord* Kapture::FindImage(const std::string& image_path) const {
  for (const KaptureRecord& record : records_camera) {
    if (record.path == image_path) return &record;
  }
  return nullptr;
}

const Camera& Kapture::CameraOf(const std::string& sensor_id) const {
  auto it = sensors.find(sensor_id);
  if (it == sensors.end()) throw Error("sensor '" + sensor_id + "' is not in sensors.txt");
  if (!it->second.camera) {
    throw Error("sensor '" + sensor_id + "' has no camera model vloc supports (" +
                (it->second.params.empty() ? std::string("none") : it->second.params[0]) + ")");
  }
  return *it->second.camera;
}

std::map<std::string, const Camera*> Kapture::CamerasByImage() const {
  std::map<std::string, const Camera*> out;
  for (const KaptureRecord& r : records_camera) {
    auto s = sensors.find(r.device_id);
    out[r.path] = s != sensors.end() && s->second.camera ? &*s->second.camera : nullptr;
  }
  return out;
}

std::map<std::string, const EquirectangularCamera*> Kapture::SphericalCamerasByImage() const {
  std::map<std::string, const EquirectangularCamera*> out;
  for (const KaptureRecord& r : records_camera) {
    auto s = sensors.find(r.device_id);
    if (s != sensors.end() && s->second.spherical) out[r.path] = &*s->second.spherical;
  }
  return out;
}

void Kapture::RefusePanoramas() const {
  const auto spherical = SphericalCamerasByImage();
  if (spherical.empty()) return;
  throw Error("this stage does not take panoramas (COLMAP 3.8 has no spherical camera model): " +
              std::to_string(spherical.size()) + " images such as " + spherical.begin()->first +
              " are equirectangular");
}

std::string Kapture::RigOf(const std::string& sensor_id) const {
  for (const auto& [rig, sensors] : rigs) {
    if (sensors.count(sensor_id)) return rig;
  }
  return "";
}

const KaptureRecord* Kapture::DepthForImage(const KaptureRecord& image) const {
  const std::string rig = RigOf(image.device_id);
  const KaptureRecord* same_rig = nullptr;
  for (size_t i : DepthAt(image.timestamp)) {
    const KaptureRecord& depth = records_depth[i];
    if (depth.device_id == image.device_id) return &depth;
    if (rig.empty() || RigOf(depth.device_id) != rig) continue;
    // Several depth sensors in one rig: the one mounted where the camera is.
    const Rigid3d& camera_pose = rigs.at(rig).at(image.device_id);
    const Rigid3d& depth_pose = rigs.at(rig).at(depth.device_id);
    if ((camera_pose.ToMatrix() - depth_pose.ToMatrix()).norm() < 1e-9) return &depth;
    if (same_rig == nullptr) same_rig = &depth;
  }
  return same_rig;
}

const NameTable<DatasetPart>& DatasetPartNames() {
  static const NameTable<DatasetPart> table = {{"mapping", DatasetPart::kMapping},
                                               {"query", DatasetPart::kQuery}};
  return table;
}

std::vector<std::string> DatasetImages(const fs::path& dataset, const DatasetParts& parts,
                                       DatasetPart part, fs::path* records_root) {
  const KaptureDataset d = ReadKaptureDataset(dataset, parts);
  const Kapture* k = &d.mapping;
  fs::path root = d.MappingRoot();
  if (part == DatasetPart::kQuery) {
    if (!d.query) throw Error(dataset.string() + ": dataset has no query part");
    k = &*d.query;
    root = d.QueryRoot();
  }
  std::vector<std::string> images;
  for (const KaptureRecord& r : k->records_camera) images.push_back(r.path);
  std::sort(images.begin(), images.end());
  images.erase(std::unique(images.begin(), images.end()), images.end());
  *records_root = RecordsDataDir(root);
  return images;
}

std::optional<ImagePosition> PositionOfImage(const Kapture& kapture, const KaptureRecord& image,
                                             const std::optional<GeoOrigin>& origin,
                                             bool use_trajectory) {
  if (origin) {
    if (const KaptureGnssRecord* g = kapture.GnssForImage(image))
      return ImagePosition{origin->LocalFromWgs84({g->y, g->x, g->z}), PositionSource::kGnss};
  }
  if (use_trajectory) {
    if (auto pose = kapture.SensorFromWorld(image.timestamp, image.device_id))
      return ImagePosition{CameraCenter(*pose), PositionSource::kTrajectory};
  }
  return std::nullopt;
}

const KaptureGnssRecord* Kapture::GnssForImage(const KaptureRecord& image) const {
  const std::string rig = RigOf(image.device_id);
  for (size_t i : GnssAt(image.timestamp)) {
    const KaptureGnssRecord& gnss = records_gnss[i];
    // The receiver is in the image's rig (one receiver id may be in many rigs).
    if (rig.empty() || rigs.at(rig).count(gnss.device_id)) return &gnss;
  }
  return nullptr;
}

namespace {

template <typename Record>
std::vector<size_t> RecordsAt(const std::vector<Record>& records, uint64_t timestamp,
                              const std::map<uint64_t, std::vector<size_t>>& index,
                              size_t indexed) {
  if (indexed == records.size()) {
    auto it = index.find(timestamp);
    return it == index.end() ? std::vector<size_t>() : it->second;
  }
  std::vector<size_t> out;  // index stale or never built: scan
  for (size_t i = 0; i < records.size(); ++i) {
    if (records[i].timestamp == timestamp) out.push_back(i);
  }
  return out;
}

template <typename Record>
std::map<uint64_t, std::vector<size_t>> IndexByTime(const std::vector<Record>& records) {
  std::map<uint64_t, std::vector<size_t>> index;
  for (size_t i = 0; i < records.size(); ++i) index[records[i].timestamp].push_back(i);
  return index;
}

}  // namespace

void Kapture::BuildIndex() {
  depth_by_time_ = IndexByTime(records_depth);
  gnss_by_time_ = IndexByTime(records_gnss);
  indexed_depth_ = records_depth.size();
  indexed_gnss_ = records_gnss.size();
}

std::vector<size_t> Kapture::DepthAt(uint64_t timestamp) const {
  return RecordsAt(records_depth, timestamp, depth_by_time_, indexed_depth_);
}

std::vector<size_t> Kapture::GnssAt(uint64_t timestamp) const {
  return RecordsAt(records_gnss, timestamp, gnss_by_time_, indexed_gnss_);
}

fs::path KaptureDataset::MappingRoot() const {
  return parts.mapping.empty() ? root : root / parts.mapping;
}
fs::path KaptureDataset::QueryRoot() const { return root / parts.query; }

namespace {

// The sub-folders of `root` that are kaptures (have sensors/), sorted.
std::vector<std::string> KapturesIn(const fs::path& root) {
  std::vector<std::string> out;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(root, ec))
    if (fs::exists(entry.path() / "sensors", ec)) out.push_back(entry.path().filename().string());
  std::sort(out.begin(), out.end());
  return out;
}

std::string JoinList(const std::vector<std::string>& names) {
  std::string out;
  for (const std::string& n : names) out += (out.empty() ? "" : ", ") + n;
  return out.empty() ? "none" : out;
}

}  // namespace

const NameTable<GeoOriginSource>& GeoOriginSources() {
  static const NameTable<GeoOriginSource> table = {{"none", GeoOriginSource::kNone},
                                                   {"file", GeoOriginSource::kFile},
                                                   {"override", GeoOriginSource::kOverride},
                                                   {"derived", GeoOriginSource::kDerived}};
  return table;
}

std::optional<GeoOrigin> DeriveGeoOrigin(const std::vector<const KaptureGnssRecord*>& records) {
  if (records.empty()) return std::nullopt;
  double latitude = 0, longitude = 0;
  std::vector<double> altitudes;
  for (const KaptureGnssRecord* r : records) {
    try {
      UtmFromWgs84(r->y, r->x);  // in UTM's domain
    } catch (const Error& e) {
      throw Error("GNSS record at timestamp " + std::to_string(r->timestamp) + " of '" +
                  r->device_id + "': " + e.what());
    }
    latitude += r->y, longitude += r->x;
    if (std::isfinite(r->z)) altitudes.push_back(r->z);
  }
  const double n = static_cast<double>(records.size());
  const UtmCoordinate centre = UtmFromWgs84(latitude / n, longitude / n);
  GeoOrigin origin;
  origin.zone = centre.zone;
  origin.northern = centre.northern;
  origin.easting_m = 100.0 * std::round(centre.easting_m / 100.0);
  origin.northing_m = 100.0 * std::round(centre.northing_m / 100.0);
  if (!altitudes.empty()) {
    std::nth_element(altitudes.begin(), altitudes.begin() + altitudes.size() / 2, altitudes.end());
    origin.altitude_m = std::round(altitudes[altitudes.size() / 2]);
  }
  return origin;
}

namespace {

// The geo origin of ReadKaptureDataset (see there), and the GNSS / trajectory agreement check.
void ResolveGeoOrigin(const DatasetParts& parts, KaptureDataset* dataset) {
  const fs::path file = dataset->root / "geo_origin.json";
  if (!parts.geo_origin.empty()) {
    dataset->geo_origin = ReadGeoOrigin(parts.geo_origin);
    dataset->geo_origin_source = GeoOriginSource::kOverride;
  } else if (fs::exists(file)) {
    dataset->geo_origin = ReadGeoOrigin(file);
    dataset->geo_origin_source = GeoOriginSource::kFile;
  } else {
    std::vector<const KaptureGnssRecord*> records;
    for (const KaptureGnssRecord& r : dataset->mapping.records_gnss) records.push_back(&r);
    if (records.empty() && dataset->query)
      for (const KaptureGnssRecord& r : dataset->query->records_gnss) records.push_back(&r);
    try {
      dataset->geo_origin = DeriveGeoOrigin(records);
    } catch (const Error& e) {
      throw Error(dataset->root.string() + ": " + e.what());
    }
    if (!dataset->geo_origin) return;
    dataset->geo_origin_source = GeoOriginSource::kDerived;
    const GeoOrigin& o = *dataset->geo_origin;
    char text[160];
    std::snprintf(text, sizeof(text), "%d%c %.0f %.0f, altitude %.0f m", o.zone,
                  o.northern ? 'N' : 'S', o.easting_m, o.northing_m, o.altitude_m);
    VLOC_LOG(Info) << dataset->root.string() << ": no geo_origin.json; local frame derived from "
                   << records.size() << " GNSS records: UTM " << text
                   << " (--geo-origin FILE to choose another)";
  }
  // GNSS against trajectories, where the mapping images have both.
  const Kapture& mapping = dataset->mapping;
  std::vector<double> gaps;
  for (const KaptureRecord& r : mapping.records_camera) {
    const KaptureGnssRecord* g = mapping.GnssForImage(r);
    const auto pose = mapping.SensorFromWorld(r.timestamp, r.device_id);
    if (!g || !pose) continue;
    gaps.push_back(
        (dataset->geo_origin->LocalFromWgs84({g->y, g->x, g->z}) - CameraCenter(*pose)).norm());
  }
  if (gaps.empty()) return;
  std::sort(gaps.begin(), gaps.end());
  const double median = gaps[gaps.size() / 2];
  if (median > kGnssTrajectoryWarnM) {
    char text[128];
    std::snprintf(text, sizeof(text), "disagree by %.1f m (median; max %.1f m)", median,
                  gaps.back());
    VLOC_LOG(Warning) << dataset->root.string() << ": GNSS and trajectory positions of "
                      << gaps.size() << " mapping images " << text
                      << ": geotags come from GNSS; are the trajectories in the geo frame?";
  }
}

}  // namespace

KaptureDataset ReadKaptureDataset(const fs::path& root, const DatasetParts& parts) {
  KaptureDataset dataset;
  dataset.root = root;
  std::error_code ec;
  if (!fs::is_directory(root, ec)) throw Error(root.string() + ": no such dataset folder");
  const std::vector<std::string> kaptures = KapturesIn(root);
  if (fs::exists(root / "sensors") && !fs::exists(root / parts.mapping / "sensors")) {
    dataset.parts.mapping.clear();  // the folder is itself one kapture: mapping-only
  } else if (!fs::exists(root / parts.mapping / "sensors")) {
    throw Error(root.string() + ": not a kapture dataset with a '" + parts.mapping +
                "' part (its kaptures: " + JoinList(kaptures) +
                "; expected mapping/ and query/, or sensors/sensors.txt; --mapping-part "
                "chooses another)");
  } else {
    dataset.parts.mapping = parts.mapping;
    std::string query = parts.query;
    if (query.empty()) {
      std::vector<std::string> candidates;
      for (const std::string& k : kaptures)
        if (k == "query" || k.rfind("query_", 0) == 0) candidates.push_back(k);
      if (std::find(candidates.begin(), candidates.end(), "query") != candidates.end()) {
        query = "query";
      } else if (candidates.size() == 1) {
        query = candidates[0];
      } else if (candidates.size() > 1) {
        throw Error(root.string() + ": several query parts (" + JoinList(candidates) +
                    "); choose one with --query-part");
      }
    } else if (!fs::exists(root / query / "sensors")) {
      throw Error(root.string() + ": no query part '" + query +
                  "' (its kaptures: " + JoinList(kaptures) + ")");
    }
    dataset.parts.query = query;
  }
  dataset.mapping = ReadKapture(dataset.MappingRoot());
  if (!dataset.parts.query.empty()) dataset.query = ReadKapture(dataset.QueryRoot());
  ResolveGeoOrigin(parts, &dataset);
  return dataset;
}

void WriteKaptureDataset(const KaptureDataset& dataset) {
  WriteKapture(dataset.MappingRoot(), dataset.mapping);
  if (dataset.query)
    WriteKapture(dataset.root / (dataset.parts.query.empty() ? "query" : dataset.parts.query),
                 *dataset.query);
  if (dataset.geo_origin) WriteGeoOrigin(dataset.root / "geo_origin.json", *dataset.geo_origin);
}

GeoOrigin ReadGeoOrigin(const fs::path& path) {
  const nlohmann::json json = ReadJsonArtifact(path, kGeoOriginFormat);
  try {
    GeoOrigin origin;
    if (!json.at("utm_zone").is_number_integer()) {
      throw FormatError(path.string(),
                        "utm_zone must be an integer 1..60, not " + json.at("utm_zone").dump());
    }
    origin.zone = json.at("utm_zone").get<int>();
    const std::string hemisphere = json.at("hemisphere").get<std::string>();
    if (hemisphere != "N" && hemisphere != "S") {
      throw FormatError(path.string(), "hemisphere must be \"N\" or \"S\"");
    }
    origin.northern = hemisphere == "N";
    origin.easting_m = json.at("easting_m").get<double>();
    origin.northing_m = json.at("northing_m").get<double>();
    origin.altitude_m = json.at("altitude_m").get<double>();
    if (origin.zone < 1 || origin.zone > 60)
      throw FormatError(path.string(), "utm_zone must be 1..60");
    if (!std::isfinite(origin.easting_m) || !std::isfinite(origin.northing_m) ||
        !std::isfinite(origin.altitude_m) || origin.easting_m < 0 || origin.easting_m > 1e6 ||
        origin.northing_m < 0 || origin.northing_m > 1e7) {
      throw FormatError(path.string(),
                        "easting_m must be in [0, 1e6] and northing_m in "
                        "[0, 1e7] (UTM metres, false easting/northing included)");
    }
    // The WGS84 position vloc writes beside the UTM one: both must name the same place (a
    // flipped hemisphere or a wrong zone moves the origin by thousands of kilometres).
    if (json.contains("latitude_deg") || json.contains("longitude_deg")) {
      const LatLonAlt wgs84 = Wgs84FromUtm(
          {origin.zone, origin.northern, origin.easting_m, origin.northing_m}, origin.altitude_m);
      const double lat = json.at("latitude_deg").get<double>();
      const double lon = json.at("longitude_deg").get<double>();
      const double dlon = std::remainder(lon - wgs84.longitude_deg, 360.0);
      if (!(std::abs(lat - wgs84.latitude_deg) < 1e-4 && std::abs(dlon) < 1e-4)) {
        throw FormatError(
            path.string(),
            "the UTM origin (zone " + std::to_string(origin.zone) + (origin.northern ? "N" : "S") +
                ") is at latitude " + std::to_string(wgs84.latitude_deg) + ", longitude " +
                std::to_string(wgs84.longitude_deg) + " but latitude_deg/" + "longitude_deg say " +
                std::to_string(lat) + ", " + std::to_string(lon) + " (wrong zone or hemisphere?)");
      }
    }
    return origin;
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(path.string(), std::string("missing or invalid field (") + e.what() + ")");
  }
}

void WriteGeoOrigin(const fs::path& path, const GeoOrigin& origin) {
  const LatLonAlt wgs84 = Wgs84FromUtm(
      {origin.zone, origin.northern, origin.easting_m, origin.northing_m}, origin.altitude_m);
  WriteJsonArtifact(path, kGeoOriginFormat,
                    {{"frame",
                      "local = (easting - easting_m, northing - northing_m, altitude - "
                      "altitude_m), x east, y north, z up, metres"},
                     {"utm_zone", origin.zone},
                     {"hemisphere", origin.northern ? "N" : "S"},
                     {"easting_m", origin.easting_m},
                     {"northing_m", origin.northing_m},
                     {"altitude_m", origin.altitude_m},
                     {"latitude_deg", wgs84.latitude_deg},
                     {"longitude_deg", wgs84.longitude_deg}});
}

}  // namespace vloc
