#include "common/io/kapture.h"

#include <gtest/gtest.h>

#include <fstream>

#include "common/util/error.h"
#include "tests/support/errors.h"
#include "tests/support/temp_dir.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

void WriteFile(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream(path) << text;
}

using testing::ErrorOf;

// The example lines of the kapture 1.1 specification (kapture_format.adoc).
void WriteSpecExample(const fs::path& root) {
  WriteFile(root / "sensors/sensors.txt",
            "# kapture format: 1.1\n"
            "# sensor_device_id, name, sensor_type, [sensor_params]+\n"
            "cam01, Hero7, camera, FULL_OPENCV, 800, 600, 600, 600, 300, 300, 0.,  0.,  0.,  0.,  "
            "0.,  0.,  0.,  0.\n"
            "depth01, kinect, camera, SIMPLE_PINHOLE, 800, 600, 600, 400, 300\n"
            "phone0, gs9, camera, SIMPLE_RADIAL, 2988, 5312, 2770, 1494, 2656, -0.035\n"
            "phone01wifi, , wifi\n"
            "lidar0, , lidar\n"
            "lidar1, , lidar\n"
            "gps1, , gnss, EPSG:4326\n"
            "cam02, , camera, PINHOLE, 800, 600, 600, 600, 400, 300\n");
  WriteFile(root / "sensors/rigs.txt",
            "# kapture format: 1.1\n"
            "# rig_device_id, sensor_device_id, qw, qx, qy, qz, tx, ty, tz\n"
            "rig, cam01, 1, 0, 0, 0, 0, 0, 0\n"
            "rig, cam02, 1, 0, 0, 0, 10, 0, 0\n"
            "rig, phone01wifi, 1, 0, 0, 0, -10, 0, 0\n");
  WriteFile(root / "sensors/trajectories.txt",
            "# kapture format: 1.1\n"
            "# timestamp, device_id, qw, qx, qy, qz, tx, ty, tz\n"
            "0000, cam01, 1, 0, 0, 0, 0, 0, 0\n"
            "0000, cam02, 1, 0, 0, 0, 0, 0, 0\n"
            "0001, cam01, 1, 0, 0, 0, 1, 0, 0\n"
            "0001, cam02, 1, 0, 0, 0, 1, 0, 0\n"
            "0002, rig, 0.7071067811865476, 0, 0.7071067811865476, 0, 1, 2, 3\n");
  WriteFile(root / "sensors/records_camera.txt",
            "# kapture format: 1.1\n"
            "# timestamp, device_id, image_path\n"
            "0000, cam01, mapping/cam_01/00001.jpg\n"
            "0000, cam02, mapping/cam_02/00001.jpg\n"
            "0001, cam01, mapping/cam_01/00003.jpg\n"
            "0001, cam02, query/query003.jpg\n"
            "0002, cam02, mapping/cam_02/00002.jpg\n");
  WriteFile(root / "sensors/records_depth.txt",
            "# kapture format: 1.1\n"
            "# timestamp, device_id, depth_map_path\n"
            "0000, depth01, mapping/cam_01/00001.depth\n");
  WriteFile(root / "sensors/records_gnss.txt",
            "# kapture format: 1.1\n"
            "# timestamp, device_id, x, y, z, utc, dop\n"
            "0000, gps1, -122.4194, 37.7749, 12.5, 1577836800, 1.5\n");
}

