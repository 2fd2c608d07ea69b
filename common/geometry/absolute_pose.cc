#include "common/geometry/absolute_pose.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "common/util/error.h"

namespace vloc {
namespace {

constexpr int kSampleSize = 3;
constexpr int kMinInliers = 4;

Rigid3d FromRvecTvec(const cv::Mat& rvec, const cv::Mat& tvec) {
  const Eigen::Vector3d r(rvec.at<double>(0), rvec.at<double>(1), rvec.at<double>(2));
  const double angle = r.norm();
  const Eigen::Quaterniond q = angle > 0 ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, r / angle))
                                         : Eigen::Quaterniond::Identity();
  return Rigid3d(q, {tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)});
}

void ToRvecTvec(const Rigid3d& pose, cv::Mat* rvec, cv::Mat* tvec) {
  const Eigen::AngleAxisd aa(pose.rotation);
  const Eigen::Vector3d r = aa.angle() * aa.axis();
  *rvec = (cv::Mat_<double>(3, 1) << r.x(), r.y(), r.z());
  *tvec =
      (cv::Mat_<double>(3, 1) << pose.translation.x(), pose.translation.y(), pose.translation.z());
}

struct Scored {
  int num_inliers = 0;
  double cost = std::numeric_limits<double>::infinity();  // truncated squared error (MSAC)
};

Scored Score(const Rigid3d& pose, const std::vector<Eigen::Vector2d>& p2,
             const std::vector<Eigen::Vector3d>& p3, double threshold2,
             std::vector<char>* inliers = nullptr) {
  Scored s;
  s.cost = 0;
  if (inliers) inliers->assign(p2.size(), 0);
  const Eigen::Matrix3d r = pose.rotation.toRotationMatrix();
  const Eigen::Vector3d& t = pose.translation;
  for (size_t i = 0; i < p2.size(); ++i) {
    const Eigen::Vector3d x = r * p3[i] + t;
    const double e = x.z() > 1e-9 ? (x.head<2>() / x.z() - p2[i]).squaredNorm()
                                  : std::numeric_limits<double>::infinity();
    if (e < threshold2) {
      ++s.num_inliers;
      s.cost += e;
      if (inliers) (*inliers)[i] = 1;
    } else {
      s.cost += threshold2;
    }
  }
  return s;
}

bool Better(const Scored& a, const Scored& b) {
  return a.num_inliers > b.num_inliers || (a.num_inliers == b.num_inliers && a.cost < b.cost);
}

// Least-squares pose (OpenCV's Levenberg-Marquardt, K = I) on the marked points.
Rigid3d LeastSquares(const Rigid3d& start, const std::vector<Eigen::Vector2d>& p2,
                     const std::vector<Eigen::Vector3d>& p3, const std::vector<char>& mask) {
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (size_t i = 0; i < p2.size(); ++i) {
    if (!mask[i]) continue;
    object.emplace_back(p3[i].x(), p3[i].y(), p3[i].z());
    image.emplace_back(p2[i].x(), p2[i].y());
  }
  if (object.size() < static_cast<size_t>(kMinInliers)) return start;
  cv::Mat rvec, tvec;
  ToRvecTvec(start, &rvec, &tvec);
  cv::solvePnPRefineLM(object, image, cv::Mat::eye(3, 3, CV_64F), cv::noArray(), rvec, tvec);
  const Rigid3d refined = FromRvecTvec(rvec, tvec);
  if (!refined.translation.allFinite() || !refined.rotation.coeffs().allFinite()) return start;
  return refined;
}

// LO-RANSAC's local optimization: least squares on the inliers at a threshold shrinking from
// 2x to 1x, keeping the result only if it scores better.
void LocalOptimize(Rigid3d* pose, Scored* score, const std::vector<Eigen::Vector2d>& p2,
                   const std::vector<Eigen::Vector3d>& p3, double threshold2) {
  std::vector<char> mask;
  for (const double factor : {4.0, 2.0, 1.0, 1.0}) {
    Score(*pose, p2, p3, threshold2 * factor, &mask);
    const Rigid3d candidate = LeastSquares(*pose, p2, p3, mask);
    const Scored s = Score(candidate, p2, p3, threshold2);
    if (!Better(s, *score)) break;
    *pose = candidate;
    *score = s;
  }
}

bool Degenerate(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                const Eigen::Vector2d& u, const Eigen::Vector2d& v, const Eigen::Vector2d& w) {
  const double scale = std::max({(b - a).norm(), (c - a).norm(), 1e-12});
  if ((b - a).cross(c - a).norm() < 1e-6 * scale * scale) return true;
  const Eigen::Vector2d uv = v - u, uw = w - u;
  return std::abs(uv.x() * uw.y() - uv.y() * uw.x()) < 1e-12;
}

