#pragma once
// View synthesis and feature chunklets (thesis Sec. 2.3.2-2.3.3): the database (target) image
// is warped by the affine maps of Eq. 2.5 that simulate viewpoint changes — absolute tilts
// t in {1, sqrt2, 2, 2 sqrt2, 4, 4 sqrt2} and longitudes phi in [0, pi) with step
// Delta phi = 72 deg / t, ASIFT's sampling (Morel & Yu, SIAM J. Imaging Sci. 2009) —, SIFT is
// extracted from every view and mapped back to the original image, and features that are the
// same keypoint seen from several views are grouped into chunklets by Alg. 1 with the tests of
// Eq. 2.6 (position within 3 px, area ratio > 0.7, orientation within pi/8). Each chunklet
// gives one keypoint (the members' mean position), its mean descriptor and the covariance of
// its descriptors (Eq. 2.7), stored as its non-zero eigenpairs (DescriptorVariation).
//
// Choices where the thesis is silent, or deviations:
//   - a view is made as ASIFT makes it: rotate by phi, blur along x with sigma 0.8 sqrt(t^2-1)
//     (anti-aliasing), subsample x by t; keypoints near the warped image's border (where the
//     view shows nothing) are not detected;
//   - Alg. 1 picks the next seed at random; here the strongest remaining feature is the seed
//     (deterministic, and the chunklet's centre starts at its best-localized member);
//   - Eq. 2.6's area test sqrt(|E_i E_j^-1|) > T_s is applied symmetrically
//     (min(r, 1/r) > T_s), so the outcome does not depend on which feature is the seed.

#include <vector>

#include <opencv2/core.hpp>

#include <Eigen/Core>

#include "common/features/sift.h"
#include "common/io/features_h5.h"

namespace vloc {

struct AffineSimulationOptions {
  std::vector<double> tilts = {1.0, 1.4142135623730951, 2.0, 2.8284271247461903,
                               4.0, 5.656854249492381};
  double longitude_step_deg = 72.0;  // Delta phi = step / t
  double antialias_sigma = 0.8;      // ASIFT's c in sigma = c sqrt(t^2 - 1)

  void Check() const;
};

struct ChunkletOptions {
  double max_distance_px = 3.0;     // T_u
  double min_area_ratio = 0.7;      // T_s
  double max_angle_rad = M_PI / 8;  // T_v
  int max_chunklets = 0;            // keep the largest (then strongest) N; 0 = all

  void Check() const;
};

// One simulated view: out(A x + b) = in(x), pixels in OpenCV's convention (centres at
// integers, the same as hloc's).
struct AffineView {
  double tilt = 1;
  double longitude_deg = 0;
  Eigen::Matrix2d A = Eigen::Matrix2d::Identity();
  Eigen::Vector2d b = Eigen::Vector2d::Zero();
  cv::Mat image;
  cv::Mat mask;  // where the view shows the original image (detection mask)
};

// The (tilt, longitude) pairs of the sampling, t = 1 first.
std::vector<std::pair<double, double>> AffineViewParameters(const AffineSimulationOptions& options);
AffineView SynthesizeAffineView(const cv::Mat& gray, double tilt, double longitude_deg,
                                double antialias_sigma);

// A feature of some view, mapped back to the original image (Alg. 1, step 1).
struct ViewFeature {
  Eigen::Vector2d position;     // u' = A^-1 (u - b), hloc pixels of the original
  Eigen::Matrix2d ellipse;      // E = s^2 (A^T A)^-1
  Eigen::Vector2d orientation;  // v' = A^-1 v, unit
  float score = 0;
  int view = 0;
};

struct ViewFeatures {
  std::vector<ViewFeature> features;
  DescriptorMatrix descriptors;  // D x N, as the SIFT options give them
  int views = 0;
  int image_width = 0, image_height = 0;
  // All features as plain local features (what ASIFT-style matching uses): position, the
  // ellipse's equivalent scale (det E)^(1/4), the orientation's angle.
  LocalFeatures AsLocalFeatures() const;
};

// SIFT on every view of the sampling (views in parallel on `threads` threads, 0 = all).
ViewFeatures ExtractViewFeatures(const cv::Mat& gray, const SiftOptions& sift,
                                 const AffineSimulationOptions& options, int threads = 1);

struct Chunklets {
  LocalFeatures features;         // one keypoint per chunklet
  DescriptorVariation variation;  // its members' covariance
  int singletons = 0;             // chunklets of one feature (no covariance)
};

// Alg. 1 + Eq. 2.7.
Chunklets GroupChunklets(const ViewFeatures& views, const ChunkletOptions& options);

// Eq. 2.8: Sigma_common = (1/N) sum_i N_i Sigma_i over all chunklets of all images (D x D);
// `features` counts N. Accumulate with AddChunklets, read with Covariance().
class CommonCovariance {
 public:
  explicit CommonCovariance(int dimension);
  void Add(const DescriptorVariation& variation);
  Eigen::MatrixXd Covariance() const;  // throws Error if nothing was added
  int64_t features() const { return features_; }
  int dimension() const { return static_cast<int>(scatter_.rows()); }

 private:
  Eigen::MatrixXd scatter_;
  int64_t features_ = 0;
};

}  // namespace vloc