TEST(Kapture, ReadsSpecificationExample) {
  testing::TempDir dir;
  WriteSpecExample(dir.path());
  const Kapture k = ReadKapture(dir.path());
  EXPECT_EQ(k.version, "1.1");
  EXPECT_EQ(k.sensors.size(), 8u);
  ASSERT_TRUE(k.sensors.at("cam01").camera.has_value()) << "FULL_OPENCV is a camera model";
  EXPECT_EQ(k.sensors.at("cam01").camera->model, CameraModelId::kFullOpenCV);
  EXPECT_EQ(k.sensors.at("cam01").params.size(), 15u);
  ASSERT_TRUE(k.sensors.at("phone0").camera.has_value());
  const Camera& phone = *k.sensors.at("phone0").camera;
  EXPECT_EQ(phone.ModelName(), "SIMPLE_RADIAL");
  EXPECT_EQ(phone.width, 2988);
  EXPECT_DOUBLE_EQ(phone.params[3], -0.035);
  EXPECT_EQ(k.sensors.at("phone01wifi").name, "");
  EXPECT_EQ(k.sensors.at("phone01wifi").type, "wifi");
  EXPECT_EQ(k.sensors.at("gps1").params, (std::vector<std::string>{"EPSG:4326"}));
  EXPECT_EQ(k.rigs.at("rig").size(), 3u);
  EXPECT_EQ(k.trajectories.size(), 5u);
  EXPECT_EQ(k.records_camera.size(), 5u);
  EXPECT_EQ(k.records_camera[3].path, "query/query003.jpg");
  ASSERT_EQ(k.records_gnss.size(), 1u);
  EXPECT_DOUBLE_EQ(k.records_gnss[0].y, 37.7749);
  EXPECT_EQ(k.records_gnss[0].utc, 1577836800u);
  EXPECT_EQ(k.CameraOf("cam01").params.size(), 12u);
  EXPECT_THROW(k.CameraOf("lidar0"), Error);
}

TEST(Kapture, RigPosesComposeSensorFromRigWithRigFromWorld) {
  testing::TempDir dir;
  WriteSpecExample(dir.path());
  const Kapture k = ReadKapture(dir.path());
  // cam02 at timestamp 2 has no own trajectory: sensor_from_rig * rig_from_world.
  const auto pose = k.SensorFromWorld(2, "cam02");
  ASSERT_TRUE(pose.has_value());
  const Rigid3d rig_from_world = k.trajectories.at({2, "rig"});
  const Rigid3d expected = k.rigs.at("rig").at("cam02") * rig_from_world;
  EXPECT_LT((pose->ToMatrix() - expected.ToMatrix()).norm(), 1e-12);
  EXPECT_NEAR(pose->translation.x(), rig_from_world.translation.x() + 10, 1e-12);
  EXPECT_FALSE(k.SensorFromWorld(7, "cam02").has_value());
  EXPECT_EQ(k.RigOf("cam02"), "rig");
}

TEST(Kapture, RoundTrip) {
  testing::TempDir dir;
  WriteSpecExample(dir / "a");
  const Kapture original = ReadKapture(dir / "a");
  WriteKapture(dir / "b", original);
  const Kapture back = ReadKapture(dir / "b");
  EXPECT_EQ(back.sensors.size(), original.sensors.size());
  for (const auto& [id, sensor] : original.sensors) {
    const KaptureSensor& other = back.sensors.at(id);
    EXPECT_EQ(other.type, sensor.type);
    EXPECT_EQ(other.name, sensor.name);
    EXPECT_EQ(other.camera.has_value(), sensor.camera.has_value());
    if (sensor.camera) {
      EXPECT_EQ(other.camera->params, sensor.camera->params);
    }
  }
  ASSERT_EQ(back.trajectories.size(), original.trajectories.size());
  for (const auto& [key, pose] : original.trajectories) {
    EXPECT_LT((back.trajectories.at(key).ToMatrix() - pose.ToMatrix()).norm(), 1e-15);
  }
  EXPECT_EQ(back.records_camera.size(), original.records_camera.size());
  EXPECT_EQ(back.records_depth[0].path, original.records_depth[0].path);
  EXPECT_EQ(back.records_gnss[0].x, original.records_gnss[0].x);
  EXPECT_EQ(back.rigs.at("rig").size(), 3u);
  EXPECT_LT(
      (back.rigs.at("rig").at("cam02").ToMatrix() - original.rigs.at("rig").at("cam02").ToMatrix())
          .norm(),
      1e-15);
  // Written files carry the version header and a column comment.
  std::ifstream in(dir / "b/sensors/trajectories.txt");
  std::string first;
  std::getline(in, first);
  EXPECT_EQ(first, "# kapture format: 1.1");
}

