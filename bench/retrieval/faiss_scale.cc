// Approximate retrieval at city scale (issue: extract/train/retrieve — "an index of 10^6 images
// under 1 GB with recall@100 at least 99% of exact"), on generated descriptors: the synthetic
// cities hold ~10^3-10^4 images, so the database here is N generated unit vectors of D dims.
//
// Generative model (say so when quoting numbers): database row i is normalize(S z_i), z_i a
// standard normal vector drawn from its own seeded stream, S = diag(k^(-alpha/2)) a power-law
// spectrum (alpha = 1: variance of dimension k proportional to 1/k, the shape of an unwhitened
// VLAD spectrum); a query is a different view of a database place: normalize(S (z_i + sigma n)),
// n standard normal. sigma sets how hard retrieval is (default 0.6: the query's similarity to
// its place is ~0.85; at 5*10^4 x 1024 exact search finds every planted place first and an
// IVF256 index probing 32 cells misses 7.5% of them).
//
// The database is never held whole (10^6 x 4096 floats would be 16 GB): it is generated in
// chunks, each chunk added to every FAISS index and scanned by the exact blocked search, whose
// top-100 lists are merged. Prints, per index: planted-place recall@1/10/100 beside exact, the
// ratio of recall@100 to exact's, the FAISS-style 1-recall@100 (exact's first neighbour within
// the approximate top 100), index memory, train/add seconds and ms per query.
//
//   SIGMA=0.6 ALPHA=1 bench_faiss_scale [N=1000000] [D=4096] [M=300] [FACTORY[@SETTING,...] ...]
//
// A SETTING is an nprobe ("1024"), or FAISS parameters joined by '+' ("nprobe=1024+
// quantizer_efSearch=1024", "efSearch=128", "k_factor_rf=4"), or "blas_bs=N": the database rows
// per matrix product of FAISS's exhaustive search (vloc raises FAISS's 1024 to 16384). Each
// index is searched at every listed setting: all M queries in one batch (ms/query, the way
// vloc-retrieve searches) and the first 20 one at a time (ms/1 query, the latency).
// Defaults: the table of docs/SCALE.md. Measured there (2 cores, OpenBLAS, 10^6 x 4096): the
// losses of the IVF indexes are coarse-quantizer misses (R@1 = R@100: re-ranking or finer codes
// cannot bring the place back), IVF4096,SQ8 needs a quarter of the lists (nprobe 1024: 99.0%,
// 40 ms); brute force in a 192-d PCA space, one matrix product per block of database rows,
// keeps 99.7% of exact's recall@100 in 838 MB at 4.3 ms per query in a batch of 300 (84 ms
// alone). FAISS's training and adding run on BLAS: Debian's default ATLAS is single-threaded;
// bench/retrieval/faiss_scale.sh runs this with OpenBLAS when installed.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <faiss/utils/distances.h>

#include "bench/retrieval/generated_descriptors.h"
#include "common/retrieval/faiss_index.h"
#include "common/retrieval/search.h"
#include "common/util/parallel.h"
#include "common/util/error.h"
#include "common/util/random.h"
#include "common/util/resources.h"

using namespace vloc;

namespace {

constexpr int kTop = 100;

double Since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

// Merges `chunk` (indices local to the chunk, offset by `first`) into the running top lists.
void Merge(const std::vector<std::vector<Neighbour>>& chunk, int64_t first,
           std::vector<std::vector<Neighbour>>* top) {
  for (size_t q = 0; q < chunk.size(); ++q) {
    auto& list = (*top)[q];
    for (Neighbour n : chunk[q]) {
      n.index += static_cast<int>(first);
      list.push_back(n);
    }
    std::sort(list.begin(), list.end(), BetterNeighbour);
    if (list.size() > kTop) list.resize(kTop);
  }
}

double RecallAt(const std::vector<std::vector<Neighbour>>& lists, const std::vector<int>& truth,
                size_t n) {
  int hits = 0;
  for (size_t q = 0; q < lists.size(); ++q) {
    for (size_t r = 0; r < std::min(n, lists[q].size()); ++r) {
      if (lists[q][r].index == truth[q]) {
        ++hits;
        break;
      }
    }
  }
  return 100.0 * hits / static_cast<double>(lists.size());
}

// A setting of the command line: FAISS parameters, and "blas_bs=N", the database rows per BLAS
// product of FAISS's exhaustive search (a process-wide FAISS global).
void ApplySetting(const std::string& setting, FaissIndex* index) {
  std::string faiss_part;
  for (size_t b = 0, e; b <= setting.size(); b = e + 1) {
    e = std::min(setting.find(',', b), setting.size());
    const std::string item = setting.substr(b, e - b);
    if (item.rfind("blas_bs=", 0) == 0) {
      faiss::distance_compute_blas_database_bs = std::atoi(item.c_str() + 8);
    } else if (!item.empty()) {
      faiss_part += (faiss_part.empty() ? "" : ",") + item;
    }
  }
  index->SetParameters(faiss_part);
}

}  // namespace

