#include "common/localize/local_sfm.h"

#include <unistd.h>

#include <algorithm>
#include <fstream>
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
using testing::TrueMatches;

TEST(LocalSfm, SelectionKeepsShortlistOrderRadiusAndCaps) {
  const Camera camera = Camera::CreatePinhole(640, 480, 500, 500, 320, 240);
  std::map<std::string, DatabaseImage> database;
  auto add = [&](const std::string& name, double x, bool pose, bool with_camera = true) {
    DatabaseImage image;
    image.position = Eigen::Vector3d(x, 0, 50);  // height is ignored
    if (pose) image.pose = Rigid3d();
    image.camera = with_camera ? &camera : nullptr;
    database[name] = image;
  };
  add("near_a", 3, true);
  add("far", 40, true);
  add("near_no_pose", 5, false);
  add("near_b", 10, true);
  add("near_no_camera", 1, true, false);
  add("near_c", 24.9, true);
  database["no_position"].camera = &camera;
  const std::vector<std::string> shortlist = {"near_c", "far",           "unknown",
                                              "near_a", "near_no_pose",  "no_position",
                                              "near_b", "near_no_camera"};
  LocalSelectionOptions options;
  EXPECT_EQ(SelectLocalImages(shortlist, database, Eigen::Vector3d::Zero(), options),
            (std::vector<std::string>{"near_c", "near_a", "near_no_pose", "near_b"}));
  options.require_pose = true;
  EXPECT_EQ(SelectLocalImages(shortlist, database, Eigen::Vector3d::Zero(), options),
            (std::vector<std::string>{"near_c", "near_a", "near_b"}));
  options.max_images = 2;
  EXPECT_EQ(SelectLocalImages(shortlist, database, Eigen::Vector3d::Zero(), options),
            (std::vector<std::string>{"near_c", "near_a"}));
  options.max_images = 20;
  options.top_n = 3;  // only near_c, far, unknown are considered
  EXPECT_EQ(SelectLocalImages(shortlist, database, Eigen::Vector3d::Zero(), options),
            (std::vector<std::string>{"near_c"}));
  options.top_n = 200;
  options.radius_m = 4;
  EXPECT_EQ(SelectLocalImages(shortlist, database, Eigen::Vector3d::Zero(), options),
            (std::vector<std::string>{"near_a"}));

  // The viewing direction: identity poses look along +z; near_b turned 90 deg about y looks
  // along -x. With --max-view-angle-deg 60 an anchor looking along +z keeps near_c and near_a,
  // one looking along -x keeps near_b; images without a pose stay (nothing to compare).
  options.radius_m = 25;
  options.require_pose = false;
  database["near_b"].pose->rotation =
      Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()));
  options.max_view_angle_deg = 60;
  EXPECT_EQ(SelectLocalImages(shortlist, database, Eigen::Vector3d::Zero(), options,
                              Eigen::Vector3d::UnitZ()),
            (std::vector<std::string>{"near_c", "near_a", "near_no_pose"}));
  EXPECT_EQ(SelectLocalImages(shortlist, database, Eigen::Vector3d::Zero(), options,
                              -Eigen::Vector3d::UnitX()),
            (std::vector<std::string>{"near_no_pose", "near_b"}));

  // Spatial fill: a shortlist that gives fewer than 3 images near the anchor is completed from
  // the database, nearest first, with the same tests (radius, view angle, camera): near_d is in
  // no shortlist; near_no_camera, far and near_b (looking away) stay out.
  options.max_view_angle_deg = 60;
  options.spatial_fill = 3;
  add("near_d", 7, true);
  const std::vector<std::string> short_list = {"near_c"};
  EXPECT_EQ(SelectLocalImages(short_list, database, Eigen::Vector3d::Zero(), options,
                              Eigen::Vector3d::UnitZ()),
            (std::vector<std::string>{"near_c", "near_a", "near_no_pose"}));
  options.spatial_fill = 4;
  int filled = -1;
  EXPECT_EQ(SelectLocalImages(short_list, database, Eigen::Vector3d::Zero(), options,
                              Eigen::Vector3d::UnitZ(), &filled),
            (std::vector<std::string>{"near_c", "near_a", "near_no_pose", "near_d"}));
  EXPECT_EQ(filled, 3);
  options.spatial_fill = 1;  // the shortlist gives enough: nothing added
  EXPECT_EQ(SelectLocalImages(short_list, database, Eigen::Vector3d::Zero(), options,
                              Eigen::Vector3d::UnitZ()),
            (std::vector<std::string>{"near_c"}));
  EXPECT_EQ(SelectLocalImages(shortlist, database, Eigen::Vector3d::Zero(), options).size(), 4u)
      << "no anchor axis: no filter";
}

