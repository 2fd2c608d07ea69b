#include "common/retrieval/kmeans.h"

#include <algorithm>
#include <limits>
#include <vector>

#include "common/util/error.h"
#include "common/util/parallel.h"
#include "common/util/random.h"

namespace vloc {

Eigen::VectorXi AssignNearest(const RowMatrixXf& centroids, const Eigen::MatrixXf& data,
                              int threads) {
  const Eigen::VectorXf c_norms = centroids.rowwise().squaredNorm();
  Eigen::VectorXi labels(data.cols());
  constexpr Eigen::Index kBlock = 2048;
  const int blocks = static_cast<int>((data.cols() + kBlock - 1) / kBlock);
  ParallelFor(blocks, std::max(threads, 1), [&](int block) {
    const Eigen::Index start = block * kBlock;
    const Eigen::Index n = std::min(kBlock, data.cols() - start);
    // K x n: |c|^2 - 2 c.x (|x|^2 is the same for every centroid).
    const Eigen::MatrixXf scores =
        (-2.0f * (centroids * data.middleCols(start, n))).colwise() + c_norms;
    for (Eigen::Index j = 0; j < n; ++j) {
      Eigen::Index best;
      scores.col(j).minCoeff(&best);
      labels[start + j] = static_cast<int>(best);
    }
  });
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
  if (!options.plusplus) {
    // K distinct samples (a partial Fisher-Yates shuffle).
    std::vector<int> order(n);
    for (Eigen::Index i = 0; i < n; ++i) order[i] = static_cast<int>(i);
    for (Eigen::Index c = 0; c < k; ++c) {
      std::swap(order[c], order[rng.Int(static_cast<int>(c), static_cast<int>(n - 1))]);
      centroids.row(c) = data.col(order[c]).transpose();
    }
  }
  // k-means++ seeding.
  if (options.plusplus) centroids.row(0) = data.col(rng.Int(static_cast<int>(n))).transpose();
  Eigen::VectorXf nearest =
      (data.colwise() - centroids.row(0).transpose()).colwise().squaredNorm().transpose();
  for (Eigen::Index c = 1; options.plusplus && c < k; ++c) {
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
    labels = AssignNearest(centroids, data, options.threads);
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
  labels = AssignNearest(centroids, data, options.threads);
  if (inertia != nullptr) {
    double sum = 0;
    for (Eigen::Index i = 0; i < n; ++i)
      sum += (data.col(i) - centroids.row(labels[i]).transpose()).squaredNorm();
    *inertia = sum;
  }
  return centroids;
}

}  // namespace vloc
