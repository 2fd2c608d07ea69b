#pragma once
// vloc-local-reconstruct: SfM on the fly around each query with COLMAP (thesis Sec. 3.4.2,
// Tables 3.2-3.4) — an accurate 6DoF pose from a 2D image database alone.
//
// Per query (sorted, sharded with --shard):
//  1. select the database images among the top-N of the re-ranked shortlist whose camera lies
//     within --radius-m (thesis: 25 m, in the ground plane) of the anchor pose (the SR pose,
//     or the NN pose: --anchor-poses), at most --max-images, in re-ranked order;
//  2. build a COLMAP workspace from our artifacts: database.db with the cameras, images and
//     keypoints, the query's verified matches from vloc-rerank (--matches; pairs it did not
//     verify are matched here), and matches between the selected database images — all
//     pairs, or with --transitive only pairs of images that both have at least
//     --transitive-min-matches verified matches with the query (thesis "+trans.");
//  3. reconstruct (--variant):
//       sfm       `colmap mapper` from scratch; the model is in its own frame and needs
//                 vloc-geo-register;
//       sfm-init  database images fixed at their known poses: `colmap point_triangulator`,
//                 then the query registered (--registrar): `colmap image_registrator`
//                 (colmap), vloc's P3P-LO-RANSAC on the query's verified matches to the
//                 triangulated database keypoints (p3p, --pnp-* options, accepted with
//                 --min-observations inliers), or the second where the first fails
//                 (colmap-then-p3p); the model is in the world frame;
//       rgbd      indoors (thesis Sec. 4.3.3): no reconstruction, the database depth gives the
//                 3D points. The top --pose-candidates images of the re-ranked shortlist are
//                 matched to the query (--matcher sparse: mutual NN of local features; dense:
//                 coarse-to-fine on dense grids), lifted through their depth, and posed by
//                 P3P-LO-RANSAC (common/localize/rgbd_localize.h). Writes pose candidates
//                 (--output, vloc.pose_candidates) and the most-inliers poses (--poses) with
//                 the anchor pose as fallback; no geo-registration follows (stages 1-4 below
//                 describe the sfm variants);
//       global    the 3D-structure-based baseline (thesis Sec. 3.3.2): no reconstruction per
//                 query; its descriptors are matched to the points of the global model
//                 (--model, vloc-triangulate) — every point, or with --model-top-k K only those
//                 seen by the top-K shortlisted images — then P3P-LO-RANSAC (--pnp-*); records
//                 in the world frame (stage_costs and vloc-geo-register as for sfm-init);
//     A query that cannot be reconstructed is recorded with its status (too_few_images,
//     no_query_matches, reconstruction_failed, not_registered, colmap_error) and a message;
//     the stage fails only if COLMAP itself fails on every query.
//  4. record the local model: the query's pose if registered (with its observations and
//     reprojection error), the registered database cameras, and the time of each phase
//     (import, matching, reconstruction). Workspaces are temporary (--keep-workspace).
//  5. (sfm, sfm-init, with --view-synthesis-features) a query that 2-4 did not register is
//     matched and reconstructed again with database features of affine-simulated views
//     (vloc-extract --feature chunklet-sift; thesis Sec. 2.3), which match under the strong
//     viewpoint changes of queries looking across a street the database photos look along.
//
// Reads:  --dataset, --pairs (vloc-rerank's re-ranked shortlist), --query-features,
//         --database-features, --matches (vloc-rerank), --anchor-poses (SR or NN poses),
//         --view-synthesis-features (optional).
// Writes: --output local models (vloc.local_models JSON lines; docs/FORMATS.md), per shard,
//         with provenance. vloc-geo-register turns them into poses, with the fallback.
// Resumable: queries already in the output (or its .partial) are skipped.

#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/localize/global_model.h"
#include "common/localize/local_sfm.h"
#include "common/localize/rgbd_localize.h"
#include "common/retrieval/learned.h"
#include "common/matching/matcher.h"
#include "common/matching/verify.h"
#include "common/util/cli.h"
#include "common/util/shard.h"
#include "common/io/kapture.h"