LocalMatchOptions SceneMatchOptions() {
  LocalMatchOptions options;
  options.match.ratio = 0.9;
  options.verify.threshold_px = 2;
  options.threads = 2;
  return options;
}

TEST(LocalSfm, MatchingFindsTheTrueCorrespondencesReusesAndIsTransitive) {
  const Scene s = MakeScene(5);
  const std::vector<const Camera*> cameras(5, &s.camera);
  const LocalMatching all = MatchLocalProblem(s.features, cameras, {}, SceneMatchOptions());
  EXPECT_EQ(all.query_pairs_verified, 4);
  EXPECT_EQ(all.query_pairs_reused, 0);
  EXPECT_EQ(all.database_pairs_matched, 6);
  EXPECT_EQ(all.database_pairs_verified, 6);
  ASSERT_EQ(all.pairs.size(), 10u);
  for (size_t k = 0; k < all.pairs.size(); ++k) {
    const LocalPair& p = all.pairs[k];
    EXPECT_EQ(p.a == 0, k < 4) << "query pairs come first";
    const std::vector<int32_t> truth = TrueMatches(s, p.a, p.b);
    int correct = 0, shared = 0;
    for (size_t i = 0; i < truth.size(); ++i) {
      shared += truth[i] >= 0;
      correct += truth[i] >= 0 && p.inliers.matches0[i] == truth[i];
      if (p.inliers.matches0[i] >= 0) {
        EXPECT_EQ(p.inliers.matches0[i], truth[i]);
      }
    }
    EXPECT_GE(correct, shared * 9 / 10) << p.a << "-" << p.b;
    EXPECT_EQ(p.num_inliers, p.inliers.NumMatches());
  }

  // Matches verified elsewhere are used as given; a weak pair is left out.
  std::vector<std::optional<Matches>> verified(4);
  verified[1] = Matches{TrueMatches(s, 0, 2), {}};
  verified[2] = Matches{std::vector<int32_t>(s.features[0].size(), -1), {}};
  verified[2]->matches0[0] = 0;
  const LocalMatching reused =
      MatchLocalProblem(s.features, cameras, verified, SceneMatchOptions());
  EXPECT_EQ(reused.query_pairs_reused, 2);
  EXPECT_EQ(reused.query_pairs_verified, 3);
  ASSERT_GE(reused.pairs.size(), 2u);
  EXPECT_TRUE(reused.pairs[1].reused);
  EXPECT_EQ(reused.pairs[1].inliers.matches0, TrueMatches(s, 0, 2));

  // +trans.: image 3 has one query match, so none of its database pairs is matched.
  LocalMatchOptions transitive = SceneMatchOptions();
  transitive.transitive = true;
  const LocalMatching trans = MatchLocalProblem(s.features, cameras, verified, transitive);
  EXPECT_EQ(trans.database_pairs_matched, 3);  // 1-2, 1-4, 2-4
}

// A local problem over a scene: `query` first, then the other cameras as database images.
struct SceneLocalProblem {
  std::vector<LocalFeatures> features;
  std::vector<LocalPair> pairs;
  LocalProblem problem;

  SceneLocalProblem(const Scene& s, int query) {
    std::vector<int> order = {query};
    for (int c = 0; c < static_cast<int>(s.poses.size()); ++c)
      if (c != query) order.push_back(c);
    for (int c : order) {
      problem.images.push_back(c == query ? "query.jpg" : "db/" + std::to_string(c) + ".jpg");
      problem.files.push_back("/nonexistent/" + problem.images.back());
      problem.cameras.push_back(&s.camera);
      problem.poses.push_back(c == query ? std::nullopt : std::optional<Rigid3d>(s.poses[c]));
      features.push_back(s.features[c]);
    }
    problem.features = &features;
    problem.pairs = &pairs;
  }
  // All pairs matched and verified (SceneMatchOptions).
  void MatchAll() {
    pairs = MatchLocalProblem(features, problem.cameras, {}, SceneMatchOptions()).pairs;
  }
  SceneLocalProblem(const SceneLocalProblem&) = delete;
};