int RequiredIterations(int inliers, int n, double confidence, int max_iterations) {
  const double w = static_cast<double>(inliers) / n;
  const double p_good = std::pow(w, kSampleSize);
  if (p_good >= 1.0) return 0;
  if (p_good <= 0.0) return max_iterations;
  const double k = std::log(1 - confidence) / std::log(1 - p_good);
  return static_cast<int>(std::min<double>(max_iterations, std::ceil(k)));
}

bool RunLoRansac(const std::vector<Eigen::Vector2d>& p2, const std::vector<Eigen::Vector3d>& p3,
                 double threshold2, const AbsolutePoseOptions& o, Rigid3d* best_pose, Scored* best,
                 int* iterations, bool* all_degenerate) {
  const int n = static_cast<int>(p2.size());
  std::mt19937_64 rng(o.seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  const cv::Mat identity = cv::Mat::eye(3, 3, CV_64F);
  int needed = o.max_iterations;
  *all_degenerate = true;
  bool found = false;
  int it = 0;
  for (; it < std::max(needed, o.min_iterations) && it < o.max_iterations; ++it) {
    int s[kSampleSize];
    s[0] = pick(rng);
    do s[1] = pick(rng);
    while (s[1] == s[0]);
    do s[2] = pick(rng);
    while (s[2] == s[0] || s[2] == s[1]);
    if (Degenerate(p3[s[0]], p3[s[1]], p3[s[2]], p2[s[0]], p2[s[1]], p2[s[2]])) continue;
    *all_degenerate = false;
    cv::Mat object(3, 3, CV_64F), image(3, 2, CV_64F);
    for (int k = 0; k < kSampleSize; ++k) {
      for (int d = 0; d < 3; ++d) object.at<double>(k, d) = p3[s[k]][d];
      for (int d = 0; d < 2; ++d) image.at<double>(k, d) = p2[s[k]][d];
    }
    std::vector<cv::Mat> rvecs, tvecs;
    int solutions = 0;
    try {
      solutions =
          cv::solveP3P(object, image, identity, cv::noArray(), rvecs, tvecs, cv::SOLVEPNP_AP3P);
    } catch (const cv::Exception&) {
      continue;
    }
    for (int k = 0; k < solutions; ++k) {
      Rigid3d pose = FromRvecTvec(rvecs[k], tvecs[k]);
      if (!pose.translation.allFinite()) continue;
      Scored score = Score(pose, p2, p3, threshold2);
      if (!Better(score, *best)) continue;
      if (score.num_inliers >= kMinInliers) LocalOptimize(&pose, &score, p2, p3, threshold2);
      *best = score;
      *best_pose = pose;
      found = true;
      needed = RequiredIterations(best->num_inliers, n, o.confidence, o.max_iterations);
    }
  }
  *iterations = it;
  return found;
}

bool RunUsac(const std::vector<Eigen::Vector2d>& p2, const std::vector<Eigen::Vector3d>& p3,
             double focal_px, const AbsolutePoseOptions& o, Rigid3d* pose, int* iterations) {
  // USAC works in pixels: an undistorted pinhole camera with the given focal length.
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (size_t i = 0; i < p2.size(); ++i) {
    object.emplace_back(p3[i].x(), p3[i].y(), p3[i].z());
    image.emplace_back(focal_px * p2[i].x(), focal_px * p2[i].y());
  }
  const cv::Mat k = (cv::Mat_<double>(3, 3) << focal_px, 0, 0, 0, focal_px, 0, 0, 0, 1);
  cv::Mat rvec, tvec, inliers;
  bool ok = false;
  try {
    ok = cv::solvePnPRansac(object, image, k, cv::noArray(), rvec, tvec, false, o.max_iterations,
                            static_cast<float>(o.max_error_px), o.confidence, inliers,
                            cv::USAC_DEFAULT);
  } catch (const cv::Exception&) {
    ok = false;
  }
  *iterations = o.max_iterations;  // OpenCV does not report it
  if (!ok || rvec.empty()) return false;
  *pose = FromRvecTvec(rvec, tvec);
  return pose->translation.allFinite();
}

struct ReprojectionCost {
  ReprojectionCost(const Eigen::Vector2d& x, const Eigen::Vector3d& X, double f)
      : x_(x), X_(X), f_(f) {}
  template <typename T>
  bool operator()(const T* rotation, const T* translation, T* residual) const {
    const T X[3] = {T(X_.x()), T(X_.y()), T(X_.z())};
    T p[3];
    ceres::AngleAxisRotatePoint(rotation, X, p);
    for (int i = 0; i < 3; ++i) p[i] += translation[i];
    if (p[2] <= T(1e-9)) {
      residual[0] = residual[1] = T(1e3);
      return true;
    }
    residual[0] = T(f_) * (p[0] / p[2] - T(x_.x()));
    residual[1] = T(f_) * (p[1] / p[2] - T(x_.y()));
    return true;
  }
  Eigen::Vector2d x_;
  Eigen::Vector3d X_;
  double f_;
};

Rigid3d Refine(const Rigid3d& start, const std::vector<Eigen::Vector2d>& p2,
               const std::vector<Eigen::Vector3d>& p3, const std::vector<char>& inliers,
               double focal_px, double threshold_px, double cauchy_px) {
  const Eigen::AngleAxisd aa(start.rotation);
  Eigen::Vector3d rotation = aa.angle() * aa.axis();
  Eigen::Vector3d translation = start.translation;
  ceres::Problem problem;
  for (size_t i = 0; i < p2.size(); ++i) {
    if (!inliers[i]) continue;
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 3, 3>(
            new ReprojectionCost(p2[i], p3[i], focal_px)),
        cauchy_px > 0 ? static_cast<ceres::LossFunction*>(new ceres::CauchyLoss(cauchy_px))
                      : new ceres::HuberLoss(threshold_px),
        rotation.data(), translation.data());
  }
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = 50;
  options.num_threads = 1;
  options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  if (!summary.IsSolutionUsable() || !rotation.allFinite() || !translation.allFinite())
    return start;
  const double angle = rotation.norm();
  const Eigen::Quaterniond q = angle > 0
                                   ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, rotation / angle))
                                   : Eigen::Quaterniond::Identity();
  return Rigid3d(q, translation);
}

}  // namespace

