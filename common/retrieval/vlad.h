#pragma once
// VLAD (Jegou, Douze, Schmid, Perez, CVPR 2010): the sum of residuals of local descriptors to
// their nearest codeword, with intra-normalization (Arandjelovic & Zisserman, CVPR 2013: L2 per
// codeword block) and a final L2 normalization — the aggregation of DenseVLAD (thesis
// Sec. 3.3.1, 128 words).

#include <Eigen/Core>

#include "common/io/features_h5.h"
#include "common/retrieval/kmeans.h"

namespace vloc {

// descriptors: D x M; centroids: K x D. Returns the K*D vector, codeword-major (block k holds
// the residual sum of codeword k), unit L2 norm (all zeros for no descriptors).
Eigen::VectorXf Vlad(const DescriptorMatrix& descriptors, const RowMatrixXf& centroids,
                     bool intra_normalize = true);

}  // namespace vloc
