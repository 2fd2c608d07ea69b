#pragma once
// Coarse-to-fine dense matching (thesis Sec. 4.3.3, Fig. 4.6; InLoc, Taira et al. CVPR 2018):
// descriptors on a regular grid at a coarse and a fine level; mutual nearest neighbours over
// the whole images at the coarse level, then, for each coarse match, mutual nearest neighbours
// at the fine level restricted to the receptive fields of the two coarse cells. InLoc uses
// VGG16 conv4 -> conv3 (strides 8 and 4 px); vloc's default levels are dense RootSIFT
// (dense.h) at two cell sizes, coarse 48 px regions on a 16 px grid and fine 16 px regions on
// a 4 px grid.
//
// Cost: coarse matching is one Na x Nb dot-product matrix (unit descriptors, so the largest
// dot product is the nearest neighbour); fine matching looks only inside (2r/s)^2 cells per
// coarse match (8 x 8 with the defaults). A fine cell matched under two coarse matches keeps its
// best partner (one-to-one, by similarity).

#include <utility>
#include <vector>

#include <Eigen/Core>

#include "common/io/features_h5.h"

namespace vloc {

struct DenseMatchOptions {
  int coarse_stride_px = 16;  // coarse grid step (pixels of the image)
  int coarse_width_px = 48;   // coarse region width (dense RootSIFT support, multiple of 8)
  int fine_stride_px = 4;     // fine grid step
  int fine_width_px = 16;     // fine region width
  // Half-size of the window around each coarse cell centre in which fine cells are matched;
  // 0 = the coarse stride: the coarse cell's footprint and half a cell around it, as InLoc
  // restricts conv3 matches to the conv4 cell they refine.
  double fine_radius_px = 0;
  // Dense RootSIFT regions with a mean gradient below this are not described (must agree with
  // the extracted coarse level: vloc-extract --dense-contrast).
  double min_contrast = 5e-5;
  // Coarse matches with a cosine similarity below this are dropped (0 = keep all mutual NN).
  double min_coarse_similarity = 0;

  void Check() const;  // throws UsageError
  double FineRadius() const { return fine_radius_px > 0 ? fine_radius_px : coarse_stride_px; }
};

// Index pairs (i in a, j in b) of mutual nearest neighbours between two D x N descriptor sets
// by cosine similarity, with the similarities. Ties go to the lower index.
struct MutualMatches {
  std::vector<std::pair<int, int>> pairs;
  std::vector<float> similarity;
};
MutualMatches MutualNearestNeighbours(const DescriptorMatrix& a, const DescriptorMatrix& b,
                                      float min_similarity = -2.0f);

// The matches between the fine features of two images (indices into the fine keypoints),
// guided by the coarse ones. Keypoints of both levels are in hloc pixels of the same image.
struct DenseMatchResult {
  int coarse_matches = 0;
  std::vector<std::pair<int, int>> fine;  // (query fine index, database fine index)
  std::vector<float> similarity;
};
DenseMatchResult CoarseToFineMatch(const LocalFeatures& query_coarse,
                                   const LocalFeatures& query_fine,
                                   const LocalFeatures& database_coarse,
                                   const LocalFeatures& database_fine,
                                   const DenseMatchOptions& options);

}  // namespace vloc
