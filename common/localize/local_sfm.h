#pragma once
// SfM on the fly around one query (thesis Sec. 3.4.2, Tables 3.2-3.4): the pieces that
// vloc-local-reconstruct composes per query, kept here so that other localizers (the indoor
// RGB-D variant, the 3D-structure baseline) reuse them instead of growing a stage.
//
//   SelectLocalImages        the database images of the re-ranked shortlist near the anchor
//                            pose (thesis: top-200, 25 m in the ground plane);
//   MatchLocalProblem        query-database pairs (reusing vloc-rerank's verified matches) and
//                            database-database pairs (all, or "+trans.": only pairs whose two
//                            images both match the query), each matched and verified;
//   ReconstructLocalProblem  the COLMAP workspace (database.db from our features and matches,
//                            image links, the known poses for sfm-init) and the reconstruction:
//                              sfm       `colmap mapper` from scratch (a model in its own frame),
//                                        retried with relaxed initial-pair settings
//                                        (MapperInit) where an attempt finds no model with
//                                        the query;
//                              sfm-init  database images fixed at their known poses:
//                                        `colmap point_triangulator`, then the query
//                                        registered (world frame) by one of
//                                          colmap  `colmap image_registrator`;
//                                          p3p     vloc's P3P-LO-RANSAC (absolute_pose.h) on
//                                                  the query's verified matches to the
//                                                  database keypoints COLMAP triangulated;
//                                          colmap-then-p3p  the second where the first
//                                                  registers nothing;
//                            with the outcome as a status, never an exception for a COLMAP
//                            failure on one query.
//
// Workspaces are "vloc-lr-<host>-<pid>-<query>" (common/util/workspace.h), so that
// RemoveStaleWorkspaces can tell the leftovers of a killed run (its process is gone) from a live
// run's.

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/camera/camera.h"
#include "common/colmap/colmap.h"
#include "common/localize/pose_prior_ba.h"
#include "common/geometry/absolute_pose.h"
#include "common/geometry/pose.h"
#include "common/io/features_h5.h"
#include "common/matching/matcher.h"
#include "common/matching/verify.h"
#include "common/util/progress.h"