// A wrapper around the real colmap whose `command` copies its input model to its output
// unchanged (registers or triangulates nothing), after the shell lines `prelude`.
fs::path ColmapCopyingThrough(const fs::path& dir, const std::string& command,
                              const std::string& prelude = "") {
  const fs::path wrapper = dir / ("colmap-copying-" + command);
  std::ofstream(wrapper) << "#!/bin/bash\n"
                         << prelude << "if [ \"$1\" = " << command
                         << " ]; then\n"
                            "  while [ $# -gt 0 ]; do\n"
                            "    case $1 in --input_path) in=$2;; --output_path) out=$2;; esac\n"
                            "    shift\n"
                            "  done\n"
                            "  cp \"$in\"/* \"$out\"/; exit 0\n"
                            "fi\n"
                            "exec colmap \"$@\"\n";
  fs::permissions(wrapper, fs::perms::owner_all);
  return wrapper;
}

// The sfm-init path with the real COLMAP: database images fixed at their poses, the query
// registered within 1 cm, by image_registrator or by vloc's P3P.
TEST(LocalSfm, SfmInitRegistersTheQueryWithColmapOrP3p) {
  TempDir dir;
  const Scene s = MakeScene(6);
  const int query = 3;
  SceneLocalProblem local(s, query);
  local.MatchAll();
  LocalSfmOptions options;
  options.workspace_root = dir.path();
  LocalSfmResult result = ReconstructLocalProblem(local.problem, options);
  ASSERT_EQ(result.status, "ok") << result.message;
  ASSERT_TRUE(result.model);
  const ColmapImage* q = result.model->FindImage("query.jpg");
  ASSERT_NE(q, nullptr);
  EXPECT_LT(PositionError(s.poses[query], q->cam_from_world), 0.01);
  EXPECT_LT(RotationErrorDeg(s.poses[query], q->cam_from_world), 0.05);
  EXPECT_FALSE(fs::exists(result.workspace)) << "the workspace is temporary";
  EXPECT_EQ(result.workspace.filename().string(), LocalWorkspaceName("query.jpg"));
  EXPECT_EQ(result.registered_by, "colmap");

  // The p3p registrar: the query posed by P3P-LO-RANSAC against the points COLMAP triangulated
  // from the database images (no image_registrator); as a fallback (colmap-then-p3p) when
  // image_registrator registers nothing (a wrapper that copies the model through unchanged);
  // and without matches, no registration and the attempt's status.
  options.registrar = QueryRegistrar::kP3p;
  result = ReconstructLocalProblem(local.problem, options);
  ASSERT_EQ(result.status, "ok") << result.message;
  ASSERT_TRUE(result.model && result.pnp);
  EXPECT_EQ(result.registered_by, "p3p");
  EXPECT_GT(result.points_triangulated, 50);
  EXPECT_GE(result.pnp->pose.num_inliers, 0.9 * result.pnp->correspondences);
  q = result.model->FindImage("query.jpg");
  ASSERT_NE(q, nullptr);
  EXPECT_LT(PositionError(s.poses[query], q->cam_from_world), 0.01);
  EXPECT_LT(RotationErrorDeg(s.poses[query], q->cam_from_world), 0.05);
  int observations = 0;
  EXPECT_LT(result.model->MeanReprojectionError(*q, &observations), 1.0);
  EXPECT_EQ(observations, result.pnp->pose.num_inliers);

  options.colmap = ColmapCopyingThrough(dir.path(), "image_registrator");
  options.registrar = QueryRegistrar::kColmap;
  result = ReconstructLocalProblem(local.problem, options);
  ASSERT_EQ(result.status, "ok") << result.message;
  EXPECT_EQ(result.registered_by, "");
  EXPECT_FALSE(result.pnp);
  EXPECT_EQ(result.model->FindImage("query.jpg"), nullptr);
  options.registrar = QueryRegistrar::kColmapThenP3p;
  result = ReconstructLocalProblem(local.problem, options);
  EXPECT_EQ(result.registered_by, "p3p");
  ASSERT_NE(result.model->FindImage("query.jpg"), nullptr);
  EXPECT_LT(PositionError(s.poses[query], result.model->FindImage("query.jpg")->cam_from_world),
            0.01);

  local.pairs.erase(std::remove_if(local.pairs.begin(), local.pairs.end(),
                                   [](const LocalPair& p) { return p.a == 0; }),
                    local.pairs.end());
  options.registrar = QueryRegistrar::kP3p;
  result = ReconstructLocalProblem(local.problem, options);
  ASSERT_EQ(result.status, "ok") << result.message;
  EXPECT_EQ(result.registered_by, "");
  ASSERT_TRUE(result.pnp);
  EXPECT_EQ(result.pnp->correspondences, 0);
  EXPECT_EQ(result.pnp->pose.status, "too_few_correspondences");
  EXPECT_EQ(result.model->FindImage("query.jpg"), nullptr);
}

