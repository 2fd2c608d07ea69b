#pragma once
// Matching into a target (database) image whose features carry their descriptor variation
// under viewpoint change (thesis Sec. 2.3.4, Eq. 2.9): for a query descriptor x and target
// feature i with mean x_i and covariance Sigma_i,
//     D_M(x, i) = sqrt((x - x_i)^T Sigma_i^-1 (x - x_i)),
// nearest neighbour over the target's features, then Lowe's ratio test on D_M.
//
// Metrics:
//   euclidean    plain L2 (SIFT / RootSIFT baselines; no variation needed)
//   common       Sigma_i = Sigma_common (RCA, Eq. 2.8) for every feature: descriptors are
//                whitened once by W = Sigma_common^-1/2 and FLANN searches the whitened space
//                exactly as it searches plain descriptors
//   per-feature  Sigma_i from feature i's chunklet (Eq. 2.7). FLANN over the
//                common-whitened means proposes `candidates` target features per query
//                descriptor; each is re-scored with its own Sigma_i, and the best two
//                re-scored distances make the ratio test (`exact`: all target features).
//
// Covariances: eigenvalues below the floor eps * s^2 are raised to it (thesis: eps = 1e-5; s^2
// is the mean squared norm of the target's descriptors, so eps means the same for SIFT,
// whose descriptors have norm ~512, and unit-norm RootSIFT). With prior_weight kappa > 0,
// Sigma_i is shrunk towards the common covariance as kappa pseudo-observations,
//     Sigma_i' = (N_i Sigma_i + kappa Sigma_common) / (N_i + kappa),
// (kappa = 0: the thesis's Sigma_i). A chunklet of one feature has no covariance (counted,
// common_fallbacks()): with kappa = 0 it uses Sigma_common; with kappa > 0 the formula gives
// it kappa / (1 + kappa) Sigma_common. bench/matching measured kappa = 1 ahead of the thesis's
// kappa = 0 (docs/MATCHING.md), so it is the default.
//
// Per-feature distances cost O(D r) with the chunklet's rank r <= N_i - 1: in the
// coordinates y = W (x - x_i) in which the common part is alpha I,
//     D^2 = (|y|^2 - sum_k w_k (z_k^T y)^2) / alpha,
// z_k orthonormal, w_k in [0, 1) (Woodbury).

#include <filesystem>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "common/io/features_h5.h"
#include "common/io/format.h"
#include "common/matching/knn.h"
#include "common/util/names.h"

namespace vloc {

enum class DescriptorMetric { kEuclidean, kCommon, kPerFeature };
const NameTable<DescriptorMetric>& DescriptorMetricNames();  // euclidean, common, per-feature

struct TargetMatchOptions {
  DescriptorMetric metric = DescriptorMetric::kPerFeature;
  double ratio = 0.8;              // on D_M (not squared); 0 or >= 1 disables it
  double eigenvalue_floor = 1e-5;  // eps, relative to the mean squared descriptor norm
  double prior_weight = 1;         // kappa (per-feature), see above
  int candidates = 16;             // per-feature: FLANN proposals re-scored per query feature
  int checks = 64;                 // FLANN leaves visited per lookup
  bool exact = false;              // brute force instead of FLANN
  // Keep a match only if the query descriptor is also its target feature's nearest query
  // descriptor under that feature's own D_M (hloc's NN-mutual). Per-feature: the target
  // feature's `candidates` nearest queries in the common-whitened space, re-scored with its
  // Sigma_i, as the forward search proposes and re-scores (`exact`: all queries).
  bool mutual = false;

  void Check() const;
};

// W = V diag(max(lambda, floor))^-1/2 V^T of a symmetric covariance (D x D).
Eigen::MatrixXd WhiteningTransform(const Eigen::MatrixXd& covariance, double floor);

// The common covariance of thesis Eq. 2.8 trained on a set of chunklet-sift images
// (vloc-train --type rca): HDF5 vloc.rca_model, /covariance float32 D x D, root attribute
// vloc_rca_features (N, the features it was estimated from).
inline constexpr FormatId kRcaModelFormat{"rca_model", 1};
struct RcaModel {
  Eigen::MatrixXd covariance;
  int64_t features = 0;
};
void WriteRcaModel(const std::filesystem::path& path, const RcaModel& model);
RcaModel ReadRcaModel(const std::filesystem::path& path);

class TargetMatcher {
 public:
  // `target` D x N. `variation` (of the target's N features) is required by per-feature;
  // `common` (D x D) by common, and by per-feature for singletons and the proposals — when
  // null, the common covariance of the target's own chunklets (Eq. 2.8 over this image).
  TargetMatcher(const DescriptorMatrix& target, const DescriptorVariation* variation,
                const Eigen::MatrixXd* common, const TargetMatchOptions& options);
  ~TargetMatcher();
  TargetMatcher(const TargetMatcher&) = delete;
  TargetMatcher& operator=(const TargetMatcher&) = delete;

  // For each query descriptor (D x M): its target feature or -1, score 1 / (1 + D_M).
  // Thread-safe.
  Matches Match(const DescriptorMatrix& query) const;

  int num_target() const { return static_cast<int>(target_.rows()); }
  int common_fallbacks() const { return common_fallbacks_; }

 private:
  struct PerFeature {
    double alpha = 1;
    bool whitened = false;    // y = W d (common part), else y = d
    int first = 0, rank = 0;  // columns of z_ / weights_
  };
  double Distance2(const float* x, const float* x_whitened, int i) const;
  // Drops the matches of `out` that are not mutual (options_.mutual); `raw` and `searched`
  // are the query's rows as Match computed them.
  void KeepMutual(const DescriptorRows& raw, const DescriptorRows& searched, Matches* out) const;

  TargetMatchOptions options_;
  DescriptorRows target_;      // N x D, raw
  DescriptorRows searched_;    // N x D, in the search space (raw or whitened)
  Eigen::MatrixXf whitening_;  // D x D (empty for euclidean)
  std::vector<PerFeature> per_feature_;
  Eigen::MatrixXf z_;        // D x R
  Eigen::VectorXf weights_;  // R
  int common_fallbacks_ = 0;
  std::unique_ptr<KnnIndex> index_;
};

}  // namespace vloc
