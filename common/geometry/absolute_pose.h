#pragma once
// Absolute camera pose from 2D-3D correspondences with a calibrated camera: P3P inside
// LO-RANSAC, then a robust non-linear refinement of the inliers (thesis Sec. 4.3.3 and
// 4.5.3: "P3P-LO-RANSAC [30]" of Chum, Matas, Kittler, "Locally optimized RANSAC", DAGM 2003;
// the InLoc reference poses of Sec. 4.2.2 are made the same way).
//
// Input points are on the normalized image plane (distortion removed: Camera::CamFromImg),
// so any camera model works; the inlier threshold is a reprojection error in pixels, turned
// into normalized units with the camera's focal length. Two solvers, chosen by name:
//   lo-ransac  vloc's loop: minimal samples of 3, OpenCV's AP3P minimal solver (Ke &
//              Roumeliotis, CVPR 2017; up to 4 poses per sample), each scored on all points
//              (points behind the camera are outliers); every new best model is locally
//              optimized (iterated least squares on its inliers at a shrinking threshold, as
//              LO-RANSAC's inner step); stopping when the probability of having missed a
//              better all-inlier sample drops below 1 - confidence.
//   usac       OpenCV's cv::solvePnPRansac with USAC_DEFAULT (LO-RANSAC with P3P inside
//              OpenCV), for comparison (bench/localize).
// Both end with the same refinement: Ceres, angle-axis + translation, Huber loss at the
// threshold (or Cauchy at refine_cauchy_px), over the inliers; then the inliers are recounted
// at the threshold.
// Seeded: the same input and seed give the same pose.

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/geometry/pose.h"
#include "common/util/names.h"

namespace vloc {

enum class PnpSolver { kLoRansac, kUsac };
const NameTable<PnpSolver>& PnpSolverNames();  // lo-ransac, usac

struct AbsolutePoseOptions {
  PnpSolver solver = PnpSolver::kLoRansac;
  double max_error_px = 8.0;   // inlier threshold: reprojection error, pixels
  double confidence = 0.9999;  // RANSAC stopping confidence
  int max_iterations = 10000;  // samples drawn at most
  int min_iterations = 50;     // samples drawn at least
  bool refine = true;          // Ceres refinement of the inliers
  // The refinement's robust loss: 0 = Huber at max_error_px; > 0 = Cauchy at this scale (px),
  // as COLMAP's absolute pose refinement (scale 1 px), which outliers near the threshold pull
  // less.
  double refine_cauchy_px = 0;
  uint64_t seed = 1;

  void Check() const;  // throws UsageError
};

// Outcome, recorded as-is per candidate:
//   ok                        a pose with >= 4 inliers
//   too_few_correspondences   fewer than 4 points
//   degenerate                every sample was collinear or coincident
//   no_model                  no pose reached 4 inliers
struct AbsolutePoseResult {
  std::string status = "too_few_correspondences";
  Rigid3d cam_from_world;
  int num_inliers = 0;
  std::vector<char> inliers;  // per correspondence
  double mean_error_px = 0;   // over the inliers
  int iterations = 0;         // samples drawn
};

// `points2d`: normalized image coordinates (x/z, y/z); `points3d`: world coordinates, same
// order; `focal_px`: the camera's (mean) focal length, to express errors in pixels.
AbsolutePoseResult EstimateAbsolutePose(const std::vector<Eigen::Vector2d>& points2d,
                                        const std::vector<Eigen::Vector3d>& points3d,
                                        double focal_px, const AbsolutePoseOptions& options);

// Squared reprojection error in normalized units; +inf for points behind the camera.
double SquaredReprojectionError(const Rigid3d& cam_from_world, const Eigen::Vector2d& point2d,
                                const Eigen::Vector3d& point3d);

}  // namespace vloc
