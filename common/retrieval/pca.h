#pragma once
// PCA with whitening for global descriptors (Jegou & Chum, ECCV 2012: "Negative evidences and
// co-occurrences in image retrieval: the benefit of PCA and whitening"): DenseVLAD's 16384-d
// vectors are projected to 4096 dimensions (thesis Sec. 3.3.1), each component divided by the
// square root of its eigenvalue, then L2-normalized. With fewer training vectors than
// dimensions (the usual case) the eigenvectors come from the N x N Gram matrix, so memory is
// O(N^2 + N D), not O(D^2).

#include <Eigen/Core>

#include "common/retrieval/kmeans.h"

namespace vloc {

struct PcaWhitening {
  Eigen::VectorXf mean;    // D
  RowMatrixXf projection;  // out x D, rows already divided by sqrt(eigenvalue + regularization)
  Eigen::VectorXf eigenvalues;  // out, descending

  int input_dims() const { return static_cast<int>(mean.size()); }
  int output_dims() const { return static_cast<int>(projection.rows()); }
  // Projects, whitens and L2-normalizes one vector.
  Eigen::VectorXf Apply(const Eigen::VectorXf& x) const;
};

// `data`: one vector per column (D x N). Keeps min(out_dims, N - 1, D) components.
// `regularization` is added to eigenvalues before whitening (relative to the largest).
PcaWhitening TrainPcaWhitening(const Eigen::MatrixXf& data, int out_dims,
                               double regularization = 1e-3);

}  // namespace vloc
