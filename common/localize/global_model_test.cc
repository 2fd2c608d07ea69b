#include "common/localize/global_model.h"

#include <fstream>
#include <limits>
#include <set>

#include <gtest/gtest.h>

#include "common/util/error.h"
#include "tests/support/sfm_scene.h"
#include "tests/support/temp_dir.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;
using testing::MakeScene;
using testing::Scene;
using testing::TempDir;

TEST(GlobalModel, GeotagPairsAreNearestNeighboursLookingTheSameWay) {
  // Six cameras on the x axis 5 m apart looking along +y, and one at x = 5 looking along -y.
  std::vector<Eigen::Vector3d> centres, axes;
  for (int i = 0; i < 6; ++i) {
    centres.emplace_back(5.0 * i, 0, 2);
    axes.emplace_back(0, 1, 0);
  }
  centres.emplace_back(5, 0, 2);
  axes.emplace_back(0, -1, 0);
  ModelPairOptions options;
  options.neighbours = 2;
  options.radius_m = 12;
  // Each camera's two nearest (ties by index): 0:{1,2} 1:{0,2} 2:{1,3} 3:{2,4} 4:{3,5} 5:{4,3};
  // camera 6 has no partner looking its way.
  EXPECT_EQ(
      GeotagPairs(centres, axes, options),
      (std::vector<std::pair<int, int>>{{0, 1}, {0, 2}, {1, 2}, {2, 3}, {3, 4}, {3, 5}, {4, 5}}));
  options.max_view_angle_deg = 180;
  options.neighbours = 1;
  const auto any = GeotagPairs(centres, axes, options);
  EXPECT_TRUE(std::find(any.begin(), any.end(), std::make_pair(1, 6)) != any.end())
      << "with any direction, camera 6 pairs with camera 1 at its place";
  options.radius_m = 4;
  options.max_view_angle_deg = 60;
  EXPECT_TRUE(GeotagPairs(centres, axes, options).empty()) << "nothing within 4 m";
}

TEST(GlobalModel, TilesPartitionTheImagesAndOverlapByTheMargin) {
  std::vector<Eigen::Vector3d> centres;
  for (int i = 0; i < 10; ++i) centres.emplace_back(-45.0 + 10 * i, 3, 0);  // x = -45 .. 45
  ModelTileOptions options;
  EXPECT_EQ(PlanModelTiles(centres, options).size(), 1u);
  EXPECT_EQ(PlanModelTiles(centres, options)[0].images.size(), 10u);
  EXPECT_TRUE(PlanModelTiles({}, options).empty());
  options.size_m = 50;
  options.margin_m = 12;
  const std::vector<ModelTile> tiles = PlanModelTiles(centres, options);
  ASSERT_EQ(tiles.size(), 2u);
  EXPECT_EQ(tiles[0].name, "tile_-1_0");
  EXPECT_EQ(tiles[1].name, "tile_0_0");
  EXPECT_EQ(tiles[0].owned_images + tiles[1].owned_images, 10);
  // tile_-1_0 owns x in [-50, 0): -45..-5 (5 images), and reaches 5 m across (x = 5);
  // tile_0_0 owns 5..45 and reaches x = -5.
  EXPECT_EQ(tiles[0].images, (std::vector<int>{0, 1, 2, 3, 4, 5}));
  EXPECT_EQ(tiles[1].images, (std::vector<int>{4, 5, 6, 7, 8, 9}));
  EXPECT_EQ(tiles[0].max.x(), 0);
}

// Writes the scene's features to an HDF5 file and builds the model database over `images`.
struct SceneDatabase {
  TempDir dir;
  H5File file;
  ModelDatabase db;
  explicit SceneDatabase(const Scene& s, const std::vector<int>& images)
      : file(OpenFeatureFile(dir.path() / "features.h5", kLocalFeaturesFormat,
                             H5File::Mode::kCreate)) {
    for (int c : images) {
      const std::string name = "db/" + std::to_string(c) + ".jpg";
      WriteLocalFeatures(file, name, s.features[c]);
      db.names.push_back(name);
      db.files.push_back("/nonexistent/" + name);
      db.cameras.push_back(&s.camera);
      db.poses.push_back(s.poses[c]);
    }
    db.features = &file;
  }
};

