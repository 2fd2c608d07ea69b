#pragma once
// k-means clustering (Lloyd's algorithm with k-means++ seeding, Arthur & Vassilvitskii 2007)
// for visual codebooks, seeded and deterministic. Assignment uses one matrix product per
// iteration: |x - c|^2 = |x|^2 - 2 c.x + |c|^2.

#include <cstdint>

#include <Eigen/Core>

namespace vloc {

using RowMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct KMeansOptions {
  int clusters = 128;
  int iterations = 25;
  uint64_t seed = 1;
  // k-means++ seeding (K sequential passes over the data); false: K distinct random samples,
  // for large vocabularies.
  bool plusplus = true;
  int threads = 1;  // for the assignment step
};

// `data`: one sample per column (D x N). Returns K x D centroids (one per row). Throws Error if
// there are fewer samples than clusters.
RowMatrixXf KMeans(const Eigen::MatrixXf& data, const KMeansOptions& options,
                   double* inertia = nullptr);

// Index of the nearest centroid for every column of `data`.
Eigen::VectorXi AssignNearest(const RowMatrixXf& centroids, const Eigen::MatrixXf& data,
                              int threads = 1);

}  // namespace vloc