TEST(Kapture, SphericalCamerasAreRead) {
  testing::TempDir dir;
  WriteFile(dir / "sensors/sensors.txt",
            "# kapture format: 1.1\n"
            "pano, theta, camera, EQUIRECTANGULAR, 2048, 1024\n"
            "cam, , camera, PINHOLE, 640, 480, 500, 500, 320, 240\n");
  const Kapture k = ReadKapture(dir.path());
  ASSERT_TRUE(k.sensors.at("pano").spherical.has_value());
  EXPECT_EQ(k.sensors.at("pano").spherical->height, 1024);
  EXPECT_FALSE(k.sensors.at("pano").camera.has_value());
  EXPECT_FALSE(k.sensors.at("cam").spherical.has_value());
  WriteFile(dir / "sensors/sensors.txt",
            "# kapture format: 1.1\npano, , camera, EQUIRECTANGULAR, 2048, 1000\n");
  const std::string error = ErrorOf([&] { ReadKapture(dir.path()); });
  EXPECT_NE(error.find("sensors.txt:2: an equirectangular image must be twice as wide"),
            std::string::npos)
      << error;
}

TEST(Kapture, MalformedLinesNameFileAndLine) {
  testing::TempDir dir;
  WriteSpecExample(dir.path());
  WriteFile(dir / "sensors/trajectories.txt",
            "# kapture format: 1.1\n# comment\n0, cam01, 1, 0, 0, 0, 0, 0, 0\n1, cam01, 1, 0, 0\n");
  std::string error = ErrorOf([&] { ReadKapture(dir.path()); });
  EXPECT_NE(error.find("trajectories.txt:4: expected 9 fields"), std::string::npos) << error;

  WriteFile(dir / "sensors/trajectories.txt",
            "# kapture format: 1.1\n0, cam01, 1, 0, 0, 0, x, 0, 0\n");
  error = ErrorOf([&] { ReadKapture(dir.path()); });
  EXPECT_NE(error.find("trajectories.txt:2: tx: 'x' is not a finite number"), std::string::npos)
      << error;

  WriteFile(dir / "sensors/trajectories.txt",
            "# kapture format: 1.1\n0, cam01, 0, 0, 0, 0, 0, 0, 0\n");
  error = ErrorOf([&] { ReadKapture(dir.path()); });
  EXPECT_NE(error.find("trajectories.txt:2: invalid quaternion"), std::string::npos) << error;
}

TEST(Kapture, RejectsDanglingReferences) {
  testing::TempDir dir;
  WriteSpecExample(dir.path());
  WriteFile(dir / "sensors/records_camera.txt", "# kapture format: 1.1\n0, cam99, a.jpg\n");
  const std::string error = ErrorOf([&] { ReadKapture(dir.path()); });
  EXPECT_NE(error.find("records_camera.txt:2: device 'cam99' is not in sensors.txt"),
            std::string::npos)
      << error;
}

// What real datasets write and kapture's own reader loads: microsecond/nanosecond
// timestamps, rig members missing from sensors.txt, empty rig poses, trajectories of devices
// nothing refers to.
TEST(Kapture, AcceptsWhatRealDatasetsWrite) {
  testing::TempDir dir;
  WriteFile(dir / "sensors/sensors.txt",
            "# kapture format: 1.1\n"
            "cam0, , camera, PINHOLE, 640, 480, 500, 500, 320, 240\n");
  WriteFile(dir / "sensors/rigs.txt",
            "# kapture format: 1.1\n"
            "rig, cam0, , , , , , , \n"
            "rig, lidar_not_shipped, 1, 0, 0, 0, 0.1, 0, 0\n");
  WriteFile(dir / "sensors/trajectories.txt",
            "# kapture format: 1.1\n"
            "1639139283123456789, rig, 1, 0, 0, 0, 1, 2, 3\n"
            "1639139283123456789, imu_nobody_knows, 1, 0, 0, 0, 0, 0, 0\n");
  WriteFile(dir / "sensors/records_camera.txt",
            "# kapture format: 1.1\n1639139283123456789, cam0, cam0/a.jpg\n");
  const Kapture k = ReadKapture(dir.path());
  ASSERT_EQ(k.records_camera.size(), 1u);
  EXPECT_EQ(k.records_camera[0].timestamp, 1639139283123456789ull);
  const std::optional<Rigid3d> pose = k.SensorFromWorld(1639139283123456789ull, "cam0");
  ASSERT_TRUE(pose.has_value()) << "empty rig pose = identity";
  EXPECT_NEAR((pose->translation - Eigen::Vector3d(1, 2, 3)).norm(), 0, 1e-12);
  EXPECT_EQ(k.trajectories.size(), 1u) << "the pose of an unknown device is dropped";
  EXPECT_EQ(k.rigs.at("rig").size(), 2u) << "the rig member without a sensor is kept";
  WriteFile(dir / "sensors/records_depth.txt",
            "# kapture format: 1.1\n1639139283123456789, cam0, cam0/a.depth\n");
  const Kapture with_depth = ReadKapture(dir.path());
  EXPECT_NE(with_depth.DepthForImage(with_depth.records_camera[0]), nullptr) << "64-bit keys";
  KaptureRecord truncated = with_depth.records_camera[0];
  truncated.timestamp &= 0xffffffffull;
  EXPECT_EQ(with_depth.DepthForImage(truncated), nullptr);
  // Still refused: a timestamp beyond 64 bits, a negative one.
  WriteFile(dir / "sensors/records_camera.txt",
            "# kapture format: 1.1\n18446744073709551616, cam0, cam0/a.jpg\n");
  EXPECT_NE(ErrorOf([&] { ReadKapture(dir.path()); }).find("not an unsigned 64-bit integer"),
            std::string::npos);
  WriteFile(dir / "sensors/records_camera.txt", "# kapture format: 1.1\n-5, cam0, cam0/a.jpg\n");
  EXPECT_NE(ErrorOf([&] { ReadKapture(dir.path()); }).find("records_camera.txt:2"),
            std::string::npos);
}