// The model COLMAP would triangulate from the scene's database cameras, built directly: every
// scene point seen by a database camera, its keypoints linked to it (point id = scene index).
ColmapModel SceneModel(const Scene& s, const LocalProblem& problem, int query) {
  ColmapModel model;
  model.cameras[1] = s.camera;
  int id = 1;
  for (int c = 0; c < static_cast<int>(s.poses.size()); ++c) {
    if (c == query) continue;
    ColmapImage image;
    image.image_id = id++;
    image.camera_id = 1;
    image.name = "db/" + std::to_string(c) + ".jpg";
    EXPECT_NE(std::find(problem.images.begin(), problem.images.end(), image.name),
              problem.images.end());
    image.cam_from_world = s.poses[c];
    for (int k = 0; k < s.features[c].size(); ++k) {
      image.points2d.push_back(ColmapFromHlocPixel(s.features[c].keypoints.row(k).cast<double>()));
      const int point = s.point_of_keypoint[c][k];
      image.point3d_ids.push_back(point);
      model.points[point].xyz = s.points[point];
    }
    model.images[image.image_id] = image;
  }
  return model;
}

// The query joined `model` at `truth` (< 1 mm, 0.01 deg), each inlier keypoint linked once.
void ExpectRegisteredAtTruth(const ColmapModel& model, const Rigid3d& truth,
                             const QueryPnp& attempt) {
  const ColmapImage* q = model.FindImage("query.jpg");
  ASSERT_NE(q, nullptr);
  EXPECT_LT(PositionError(truth, q->cam_from_world), 1e-3);
  EXPECT_LT(RotationErrorDeg(truth, q->cam_from_world), 0.01);
  int observations = 0;
  model.MeanReprojectionError(*q, &observations);
  EXPECT_EQ(observations, attempt.pose.num_inliers) << "each keypoint and point once";
}

