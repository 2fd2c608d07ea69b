// Exact retrieval speed at database scale, on generated descriptors (the synthetic cities are
// smaller than 10^5 images): N unit vectors of D dims, M queries near random database rows;
// prints ms per query for vloc's blocked exact search and checks the planted neighbour.
//
//   bench_retrieval_scale [N=100000] [D=4096] [M=256]
#include <chrono>
#include <cstdio>
#include <cstdlib>

#include "common/retrieval/search.h"
#include "common/util/random.h"
#include "common/util/resources.h"

using namespace vloc;

int main(int argc, char** argv) {
  const int n = argc > 1 ? std::atoi(argv[1]) : 100000;
  const int d = argc > 2 ? std::atoi(argv[2]) : 4096;
  const int m = argc > 3 ? std::atoi(argv[3]) : 256;
  Random rng(1);
  RowMatrixXf db(n, d);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < d; ++j) db(i, j) = static_cast<float>(rng.Uniform(-1, 1));
    db.row(i).normalize();
  }
  RowMatrixXf queries(m, d);
  std::vector<int> planted(m);
  for (int q = 0; q < m; ++q) {
    planted[q] = rng.Int(n);
    for (int j = 0; j < d; ++j)
      queries(q, j) = db(planted[q], j) + static_cast<float>(rng.Normal(0, 0.01));
    queries.row(q).normalize();
  }
  const auto start = std::chrono::steady_clock::now();
  const auto results = SearchTopK(db, queries, 100);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  int found = 0;
  for (int q = 0; q < m; ++q) found += !results[q].empty() && results[q][0].index == planted[q];
  std::printf(
      "exact search: %d x %d-d database (%.2f GB), %d queries, top-100: %.1f ms per query, "
      "planted neighbour first for %d/%d, peak RSS %.2f GB\n",
      n, d, n * static_cast<double>(d) * 4 / 1e9, m, 1000 * seconds / m, found, m,
      PeakRssBytes() / 1e9);
  return 0;
}
