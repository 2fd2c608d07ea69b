#include "common/retrieval/faiss_index.h"

#include <faiss/AutoTune.h>
#include <faiss/IVFlib.h>
#include <faiss/Index.h>
#include <faiss/IndexFlat.h>
#include <faiss/IndexIVF.h>
#include <faiss/IndexIVFFastScan.h>
#include <faiss/IndexPreTransform.h>
#include <faiss/impl/FaissException.h>
#include <faiss/impl/IDSelector.h>
#include <faiss/impl/io.h>
#include <faiss/index_factory.h>
#include <faiss/index_io.h>
#include <faiss/utils/distances.h>

#include <algorithm>

#include "common/util/atomic_file.h"
#include "common/util/error.h"

namespace vloc {
namespace {

void SetIvfNprobe(faiss::Index* index, int nprobe) {
  if (auto* ivf = faiss::ivflib::try_extract_index_ivf(index)) ivf->nprobe = nprobe;
}

// FAISS's exhaustive (Flat) search multiplies a batch of queries by blocks of database rows, by
// default 1024 rows: small matrix products. 16384 rows measured 2.5x faster at 10^6 x 192 dims
// and 300 queries (bench/retrieval/faiss_scale.sh, docs/SCALE.md); the block of distances is
// then up to 4096 queries x 16384 x 4 bytes = 268 MB. A process-wide FAISS setting; only raised.
constexpr int kBlasDatabaseRows = 16384;
void WidenBlasBlocks() {
  faiss::distance_compute_blas_database_bs =
      std::max(faiss::distance_compute_blas_database_bs, kBlasDatabaseRows);
}

}  // namespace

FaissIndex::FaissIndex(const RowMatrixXf& training, const RowMatrixXf& database,
                       const FaissOptions& options) {
  WidenBlasBlocks();
  try {
    index_.reset(faiss::index_factory(static_cast<int>(training.cols()), options.factory.c_str(),
                                      faiss::METRIC_INNER_PRODUCT));
  } catch (const faiss::FaissException& e) {
    throw Error(std::string("FAISS index '") + options.factory + "': " + e.what());
  }
  // Search settings are plain fields: set (and refused, if unusable) before the costly build.
  SetIvfNprobe(index_.get(), options.nprobe);
  SetParameters(options.params);
  try {
    if (auto* ivf = faiss::ivflib::try_extract_index_ivf(index_.get()))
      ivf->cp.seed = static_cast<int>(options.seed);
    index_->train(training.rows(), training.data());
    if (database.rows() > 0) index_->add(database.rows(), database.data());
  } catch (const faiss::FaissException& e) {
    throw Error(std::string("FAISS index '") + options.factory + "': " + e.what());
  }
}

FaissIndex::FaissIndex(const std::filesystem::path& path, int nprobe, const std::string& params) {
  WidenBlasBlocks();
  try {
    index_.reset(faiss::read_index(path.string().c_str()));
  } catch (const faiss::FaissException& e) {
    throw FormatError(path.string(), std::string("not a readable FAISS index (") + e.what() + ")");
  }
  SetIvfNprobe(index_.get(), nprobe);
  SetParameters(params);
}

FaissIndex::~FaissIndex() = default;
FaissIndex::FaissIndex(FaissIndex&&) noexcept = default;

void FaissIndex::Add(const RowMatrixXf& rows) {
  if (rows.rows() == 0) return;
  if (rows.cols() != dims()) {
    throw Error("FAISS index of " + std::to_string(dims()) + " dims: cannot add vectors of " +
                std::to_string(rows.cols()));
  }
  try {
    index_->add(rows.rows(), rows.data());
  } catch (const faiss::FaissException& e) {
    throw Error(std::string("FAISS add: ") + e.what());
  }
}

namespace {

// One query's filter as a FAISS IDSelector.
struct QuerySelector : faiss::IDSelector {
  const std::function<bool(int, int)>* allowed = nullptr;
  int query = 0;
  bool is_member(idx_t id) const override { return (*allowed)(query, static_cast<int>(id)); }
};

// Search parameters that carry `selector` down the index's chain: through a pre-transform
// (PCA, OPQ) to the inverted file, which is the only index type here that applies it while
// scanning; the flat index applies it too.
struct SelectorParams {
  faiss::SearchParametersIVF ivf;
  faiss::SearchParameters plain;
  faiss::SearchParametersPreTransform pre;
  const faiss::SearchParameters* Make(const faiss::Index* index, faiss::IDSelector* selector) {
    const faiss::Index* inner = index;
    const auto* transform = dynamic_cast<const faiss::IndexPreTransform*>(index);
    if (transform) inner = transform->index;
    const faiss::SearchParameters* leaf = nullptr;
    if (dynamic_cast<const faiss::IndexIVFFastScan*>(inner)) {
      // FAISS 1.7 rejects search parameters for fast-scan codes.
    } else if (const auto* inverted = dynamic_cast<const faiss::IndexIVF*>(inner)) {
      ivf.sel = selector;
      ivf.nprobe = inverted->nprobe;
      leaf = &ivf;
    } else if (dynamic_cast<const faiss::IndexFlat*>(inner)) {
      plain.sel = selector;
      leaf = &plain;
    }
    if (!leaf) {
      throw Error(
          "this FAISS index type cannot restrict its search (GPS prior): use an IVF index with "
          "SQ/PQ/Flat codes (no fast-scan, no Refine), a Flat index, or exact search");
    }
    if (!transform) return leaf;
    pre.index_params = const_cast<faiss::SearchParameters*>(leaf);
    pre.sel = selector;
    return &pre;
  }
};

}  // namespace

std::vector<std::vector<Neighbour>> FaissIndex::Search(
    const RowMatrixXf& queries, int k, const std::function<bool(int, int)>& allowed) const {
  const int64_t n = queries.rows();
  if (n > 0 && queries.cols() != dims()) {
    throw Error("FAISS index of " + std::to_string(dims()) + " dims: cannot search queries of " +
                std::to_string(queries.cols()));
  }
  std::vector<float> scores(static_cast<size_t>(n) * k);
  std::vector<faiss::Index::idx_t> ids(static_cast<size_t>(n) * k);
  try {
    if (n > 0 && !allowed) {
      index_->search(n, queries.data(), k, scores.data(), ids.data());
    } else if (n > 0) {
      // One query at a time, each with its own selector.
      QuerySelector selector;
      selector.allowed = &allowed;
      SelectorParams params;
      const faiss::SearchParameters* p = params.Make(index_.get(), &selector);
      for (int64_t q = 0; q < n; ++q) {
        selector.query = static_cast<int>(q);
        index_->search(1, queries.row(q).data(), k, scores.data() + q * k, ids.data() + q * k, p);
      }
    }
  } catch (const faiss::FaissException& e) {
    throw Error(std::string("FAISS search: ") + e.what());
  }
  std::vector<std::vector<Neighbour>> out(n);
  for (int64_t q = 0; q < n; ++q) {
    for (int r = 0; r < k; ++r) {
      const faiss::Index::idx_t id = ids[q * k + r];
      if (id >= 0) out[q].push_back({static_cast<int>(id), scores[q * k + r]});
    }
  }
  return out;
}

void FaissIndex::Write(const std::filesystem::path& path) const {
  AtomicFile file(path);
  faiss::write_index(index_.get(), file.temp_path().string().c_str());
  file.Commit();
}

void FaissIndex::SetNprobe(int nprobe) { SetIvfNprobe(index_.get(), nprobe); }

void FaissIndex::SetParameters(const std::string& params) {
  if (params.empty()) return;
  try {
    faiss::ParameterSpace().set_index_parameters(index_.get(), params.c_str());
  } catch (const faiss::FaissException& e) {
    throw Error("FAISS parameters '" + params + "': " + e.what());
  }
}

int64_t FaissIndex::size() const { return index_->ntotal; }
int FaissIndex::dims() const { return index_->d; }

int64_t FaissIndex::MemoryBytes() const {
  faiss::VectorIOWriter writer;
  faiss::write_index(index_.get(), &writer);
  return static_cast<int64_t>(writer.data.size());
}

}  // namespace vloc
