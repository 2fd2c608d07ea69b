// flann/flann.hpp must come before any OpenCV flann header (OpenCV defines a macro that breaks
// libflann's headers); this file includes no OpenCV at all.
#include <flann/flann.hpp>

#include "common/matching/knn.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <mutex>

#include <nlohmann/json.hpp>

#include "common/util/atomic_file.h"
#include "common/util/checksum.h"
#include "common/util/error.h"

namespace vloc {

void BruteForceKnn(const DescriptorRows& reference, const DescriptorRows& queries, int k,
                   std::vector<int>* idx, std::vector<float>* dist) {
  const Eigen::Index n = queries.rows();
  idx->assign(k * n, -1);
  dist->assign(k * n, std::numeric_limits<float>::infinity());
  if (reference.rows() == 0 || n == 0) return;
  const Eigen::VectorXf ref_sq = reference.rowwise().squaredNorm();
  const Eigen::VectorXf q_sq = queries.rowwise().squaredNorm();
  // Blocks of queries keep the distance table small.
  constexpr Eigen::Index kBlock = 512;
  for (Eigen::Index b = 0; b < n; b += kBlock) {
    const Eigen::Index m = std::min(kBlock, n - b);
    const Eigen::MatrixXf dots = queries.middleRows(b, m) * reference.transpose();
    for (Eigen::Index i = 0; i < m; ++i) {
      int* best_i = idx->data() + k * (b + i);
      float* best_d = dist->data() + k * (b + i);
      for (Eigen::Index j = 0; j < reference.rows(); ++j) {
        const float d = std::max(0.0f, q_sq(b + i) + ref_sq(j) - 2 * dots(i, j));
        if (!(d < best_d[k - 1])) continue;
        int at = k - 1;  // insertion, keeping earlier indices first among equal distances
        while (at > 0 && d < best_d[at - 1]) {
          best_d[at] = best_d[at - 1], best_i[at] = best_i[at - 1];
          --at;
        }
        best_d[at] = d, best_i[at] = static_cast<int>(j);
      }
    }
  }
}

struct KnnIndex::Impl {
  std::unique_ptr<flann::NNIndex<flann::L2<float>>> flann;
};

namespace {

using FlannIndex = flann::NNIndex<flann::L2<float>>;

constexpr char kKnnIndexMagic[8] = {'V', 'L', 'O', 'C', 'K', 'N', 'N', '\n'};
constexpr char kKnnIndexFormat[] = "vloc.knn_index";
constexpr int kKnnIndexVersion = 1;

flann::Matrix<float> FlannView(const DescriptorRows& reference) {
  return flann::Matrix<float>(const_cast<float*>(reference.data()), reference.rows(),
                              reference.cols());
}

// An index of the kind `params` asks for over `reference`, not yet built.
std::unique_ptr<FlannIndex> MakeFlannIndex(const DescriptorRows& reference,
                                           const KnnIndex::Params& params) {
  if (params.kdtree)
    return std::make_unique<flann::KDTreeIndex<flann::L2<float>>>(
        FlannView(reference), flann::KDTreeIndexParams(params.trees));
  return std::make_unique<flann::KMeansIndex<flann::L2<float>>>(
      FlannView(reference),
      flann::KMeansIndexParams(params.branching, 11, flann::FLANN_CENTERS_KMEANSPP));
}

// What a saved index must agree on with the data and parameters it is loaded for.
nlohmann::json KnnIndexHeader(const DescriptorRows& reference, const KnnIndex::Params& params) {
  return {
      {"format", kKnnIndexFormat},
      {"version", kKnnIndexVersion},
      {"rows", reference.rows()},
      {"cols", reference.cols()},
      {"reference_checksum", MemoryChecksum(reference.data(), sizeof(float) * reference.size())},
      {"index", params.kdtree ? "kdtree" : "kmeans"},
      {"trees", params.kdtree ? params.trees : 0},
      {"branching", params.kdtree ? 0 : params.branching}};
}

}  // namespace

KnnIndex::KnnIndex(const DescriptorRows& reference, const Params& params)
    : reference_(reference), params_(params), impl_(std::make_unique<Impl>()) {
  // The k-means tree draws its centres from std::rand(): seeded here, the index depends on
  // its data alone, not on what the process did before (shards). std::rand() is one
  // process-wide sequence: seed and build under a lock, so that indices built on several
  // threads still get the same trees.
  static std::mutex rand_mutex;
  std::lock_guard<std::mutex> lock(rand_mutex);
  flann::seed_random(1);
  impl_->flann = MakeFlannIndex(reference, params);
  impl_->flann->buildIndex();
}

KnnIndex::KnnIndex(const DescriptorRows& reference, const Params& params,
                   std::unique_ptr<Impl> impl)
    : reference_(reference), params_(params), impl_(std::move(impl)) {}

void KnnIndex::Save(const fs::path& path) const {
  // FLANN serializes to a FILE*; its stream goes to a temporary of its own first, so that the
  // header can carry its checksum.
  AtomicFile trees(path.string() + ".trees");
  {
    FILE* f = std::fopen(trees.temp_path().c_str(), "wb");
    if (!f) throw Error(path.string() + ": cannot write the index (" + std::strerror(errno) + ")");
    try {
      impl_->flann->saveIndex(f);
    } catch (const std::exception& e) {
      std::fclose(f);
      throw Error(path.string() + ": FLANN could not save the index: " + e.what());
    }
    const bool failed = std::ferror(f) != 0;
    if (std::fclose(f) != 0 || failed)
      throw Error(path.string() + ": writing the index failed (disk full?)");
  }
  nlohmann::json header = KnnIndexHeader(reference_, params_);
  header["trees_bytes"] = fs::file_size(trees.temp_path());
  header["trees_checksum"] = FileChecksum(trees.temp_path());
  const std::string text = header.dump();
  AtomicFile out(path);
  {
    std::ofstream o(out.temp_path(), std::ios::binary);
    const uint64_t length = text.size();
    o.write(kKnnIndexMagic, sizeof(kKnnIndexMagic));
    o.write(reinterpret_cast<const char*>(&length), sizeof(length));
    o.write(text.data(), static_cast<std::streamsize>(text.size()));
    std::ifstream in(trees.temp_path(), std::ios::binary);
    o << in.rdbuf();
    o.flush();
    if (!o || !in) throw Error(path.string() + ": writing the index failed (disk full?)");
  }
  out.Commit();  // the trees' temporary is removed with `trees`, never committed
}

std::unique_ptr<KnnIndex> KnnIndex::Load(const DescriptorRows& reference, const Params& params,
                                         const fs::path& path, std::string* why) {
  // A header of the wrong shape (a value of another type) or a file that cannot be read is a
  // reason to rebuild, like any other misfit.
  try {
    return LoadChecked(reference, params, path, why);
  } catch (const nlohmann::json::exception& e) {
    *why = path.string() + ": damaged header (" + e.what() + ")";
  } catch (const Error& e) {
    *why = e.what();
  }
  return nullptr;
}

std::unique_ptr<KnnIndex> KnnIndex::LoadChecked(const DescriptorRows& reference,
                                                const Params& params, const fs::path& path,
                                                std::string* why) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    *why = "no index at " + path.string();
    return nullptr;
  }
  nlohmann::json header;
  uint64_t trees_offset = 0;
  {
    std::ifstream in(path, std::ios::binary);
    char magic[sizeof(kKnnIndexMagic)] = {};
    uint64_t length = 0;
    in.read(magic, sizeof(magic));
    in.read(reinterpret_cast<char*>(&length), sizeof(length));
    if (!in || std::memcmp(magic, kKnnIndexMagic, sizeof(magic)) != 0 || length > (1u << 20)) {
      *why = path.string() + " is not a vloc index";
      return nullptr;
    }
    std::string text(length, '\0');
    in.read(text.data(), static_cast<std::streamsize>(length));
    header = nlohmann::json::parse(text, nullptr, false);
    if (!in || header.is_discarded() || !header.is_object()) {
      *why = path.string() + ": damaged header";
      return nullptr;
    }
    trees_offset = sizeof(kKnnIndexMagic) + sizeof(length) + length;
  }
  if (header.value("format", "") != kKnnIndexFormat ||
      header.value("version", 0) != kKnnIndexVersion) {
    *why = path.string() + ": format " + header.value("format", std::string("?")) + " version " +
           std::to_string(header.value("version", 0)) + ", expected " + kKnnIndexFormat +
           " version " + std::to_string(kKnnIndexVersion);
    return nullptr;
  }
  const nlohmann::json expected = KnnIndexHeader(reference, params);
  for (const auto& [key, value] : expected.items()) {
    if (!header.contains(key) || header[key] != value) {
      *why = path.string() + " was built " +
             (key == "reference_checksum" || key == "rows" || key == "cols"
                  ? std::string("over other data")
                  : "with other parameters") +
             " (" + key + ": " + (header.contains(key) ? header[key].dump() : "none") +
             ", expected " + value.dump() + ")";
      return nullptr;
    }
  }
  const uint64_t bytes = fs::file_size(path, ec);
  if (ec || bytes < trees_offset ||
      bytes - trees_offset != header.value("trees_bytes", uint64_t{0}) ||
      FileChecksumFrom(path, trees_offset) != header.value("trees_checksum", "")) {
    *why = path.string() + ": the trees are damaged (size or checksum differ)";
    return nullptr;
  }
  auto impl = std::make_unique<Impl>();
  impl->flann = MakeFlannIndex(reference, params);
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) {
    *why = path.string() + ": cannot open (" + std::strerror(errno) + ")";
    return nullptr;
  }
  try {
    if (std::fseek(f, static_cast<long>(trees_offset), SEEK_SET) != 0)
      throw Error("cannot seek to the trees");
    impl->flann->loadIndex(f);
  } catch (const std::exception& e) {
    std::fclose(f);
    *why = path.string() + ": FLANN could not load the index: " + e.what();
    return nullptr;
  }
  std::fclose(f);
  if (impl->flann->size() != static_cast<size_t>(reference.rows()) ||
      impl->flann->veclen() != static_cast<size_t>(reference.cols())) {
    *why = path.string() + ": the loaded index has " + std::to_string(impl->flann->size()) +
           " rows of " + std::to_string(impl->flann->veclen());
    return nullptr;
  }
  return std::unique_ptr<KnnIndex>(new KnnIndex(reference, params, std::move(impl)));
}

KnnIndex::~KnnIndex() = default;

void KnnIndex::Search(const DescriptorRows& queries, int k, int checks, std::vector<int>* idx,
                      std::vector<float>* dist) const {
  const size_t n = static_cast<size_t>(queries.rows());
  idx->assign(k * n, -1);
  dist->assign(k * n, std::numeric_limits<float>::infinity());
  if (n == 0) return;
  flann::Matrix<float> q(const_cast<float*>(queries.data()), n, queries.cols());
  flann::Matrix<int> i(idx->data(), n, k);
  flann::Matrix<float> d(dist->data(), n, k);
  flann::SearchParams search(checks);
  search.cores = 1;  // parallelism is over image pairs, outside
  impl_->flann->knnSearch(q, i, d, k, search);
}

}  // namespace vloc