// Pose-guided matching (GuidedMatchOptions): a query verified with one database photo on only
// 8 keypoints (the registrar asks for 12) is not registered without it; with it, the points
// projected at P3P's 8-inlier pose find their query keypoints by descriptor, and the query
// registers at the true pose. A keypoint with a twin of the same descriptor 2 px away fails
// the window's ratio test; from a pose 2 m off, the windows hold the wrong keypoints, whose
// descriptors are too far; a pose with fewer inliers than guided.min_inliers is not guided
// from.
TEST(LocalSfm, GuidedMatchingRegistersAQueryWithTooFewVerifiedMatches) {
  const Scene s = MakeScene(6);
  const int query = 3;
  SceneLocalProblem local(s, query);
  // Descriptors as sparse as SIFT's (random pairs about 65 deg apart; the scene's uniform ones
  // are 41 deg apart, at COLMAP's 0.7 rad limit): each component cubed, renormalized.
  for (LocalFeatures& f : local.features) {
    f.descriptors = f.descriptors.array().cube();
    f.descriptors.colwise().normalize();
  }
  const ColmapModel model = SceneModel(s, local.problem, query);
  auto verified_on = [&](int keypoints) {
    LocalPair pair;
    pair.a = 0;
    pair.b = 1;  // db/0.jpg
    const std::vector<int32_t> all = TrueMatches(s, query, 0);
    pair.inliers.matches0.assign(all.size(), -1);
    int kept = 0;
    for (size_t k = 0; k < all.size() && kept < keypoints; k += 3) {
      if (all[k] < 0) continue;
      pair.inliers.matches0[k] = all[k];
      ++kept;
    }
    local.pairs = {pair};
  };
  verified_on(8);
  AbsolutePoseOptions pnp;
  GuidedMatchOptions guided;
  ColmapModel without = model, with = model;
  QueryPnp attempt;
  EXPECT_FALSE(RegisterQueryByPnp(local.problem, pnp, 12, &without, &attempt));
  EXPECT_EQ(attempt.correspondences, 8);
  EXPECT_EQ(attempt.pose.num_inliers, 8);
  EXPECT_TRUE(attempt.guided.empty());
  EXPECT_EQ(without.FindImage("query.jpg"), nullptr);

  guided.radius_px = 8;
  attempt = {};
  ASSERT_TRUE(RegisterQueryByPnp(local.problem, pnp, 12, &with, &attempt, guided));
  ASSERT_FALSE(attempt.guided.empty());
  EXPECT_EQ(attempt.guided[0].inliers_before, 8);
  // Every other scene point the query sees and some database photo sees.
  EXPECT_GT(attempt.guided[0].added, 100);
  EXPECT_EQ(attempt.guided.back().inliers, attempt.pose.num_inliers);
  ExpectRegisteredAtTruth(with, s.poses[query], attempt);

  // The window's ratio test: keypoint 0 of the query gets a twin 2 px away.
  std::vector<LocalFeatures>& features = local.features;
  LocalFeatures& f = features[0];
  const int n = f.size();
  f.keypoints.conservativeResize(n + 1, 2);
  f.keypoints.row(n) = f.keypoints.row(0) + Eigen::RowVector2f(2, 0);
  f.descriptors.conservativeResize(128, n + 1);
  f.descriptors.col(n) = f.descriptors.col(0);
  auto found = GuidedCorrespondences(local.problem, model, s.poses[query], guided);
  const int twin_point = s.point_of_keypoint[query][0];
  EXPECT_GT(found.size(), 150u);
  for (const auto& [k, point] : found) {
    EXPECT_NE(k, 0);
    EXPECT_NE(k, n);
    EXPECT_NE(point, twin_point);
    if (k < n) EXPECT_EQ(point, s.point_of_keypoint[query][k]);
  }
  Rigid3d off = s.poses[query];
  off.translation += Eigen::Vector3d(2, 0, 0);
  EXPECT_LT(GuidedCorrespondences(local.problem, model, off, guided).size(), 5u);
  GuidedMatchOptions any_angle = guided;
  any_angle.max_angle_rad = M_PI / 2;
  EXPECT_GT(GuidedCorrespondences(local.problem, model, off, any_angle).size(), 20u)
      << "the descriptor angle is what refuses them";

  verified_on(5);
  guided.min_inliers = 6;
  attempt = {};
  ColmapModel few = model;
  EXPECT_FALSE(RegisterQueryByPnp(local.problem, pnp, 12, &few, &attempt, guided));
  EXPECT_TRUE(attempt.guided.empty());
  EXPECT_THROW(GuidedMatchOptions{-1}.Check(), UsageError);
  EXPECT_THROW(GuidedMatchOptions{0.1}.Check(), UsageError) << "a grid of 0.1 px cells";
  GuidedMatchOptions bad;
  bad.min_inliers = 3;
  EXPECT_THROW(bad.Check(), UsageError);
  bad = {};
  bad.max_angle_rad = 2;
  EXPECT_THROW(bad.Check(), UsageError);
}

