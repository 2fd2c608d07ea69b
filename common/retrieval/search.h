#pragma once
// Exact nearest-neighbour search over global descriptors by inner product (cosine similarity
// of L2-normalized vectors), in blocks of queries so each block is one matrix product, with an
// optional per-query filter (e.g. the GPS prior of thesis Sec. 3.5.2).
//
// The database can be held compactly (thesis Sec. 3.5.2: 4096-d float VLAD for San
// Francisco's 10^6 images is 17.4 GB): DescriptorStore keeps rows as float32, float16 (half
// the memory) or int8 with one float scale per row (a quarter), and the search decodes one
// block of rows at a time, so memory stays at the compact size.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/retrieval/kmeans.h"

namespace vloc {

struct Neighbour {
  int index = -1;      // row of the database matrix
  float score = 0.0f;  // inner product
};

// Shortlist order: decreasing score, ties by increasing index.
inline bool BetterNeighbour(const Neighbour& a, const Neighbour& b) {
  return a.score > b.score || (a.score == b.score && a.index < b.index);
}

enum class Precision { kFloat32, kFloat16, kInt8 };
Precision ParsePrecision(const std::string& name);  // float32 | float16 | int8; UsageError
std::string PrecisionName(Precision precision);

class DescriptorStore {
 public:
  DescriptorStore(int dims, Precision precision);
  // Room for `rows` rows in all (a store filled row by row otherwise peaks at up to twice its
  // size while its buffer grows).
  void Reserve(int64_t rows);
  void Append(const Eigen::Ref<const Eigen::VectorXf>& row);
  // Rows [first, first + count) decoded to float.
  void Decode(int64_t first, int64_t count, RowMatrixXf* out) const;
  int64_t rows() const { return rows_; }
  int dims() const { return dims_; }
  Precision precision() const { return precision_; }
  int64_t MemoryBytes() const;

 private:
  int dims_;
  Precision precision_;
  int64_t rows_ = 0;
  std::vector<float> f32_;
  std::vector<Eigen::half> f16_;
  std::vector<int8_t> i8_;
  std::vector<float> scales_;  // int8: per-row scale
};

// database: N x D (one descriptor per row); queries: M x D. Returns, per query, up to k
// neighbours by decreasing score (ties by increasing index). `allowed(q, i)` (optional)
// excludes database rows for query q.
std::vector<std::vector<Neighbour>> SearchTopK(
    const RowMatrixXf& database, const RowMatrixXf& queries, int k,
    const std::function<bool(int, int)>& allowed = nullptr);

// The same over a compact store: rows are decoded in blocks of `block_rows`.
std::vector<std::vector<Neighbour>> SearchTopK(
    const DescriptorStore& database, const RowMatrixXf& queries, int k,
    const std::function<bool(int, int)>& allowed = nullptr, int64_t block_rows = 16384);

}  // namespace vloc
