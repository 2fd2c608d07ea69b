#pragma once
// Indoor pose estimation against RGB-D database images (thesis Sec. 4.3.3, InLoc's DensePE and
// the SparsePE baseline of Sec. 4.5.3): for each of the query's top-k re-ranked database
// images, 2D-2D correspondences between the query and the database image, the database side
// lifted to 3D through its depth and pose (rgbd.h), and P3P-LO-RANSAC with the query's known
// intrinsics (absolute_pose.h). Each candidate gives a pose with its inlier count; the
// candidates go on to pose verification (vloc-verify) and the one with the most inliers is the
// "DensePE"/"SparsePE" pose.
//
// Matchers:
//   sparse  the query's and the database image's local features (RootSIFT), mutual nearest
//           neighbours without a ratio test by default (thesis Sec. 4.5.3: the ratio test
//           removes too many indoor matches);
//   dense   coarse-to-fine mutual nearest neighbours on dense grids (dense_match.h): the coarse
//           level is the features given (vloc-extract --feature dense-sift), the fine level is
//           computed from the images.
//
// Refinement by warping (vloc's, `warp_rounds`; docs/INDOOR.md): dense fine matches pair two
// 4 px grid points of images at different scales, so they are 2 px from the truth at the median
// (SIFT's: 0.45 px). A candidate's pose is refined by warping the database image through its
// depth into the query camera at that pose — the view synthesis of thesis Sec. 4.3.4, used for
// matching as Sec. 2.3 synthesizes views to match under viewpoint change — so that query and
// warp share scale and perspective; each query fine cell is searched at every pixel within
// +-warp_radius_px of its position in the warp (half that, at least 2, in later rounds), and
// the world point rendered at the best one is its correspondence for a new P3P-LO-RANSAC.

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "common/camera/camera.h"
#include "common/geometry/absolute_pose.h"
#include "common/io/features_h5.h"
#include "common/localize/dense_match.h"
#include "common/localize/rgbd.h"
#include "common/matching/matcher.h"
#include "common/util/names.h"

namespace vloc {

enum class RgbdMatcher { kSparse, kDense };
const NameTable<RgbdMatcher>& RgbdMatcherNames();  // sparse, dense
std::string RgbdMatcherName(RgbdMatcher matcher);

struct RgbdLocalizeOptions {
  RgbdMatcher matcher = RgbdMatcher::kSparse;
  int candidates = 10;      // re-ranked database images posed per query (thesis: top-10)
  int min_inliers = 12;     // a candidate pose with fewer PnP inliers is "weak": not chosen
  MatchOptions match;       // sparse matcher (mutual NN, no ratio test: set by the stage)
  DenseMatchOptions dense;  // dense matcher
  // Dense matching: rounds of refinement by warping (0 = off), the first searching
  // +-warp_radius_px around every query cell, later ones half that (at least 2).
  int warp_rounds = 0;
  int warp_radius_px = 4;
  LiftOptions lift;
  AbsolutePoseOptions pnp;

  void Check() const;  // throws UsageError
};

// One side of a pair: the features the matcher uses (sparse: local features; dense: the
// coarse level) and, for the dense matcher, the fine level.
struct MatchView {
  LocalFeatures features;
  LocalFeatures fine;  // dense only
  cv::Mat gray;        // dense with warp refinement, database side: the image
  // Dense: `fine` is a network's level (not dense RootSIFT). Then, with warp refinement, the
  // query side's fine dense RootSIFT cells searched for in the warp are `warp_cells`.
  bool network_fine = false;
  LocalFeatures warp_cells;
};

// The outcome for one database image, as recorded in the pose-candidates artifact:
//   ok                       a pose with >= min_inliers inliers
//   weak                     a pose with fewer inliers (kept in the record, never chosen)
//   no_pose / no_depth / depth_size / depth_empty   the database image cannot be lifted
//   too_few_correspondences / degenerate / no_model  PnP outcomes (absolute_pose.h)
struct PoseCandidate {
  std::string image;
  int rank = 0;  // position in the re-ranked shortlist (0-based)
  std::string status;
  std::string message;
  int matches = 0;         // 2D-2D correspondences
  int coarse_matches = 0;  // dense only
  int lifted = 0;          // of which with valid depth
  int inliers = 0;
  double mean_error_px = 0;
  Rigid3d cam_from_world;
  double matching_seconds = 0, pnp_seconds = 0, warp_seconds = 0;
  // Correspondences kept for pictures and verification: query keypoint, database keypoint
  // (hloc pixels), the database keypoint lifted to the world, and whether PnP counted it as an
  // inlier.
  std::vector<Eigen::Vector2d> query_points, database_points;
  std::vector<Eigen::Vector3d> world_points;
  std::vector<char> inlier_mask;
  // Refinement by warping (RgbdLocalizeOptions::warp_rounds): the rounds that gave a pose, and
  // the last one's inliers among its correspondences. `inliers` stays the first pass's (what
  // the candidates are ranked by), and so do the correspondences kept above (pictures,
  // WriteCorrespondences); `cam_from_world` and `mean_error_px` are the last round's.
  int warp_rounds = 0;
  int warp_inliers = 0, warp_correspondences = 0;

  bool usable() const { return status == "ok"; }
  nlohmann::json ToJson() const;  // without the correspondences
};

// Matches, lifts and poses one candidate. `load` is the database image's RGB-D (rgbd.h).
PoseCandidate EstimateCandidatePose(const MatchView& query, const Camera& query_camera,
                                    const MatchView& database, const RgbdLoad& load,
                                    const std::string& image, int rank,
                                    const RgbdLocalizeOptions& options);

// Index of the candidate with the most inliers among the usable ones (ties: better rank), or
// -1 if none is usable.
int BestCandidate(const std::vector<PoseCandidate>& candidates);

// A picture of a candidate's correspondences: the query (left) and the database image (right,
// both RGB, scaled to the query's height), PnP inliers as green lines (at most 400, evenly
// sampled), outliers as red dots, and a caption line. RGB CV_8UC3.
cv::Mat MatchPicture(const cv::Mat& query_rgb, const cv::Mat& database_rgb,
                     const PoseCandidate& candidate);
// The file name of a query's match picture: the image key with '/' replaced by '_', .jpg.
std::string MatchPictureName(const std::string& query);

// Every candidate's lifted correspondences of one query as a text artifact (vloc.correspondences
// 1, docs/FORMATS.md): the query's name in the header, then comma-separated lines of the database
// image, the query and database keypoints (hloc pixels), the world point and 1 / 0 for a PnP
// inlier. For measuring a matcher against exact ground truth
// (bench/localize/correspondence_error.py). Written atomically.
void WriteCorrespondences(const std::filesystem::path& path, const std::string& query,
                          const std::vector<PoseCandidate>& candidates);
// Its file name: the image key with '/' replaced by '_', .txt.
std::string CorrespondencesName(const std::string& query);

}  // namespace vloc
