#include "common/retrieval/search.h"

#include <algorithm>

#include "common/util/error.h"

namespace vloc {

std::vector<std::vector<Neighbour>> SearchTopK(const RowMatrixXf& database,
                                               const RowMatrixXf& queries, int k,
                                               const std::function<bool(int, int)>& allowed) {
  if (database.rows() > 0 && queries.rows() > 0 && database.cols() != queries.cols()) {
    throw Error("search: database descriptors have " + std::to_string(database.cols()) +
                " dimensions, queries " + std::to_string(queries.cols()));
  }
  std::vector<std::vector<Neighbour>> results(queries.rows());
  constexpr Eigen::Index kBlock = 64;
  for (Eigen::Index start = 0; start < queries.rows(); start += kBlock) {
    const Eigen::Index n = std::min(kBlock, queries.rows() - start);
    const Eigen::MatrixXf scores = queries.middleRows(start, n) * database.transpose();  // n x N
    for (Eigen::Index j = 0; j < n; ++j) {
      const int q = static_cast<int>(start + j);
      std::vector<Neighbour> candidates;
      candidates.reserve(database.rows());
      for (Eigen::Index i = 0; i < database.rows(); ++i) {
        if (allowed && !allowed(q, static_cast<int>(i))) continue;
        candidates.push_back({static_cast<int>(i), scores(j, i)});
      }
      const size_t keep = std::min<size_t>(k, candidates.size());
      std::partial_sort(candidates.begin(), candidates.begin() + keep, candidates.end(),
                        [](const Neighbour& a, const Neighbour& b) {
                          return a.score > b.score || (a.score == b.score && a.index < b.index);
                        });
      candidates.resize(keep);
      results[q] = std::move(candidates);
    }
  }
  return results;
}

}  // namespace vloc
