#include "common/localize/dense_match.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "common/util/error.h"

namespace vloc {
namespace {

// Fine keypoints bucketed by a square cell of side `cell`, for window look-ups.
class SpatialIndex {
 public:
  SpatialIndex(const KeypointMatrix& keypoints, double cell) : cell_(cell) {
    for (Eigen::Index i = 0; i < keypoints.rows(); ++i)
      buckets_[Key(keypoints(i, 0), keypoints(i, 1))].push_back(static_cast<int>(i));
    keypoints_ = &keypoints;
  }
  // Indices of the keypoints within the axis-aligned window |dx|, |dy| <= r of (x, y).
  std::vector<int> Window(double x, double y, double r) const {
    std::vector<int> out;
    const int x0 = static_cast<int>(std::floor((x - r) / cell_));
    const int x1 = static_cast<int>(std::floor((x + r) / cell_));
    const int y0 = static_cast<int>(std::floor((y - r) / cell_));
    const int y1 = static_cast<int>(std::floor((y + r) / cell_));
    for (int by = y0; by <= y1; ++by) {
      for (int bx = x0; bx <= x1; ++bx) {
        auto it = buckets_.find({bx, by});
        if (it == buckets_.end()) continue;
        for (int i : it->second) {
          if (std::abs((*keypoints_)(i, 0) - x) <= r && std::abs((*keypoints_)(i, 1) - y) <= r)
            out.push_back(i);
        }
      }
    }
    std::sort(out.begin(), out.end());
    return out;
  }

 private:
  std::pair<int, int> Key(double x, double y) const {
    return {static_cast<int>(std::floor(x / cell_)), static_cast<int>(std::floor(y / cell_))};
  }
  double cell_;
  const KeypointMatrix* keypoints_ = nullptr;
  std::map<std::pair<int, int>, std::vector<int>> buckets_;
};

DescriptorMatrix Columns(const DescriptorMatrix& d, const std::vector<int>& idx) {
  DescriptorMatrix out(d.rows(), static_cast<Eigen::Index>(idx.size()));
  for (size_t k = 0; k < idx.size(); ++k) out.col(static_cast<Eigen::Index>(k)) = d.col(idx[k]);
  return out;
}

}  // namespace

void DenseMatchOptions::Check() const {
  CheckOption(coarse_stride_px >= 1 && fine_stride_px >= 1, "dense strides must be >= 1 px");
  CheckOption(coarse_width_px >= 8 && coarse_width_px % 8 == 0 && fine_width_px >= 8 &&
                  fine_width_px % 8 == 0,
              "dense region widths must be multiples of 8 px");
  CheckOption(fine_stride_px <= coarse_stride_px,
              "the fine dense stride must not exceed the coarse one");
  CheckOption(fine_radius_px >= 0, "--dense-fine-radius-px must be >= 0");
}

MutualMatches MutualNearestNeighbours(const DescriptorMatrix& a, const DescriptorMatrix& b,
                                      float min_similarity) {
  MutualMatches out;
  if (a.cols() == 0 || b.cols() == 0) return out;
  if (a.rows() != b.rows()) throw Error("mutual matching: descriptor dimensions differ");
  const Eigen::MatrixXf sim = a.transpose() * b;  // Na x Nb
  std::vector<int> best_b(sim.rows()), best_a(sim.cols());
  for (Eigen::Index i = 0; i < sim.rows(); ++i) sim.row(i).maxCoeff(&best_b[i]);
  for (Eigen::Index j = 0; j < sim.cols(); ++j) sim.col(j).maxCoeff(&best_a[j]);
  for (Eigen::Index i = 0; i < sim.rows(); ++i) {
    const int j = best_b[i];
    if (best_a[j] != i || sim(i, j) < min_similarity) continue;
    out.pairs.emplace_back(static_cast<int>(i), j);
    out.similarity.push_back(sim(i, j));
  }
  return out;
}

DenseMatchResult CoarseToFineMatch(const LocalFeatures& query_coarse,
                                   const LocalFeatures& query_fine,
                                   const LocalFeatures& database_coarse,
                                   const LocalFeatures& database_fine,
                                   const DenseMatchOptions& options) {
  DenseMatchResult result;
  const MutualMatches coarse =
      MutualNearestNeighbours(query_coarse.descriptors, database_coarse.descriptors,
                              static_cast<float>(options.min_coarse_similarity));
  result.coarse_matches = static_cast<int>(coarse.pairs.size());
  if (coarse.pairs.empty() || query_fine.size() == 0 || database_fine.size() == 0) return result;
  const double r = options.FineRadius();
  const SpatialIndex query_index(query_fine.keypoints, std::max(1.0, r));
  const SpatialIndex db_index(database_fine.keypoints, std::max(1.0, r));
  // Best partner per fine cell, on both sides (one-to-one by similarity).
  std::map<int, std::pair<int, float>> by_query;
  for (const auto& [query_cell, db_cell] : coarse.pairs) {
    const std::vector<int> qs = query_index.Window(query_coarse.keypoints(query_cell, 0),
                                                   query_coarse.keypoints(query_cell, 1), r);
    const std::vector<int> ds = db_index.Window(database_coarse.keypoints(db_cell, 0),
                                                database_coarse.keypoints(db_cell, 1), r);
    if (qs.empty() || ds.empty()) continue;
    const MutualMatches fine = MutualNearestNeighbours(Columns(query_fine.descriptors, qs),
                                                       Columns(database_fine.descriptors, ds));
    for (size_t k = 0; k < fine.pairs.size(); ++k) {
      const int q = qs[fine.pairs[k].first], d = ds[fine.pairs[k].second];
      auto it = by_query.find(q);
      if (it == by_query.end() || fine.similarity[k] > it->second.second)
        by_query[q] = {d, fine.similarity[k]};
    }
  }
  std::map<int, std::pair<int, float>> by_db;  // database cell -> best query cell
  for (const auto& [q, match] : by_query) {
    auto it = by_db.find(match.first);
    if (it == by_db.end() || match.second > it->second.second)
      by_db[match.first] = {q, match.second};
  }
  for (const auto& [d, match] : by_db) {
    result.fine.emplace_back(match.first, d);
    result.similarity.push_back(match.second);
  }
  // Query order, for reproducible downstream sampling.
  std::vector<size_t> order(result.fine.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(),
            [&](size_t a, size_t b) { return result.fine[a] < result.fine[b]; });
  DenseMatchResult sorted;
  sorted.coarse_matches = result.coarse_matches;
  for (size_t i : order) {
    sorted.fine.push_back(result.fine[i]);
    sorted.similarity.push_back(result.similarity[i]);
  }
  return sorted;
}

}  // namespace vloc
