#include "common/render/photometric.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "common/util/error.h"
#include "common/util/random.h"

namespace vloc {

cv::Mat ToPhotograph(const cv::Mat& linear, const PhotometricOptions& options, uint64_t seed) {
  if (linear.type() != CV_32FC3) throw Error("photograph input must be CV_32FC3");
  cv::Mat image = linear.clone();
  if (options.blur_sigma_px > 0) {
    cv::GaussianBlur(image, image, cv::Size(0, 0), options.blur_sigma_px, options.blur_sigma_px,
                     cv::BORDER_REFLECT);
  }
  Random rng(seed);
  cv::Mat out(image.rows, image.cols, CV_8UC3);
  const double cx = image.cols / 2.0, cy = image.rows / 2.0, r2max = cx * cx + cy * cy;
  const float inv_gamma = 1.0f / options.gamma;
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      const cv::Vec3f& p = image.at<cv::Vec3f>(y, x);
      const double r2 = ((x + 0.5 - cx) * (x + 0.5 - cx) + (y + 0.5 - cy) * (y + 0.5 - cy)) / r2max;
      const float vignette = 1.0f - options.vignetting * static_cast<float>(r2);
      for (int c = 0; c < 3; ++c) {
        const float radiance =
            std::max(0.0f, p[c] * options.exposure * options.white_balance[c] * vignette);
        float value = 255.0f * std::pow(std::min(radiance, 1.0f), inv_gamma);
        if (options.noise_sigma > 0)
          value += options.noise_sigma * static_cast<float>(rng.Normal());
        out.at<cv::Vec3b>(y, x)[c] = static_cast<uint8_t>(std::clamp(std::lround(value), 0L, 255L));
      }
    }
  }
  return out;
}

}  // namespace vloc
