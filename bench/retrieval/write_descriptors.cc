// Writes generated descriptors (bench/retrieval/generated_descriptors.h) as vloc global
// descriptor files, for running vloc-retrieve itself at database sizes the synthetic cities do
// not reach (bench/retrieval/retrieve_memory.sh, docs/SCALE.md):
//
//   SIGMA=0.6 ALPHA=1 bench_write_descriptors N D M OUT_DIR
//
// writes OUT_DIR/mapping.h5 (N images db/000000000 ...), OUT_DIR/query.h5 (M images
// q/000000 ...) and OUT_DIR/truth.txt ("query database" per line: the planted place).
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "bench/retrieval/generated_descriptors.h"
#include "common/io/features_h5.h"
#include "common/io/format.h"
#include "common/io/h5_file.h"

using namespace vloc;

namespace {

std::string Name(const char* prefix, int64_t i, int width) {
  std::string digits = std::to_string(i);
  return prefix + std::string(width - std::min<int>(width, digits.size()), '0') + digits;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: bench_write_descriptors N D M OUT_DIR\n");
    return 2;
  }
  const int64_t n = std::atoll(argv[1]);
  GeneratedDescriptors model;
  model.dims = std::atoi(argv[2]);
  const int m = std::atoi(argv[3]);
  const std::filesystem::path out = argv[4];
  if (const char* s = std::getenv("SIGMA")) model.sigma = std::atof(s);
  if (const char* s = std::getenv("ALPHA")) model.alpha = std::atof(s);
  if (n < 1 || m < 1 || model.dims < 1) {
    std::fprintf(stderr, "N, D and M must be >= 1\n");
    return 2;
  }
  model.Init();
  std::filesystem::create_directories(out);
  {
    H5File db(out / "mapping.h5", H5File::Mode::kCreate);
    db.StampFormat(kGlobalFeaturesFormat);
    constexpr int64_t kChunk = 20000;
    RowMatrixXf chunk;
    for (int64_t first = 0; first < n; first += kChunk) {
      chunk.resize(std::min(kChunk, n - first), model.dims);
      model.Database(first, &chunk);
      for (int r = 0; r < chunk.rows(); ++r)
        WriteGlobalDescriptor(db, Name("db/", first + r, 9), chunk.row(r).transpose());
      std::fprintf(stderr, "\r%lld / %lld database rows",
                   static_cast<long long>(first + chunk.rows()), static_cast<long long>(n));
    }
    std::fprintf(stderr, "\n");
  }
  RowMatrixXf queries(m, model.dims);
  std::vector<int> planted;
  model.Queries(n, &queries, &planted);
  H5File qf(out / "query.h5", H5File::Mode::kCreate);
  qf.StampFormat(kGlobalFeaturesFormat);
  std::ofstream truth(out / "truth.txt");
  for (int q = 0; q < m; ++q) {
    WriteGlobalDescriptor(qf, Name("q/", q, 6), queries.row(q).transpose());
    truth << Name("q/", q, 6) << ' ' << Name("db/", planted[q], 9) << '\n';
  }
  return 0;
}
