// Ground-truth consistency of the synthetic scenes: what one view sees at a pixel, another
// view sees where the geometry says it must, with the same colour and depth.
#include "stages/synth/synth.h"

#include <gtest/gtest.h>

#include <map>

#include "common/image/image_io.h"
#include "common/io/kapture.h"
#include "common/util/text.h"
#include "stages/synth/building.h"
#include "stages/synth/query_maps.h"
#include "stages/synth/special.h"
#include "common/io/text_artifacts.h"
#include "common/util/random.h"
#include "tests/support/temp_dir.h"
#include "stages/synth/views.h"

namespace vloc::synth {
namespace {

// Reprojection check between two views: returns (checked points, fraction with depth agreeing
// within 1%, mean absolute colour difference in 8-bit units) for points of `a` visible in `b`.
struct Agreement {
  int checked = 0;
  double depth_ok = 0;
  double colour_diff = 0;
};

Agreement Reproject(const GeneratedScene& scene, const View& a, const View& b) {
  cv::Mat image_a, depth_a, image_b, depth_b;
  RenderView(scene, a, &image_a, &depth_a);
  RenderView(scene, b, &image_b, &depth_b);
  Agreement out;
  int depth_ok = 0;
  double colour = 0;
  const Rigid3d world_from_a = a.cam_from_world.Inverse();
  for (int y = 2; y < a.camera.height - 2; y += 3) {
    for (int x = 2; x < a.camera.width - 2; x += 3) {
      const float d = depth_a.at<float>(y, x);
      if (d <= 0) continue;
      const Eigen::Vector3d point = world_from_a * (a.camera.Unproject({x + 0.5, y + 0.5}) * d);
      const Eigen::Vector3d in_b = b.cam_from_world * point;
      const auto pixel = b.camera.Project(in_b);
      if (!pixel || pixel->x() < 2 || pixel->y() < 2 || pixel->x() > b.camera.width - 2 ||
          pixel->y() > b.camera.height - 2) {
        continue;
      }
      const int bx = static_cast<int>(pixel->x()), by = static_cast<int>(pixel->y());
      // Inverse depth is affine in the image on a plane: interpolate it bilinearly between the
      // four pixel centres around the projection (all on one surface, none occluded).
      const double fx = pixel->x() - 0.5, fy = pixel->y() - 0.5;
      const int x0 = static_cast<int>(std::floor(fx)), y0 = static_cast<int>(std::floor(fy));
      const double tx = fx - x0, ty = fy - y0;
      double inv[4];
      bool same_surface = true;
      for (int k = 0; k < 4; ++k) {
        const float dk = depth_b.at<float>(y0 + k / 2, x0 + k % 2);
        same_surface &= dk > 0 && std::abs(dk - in_b.z()) < 0.05 * in_b.z();
        inv[k] = dk > 0 ? 1.0 / dk : 0;
      }
      if (!same_surface) continue;  // occluded in b, or at a depth edge
      const double inv_depth =
          (1 - ty) * ((1 - tx) * inv[0] + tx * inv[1]) + ty * ((1 - tx) * inv[2] + tx * inv[3]);
      ++out.checked;
      // Sub-pixel exact geometry: the depths agree to 0.5% (float depth, slanted surfaces).
      if (std::abs(1.0 / inv_depth - in_b.z()) < 0.005 * in_b.z()) ++depth_ok;
      const cv::Vec3b ca = image_a.at<cv::Vec3b>(y, x), cb = image_b.at<cv::Vec3b>(by, bx);
      for (int c = 0; c < 3; ++c) colour += std::abs(ca[c] - cb[c]) / 3.0;
    }
  }
  if (out.checked > 0) {
    out.depth_ok = static_cast<double>(depth_ok) / out.checked;
    out.colour_diff = colour / out.checked;
  }
  return out;
}

const View* Find(const GeneratedScene& scene, const std::string& name) {
  for (const View& v : scene.views) {
    if (v.name == name) return &v;
  }
  return nullptr;
}

TEST(SynthCity, NeighbouringCutoutsAgreeOnDepthAndColour) {
  const GeneratedScene scene = GenerateScene("city", "tiny", 1);
  // Adjacent yaw steps of one panorama overlap by half; the same yaw from the next panorama
  // along the street sees the same facades from 12 m further.
  const View* a = Find(scene, "db/p0001_y000_p10.jpg");
  const View* b = Find(scene, "db/p0001_y030_p10.jpg");
  const View* c = Find(scene, "db/p0002_y000_p10.jpg");
  ASSERT_TRUE(a && b && c);
  for (const View* other : {b, c}) {
    const Agreement agreement = Reproject(scene, *a, *other);
    EXPECT_GT(agreement.checked, 500) << other->name;
    EXPECT_GT(agreement.depth_ok, 0.97) << other->name;
    // Same light, textures seen at other scales: small differences from filtering and noise.
    EXPECT_LT(agreement.colour_diff, 12.0) << other->name;
  }
}

TEST(SynthBuilding, DepthBackProjectsIntoOtherScans) {
  const GeneratedScene scene = GenerateScene("building", "tiny", 1);
  std::map<std::string, std::vector<const View*>> by_group;
  for (const View& v : scene.views) {
    if (v.depth) by_group[v.group].push_back(&v);
  }
  ASSERT_GE(by_group.size(), 2u);
  // Same scan, neighbouring pitch; and two scans seeing the corridor.
  const View* a = Find(scene, "db/floor0/scan000_y090_p+00.jpg");
  const View* b = Find(scene, "db/floor0/scan000_y090_p-30.jpg");
  ASSERT_TRUE(a && b);
  const Agreement agreement = Reproject(scene, *a, *b);
  EXPECT_GT(agreement.checked, 300);
  EXPECT_GT(agreement.depth_ok, 0.97);
  EXPECT_LT(agreement.colour_diff, 10.0);
}

// Poster-labelled textures of a mesh, as their pixels (for comparing two meshes).
std::vector<cv::Mat> PosterTextures(const SceneMesh& mesh) {
  std::vector<cv::Mat> out;
  for (const Material& m : mesh.materials()) {
    if (m.label == static_cast<int>(BuildingLabel::kPoster) && m.texture >= 0)
      out.push_back(mesh.textures()[m.texture]->level(0));
  }
  return out;
}

bool HasSamePixels(const std::vector<cv::Mat>& set, const cv::Mat& image) {
  for (const cv::Mat& m : set) {
    if (m.size() == image.size() && m.type() == image.type() &&
        cv::norm(m, image, cv::NORM_INF) == 0)
      return true;
  }
  return false;
}

TEST(SynthBuilding, EachOfficeHasBelongingsThatStayAtQueryTime) {
  BuildingOptions options = BuildingPreset("tiny");
  options.belongings = false;
  const Building bare = BuildBuilding(options, 3);
  options.belongings = true;
  const Building office = BuildBuilding(options, 3);
  // Their own random stream: the layout does not change.
  ASSERT_EQ(bare.rooms.size(), office.rooms.size());
  for (size_t i = 0; i < bare.rooms.size(); ++i) {
    EXPECT_EQ(bare.rooms[i].min, office.rooms[i].min);
    EXPECT_EQ(bare.rooms[i].max, office.rooms[i].max);
  }
  const int offices = static_cast<int>(office.rooms.size()) - office.floors;  // less corridors
  const std::vector<cv::Mat> db_bare = PosterTextures(bare.database_mesh);
  const std::vector<cv::Mat> db = PosterTextures(office.database_mesh);
  const std::vector<cv::Mat> query = PosterTextures(office.query_mesh);
  // At least a whiteboard per office, in the database and, unchanged, at query time.
  EXPECT_GE(db.size(), db_bare.size() + offices);
  int kept = 0;
  for (const cv::Mat& t : db) {
    if (!HasSamePixels(db_bare, t)) kept += HasSamePixels(query, t);
  }
  EXPECT_GE(kept, offices);
  EXPECT_GT(office.database_mesh.triangles().size(), bare.database_mesh.triangles().size());
}

TEST(SynthBuilding, QueryMapsAreTheSurfacesNormalsAndLabels) {
  // A wall (label 3) at y = 4 seen by a camera at the origin looking north (+y): every pixel
  // sees it, its normal faces the camera (-z in the camera frame), and its label is the wall's.
  SceneMesh mesh;
  Material m;
  m.label = 3;
  const int wall = mesh.AddMaterial(m);
  mesh.AddQuad({-50, 4, -50}, {100, 0, 0}, {0, 0, 100}, wall, 1.0f);
  const RayCaster caster(mesh);
  const Camera camera = Camera::Create(CameraModelId::kSimpleRadial, 64, 48, {50, 32, 24, -0.02});
  const Rigid3d pose = CamFromWorldFromCenter(CamFromWorldRotation(0, 0), Eigen::Vector3d::Zero());
  const QueryMaps maps = RenderQueryMaps(caster, camera, pose);
  ASSERT_EQ(maps.normals.size(), cv::Size(64, 48));
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x) {
      EXPECT_EQ(maps.labels.at<uint16_t>(y, x), 3);
      ASSERT_LT(cv::norm(maps.normals.at<cv::Vec3f>(y, x) - cv::Vec3f(0, 0, -1)), 1e-6);
    }
  // Looking south: nothing is seen, no normal, no label.
  const Rigid3d away =
      CamFromWorldFromCenter(CamFromWorldRotation(180, 0), Eigen::Vector3d::Zero());
  const QueryMaps none = RenderQueryMaps(caster, camera, away);
  EXPECT_EQ(cv::countNonZero(none.labels), 0);
  EXPECT_EQ(RecordMapPath("d", "query/q0001.jpg", ".normal.png"),
            std::filesystem::path("d/query/q0001.normal.png"));
}

TEST(SynthBuilding, QueryMapsAreWrittenWithTheDataset) {
  const GeneratedScene scene = GenerateScene("building", "tiny", 1);
  ASSERT_FALSE(scene.label_classes.empty());
  int with_maps = 0;
  for (const View& v : scene.views) with_maps += v.maps;
  EXPECT_EQ(with_maps, 16);  // the queries
  bool chair = false;
  for (const auto& c : scene.label_classes)
    chair |= c.at("name") == "chair" && c.at("superclass") == "transient";
  EXPECT_TRUE(chair);
}

TEST(SynthCity, QueriesSeeTheCityAndDifferFromTheDatabase) {
  const GeneratedScene scene = GenerateScene("city", "tiny", 1);
  int queries = 0;
  for (const View& v : scene.views) {
    if (v.part != ViewPart::kQuery) continue;
    ++queries;
    EXPECT_TRUE(v.query_time);
    EXPECT_EQ(v.camera.ModelName(), "SIMPLE_RADIAL");
    const Eigen::Vector3d c = CameraCenter(v.cam_from_world);
    EXPECT_GT(c.z(), 1.4);
    EXPECT_LT(c.z(), 2.0);
  }
  EXPECT_EQ(queries, 24);
  EXPECT_GT(scene.query_mesh.triangles().size(), scene.database_mesh.triangles().size())
      << "pedestrians exist only at query time";
}

TEST(SynthScenes, SameSeedSamePixelsOtherSeedOtherCity) {
  const GeneratedScene a = GenerateScene("city", "tiny", 7), b = GenerateScene("city", "tiny", 7);
  const GeneratedScene c = GenerateScene("city", "tiny", 8);
  ASSERT_EQ(a.views.size(), b.views.size());
  cv::Mat ia, ib, ic, d;
  RenderView(a, a.views[5], &ia, &d);
  RenderView(b, b.views[5], &ib, &d);
  RenderView(c, c.views[5], &ic, &d);
  EXPECT_EQ(cv::norm(ia, ib, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(ia, ic, cv::NORM_L1), 0.0);
}

TEST(SynthDataset, GeotagsMatchPosesAndPriorsHaveTheirSigma) {
  for (const char* scene_name : {"city", "building"}) {
    const GeneratedScene scene = GenerateScene(scene_name, "tiny", 3);
    testing::TempDir dir;
    SynthOptions options;
    options.gps_sigma_m = 20;
    WriteDatasetFiles(dir.path(), scene, options);
    const KaptureDataset dataset = ReadKaptureDataset(dir.path());
    ASSERT_TRUE(dataset.geo_origin && dataset.query);
    int checked = 0;
    for (const KaptureRecord& image : dataset.mapping.records_camera) {
      const auto pose = dataset.mapping.SensorFromWorld(image.timestamp, image.device_id);
      const KaptureGnssRecord* gnss = dataset.mapping.GnssForImage(image);
      ASSERT_TRUE(pose && gnss) << image.path;
      const Eigen::Vector3d tag = dataset.geo_origin->LocalFromWgs84({gnss->y, gnss->x, gnss->z});
      EXPECT_LT((tag - CameraCenter(*pose)).norm(), 0.01) << image.path;  // centimetres
      if (std::string(scene_name) == "building") {
        EXPECT_NE(dataset.mapping.DepthForImage(image), nullptr);
      }
      ++checked;
    }
    EXPECT_GT(checked, 300);
    // Queries: no poses in the kapture, exact ones in ground_truth/, priors with sigma 20 m.
    EXPECT_TRUE(dataset.query->trajectories.empty());
    const std::vector<NamedPose> reference = ReadPoses(dir / "ground_truth/query_poses.txt");
    ASSERT_EQ(reference.size(), dataset.query->records_camera.size());
    double sum2 = 0;
    for (const NamedPose& ref : reference) {
      const KaptureRecord* image = dataset.query->FindImage(ref.name);
      ASSERT_NE(image, nullptr);
      const KaptureGnssRecord* prior = dataset.query->GnssForImage(*image);
      ASSERT_NE(prior, nullptr);
      const Eigen::Vector3d p = dataset.geo_origin->LocalFromWgs84({prior->y, prior->x, prior->z});
      sum2 += (p - CameraCenter(ref.cam_from_world)).head<2>().squaredNorm() / 2;
    }
    const double sigma = std::sqrt(sum2 / reference.size());
    EXPECT_GT(sigma, 10.0) << scene_name;
    EXPECT_LT(sigma, 32.0) << scene_name;
  }
}

// Database geotag noise: per panorama one GPS error and one orientation error, the GNSS record
// and the trajectory moved together, the true poses in ground_truth/; the disc prior stays
// within its radius.
TEST(SynthDataset, DatabaseGeotagNoiseIsPerCaptureAndThePriorDiscBounded) {
  const GeneratedScene scene = GenerateScene("city", "tiny", 3);
  testing::TempDir dir;
  SynthOptions options;
  options.gps_sigma_m = 50;
  options.gps_prior_disc = true;
  options.db_gps_sigma_m = 3;
  options.db_heading_sigma_deg = 2;
  options.db_tilt_sigma_deg = 1;
  WriteDatasetFiles(dir.path(), scene, options);
  const KaptureDataset dataset = ReadKaptureDataset(dir.path());
  std::map<std::string, Rigid3d> truth;
  for (const NamedPose& p : ReadPoses(dir / "ground_truth/database_poses.txt"))
    truth[p.name] = p.cam_from_world;
  std::map<std::string, std::string> group_of;
  for (const View& v : scene.views) group_of[v.name] = v.group;
  std::map<std::string, Eigen::Vector3d> offset_of_group;
  double sum2 = 0, heading2 = 0;
  int groups = 0;
  for (const KaptureRecord& image : dataset.mapping.records_camera) {
    const auto pose = dataset.mapping.SensorFromWorld(image.timestamp, image.device_id);
    const KaptureGnssRecord* gnss = dataset.mapping.GnssForImage(image);
    ASSERT_TRUE(pose && gnss && truth.count(image.path)) << image.path;
    const Eigen::Vector3d tag = dataset.geo_origin->LocalFromWgs84({gnss->y, gnss->x, gnss->z});
    EXPECT_LT((tag - CameraCenter(*pose)).norm(), 0.01) << image.path;
    const Eigen::Vector3d offset = CameraCenter(*pose) - CameraCenter(truth[image.path]);
    const std::string& group = group_of.at(image.path);
    if (auto it = offset_of_group.find(group); it != offset_of_group.end()) {
      EXPECT_LT((it->second - offset).norm(), 0.01) << image.path << " moves apart from " << group;
      continue;
    }
    offset_of_group[group] = offset;
    sum2 += offset.head<2>().squaredNorm() / 2;
    heading2 += std::pow(RotationErrorDeg(truth[image.path], *pose), 2);
    ++groups;
  }
  ASSERT_GT(groups, 5);
  EXPECT_GT(std::sqrt(sum2 / groups), 1.0);
  EXPECT_LT(std::sqrt(sum2 / groups), 6.0);
  EXPECT_GT(std::sqrt(heading2 / groups), 0.5);
  EXPECT_LT(std::sqrt(heading2 / groups), 6.0);
  double largest = 0;
  for (const NamedPose& ref : ReadPoses(dir / "ground_truth/query_poses.txt")) {
    const KaptureGnssRecord* prior =
        dataset.query->GnssForImage(*dataset.query->FindImage(ref.name));
    const Eigen::Vector3d p = dataset.geo_origin->LocalFromWgs84({prior->y, prior->x, prior->z});
    const double d = (p - CameraCenter(ref.cam_from_world)).head<2>().norm();
    EXPECT_LE(d, 50.0 + 1e-6);
    largest = std::max(largest, d);
  }
  EXPECT_GT(largest, 25.0);
}

// --accelerometer-sigma-deg: one reading per database photo, in the photo's rig; exact (sigma 0)
// it is the true up in the camera frame times g, with sigma 2 the tilts spread around 2 deg.
TEST(SynthDataset, AccelerometerReadingsAreTheTrueUpTilted) {
  const GeneratedScene scene = GenerateScene("city", "tiny", 3);
  for (const double sigma : {0.0, 2.0}) {
    testing::TempDir dir;
    SynthOptions options;
    options.accelerometer_sigma_deg = sigma;
    WriteDatasetFiles(dir.path(), scene, options);
    const KaptureDataset dataset = ReadKaptureDataset(dir.path());
    ASSERT_EQ(dataset.mapping.records_accelerometer.size(), dataset.mapping.records_camera.size());
    const auto up = dataset.mapping.UpInCameraByImage();
    ASSERT_EQ(up.size(), dataset.mapping.records_camera.size());
    std::vector<double> tilts;
    for (const KaptureRecord& image : dataset.mapping.records_camera) {
      const Rigid3d pose = *dataset.mapping.SensorFromWorld(image.timestamp, image.device_id);
      const Eigen::Vector3d truth = pose.rotation * Eigen::Vector3d::UnitZ();
      tilts.push_back(std::acos(std::min(1.0, truth.dot(up.at(image.path)))) * 180 / M_PI);
    }
    std::sort(tilts.begin(), tilts.end());
    if (sigma == 0) {
      EXPECT_LT(tilts.back(), 1e-6);
    } else {
      EXPECT_GT(tilts[tilts.size() / 2], 0.5);
      EXPECT_LT(tilts[tilts.size() / 2], 4.0);
    }
  }
}

// The street scene: walks of one phone along the sidewalks, consecutive photos a few metres
// apart and looking ahead (forward motion), each photo its own GPS fix, noisy by default.
TEST(SynthStreet, WalksForwardWithSmallBaselinesAndNoisyGeotagsByDefault) {
  const GeneratedScene scene = GenerateScene("street", "tiny", 1);
  std::map<std::string, std::vector<const View*>> walks;
  int queries = 0;
  for (const View& v : scene.views) {
    if (v.part == ViewPart::kQuery) {
      ++queries;
      continue;
    }
    EXPECT_EQ(v.sensor, "phone");
    EXPECT_EQ(v.camera.ModelName(), "SIMPLE_RADIAL");
    EXPECT_EQ(v.group, v.name);
    const double z = CameraCenter(v.cam_from_world).z();
    EXPECT_GT(z, 1.5);
    EXPECT_LT(z, 1.9);
    walks[v.name.substr(0, 6)].push_back(&v);  // "db/wNN"
  }
  EXPECT_EQ(queries, 16);
  ASSERT_GE(walks.size(), 6u);
  int forward = 0, consecutive = 0;
  for (const auto& [walk, views] : walks) {
    for (size_t i = 0; i + 1 < views.size(); ++i) {
      const Eigen::Vector3d a = CameraCenter(views[i]->cam_from_world),
                            b = CameraCenter(views[i + 1]->cam_from_world);
      if ((b - a).norm() > 6.5) continue;  // a skipped photo
      EXPECT_GT((b - a).norm(), 5.5) << views[i]->name;
      ++consecutive;
      const Eigen::Vector3d axis =
          views[i]->cam_from_world.rotation.conjugate() * Eigen::Vector3d::UnitZ();
      if (axis.dot((b - a).normalized()) > std::cos(40 * M_PI / 180)) ++forward;
    }
  }
  ASSERT_GT(consecutive, 50);
  EXPECT_GT(forward, 0.9 * consecutive) << "the walker looks ahead";
  // Consecutive photos see the same street: the geometry agrees between them (to 0.5% for
  // 88% of the points: with radial distortion inverse depth is not affine between the four
  // pixel centres that Reproject interpolates, and much of the view is road at grazing angles).
  const std::vector<const View*>& walk = walks.begin()->second;
  const Agreement agreement = Reproject(scene, *walk[0], *walk[1]);
  EXPECT_GT(agreement.checked, 300);
  EXPECT_GT(agreement.depth_ok, 0.85);
  EXPECT_LT(agreement.colour_diff, 12.0);

  SynthOptions street, city;
  street.scene = "street";
  street.ResolveSceneDefaults();
  city.ResolveSceneDefaults();
  EXPECT_EQ(street.db_gps_sigma_m, 3.0);
  EXPECT_EQ(street.db_heading_sigma_deg, 2.0);
  EXPECT_EQ(city.db_gps_sigma_m, 0.0);
  street.db_gps_sigma_m = 0;  // an explicit value stays
  street.ResolveSceneDefaults();
  EXPECT_EQ(street.db_gps_sigma_m, 0.0);
}

TEST(SynthViews, HeadingConvention) {
  // Yaw 0 looks north (+y), yaw 90 east (+x); pitch up looks up; image y points down.
  const Eigen::Matrix3d north = CamFromWorldRotation(0, 0).toRotationMatrix().transpose();
  EXPECT_LT((north.col(2) - Eigen::Vector3d(0, 1, 0)).norm(), 1e-12);
  EXPECT_LT((north.col(1) - Eigen::Vector3d(0, 0, -1)).norm(), 1e-12);
  const Eigen::Matrix3d east_up = CamFromWorldRotation(90, 30).toRotationMatrix().transpose();
  EXPECT_NEAR(east_up.col(2).x(), std::cos(M_PI / 6), 1e-12);
  EXPECT_NEAR(east_up.col(2).z(), 0.5, 1e-12);
}

}  // namespace
}  // namespace vloc::synth

