// P3P-LO-RANSAC solvers side by side (common/geometry/absolute_pose.h): vloc's own LO-RANSAC
// loop around OpenCV's AP3P minimal solver vs OpenCV's USAC_DEFAULT solvePnPRansac, on
// generated 2D-3D problems with a planted pose, 1 px noise and 20-90% outliers (indoor dense
// matches of a correct candidate have 30-70% inliers). Both end with the same Ceres refinement.
//
//   bench_absolute_pose [PROBLEMS=200] [POINTS=1000]
//
// Prints per solver and outlier ratio: success (position error < 5 cm), median position and
// rotation error, ms per problem.

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "common/geometry/absolute_pose.h"

using namespace vloc;

int main(int argc, char** argv) {
  const int problems = argc > 1 ? std::atoi(argv[1]) : 200;
  const int points = argc > 2 ? std::atoi(argv[2]) : 1000;
  const double focal = 500;
  std::printf("%-10s %9s %9s %12s %12s %10s\n", "solver", "outliers", "success", "median cm",
              "median deg", "ms/problem");
  for (const double outliers : {0.2, 0.5, 0.7, 0.9}) {
    for (const auto& [solver, solver_value] : PnpSolverNames()) {
      std::vector<double> pos, rot;
      int ok = 0;
      double seconds = 0;
      for (int p = 0; p < problems; ++p) {
        std::mt19937_64 rng(1000 + p);
        std::uniform_real_distribution<double> u(-1, 1);
        std::normal_distribution<double> noise(0, 1.0 / focal);
        const Rigid3d truth =
            CamFromWorldFromCenter(Eigen::Quaterniond(Eigen::AngleAxisd(
                                       u(rng) * 3, Eigen::Vector3d::Random().normalized())),
                                   Eigen::Vector3d::Random() * 5);
        const Rigid3d world_from_cam = truth.Inverse();
        std::vector<Eigen::Vector2d> p2;
        std::vector<Eigen::Vector3d> p3;
        for (int i = 0; i < points; ++i) {
          const double depth = 1.5 + 4 * (u(rng) + 1);
          const Eigen::Vector3d c(u(rng) * 0.6 * depth, u(rng) * 0.45 * depth, depth);
          p3.push_back(world_from_cam * c);
          if (i < outliers * points) {
            p2.emplace_back(u(rng) * 0.6, u(rng) * 0.45);
          } else {
            p2.emplace_back(c.x() / c.z() + noise(rng), c.y() / c.z() + noise(rng));
          }
        }
        AbsolutePoseOptions o;
        o.solver = solver_value;
        o.seed = p;
        const auto start = std::chrono::steady_clock::now();
        const AbsolutePoseResult r = EstimateAbsolutePose(p2, p3, focal, o);
        seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        if (r.status != "ok") {
          pos.push_back(1e9), rot.push_back(1e9);
          continue;
        }
        const double e = PositionError(truth, r.cam_from_world);
        pos.push_back(e);
        rot.push_back(RotationErrorDeg(truth, r.cam_from_world));
        ok += e < 0.05;
      }
      std::sort(pos.begin(), pos.end());
      std::sort(rot.begin(), rot.end());
      std::printf("%-10s %8.0f%% %8.1f%% %12.3f %12.4f %10.2f\n", solver.c_str(), outliers * 100,
                  100.0 * ok / problems, 100 * pos[pos.size() / 2], rot[rot.size() / 2],
                  1000 * seconds / problems);
    }
  }
  return 0;
}
