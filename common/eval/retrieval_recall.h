#pragma once
// Recall@N of a shortlist: the fraction of queries with at least one correct database image
// among their first N candidates (thesis Sec. 3.5.2, Fig. 3.6). A database image is correct
// for a query when it was taken within `max_distance_m` (2D, ground plane) of the query's
// reference position and looks the same way: the angle between the two viewing directions
// projected on the ground plane is at most `max_angle_deg` (so it sees the same facades,
// not the other side of the street). Queries with no shortlist count as failures.

#include <map>
#include <string>
#include <vector>

#include "common/geometry/pose.h"
#include "common/io/text_artifacts.h"

namespace vloc {

struct RecallCriteria {
  double max_distance_m = 25.0;
  double max_angle_deg = 60.0;
};

bool IsCorrectRetrieval(const Rigid3d& query_cam_from_world, const Rigid3d& db_cam_from_world,
                        const RecallCriteria& criteria);

// recall[n] for each n in `ns`, over all queries of `reference` (name -> pose).
std::map<int, double> RetrievalRecall(const std::vector<RetrievalPair>& pairs,
                                      const std::map<std::string, Rigid3d>& query_reference,
                                      const std::map<std::string, Rigid3d>& database_poses,
                                      const std::vector<int>& ns,
                                      const RecallCriteria& criteria = RecallCriteria());

}  // namespace vloc
