#include "common/eval/retrieval_recall.h"

#include <gtest/gtest.h>

namespace vloc {
namespace {

Rigid3d Looking(double heading_deg, const Eigen::Vector3d& centre) {
  // Camera z along the heading in the ground plane (x east, y north), y down.
  const double h = heading_deg * M_PI / 180;
  const Eigen::Vector3d forward(std::sin(h), std::cos(h), 0), down(0, 0, -1);
  Eigen::Matrix3d world_from_cam;
  world_from_cam << forward.cross(Eigen::Vector3d::UnitZ()).normalized(), down, forward;
  return CamFromWorldFromCenter(Eigen::Quaterniond(world_from_cam.transpose()), centre);
}

TEST(RetrievalRecall, DistanceAndDirectionCriteria) {
  const Rigid3d q = Looking(0, {0, 0, 1.6});
  EXPECT_TRUE(IsCorrectRetrieval(q, Looking(30, {20, 0, 2.5}), RecallCriteria()));
  EXPECT_FALSE(IsCorrectRetrieval(q, Looking(30, {26, 0, 2.5}), RecallCriteria())) << "too far";
  EXPECT_FALSE(IsCorrectRetrieval(q, Looking(90, {5, 0, 2.5}), RecallCriteria()))
      << "looks elsewhere";
  EXPECT_TRUE(IsCorrectRetrieval(q, Looking(60, {5, 0, 2.5}), RecallCriteria())) << "inclusive";
}

TEST(RetrievalRecall, RecallAtN) {
  std::map<std::string, Rigid3d> queries = {{"q1", Looking(0, {0, 0, 0})},
                                            {"q2", Looking(0, {100, 0, 0})},
                                            {"q3", Looking(0, {200, 0, 0})}};
  std::map<std::string, Rigid3d> db = {{"near1", Looking(0, {1, 0, 0})},
                                       {"near2", Looking(0, {101, 0, 0})},
                                       {"far", Looking(0, {500, 0, 0})}};
  // q1: correct at rank 1; q2: at rank 3; q3: never (and q4 is not a query).
  const std::vector<RetrievalPair> pairs = {
      {"q1", "near1", 1}, {"q2", "far", 1}, {"q2", "far", 1}, {"q2", "near2", 1}, {"q3", "far", 1}};
  const auto recall = RetrievalRecall(pairs, queries, db, {1, 2, 3, 10});
  EXPECT_DOUBLE_EQ(recall.at(1), 1.0 / 3);
  EXPECT_DOUBLE_EQ(recall.at(2), 1.0 / 3);
  EXPECT_DOUBLE_EQ(recall.at(3), 2.0 / 3);
  EXPECT_DOUBLE_EQ(recall.at(10), 2.0 / 3);
}

}  // namespace
}  // namespace vloc
