#include "common/retrieval/kmeans.h"

#include <algorithm>
#include <limits>

#include "common/util/error.h"
#include "common/util/random.h"

namespace vloc {

Eigen::VectorXi AssignNearest(const RowMatrixXf& centroids, const Eigen::MatrixXf& data) {
  const Eigen::VectorXf c_norms = centroids.rowwise().squaredNorm();
  Eigen::VectorXi labels(data.cols());
  constexpr Eigen::Index kBlock = 4096;
  for (Eigen::Index start = 0; start < data.cols(); start += kBlock) {
    const Eigen::Index n = std::min(kBlock, data.cols() - start);
    // K x n: |c|^2 - 2 c.x (|x|^2 is the same for every centroid).
    const Eigen::MatrixXf scores =
        (-2.0f * (centroids * data.middleCols(start, n))).colwise() + c_norms;
    for (Eigen::Index j = 0; j < n; ++j) {
      Eigen::Index best;
      scores.col(j).minCoeff(&best);
      labels[start + j] = static_cast<int>(best);
    }
  }
  return labels;
}

RowMatrixXf KMeans(const Eigen::MatrixXf& data, const KMeansOptions& options, double* inertia) {
  const Eigen::Index n = data.cols(), d = data.rows(), k = options.clusters;
  if (k < 1 || n < k) {
    throw Error("k-means needs at least as many samples (" + std::to_string(n) + ") as clusters (" +
                std::to_string(k) + ")");
  }
  Random rng(options.seed);
  RowMatrixXf centroids(k, d);
  // k-means++ seeding.
  centroids.row(0) = data.col(rng.Int(static_cast<int>(n))).transpose();
  Eigen::VectorXf nearest =
      (data.colwise() - centroids.row(0).transpose()).colwise().squaredNorm().transpose();
  for (Eigen::Index c = 1; c < k; ++c) {
    const double total = nearest.cast<double>().sum();
    double pick = rng.Uniform() * total;
    Eigen::Index chosen = n - 1;
    for (Eigen::Index i = 0; i < n; ++i) {
      pick -= nearest[i];
      if (pick <= 0) {
        chosen = i;
        break;
      }
    }
    centroids.row(c) = data.col(chosen).transpose();
    nearest =
        nearest.cwiseMin((data.colwise() - data.col(chosen)).colwise().squaredNorm().transpose());
  }
  Eigen::VectorXi labels;
  for (int iteration = 0; iteration < options.iterations; ++iteration) {
    labels = AssignNearest(centroids, data);
    RowMatrixXf sums = RowMatrixXf::Zero(k, d);
    Eigen::VectorXi counts = Eigen::VectorXi::Zero(k);
    for (Eigen::Index i = 0; i < n; ++i) {
      sums.row(labels[i]) += data.col(i).transpose();
      ++counts[labels[i]];
    }
    for (Eigen::Index c = 0; c < k; ++c) {
      if (counts[c] > 0) {
        centroids.row(c) = sums.row(c) / static_cast<float>(counts[c]);
      } else {
        centroids.row(c) =
            data.col(rng.Int(static_cast<int>(n))).transpose();  // reseed an empty cluster
      }
    }
  }
  labels = AssignNearest(centroids, data);
  if (inertia != nullptr) {
    double sum = 0;
    for (Eigen::Index i = 0; i < n; ++i)
      sum += (data.col(i) - centroids.row(labels[i]).transpose()).squaredNorm();
    *inertia = sum;
  }
  return centroids;
}

}  // namespace vloc
