#include "common/retrieval/vlad.h"

#include "common/util/error.h"

namespace vloc {

Eigen::VectorXf Vlad(const DescriptorMatrix& descriptors, const RowMatrixXf& centroids,
                     bool intra_normalize) {
  const Eigen::Index k = centroids.rows(), d = centroids.cols();
  if (descriptors.rows() != d && descriptors.cols() > 0) {
    throw Error("VLAD: descriptors have " + std::to_string(descriptors.rows()) +
                " dimensions, codebook " + std::to_string(d));
  }
  Eigen::MatrixXf residuals = Eigen::MatrixXf::Zero(d, k);  // column c = sum for codeword c
  if (descriptors.cols() > 0) {
    const Eigen::MatrixXf data = descriptors;  // column-major copy for the product
    const Eigen::VectorXi labels = AssignNearest(centroids, data);
    for (Eigen::Index i = 0; i < data.cols(); ++i) {
      residuals.col(labels[i]) += data.col(i) - centroids.row(labels[i]).transpose();
    }
  }
  if (intra_normalize) {
    for (Eigen::Index c = 0; c < k; ++c) {
      const float norm = residuals.col(c).norm();
      if (norm > 0) residuals.col(c) /= norm;
    }
  }
  Eigen::VectorXf v = Eigen::Map<Eigen::VectorXf>(residuals.data(), d * k);
  const float norm = v.norm();
  if (norm > 0) v /= norm;
  return v;
}

}  // namespace vloc
