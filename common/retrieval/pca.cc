#include "common/retrieval/pca.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>

#include "common/util/error.h"

namespace vloc {

Eigen::VectorXf PcaWhitening::Apply(const Eigen::VectorXf& x) const {
  if (x.size() != mean.size()) {
    throw Error("PCA: vector has " + std::to_string(x.size()) + " dimensions, model " +
                std::to_string(mean.size()));
  }
  Eigen::VectorXf y = projection * (x - mean);
  const float norm = y.norm();
  if (norm > 0) y /= norm;
  return y;
}

PcaWhitening TrainPcaWhitening(const Eigen::MatrixXf& data, int out_dims, double regularization) {
  const Eigen::Index d = data.rows(), n = data.cols();
  if (n < 2) throw Error("PCA needs at least 2 training vectors");
  PcaWhitening pca;
  pca.mean = data.rowwise().mean();
  const Eigen::MatrixXd centred = (data.colwise() - pca.mean).cast<double>();
  Eigen::VectorXd eigenvalues;  // of the covariance, descending
  Eigen::MatrixXd vectors;      // D x r, unit columns
  if (d <= n) {
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(centred * centred.transpose() / (n - 1));
    eigenvalues = solver.eigenvalues().reverse();
    vectors = solver.eigenvectors().rowwise().reverse();
  } else {
    // Gram trick: X^T X u = l u  =>  X X^T (X u) = l (X u).
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(centred.transpose() * centred);
    const Eigen::VectorXd l = solver.eigenvalues().reverse();
    const Eigen::MatrixXd u = solver.eigenvectors().rowwise().reverse();
    eigenvalues = l / (n - 1);
    vectors = centred * u;
    for (Eigen::Index i = 0; i < vectors.cols(); ++i) {
      const double norm = vectors.col(i).norm();
      if (norm > 0) vectors.col(i) /= norm;
    }
  }
  const Eigen::Index keep = std::min<Eigen::Index>({out_dims, n - 1, d});
  const double floor = regularization * std::max(eigenvalues[0], 1e-30);
  pca.eigenvalues = eigenvalues.head(keep).cast<float>();
  pca.projection.resize(keep, d);
  for (Eigen::Index i = 0; i < keep; ++i) {
    pca.projection.row(i) = (vectors.col(i) / std::sqrt(std::max(eigenvalues[i], 0.0) + floor))
                                .transpose()
                                .cast<float>();
  }
  return pca;
}

}  // namespace vloc
