#include "common/eval/retrieval_recall.h"

#include <cmath>

namespace vloc {

bool IsCorrectRetrieval(const Rigid3d& query, const Rigid3d& db, const RecallCriteria& criteria) {
  if (PositionError2d(query, db) > criteria.max_distance_m) return false;
  // Viewing direction = third row of R (camera z in world coordinates), on the ground plane.
  const Eigen::Vector3d a = query.rotation.conjugate() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d b = db.rotation.conjugate() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector2d ga = a.head<2>(), gb = b.head<2>();
  if (ga.norm() < 1e-9 || gb.norm() < 1e-9) return true;  // looking straight up/down
  const double cos_angle = ga.normalized().dot(gb.normalized());
  return std::acos(std::clamp(cos_angle, -1.0, 1.0)) * 180 / M_PI <= criteria.max_angle_deg + 1e-9;
}

std::map<int, double> RetrievalRecall(const std::vector<RetrievalPair>& pairs,
                                      const std::map<std::string, Rigid3d>& query_reference,
                                      const std::map<std::string, Rigid3d>& database_poses,
                                      const std::vector<int>& ns, const RecallCriteria& criteria) {
  // First correct rank per query (1-based), 0 = none.
  std::map<std::string, int> rank_seen, first_correct;
  for (const RetrievalPair& p : pairs) {
    const int rank = ++rank_seen[p.query];
    if (first_correct.count(p.query)) continue;
    auto q = query_reference.find(p.query);
    auto d = database_poses.find(p.database);
    if (q == query_reference.end() || d == database_poses.end()) continue;
    if (IsCorrectRetrieval(q->second, d->second, criteria)) first_correct[p.query] = rank;
  }
  std::map<int, double> recall;
  for (int n : ns) {
    int hits = 0;
    for (const auto& [name, rank] : first_correct) hits += rank <= n;
    recall[n] = query_reference.empty() ? 0.0 : static_cast<double>(hits) / query_reference.size();
  }
  return recall;
}

}  // namespace vloc
