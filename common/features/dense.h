#pragma once
// Dense RootSIFT for DenseVLAD (Torii, Arandjelovic, Sivic, Okutomi, Pajdla, "24/7 place
// recognition by view synthesis", CVPR 2015; thesis Sec. 3.3.1): SIFT descriptors computed on
// a regular grid at several region sizes, no detector, upright, on the image downscaled to a
// fixed longer side. Torii et al. use 4 region widths (16, 24, 32, 40 px) and a 2 px stride;
// vloc's default stride is 4 px (16x fewer descriptors than a 1 px grid, 4x fewer than
// Torii's), measured in bench/retrieval.
//
// The descriptors are computed as VLFeat's dsift does (Vedaldi & Fulkerson 2008), not one
// keypoint at a time: per region width W (bin size b = W / 4) the image is smoothed with
// sigma = b / 6 (vl_phow's magnification), gradients are split into 8 orientation planes with
// linear interpolation in angle, each plane is filtered with a separable triangular kernel of
// half-width b (bilinear spatial binning), and a descriptor samples the 4 x 4 bin centres
// around its grid point, weighted by a Gaussian window of sigma 2b. Then SIFT's normalization
// (L2, clamp at 0.2, L2) and RootSIFT. Regions whose mean gradient is below 0.005 (flat sky,
// blank walls) are dropped, as vl_phow's contrast threshold does.

#include <vector>

#include <opencv2/core.hpp>

#include "common/io/features_h5.h"

namespace vloc {

struct DenseSiftOptions {
  int stride_px = 4;                                     // grid step in the extraction image
  std::vector<int> region_widths_px = {16, 24, 32, 40};  // descriptor support (4x4 bins)
  int max_image_side = 640;                              // extraction image size (0 = original)
  // Regions whose mean gradient magnitude (image in [0, 1]) is below this are dropped
  // (vl_phow's 0.005 for DenseVLAD).
  double contrast_threshold = 0.005;

  void Check() const;
};

// Dense RootSIFT of one region width at any pixel of an image: the orientation planes computed
// once, a descriptor sampled from them at any pixel (x, y) (hloc pixels) whose region lies inside
// the image. At the grid points of DenseRootSift / DenseRootSiftFeatures it is their descriptor
// (they are computed with it); at every pixel it searches a warped database image for a query
// cell's best position (rgbd_localize.h, refinement by warping).
class DenseSiftField {
 public:
  DenseSiftField(const cv::Mat& gray, int region_width_px);  // 8-bit grey, own resolution
  // False if the region leaves the image or its mean gradient is below `contrast_threshold`.
  bool Describe(int x, int y, double contrast_threshold, float* out) const;
  // The same before RootSIFT (SIFT-normalized), as DenseRootSift stores it before rooting.
  bool DescribeSift(int x, int y, double contrast_threshold, float* out) const;
  bool Inside(int x, int y) const;
  int region_width_px() const { return 4 * bin_; }
  int rows() const { return rows_; }
  int cols() const { return cols_; }

 private:
  std::vector<cv::Mat> planes_;
  int bin_;
  float window_[4];
  int rows_, cols_;
};

// D x M RootSIFT descriptors (D = 128), for all region widths, row-major over the grid.
DescriptorMatrix DenseRootSift(const cv::Mat& gray, const DenseSiftOptions& options);

// Dense RootSIFT of one region width at the image's own resolution, as local features: the
// keypoints are the grid points (hloc pixel convention: the centre of the top-left pixel is
// (0, 0)), row-major; `scales` holds the bin size (width / 4). Matching keeps the weakly
// textured regions that retrieval drops (indoor walls: thesis Sec. 4.3.1), so the default
// contrast threshold is 100x lower than DenseVLAD's; regions without any gradient are dropped.
// The grid starts at x = y = region_width / 2. Used for dense matching indoors (thesis
// Sec. 4.3.3, common/localize/dense_match.h).
LocalFeatures DenseRootSiftFeatures(const cv::Mat& gray, int stride_px, int region_width_px,
                                    double contrast_threshold = 5e-5);
// The same from a field already computed (its region width).
LocalFeatures DenseRootSiftFeatures(const DenseSiftField& field, int stride_px,
                                    double contrast_threshold = 5e-5);

// The features whose region of `region_width_px` around the keypoint lies inside the image and
// has a mean gradient of at least `contrast_threshold` (DenseSiftField's test): dense RootSIFT's
// blank-region test applied to another dense descriptor's grid (a network's feature maps,
// common/localize/dense_network.h), so that blank walls give no matches there either.
LocalFeatures KeepTexturedRegions(const LocalFeatures& features, const cv::Mat& gray,
                                  int region_width_px, double contrast_threshold);
// The same with the field of that region width already computed.
LocalFeatures KeepTexturedRegions(const LocalFeatures& features, const DenseSiftField& field,
                                  double contrast_threshold);

}  // namespace vloc
