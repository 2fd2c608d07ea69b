#include "common/render/texture.h"

#include <algorithm>
#include <cmath>

#include "common/util/error.h"

namespace vloc {

Texture::Texture(const cv::Mat& image) {
  if (image.type() != CV_8UC3 || image.empty())
    throw Error("texture must be a non-empty RGB image");
  levels_.push_back(image.clone());
  while (levels_.back().cols > 1 || levels_.back().rows > 1) {
    const cv::Mat& src = levels_.back();
    const int w = std::max(1, src.cols / 2), h = std::max(1, src.rows / 2);
    cv::Mat dst(h, w, CV_8UC3);
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        int sum[3] = {0, 0, 0}, count = 0;
        for (int dy = 0; dy < 2; ++dy) {
          for (int dx = 0; dx < 2; ++dx) {
            const int sx = std::min(src.cols - 1, 2 * x + dx),
                      sy = std::min(src.rows - 1, 2 * y + dy);
            const cv::Vec3b& p = src.at<cv::Vec3b>(sy, sx);
            for (int c = 0; c < 3; ++c) sum[c] += p[c];
            ++count;
          }
        }
        for (int c = 0; c < 3; ++c)
          dst.at<cv::Vec3b>(y, x)[c] = static_cast<uint8_t>((sum[c] + count / 2) / count);
      }
    }
    levels_.push_back(dst);
  }
}

Eigen::Vector3f Texture::SampleLevel(int level, float u, float v) const {
  const cv::Mat& img = levels_[level];
  const float scale = static_cast<float>(img.cols) / levels_[0].cols;
  const float scale_y = static_cast<float>(img.rows) / levels_[0].rows;
  const float x = u * scale - 0.5f, y = v * scale_y - 0.5f;
  const float fx = std::floor(x), fy = std::floor(y);
  const float ax = x - fx, ay = y - fy;
  auto wrap = [](int i, int n) {
    i %= n;
    return i < 0 ? i + n : i;
  };
  const int x0 = wrap(static_cast<int>(fx), img.cols),
            x1 = wrap(static_cast<int>(fx) + 1, img.cols);
  const int y0 = wrap(static_cast<int>(fy), img.rows),
            y1 = wrap(static_cast<int>(fy) + 1, img.rows);
  const cv::Vec3b& p00 = img.at<cv::Vec3b>(y0, x0);
  const cv::Vec3b& p01 = img.at<cv::Vec3b>(y0, x1);
  const cv::Vec3b& p10 = img.at<cv::Vec3b>(y1, x0);
  const cv::Vec3b& p11 = img.at<cv::Vec3b>(y1, x1);
  Eigen::Vector3f out;
  for (int c = 0; c < 3; ++c) {
    const float top = p00[c] + ax * (p01[c] - p00[c]);
    const float bottom = p10[c] + ax * (p11[c] - p10[c]);
    out[c] = (top + ay * (bottom - top)) * (1.0f / 255.0f);
  }
  return out;
}

Eigen::Vector3f Texture::Sample(float u, float v, float footprint) const {
  const float lod = footprint > 1.0f ? std::log2(footprint) : 0.0f;
  const int max_level = num_levels() - 1;
  if (lod >= max_level) return SampleLevel(max_level, u, v);
  const int l0 = static_cast<int>(lod);
  const float t = lod - l0;
  const Eigen::Vector3f a = SampleLevel(l0, u, v);
  if (t < 1e-3f) return a;
  return a + t * (SampleLevel(l0 + 1, u, v) - a);
}

}  // namespace vloc
