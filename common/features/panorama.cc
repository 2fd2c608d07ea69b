#include "common/features/panorama.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>

#include <opencv2/imgproc.hpp>

#include "common/util/error.h"

namespace vloc {
namespace {

// The panorama padded by `pad` pixels on every side with its spherical continuation: columns
// wrap; a row above the top (below the bottom) is the mirrored row on the other side of the
// pole, half a turn away in longitude.
cv::Mat PadSpherical(const cv::Mat& image, int pad) {
  const int w = image.cols, h = image.rows;
  cv::Mat out(h + 2 * pad, w + 2 * pad, image.type());
  const size_t bytes = image.elemSize();
  for (int y = -pad; y < h + pad; ++y) {
    int sy = y, shift = 0;
    if (y < 0) sy = -1 - y, shift = w / 2;
    if (y >= h) sy = 2 * h - 1 - y, shift = w / 2;
    const uchar* src = image.ptr(sy);
    uchar* dst = out.ptr(y + pad);
    for (int x = -pad; x < w + pad; ++x) {
      const int sx = ((x + shift) % w + w) % w;
      std::memcpy(dst + (x + pad) * bytes, src + sx * bytes, bytes);
    }
  }
  return out;
}

}  // namespace

void PanoramaRectificationOptions::Check() const {
  CheckOption(rotations >= 1 && rotations <= 12, "--pr-rotations must be in 1..12");
}

Eigen::Matrix3d RotationAboutX(double radians) {
  const double c = std::cos(radians), s = std::sin(radians);
  Eigen::Matrix3d R;
  R << 1, 0, 0, 0, c, -s, 0, s, c;
  return R;
}

cv::Mat RotatePanorama(const cv::Mat& image, const Eigen::Matrix3d& R, bool cubic) {
  const EquirectangularCamera camera = EquirectangularCamera::Create(image.cols, image.rows);
  const int pad = 4;
  const cv::Mat padded = PadSpherical(image, pad);
  cv::Mat map_x(image.rows, image.cols, CV_32FC1), map_y(image.rows, image.cols, CV_32FC1);
  for (int y = 0; y < image.rows; ++y) {
    float* mx = map_x.ptr<float>(y);
    float* my = map_y.ptr<float>(y);
    for (int x = 0; x < image.cols; ++x) {
      const Eigen::Vector2d p = camera.Pixel(R * camera.Bearing({x + 0.5, y + 0.5}));
      // COLMAP pixel -> cv::remap's (pixel centres at integers), into the padded image.
      mx[x] = static_cast<float>(p.x() - 0.5 + pad);
      my[x] = static_cast<float>(p.y() - 0.5 + pad);
    }
  }
  cv::Mat out;
  cv::remap(padded, out, map_x, map_y, cubic ? cv::INTER_CUBIC : cv::INTER_LINEAR,
            cv::BORDER_REPLICATE);
  return out;
}

bool InRectificationBand(const Eigen::Vector3d& bearing, int rotations) {
  // tan(phi) / cos(theta) = y / z for the bearing (cos phi sin theta, sin phi, cos phi cos theta).
  const double beta = M_PI / (2 * rotations);
  const double angle = bearing.z() == 0 ? M_PI / 2 : std::atan(bearing.y() / bearing.z());
  return -beta < angle && angle <= beta;
}

LocalFeatures ExtractPanoramaSift(const cv::Mat& gray, const SiftOptions& sift,
                                  const PanoramaRectificationOptions& options) {
  options.Check();
  if (gray.type() != CV_8UC1 || gray.empty())
    throw Error("PR-SIFT needs a non-empty 8-bit grey image");
  const EquirectangularCamera camera = EquirectangularCamera::Create(gray.cols, gray.rows);
  SiftOptions per_rotation = sift;
  per_rotation.max_keypoints = 0;  // the budget applies to the union
  // The band of Eq. 2.2 is the same in every rotated panorama.
  cv::Mat mask(gray.rows, gray.cols, CV_8UC1);
  for (int y = 0; y < gray.rows; ++y) {
    uchar* row = mask.ptr(y);
    for (int x = 0; x < gray.cols; ++x)
      row[x] = InRectificationBand(camera.Bearing({x + 0.5, y + 0.5}), options.rotations) ? 255 : 0;
  }
  std::vector<LocalFeatures> parts;
  for (int m = 0; m < options.rotations; ++m) {
    const Eigen::Matrix3d R = RotationAboutX(m * M_PI / options.rotations);
    const cv::Mat rotated = m == 0 ? gray : RotatePanorama(gray, R, options.cubic);
    LocalFeatures f = ExtractSift(rotated, per_rotation, mask);
    // Back into the original panorama: hloc pixel -> bearing -> R -> pixel.
    for (int i = 0; i < f.size(); ++i) {
      const Eigen::Vector2d p(f.keypoints(i, 0) + 0.5, f.keypoints(i, 1) + 0.5);
      const Eigen::Vector2d step(std::cos(f.orientations[i]), std::sin(f.orientations[i]));
      const Eigen::Vector2d q = camera.Pixel(R * camera.Bearing(p));
      const Eigen::Vector2d q2 = camera.Pixel(R * camera.Bearing(p + step));
      Eigen::Vector2d d = q2 - q;
      if (d.x() > gray.cols / 2.0) d.x() -= gray.cols;
      if (d.x() < -gray.cols / 2.0) d.x() += gray.cols;
      f.keypoints(i, 0) = static_cast<float>(q.x() - 0.5);
      f.keypoints(i, 1) = static_cast<float>(q.y() - 0.5);
      float angle = static_cast<float>(std::atan2(d.y(), d.x()));
      if (angle < 0) angle += static_cast<float>(2 * M_PI);
      f.orientations[i] = angle;
    }
    parts.push_back(std::move(f));
  }
  // Concatenate, strongest first, then the budget.
  LocalFeatures all;
  int total = 0;
  for (const LocalFeatures& f : parts) total += f.size();
  all.keypoints.resize(total, 2);
  all.descriptors.resize(parts.empty() ? 128 : parts[0].descriptors.rows(), total);
  all.scores.resize(total);
  all.scales.resize(total);
  all.orientations.resize(total);
  int at = 0;
  for (const LocalFeatures& f : parts) {
    const int n = f.size();
    all.keypoints.middleRows(at, n) = f.keypoints;
    all.descriptors.middleCols(at, n) = f.descriptors;
    all.scores.segment(at, n) = f.scores;
    all.scales.segment(at, n) = f.scales;
    all.orientations.segment(at, n) = f.orientations;
    at += n;
  }
  all.image_width = gray.cols;
  all.image_height = gray.rows;
  std::vector<int> order(total);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return all.scores[a] > all.scores[b]; });
  if (sift.max_keypoints > 0 && total > sift.max_keypoints) order.resize(sift.max_keypoints);
  return SelectFeatures(all, order);
}

}  // namespace vloc
