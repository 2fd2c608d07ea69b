#include "common/features/dense.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "common/features/sift.h"
#include "common/util/error.h"

namespace vloc {
namespace {

constexpr int kOrientations = 8;

// The 8 orientation planes of an image in [0, 1], each filtered with the triangular kernel of
// half-width `bin`: plane_k(x, y) is the bilinearly binned gradient energy of a bin centred at
// (x, y).
std::vector<cv::Mat> BinnedOrientationPlanes(const cv::Mat& image, int bin) {
  cv::Mat smooth;
  const double sigma = bin / 6.0;
  cv::GaussianBlur(image, smooth, cv::Size(0, 0), sigma, sigma, cv::BORDER_REPLICATE);
  cv::Mat gx, gy;
  const cv::Mat kx = (cv::Mat_<float>(1, 3) << -0.5f, 0.0f, 0.5f);
  cv::filter2D(smooth, gx, CV_32F, kx, cv::Point(-1, -1), 0, cv::BORDER_REPLICATE);
  cv::filter2D(smooth, gy, CV_32F, kx.t(), cv::Point(-1, -1), 0, cv::BORDER_REPLICATE);
  std::vector<cv::Mat> planes(kOrientations);
  for (cv::Mat& p : planes) p = cv::Mat::zeros(image.size(), CV_32F);
  for (int y = 0; y < image.rows; ++y) {
    const float* dx = gx.ptr<float>(y);
    const float* dy = gy.ptr<float>(y);
    float* rows[kOrientations];
    for (int k = 0; k < kOrientations; ++k) rows[k] = planes[k].ptr<float>(y);
    for (int x = 0; x < image.cols; ++x) {
      const float magnitude = std::sqrt(dx[x] * dx[x] + dy[x] * dy[x]);
      if (magnitude <= 0) continue;
      float angle = std::atan2(dy[x], dx[x]);
      if (angle < 0) angle += static_cast<float>(2 * M_PI);
      const float t = angle * static_cast<float>(kOrientations / (2 * M_PI));
      const int k0 = static_cast<int>(t) % kOrientations;
      const float w1 = t - std::floor(t);
      rows[k0][x] += magnitude * (1 - w1);
      rows[(k0 + 1) % kOrientations][x] += magnitude * w1;
    }
  }
  // The triangular kernel of half-width b is a box of width b convolved with itself: two box
  // filters (O(1) per pixel) with anchors offset by one, so the two half-pixel shifts of an
  // even-width box cancel; the result is b^2 times the unit-peak triangle.
  const float scale = 1.0f / (bin * bin);
  for (cv::Mat& p : planes) {
    cv::boxFilter(p, p, CV_32F, cv::Size(bin, bin), cv::Point(bin / 2, bin / 2), false,
                  cv::BORDER_CONSTANT);
    cv::boxFilter(p, p, CV_32F, cv::Size(bin, bin), cv::Point(bin / 2 - 1, bin / 2 - 1), false,
                  cv::BORDER_CONSTANT);
    p *= scale;
  }
  return planes;
}

}  // namespace

void DenseSiftOptions::Check() const {
  CheckOption(stride_px >= 1, "dense SIFT stride must be >= 1 px");
  CheckOption(!region_widths_px.empty(), "dense SIFT needs at least one region width");
  for (int w : region_widths_px) {
    CheckOption(w >= 8 && w % 8 == 0,
                "dense SIFT region widths must be multiples of 8 px (even bin sizes)");
  }
  CheckOption(max_image_side == 0 || max_image_side >= 32,
              "dense SIFT max image side must be 0 or >= 32");
}

DenseSiftField::DenseSiftField(const cv::Mat& gray, int region_width_px)
    : bin_(region_width_px / 4), rows_(gray.rows), cols_(gray.cols) {
  if (gray.type() != CV_8UC1 || gray.empty())
    throw Error("dense SIFT needs a non-empty 8-bit grey image");
  CheckOption(region_width_px >= 8 && region_width_px % 8 == 0,
              "dense SIFT region widths must be multiples of 8 px (even bin sizes)");
  cv::Mat image;
  gray.convertTo(image, CV_32F, 1.0 / 255);
  planes_ = BinnedOrientationPlanes(image, bin_);
  for (int i = 0; i < 4; ++i) {
    const double offset = (i - 1.5) / 2.0;  // bin centre in units of the window sigma (2 bins)
    window_[i] = static_cast<float>(std::exp(-0.5 * offset * offset));
  }
}

bool DenseSiftField::Inside(int x, int y) const {
  const int margin = 2 * bin_;
  return x >= margin && y >= margin && x + margin <= cols_ && y + margin <= rows_;
}

bool DenseSiftField::Describe(int x, int y, double contrast_threshold, float* out) const {
  if (!DescribeSift(x, y, contrast_threshold, out)) return false;
  double l1 = 0;  // RootSIFT (RootSiftInPlace): L1, square root
  for (int k = 0; k < 128; ++k) l1 += out[k];
  for (int k = 0; k < 128; ++k) out[k] = static_cast<float>(std::sqrt(out[k] / l1));
  return true;
}

bool DenseSiftField::DescribeSift(int x, int y, double contrast_threshold, float* d) const {
  if (!Inside(x, y)) return false;
  double sum = 0;
  for (int j = 0; j < 4; ++j) {
    const int by = std::min(rows_ - 1, y + (2 * j - 3) * bin_ / 2);
    for (int i = 0; i < 4; ++i) {
      const int bx = std::min(cols_ - 1, x + (2 * i - 3) * bin_ / 2);
      const float w = window_[i] * window_[j];
      for (int k = 0; k < kOrientations; ++k) {
        const float v = w * planes_[k].at<float>(by, bx);
        d[(j * 4 + i) * kOrientations + k] = v;
        sum += v;
      }
    }
  }
  // Mean gradient magnitude over the region (each bin holds ~bin^2 pixels' energy).
  if (sum / (16.0 * bin_ * bin_) < contrast_threshold || !(sum > 0)) return false;
  // SIFT normalization: L2, clamp 0.2, L2.
  double norm = 0;
  for (int k = 0; k < 128; ++k) norm += d[k] * d[k];
  norm = std::sqrt(norm);
  double norm2 = 0;
  for (int k = 0; k < 128; ++k) {
    d[k] = std::min(0.2f, static_cast<float>(d[k] / norm));
    norm2 += d[k] * d[k];
  }
  norm2 = std::sqrt(norm2);
  for (int k = 0; k < 128; ++k) d[k] = static_cast<float>(d[k] / norm2);
  return true;
}

namespace {

// The SIFT-normalized descriptors of a field's grid (step `stride`, starting half a region in)
// that pass the contrast threshold, appended with their grid points.
void DescribeGrid(const DenseSiftField& field, int stride, double contrast_threshold,
                  std::vector<float>* values, std::vector<Eigen::Vector2i>* positions) {
  const int margin = field.region_width_px() / 2;
  float d[128];
  for (int y = margin; y + margin <= field.rows(); y += stride) {
    for (int x = margin; x + margin <= field.cols(); x += stride) {
      if (!field.DescribeSift(x, y, contrast_threshold, d)) continue;
      values->insert(values->end(), d, d + 128);
      if (positions) positions->emplace_back(x, y);
    }
  }
}

DescriptorMatrix RootSiftMatrix(const std::vector<float>& values) {
  const Eigen::Index n = static_cast<Eigen::Index>(values.size() / 128);
  DescriptorMatrix out =
      Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor>>(
          values.data(), 128, n);
  RootSiftInPlace(&out);
  return out;
}

// The descriptors of every region width over the grid of the (resized) image.
DescriptorMatrix ComputeDense(const cv::Mat& gray, const DenseSiftOptions& options) {
  if (gray.type() != CV_8UC1 || gray.empty())
    throw Error("dense SIFT needs a non-empty 8-bit grey image");
  const double factor = DownscaleFactor(gray.cols, gray.rows, options.max_image_side);
  cv::Mat resized = gray;
  if (factor < 1.0) cv::resize(gray, resized, cv::Size(), factor, factor, cv::INTER_AREA);
  std::vector<float> values;  // descriptors, 128 floats each
  for (int width : options.region_widths_px)
    DescribeGrid(DenseSiftField(resized, width), options.stride_px, options.contrast_threshold,
                 &values, nullptr);
  return RootSiftMatrix(values);
}

}  // namespace

DescriptorMatrix DenseRootSift(const cv::Mat& gray, const DenseSiftOptions& options) {
  return ComputeDense(gray, options);
}

LocalFeatures DenseRootSiftFeatures(const cv::Mat& gray, int stride_px, int region_width_px,
                                    double contrast_threshold) {
  return DenseRootSiftFeatures(DenseSiftField(gray, region_width_px), stride_px,
                               contrast_threshold);
}

LocalFeatures DenseRootSiftFeatures(const DenseSiftField& field, int stride_px,
                                    double contrast_threshold) {
  CheckOption(stride_px >= 1, "dense SIFT stride must be >= 1 px");
  std::vector<float> values;
  std::vector<Eigen::Vector2i> positions;
  DescribeGrid(field, stride_px, contrast_threshold, &values, &positions);
  LocalFeatures f;
  f.descriptors = RootSiftMatrix(values);
  const Eigen::Index n = static_cast<Eigen::Index>(positions.size());
  f.keypoints.resize(n, 2);
  f.scales = Eigen::VectorXf::Constant(n, static_cast<float>(field.region_width_px()) / 4);
  f.scores = Eigen::VectorXf::Ones(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    f.keypoints(i, 0) = static_cast<float>(positions[static_cast<size_t>(i)].x());
    f.keypoints(i, 1) = static_cast<float>(positions[static_cast<size_t>(i)].y());
  }
  f.image_width = field.cols();
  f.image_height = field.rows();
  return f;
}

LocalFeatures KeepTexturedRegions(const LocalFeatures& features, const cv::Mat& gray,
                                  int region_width_px, double contrast_threshold) {
  return KeepTexturedRegions(features, DenseSiftField(gray, region_width_px), contrast_threshold);
}

LocalFeatures KeepTexturedRegions(const LocalFeatures& features, const DenseSiftField& field,
                                  double contrast_threshold) {
  std::vector<int> kept;
  float d[128];
  for (int k = 0; k < features.size(); ++k) {
    const int x = static_cast<int>(std::lround(features.keypoints(k, 0)));
    const int y = static_cast<int>(std::lround(features.keypoints(k, 1)));
    if (field.DescribeSift(x, y, contrast_threshold, d)) kept.push_back(k);
  }
  return SelectFeatures(features, kept);
}

}  // namespace vloc
