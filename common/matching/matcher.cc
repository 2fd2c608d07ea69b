// flann/flann.hpp must come before any OpenCV flann header (OpenCV defines a macro that breaks
// libflann's headers); this file includes no OpenCV at all.
#include <flann/flann.hpp>

#include "common/matching/matcher.h"

#include <limits>
#include <mutex>
#include <string>
#include <vector>

#include "common/util/error.h"

namespace vloc {

void MatchOptions::Check() const {
  CheckOption(ratio >= 0, "--ratio must be >= 0 (0 or >= 1 disables the ratio test)");
  CheckOption(index == "kmeans" || index == "kdtree", "--index must be kmeans or kdtree");
  CheckOption(trees >= 1, "--kd-trees must be >= 1");
  CheckOption(branching >= 2, "--branching must be >= 2");
  CheckOption(checks >= 1, "--kd-checks must be >= 1");
  CheckOption(max_distance >= 0, "--max-distance must be >= 0");
}

DescriptorRows ToRows(const DescriptorMatrix& descriptors_dxn) {
  return descriptors_dxn.transpose();
}

namespace {

using FlannIndex = flann::Index<flann::L2<float>>;

// The two nearest rows of `reference` for each row of `queries`, squared L2 distances; rows
// with fewer than two references get index -1 / +inf for what is missing.
void BruteForceKnn2(const DescriptorRows& reference, const DescriptorRows& queries,
                    std::vector<int>* idx, std::vector<float>* dist) {
  const Eigen::Index n = queries.rows();
  idx->assign(2 * n, -1);
  dist->assign(2 * n, std::numeric_limits<float>::infinity());
  if (reference.rows() == 0 || n == 0) return;
  const Eigen::VectorXf ref_sq = reference.rowwise().squaredNorm();
  const Eigen::VectorXf q_sq = queries.rowwise().squaredNorm();
  // Blocks of queries keep the distance table small.
  constexpr Eigen::Index kBlock = 512;
  for (Eigen::Index b = 0; b < n; b += kBlock) {
    const Eigen::Index m = std::min(kBlock, n - b);
    const Eigen::MatrixXf dots = queries.middleRows(b, m) * reference.transpose();
    for (Eigen::Index i = 0; i < m; ++i) {
      float best = std::numeric_limits<float>::infinity(), second = best;
      int best_j = -1, second_j = -1;
      for (Eigen::Index j = 0; j < reference.rows(); ++j) {
        const float d = std::max(0.0f, q_sq(b + i) + ref_sq(j) - 2 * dots(i, j));
        if (d < best) {
          second = best, second_j = best_j;
          best = d, best_j = static_cast<int>(j);
        } else if (d < second) {
          second = d, second_j = static_cast<int>(j);
        }
      }
      (*idx)[2 * (b + i)] = best_j, (*idx)[2 * (b + i) + 1] = second_j;
      (*dist)[2 * (b + i)] = best, (*dist)[2 * (b + i) + 1] = second;
    }
  }
}

void FlannKnn(const FlannIndex& index, const DescriptorRows& queries, int k, int checks,
              std::vector<int>* idx, std::vector<float>* dist) {
  const size_t n = static_cast<size_t>(queries.rows());
  idx->assign(k * n, -1);
  dist->assign(k * n, std::numeric_limits<float>::infinity());
  if (n == 0) return;
  flann::Matrix<float> q(const_cast<float*>(queries.data()), n, queries.cols());
  flann::Matrix<int> i(idx->data(), n, k);
  flann::Matrix<float> d(dist->data(), n, k);
  flann::SearchParams params(checks);
  params.cores = 1;  // parallelism is over image pairs, outside
  const_cast<FlannIndex&>(index).knnSearch(q, i, d, k, params);
}

}  // namespace

struct QueryMatcher::Index {
  std::unique_ptr<FlannIndex> flann;
};

QueryMatcher::QueryMatcher(const DescriptorMatrix& query_descriptors, const MatchOptions& options)
    : options_(options), query_(ToRows(query_descriptors)), index_(std::make_unique<Index>()) {
  if (!options_.exact && query_.rows() >= 2) {
    flann::Matrix<float> data(query_.data(), query_.rows(), query_.cols());
    // The k-means tree draws its centres from std::rand(): seeded here, the index (and the
    // matches) depend on the query alone, not on what the process did before (shards).
    // std::rand() is one process-wide sequence: seed and build under a lock, so that
    // matchers built on several threads still get the same trees.
    static std::mutex rand_mutex;
    std::lock_guard<std::mutex> lock(rand_mutex);
    flann::seed_random(1);
    if (options_.index == "kdtree") {
      index_->flann = std::make_unique<FlannIndex>(data, flann::KDTreeIndexParams(options_.trees));
    } else {
      index_->flann = std::make_unique<FlannIndex>(
          data, flann::KMeansIndexParams(options_.branching, 11, flann::FLANN_CENTERS_KMEANSPP));
    }
    index_->flann->buildIndex();
  }
}

QueryMatcher::~QueryMatcher() = default;

Matches QueryMatcher::Match(const DescriptorMatrix& database_descriptors) const {
  Matches out;
  out.matches0.assign(query_.rows(), -1);
  out.matching_scores0.assign(query_.rows(), 0.0f);
  if (query_.rows() == 0 || database_descriptors.cols() == 0) return out;
  if (database_descriptors.rows() != query_.cols()) {
    throw Error("descriptor dimensions differ: query " + std::to_string(query_.cols()) +
                ", database " + std::to_string(database_descriptors.rows()));
  }
  const DescriptorRows db = ToRows(database_descriptors);
  std::vector<int> idx;
  std::vector<float> dist;
  if (index_->flann) {
    FlannKnn(*index_->flann, db, 2, options_.checks, &idx, &dist);
  } else {
    BruteForceKnn2(query_, db, &idx, &dist);
  }
  const bool use_ratio = options_.ratio > 0 && options_.ratio < 1;
  const float ratio_sq = static_cast<float>(options_.ratio * options_.ratio);
  const float max_sq = options_.max_distance > 0
                           ? static_cast<float>(options_.max_distance * options_.max_distance)
                           : std::numeric_limits<float>::infinity();
  // One-to-one: each query keypoint keeps its closest database keypoint.
  std::vector<float> best(query_.rows(), std::numeric_limits<float>::infinity());
  for (Eigen::Index j = 0; j < db.rows(); ++j) {
    const int q = idx[2 * j];
    const float d1 = dist[2 * j], d2 = dist[2 * j + 1];
    if (q < 0 || d1 > max_sq) continue;
    // With a single query descriptor there is no second neighbour: the ratio test passes.
    if (use_ratio && idx[2 * j + 1] >= 0 && !(d1 < ratio_sq * d2)) continue;
    if (d1 < best[q]) {
      best[q] = d1;
      out.matches0[q] = static_cast<int32_t>(j);
    }
  }
  if (options_.mutual) {
    std::vector<Eigen::Index> matched;
    for (Eigen::Index q = 0; q < query_.rows(); ++q)
      if (out.matches0[q] >= 0) matched.push_back(q);
    DescriptorRows subset(static_cast<Eigen::Index>(matched.size()), query_.cols());
    for (size_t k = 0; k < matched.size(); ++k)
      subset.row(static_cast<Eigen::Index>(k)) = query_.row(matched[k]);
    std::vector<int> back_idx;
    std::vector<float> back_dist;
    // Brute force: only the few hundred matched query descriptors are looked up, and a
    // kd-tree here would draw from std::rand() inside worker threads (not reproducible).
    BruteForceKnn2(db, subset, &back_idx, &back_dist);
    for (size_t k = 0; k < matched.size(); ++k) {
      if (back_idx[2 * k] != out.matches0[matched[k]]) out.matches0[matched[k]] = -1;
    }
  }
  for (Eigen::Index q = 0; q < query_.rows(); ++q) {
    out.matching_scores0[q] = out.matches0[q] >= 0 ? 1.0f - 0.5f * best[q] : 0.0f;
  }
  return out;
}

}  // namespace vloc
