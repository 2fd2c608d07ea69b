#include "common/localize/pose_prior_ba.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include "common/util/resources.h"

namespace vloc {
namespace {

// Pixel residual of a world point in a camera (angle-axis rotation, translation): the
// normalized projection against the observation's normalized coordinates, times the focal.
struct ReprojectionResidual {
  Eigen::Vector2d normalized;
  double focal;
  template <typename T>
  bool operator()(const T* rotation, const T* translation, const T* point, T* residual) const {
    T p[3];
    ceres::AngleAxisRotatePoint(rotation, point, p);
    for (int i = 0; i < 3; ++i) p[i] += translation[i];
    if (p[2] <= T(1e-9)) p[2] = T(1e-9);  // behind the camera: a large, finite residual
    residual[0] = T(focal) * (p[0] / p[2] - T(normalized.x()));
    residual[1] = T(focal) * (p[1] / p[2] - T(normalized.y()));
    return true;
  }
};

// The camera centre C = -R^T t against its prior, per axis, in sigmas.
struct CentrePrior {
  Eigen::Vector3d centre;
  double sigma;
  template <typename T>
  bool operator()(const T* rotation, const T* translation, T* residual) const {
    const T inverse[3] = {-rotation[0], -rotation[1], -rotation[2]};
    T c[3];
    ceres::AngleAxisRotatePoint(inverse, translation, c);
    for (int i = 0; i < 3; ++i) residual[i] = (-c[i] - T(centre[i])) / T(sigma);
    return true;
  }
};

// The rotation R R_prior^T as an angle-axis vector, in sigmas (radians).
struct RotationPrior {
  Eigen::Quaterniond prior;
  double sigma_rad;
  template <typename T>
  bool operator()(const T* rotation, T* residual) const {
    T q[4];
    ceres::AngleAxisToQuaternion(rotation, q);
    const T inverse[4] = {T(prior.w()), T(-prior.x()), T(-prior.y()), T(-prior.z())};
    T d[4];
    ceres::QuaternionProduct(q, inverse, d);
    T aa[3];
    ceres::QuaternionToAngleAxis(d, aa);
    for (int i = 0; i < 3; ++i) residual[i] = aa[i] / T(sigma_rad);
    return true;
  }
};

struct Observation {
  int image_id;
  size_t index;  // into the image's points2d
  int64_t point_id;
  Eigen::Vector2d normalized;
  double focal;
};

double PixelError(const Observation& o, const double* rotation, const double* translation,
                  const double* point) {
  double r[2];
  ReprojectionResidual{o.normalized, o.focal}(rotation, translation, point, r);
  return std::hypot(r[0], r[1]);
}

}  // namespace

PosePriorBaResult RefineWithPosePriors(ColmapModel* model, const PosePriorBaOptions& options) {
  WallTimer timer;
  PosePriorBaResult result;
  result.points_before = static_cast<int>(model->points.size());
  // Observations of points seen by 2 or more images.
  std::map<int64_t, int> seen;
  for (const auto& [id, image] : model->images)
    for (int64_t p : image.point3d_ids)
      if (p >= 0 && model->points.count(p)) ++seen[p];
  std::vector<Observation> observations;
  for (const auto& [id, image] : model->images) {
    const Camera& camera = model->cameras.at(image.camera_id);
    for (size_t k = 0; k < image.point3d_ids.size(); ++k) {
      const int64_t p = image.point3d_ids[k];
      if (p < 0 || seen[p] < 2) continue;
      observations.push_back({id, k, p, camera.CamFromImg(image.points2d[k]), camera.MeanFocal()});
    }
  }
  if (observations.empty()) {
    result.message = "no point seen by two images";
    return result;
  }
  std::map<int, std::array<double, 6>> poses;  // angle-axis, translation
  std::map<int, Rigid3d> priors;
  for (const auto& [id, image] : model->images) {
    const Eigen::AngleAxisd aa(image.cam_from_world.rotation.normalized());
    const Eigen::Vector3d v = aa.angle() * aa.axis();
    const Eigen::Vector3d& t = image.cam_from_world.translation;
    poses[id] = {v.x(), v.y(), v.z(), t.x(), t.y(), t.z()};
    priors[id] = image.cam_from_world;
  }
  std::map<int64_t, std::array<double, 3>> points;
  for (const auto& [id, count] : seen) {
    if (count < 2) continue;
    const Eigen::Vector3d& x = model->points.at(id).xyz;
    points[id] = {x.x(), x.y(), x.z()};
  }
  auto rms = [&] {
    double sum = 0;
    for (const Observation& o : observations) {
      const auto& pose = poses.at(o.image_id);
      const double e = PixelError(o, pose.data(), pose.data() + 3, points.at(o.point_id).data());
      sum += e * e;
    }
    return std::sqrt(sum / static_cast<double>(observations.size()));
  };
  result.observations = static_cast<int>(observations.size());
  result.rms_before_px = rms();

  std::vector<char> active(observations.size(), 1);
  for (size_t round = 0; round < options.loss_px.size(); ++round) {
    const double loss_px = options.loss_px[round];
    if (round > 0) {
      // Observations beyond twice the previous round's loss scale take no further part: the
      // wrong matches the wide first tolerances let in would otherwise pull the poses.
      const double cut = 2 * options.loss_px[round - 1];
      for (size_t i = 0; i < observations.size(); ++i) {
        const Observation& o = observations[i];
        const auto& pose = poses.at(o.image_id);
        if (active[i] &&
            PixelError(o, pose.data(), pose.data() + 3, points.at(o.point_id).data()) > cut)
          active[i] = 0;
      }
    }
    ceres::Problem problem;
    for (size_t i = 0; i < observations.size(); ++i) {
      const Observation& o = observations[i];
      if (!active[i]) continue;
      auto& pose = poses.at(o.image_id);
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<ReprojectionResidual, 2, 3, 3, 3>(
                                   new ReprojectionResidual{o.normalized, o.focal}),
                               new ceres::CauchyLoss(loss_px), pose.data(), pose.data() + 3,
                               points.at(o.point_id).data());
    }
    for (auto& [id, pose] : poses) {
      if (!problem.HasParameterBlock(pose.data())) continue;  // an image without points
      const Rigid3d& prior = priors.at(id);
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<CentrePrior, 3, 3, 3>(
                                   new CentrePrior{CameraCenter(prior), options.sigma_m}),
                               nullptr, pose.data(), pose.data() + 3);
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<RotationPrior, 3, 3>(
              new RotationPrior{prior.rotation.normalized(), options.sigma_deg * M_PI / 180}),
          nullptr, pose.data());
    }
    ceres::Solver::Options so;
    so.linear_solver_type = ceres::SPARSE_SCHUR;
    so.max_num_iterations = options.max_iterations;
    so.num_threads = 1;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    if (!summary.IsSolutionUsable()) {
      result.message = "bundle adjustment failed: " + summary.message;
      return result;
    }
  }

  // Write back; drop the observations beyond the threshold and the points left thin.
  std::vector<double> shifts;
  for (auto& [id, image] : model->images) {
    const auto& pose = poses.at(id);
    const Eigen::Vector3d v(pose[0], pose[1], pose[2]);
    const double angle = v.norm();
    const Eigen::Quaterniond q = angle > 0 ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, v / angle))
                                           : Eigen::Quaterniond::Identity();
    image.cam_from_world = Rigid3d(q, Eigen::Vector3d(pose[3], pose[4], pose[5]));
    shifts.push_back((CameraCenter(image.cam_from_world) - CameraCenter(priors.at(id))).norm());
  }
  std::sort(shifts.begin(), shifts.end());
  result.median_shift_m = shifts[shifts.size() / 2];
  result.max_shift_m = shifts.back();
  std::map<int64_t, std::pair<double, int>> kept;  // point -> (error sum, count)
  double kept_sum2 = 0;
  int kept_count = 0;
  for (size_t i = 0; i < observations.size(); ++i) {
    const Observation& o = observations[i];
    const auto& pose = poses.at(o.image_id);
    const double e = PixelError(o, pose.data(), pose.data() + 3, points.at(o.point_id).data());
    if (!active[i] || e > options.max_error_px) {
      model->images.at(o.image_id).point3d_ids[o.index] = -1;
      ++result.dropped_observations;
      continue;
    }
    kept[o.point_id].first += e;
    kept[o.point_id].second += 1;
    kept_sum2 += e * e;
    ++kept_count;
  }
  result.rms_after_px = kept_count > 0 ? std::sqrt(kept_sum2 / kept_count) : 0;
  for (auto it = model->points.begin(); it != model->points.end();) {
    auto k = kept.find(it->first);
    if (k == kept.end() || k->second.second < 2) {
      it = model->points.erase(it);
      continue;
    }
    const auto& x = points.at(it->first);
    it->second.xyz = Eigen::Vector3d(x[0], x[1], x[2]);
    it->second.error = k->second.first / k->second.second;
    it->second.track_length = k->second.second;
    ++it;
  }
  for (auto& [id, image] : model->images)
    for (int64_t& p : image.point3d_ids)
      if (p >= 0 && !model->points.count(p)) p = -1;
  result.points_after = static_cast<int>(model->points.size());
  result.ok = true;
  result.seconds = timer.Seconds();
  return result;
}

}  // namespace vloc