TEST(Kapture, RejectsUnknownVersionAndMissingHeader) {
  testing::TempDir dir;
  WriteSpecExample(dir.path());
  WriteFile(dir / "sensors/sensors.txt",
            "# kapture format: 2.0\ncam, , camera, PINHOLE, 8, 6, 5, 5, 4, 3\n");
  std::string error = ErrorOf([&] { ReadKapture(dir.path()); });
  EXPECT_NE(error.find("sensors.txt:1: kapture format 2.0 is not supported"), std::string::npos)
      << error;
  WriteFile(dir / "sensors/sensors.txt", "cam, , camera, PINHOLE, 8, 6, 5, 5, 4, 3\n");
  error = ErrorOf([&] { ReadKapture(dir.path()); });
  EXPECT_NE(error.find("missing '# kapture format: 1.1'"), std::string::npos) << error;
  EXPECT_NE(ErrorOf([&] { ReadKapture(dir / "nothing"); }).find("not a kapture dataset"),
            std::string::npos);
}

TEST(Kapture, InvalidCameraParametersAreLineErrors) {
  testing::TempDir dir;
  WriteFile(dir / "sensors/sensors.txt",
            "# kapture format: 1.1\ncam, , camera, PINHOLE, 8, 6, 5, 5, 4\n");
  const std::string error = ErrorOf([&] { ReadKapture(dir.path()); });
  EXPECT_NE(error.find("sensors.txt:2: PINHOLE takes 4 parameters, got 3"), std::string::npos)
      << error;
}

TEST(KaptureDataset, MappingQueryAndGeoOrigin) {
  testing::TempDir dir;
  KaptureDataset dataset;
  dataset.root = dir.path();
  KaptureSensor camera{
      "cam0", "car", "camera", {}, Camera::CreatePinhole(640, 480, 500, 500, 320, 240)};
  dataset.mapping.sensors["cam0"] = camera;
  dataset.mapping.records_camera.push_back({0, "cam0", "db/0000.jpg"});
  dataset.mapping.trajectories[{0, "cam0"}] = Rigid3d();
  Kapture query;
  query.sensors["phone"] = {
      "phone", "", "camera", {}, Camera::CreatePinhole(320, 240, 300, 300, 160, 120)};
  query.records_camera.push_back({5, "phone", "query/0000.jpg"});
  dataset.query = query;
  dataset.geo_origin = GeoOrigin::FromWgs84({37.7749, -122.4194, 0});
  WriteKaptureDataset(dataset);

  const KaptureDataset back = ReadKaptureDataset(dir.path());
  EXPECT_EQ(back.mapping.records_camera.size(), 1u);
  ASSERT_TRUE(back.query.has_value());
  EXPECT_EQ(back.query->records_camera[0].path, "query/0000.jpg");
  ASSERT_TRUE(back.geo_origin.has_value());
  EXPECT_EQ(back.geo_origin->zone, 10);
  EXPECT_DOUBLE_EQ(back.geo_origin->easting_m, dataset.geo_origin->easting_m);
  EXPECT_EQ(back.MappingRoot(), dir / "mapping");

  // A future geo_origin version is refused with advice.
  std::ofstream(dir / "geo_origin.json") << R"({"format": "vloc.geo_origin", "version": 9})";
  const std::string error = ErrorOf([&] { ReadKaptureDataset(dir.path()); });
  EXPECT_NE(error.find("version 9 is newer than this vloc reads"), std::string::npos) << error;
}

