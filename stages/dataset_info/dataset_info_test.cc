#include "stages/dataset_info/dataset_info.h"

#include <gtest/gtest.h>

#include "common/image/image_io.h"
#include "common/io/provenance.h"
#include "common/util/error.h"
#include "tests/support/temp_dir.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

// A tiny RGB-D + GNSS dataset: 3 database images (2 with depth), 2 queries (1 missing file).
KaptureDataset MakeDataset(const fs::path& root) {
  KaptureDataset dataset;
  dataset.root = root;
  dataset.geo_origin = GeoOrigin::FromWgs84({37.7749, -122.4194, 0});
  Kapture& db = dataset.mapping;
  const Camera camera = Camera::CreatePinhole(32, 24, 30, 30, 16, 12);
  db.sensors["cam0"] = {"cam0", "rgb", "camera", {}, camera};
  db.sensors["depth0"] = {"depth0", "", "depth", {}, camera};
  db.sensors["gps0"] = {"gps0", "", "gnss", {"EPSG:4326"}, std::nullopt};
  db.rigs["scanner"]["cam0"] = Rigid3d();
  db.rigs["scanner"]["depth0"] = Rigid3d();
  db.rigs["scanner"]["gps0"] = Rigid3d();
  for (uint32_t t = 0; t < 3; ++t) {
    const std::string name = "db/" + std::to_string(t) + ".png";
    db.records_camera.push_back({t, "cam0", name});
    db.trajectories[{t, "scanner"}] =
        CamFromWorldFromCenter(Eigen::Quaterniond::Identity(), Eigen::Vector3d(10.0 * t, 5, 1.5));
    const LatLonAlt geo = dataset.geo_origin->Wgs84FromLocal({10.0 * t, 5, 1.5});
    db.records_gnss.push_back(
        {t, "gps0", geo.longitude_deg, geo.latitude_deg, geo.altitude_m, 0, 0});
    WriteImage(RecordsDataDir(root / "mapping") / name,
               cv::Mat(24, 32, CV_8UC3, cv::Scalar(t * 50)));
    if (t < 2) {
      const std::string depth_name = "db/" + std::to_string(t) + ".depth";
      db.records_depth.push_back({t, "depth0", depth_name});
      cv::Mat depth(24, 32, CV_32FC1, cv::Scalar(2.0f + t));
      depth(cv::Rect(0, 0, 16, 24)) = 0.0f;  // half the pixels without depth
      WriteDepthMap(RecordsDataDir(root / "mapping") / depth_name, depth);
    }
  }
  Kapture query;
  query.sensors["phone"] = {
      "phone",
      "",
      "camera",
      {},
      Camera::Create(CameraModelId::kSimpleRadial, 40, 30, {35, 20, 15, 0.01})};
  query.records_camera.push_back({0, "phone", "query/a.png"});
  query.records_camera.push_back({1, "phone", "query/missing.png"});
  WriteImage(RecordsDataDir(root / "query") / "query/a.png",
             cv::Mat(30, 40, CV_8UC3, cv::Scalar(9)));
  dataset.query = query;
  WriteKaptureDataset(dataset);
  return dataset;
}

TEST(DatasetInfo, SummarizesCountsGeoAndDepth) {
  testing::TempDir dir;
  MakeDataset(dir.path());
  DatasetInfoOptions options;
  options.dataset = dir.path();
  options.depth_stats = true;
  const nlohmann::json summary = SummarizeDataset(ReadKaptureDataset(dir.path()), options);
  const auto& db = summary["mapping"];
  EXPECT_EQ(db["counts"]["images"], 3);
  EXPECT_EQ(db["counts"]["images_with_pose"], 3);
  EXPECT_EQ(db["counts"]["images_with_gnss"], 3);
  EXPECT_EQ(db["counts"]["images_with_depth"], 2);
  EXPECT_EQ(db["missing_files"]["count"], 0);
  EXPECT_EQ(db["sensor_types"]["camera"], 1);
  EXPECT_EQ(db["sensor_types"]["depth"], 1);
  EXPECT_NEAR(db["camera_centre_bounds"]["max"][0].get<double>(), 20.0, 1e-9);
  // GNSS tags were made from the camera centres, so their local extent matches.
  EXPECT_NEAR(db["gnss_local_bounds"]["max"][0].get<double>(), 20.0, 1e-6);
  EXPECT_NEAR(db["gnss_local_bounds"]["min"][1].get<double>(), 5.0, 1e-6);
  EXPECT_NEAR(db["depth_stats"]["mean_valid_pixel_fraction"].get<double>(), 0.5, 1e-9);
  EXPECT_NEAR(db["depth_stats"]["depth_range_m"][1].get<double>(), 3.0, 1e-6);
  const auto& query = summary["query"];
  EXPECT_EQ(query["counts"]["images"], 2);
  EXPECT_EQ(query["counts"]["images_with_pose"], 0);
  EXPECT_EQ(query["missing_files"]["count"], 1);
  EXPECT_EQ(query["missing_files"]["first"][0], "query/missing.png");

  const std::string text = FormatDatasetSummary(summary);
  EXPECT_NE(text.find("images: 3 (with pose 3, with GNSS 3, with depth 2)"), std::string::npos)
      << text;
  EXPECT_NE(text.find("geo origin: UTM 10N"), std::string::npos) << text;
  EXPECT_NE(text.find("missing files: 1 query/missing.png"), std::string::npos) << text;
  EXPECT_NE(text.find("valid pixels 50.0%"), std::string::npos) << text;
}

TEST(DatasetInfo, WritesJsonWithProvenance) {
  testing::TempDir dir;
  MakeDataset(dir / "data");
  DatasetInfoOptions options;
  options.dataset = dir / "data";
  options.json = dir / "out/info.json";
  ::testing::internal::CaptureStdout();
  EXPECT_EQ(RunDatasetInfo(options, {{"dataset", options.dataset.string()}}), 0);
  ::testing::internal::GetCapturedStdout();
  const nlohmann::json info = ReadJsonArtifact(options.json, kDatasetInfoFormat);
  EXPECT_EQ(info["query"]["counts"]["images"], 2);
  const nlohmann::json provenance = ReadProvenance(ProvenancePath(options.json));
  EXPECT_EQ(provenance["counts"]["images_mapping"], 3);
}

TEST(DatasetInfo, BadInputsAreClearErrors) {
  testing::TempDir dir;
  DatasetInfoOptions options;
  EXPECT_THROW(options.Check(), UsageError);
  options.dataset = dir / "nope";
  EXPECT_THROW(RunDatasetInfo(options, {}), Error);
  options.dataset = dir.path();  // exists, but is no dataset
  try {
    RunDatasetInfo(options, {});
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("not a kapture dataset"), std::string::npos);
  }
}

}  // namespace
}  // namespace vloc
