#pragma once
// The essential matrix of two calibrated views from unit bearing vectors, for cameras that a
// normalized image plane cannot hold: spherical panoramas (thesis Sec. 2.2, whose PR features
// are matched between equirectangular images) see the whole sphere, so half of their bearings
// have z <= 0 and the image-plane solvers of OpenCV (findEssentialMat: points x/z, y/z) do not
// apply. With x1 = R x0 + t (cam1_from_cam0), E = [t]x R and f1^T E f0 = 0 for the bearings
// f0, f1 of one scene point, whatever their direction.
//
// Estimator: LO-RANSAC (Chum, Matas, Kittler, DAGM 2003) around the linear eight-point
// solver on bearings (Longuet-Higgins; the 3 x 3 matrix nearest to the least-squares solution
// with singular values (1, 1, 0)). The error of a correspondence is its angular distance to
// the epipolar planes, max(asin|f1 . n0|, asin|f0 . n1|) with n0 = E f0 / |E f0| and
// n1 = E^T f1 / |E^T f1|: radians, so one threshold serves every camera model. Scoring is
// MSAC's truncated squared error; each new best model is re-fitted on its inliers (the local
// optimization); sampling stops when the probability of a missed all-inlier sample drops below
// 1 - confidence. Then (`refine`) the relative pose that E admits with most points in front is
// refined on the inliers by Ceres — rotation and a unit translation, both angular errors as
// residuals under a Cauchy loss at the threshold — and the inliers recounted; the eight-point
// solution is algebraic, the refined one minimizes the geometric error. Seeded: the same input
// and seed give the same matrix.

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/geometry/pose.h"

namespace vloc {

struct EssentialOptions {
  double max_error_rad = 2e-3;  // inlier threshold: angle to the epipolar planes
  double confidence = 0.9999;   // RANSAC stopping confidence
  int max_iterations = 10000;   // samples drawn at most
  int min_iterations = 50;      // samples drawn at least
  bool refine = true;           // non-linear refinement of the pose on the inliers
  uint64_t seed = 1;

  void Check() const;  // throws UsageError
};

// Outcome:
//   ok                 a matrix with >= 8 inliers
//   too_few_matches    fewer than 8 correspondences
//   no_model           no matrix reached 8 inliers (or every sample was degenerate)
struct EssentialResult {
  std::string status = "too_few_matches";
  Eigen::Matrix3d essential = Eigen::Matrix3d::Zero();  // unit Frobenius norm / sqrt(2)
  Rigid3d cam1_from_cam0;     // |t| = 1; the pose E admits with most inliers in front
  std::vector<char> inliers;  // per correspondence
  int num_inliers = 0;
  int iterations = 0;
  bool refined = false;  // the refinement was kept (it lowered the robust cost)
};

// `bearings0[i]` and `bearings1[i]` are the (not necessarily unit) viewing directions of one
// correspondence in the cameras' frames.
EssentialResult EstimateEssentialFromBearings(const std::vector<Eigen::Vector3d>& bearings0,
                                              const std::vector<Eigen::Vector3d>& bearings1,
                                              const EssentialOptions& options);

// The angular error of one correspondence under `essential` (radians, as above).
double EpipolarAngle(const Eigen::Matrix3d& essential, const Eigen::Vector3d& bearing0,
                     const Eigen::Vector3d& bearing1);

// The relative pose cam1_from_cam0 (|t| = 1) of the four that E admits which puts most of the
// given correspondences in front of both cameras (positive depths along their bearings, by the
// midpoint of the two rays). `in_front`, when given, receives that count.
Rigid3d RelativePoseFromEssential(const Eigen::Matrix3d& essential,
                                  const std::vector<Eigen::Vector3d>& bearings0,
                                  const std::vector<Eigen::Vector3d>& bearings1,
                                  const std::vector<char>& use, int* in_front = nullptr);

}  // namespace vloc