namespace vloc::synth {
namespace {

TEST(SynthSlants, PlaneHomographyMapsProjectionsExactly) {
  Random rng(9);
  const Camera camera = Camera::CreatePinhole(400, 300, 440, 440, 200, 150);
  const Eigen::Matrix3d K = camera.CalibrationMatrix();
  const Rigid3d a = CamFromWorldFromCenter(CamFromWorldRotation(10, -5, 2), {0.3, -2.5, 1.0});
  const Rigid3d b = CamFromWorldFromCenter(CamFromWorldRotation(-25, 8, -3), {-1.2, -2.0, 1.3});
  // The plane y = 0.5 (normal +y): n^T X = d.
  const Eigen::Matrix3d H =
      PlaneHomography(K, a.rotation.toRotationMatrix(), a.translation, K,
                      b.rotation.toRotationMatrix(), b.translation, {0, 1, 0}, 0.5);
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector3d X(rng.Uniform(-1, 1), 0.5, rng.Uniform(0.5, 2));
    const auto pa = camera.Project(a * X), pb = camera.Project(b * X);
    ASSERT_TRUE(pa && pb);
    // OpenCV pixels = COLMAP pixels - 0.5.
    const Eigen::Vector3d mapped = H * Eigen::Vector3d(pa->x() - 0.5, pa->y() - 0.5, 1);
    EXPECT_LT((mapped.hnormalized() - (*pb - Eigen::Vector2d(0.5, 0.5))).norm(), 1e-9);
  }
}

TEST(SynthSlants, WrittenHomographiesWarpImageOneOntoTheOthers) {
  testing::TempDir dir;
  WriteSlants(dir.path(), "tiny", 1);
  const cv::Mat img1 = ReadImage(dir / "img1.png");
  for (int k : {2, 4, 6}) {
    const cv::Mat imgk = ReadImage(dir / ("img" + std::to_string(k) + ".png"));
    LineReader reader(dir / ("H1to" + std::to_string(k) + "p"));
    Eigen::Matrix3d H;
    std::string line;
    for (int r = 0; r < 3; ++r) {
      ASSERT_TRUE(reader.NextData(&line));
      const auto f = SplitWhitespace(line);
      ASSERT_EQ(f.size(), 3u);
      for (int c = 0; c < 3; ++c) H(r, c) = std::stod(f[c]);
    }
    double diff = 0;
    int n = 0;
    for (int y = 60; y < 240; y += 4) {
      for (int x = 60; x < 340; x += 4) {
        const Eigen::Vector2d p = (H * Eigen::Vector3d(x, y, 1)).hnormalized();
        const int px = static_cast<int>(std::lround(p.x())),
                  py = static_cast<int>(std::lround(p.y()));
        if (px < 0 || py < 0 || px >= imgk.cols || py >= imgk.rows) continue;
        const cv::Vec3b a = img1.at<cv::Vec3b>(y, x), b = imgk.at<cv::Vec3b>(py, px);
        for (int c = 0; c < 3; ++c) diff += std::abs(a[c] - b[c]) / 3.0;
        ++n;
      }
    }
    EXPECT_GT(n, 1000);
    EXPECT_LT(diff / n, 8.0) << "img" << k;
  }
}

// --queries N: the database does not change, and the first queries of a larger count are
// those of the smaller one (so a benchmark with more queries extends the small one's).
TEST(SynthScenes, MoreQueriesKeepTheDatabaseAndTheFirstQueries) {
  for (const char* scene_name : {"city", "street", "building"}) {
    const GeneratedScene base = GenerateScene(scene_name, "tiny", 1);
    int base_queries = 0;
    for (const View& v : base.views) base_queries += v.part == ViewPart::kQuery;
    ASSERT_GT(base_queries, 0) << scene_name;
    const GeneratedScene more = GenerateScene(scene_name, "tiny", 1, base_queries + 5);
    int more_queries = 0;
    for (const View& v : more.views) more_queries += v.part == ViewPart::kQuery;
    EXPECT_EQ(more_queries, base_queries + 5) << scene_name;
    std::map<std::string, const View*> by_name;
    for (const View& v : more.views) by_name[v.name] = &v;
    for (const View& v : base.views) {
      ASSERT_TRUE(by_name.count(v.name)) << scene_name << " " << v.name;
      const View& w = *by_name[v.name];
      EXPECT_EQ(w.seed, v.seed) << v.name;
      EXPECT_EQ(w.cam_from_world.rotation.coeffs(), v.cam_from_world.rotation.coeffs()) << v.name;
      EXPECT_EQ(w.cam_from_world.translation, v.cam_from_world.translation) << v.name;
      EXPECT_EQ(w.camera.params, v.camera.params) << v.name;
    }
  }
}

}  // namespace
}  // namespace vloc::synth
