// Geo-registration accuracy on camera sets along a straight street (a car driving down it)
// and on spread-out sets, 7DoF vs gravity-constrained 5DoF (thesis Sec. 3.2.2):
//
//   bench_georegister_collinear [TRIALS]
//
// Each trial plants a random similarity (scale 0.2-5, any rotation, UTM-sized translation),
// 15 database cameras (on a 60 m line, or spread over 60 x 20 m), model-frame noise of 5 cm
// on the camera centres, 1 deg on the gravity estimate, 20% outliers, and a query 8 m to the
// side of the line. Prints the median and 90th-percentile query position error (m) and the
// failure rate (no registration) of each estimator.
#include <algorithm>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "common/geometry/similarity.h"

using namespace vloc;

int main(int argc, char** argv) {
  const int trials = argc > 1 ? std::stoi(argv[1]) : 200;
  std::printf("%-10s %-5s %10s %10s %9s\n", "cameras", "model", "median m", "p90 m", "failed");
  for (const bool line : {true, false}) {
    for (const char* model : {"7dof", "5dof"}) {
      std::mt19937 rng(42);
      std::uniform_real_distribution<double> u(-1, 1);
      std::normal_distribution<double> noise(0, 0.05);
      std::vector<double> errors;
      int failed = 0;
      for (int t = 0; t < trials; ++t) {
        const Eigen::Quaterniond r = Eigen::Quaterniond::UnitRandom();
        const double scale = std::exp(u(rng) * std::log(5.0));
        const Sim3d world_from_model(scale, r, Eigen::Vector3d(5e5 * u(rng), 4e6, 10 * u(rng)));
        const Sim3d model_from_world = world_from_model.Inverse();
        std::vector<Eigen::Vector3d> src, dst;
        for (int i = 0; i < 15; ++i) {
          const Eigen::Vector3d w(30 * u(rng), line ? 0.0 : 10 * u(rng), 2.5);
          Eigen::Vector3d m = model_from_world * w;
          m += Eigen::Vector3d(noise(rng), noise(rng), noise(rng)) / scale;
          Eigen::Vector3d geo = world_from_model * (model_from_world * w);
          if (i < 3) geo += Eigen::Vector3d(15 + 10 * u(rng), 10 * u(rng), 0);  // outliers
          src.push_back(m);
          dst.push_back(geo);
        }
        // Gravity estimated to about 1 degree.
        Eigen::Vector3d g = model_from_world.rotation * Eigen::Vector3d(0, 0, -1);
        g += 0.017 * Eigen::Vector3d(u(rng), u(rng), u(rng));
        GeoRegisterOptions o;
        o.model = FromName(GeoModelNames(), model, "model");
        const GeoRegistration reg = GeoRegister(src, dst, g.normalized(), o);
        const Eigen::Vector3d query_world(5, 8, 1.6);
        if (!reg.ok) {
          ++failed;
          continue;
        }
        errors.push_back((reg.world_from_model * (model_from_world * query_world) -
                          world_from_model * (model_from_world * query_world))
                             .norm());
      }
      std::sort(errors.begin(), errors.end());
      auto q = [&](double p) {
        return errors.empty() ? NAN
                              : errors[std::min(errors.size() - 1, size_t(p * errors.size()))];
      };
      std::printf("%-10s %-5s %10.3f %10.3f %8.1f%%\n", line ? "line" : "spread", model, q(0.5),
                  q(0.9), 100.0 * failed / trials);
    }
  }
  return 0;
}