ModelBuildOptions SceneBuildOptions(const fs::path& workspace_root) {
  ModelBuildOptions options;
  options.match.match.ratio = 0.9;
  options.match.verify.threshold_px = 2;
  options.match.threads = 2;
  options.sfm.workspace_root = workspace_root;
  return options;
}

// The whole path with the real COLMAP: a model of five database cameras at their known poses,
// its points where the scene's are, each with its point's descriptor; written, read back; a
// sixth camera localized by direct matching within 1 cm, over all points and over the points of
// two images, and by its matches with two images lifted to the points; the model split into tiles
// gives the same points once each.
TEST(GlobalModel, TriangulatedModelLocalizesANewCameraByDirectMatching) {
  const Scene s = MakeScene(6);
  SceneDatabase scene(s, {0, 1, 2, 3, 4});
  std::vector<Eigen::Vector3d> centres, axes;
  for (const Rigid3d& pose : scene.db.poses) {
    centres.push_back(CameraCenter(pose));
    axes.push_back(pose.rotation.conjugate() * Eigen::Vector3d::UnitZ());
  }
  ModelPairOptions pair_options;
  pair_options.neighbours = 4;
  const auto pairs = GeotagPairs(centres, axes, pair_options);
  EXPECT_EQ(pairs.size(), 10u);
  const std::vector<ModelTile> one = PlanModelTiles(centres, ModelTileOptions());
  ASSERT_EQ(one.size(), 1u);
  const ModelBuildOptions options = SceneBuildOptions(scene.dir.path());
  const ModelTileResult result = TriangulateTile(one[0], pairs, scene.db, options);
  ASSERT_EQ(result.status, "ok") << result.message;
  EXPECT_EQ(result.pairs_matched, 10);
  EXPECT_EQ(result.pairs_verified, 10);
  const ModelPoints& points = result.points;
  points.Check("test");
  EXPECT_GT(points.size(), 200);
  // Each point is one of the scene's, with that point's descriptor.
  for (int i = 0; i < points.size(); ++i) {
    const int o = points.track_offsets[i];
    const int image = points.track_images[o], keypoint = points.track_keypoints[o];
    const int c = std::stoi(points.images[image].substr(3));
    const int truth = s.point_of_keypoint[c][keypoint];
    ASSERT_LT((points.xyz[i] - s.points[truth]).norm(), 1e-3) << i;
    ASSERT_LT((points.descriptors.col(i) - s.descriptors.col(truth)).norm(), 1e-4) << i;
    EXPECT_GE(points.track_offsets[i + 1] - o, 3) << "COLMAP drops two-view tracks by default";
  }

  const fs::path path = scene.dir.path() / "model.h5";
  {
    H5File file = OpenFeatureFile(path, kGlobalModelFormat, H5File::Mode::kCreate);
    WriteModelTile(file, "all", result);
  }
  std::vector<ModelTileInfo> tiles;
  const ModelPoints read = ReadGlobalModel(path, &tiles);
  ASSERT_EQ(tiles.size(), 1u);
  EXPECT_EQ(tiles[0].status, "ok");
  EXPECT_EQ(read.size(), points.size());
  EXPECT_EQ(read.images, points.images);
  EXPECT_EQ(read.track_images, points.track_images);
  EXPECT_EQ(read.xyz[7], points.xyz[7]);

  const ModelMatcher matcher(read, true);
  ModelMatchOptions match;
  for (int top_k : {0, 2}) {
    match.top_k = top_k;
    const std::vector<std::string> images =
        top_k ? std::vector<std::string>{"db/4.jpg", "db/3.jpg"} : std::vector<std::string>{};
    const ModelMatches m = matcher.Match(s.features[5], images, match);
    EXPECT_GT(m.matches.size(), 100u) << top_k;
    const AbsolutePoseResult pose =
        PoseFromModelMatches(s.features[5], s.camera, read, m, AbsolutePoseOptions());
    ASSERT_EQ(pose.status, "ok") << top_k;
    EXPECT_LT(PositionError(s.poses[5], pose.cam_from_world), 0.01) << top_k;
    EXPECT_LT(RotationErrorDeg(s.poses[5], pose.cam_from_world), 0.05) << top_k;
  }
  EXPECT_TRUE(matcher.Match(s.features[5], {"unknown.jpg"}, match).matches.empty());
  // hloc's way: the query's 2D-2D matches with two images lifted to the points they observe.
  std::vector<std::pair<std::string, Matches>> image_matches = {
      {"db/4.jpg", Matches{testing::TrueMatches(s, 5, 4), {}}},
      {"db/3.jpg", Matches{testing::TrueMatches(s, 5, 3), {}}},
      {"unknown.jpg", Matches{testing::TrueMatches(s, 5, 2), {}}}};
  const ModelMatches lifted = matcher.Lift(image_matches);
  EXPECT_GT(lifted.matches.size(), 100u);
  for (const auto& [q, p] : lifted.matches)
    ASSERT_LT((read.xyz[p] - s.points[s.point_of_keypoint[5][q]]).norm(), 1e-3) << q;
  const AbsolutePoseResult lifted_pose =
      PoseFromModelMatches(s.features[5], s.camera, read, lifted, AbsolutePoseOptions());
  ASSERT_EQ(lifted_pose.status, "ok");
  EXPECT_LT(PositionError(s.poses[5], lifted_pose.cam_from_world), 0.01);

  // Two tiles of 2 m with a 3 m margin: every image of the line takes part in both, each tile
  // keeps the points whose cameras' mean centre is in its cell, together the same points.
  ModelTileOptions tiling;
  tiling.size_m = 2;
  tiling.margin_m = 3;
  const std::vector<ModelTile> two = PlanModelTiles(centres, tiling);  // x from -2 to 1.2
  ASSERT_EQ(two.size(), 2u);
  ModelPoints merged;
  merged.track_offsets = {0};
  for (const ModelTile& tile : two) {
    const ModelTileResult r = TriangulateTile(tile, pairs, scene.db, options);
    ASSERT_EQ(r.status, "ok") << r.message;
    EXPECT_GT(r.points.size(), 0) << tile.name;
    for (int i = 0; i < r.points.size(); ++i) {
      double x = 0;
      const int begin = r.points.track_offsets[i], end = r.points.track_offsets[i + 1];
      for (int o = begin; o < end; ++o) {
        const int c = std::stoi(r.points.images[r.points.track_images[o]].substr(3));
        x += CameraCenter(s.poses[c]).x() / (end - begin);
      }
      EXPECT_GE(x, tile.min.x());
      EXPECT_LT(x, tile.max.x());
    }
    merged.Append(r.points);
  }
  merged.Check("merged");
  EXPECT_EQ(merged.size(), points.size());
}