// A real kapture dataset with GNSS records and no geo_origin.json: the origin is derived from
// the records (same every time, rounded), geotags come from GNSS, not trajectories;
// --geo-origin overrides; the dataset's own file wins over derivation; a record outside UTM's
// domain is an error naming it.
TEST(KaptureDataset, GeoOriginDerivedFromGnssOrGiven) {
  testing::TempDir dir;
  KaptureDataset dataset;
  dataset.root = dir.path();
  dataset.mapping.sensors["cam0"] = {
      "cam0", "", "camera", {}, Camera::CreatePinhole(640, 480, 500, 500, 320, 240)};
  dataset.mapping.sensors["gps"] = {"gps", "", "gnss", {}, std::nullopt};
  dataset.mapping.rigs["car"]["cam0"] = Rigid3d();
  dataset.mapping.rigs["car"]["gps"] = Rigid3d();
  const double lat[3] = {37.7749, 37.7752, 37.7755}, lon[3] = {-122.4194, -122.4190, -122.4186};
  for (int i = 0; i < 3; ++i) {
    const uint64_t t = static_cast<uint64_t>(i);
    dataset.mapping.records_camera.push_back({t, "cam0", "db/" + std::to_string(i) + ".jpg"});
    dataset.mapping.records_gnss.push_back({t, "gps", lon[i], lat[i], 10.0 + i, 0, 0});
    dataset.mapping.trajectories[{t, "cam0"}] = Rigid3d();  // not in the geo frame
  }
  WriteKaptureDataset(dataset);
  KaptureDataset back = ReadKaptureDataset(dir.path());
  ASSERT_TRUE(back.geo_origin);
  EXPECT_EQ(back.geo_origin_source, GeoOriginSource::kDerived);
  const UtmCoordinate centre = UtmFromWgs84(lat[1], lon[1]);
  EXPECT_EQ(back.geo_origin->zone, 10);
  EXPECT_TRUE(back.geo_origin->northern);
  EXPECT_EQ(std::fmod(back.geo_origin->easting_m, 100.0), 0.0);
  EXPECT_LE(std::abs(back.geo_origin->easting_m - centre.easting_m), 50.0 + 1.0);
  EXPECT_LE(std::abs(back.geo_origin->northing_m - centre.northing_m), 50.0 + 1.0);
  EXPECT_EQ(back.geo_origin->altitude_m, 11.0);
  const auto position =
      PositionOfImage(back.mapping, back.mapping.records_camera[2], back.geo_origin);
  ASSERT_TRUE(position);
  EXPECT_EQ(position->source, PositionSource::kGnss);
  EXPECT_LT((position->local - back.geo_origin->LocalFromWgs84({lat[2], lon[2], 12.0})).norm(),
            1e-9);
  EXPECT_EQ(ReadKaptureDataset(dir.path()).geo_origin->easting_m, back.geo_origin->easting_m);

  const GeoOrigin given = GeoOrigin::FromWgs84({37.7, -122.4, 3});
  WriteGeoOrigin(dir / "given.json", given);
  DatasetParts parts;
  parts.geo_origin = dir / "given.json";
  back = ReadKaptureDataset(dir.path(), parts);
  EXPECT_EQ(back.geo_origin_source, GeoOriginSource::kOverride);
  EXPECT_DOUBLE_EQ(back.geo_origin->easting_m, given.easting_m);
  WriteGeoOrigin(dir / "geo_origin.json", given);
  EXPECT_EQ(ReadKaptureDataset(dir.path()).geo_origin_source, GeoOriginSource::kFile);
  fs::remove(dir / "geo_origin.json");

  dataset.mapping.records_gnss[1].y = 95;
  WriteKaptureDataset(dataset);
  const std::string error = ErrorOf([&] { ReadKaptureDataset(dir.path()); });
  EXPECT_NE(error.find("GNSS record at timestamp 1"), std::string::npos) << error;
}

}  // namespace
}  // namespace vloc