// Direct 2D-3D matching (GuidedMatchOptions::direct_ratio): a query verified on 3 keypoints
// (too few for P3P) is matched by descriptor to all of the model's points and registers at the
// true pose; a keypoint whose descriptor lies halfway between two points' fails the ratio
// test; without it (ratio 0) nothing registers, and bad ratios are refused.
TEST(LocalSfm, DirectMatchingRegistersAQueryWithoutEnoughVerifiedMatches) {
  const Scene s = MakeScene(6);
  const int query = 3;
  SceneLocalProblem local(s, query);
  for (LocalFeatures& f : local.features) {  // SIFT-like sparse descriptors, as above
    f.descriptors = f.descriptors.array().cube();
    f.descriptors.colwise().normalize();
  }
  const ColmapModel model = SceneModel(s, local.problem, query);
  LocalPair pair;
  pair.a = 0;
  pair.b = 1;  // db/0.jpg
  const std::vector<int32_t> all = TrueMatches(s, query, 0);
  pair.inliers.matches0.assign(all.size(), -1);
  for (size_t k = 0, kept = 0; k < all.size() && kept < 3; ++k)
    if (all[k] >= 0) pair.inliers.matches0[k] = all[k], ++kept;
  local.pairs = {pair};
  AbsolutePoseOptions pnp;
  GuidedMatchOptions options;
  ColmapModel without = model, with = model;
  QueryPnp attempt;
  EXPECT_FALSE(RegisterQueryByPnp(local.problem, pnp, 12, &without, &attempt, options));
  EXPECT_EQ(attempt.correspondences, 3);
  EXPECT_FALSE(attempt.direct);

  options.direct_ratio = 0.8;
  attempt = {};
  ASSERT_TRUE(RegisterQueryByPnp(local.problem, pnp, 12, &with, &attempt, options));
  ASSERT_TRUE(attempt.direct);
  EXPECT_EQ(attempt.direct->inliers_before, 0);
  EXPECT_GT(attempt.direct->added, 150);
  EXPECT_EQ(attempt.direct->inliers, attempt.pose.num_inliers);
  EXPECT_TRUE(attempt.guided.empty()) << "guided matching is off";
  ExpectRegisteredAtTruth(with, s.poses[query], attempt);

  // Every correspondence is the true one; a keypoint halfway between two points is refused.
  LocalFeatures& f = local.features[0];
  const int n = f.size();
  const int a = s.point_of_keypoint[query][0], b = s.point_of_keypoint[query][1];
  f.keypoints.conservativeResize(n + 1, 2);
  f.keypoints.row(n) = f.keypoints.row(2);
  f.descriptors.conservativeResize(Eigen::NoChange, n + 1);
  f.descriptors.col(n) = (f.descriptors.col(0) + f.descriptors.col(1)).normalized();
  const auto found = DirectCorrespondences(local.problem, model, options);
  EXPECT_GT(found.size(), 150u);
  std::set<int64_t> points;
  for (const auto& [k, point] : found) {
    EXPECT_NE(k, n) << "between points " << a << " and " << b;
    if (k < n) EXPECT_EQ(point, s.point_of_keypoint[query][k]);
    EXPECT_TRUE(points.insert(point).second) << "one keypoint per point";
  }

  GuidedMatchOptions bad;
  bad.direct_ratio = 1.5;
  EXPECT_THROW(bad.Check(), UsageError);
  bad.direct_ratio = -0.1;
  EXPECT_THROW(bad.Check(), UsageError);
}

// The mapper's attempts: one that finds no initial pair (a wrapper refusing COLMAP's default
// 16 deg the way COLMAP 3.8 does), then a relaxed one that reconstructs; each attempt recorded.
// sfm-init's mapper fallback: where the known poses register nothing (a point_triangulator
// that triangulates nothing), the same problem from scratch, in the model's own frame.
TEST(LocalSfm, MapperRetriesRelaxedInitAndSfmInitFallsBackToIt) {
  TempDir dir;
  const Scene s = MakeScene(6);
  const int query = 3;
  SceneLocalProblem local(s, query);
  local.MatchAll();
  LocalSfmOptions options;
  options.workspace_root = dir.path();
  options.colmap = ColmapCopyingThrough(
      dir.path(), "point_triangulator",
      "if [ \"$1\" = mapper ] && [[ \" $* \" == *' --Mapper.init_min_tri_angle 16 '* ]]; then\n"
      "  echo 'ERROR: failed to create sparse model' >&2; exit 1\n"
      "fi\n");
  options.engine = LocalSfmEngine::kSfm;
  LocalSfmResult result = ReconstructLocalProblem(local.problem, options);
  EXPECT_EQ(result.status, "reconstruction_failed");
  ASSERT_EQ(result.mapper_attempts.size(), 1u);
  EXPECT_EQ(result.mapper_attempts[0].status, "no_initial_pair");

  options.mapper_attempts = {ParseMapperInit("16/100/0.95"), ParseMapperInit("4/30/0.99")};
  result = ReconstructLocalProblem(local.problem, options);
  ASSERT_EQ(result.status, "ok") << result.message;
  ASSERT_EQ(result.mapper_attempts.size(), 2u);
  EXPECT_EQ(result.mapper_attempts[0].status, "no_initial_pair");
  EXPECT_EQ(result.mapper_attempts[1].status, "ok");
  EXPECT_EQ(result.mapper_attempts[1].init.ToString(), "4/30/0.99");
  ASSERT_TRUE(result.model && result.model->FindImage("query.jpg"));
  EXPECT_EQ(result.mapper_attempts[1].images_registered, 6);

  options.engine = LocalSfmEngine::kSfmInit;
  options.registrar = QueryRegistrar::kP3p;
  result = ReconstructLocalProblem(local.problem, options);
  EXPECT_EQ(result.status, "ok");
  EXPECT_EQ(result.registered_by, "");
  EXPECT_FALSE(result.mapper_fallback);
  EXPECT_TRUE(result.mapper_attempts.empty());
  options.mapper_fallback = true;
  result = ReconstructLocalProblem(local.problem, options);
  ASSERT_EQ(result.status, "ok") << result.message;
  EXPECT_TRUE(result.mapper_fallback);
  EXPECT_EQ(result.registered_by, "");
  ASSERT_EQ(result.mapper_attempts.size(), 2u);
  ASSERT_TRUE(result.model && result.model->FindImage("query.jpg"));

  EXPECT_THROW(ParseMapperInit("16/100"), UsageError);
  EXPECT_THROW(ParseMapperInit("0/100/0.95"), UsageError);
  EXPECT_THROW(ParseMapperInit("16/100/1.5"), UsageError);
  EXPECT_THROW(ParseMapperInit("16/100/0.95x"), UsageError);
}