TEST(GlobalModel, FailedTilesAreRecordedAndCorruptModelsRefused) {
  TempDir dir;
  const Scene s = MakeScene(3);
  SceneDatabase scene(s, {0, 1, 2});
  ModelBuildOptions options = SceneBuildOptions(dir.path());
  const std::vector<ModelTile> tiles = PlanModelTiles(
      {CameraCenter(s.poses[0]), CameraCenter(s.poses[1]), CameraCenter(s.poses[2])}, {});
  // No pairs: a recorded outcome, no COLMAP run.
  ModelTileResult none = TriangulateTile(tiles[0], {}, scene.db, options);
  EXPECT_EQ(none.status, "no_pairs");
  EXPECT_EQ(none.points.size(), 0);
  // A COLMAP that fails: the tile's status and message.
  const fs::path failing = dir.path() / "colmap-failing";
  std::ofstream(failing) << "#!/bin/bash\n[ \"$1\" = help ] && exit 0\necho 'boom' >&2; exit 3\n";
  fs::permissions(failing, fs::perms::owner_all);
  options.sfm.colmap = failing;
  const ModelTileResult failed = TriangulateTile(tiles[0], {{0, 1}, {1, 2}}, scene.db, options);
  EXPECT_EQ(failed.status, "colmap_error");
  EXPECT_NE(failed.message.find("point_triangulator"), std::string::npos) << failed.message;

  // The file keeps both tiles; reading gives no points and both statuses.
  const fs::path path = dir.path() / "model.h5";
  {
    H5File file = OpenFeatureFile(path, kGlobalModelFormat, H5File::Mode::kCreate);
    WriteModelTile(file, "tile_0_0", none);
    WriteModelTile(file, "tile_1_0", failed);
  }
  std::vector<ModelTileInfo> infos;
  EXPECT_EQ(ReadGlobalModel(path, &infos).size(), 0);
  ASSERT_EQ(infos.size(), 2u);
  EXPECT_EQ(infos[0].status, "no_pairs");
  EXPECT_EQ(infos[1].status, "colmap_error");

  // A track pointing past the tile's images, and offsets that disagree with the tracks.
  ModelTileResult bad;
  bad.points.images = {"a.jpg"};
  bad.points.xyz = {Eigen::Vector3d(1, 2, 3)};
  bad.points.error = {0.5f};
  bad.points.descriptors = DescriptorMatrix::Ones(128, 1);
  bad.points.track_offsets = {0, 2};
  bad.points.track_images = {0, 1};
  bad.points.track_keypoints = {3, 4};
  const fs::path corrupt = dir.path() / "corrupt.h5";
  {
    H5File file = OpenFeatureFile(corrupt, kGlobalModelFormat, H5File::Mode::kCreate);
    WriteModelTile(file, "all", bad);
  }
  EXPECT_THROW(
      {
        try {
          ReadGlobalModel(corrupt);
        } catch (const FormatError& e) {
          EXPECT_NE(std::string(e.what()).find("tile all"), std::string::npos) << e.what();
          EXPECT_NE(std::string(e.what()).find("refers to image 1"), std::string::npos);
          throw;
        }
      },
      FormatError);
  bad.points.track_images = {0};
  bad.points.track_keypoints = {3};
  {
    H5File file = OpenFeatureFile(corrupt, kGlobalModelFormat, H5File::Mode::kCreate);
    WriteModelTile(file, "all", bad);
  }
  EXPECT_THROW(ReadGlobalModel(corrupt), FormatError);
  // A NaN descriptor (consistent arrays otherwise).
  bad.points.track_offsets = {0, 1};
  bad.points.descriptors(5, 0) = std::numeric_limits<float>::quiet_NaN();
  {
    H5File file = OpenFeatureFile(corrupt, kGlobalModelFormat, H5File::Mode::kCreate);
    WriteModelTile(file, "all", bad);
  }
  EXPECT_THROW(
      {
        try {
          ReadGlobalModel(corrupt);
        } catch (const FormatError& e) {
          EXPECT_NE(std::string(e.what()).find("descriptor is not finite"), std::string::npos)
              << e.what();
          throw;
        }
      },
      FormatError);
  // Local features are not a model.
  EXPECT_THROW(ReadGlobalModel(dir.path() / "missing.h5"), Error);
  const fs::path features = dir.path() / "features.h5";
  {
    H5File file = OpenFeatureFile(features, kLocalFeaturesFormat, H5File::Mode::kCreate);
    WriteLocalFeatures(file, "x.jpg", s.features[0]);
  }
  EXPECT_THROW(ReadGlobalModel(features), FormatError);
}

}  // namespace
}  // namespace vloc