namespace vloc {
namespace {

// Datasets laid out with other part names (Aachen's mapping/ + query_day/ + query_night/,
// training/ as the database): chosen by name, found when unambiguous, refused when not.
TEST(KaptureDataset, PartsWithOtherNames) {
  testing::TempDir dir;
  auto write_part = [&](const std::string& part, const std::string& image) {
    Kapture k;
    k.sensors["cam"] = {
        "cam", "", "camera", {}, Camera::CreatePinhole(320, 240, 300, 300, 160, 120)};
    k.records_camera.push_back({0, "cam", image});
    WriteKapture(dir / part, k);
  };
  write_part("training", "db/0.jpg");
  write_part("query_day", "day/0.jpg");
  DatasetParts training;
  training.mapping = "training";
  KaptureDataset d = ReadKaptureDataset(dir.path(), training);
  ASSERT_TRUE(d.query.has_value()) << "the only query_* part is the query part";
  EXPECT_EQ(d.parts.query, "query_day");
  EXPECT_EQ(d.QueryRoot(), dir / "query_day");
  EXPECT_EQ(d.MappingRoot(), dir / "training");
  EXPECT_EQ(d.mapping.records_camera[0].path, "db/0.jpg");
  std::string error = ErrorOf([&] { ReadKaptureDataset(dir.path()); });
  EXPECT_NE(error.find("a 'mapping' part (its kaptures: query_day, training"), std::string::npos)
      << error;

  write_part("query_night", "night/0.jpg");
  error = ErrorOf([&] { ReadKaptureDataset(dir.path(), training); });
  EXPECT_NE(
      error.find("several query parts (query_day, query_night); choose one with --query-part"),
      std::string::npos)
      << error;
  DatasetParts night = training;
  night.query = "query_night";
  d = ReadKaptureDataset(dir.path(), night);
  EXPECT_EQ(d.query->records_camera[0].path, "night/0.jpg");
  night.query = "query_dusk";
  error = ErrorOf([&] { ReadKaptureDataset(dir.path(), night); });
  EXPECT_NE(
      error.find("no query part 'query_dusk' (its kaptures: query_day, query_night, training)"),
      std::string::npos)
      << error;
  // With query/ present, it is the query part.
  write_part("query", "q/0.jpg");
  d = ReadKaptureDataset(dir.path(), training);
  EXPECT_EQ(d.parts.query, "query");
}

TEST(Kapture, TimestampIndexAgreesWithScan) {
  Kapture k;
  k.sensors["cam"] = {"cam", "", "camera", {}, Camera::CreatePinhole(8, 6, 5, 5, 4, 3)};
  k.sensors["depth"] = {"depth", "", "depth", {}, Camera::CreatePinhole(8, 6, 5, 5, 4, 3)};
  k.sensors["gps"] = {"gps", "", "gnss", {"EPSG:4326"}, std::nullopt};
  k.rigs["rig"]["cam"] = Rigid3d();
  k.rigs["rig"]["depth"] = Rigid3d();
  k.rigs["rig"]["gps"] = Rigid3d();
  for (uint32_t t = 0; t < 50; ++t) {
    k.records_camera.push_back({t, "cam", "img" + std::to_string(t) + ".jpg"});
    if (t % 3 != 0) k.records_depth.push_back({t, "depth", "d" + std::to_string(t) + ".png"});
    k.records_gnss.push_back({49 - t, "gps", 1.0 * t, 2.0, 3.0, 0, 0});
  }
  std::vector<const void*> scanned;
  for (const KaptureRecord& image : k.records_camera) {
    scanned.push_back(k.DepthForImage(image));
    scanned.push_back(k.GnssForImage(image));
  }
  k.BuildIndex();
  for (size_t i = 0; i < k.records_camera.size(); ++i) {
    EXPECT_EQ(k.DepthForImage(k.records_camera[i]), scanned[2 * i]);
    EXPECT_EQ(k.GnssForImage(k.records_camera[i]), scanned[2 * i + 1]);
  }
  EXPECT_EQ(k.DepthForImage(k.records_camera[3]), nullptr);
  EXPECT_EQ(k.GnssForImage(k.records_camera[10])->timestamp, 10u);
  // A record added after indexing is still found (the stale index is not used).
  k.records_depth.push_back({3, "depth", "late.png"});
  ASSERT_NE(k.DepthForImage(k.records_camera[3]), nullptr);
  EXPECT_EQ(k.DepthForImage(k.records_camera[3])->path, "late.png");
}

}  // namespace
}  // namespace vloc

