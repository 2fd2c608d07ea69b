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

// The adjustment's variables and observations, in the steps of RefineWithPosePriors.
class Adjustment {
 public:
  Adjustment(ColmapModel* model, const PosePriorBaOptions& options)
      : model_(model), options_(options) {}

  // The observations of points seen by 2 or more images from 2 or more capture positions, the
  // variables at their values on entry. False, with `message`, when there are none.
  bool Collect(std::string* message) {
    std::map<int64_t, int> seen;
    for (const auto& [id, image] : model_->images)
      for (int64_t p : image.point3d_ids)
        if (p >= 0 && model_->points.count(p)) ++seen[p];
    for (const auto& [id, image] : model_->images) {
      const Camera& camera = model_->cameras.at(image.camera_id);
      for (size_t k = 0; k < image.point3d_ids.size(); ++k) {
        const int64_t p = image.point3d_ids[k];
        if (p < 0 || seen[p] < 2) continue;
        observations_.push_back(
            {id, k, p, camera.CamFromImg(image.points2d[k]), camera.MeanFocal()});
      }
    }
    if (observations_.empty()) {
      *message = "no point seen by two images";
      return false;
    }
    GroupCapturePositions();
    // A point seen from one capture position only (cutouts of one panorama) has no parallax:
    // its depth is free, so it takes no part.
    std::vector<char> all(observations_.size(), 1);
    const auto positions = PositionsOfPoints(all);
    observations_.erase(
        std::remove_if(observations_.begin(), observations_.end(),
                       [&](const Observation& o) { return positions.at(o.point_id).size() < 2; }),
        observations_.end());
    if (observations_.empty()) {
      *message = "no point seen from two capture positions";
      return false;
    }
    for (const auto& [id, count] : seen) {
      if (count < 2) continue;
      const Eigen::Vector3d& x = model_->points.at(id).xyz;
      points_[id] = {x.x(), x.y(), x.z()};
    }
    active_.assign(observations_.size(), 1);
    return true;
  }

  size_t observations() const { return observations_.size(); }

  double Rms() const {
    double sum = 0;
    for (size_t i = 0; i < observations_.size(); ++i) sum += std::pow(Error(i), 2);
    return std::sqrt(sum / static_cast<double>(observations_.size()));
  }