namespace vloc {

// What the local problem knows of a database image.
struct DatabaseImage {
  std::optional<Rigid3d> pose;              // cam_from_world, if the trajectories give it
  std::optional<Eigen::Vector3d> position;  // its geotag in the local frame (kapture.h)
  const Camera* camera = nullptr;
};

struct LocalSelectionOptions {
  int top_n = 200;            // shortlist entries considered (thesis: top-200)
  double radius_m = 25;       // around the anchor, in the ground plane (thesis: 25 m)
  int max_images = 20;        // database images per local model
  bool require_pose = false;  // sfm-init: only images with a known pose
  // Images of known orientation whose optical axis is more than this from the anchor's are left
  // out (0 = off): on a street, photos of the opposite walking direction see the facades
  // mirrored, and their matches (repeated windows) fold the local model onto itself.
  double max_view_angle_deg = 0;
  // Where the shortlist gives fewer than this many images (0 = off), the database's other
  // images that pass the same tests are added, nearest to the anchor first, up to this many:
  // near a street's end or a corner few photos look the anchor's way, and retrieval ranks some
  // of them beyond top_n.
  int spatial_fill = 0;
};

// The database images among the first top_n entries of `shortlist` (re-ranked order) that have
// a position and a camera (and a pose if required) and lie within radius_m of `anchor_centre`
// in the x-y plane (and, with max_view_angle_deg and `anchor_axis`, the anchor's world viewing
// direction, look the same way); at most max_images, in shortlist order; then, with
// spatial_fill, the nearest others that pass the same tests.
// `filled`, when given, receives how many of them spatial_fill added.
std::vector<std::string> SelectLocalImages(
    const std::vector<std::string>& shortlist, const std::map<std::string, DatabaseImage>& database,
    const Eigen::Vector3d& anchor_centre, const LocalSelectionOptions& options,
    const std::optional<Eigen::Vector3d>& anchor_axis = std::nullopt, int* filled = nullptr);

// A verified pair of the local problem.
struct LocalPair {
  int a = 0, b = 0;  // indices into the problem's images (0 = the query)
  Matches inliers;
  int num_inliers = 0;
  bool reused = false;  // verified by vloc-rerank, not here
};

struct LocalMatchOptions {
  MatchOptions match;
  VerifyOptions verify;
  bool transitive = false;          // database pairs only between images that match the query
  int transitive_min_matches = 15;  // query inliers each image of such a pair needs
  int min_pair_inliers = 15;        // a pair with fewer inliers is left out of the problem
  int threads = 1;
};

struct LocalMatching {
  std::vector<LocalPair> pairs;  // kept pairs: query pairs first, then database pairs
  int query_pairs_verified = 0;  // kept query-database pairs
  int query_pairs_reused = 0;    // query pairs whose matches came from `verified_query_matches`
  int database_pairs_matched = 0;
  int database_pairs_verified = 0;  // kept database-database pairs
};

// Matches and verifies each pair (p.a, p.b) of `pairs` (indices into features/cameras), setting
// its inliers: each first image is indexed once, in parallel over options.threads; `progress`
// (optional) ticks once per pair.
void MatchPairs(const std::vector<LocalFeatures>& features,
                const std::vector<const Camera*>& cameras, const LocalMatchOptions& options,
                std::vector<LocalPair>* pairs, Progress* progress = nullptr);

// Matches the local problem. features[0] and cameras[0] are the query's; the others the
// selected database images'. verified_query_matches[i - 1], when set, are vloc-rerank's
// verified matches of the query with image i and are used as they are. Database images are
// each indexed once and matched to their later partners, in parallel over `threads`.
LocalMatching MatchLocalProblem(const std::vector<LocalFeatures>& features,
                                const std::vector<const Camera*>& cameras,
                                std::vector<std::optional<Matches>> verified_query_matches,
                                const LocalMatchOptions& options);

enum class LocalSfmEngine { kSfm, kSfmInit };

// Who registers the query into an sfm-init model (see the top of this file).
enum class QueryRegistrar { kColmap, kP3p, kColmapThenP3p };
const NameTable<QueryRegistrar>& QueryRegistrarNames();  // colmap, p3p, colmap-then-p3p

// The mapper's initial-pair settings of one attempt (COLMAP's Mapper.init_min_tri_angle,
// init_min_num_inliers, init_max_forward_motion). COLMAP's defaults (16 deg, 100, 0.95) refuse
// the pairs of a forward-moving street capture, whose triangulation angles are small and whose
// epipoles lie inside the images; relaxed attempts run only where the one before built no model
// containing the query.
struct MapperInit {
  double min_tri_angle_deg = 16;
  int min_num_inliers = 100;
  double max_forward_motion = 0.95;
  std::string ToString() const;  // "16/100/0.95"
};
// Parses "KEY=VALUE" for LocalSfmOptions::mapper_options: KEY of letters, digits and '_',
// VALUE a number or a word (no spaces); throws UsageError otherwise.
std::pair<std::string, std::string> ParseMapperOption(const std::string& text);
// Parses "ANGLE/INLIERS/FORWARD" (angle in (0, 90) degrees, inliers >= 5, forward in (0, 1]);
// throws UsageError naming the text otherwise.
MapperInit ParseMapperInit(const std::string& text);

// One mapper attempt and its outcome: ok (a model contains the query), no_query_model (models,
// none with the query), no_initial_pair (COLMAP 3.8's exit 1), colmap_error.
struct MapperAttempt {
  MapperInit init;
  std::string status;
  int models = 0;
  int images_registered = 0;  // of the chosen model (the largest with the query), or the largest
  double seconds = 0;
};

// The p3p registrar's pose-guided matching (the second half of active search: Sattler, Leibe,
// Kobbelt, "Efficient & effective prioritized matching for large-scale image-based
// localization", PAMI 2017, Sec. 4; COLMAP's guided matching does the same between two views).
// Where P3P's best pose has min_inliers or more 2D-3D inliers but fewer than the registrar
// accepts, every triangulated point in front of the query at that pose is projected into it
// and matched by descriptor (the nearest of its track's descriptors) to the query keypoints
// within radius_px of the projection, kept where the descriptors are within max_angle_rad and
// pass the ratio test against the second nearest keypoint of that window (a keypoint alone in
// it passes; one point per keypoint: the nearest) — COLMAP's guided matching criteria (its
// SiftMatching.max_distance 0.7 and max_ratio 0.8, among the candidates the geometry
// allows); then P3P-LO-RANSAC again on the verified correspondences and the guided ones, up
// to `rounds` times, each from the last pose. What it finds: query features whose pairwise
// match failed the ratio test among repeated structure, or fell on a database photo whose
// pair was not verified, although the point is seen. The acceptance stays min_pnp_inliers.
// Measured on street captures: docs/OUTDOOR.md, "Pose-guided matching".
//
// The first half of active search, direct 2D-3D matching (Sattler et al., Sec. 3), where the
// verified matches give too little to guide from (fewer than min_inliers inliers, or no pose;
// with guided matching off, fewer than the registrar accepts):
// with direct_ratio > 0 every query keypoint is matched by descriptor to all of the model's
// points (a point's distance: the nearest of its track's descriptors), kept where the nearest
// point is within max_angle_rad and nearer than direct_ratio times the second nearest point
// (one keypoint per point: the nearest); these join the verified correspondences (keypoints
// and points already linked keep their links) and P3P-LO-RANSAC runs again, then guided
// matching from its pose. What it finds: query features matched to database photos whose pairs
// were too weak to verify one by one, together enough for a pose.
struct GuidedMatchOptions {
  double radius_px = 0;        // 0 = off
  int min_inliers = 6;         // of the pose guided from
  double ratio = 0.8;          // within the window
  double max_angle_rad = 0.7;  // between unit descriptors (guided and direct)
  int rounds = 2;
  double direct_ratio = 0;  // 0 = off
  void Check() const;       // throws UsageError
};

struct LocalSfmOptions {
  LocalSfmEngine engine = LocalSfmEngine::kSfmInit;
  GeometryModel geometry = GeometryModel::kFundamental;  // written as the pairs' two-view config
  std::filesystem::path colmap = "colmap";
  std::filesystem::path workspace_root;  // default: the system temporary folder
  bool keep_workspace = false;
  // Appended to the workspace's name, so that two attempts at one query (vloc-local-reconstruct
  // --view-synthesis-features) keep separate workspaces.
  std::string workspace_tag;
  int min_pnp_inliers = 12;  // the p3p registrar's acceptance
  // sfm-init: point_triangulator keeps points seen by two images only (COLMAP drops them by
  // default: Mapper.tri_ignore_two_view_tracks), which thin local models need.
  bool two_view_tracks = false;
  int colmap_threads = 1;                                    // -1 = all cores
  QueryRegistrar registrar = QueryRegistrar::kColmap;        // sfm-init only
  AbsolutePoseOptions pnp;                                   // the p3p registrar's
  GuidedMatchOptions guided;                                 // the p3p registrar's
  std::vector<MapperInit> mapper_attempts = {MapperInit()};  // sfm: tried in order
  // More of COLMAP's Mapper.* options ("abs_pose_min_num_inliers" -> "15"), passed to mapper,
  // point_triangulator and image_registrator after vloc's own (so they override them).
  std::vector<std::pair<std::string, std::string>> mapper_options;
  // sfm-init: where the known poses register no query (GPS-noisy database poses), the same
  // problem from scratch with mapper_attempts; the model is then in its own frame.
  bool mapper_fallback = false;
  // sfm-init: > 0 refines the database poses with the points (RefineWithPosePriors,
  // pose_prior_ba.h) after point_triangulator, each pose held by a prior of this sigma on its
  // centre (m, per axis) and of database_pose_sigma_deg on its orientation; the query is then
  // registered (p3p) into the refined model, still in the world frame. 0: the poses stay fixed.
  double database_pose_sigma_m = 0;
  double database_pose_sigma_deg = 2;
};

// One local problem: images[0] is the query. Files are linked into the workspace; poses[i]
// (i >= 1) are required for sfm-init.
struct LocalProblem {
  std::vector<std::string> images;  // image keys, as in the features files
  std::vector<std::filesystem::path> files;
  std::vector<const Camera*> cameras;
  const std::vector<LocalFeatures>* features = nullptr;
  std::vector<std::optional<Rigid3d>> poses;
  const std::vector<LocalPair>* pairs = nullptr;
};

// A COLMAP workspace of `problem`: the image links under workspace/images, database.db
// (cameras, images, keypoints, the pairs' verified matches as two-view geometries of
// `geometry`'s configuration) and, where images [first_posed, n) have known poses, the input
// model workspace/input holding them (for point_triangulator). Local problems pass 1 (the
// query, image 0, has no pose) or n (mapper from scratch); the global model passes 0.
void ImportColmapWorkspace(const LocalProblem& problem, GeometryModel geometry, size_t first_posed,
                           const std::filesystem::path& workspace);
// The Mapper.* flags every COLMAP call of vloc gets: intrinsics fixed (ba_refine_* 0), the
// thread count, then options.mapper_options.
std::vector<std::string> ColmapMapperFlags(const LocalSfmOptions& options);

// One round of guided (or direct) matching: the correspondences it added (not among those
// before) and P3P's inliers on all of them afterwards.
struct GuidedRound {
  int inliers_before = 0;
  int matches = 0;           // (query keypoint, point) pairs found (guided: in the windows)
  int added = 0;             // of them, new correspondences
  int inliers = 0;           // after P3P-LO-RANSAC on the union
  int verified_inliers = 0;  // of them, correspondences from the verified matches
};

// The p3p registrar's attempt on one query.
struct QueryPnp {
  int correspondences = 0;  // (query keypoint, triangulated point) pairs through the matches
  AbsolutePoseResult pose;  // the last estimate (after guided matching, where it ran)
  std::optional<GuidedRound> direct;  // direct 2D-3D matching, where it ran
  std::vector<GuidedRound> guided;
  double seconds = 0;
};

// The query's 2D-3D correspondences: each verified match (pairs with a == 0) whose database
// keypoint has a 3D point in `triangulated` gives (query keypoint, point); a query keypoint
// matched to several points gives each. Then P3P-LO-RANSAC; when it gives a pose with
// `min_inliers` or more, the query joins `triangulated` (its keypoints, inliers linked to their
// points) and true is returned.
// With guided.direct_ratio > 0 direct matching, with guided.radius_px > 0 guided matching, as
// GuidedMatchOptions says.
bool RegisterQueryByPnp(const LocalProblem& problem, const AbsolutePoseOptions& options,
                        int min_inliers, ColmapModel* triangulated, QueryPnp* attempt,
                        const GuidedMatchOptions& guided = {});

// The guided correspondences (query keypoint, point id) of `model`'s points at `cam_from_world`
// (GuidedMatchOptions); `problem` gives the query (image 0) and the database features of the
// model's images, found by name.
std::vector<std::pair<int, int64_t>> GuidedCorrespondences(const LocalProblem& problem,
                                                           const ColmapModel& model,
                                                           const Rigid3d& cam_from_world,
                                                           const GuidedMatchOptions& options);
// The direct 2D-3D correspondences (query keypoint, point id) of `model`'s points
// (GuidedMatchOptions: direct_ratio and max_angle_rad).
std::vector<std::pair<int, int64_t>> DirectCorrespondences(const LocalProblem& problem,
                                                           const ColmapModel& model,
                                                           const GuidedMatchOptions& options);

// The outcome of the reconstruction:
//   ok                     COLMAP ran; `model` is the model containing the query, if any
//                          (sfm: the largest such of the mapper's models)
//   reconstruction_failed  the mapper found no initial pair (COLMAP 3.8 exits 1)
//   colmap_error           COLMAP failed otherwise (`message`: the command and its log tail)
struct LocalSfmResult {
  std::string status = "ok";
  std::string message;
  std::optional<ColmapModel> model;
  std::filesystem::path workspace;  // removed on return unless keep_workspace
  double import_seconds = 0, reconstruction_seconds = 0;
  std::string registered_by;                   // sfm-init: "colmap", "p3p" or "" (not registered)
  std::optional<QueryPnp> pnp;                 // sfm-init: the p3p registrar's attempt, when it ran
  int points_triangulated = 0;                 // sfm-init: points of point_triangulator's model
  std::vector<MapperAttempt> mapper_attempts;  // sfm, sfm-init's fallback: those that ran
  bool mapper_fallback = false;  // sfm-init: `model` is the mapper's, in its own frame
  std::optional<PosePriorBaResult> pose_prior_ba;  // sfm-init with database_pose_sigma_m > 0
  std::string query;                               // images[0]
};

LocalSfmResult ReconstructLocalProblem(const LocalProblem& problem, const LocalSfmOptions& options);

// The workspace folder name of a query in this process.
std::string LocalWorkspaceName(const std::string& query);
// Removes the workspaces that killed runs of this host left under `root` (their process is
// gone); a live run's are left alone. Returns how many were removed.
int RemoveStaleWorkspaces(const std::filesystem::path& root);

}  // namespace vloc
