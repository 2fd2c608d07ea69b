#pragma once
// Approximate search for large databases with FAISS (Johnson, Douze, Jegou, "Billion-scale
// similarity search with GPUs", 2017; Jegou et al., "Product quantization for nearest neighbor
// search", PAMI 2011): an index described by a FAISS factory string, by default
// "PCA256,IVF1024,PQ64" — PCA to 256 dims, an inverted file over 1024 coarse cells, and 64-byte
// product-quantized codes (64 MB per million images) — searched by inner product with
// `nprobe` cells visited per query. Index files are FAISS's own format.

#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "common/retrieval/search.h"

namespace faiss {
struct Index;
}

namespace vloc {

struct FaissOptions {
  std::string factory = "PCA256,IVF1024,PQ64";
  int nprobe = 32;
  // Search-time settings in FAISS's ParameterSpace syntax, applied after `nprobe`:
  // "efSearch=128" (HNSW), "k_factor_rf=8" (a Refine stage re-scores k_factor_rf * k candidates),
  // "quantizer_efSearch=64" (an HNSW coarse quantizer), "nprobe=...". Empty: none.
  std::string params;
  uint64_t seed = 1;
};

class FaissIndex {
 public:
  // Trains on `training` (rows) and adds `database` (rows).
  FaissIndex(const RowMatrixXf& training, const RowMatrixXf& database, const FaissOptions& options);
  explicit FaissIndex(const std::filesystem::path& path, int nprobe,
                      const std::string& params = "");
  ~FaissIndex();
  FaissIndex(FaissIndex&&) noexcept;

  // Appends rows (after training).
  void Add(const RowMatrixXf& rows);
  // `allowed(q, i)` (optional) restricts query q to database rows i for which it is true (the
  // GPS prior): FAISS skips the others while it scans the inverted lists (an IDSelector), so
  // the shortlist is the top k among the allowed rows, not a filtered top k.
  std::vector<std::vector<Neighbour>> Search(
      const RowMatrixXf& queries, int k,
      const std::function<bool(int, int)>& allowed = nullptr) const;
  void Write(const std::filesystem::path& path) const;
  // Inverted-file cells visited per query (no effect on non-IVF indexes).
  void SetNprobe(int nprobe);
  // FaissOptions::params syntax; an unknown name or one the index has no use for is an Error.
  void SetParameters(const std::string& params);
  int64_t size() const;
  int dims() const;
  // Bytes the index holds in memory (codes, ids, coarse centroids, transforms), from a
  // serialization.
  int64_t MemoryBytes() const;

 private:
  std::unique_ptr<faiss::Index> index_;
};

}  // namespace vloc
