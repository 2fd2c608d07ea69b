#include "common/retrieval/search.h"

#include <algorithm>
#include <cmath>

#include "common/util/error.h"

namespace vloc {
namespace {

void CheckDims(Eigen::Index database, const RowMatrixXf& queries) {
  if (queries.rows() > 0 && database != queries.cols()) {
    throw Error("search: database descriptors have " + std::to_string(database) +
                " dimensions, queries " + std::to_string(queries.cols()));
  }
}

// Scores of query rows [q0, q0 + n) against database rows [first, first + block.rows())
// merged into `results` (kept sorted, at most k).
void ScoreBlock(const RowMatrixXf& block, int64_t first, const RowMatrixXf& queries, int k,
                const std::function<bool(int, int)>& allowed,
                std::vector<std::vector<Neighbour>>* results) {
  constexpr Eigen::Index kQueryBlock = 64;
  for (Eigen::Index start = 0; start < queries.rows(); start += kQueryBlock) {
    const Eigen::Index n = std::min(kQueryBlock, queries.rows() - start);
    const Eigen::MatrixXf scores = queries.middleRows(start, n) * block.transpose();  // n x B
    for (Eigen::Index j = 0; j < n; ++j) {
      const int q = static_cast<int>(start + j);
      std::vector<Neighbour>& list = (*results)[q];
      std::vector<Neighbour> candidates = std::move(list);
      candidates.reserve(candidates.size() + block.rows());
      for (Eigen::Index i = 0; i < block.rows(); ++i) {
        const int index = static_cast<int>(first + i);
        if (allowed && !allowed(q, index)) continue;
        candidates.push_back({index, scores(j, i)});
      }
      const size_t keep = std::min<size_t>(k, candidates.size());
      std::partial_sort(candidates.begin(), candidates.begin() + keep, candidates.end(),
                        BetterNeighbour);
      candidates.resize(keep);
      list = std::move(candidates);
    }
  }
}

}  // namespace

Precision ParsePrecision(const std::string& name) {
  if (name == "float32") return Precision::kFloat32;
  if (name == "float16") return Precision::kFloat16;
  if (name == "int8") return Precision::kInt8;
  throw UsageError("precision must be float32, float16 or int8, got '" + name + "'");
}

std::string PrecisionName(Precision precision) {
  switch (precision) {
    case Precision::kFloat32:
      return "float32";
    case Precision::kFloat16:
      return "float16";
    case Precision::kInt8:
      return "int8";
  }
  return "?";
}

DescriptorStore::DescriptorStore(int dims, Precision precision)
    : dims_(dims), precision_(precision) {}

void DescriptorStore::Reserve(int64_t rows) {
  const auto values = static_cast<size_t>(rows) * dims_;
  switch (precision_) {
    case Precision::kFloat32:
      f32_.reserve(values);
      break;
    case Precision::kFloat16:
      f16_.reserve(values);
      break;
    case Precision::kInt8:
      i8_.reserve(values);
      scales_.reserve(static_cast<size_t>(rows));
      break;
  }
}

void DescriptorStore::Append(const Eigen::Ref<const Eigen::VectorXf>& row) {
  if (row.size() != dims_) {
    throw Error("descriptor store: row has " + std::to_string(row.size()) + " dimensions, not " +
                std::to_string(dims_));
  }
  switch (precision_) {
    case Precision::kFloat32:
      f32_.insert(f32_.end(), row.data(), row.data() + dims_);
      break;
    case Precision::kFloat16:
      for (int i = 0; i < dims_; ++i) f16_.push_back(Eigen::half(row[i]));
      break;
    case Precision::kInt8: {
      // Symmetric per-row quantization: x ~ scale * q, q in [-127, 127].
      const float max = row.cwiseAbs().maxCoeff();
      const float scale = max > 0 ? max / 127.0f : 1.0f;
      scales_.push_back(scale);
      for (int i = 0; i < dims_; ++i)
        i8_.push_back(static_cast<int8_t>(std::lround(row[i] / scale)));
      break;
    }
  }
  ++rows_;
}

void DescriptorStore::Decode(int64_t first, int64_t count, RowMatrixXf* out) const {
  out->resize(count, dims_);
  const size_t offset = static_cast<size_t>(first) * dims_;
  switch (precision_) {
    case Precision::kFloat32:
      std::copy_n(f32_.data() + offset, count * dims_, out->data());
      break;
    case Precision::kFloat16:
      for (int64_t i = 0; i < count * dims_; ++i)
        out->data()[i] = static_cast<float>(f16_[offset + i]);
      break;
    case Precision::kInt8:
      for (int64_t r = 0; r < count; ++r) {
        const float scale = scales_[first + r];
        const int8_t* src = i8_.data() + offset + r * dims_;
        float* dst = out->data() + r * dims_;
        for (int i = 0; i < dims_; ++i) dst[i] = scale * src[i];
      }
      break;
  }
}

int64_t DescriptorStore::MemoryBytes() const {
  return static_cast<int64_t>(f32_.size() * sizeof(float) + f16_.size() * sizeof(Eigen::half) +
                              i8_.size() + scales_.size() * sizeof(float));
}

std::vector<std::vector<Neighbour>> SearchTopK(const RowMatrixXf& database,
                                               const RowMatrixXf& queries, int k,
                                               const std::function<bool(int, int)>& allowed) {
  if (database.rows() > 0) CheckDims(database.cols(), queries);
  std::vector<std::vector<Neighbour>> results(queries.rows());
  ScoreBlock(database, 0, queries, k, allowed, &results);
  return results;
}

std::vector<std::vector<Neighbour>> SearchTopK(const DescriptorStore& database,
                                               const RowMatrixXf& queries, int k,
                                               const std::function<bool(int, int)>& allowed,
                                               int64_t block_rows) {
  if (database.rows() > 0) CheckDims(database.dims(), queries);
  std::vector<std::vector<Neighbour>> results(queries.rows());
  RowMatrixXf block;
  for (int64_t first = 0; first < database.rows(); first += block_rows) {
    database.Decode(first, std::min(block_rows, database.rows() - first), &block);
    ScoreBlock(block, first, queries, k, allowed, &results);
  }
  return results;
}

}  // namespace vloc
