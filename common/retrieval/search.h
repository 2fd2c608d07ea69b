#pragma once
// Exact nearest-neighbour search over global descriptors by inner product (cosine similarity
// of L2-normalized vectors), in blocks of queries so each block is one matrix product, with an
// optional per-query filter (e.g. the GPS prior of thesis Sec. 3.5.2).

#include <functional>
#include <vector>

#include "common/retrieval/kmeans.h"

namespace vloc {

struct Neighbour {
  int index = -1;      // row of the database matrix
  float score = 0.0f;  // inner product
};

// database: N x D (one descriptor per row); queries: M x D. Returns, per query, up to k
// neighbours by decreasing score (ties by increasing index). `allowed(q, i)` (optional)
// excludes database rows for query q.
std::vector<std::vector<Neighbour>> SearchTopK(
    const RowMatrixXf& database, const RowMatrixXf& queries, int k,
    const std::function<bool(int, int)>& allowed = nullptr);

}  // namespace vloc
