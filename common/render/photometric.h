#pragma once
// From rendered linear radiance to an 8-bit photograph: exposure, white balance, optional
// defocus blur, gamma encoding, and sensor noise. Deterministic for a given seed.

#include <cstdint>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace vloc {

struct PhotometricOptions {
  float exposure = 1.0f;                   // multiplies radiance
  Eigen::Vector3f white_balance{1, 1, 1};  // per-channel gains (RGB)
  float gamma = 2.2f;                      // display encoding: out = in^(1/gamma)
  float blur_sigma_px = 0.0f;              // Gaussian blur before noise, pixels (0 = none)
  float noise_sigma = 0.0f;                // Gaussian noise, 8-bit units
  float vignetting = 0.0f;                 // brightness loss at the corners, 0..1
};

// `linear` is CV_32FC3; returns CV_8UC3 RGB.
cv::Mat ToPhotograph(const cv::Mat& linear, const PhotometricOptions& options, uint64_t seed);

}  // namespace vloc
