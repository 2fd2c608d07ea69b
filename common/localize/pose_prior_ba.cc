#include "common/localize/pose_prior_ba.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <set>

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include "common/util/resources.h"

namespace vloc {
namespace {

// Pixel residual of a world point in a camera (angle-axis rotation cam_from_world, centre):
// the normalized projection of R (X - C) against the observation's normalized coordinates,
// times the focal length.
struct ReprojectionResidual {
  Eigen::Vector2d normalized;
  double focal;
  template <typename T>
  bool operator()(const T* rotation, const T* centre, const T* point, T* residual) const {
    const T relative[3] = {point[0] - centre[0], point[1] - centre[1], point[2] - centre[2]};
    T p[3];
    ceres::AngleAxisRotatePoint(rotation, relative, p);
    if (p[2] <= T(1e-9)) p[2] = T(1e-9);  // behind the camera: a large, finite residual
    residual[0] = T(focal) * (p[0] / p[2] - T(normalized.x()));
    residual[1] = T(focal) * (p[1] / p[2] - T(normalized.y()));
    return true;
  }
};

// A capture position against its geotag, per axis, in sigmas.
struct CentrePrior {
  Eigen::Vector3d prior;
  double sigma;
  template <typename T>
  bool operator()(const T* centre, T* residual) const {
    for (int i = 0; i < 3; ++i) residual[i] = (centre[i] - T(prior[i])) / T(sigma);
    return true;
  }
};

// A very weak pull of a point to where it was triangulated (100 m sigma): it changes nothing
// the images constrain, and keeps each point's block of the normal equations invertible where
// its rays are nearly parallel (distant points, points ahead of a camera moving forward).
struct PointAnchor {
  Eigen::Vector3d start;
  template <typename T>
  bool operator()(const T* point, T* residual) const {
    for (int i = 0; i < 3; ++i) residual[i] = (point[i] - T(start[i])) / T(100.0);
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

// Whether the point lies in front of the camera (positive depth).
bool InFront(const double* rotation, const double* centre, const double* point) {
  const double relative[3] = {point[0] - centre[0], point[1] - centre[1], point[2] - centre[2]};
  double p[3];
  ceres::AngleAxisRotatePoint(rotation, relative, p);
  return p[2] > 0;
}

double PixelError(const Observation& o, const double* rotation, const double* centre,
                  const double* point) {
  double r[2];
  ReprojectionResidual{o.normalized, o.focal}(rotation, centre, point, r);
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
  // Per image its rotation; per capture position (images whose geotagged centres agree to a
  // centimetre: the cutouts of one panorama, the cameras of one rig pose) one centre, so
  // cutouts cannot drift apart and one geotag is counted once.
  std::map<int, std::array<double, 3>> rotations;  // angle-axis cam_from_world
  std::vector<std::array<double, 3>> centres;
  std::vector<Eigen::Vector3d> centre_priors;
  std::map<int, size_t> centre_of;  // image -> index into centres
  std::map<int, Rigid3d> priors;
  for (const auto& [id, image] : model->images) {
    const Eigen::AngleAxisd aa(image.cam_from_world.rotation.normalized());
    const Eigen::Vector3d v = aa.angle() * aa.axis();
    rotations[id] = {v.x(), v.y(), v.z()};
    priors[id] = image.cam_from_world;
    const Eigen::Vector3d c = CameraCenter(image.cam_from_world);
    size_t k = 0;
    while (k < centre_priors.size() && (centre_priors[k] - c).norm() > 0.01) ++k;
    if (k == centre_priors.size()) {
      centre_priors.push_back(c);
      centres.push_back({c.x(), c.y(), c.z()});
    }
    centre_of[id] = k;
  }
  auto rotation_of = [&](int image) { return rotations.at(image).data(); };
  auto position_of = [&](int image) { return centres[centre_of.at(image)].data(); };
  // A point seen from one capture position only (cutouts of one panorama) has no parallax:
  // its depth is free, so it takes no part.
  {
    std::map<int64_t, std::set<size_t>> positions_of_point;
    for (const Observation& o : observations)
      positions_of_point[o.point_id].insert(centre_of.at(o.image_id));
    observations.erase(std::remove_if(observations.begin(), observations.end(),
                                      [&](const Observation& o) {
                                        return positions_of_point.at(o.point_id).size() < 2;
                                      }),
                       observations.end());
    if (observations.empty()) {
      result.message = "no point seen from two capture positions";
      return result;
    }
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
      const double e = PixelError(o, rotation_of(o.image_id), position_of(o.image_id),
                                  points.at(o.point_id).data());
      sum += e * e;
    }
    return std::sqrt(sum / static_cast<double>(observations.size()));
  };
  result.observations = static_cast<int>(observations.size());
  result.rms_before_px = rms();

  std::vector<char> active(observations.size(), 1);
  for (size_t round = 0; round < options.loss_px.size(); ++round) {
    const double loss_px = options.loss_px[round];
    // Observations of points behind their camera, and after the first round those beyond
    // twice the previous round's loss scale, take no further part: the wrong matches the wide
    // first tolerances let in would otherwise pull the poses.
    const double cut = round > 0 ? 2 * options.loss_px[round - 1] : INFINITY;
    for (size_t i = 0; i < observations.size(); ++i) {
      const Observation& o = observations[i];
      const double* point = points.at(o.point_id).data();
      if (active[i] &&
          (!InFront(rotation_of(o.image_id), position_of(o.image_id), point) ||
           PixelError(o, rotation_of(o.image_id), position_of(o.image_id), point) > cut))
        active[i] = 0;
    }
    // A point left with observations from one capture position has its depth free: out too.
    std::map<int64_t, std::set<size_t>> positions_of_point;
    for (size_t i = 0; i < observations.size(); ++i)
      if (active[i])
        positions_of_point[observations[i].point_id].insert(centre_of.at(observations[i].image_id));
    for (size_t i = 0; i < observations.size(); ++i)
      if (active[i] && positions_of_point[observations[i].point_id].size() < 2) active[i] = 0;
    ceres::Problem problem;
    for (size_t i = 0; i < observations.size(); ++i) {
      const Observation& o = observations[i];
      if (!active[i]) continue;
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<ReprojectionResidual, 2, 3, 3, 3>(
                                   new ReprojectionResidual{o.normalized, o.focal}),
                               new ceres::CauchyLoss(loss_px), rotation_of(o.image_id),
                               position_of(o.image_id), points.at(o.point_id).data());
    }
    for (auto& [id, rotation] : rotations) {
      if (!problem.HasParameterBlock(rotation.data())) continue;  // an image without points
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<RotationPrior, 3, 3>(new RotationPrior{
              priors.at(id).rotation.normalized(), options.sigma_deg * M_PI / 180}),
          nullptr, rotation.data());
    }
    for (auto& [id, point] : points) {
      if (!problem.HasParameterBlock(point.data())) continue;
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PointAnchor, 3, 3>(
                                   new PointAnchor{model->points.at(id).xyz}),
                               nullptr, point.data());
    }
    for (size_t k = 0; k < centres.size(); ++k) {
      if (!problem.HasParameterBlock(centres[k].data())) continue;
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<CentrePrior, 3, 3>(
                                   new CentrePrior{centre_priors[k], options.sigma_m}),
                               nullptr, centres[k].data());
    }
    ceres::Solver::Options so;
    // Conjugate gradients on the reduced camera system: no Cholesky factorization to fail where
    // rays are nearly parallel (forward motion), and cheap at a few dozen cameras.
    so.linear_solver_type = ceres::ITERATIVE_SCHUR;
    so.preconditioner_type = ceres::SCHUR_JACOBI;
    so.max_num_iterations = options.max_iterations;
    so.num_threads = 1;
    so.logging_type = ceres::SILENT;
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
    const double* r = rotation_of(id);
    const double* c = position_of(id);
    const Eigen::Vector3d v(r[0], r[1], r[2]);
    const double angle = v.norm();
    const Eigen::Quaterniond q = angle > 0 ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, v / angle))
                                           : Eigen::Quaterniond::Identity();
    image.cam_from_world = CamFromWorldFromCenter(q, Eigen::Vector3d(c[0], c[1], c[2]));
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
    const double e = PixelError(o, rotation_of(o.image_id), position_of(o.image_id),
                                points.at(o.point_id).data());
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
