#pragma once
// Geometric (spatial) verification of tentative matches (thesis Sec. 1.2.3, Eq. 1.3, and
// Sec. 3.4.1): fit a two-view model robustly and count the inliers. Models:
//   homography   planar scenes or pure rotation; threshold = transfer error in pixels
//   fundamental  general scenes, unknown intrinsics; threshold = epipolar (Sampson) pixels
//   essential    known intrinsics (both cameras' models, distortion removed first);
//                threshold in pixels, converted with the mean focal length of the two cameras.
//                Where either image is a spherical panorama (equirectangular.h; PR features,
//                thesis Sec. 2.2), on unit bearings instead (common/geometry/relative_pose.h,
//                vloc's LO-RANSAC; the estimator name is not used), the threshold converted
//                with the mean of the two images' radians per pixel. Homographies and
//                fundamental matrices do not hold between panoramas' pixels: refused.
// Estimators are OpenCV's USAC family, chosen by name: "magsac" (MAGSAC++, default),
// "lo-ransac" (USAC_DEFAULT: LO-RANSAC), "gc-ransac" (USAC_ACCURATE: graph-cut RANSAC). USAC
// seeds its own generator, so results do not depend on threads or call order.

#include <cstddef>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/camera/camera.h"
#include "common/camera/equirectangular.h"
#include "common/io/features_h5.h"
#include "common/matching/matcher.h"
#include "common/util/names.h"

namespace vloc {

enum class GeometryModel { kHomography, kFundamental, kEssential };
const NameTable<GeometryModel>& GeometryModelNames();          // homography, fundamental, essential
GeometryModel GeometryModelFromName(const std::string& name);  // throws UsageError
std::string GeometryModelName(GeometryModel model);

struct VerifyOptions {
  GeometryModel model = GeometryModel::kFundamental;
  std::string estimator = "magsac";
  double threshold_px = 4.0;
  double confidence = 0.9999;
  int max_iterations = 10000;

  void Check() const;
};

// Outcome of one pair, recorded as-is in the details file:
//   ok                 a model was found (num_inliers may still be small)
//   too_few_matches    fewer tentative matches than the model's minimal sample
//   no_model           the estimator found no model (degenerate configuration)
//   estimator_error    OpenCV refused the input (message in `message`)
struct VerifyResult {
  std::string status = "too_few_matches";
  std::string message;
  int num_matches = 0;
  int num_inliers = 0;
  Matches inliers;  // the tentative matches with the outliers set to -1
};

// The camera of one image of a pair: a perspective model, a spherical panorama, or unknown
// (both null). Converts from either pointer, so `VerifyMatches(..., &camera, nullptr, ...)`
// reads as before.
struct ImageCamera {
  const Camera* perspective = nullptr;
  const EquirectangularCamera* spherical = nullptr;

  ImageCamera() = default;
  ImageCamera(std::nullptr_t) {}                                           // NOLINT: implicit
  ImageCamera(const Camera* camera) : perspective(camera) {}               // NOLINT: implicit
  ImageCamera(const EquirectangularCamera* camera) : spherical(camera) {}  // NOLINT: implicit

  bool known() const { return perspective != nullptr || spherical != nullptr; }
};

// Keypoints in hloc's convention (features_h5.h). The cameras are needed for the essential
// matrix only (unknown otherwise, except that a spherical one refuses the other models); their
// sizes must be those the keypoints refer to.
VerifyResult VerifyMatches(const KeypointMatrix& keypoints0, const KeypointMatrix& keypoints1,
                           const Matches& matches, ImageCamera camera0, ImageCamera camera1,
                           const VerifyOptions& options);

// The match-and-verify step of every image pair: the tentative matches of `matcher` (built on
// image 0's descriptors) into image 1, verified. Thread-safe for one matcher.
VerifyResult MatchAndVerify(const QueryMatcher& matcher, const LocalFeatures& features0,
                            const LocalFeatures& features1, ImageCamera camera0,
                            ImageCamera camera1, const VerifyOptions& options);

// A shortlist entry under spatial verification.
struct RankedCandidate {
  std::string image;
  int retrieval_rank = 0;  // position in the retrieval shortlist (0-based)
  double retrieval_score = 0;
  VerifyResult result;
  double seconds = 0;  // matching and verification
};

// Spatial re-ranking (thesis Eq. 1.3): the verified candidates (>= min_inliers inliers) first,
// by inlier count (ties: retrieval rank), then the others in retrieval order. Stable.
void RerankByInliers(std::vector<RankedCandidate>* candidates, int min_inliers);

}  // namespace vloc
