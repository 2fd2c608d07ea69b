#include "common/matching/verify.h"

#include <algorithm>

#include <opencv2/calib3d.hpp>

#include "common/geometry/relative_pose.h"
#include "common/util/error.h"

namespace vloc {

const NameTable<GeometryModel>& GeometryModelNames() {
  static const NameTable<GeometryModel> table = {{"homography", GeometryModel::kHomography},
                                                 {"fundamental", GeometryModel::kFundamental},
                                                 {"essential", GeometryModel::kEssential}};
  return table;
}

GeometryModel GeometryModelFromName(const std::string& name) {
  return FromName(GeometryModelNames(), name, "--geometry");
}

std::string GeometryModelName(GeometryModel model) { return NameOf(GeometryModelNames(), model); }

namespace {

// USAC parameters of an estimator, with a fixed generator state: the method-flag overloads
// of OpenCV 4.6 do not give reproducible results from one process to the next.
cv::UsacParams EstimatorParams(const std::string& name) {
  cv::UsacParams p;
  p.randomGeneratorState = 20191;
  p.sampler = cv::SAMPLING_UNIFORM;
  if (name == "magsac") {
    p.score = cv::SCORE_METHOD_MAGSAC;
    p.loMethod = cv::LOCAL_OPTIM_SIGMA;
    p.loSampleSize = 10;
    p.loIterations = 7;
  } else if (name == "lo-ransac") {
    p.score = cv::SCORE_METHOD_MSAC;
    p.loMethod = cv::LOCAL_OPTIM_INNER_AND_ITER_LO;
  } else if (name == "gc-ransac") {
    p.score = cv::SCORE_METHOD_MSAC;
    p.loMethod = cv::LOCAL_OPTIM_GC;
    p.neighborsSearch = cv::NEIGH_GRID;
  } else {
    throw UsageError("unknown estimator '" + name + "' (expected magsac, lo-ransac or gc-ransac)");
  }
  return p;
}

int MinimalSample(GeometryModel model) {
  switch (model) {
    case GeometryModel::kHomography:
      return 4;
    case GeometryModel::kFundamental:
      return 8;
    case GeometryModel::kEssential:
      return 5;
  }
  return 8;
}

constexpr int kBearingSample = 8;  // the eight-point solver of relative_pose.h

Eigen::Vector3d BearingOf(const ImageCamera& camera, const Eigen::Vector2d& hloc_pixel) {
  const Eigen::Vector2d p = ColmapFromHlocPixel(hloc_pixel);
  return camera.spherical != nullptr ? camera.spherical->Bearing(p)
                                     : camera.perspective->Unproject(p);
}

double RadiansPerPixel(const ImageCamera& camera) {
  return camera.spherical != nullptr ? camera.spherical->RadiansPerPixel()
                                     : 1.0 / camera.perspective->MeanFocal();
}

// The essential matrix on bearings (either image spherical). False with `result` set where
// no model was found.
bool VerifyOnBearings(const std::vector<Eigen::Vector2d>& pixels0,
                      const std::vector<Eigen::Vector2d>& pixels1, const ImageCamera& camera0,
                      const ImageCamera& camera1, const VerifyOptions& options,
                      std::vector<char>* inlier, VerifyResult* result) {
  std::vector<Eigen::Vector3d> b0, b1;
  for (size_t k = 0; k < pixels0.size(); ++k) {
    b0.push_back(BearingOf(camera0, pixels0[k]));
    b1.push_back(BearingOf(camera1, pixels1[k]));
  }
  EssentialOptions eo;
  eo.max_error_rad =
      options.threshold_px * 0.5 * (RadiansPerPixel(camera0) + RadiansPerPixel(camera1));
  eo.confidence = options.confidence;
  eo.max_iterations = options.max_iterations;
  eo.seed = 20191;
  try {
    const EssentialResult e = EstimateEssentialFromBearings(b0, b1, eo);
    if (e.status != "ok") {
      result->status = "no_model";
      return false;
    }
    *inlier = e.inliers;
  } catch (const Error& e) {  // a threshold beyond pi/2 from a huge --threshold-px
    result->status = "estimator_error";
    result->message = e.what();
    return false;
  }
  return true;
}

// OpenCV's USAC (perspective images). False with `result` set where no model was found.
bool VerifyWithOpenCv(const std::vector<Eigen::Vector2d>& pixels0,
                      const std::vector<Eigen::Vector2d>& pixels1, const Camera* camera0,
                      const Camera* camera1, const VerifyOptions& options,
                      std::vector<char>* inlier, VerifyResult* result) {
  const bool essential = options.model == GeometryModel::kEssential;
  std::vector<cv::Point2d> p0, p1;
  for (size_t k = 0; k < pixels0.size(); ++k) {
    Eigen::Vector2d a = pixels0[k], b = pixels1[k];
    if (essential) {
      a = camera0->CamFromImg(ColmapFromHlocPixel(a));
      b = camera1->CamFromImg(ColmapFromHlocPixel(b));
    }
    p0.emplace_back(a.x(), a.y());
    p1.emplace_back(b.x(), b.y());
  }
  cv::UsacParams params = EstimatorParams(options.estimator);
  params.confidence = options.confidence;
  params.maxIterations = options.max_iterations;
  params.threshold = options.threshold_px;
  cv::Mat mask, model;
  try {
    switch (options.model) {
      case GeometryModel::kHomography:
        model = cv::findHomography(p0, p1, mask, params);
        break;
      case GeometryModel::kFundamental:
        model = cv::findFundamentalMat(p0, p1, mask, params);
        break;
      case GeometryModel::kEssential: {
        // Points are already normalized (distortion removed): identity intrinsics, and the
        // pixel threshold over the mean focal length.
        const double focal = 0.5 * (camera0->MeanFocal() + camera1->MeanFocal());
        params.threshold = options.threshold_px / focal;
        const cv::Mat eye = cv::Mat::eye(3, 3, CV_64F), no_distortion;
        model = cv::findEssentialMat(p0, p1, eye, eye, no_distortion, no_distortion, mask, params);
        break;
      }
    }
  } catch (const cv::Exception& e) {
    result->status = "estimator_error";
    result->message = e.err;
    return false;
  }
  if (model.empty() || mask.empty()) {
    result->status = "no_model";
    return false;
  }
  for (size_t k = 0; k < pixels0.size(); ++k) (*inlier)[k] = mask.at<uchar>(static_cast<int>(k));
  return true;
}

}  // namespace

void VerifyOptions::Check() const {
  EstimatorParams(estimator);
  CheckOption(threshold_px > 0, "--threshold-px must be > 0");
  CheckOption(confidence > 0 && confidence < 1, "--confidence must be in (0, 1)");
  CheckOption(max_iterations >= 1, "--max-iterations must be >= 1");
}

VerifyResult VerifyMatches(const KeypointMatrix& keypoints0, const KeypointMatrix& keypoints1,
                           const Matches& matches, ImageCamera camera0, ImageCamera camera1,
                           const VerifyOptions& options) {
  VerifyResult result;
  result.inliers.matches0.assign(matches.matches0.size(), -1);
  if (!matches.matching_scores0.empty())
    result.inliers.matching_scores0.assign(matches.matches0.size(), 0.0f);
  const bool essential = options.model == GeometryModel::kEssential;
  const bool spherical = camera0.spherical != nullptr || camera1.spherical != nullptr;
  if (spherical && !essential) {
    throw Error("the " + GeometryModelName(options.model) +
                " model does not hold between panoramas' pixels: verify panoramas with "
                "--geometry essential");
  }
  if (essential && (!camera0.known() || !camera1.known())) {
    throw Error("the essential matrix needs both cameras' intrinsics");
  }
  std::vector<int> index0;
  std::vector<Eigen::Vector2d> pixels0, pixels1;
  for (size_t i = 0; i < matches.matches0.size(); ++i) {
    const int j = matches.matches0[i];
    if (j < 0) continue;
    if (static_cast<Eigen::Index>(i) >= keypoints0.rows() || j >= keypoints1.rows()) {
      throw Error("match " + std::to_string(i) + " -> " + std::to_string(j) +
                  " refers to a keypoint that does not exist");
    }
    index0.push_back(static_cast<int>(i));
    pixels0.push_back(keypoints0.row(i).cast<double>().transpose());
    pixels1.push_back(keypoints1.row(j).cast<double>().transpose());
  }
  result.num_matches = static_cast<int>(index0.size());
  if (result.num_matches < (spherical ? kBearingSample : MinimalSample(options.model)))
    return result;

  std::vector<char> inlier(index0.size(), 0);
  if (spherical) {
    if (!VerifyOnBearings(pixels0, pixels1, camera0, camera1, options, &inlier, &result))
      return result;
  } else if (!VerifyWithOpenCv(pixels0, pixels1, camera0.perspective, camera1.perspective, options,
                               &inlier, &result)) {
    return result;
  }
  result.status = "ok";
  for (size_t k = 0; k < index0.size(); ++k) {
    if (!inlier[k]) continue;
    const int i = index0[k];
    result.inliers.matches0[i] = matches.matches0[i];
    if (!matches.matching_scores0.empty())
      result.inliers.matching_scores0[i] = matches.matching_scores0[i];
    ++result.num_inliers;
  }
  return result;
}

VerifyResult MatchAndVerify(const QueryMatcher& matcher, const LocalFeatures& features0,
                            const LocalFeatures& features1, ImageCamera camera0,
                            ImageCamera camera1, const VerifyOptions& options) {
  return VerifyMatches(features0.keypoints, features1.keypoints,
                       matcher.Match(features1.descriptors), camera0, camera1, options);
}

void RerankByInliers(std::vector<RankedCandidate>* candidates, int min_inliers) {
  auto verified = [min_inliers](const RankedCandidate& c) {
    return c.result.num_inliers >= min_inliers;
  };
  std::stable_sort(candidates->begin(), candidates->end(),
                   [&](const RankedCandidate& a, const RankedCandidate& b) {
                     if (verified(a) != verified(b)) return verified(a);
                     if (verified(a) && a.result.num_inliers != b.result.num_inliers)
                       return a.result.num_inliers > b.result.num_inliers;
                     return a.retrieval_rank < b.retrieval_rank;
                   });
}

}  // namespace vloc
