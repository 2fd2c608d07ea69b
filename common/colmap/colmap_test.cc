#include "common/colmap/colmap.h"

#include <fstream>

#include <gtest/gtest.h>

#include "common/util/error.h"
#include "tests/support/sfm_scene.h"
#include "tests/support/temp_dir.h"

namespace vloc {
namespace {

using testing::MakeScene;
using testing::Scene;
using testing::TempDir;
using testing::TrueMatches;

namespace fs = std::filesystem;

TEST(Colmap, PairIdsAndModelTextRoundTrip) {
  EXPECT_EQ(ColmapPairId(1, 2), 2147483647LL + 2);
  EXPECT_EQ(ColmapPairId(2, 1), ColmapPairId(1, 2));
  TempDir dir;
  ColmapModel m;
  m.cameras[1] = Camera::Create(CameraModelId::kSimpleRadial, 400, 300, {350, 200, 150, -0.03});
  ColmapImage im;
  im.image_id = 4, im.camera_id = 1, im.name = "db/a.jpg";
  im.cam_from_world = Rigid3d(Eigen::Quaterniond(0.9, 0.1, -0.2, 0.3), Eigen::Vector3d(1, 2, 3));
  im.points2d = {{10.5, 20.25}, {30, 40}};
  im.point3d_ids = {7, -1};
  m.images[4] = im;
  m.points[7] = {{1, 2, 10}, 0.5, 1};
  WriteColmapModelText(dir.path(), m);
  const ColmapModel r = ReadColmapModelText(dir.path());
  ASSERT_EQ(r.images.size(), 1u);
  const ColmapImage& b = r.images.at(4);
  EXPECT_EQ(b.name, "db/a.jpg");
  EXPECT_NEAR(b.cam_from_world.rotation.angularDistance(im.cam_from_world.rotation), 0, 1e-12);
  EXPECT_EQ(b.point3d_ids, im.point3d_ids);
  EXPECT_DOUBLE_EQ(b.points2d[0].y(), 20.25);
  EXPECT_EQ(r.cameras.at(1).params, m.cameras[1].params);
  EXPECT_NEAR(r.points.at(7).xyz.z(), 10, 1e-12);
}

TEST(Colmap, MissingBinaryAndFailingCommandAreClear) {
  TempDir dir;
  EXPECT_THROW(CheckColmap("/nonexistent/colmap"), Error);
  try {
    ColmapRun run{"/nonexistent/colmap", dir.path() / "log.txt"};
    std::string message;
    RunColmap(run, "mapper", {}, &message);
    FAIL() << "no exception";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("COLMAP not found"), std::string::npos);
  }
  CheckColmap("colmap");
  ColmapRun run{"colmap", dir.path() / "log.txt"};
  std::string message;
  const int rc = RunColmap(run, "point_triangulator",
                           {"--database_path", (dir.path() / "none.db").string(), "--input_path",
                            (dir.path() / "nowhere").string(), "--output_path",
                            (dir.path() / "out").string(), "--image_path", dir.path().string()},
                           &message);
  EXPECT_NE(rc, 0);
  EXPECT_NE(message.find("colmap point_triangulator exited"), std::string::npos) << message;
}

// The reason line drops glog's prefix, whose thread id glog pads with spaces, so that the same
// failure gives the same message in every run (shards must reproduce the unsharded output).
TEST(Colmap, FailureReasonDoesNotDependOnTheRun) {
  TempDir dir;
  const fs::path fake = dir.path() / "colmap";
  {
    std::ofstream script(fake);
    script << "#!/bin/sh\necho 'I20261215 03:02:09.000001  4062 sfm.cc:100] working'\n"
           << "echo 'F20261215 03:02:10.123456  4062 sfm.cc:473] Check failed: Solve()' >&2\n"
           << "echo '*** Check failure stack trace: ***' >&2\nexit 134\n";
  }
  fs::permissions(fake, fs::perms::owner_all);
  ColmapRun run{fake, dir.path() / "log.txt"};
  std::string message;
  EXPECT_EQ(RunColmap(run, "point_triangulator", {}, &message), 134);
  EXPECT_EQ(message, "colmap point_triangulator exited 134: sfm.cc:473] Check failed: Solve()");
}

// Database images at known poses, the query (camera 3) unknown: triangulate with COLMAP's
// point_triangulator, register the query with image_registrator — the SfM-init path.
TEST(Colmap, TriangulateKnownPosesAndRegisterTheQuery) {
  TempDir dir;
  const Scene s = MakeScene(6);
  const int query = 3;
  const fs::path db_path = dir.path() / "database.db";
  {
    ColmapDatabase db(db_path);
    db.Begin();
    ColmapModel input;
    for (int c = 0; c < 6; ++c) {
      const int cam = db.AddCamera(s.camera);
      const std::string name = c == query ? "query.jpg" : "db" + std::to_string(c) + ".jpg";
      const int id = db.AddImage(name, cam);
      EXPECT_EQ(id, c + 1);
      db.AddKeypoints(id, s.features[c]);
      if (c != query) {
        input.cameras[cam] = s.camera;
        ColmapImage im;
        im.image_id = id, im.camera_id = cam, im.name = name, im.cam_from_world = s.poses[c];
        input.images[id] = im;
      }
    }
    for (int a = 0; a < 6; ++a)
      for (int b = a + 1; b < 6; ++b) db.AddMatches(b + 1, a + 1, TrueMatches(s, b, a), true);
    db.Commit();
    WriteColmapModelText(dir.path() / "input", input);
  }
  EXPECT_THROW(ColmapDatabase again(db_path), Error);
  fs::create_directories(dir.path() / "images");
  fs::create_directories(dir.path() / "tri");
  fs::create_directories(dir.path() / "reg");
  ColmapRun run{"colmap", dir.path() / "colmap.log"};
  std::string message;
  ASSERT_EQ(
      RunColmap(run, "point_triangulator",
                {"--database_path", db_path.string(), "--image_path",
                 (dir.path() / "images").string(), "--input_path", (dir.path() / "input").string(),
                 "--output_path", (dir.path() / "tri").string()},
                &message),
      0)
      << message;
  ASSERT_EQ(
      RunColmap(run, "image_registrator",
                {"--database_path", db_path.string(), "--input_path", (dir.path() / "tri").string(),
                 "--output_path", (dir.path() / "reg").string()},
                &message),
      0)
      << message;
  const ColmapModel model = ReadColmapModelAnyFormat(run, dir.path() / "reg");
  const ColmapImage* q = model.FindImage("query.jpg");
  ASSERT_NE(q, nullptr) << "query not registered";
  EXPECT_LT(PositionError(s.poses[query], q->cam_from_world), 0.01);
  EXPECT_LT(RotationErrorDeg(s.poses[query], q->cam_from_world), 0.05);
  int observations = 0;
  EXPECT_LT(model.MeanReprojectionError(*q, &observations), 0.1);
  EXPECT_GT(observations, 100);
  EXPECT_GT(model.points.size(), 150u);
}

}  // namespace
}  // namespace vloc
