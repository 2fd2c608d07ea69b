// Recall@N of shortlists against a synthetic dataset's reference poses (docs/FORMATS.md,
// "Synthetic datasets"; criteria in common/eval/retrieval_recall.h).
//
//   bench_retrieval_recall DATASET PAIRS [LABEL]
#include <cstdio>
#include <cstdlib>
#include <set>
#include <string>

#include "common/eval/retrieval_recall.h"
#include "common/io/kapture.h"
#include "common/io/text_artifacts.h"

using namespace vloc;

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: bench_retrieval_recall DATASET PAIRS [LABEL]\n");
    return 2;
  }
  try {
    const KaptureDataset dataset = ReadKaptureDataset(argv[1]);
    std::map<std::string, Rigid3d> queries, db;
    for (const NamedPose& p : ReadPoses(dataset.root / "ground_truth" / "query_poses.txt"))
      queries[p.name] = p.cam_from_world;
    for (const KaptureRecord& r : dataset.mapping.records_camera) {
      if (auto pose = dataset.mapping.SensorFromWorld(r.timestamp, r.device_id)) db[r.path] = *pose;
    }
    const std::vector<RetrievalPair> pairs = ReadPairs(argv[2]);
    // VLOC_RECALL_LISTED_ONLY=1: over the queries the pairs file lists (a shard), not all.
    if (const char* only = std::getenv("VLOC_RECALL_LISTED_ONLY");
        only && std::string(only) == "1") {
      std::set<std::string> listed;
      for (const RetrievalPair& p : pairs) listed.insert(p.query);
      for (auto it = queries.begin(); it != queries.end();)
        it = listed.count(it->first) ? std::next(it) : queries.erase(it);
    }
    const std::vector<int> ns = {1, 5, 10, 20, 50, 100};
    const auto recall = RetrievalRecall(pairs, queries, db, ns);
    std::printf("%-36s", argc > 3 ? argv[3] : argv[2]);
    for (int n : ns) std::printf("  R@%-3d %5.1f%%", n, 100 * recall.at(n));
    // Chance level: the share of database images that are correct, averaged over queries
    // (the expected recall@1 of a random shortlist).
    double chance = 0;
    for (const auto& [name, q] : queries) {
      int correct = 0;
      for (const auto& [db_name, d] : db) correct += IsCorrectRetrieval(q, d, RecallCriteria());
      chance += static_cast<double>(correct) / db.size();
    }
    std::printf("   (%zu queries; random R@1 %.1f%%)\n", queries.size(),
                100 * chance / queries.size());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_retrieval_recall: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
