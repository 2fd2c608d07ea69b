// flann/flann.hpp must come before any OpenCV flann header (OpenCV defines a macro that breaks
// libflann's headers); this file includes no OpenCV at all.
#include <flann/flann.hpp>

#include "common/matching/knn.h"

#include <algorithm>
#include <limits>
#include <mutex>

namespace vloc {

void BruteForceKnn(const DescriptorRows& reference, const DescriptorRows& queries, int k,
                   std::vector<int>* idx, std::vector<float>* dist) {
  const Eigen::Index n = queries.rows();
  idx->assign(k * n, -1);
  dist->assign(k * n, std::numeric_limits<float>::infinity());
  if (reference.rows() == 0 || n == 0) return;
  const Eigen::VectorXf ref_sq = reference.rowwise().squaredNorm();
  const Eigen::VectorXf q_sq = queries.rowwise().squaredNorm();
  // Blocks of queries keep the distance table small.
  constexpr Eigen::Index kBlock = 512;
  for (Eigen::Index b = 0; b < n; b += kBlock) {
    const Eigen::Index m = std::min(kBlock, n - b);
    const Eigen::MatrixXf dots = queries.middleRows(b, m) * reference.transpose();
    for (Eigen::Index i = 0; i < m; ++i) {
      int* best_i = idx->data() + k * (b + i);
      float* best_d = dist->data() + k * (b + i);
      for (Eigen::Index j = 0; j < reference.rows(); ++j) {
        const float d = std::max(0.0f, q_sq(b + i) + ref_sq(j) - 2 * dots(i, j));
        if (!(d < best_d[k - 1])) continue;
        int at = k - 1;  // insertion, keeping earlier indices first among equal distances
        while (at > 0 && d < best_d[at - 1]) {
          best_d[at] = best_d[at - 1], best_i[at] = best_i[at - 1];
          --at;
        }
        best_d[at] = d, best_i[at] = static_cast<int>(j);
      }
    }
  }
}

struct KnnIndex::Impl {
  std::unique_ptr<flann::Index<flann::L2<float>>> flann;
};

KnnIndex::KnnIndex(const DescriptorRows& reference, const Params& params)
    : impl_(std::make_unique<Impl>()) {
  flann::Matrix<float> data(const_cast<float*>(reference.data()), reference.rows(),
                            reference.cols());
  // The k-means tree draws its centres from std::rand(): seeded here, the index depends on
  // its data alone, not on what the process did before (shards). std::rand() is one
  // process-wide sequence: seed and build under a lock, so that indices built on several
  // threads still get the same trees.
  static std::mutex rand_mutex;
  std::lock_guard<std::mutex> lock(rand_mutex);
  flann::seed_random(1);
  if (params.kdtree) {
    impl_->flann = std::make_unique<flann::Index<flann::L2<float>>>(
        data, flann::KDTreeIndexParams(params.trees));
  } else {
    impl_->flann = std::make_unique<flann::Index<flann::L2<float>>>(
        data, flann::KMeansIndexParams(params.branching, 11, flann::FLANN_CENTERS_KMEANSPP));
  }
  impl_->flann->buildIndex();
}

KnnIndex::~KnnIndex() = default;

void KnnIndex::Search(const DescriptorRows& queries, int k, int checks, std::vector<int>* idx,
                      std::vector<float>* dist) const {
  const size_t n = static_cast<size_t>(queries.rows());
  idx->assign(k * n, -1);
  dist->assign(k * n, std::numeric_limits<float>::infinity());
  if (n == 0) return;
  flann::Matrix<float> q(const_cast<float*>(queries.data()), n, queries.cols());
  flann::Matrix<int> i(idx->data(), n, k);
  flann::Matrix<float> d(dist->data(), n, k);
  flann::SearchParams search(checks);
  search.cores = 1;  // parallelism is over image pairs, outside
  impl_->flann->knnSearch(q, i, d, k, search);
}

}  // namespace vloc
