#pragma once
// The generated descriptors of the retrieval scale benchmarks (bench/retrieval/faiss_scale.cc,
// write_descriptors.cc; docs/SCALE.md): database row i is normalize(S z_i), z_i standard normal
// from its own seeded stream, S = diag(k^(-alpha/2)) a power-law spectrum; a query is another
// view of database place i, normalize(S (z_i + sigma n)).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "common/retrieval/search.h"
#include "common/util/parallel.h"
#include "common/util/random.h"

namespace vloc {

struct GeneratedDescriptors {
  static constexpr uint64_t kSeed = 20191213;
  int dims = 4096;
  double alpha = 1.0;
  double sigma = 0.6;
  std::vector<float> scale;
  void Init() {
    scale.resize(dims);
    for (int k = 0; k < dims; ++k) scale[k] = static_cast<float>(std::pow(k + 1.0, -alpha / 2));
  }
  // Rows [first, first + out.rows()) of the database.
  void Database(int64_t first, RowMatrixXf* out) const {
    const int threads = AvailableCores();
    ParallelFor(static_cast<int>(out->rows()), threads, [&](int r) {
      Random rng(DeriveSeed(kSeed, static_cast<uint64_t>(first + r)));
      for (int k = 0; k < dims; ++k) (*out)(r, k) = scale[k] * static_cast<float>(rng.Normal());
      out->row(r).normalize();
    });
  }
  void Query(int64_t place, uint64_t query_seed, float* out) const {
    Random rng(DeriveSeed(kSeed, static_cast<uint64_t>(place)));
    Random noise(DeriveSeed(kSeed ^ 0x9e3779b97f4a7c15ull, query_seed));
    double norm = 0;
    for (int k = 0; k < dims; ++k) {
      out[k] = scale[k] * static_cast<float>(rng.Normal() + sigma * noise.Normal());
      norm += static_cast<double>(out[k]) * out[k];
    }
    for (int k = 0; k < dims; ++k) out[k] = static_cast<float>(out[k] / std::sqrt(norm));
  }
  // queries->rows() queries, each a view of a random place among n database rows (planted).
  void Queries(int64_t n, RowMatrixXf* queries, std::vector<int>* planted) const {
    Random pick(kSeed + 1);
    queries->resize(queries->rows(), dims);
    planted->resize(queries->rows());
    for (int q = 0; q < queries->rows(); ++q) {
      (*planted)[q] = static_cast<int>(pick.Next() % static_cast<uint64_t>(n));
      Query((*planted)[q], static_cast<uint64_t>(q), queries->row(q).data());
    }
  }
};

}  // namespace vloc