namespace vloc {

enum class LocalReconstructVariant { kSfm, kSfmInit, kRgbd, kGlobal };
// sfm, sfm-init, rgbd, global
const NameTable<LocalReconstructVariant>& LocalReconstructVariants();

struct LocalReconstructOptions {
  std::filesystem::path dataset;
  DatasetParts parts;  // --mapping-part, --query-part
  std::filesystem::path pairs;
  std::filesystem::path query_features;
  std::filesystem::path database_features;
  std::filesystem::path matches;  // verified query-database matches (vloc-rerank)
  // sfm, sfm-init: database features of affine-simulated views (vloc-extract --feature
  // chunklet-sift; thesis Sec. 2.3). Where the local problem registers no query with
  // --database-features, it is matched and reconstructed again with these (rerank's matches,
  // which index the other features, not reused); the record says so ("view_synthesis").
  std::filesystem::path view_synthesis_features;
  std::filesystem::path anchor_poses;
  std::filesystem::path output;
  LocalReconstructVariant variant = LocalReconstructVariant::kSfmInit;
  // rgbd variant: candidates, matcher, depth lifting, PnP (rgbd_localize.h); --poses defaults
  // to "<output stem>.poses.txt".
  RgbdLocalizeOptions rgbd;
  std::filesystem::path poses;
  // global: the model of vloc-triangulate and how the query is matched to it (PnP: rgbd.pnp).
  std::filesystem::path model;
  ModelMatchOptions model_match;
  // global, every point (3D-direct): where the search index over the model is kept; empty =
  // "<model>.flann" beside it, "none" = built each run, never saved.
  std::string model_index;
  // rgbd: a folder for one match picture per localized query (MatchPicture of the chosen
  // candidate; vloc-evaluate shows those of its examples). Empty: none.
  std::filesystem::path match_pictures;
  // rgbd: a folder for every candidate's lifted correspondences, one file per query
  // (WriteCorrespondences, vloc.correspondences). Empty: none.
  std::filesystem::path correspondences;
  // rgbd dense: a user's network gives both levels instead of dense RootSIFT
  // (common/localize/dense_network.h): the model file, its coarse and fine output layers, and
  // its input preprocessing (default: the image at its own size).
  std::filesystem::path dense_model;
  std::vector<std::string> dense_layers;
  LearnedOptions dense_network = [] {
    LearnedOptions o;
    o.max_image_side = 0;
    return o;
  }();
  bool transitive = false;
  int transitive_min_matches = 15;
  int top_n = 200;                // shortlist entries considered (thesis: top-200)
  double radius_m = 25;           // around the anchor pose (thesis: 25 m)
  double max_view_angle_deg = 0;  // from the anchor's viewing direction (0 = any)
  int spatial_fill = 0;       // fill thin selections from the database near the anchor (0 = off)
  int max_images = 20;        // database images per local model
  int min_pair_inliers = 15;  // a database pair with fewer inliers is not imported
  int min_observations = 12;  // query registrations with fewer 2D-3D inliers are rejected
  QueryRegistrar registrar = QueryRegistrar::kColmap;  // sfm-init: who registers the query
  bool two_view_tracks = false;  // sfm-init: triangulate points seen by two images too
  // sfm-init, p3p registrar: pose-guided matching where P3P's pose has too few inliers
  // (common/localize/local_sfm.h, GuidedMatchOptions; radius 0 = off).
  GuidedMatchOptions guided;
  // sfm (and sfm-init's fallback): the mapper's initial-pair settings, "ANGLE/INLIERS/FORWARD"
  // per attempt (common/localize/local_sfm.h, MapperInit); COLMAP's defaults first.
  std::vector<std::string> mapper_init = {"16/100/0.95"};
  bool mapper_fallback = false;  // sfm-init: from scratch where the known poses register nothing
  // sfm-init: > 0 adjusts the database poses with the points, each held by priors of these
  // sigmas at its geotag (LocalSfmOptions::database_pose_sigma_m); 0 keeps them fixed.
  double database_pose_sigma_m = 0;
  double database_pose_sigma_deg = 2;
  std::vector<std::string> mapper_options;  // more of COLMAP's Mapper.* options, KEY=VALUE
  MatchOptions match;
  VerifyOptions verify;
  std::filesystem::path colmap = "colmap";
  std::filesystem::path workspace_root;  // default: the system temporary folder
  bool keep_workspace = false;
  int threads = 0;  // matching threads (0 = all cores)
  // COLMAP's threads. 1 by default: multi-threaded, COLMAP 3.8 gives slightly different
  // models from run to run (measured: 7 of 24 query poses differed), so shards would not
  // reproduce the unsharded run.
  int colmap_threads = 1;
  Shard shard;
  bool overwrite = false;

  void Check() const;
};

void AddLocalReconstructOptions(CLI::App& app, LocalReconstructOptions* options);
int RunLocalReconstruct(LocalReconstructOptions options, const nlohmann::json& resolved_options);

// The rgbd variant (rgbd_variant.cc), called by RunLocalReconstruct.
int RunRgbdLocalize(const LocalReconstructOptions& options, const nlohmann::json& resolved_options);
std::filesystem::path RgbdPosesPath(const LocalReconstructOptions& options);
// The global variant (global_variant.cc), called by RunLocalReconstruct.
int RunGlobalLocalize(const LocalReconstructOptions& options,
                      const nlohmann::json& resolved_options);

}  // namespace vloc