namespace vloc {
namespace {

// kapture's records_accelerometer.txt: read and written back; the up direction of an image in
// its camera frame goes through the rig calibration (accelerometer and camera turned apart in
// one rig, a shared accelerometer id in another); a reading far from g (the phone was moving)
// is left out and counted; a camera in no rig pairs with an accelerometer in no rig.
TEST(Kapture, AccelerometerUpInCamera) {
  testing::TempDir dir;
  Kapture k;
  k.sensors["cam0"] = {"cam0", "", "camera", {}, Camera::CreatePinhole(64, 48, 50, 50, 32, 24)};
  k.sensors["cam1"] = k.sensors["cam0"];
  k.sensors["cam1"].id = "cam1";
  k.sensors["cam2"] = k.sensors["cam0"];
  k.sensors["cam2"].id = "cam2";
  k.sensors["imu"] = {"imu", "", "accelerometer", {}, std::nullopt};
  k.sensors["imu_free"] = {"imu_free", "", "accelerometer", {}, std::nullopt};
  // Rig A: the camera turned 90 degrees about its z axis from the accelerometer.
  const Eigen::Quaterniond turn(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
  k.rigs["A"]["cam0"] = Rigid3d(turn, Eigen::Vector3d::Zero());
  k.rigs["A"]["imu"] = Rigid3d();
  k.rigs["B"]["cam1"] = Rigid3d();
  k.rigs["B"]["imu"] = Rigid3d();
  k.records_camera = {{1, "cam0", "a.jpg"},
                      {2, "cam1", "b.jpg"},
                      {3, "cam1", "c.jpg"},
                      {4, "cam2", "d.jpg"},
                      {5, "cam0", "e.jpg"}};
  k.records_accelerometer = {{1, "imu", 0, -9.81, 0},  // up along the accelerometer's -y
                             {2, "imu", 0, 0, 9.7},    // up along +z
                             {3, "imu", 0, 0, 20.0},   // 2 g: moving
                             {4, "imu_free", 9.8, 0, 0}};
  WriteKapture(dir.path(), k);
  const Kapture back = ReadKapture(dir.path());
  ASSERT_EQ(back.records_accelerometer.size(), 4u);
  EXPECT_EQ(back.records_accelerometer[0].device_id, "imu");
  EXPECT_DOUBLE_EQ(back.records_accelerometer[2].z, 20.0);
  int rejected = -1;
  const auto up = back.UpInCameraByImage(&rejected);
  EXPECT_EQ(rejected, 1);
  ASSERT_EQ(up.size(), 3u);
  EXPECT_LT((up.at("a.jpg") - turn * Eigen::Vector3d(0, -1, 0)).norm(), 1e-12);
  EXPECT_LT((up.at("b.jpg") - Eigen::Vector3d(0, 0, 1)).norm(), 1e-12);
  EXPECT_LT((up.at("d.jpg") - Eigen::Vector3d(1, 0, 0)).norm(), 1e-12);
  EXPECT_FALSE(up.count("e.jpg"));  // no record at its timestamp

  std::ofstream(dir / "sensors" / "records_accelerometer.txt") << "1, nobody, 0, 0, 9.8\n";
  EXPECT_THROW(ReadKapture(dir.path()), FormatError);
  std::ofstream(dir / "sensors" / "records_accelerometer.txt") << "1, imu, 0, nan, 9.8\n";
  EXPECT_THROW(ReadKapture(dir.path()), FormatError);
}

}  // namespace
}  // namespace vloc
