#include "common/features/dense.h"

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "common/features/sift.h"
#include "common/util/error.h"

namespace vloc {

void DenseSiftOptions::Check() const {
  CheckOption(stride_px >= 1, "dense SIFT stride must be >= 1 px");
  CheckOption(!region_widths_px.empty(), "dense SIFT needs at least one region width");
  for (int w : region_widths_px) CheckOption(w >= 4, "dense SIFT region widths must be >= 4 px");
  CheckOption(max_image_side == 0 || max_image_side >= 32,
              "dense SIFT max image side must be 0 or >= 32");
}

DescriptorMatrix DenseRootSift(const cv::Mat& gray, const DenseSiftOptions& options) {
  if (gray.type() != CV_8UC1 || gray.empty())
    throw Error("dense SIFT needs a non-empty 8-bit grey image");
  const double factor = DownscaleFactor(gray.cols, gray.rows, options.max_image_side);
  cv::Mat image = gray;
  if (factor < 1.0) cv::resize(gray, image, cv::Size(), factor, factor, cv::INTER_AREA);
  std::vector<cv::KeyPoint> keypoints;
  for (int width : options.region_widths_px) {
    // OpenCV's SIFT patch spans 4 bins of 3 sigma each, sigma = size / 2: width = 6 size.
    const float size = width / 6.0f;
    const int margin = width / 2;
    for (int y = margin; y < image.rows - margin; y += options.stride_px) {
      for (int x = margin; x < image.cols - margin; x += options.stride_px) {
        keypoints.emplace_back(cv::Point2f(static_cast<float>(x), static_cast<float>(y)), size,
                               0.0f);
      }
    }
  }
  DescriptorMatrix out(128, 0);
  if (keypoints.empty()) return out;
  auto sift = cv::SIFT::create();
  cv::Mat descriptors;
  sift->compute(image, keypoints, descriptors);
  std::vector<int> keep;
  keep.reserve(descriptors.rows);
  for (int i = 0; i < descriptors.rows; ++i) {
    if (cv::norm(descriptors.row(i), cv::NORM_L1) > 0) keep.push_back(i);
  }
  out.resize(128, static_cast<Eigen::Index>(keep.size()));
  for (size_t j = 0; j < keep.size(); ++j) {
    const float* row = descriptors.ptr<float>(keep[j]);
    for (int d = 0; d < 128; ++d) out(d, static_cast<Eigen::Index>(j)) = row[d];
  }
  RootSiftInPlace(&out);
  return out;
}

}  // namespace vloc
