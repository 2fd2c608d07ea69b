#include "common/features/sift.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "common/util/error.h"

namespace vloc {

void SiftOptions::Check() const {
  CheckOption(max_keypoints >= 0, "max keypoints must be >= 0");
  CheckOption(max_image_side == 0 || max_image_side >= 16, "max image side must be 0 or >= 16");
  CheckOption(contrast_threshold > 0 && edge_threshold > 0, "SIFT thresholds must be positive");
}

double DownscaleFactor(int width, int height, int max_side) {
  const int longer = std::max(width, height);
  if (max_side <= 0 || longer <= max_side) return 1.0;
  return static_cast<double>(max_side) / longer;
}

void RootSiftInPlace(DescriptorMatrix* descriptors) {
  for (Eigen::Index i = 0; i < descriptors->cols(); ++i) {
    auto column = descriptors->col(i);
    const float l1 = column.cwiseAbs().sum();
    if (l1 > 0) column /= l1;
    column = column.cwiseAbs().cwiseSqrt();
  }
}

LocalFeatures ExtractSift(const cv::Mat& gray, const SiftOptions& options) {
  return ExtractSift(gray, options, cv::Mat());
}

LocalFeatures ExtractSift(const cv::Mat& gray, const SiftOptions& options,
                          const cv::Mat& detection_mask) {
  if (gray.type() != CV_8UC1 || gray.empty())
    throw Error("SIFT needs a non-empty 8-bit grey image");
  if (!detection_mask.empty() &&
      (detection_mask.type() != CV_8UC1 || detection_mask.size() != gray.size()))
    throw Error("SIFT detection mask must be 8-bit and of the image's size");
  const double factor = DownscaleFactor(gray.cols, gray.rows, options.max_image_side);
  cv::Mat image = gray, mask = detection_mask;
  if (factor < 1.0) {
    cv::resize(gray, image, cv::Size(), factor, factor, cv::INTER_AREA);
    if (!mask.empty()) cv::resize(detection_mask, mask, image.size(), 0, 0, cv::INTER_NEAREST);
  }
  auto sift = cv::SIFT::create(0, 3, options.contrast_threshold, options.edge_threshold, 1.6);
  std::vector<cv::KeyPoint> keypoints;
  sift->detect(image, keypoints, mask);
  if (options.upright) {
    // One keypoint per (location, scale): orientation 0.
    for (cv::KeyPoint& k : keypoints) k.angle = 0;
    std::sort(keypoints.begin(), keypoints.end(), [](const cv::KeyPoint& a, const cv::KeyPoint& b) {
      return std::tie(a.pt.x, a.pt.y, a.size) < std::tie(b.pt.x, b.pt.y, b.size);
    });
    keypoints.erase(std::unique(keypoints.begin(), keypoints.end(),
                                [](const cv::KeyPoint& a, const cv::KeyPoint& b) {
                                  return a.pt == b.pt && a.size == b.size;
                                }),
                    keypoints.end());
  }
  // Strongest first (stable for equal responses), then the budget.
  std::stable_sort(
      keypoints.begin(), keypoints.end(),
      [](const cv::KeyPoint& a, const cv::KeyPoint& b) { return a.response > b.response; });
  if (options.max_keypoints > 0 && static_cast<int>(keypoints.size()) > options.max_keypoints) {
    keypoints.resize(options.max_keypoints);
  }
  cv::Mat descriptors;
  if (!keypoints.empty()) sift->compute(image, keypoints, descriptors);

  LocalFeatures f;
  const int n = static_cast<int>(keypoints.size());
  f.keypoints.resize(n, 2);
  f.descriptors.resize(128, n);
  f.scores.resize(n);
  f.scales.resize(n);
  f.orientations.resize(n);
  for (int i = 0; i < n; ++i) {
    const cv::KeyPoint& k = keypoints[i];
    // Undo OpenCV's bias, then map from the extraction image back to the input image with
    // pixel centres preserved: x = (x' + 0.5) / factor - 0.5.
    const double x = k.pt.x - options.offset_correction_px,
                 y = k.pt.y - options.offset_correction_px;
    f.keypoints(i, 0) = static_cast<float>((x + 0.5) / factor - 0.5);
    f.keypoints(i, 1) = static_cast<float>((y + 0.5) / factor - 0.5);
    f.scores[i] = k.response;
    f.scales[i] = static_cast<float>(0.5 * k.size / factor);
    f.orientations[i] = static_cast<float>(k.angle * M_PI / 180.0);
    for (int d = 0; d < 128; ++d) f.descriptors(d, i) = descriptors.at<float>(i, d);
  }
  if (options.root_sift) RootSiftInPlace(&f.descriptors);
  f.image_width = gray.cols;
  f.image_height = gray.rows;
  return f;
}

}  // namespace vloc