const NameTable<PnpSolver>& PnpSolverNames() {
  static const NameTable<PnpSolver> table = {{"lo-ransac", PnpSolver::kLoRansac},
                                             {"usac", PnpSolver::kUsac}};
  return table;
}

void AbsolutePoseOptions::Check() const {
  CheckOption(max_error_px > 0, "--pnp-threshold-px must be > 0");
  CheckOption(refine_cauchy_px >= 0, "--pnp-refine-cauchy-px must be >= 0");
  CheckOption(confidence > 0 && confidence < 1, "--pnp-confidence must be in (0, 1)");
  CheckOption(max_iterations >= 1 && min_iterations >= 0,
              "--pnp-max-iterations must be >= 1 and the minimum >= 0");
}

double SquaredReprojectionError(const Rigid3d& cam_from_world, const Eigen::Vector2d& point2d,
                                const Eigen::Vector3d& point3d) {
  const Eigen::Vector3d p = cam_from_world * point3d;
  if (!(p.z() > 1e-9)) return std::numeric_limits<double>::infinity();
  return (p.head<2>() / p.z() - point2d).squaredNorm();
}

AbsolutePoseResult EstimateAbsolutePose(const std::vector<Eigen::Vector2d>& points2d,
                                        const std::vector<Eigen::Vector3d>& points3d,
                                        double focal_px, const AbsolutePoseOptions& options) {
  if (points2d.size() != points3d.size())
    throw Error("absolute pose: 2D and 3D point counts differ");
  if (!(focal_px > 0)) throw Error("absolute pose: the focal length must be positive");
  AbsolutePoseResult result;
  if (points2d.size() < static_cast<size_t>(kMinInliers)) return result;
  const double threshold = options.max_error_px / focal_px;
  const double threshold2 = threshold * threshold;
  Rigid3d pose;
  bool found = false;
  if (options.solver == PnpSolver::kUsac) {
    found = RunUsac(points2d, points3d, focal_px, options, &pose, &result.iterations);
    if (!found) {
      result.status = "no_model";
      return result;
    }
  } else {
    Scored best;
    bool all_degenerate = true;
    found = RunLoRansac(points2d, points3d, threshold2, options, &pose, &best, &result.iterations,
                        &all_degenerate);
    if (all_degenerate) {
      result.status = "degenerate";
      return result;
    }
    if (!found || best.num_inliers < kMinInliers) {
      result.status = "no_model";
      return result;
    }
  }
  std::vector<char> inliers;
  Score(pose, points2d, points3d, threshold2, &inliers);
  if (options.refine && std::count(inliers.begin(), inliers.end(), 1) >= kMinInliers) {
    pose = Refine(pose, points2d, points3d, inliers, focal_px, options.max_error_px,
                  options.refine_cauchy_px);
  }
  const Scored final_score = Score(pose, points2d, points3d, threshold2, &result.inliers);
  result.num_inliers = final_score.num_inliers;
  if (result.num_inliers < kMinInliers) {
    result.status = "no_model";
    return result;
  }
  result.cam_from_world = pose;
  result.mean_error_px = 0;
  for (size_t i = 0; i < points2d.size(); ++i)
    if (result.inliers[i])
      result.mean_error_px +=
          std::sqrt(SquaredReprojectionError(pose, points2d[i], points3d[i])) * focal_px;
  result.mean_error_px /= result.num_inliers;
  result.status = "ok";
  return result;
}

}  // namespace vloc