// COLMAP's outcomes become statuses (a fake colmap that fails the way COLMAP 3.8 does), and
// --keep-workspace keeps the workspace with its database and links.
TEST(LocalSfm, ColmapFailuresAreStatuses) {
  TempDir dir;
  const Scene s = MakeScene(3);
  const SceneLocalProblem local(s, 0);
  const LocalProblem& problem = local.problem;
  auto fake = [&](const std::string& name, const std::string& body) {
    const fs::path path = dir.path() / name;
    std::ofstream(path) << "#!/bin/sh\n" << body << "\n";
    fs::permissions(path, fs::perms::owner_all);
    return path;
  };
  LocalSfmOptions options;
  options.workspace_root = dir.path();
  options.engine = LocalSfmEngine::kSfm;
  options.colmap = fake("no_pair", "echo 'failed to create sparse model' >&2; exit 1");
  LocalSfmResult result = ReconstructLocalProblem(problem, options);
  EXPECT_EQ(result.status, "reconstruction_failed") << result.message;
  options.colmap = fake("abort", "echo 'Check failed: bundle_adjuster.Solve' >&2; exit 134");
  result = ReconstructLocalProblem(problem, options);
  EXPECT_EQ(result.status, "colmap_error");
  EXPECT_NE(result.message.find("colmap mapper exited 134"), std::string::npos) << result.message;
  options.engine = LocalSfmEngine::kSfmInit;
  options.keep_workspace = true;
  result = ReconstructLocalProblem(problem, options);
  EXPECT_EQ(result.status, "colmap_error");
  EXPECT_NE(result.message.find("point_triangulator"), std::string::npos) << result.message;
  EXPECT_TRUE(fs::exists(result.workspace / "database.db"));
  EXPECT_TRUE(fs::exists(result.workspace / "input" / "images.txt"));
  EXPECT_TRUE(fs::is_symlink(result.workspace / "images" / "db" / "1.jpg"));
}

TEST(LocalSfm, StaleWorkspacesOfDeadProcessesAreRemoved) {
  TempDir dir;
  const std::string mine = LocalWorkspaceName("q.jpg");
  const std::string prefix = mine.substr(0, mine.find(std::to_string(getpid())));
  fs::create_directories(dir / mine);
  fs::create_directories(dir / (prefix + "999999999-q_jpg"));  // no such process
  fs::create_directories(dir / (prefix + "1-q_jpg"));          // init: alive
  fs::create_directories(dir / "vloc-lr-otherhost-999999999-q_jpg");
  EXPECT_EQ(RemoveStaleWorkspaces(dir.path()), 1);
  EXPECT_TRUE(fs::exists(dir / mine));
  EXPECT_TRUE(fs::exists(dir / (prefix + "1-q_jpg")));
  EXPECT_TRUE(fs::exists(dir / "vloc-lr-otherhost-999999999-q_jpg"));
  EXPECT_FALSE(fs::exists(dir / (prefix + "999999999-q_jpg")));
}

}  // namespace
}  // namespace vloc
