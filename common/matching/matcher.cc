#include "common/matching/matcher.h"

#include <limits>
#include <string>
#include <vector>

#include "common/matching/knn.h"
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

struct QueryMatcher::Index {
  std::unique_ptr<KnnIndex> flann;
};

QueryMatcher::QueryMatcher(const DescriptorMatrix& query_descriptors, const MatchOptions& options)
    : options_(options), query_(ToRows(query_descriptors)), index_(std::make_unique<Index>()) {
  if (!options_.exact && query_.rows() >= 2) {
    KnnIndex::Params params;
    params.kdtree = options_.index == "kdtree";
    params.trees = options_.trees;
    params.branching = options_.branching;
    index_->flann = std::make_unique<KnnIndex>(query_, params);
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
    index_->flann->Search(db, 2, options_.checks, &idx, &dist);
  } else {
    BruteForceKnn(query_, db, 2, &idx, &dist);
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
    BruteForceKnn(db, subset, 2, &back_idx, &back_dist);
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
