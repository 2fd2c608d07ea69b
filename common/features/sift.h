#pragma once
// Local features: DoG keypoints with SIFT descriptors (Lowe, IJCV 2004) through OpenCV, and
// RootSIFT (Arandjelovic & Zisserman, CVPR 2012: L1-normalize, then square root, so that
// Euclidean distance compares descriptors as the Hellinger kernel does) — the local features of
// thesis Sec. 3.3 / 3.4 and 4.3. Dense RootSIFT on a regular grid feeds DenseVLAD (dense.h).
//
// Keypoints are returned in hloc's convention (top-left pixel centre at (0, 0)) in the
// coordinates of the input image, whatever resizing was done for extraction. OpenCV 4.6's
// SIFT reports keypoints offset by +0.25 px (it upsamples the image 2x for the first octave
// and maps coordinates back without the half-pixel shift, upstream issue #23123); vloc
// measured it (sift_test.cc: +0.252, +0.254 px on Gaussian blobs at known positions) and
// subtracts it.

#include <opencv2/core.hpp>

#include "common/io/features_h5.h"

namespace vloc {

struct SiftOptions {
  int max_keypoints = 8192;          // keep the strongest by detector response (0 = all)
  int max_image_side = 1600;         // downscale so the longer side is at most this (0 = never)
  bool upright = false;              // one keypoint per location, orientation 0 (gravity-aligned)
  bool root_sift = true;             // RootSIFT instead of SIFT
  double contrast_threshold = 0.02;  // DoG contrast threshold (OpenCV's, divided by layers)
  double edge_threshold = 10.0;
  double offset_correction_px = 0.25;  // subtracted from OpenCV's coordinates (see above)

  void Check() const;
};

// `gray` is CV_8UC1. Scores are the DoG responses, scales the keypoint sizes / 2 (sigma in
// input pixels), orientations in radians.
LocalFeatures ExtractSift(const cv::Mat& gray, const SiftOptions& options);
// Keypoints are detected only where `detection_mask` (CV_8UC1, the image's size) is non-zero;
// descriptors see the whole image (thesis Sec. 2.2.2: masks restrict detection, not
// description). An empty mask detects everywhere.
LocalFeatures ExtractSift(const cv::Mat& gray, const SiftOptions& options,
                          const cv::Mat& detection_mask);

// In place on D x N descriptors: L1-normalize each column, then take the square root.
void RootSiftInPlace(DescriptorMatrix* descriptors);

// Downscale factor (<= 1) that brings the longer side to at most `max_side` (0: 1).
double DownscaleFactor(int width, int height, int max_side);

}  // namespace vloc