  // One round at a Cauchy scale. Observations of points behind their camera, and after the
  // first round those beyond `cut` px, take no further part (the wrong matches the wide
  // tolerances let in would otherwise pull the poses), nor do points left with observations
  // from one position. False, with `message`, when the solver gives no usable solution.
  bool Round(double loss_px, double cut, std::string* message) {
    for (size_t i = 0; i < observations_.size(); ++i) {
      const Observation& o = observations_[i];
      if (active_[i] &&
          (!InFront(RotationOf(o.image_id), PositionOf(o.image_id), Point(o)) || Error(i) > cut))
        active_[i] = 0;
    }
    const auto positions = PositionsOfPoints(active_);
    for (size_t i = 0; i < observations_.size(); ++i)
      if (active_[i] && positions.at(observations_[i].point_id).size() < 2) active_[i] = 0;
    ceres::Problem problem;
    for (size_t i = 0; i < observations_.size(); ++i) {
      const Observation& o = observations_[i];
      if (!active_[i]) continue;
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<ReprojectionResidual, 2, 3, 3, 3>(
                                   new ReprojectionResidual{o.normalized, o.focal}),
                               new ceres::CauchyLoss(loss_px), RotationOf(o.image_id),
                               PositionOf(o.image_id), points_.at(o.point_id).data());
    }
    for (auto& [id, rotation] : rotations_) {
      if (!problem.HasParameterBlock(rotation.data())) continue;  // an image without points
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<RotationPrior, 3, 3>(new RotationPrior{
              priors_.at(id).rotation.normalized(), options_.sigma_deg * M_PI / 180}),
          nullptr, rotation.data());
    }
    for (auto& [id, point] : points_) {
      if (!problem.HasParameterBlock(point.data())) continue;
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PointAnchor, 3, 3>(
                                   new PointAnchor{model_->points.at(id).xyz}),
                               nullptr, point.data());
    }
    for (size_t k = 0; k < centres_.size(); ++k) {
      if (!problem.HasParameterBlock(centres_[k].data())) continue;
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<CentrePrior, 3, 3>(
                                   new CentrePrior{centre_priors_[k], options_.sigma_m}),
                               nullptr, centres_[k].data());
    }
    ceres::Solver::Options so;
    // Conjugate gradients on the reduced camera system: no Cholesky factorization to fail where
    // rays are nearly parallel (forward motion), and cheap at a few dozen cameras.
    so.linear_solver_type = ceres::ITERATIVE_SCHUR;
    so.preconditioner_type = ceres::SCHUR_JACOBI;
    so.max_num_iterations = options_.max_iterations;
    so.num_threads = 1;
    so.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    if (!summary.IsSolutionUsable()) {
      *message = "bundle adjustment failed: " + summary.message;
      return false;
    }
    return true;
  }

  // The poses and points into the model; the observations beyond max_error_px (or out of the
  // adjustment) and the points left with fewer than 2 dropped.
  void WriteBack(PosePriorBaResult* result) {
    std::vector<double> shifts;
    for (auto& [id, image] : model_->images) {
      const double* r = RotationOf(id);
      const double* c = PositionOf(id);
      const Eigen::Vector3d v(r[0], r[1], r[2]);
      const double angle = v.norm();
      const Eigen::Quaterniond q = angle > 0
                                       ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, v / angle))
                                       : Eigen::Quaterniond::Identity();
      image.cam_from_world = CamFromWorldFromCenter(q, Eigen::Vector3d(c[0], c[1], c[2]));
      shifts.push_back((CameraCenter(image.cam_from_world) - CameraCenter(priors_.at(id))).norm());
    }
    std::sort(shifts.begin(), shifts.end());
    result->median_shift_m = shifts[shifts.size() / 2];
    result->max_shift_m = shifts.back();
    std::map<int64_t, std::pair<double, int>> kept;  // point -> (error sum, count)
    double kept_sum2 = 0;
    int kept_count = 0;
    for (size_t i = 0; i < observations_.size(); ++i) {
      const Observation& o = observations_[i];
      const double e = Error(i);
      if (!active_[i] || e > options_.max_error_px) {
        model_->images.at(o.image_id).point3d_ids[o.index] = -1;
        ++result->dropped_observations;
        continue;
      }
      kept[o.point_id].first += e;
      kept[o.point_id].second += 1;
      kept_sum2 += e * e;
      ++kept_count;
    }
    result->rms_after_px = kept_count > 0 ? std::sqrt(kept_sum2 / kept_count) : 0;
    for (auto it = model_->points.begin(); it != model_->points.end();) {
      auto k = kept.find(it->first);
      if (k == kept.end() || k->second.second < 2) {
        it = model_->points.erase(it);
        continue;
      }
      const auto& x = points_.at(it->first);
      it->second.xyz = Eigen::Vector3d(x[0], x[1], x[2]);
      it->second.error = k->second.first / k->second.second;
      it->second.track_length = k->second.second;
      ++it;
    }
    for (auto& [id, image] : model_->images)
      for (int64_t& p : image.point3d_ids)
        if (p >= 0 && !model_->points.count(p)) p = -1;
  }

 private:
  // Per image its rotation; per capture position (images whose centres agree to a centimetre
  // on entry: the cutouts of one panorama, the cameras of one rig pose) one centre, so cutouts
  // cannot drift apart and one geotag is counted once.
  void GroupCapturePositions() {
    for (const auto& [id, image] : model_->images) {
      const Eigen::AngleAxisd aa(image.cam_from_world.rotation.normalized());
      const Eigen::Vector3d v = aa.angle() * aa.axis();
      rotations_[id] = {v.x(), v.y(), v.z()};
      priors_[id] = image.cam_from_world;
      const Eigen::Vector3d c = CameraCenter(image.cam_from_world);
      size_t k = 0;
      while (k < centre_priors_.size() && (centre_priors_[k] - c).norm() > 0.01) ++k;
      if (k == centre_priors_.size()) {
        centre_priors_.push_back(c);
        centres_.push_back({c.x(), c.y(), c.z()});
      }
      centre_of_[id] = k;
    }
  }
  // The capture positions each point is observed from, over the observations marked in `use`.
  std::map<int64_t, std::set<size_t>> PositionsOfPoints(const std::vector<char>& use) const {
    std::map<int64_t, std::set<size_t>> positions;
    for (size_t i = 0; i < observations_.size(); ++i)
      if (use[i])
        positions[observations_[i].point_id].insert(centre_of_.at(observations_[i].image_id));
    return positions;
  }
  double* RotationOf(int image) { return rotations_.at(image).data(); }
  double* PositionOf(int image) { return centres_[centre_of_.at(image)].data(); }
  const double* RotationOf(int image) const { return rotations_.at(image).data(); }
  const double* PositionOf(int image) const { return centres_[centre_of_.at(image)].data(); }
  const double* Point(const Observation& o) const { return points_.at(o.point_id).data(); }
  double Error(size_t i) const {
    const Observation& o = observations_[i];
    return PixelError(o, RotationOf(o.image_id), PositionOf(o.image_id), Point(o));
  }

  ColmapModel* model_;
  const PosePriorBaOptions& options_;
  std::vector<Observation> observations_;
  std::vector<char> active_;
  std::map<int, std::array<double, 3>> rotations_;  // angle-axis cam_from_world
  std::vector<std::array<double, 3>> centres_;
  std::vector<Eigen::Vector3d> centre_priors_;
  std::map<int, size_t> centre_of_;  // image -> index into centres_
  std::map<int, Rigid3d> priors_;
  std::map<int64_t, std::array<double, 3>> points_;
};

}  // namespace

PosePriorBaResult RefineWithPosePriors(ColmapModel* model, const PosePriorBaOptions& options) {
  WallTimer timer;
  PosePriorBaResult result;
  result.points_before = static_cast<int>(model->points.size());
  Adjustment adjustment(model, options);
  if (!adjustment.Collect(&result.message)) return result;
  result.observations = static_cast<int>(adjustment.observations());
  result.rms_before_px = adjustment.Rms();
  for (size_t round = 0; round < options.loss_px.size(); ++round) {
    const double cut = round > 0 ? 2 * options.loss_px[round - 1] : INFINITY;
    if (!adjustment.Round(options.loss_px[round], cut, &result.message)) return result;
  }
  adjustment.WriteBack(&result);
  result.points_after = static_cast<int>(model->points.size());
  result.ok = true;
  result.seconds = timer.Seconds();
  return result;
}

}  // namespace vloc
