#pragma once
// PR, panoramic image rectification (thesis Sec. 2.2.2): local features for equirectangular
// panoramas that do not suffer from the projection's distortion near the poles.
//
// The sphere is rotated about the camera x axis by alpha_m = m pi / n, m = 0..n-1, and each
// rotated panorama is resampled. SIFT keypoints are detected in each only inside the
// low-distortion band of Eq. 2.2,
//     -beta < atan(tan(phi) / cos(theta)) <= beta,   beta = pi / 2n,
// (theta the longitude, phi the latitude of the rotated panorama) — the bands of the n
// rotations cover the sphere once, without duplicates — and described on the whole rotated
// image (the mask restricts detection only). Keypoints are then rotated back into the
// original panorama's pixels. Matching is the usual NN + ratio test, so the result is an
// ordinary LocalFeatures that every stage uses unchanged (vloc-extract --feature pr-sift).
//
// Conventions: keypoints in hloc pixels (top-left pixel centre (0, 0)) of the original
// panorama; orientations rotated back with the keypoint; scales are those of the rotated
// image, i.e. the keypoint's angular size divided by the radians per pixel (the original
// panorama stretches them by 1 / cos(latitude) horizontally).

#include <opencv2/core.hpp>

#include <Eigen/Core>

#include "common/camera/equirectangular.h"
#include "common/features/sift.h"

namespace vloc {

struct PanoramaRectificationOptions {
  int rotations = 3;  // n (1 = plain SIFT on the panorama)
  bool cubic = true;  // bicubic resampling of the rotated panoramas (else bilinear)

  void Check() const;
};

// Rotation of the sphere about the camera x axis by `radians`.
Eigen::Matrix3d RotationAboutX(double radians);

// The panorama seen by the rotated camera: out(p) = in(Pixel(R * Bearing(p))), resampled with
// the sphere's wrap-around (longitude wraps, rows continue over the poles). `image` must be
// 2:1; any type cv::remap supports.
cv::Mat RotatePanorama(const cv::Mat& image, const Eigen::Matrix3d& R, bool cubic = true);

// Eq. 2.2 for a bearing of the rotated panorama.
bool InRectificationBand(const Eigen::Vector3d& bearing, int rotations);

// PR + SIFT on an 8-bit grey 2:1 panorama; `sift` as for ExtractSift (its max_keypoints is
// the budget over all rotations, strongest first). Throws Error if the image is not 2:1.
LocalFeatures ExtractPanoramaSift(const cv::Mat& gray, const SiftOptions& sift,
                                  const PanoramaRectificationOptions& options);

}  // namespace vloc
