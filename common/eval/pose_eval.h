#pragma once
// Pose accuracy as the thesis measures it (Sec. 3.5.1, 4.5.1): for every query with a
// reference pose, the position error (camera centre distance, 3D, or 2D in the ground plane
// when altitude is unknown, as for San Francisco) and the orientation error
// (2 cos|a| = trace(R_ref^T R_est) - 1, pose.h); recall = fraction of the reference queries
// localized within BOTH thresholds of a pair, inclusive (error <= threshold). A query with no
// estimate counts as a failure with infinite errors; an estimate for a name without a
// reference is ignored and counted.

#include <limits>
#include <string>
#include <vector>

#include "common/io/text_artifacts.h"

namespace vloc {

struct ThresholdPair {
  double meters = 0;
  double degrees = 0;
  std::string Label() const;  // "5 m, 5°" / "0.25 m, 10°"
};

// Presets: "outdoor" (thesis Tab. 3.2: 5/5, 10/5, 15/10, 20/10, 25/20, 30/20), "indoor"
// (Tab. 4.3: 0.25, 0.5, 1.0 m at 10°), "ltvl" (Long-Term Visual Localization: 0.25/2, 0.5/5,
// 5/10); or a list "M,DEG;M,DEG;...". Throws UsageError otherwise.
std::vector<ThresholdPair> ParseThresholds(const std::string& spec);

struct QueryError {
  std::string name;
  bool localized = false;                                          // an estimate exists
  double position_m = std::numeric_limits<double>::infinity();     // 2D or 3D, as asked
  double position_3d_m = std::numeric_limits<double>::infinity();  // always 3D
  double rotation_deg = std::numeric_limits<double>::infinity();
  Rigid3d estimate;  // the estimated cam_from_world, when localized
};

// One entry per reference pose, in reference order. An estimate is matched to the reference
// of the same name; an estimate whose name is none but is the trailing part of exactly one
// reference name after a '/' (a bare file name "IMG_1.jpg" or "camera/IMG_1.jpg", as hloc and
// the Long-Term Visual Localization benchmark write them) is matched to that one, counted in
// `matched_by_suffix`; the trailing part of several is ambiguous: throws Error naming them.
// `unknown` receives the number of estimates matched to no reference. Two estimates for one
// reference, or a duplicate reference, throw Error naming it.
std::vector<QueryError> ComputeErrors(const std::vector<NamedPose>& reference,
                                      const std::vector<NamedPose>& estimates, bool position_2d,
                                      int* unknown = nullptr, int* matched_by_suffix = nullptr);

// Fraction in [0, 1]; 0 for an empty list.
double Recall(const std::vector<QueryError>& errors, const ThresholdPair& threshold);

// Quantile q in [0, 1] with linear interpolation between order statistics (R's type 7);
// infinite values (failures) sort last, so a quantile that reaches them is infinite. NaN for an
// empty list.
double Quantile(std::vector<double> values, double q);

// The queries a report shows: up to n localized ones spread evenly from the smallest to the
// largest position error (n = 1: the median), then the first failure, if any.
std::vector<const QueryError*> ChooseExamples(const std::vector<QueryError>& errors, int n);

}  // namespace vloc