int main(int argc, char** argv) {
  const int64_t n = argc > 1 ? std::atoll(argv[1]) : 1000000;
  GeneratedDescriptors model;
  model.dims = argc > 2 ? std::atoi(argv[2]) : 4096;
  const int m = argc > 3 ? std::atoi(argv[3]) : 300;
  if (const char* s = std::getenv("SIGMA")) model.sigma = std::atof(s);
  if (const char* s = std::getenv("ALPHA")) model.alpha = std::atof(s);
  model.Init();
  // FACTORY[@SETTING,SETTING...]: a SETTING is an nprobe ("256") or FAISS parameters joined
  // by '+' ("nprobe=512+k_factor_rf=8", "efSearch=128").
  std::vector<std::pair<std::string, std::vector<std::string>>> specs;
  for (int a = 4; a < argc; ++a) {
    std::string spec = argv[a];
    std::vector<std::string> settings;
    if (auto at = spec.find('@'); at != std::string::npos) {
      std::string rest = spec.substr(at + 1) + ",";
      for (size_t b = 0, e; (e = rest.find(',', b)) != std::string::npos; b = e + 1) {
        std::string item = rest.substr(b, e - b);
        if (item.empty()) continue;
        if (item.find('=') == std::string::npos) item = "nprobe=" + item;
        std::replace(item.begin(), item.end(), '+', ',');
        settings.push_back(item);
      }
      spec.resize(at);
    }
    if (settings.empty()) settings = {""};
    specs.emplace_back(spec, settings);
  }
  if (specs.empty()) {
    specs = {{"PCA256,IVF4096,SQ8", {"nprobe=256", "nprobe=1024"}},
             {"PCA256,IVF16384_HNSW32,SQ8",
              {"nprobe=1024,quantizer_efSearch=1024", "nprobe=4096,quantizer_efSearch=4096"}},
             {"PCA192,Flat", {"blas_bs=1024", "blas_bs=16384"}},
             {"PCA128,Flat", {"blas_bs=16384"}}};
  }
  std::printf(
      "FAISS at scale: %lld generated %d-d descriptors (power-law spectrum, alpha %.1f), "
      "%d queries (sigma %.2f), %d threads\n",
      static_cast<long long>(n), model.dims, model.alpha, m, model.sigma, AvailableCores());

  // Queries: views of random database places.
  RowMatrixXf queries(m, model.dims);
  std::vector<int> planted;
  model.Queries(n, &queries, &planted);

  // Train every index on the first TRAIN_N rows (default 10^5).
  int64_t train_n = std::min<int64_t>(n, 100000);
  if (const char* s = std::getenv("TRAIN_N")) train_n = std::min<int64_t>(n, std::atoll(s));
  auto t = std::chrono::steady_clock::now();
  RowMatrixXf training(train_n, model.dims);
  model.Database(0, &training);
  std::printf("generated %lld training rows in %.1f s\n", static_cast<long long>(train_n),
              Since(t));
  std::fflush(stdout);
  std::vector<FaissIndex> indexes;
  std::vector<double> train_s, add_s(specs.size(), 0.0), search_ms;
  for (const auto& [factory, nprobes] : specs) {
    t = std::chrono::steady_clock::now();
    FaissOptions options;
    options.factory = factory;
    indexes.emplace_back(training, RowMatrixXf(0, model.dims), options);
    train_s.push_back(Since(t));
    std::printf("trained %s in %.1f s\n", factory.c_str(), train_s.back());
    std::fflush(stdout);
  }
  training.resize(0, 0);

  // Stream the database: add to every index, exact-search each chunk.
  std::vector<std::vector<Neighbour>> exact(m);
  double exact_s = 0, generate_s = 0;
  constexpr int64_t kChunk = 20000;
  RowMatrixXf chunk;
  for (int64_t first = 0; first < n; first += kChunk) {
    const int64_t rows = std::min(kChunk, n - first);
    chunk.resize(rows, model.dims);
    t = std::chrono::steady_clock::now();
    model.Database(first, &chunk);
    generate_s += Since(t);
    t = std::chrono::steady_clock::now();
    Merge(SearchTopK(chunk, queries, kTop), first, &exact);
    exact_s += Since(t);
    for (size_t i = 0; i < indexes.size(); ++i) {
      t = std::chrono::steady_clock::now();
      indexes[i].Add(chunk);
      add_s[i] += Since(t);
    }
    if ((first / kChunk) % 10 == 9 || first + rows == n) {
      std::printf("  %lld / %lld rows\n", static_cast<long long>(first + rows),
                  static_cast<long long>(n));
      std::fflush(stdout);
    }
  }
  std::printf(
      "generation %.1f s; exact search %.1f ms per query (blocked matrix products over "
      "the streamed chunks; the whole database would be %.1f GB of floats)\n\n",
      generate_s, 1000 * exact_s / m, n * static_cast<double>(model.dims) * 4 / 1e9);
  std::printf("%-30s %-36s %6s %6s %6s %8s %8s %9s %7s %7s %8s %8s\n", "search", "settings", "R@1",
              "R@10", "R@100", "R@100/ex", "1-R@100", "memory MB", "train s", "add s", "ms/query",
              "ms/1 query");
  std::printf("%-30s %-36s %6.1f %6.1f %6.1f %8s %8s %9.1f %7s %7s %8.1f %8s\n", "exact (float32)",
              "-", RecallAt(exact, planted, 1), RecallAt(exact, planted, 10),
              RecallAt(exact, planted, 100), "100.0%", "100.0%",
              n * static_cast<double>(model.dims) * 4 / 1e6, "-", "-", 1000 * exact_s / m, "-");
  std::vector<int> exact_first(m);
  for (int q = 0; q < m; ++q) exact_first[q] = exact[q].empty() ? -1 : exact[q][0].index;
  std::string best;
  double best_ms = 0;
  for (size_t i = 0; i < indexes.size(); ++i) {
    for (const std::string& setting : specs[i].second) {
      try {
        ApplySetting(setting, &indexes[i]);
      } catch (const Error& e) {
        std::printf("%-30s %-36s refused: %s\n", specs[i].first.c_str(), setting.c_str(), e.what());
        continue;
      }
      t = std::chrono::steady_clock::now();
      const auto results = indexes[i].Search(queries, kTop);
      const double ms = 1000 * Since(t) / m;
      // Latency: the first queries searched one at a time (no batch to share the scan).
      const int singles = std::min(m, 20);
      t = std::chrono::steady_clock::now();
      for (int q = 0; q < singles; ++q) (void)indexes[i].Search(queries.middleRows(q, 1), kTop);
      const double single_ms = 1000 * Since(t) / singles;
      const double ratio = RecallAt(results, planted, 100) / RecallAt(exact, planted, 100);
      const double mb = indexes[i].MemoryBytes() / 1e6;
      std::printf("%-30s %-36s %6.1f %6.1f %6.1f %7.1f%% %7.1f%% %9.1f %7.1f %7.1f %8.2f %8.2f\n",
                  specs[i].first.c_str(), setting.empty() ? "(as built)" : setting.c_str(),
                  RecallAt(results, planted, 1), RecallAt(results, planted, 10),
                  RecallAt(results, planted, 100), 100 * ratio, RecallAt(results, exact_first, 100),
                  mb, train_s[i], add_s[i], ms, single_ms);
      const bool met = ratio >= 0.99 && mb <= 1000 && ms <= 10 && n >= 1000000;
      if (met && (best.empty() || ms < best_ms)) {
        best = specs[i].first + " @ " + setting;
        best_ms = ms;
      }
    }
  }
  std::printf(
      "\ntarget (10^6 images, index <= 1 GB, recall@100 >= 99%% of exact, <= 10 ms per query): "
      "%s; peak RSS %.2f GB\n",
      best.empty() ? "not met" : ("met, fastest " + best).c_str(), PeakRssBytes() / 1e9);
  return 0;
}