namespace vloc {
namespace {

// Two tiles concatenated with their descriptors as N x D rows (3D-direct's read): the same
// points and the same descriptors as the D x N concatenation, the model's own left empty.
TEST(GlobalModel, ConcatenatingIntoRowsGivesTheSameDescriptors) {
  auto part = [](int n, const std::string& image, float base) {
    ModelPoints p;
    p.images = {image};
    p.track_offsets = {0};
    p.descriptors.resize(4, n);
    for (int i = 0; i < n; ++i) {
      p.xyz.emplace_back(i, base, 0);
      p.error.push_back(0.5f);
      p.track_images.push_back(0);
      p.track_keypoints.push_back(i);
      p.track_offsets.push_back(i + 1);
      for (int d = 0; d < 4; ++d) p.descriptors(d, i) = base + 10 * i + d;
    }
    return p;
  };
  const ModelPoints a = part(3, "db/a.jpg", 1), empty, b = part(5, "db/b.jpg", 2);
  const ModelPoints columns = ModelPoints::Concatenate({&a, &empty, &b});
  DescriptorRows rows;
  const ModelPoints model = ModelPoints::Concatenate({&a, &empty, &b}, nullptr, &rows);
  EXPECT_EQ(model.size(), 8);
  EXPECT_EQ(model.xyz, columns.xyz);
  EXPECT_EQ(model.track_images, columns.track_images);
  EXPECT_EQ(model.descriptors.size(), 0);
  ASSERT_EQ(rows.rows(), 8);
  ASSERT_EQ(rows.cols(), 4);
  EXPECT_EQ(rows, ToRows(columns.descriptors));
  EXPECT_EQ(rows(4, 2), 2 + 10 * 1 + 2);  // b's second point
}

}  // namespace
}  // namespace vloc
