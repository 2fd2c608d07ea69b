#include "common/retrieval/faiss_index.h"

#include <faiss/AutoTune.h>
#include <faiss/IVFlib.h>
#include <faiss/Index.h>
#include <faiss/IndexIVF.h>
#include <faiss/IndexPreTransform.h>
#include <faiss/impl/FaissException.h>
#include <faiss/impl/io.h>
#include <faiss/index_factory.h>
#include <faiss/index_io.h>

#include "common/util/atomic_file.h"
#include "common/util/error.h"

namespace vloc {
namespace {

void SetNprobe(faiss::Index* index, int nprobe) {
  if (auto* ivf = faiss::ivflib::try_extract_index_ivf(index)) ivf->nprobe = nprobe;
}

}  // namespace

FaissIndex::FaissIndex(const RowMatrixXf& training, const RowMatrixXf& database,
                       const FaissOptions& options) {
  try {
    index_.reset(faiss::index_factory(static_cast<int>(training.cols()), options.factory.c_str(),
                                      faiss::METRIC_INNER_PRODUCT));
    if (auto* ivf = faiss::ivflib::try_extract_index_ivf(index_.get()))
      ivf->cp.seed = static_cast<int>(options.seed);
    index_->train(training.rows(), training.data());
    SetNprobe(index_.get(), options.nprobe);
    if (database.rows() > 0) index_->add(database.rows(), database.data());
  } catch (const faiss::FaissException& e) {
    throw Error(std::string("FAISS index '") + options.factory + "': " + e.what());
  }
}

FaissIndex::FaissIndex(const std::filesystem::path& path, int nprobe) {
  try {
    index_.reset(faiss::read_index(path.string().c_str()));
  } catch (const faiss::FaissException& e) {
    throw FormatError(path.string(), std::string("not a readable FAISS index (") + e.what() + ")");
  }
  SetNprobe(index_.get(), nprobe);
}

FaissIndex::~FaissIndex() = default;
FaissIndex::FaissIndex(FaissIndex&&) noexcept = default;

void FaissIndex::Add(const RowMatrixXf& rows) { index_->add(rows.rows(), rows.data()); }

std::vector<std::vector<Neighbour>> FaissIndex::Search(const RowMatrixXf& queries, int k) const {
  const int64_t n = queries.rows();
  std::vector<float> scores(static_cast<size_t>(n) * k);
  std::vector<faiss::Index::idx_t> ids(static_cast<size_t>(n) * k);
  if (n > 0) index_->search(n, queries.data(), k, scores.data(), ids.data());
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

int64_t FaissIndex::size() const { return index_->ntotal; }
int FaissIndex::dims() const { return index_->d; }

int64_t FaissIndex::MemoryBytes() const {
  faiss::VectorIOWriter writer;
  faiss::write_index(index_.get(), &writer);
  return static_cast<int64_t>(writer.data.size());
}

}  // namespace vloc
