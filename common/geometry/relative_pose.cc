#include "common/geometry/relative_pose.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <ceres/sphere_manifold.h>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "common/util/error.h"

namespace vloc {
namespace {

constexpr int kSampleSize = 8;
constexpr int kMinInliers = 8;
constexpr int kLocalRounds = 4;

struct Scored {
  int num_inliers = 0;
  double cost = std::numeric_limits<double>::infinity();  // truncated squared sines (MSAC)
};

bool Better(const Scored& a, const Scored& b) {
  return a.num_inliers > b.num_inliers || (a.num_inliers == b.num_inliers && a.cost < b.cost);
}

// The sine of the angular epipolar error (see the header); 1 where a bearing is the epipole.
double EpipolarSine(const Eigen::Matrix3d& e, const Eigen::Vector3d& f0,
                    const Eigen::Vector3d& f1) {
  const Eigen::Vector3d n0 = e * f0, n1 = e.transpose() * f1;
  const double l0 = n0.norm(), l1 = n1.norm();
  if (l0 < 1e-15 || l1 < 1e-15) return 1.0;
  return std::min(1.0, std::max(std::abs(f1.dot(n0)) / l0, std::abs(f0.dot(n1)) / l1));
}

// Least-squares E over the correspondences `index`, projected onto the essential manifold;
// false when the linear system has more than a one-dimensional null space (degenerate set).
bool FitLinear(const std::vector<Eigen::Vector3d>& f0, const std::vector<Eigen::Vector3d>& f1,
               const std::vector<int>& index, Eigen::Matrix3d* essential) {
  Eigen::Matrix<double, 9, 9> normal = Eigen::Matrix<double, 9, 9>::Zero();
  for (int i : index) {
    Eigen::Matrix<double, 9, 1> a;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) a(3 * r + c) = f1[i](r) * f0[i](c);
    normal.selfadjointView<Eigen::Lower>().rankUpdate(a);
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> eig(
      normal.selfadjointView<Eigen::Lower>());
  if (eig.info() != Eigen::Success) return false;
  const Eigen::Matrix<double, 9, 1>& values = eig.eigenvalues();  // ascending
  if (!(values(8) > 0) || values(1) < 1e-12 * values(8)) return false;
  Eigen::Matrix3d e;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) e(r, c) = eig.eigenvectors()(3 * r + c, 0);
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(e, Eigen::ComputeFullU | Eigen::ComputeFullV);
  *essential = svd.matrixU() * Eigen::Vector3d(1, 1, 0).asDiagonal() * svd.matrixV().transpose();
  *essential /= essential->norm() / std::sqrt(2.0);
  return essential->allFinite();
}

Scored Score(const Eigen::Matrix3d& e, const std::vector<Eigen::Vector3d>& f0,
             const std::vector<Eigen::Vector3d>& f1, double max_sine) {
  Scored s;
  s.cost = 0;
  const double t2 = max_sine * max_sine;
  for (size_t i = 0; i < f0.size(); ++i) {
    const double sine = EpipolarSine(e, f0[i], f1[i]);
    if (sine <= max_sine) ++s.num_inliers;
    s.cost += std::min(sine * sine, t2);
  }
  return s;
}

std::vector<int> InlierIndex(const Eigen::Matrix3d& e, const std::vector<Eigen::Vector3d>& f0,
                             const std::vector<Eigen::Vector3d>& f1, double max_sine) {
  std::vector<int> index;
  for (size_t i = 0; i < f0.size(); ++i)
    if (EpipolarSine(e, f0[i], f1[i]) <= max_sine) index.push_back(static_cast<int>(i));
  return index;
}

// The local optimization of LO-RANSAC: re-fit on the inliers while that improves the score.
void LocalOptimize(Eigen::Matrix3d* e, Scored* score, const std::vector<Eigen::Vector3d>& f0,
                   const std::vector<Eigen::Vector3d>& f1, double max_sine) {
  for (int round = 0; round < kLocalRounds; ++round) {
    Eigen::Matrix3d refit;
    if (!FitLinear(f0, f1, InlierIndex(*e, f0, f1, max_sine), &refit)) return;
    const Scored s = Score(refit, f0, f1, max_sine);
    if (!Better(s, *score)) return;
    *e = refit;
    *score = s;
  }
}

Eigen::Matrix3d Skew(const Eigen::Vector3d& t) {
  Eigen::Matrix3d s;
  s << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  return s;
}

// Both angular errors of one correspondence under E = [t]x R: f1 . (t x R f0) over |t x R f0|
// and over |f1 x t| (= |E^T f1|).
struct EpipolarCost {
  EpipolarCost(const Eigen::Vector3d& f0, const Eigen::Vector3d& f1) : f0_(f0), f1_(f1) {}
  template <typename T>
  bool operator()(const T* rotation, const T* translation, T* residual) const {
    const T f0[3] = {T(f0_.x()), T(f0_.y()), T(f0_.z())};
    const T f1[3] = {T(f1_.x()), T(f1_.y()), T(f1_.z())};
    T r0[3], n0[3], n1[3];
    ceres::AngleAxisRotatePoint(rotation, f0, r0);
    ceres::CrossProduct(translation, r0, n0);
    ceres::CrossProduct(f1, translation, n1);
    const T numerator = ceres::DotProduct(f1, n0);
    const T l0 = ceres::sqrt(ceres::DotProduct(n0, n0) + T(1e-24));
    const T l1 = ceres::sqrt(ceres::DotProduct(n1, n1) + T(1e-24));
    residual[0] = numerator / l0;
    residual[1] = numerator / l1;
    return true;
  }
  Eigen::Vector3d f0_, f1_;
};

Rigid3d RefinePose(const Rigid3d& start, const std::vector<Eigen::Vector3d>& f0,
                   const std::vector<Eigen::Vector3d>& f1, const std::vector<int>& inliers,
                   double scale) {
  const Eigen::AngleAxisd aa(start.rotation);
  Eigen::Vector3d rotation = aa.angle() * aa.axis();
  Eigen::Vector3d translation = start.translation.normalized();
  ceres::Problem problem;
  for (int i : inliers) {
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<EpipolarCost, 2, 3, 3>(new EpipolarCost(f0[i], f1[i])),
        new ceres::CauchyLoss(scale), rotation.data(), translation.data());
  }
  problem.SetManifold(translation.data(), new ceres::SphereManifold<3>());
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = 50;
  options.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  const double angle = rotation.norm();
  const Eigen::Quaterniond q = angle > 0
                                   ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, rotation / angle))
                                   : Eigen::Quaterniond::Identity();
  return Rigid3d(q, translation.normalized());
}

int RequiredIterations(int inliers, int n, double confidence, int max_iterations) {
  const double p_good = std::pow(static_cast<double>(inliers) / n, kSampleSize);
  if (p_good >= 1.0) return 0;
  if (p_good <= 0.0) return max_iterations;
  const double k = std::log(1 - confidence) / std::log(1 - p_good);
  return static_cast<int>(std::min<double>(max_iterations, std::ceil(k)));
}

}  // namespace

void EssentialOptions::Check() const {
  CheckOption(max_error_rad > 0 && max_error_rad < M_PI / 2,
              "the essential matrix's angular threshold must be in (0, pi/2)");
  CheckOption(confidence > 0 && confidence < 1, "--confidence must be in (0, 1)");
  CheckOption(max_iterations >= 1 && min_iterations >= 0,
              "--max-iterations must be >= 1 and the minimum >= 0");
}

double EpipolarAngle(const Eigen::Matrix3d& essential, const Eigen::Vector3d& bearing0,
                     const Eigen::Vector3d& bearing1) {
  return std::asin(EpipolarSine(essential, bearing0.normalized(), bearing1.normalized()));
}

EssentialResult EstimateEssentialFromBearings(const std::vector<Eigen::Vector3d>& bearings0,
                                              const std::vector<Eigen::Vector3d>& bearings1,
                                              const EssentialOptions& options) {
  options.Check();
  if (bearings0.size() != bearings1.size())
    throw Error("essential matrix: bearing lists of different lengths");
  const int n = static_cast<int>(bearings0.size());
  EssentialResult result;
  result.inliers.assign(n, 0);
  if (n < kSampleSize) return result;
  std::vector<Eigen::Vector3d> f0(n), f1(n);
  for (int i = 0; i < n; ++i) {
    const double l0 = bearings0[i].norm(), l1 = bearings1[i].norm();
    if (!(l0 > 0) || !(l1 > 0) || !bearings0[i].allFinite() || !bearings1[i].allFinite())
      throw Error("essential matrix: bearing " + std::to_string(i) + " is zero or not finite");
    f0[i] = bearings0[i] / l0;
    f1[i] = bearings1[i] / l1;
  }
  const double max_sine = std::sin(options.max_error_rad);

  std::mt19937_64 rng(options.seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  Scored best;
  Eigen::Matrix3d best_e = Eigen::Matrix3d::Zero();
  bool found = false;
  int needed = options.max_iterations;
  int it = 0;
  std::vector<int> sample(kSampleSize);
  for (; it < std::max(needed, options.min_iterations) && it < options.max_iterations; ++it) {
    for (int k = 0; k < kSampleSize; ++k) {
      int s;
      do s = pick(rng);
      while (std::find(sample.begin(), sample.begin() + k, s) != sample.begin() + k);
      sample[k] = s;
    }
    Eigen::Matrix3d e;
    if (!FitLinear(f0, f1, sample, &e)) continue;
    Scored score = Score(e, f0, f1, max_sine);
    if (!Better(score, best)) continue;
    if (score.num_inliers >= kMinInliers) LocalOptimize(&e, &score, f0, f1, max_sine);
    best = score;
    best_e = e;
    found = true;
    needed = RequiredIterations(best.num_inliers, n, options.confidence, options.max_iterations);
  }
  result.iterations = it;
  if (!found || best.num_inliers < kMinInliers) {
    result.status = "no_model";
    return result;
  }
  std::vector<int> inliers = InlierIndex(best_e, f0, f1, max_sine);
  std::vector<char> use(n, 0);
  for (int i : inliers) use[i] = 1;
  result.cam1_from_cam0 = RelativePoseFromEssential(best_e, f0, f1, use);
  if (options.refine) {
    const Rigid3d refined = RefinePose(result.cam1_from_cam0, f0, f1, inliers, max_sine);
    const Eigen::Matrix3d e = Skew(refined.translation) * refined.rotation.toRotationMatrix();
    const Scored score = Score(e, f0, f1, max_sine);
    if (e.allFinite() && refined.translation.allFinite() && score.num_inliers >= kMinInliers &&
        score.cost < best.cost) {
      best = score;
      best_e = e / (e.norm() / std::sqrt(2.0));
      result.cam1_from_cam0 = refined;
      result.refined = true;
      inliers = InlierIndex(best_e, f0, f1, max_sine);
    }
  }
  result.status = "ok";
  result.essential = best_e;
  for (int i : inliers) result.inliers[i] = 1;
  result.num_inliers = static_cast<int>(inliers.size());
  return result;
}

Rigid3d RelativePoseFromEssential(const Eigen::Matrix3d& essential,
                                  const std::vector<Eigen::Vector3d>& bearings0,
                                  const std::vector<Eigen::Vector3d>& bearings1,
                                  const std::vector<char>& use, int* in_front) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(essential, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d u = svd.matrixU(), v = svd.matrixV();
  if (u.determinant() < 0) u.col(2) *= -1;
  if (v.determinant() < 0) v.col(2) *= -1;
  Eigen::Matrix3d w;
  w << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  const Eigen::Matrix3d rotations[2] = {u * w * v.transpose(), u * w.transpose() * v.transpose()};
  Rigid3d best;
  int best_count = -1;
  for (const Eigen::Matrix3d& r : rotations) {
    for (const double sign : {1.0, -1.0}) {
      const Eigen::Vector3d t = sign * u.col(2);
      int count = 0;
      for (size_t i = 0; i < bearings0.size(); ++i) {
        if (i < use.size() && !use[i]) continue;
        // Depths l0, l1 with l1 f1 ~ l0 R f0 + t (midpoint of the two rays).
        const Eigen::Vector3d a = r * bearings0[i].normalized(), b = bearings1[i].normalized();
        const double ab = a.dot(b), det = 1 - ab * ab;
        if (det < 1e-12) continue;  // parallel rays: a point at infinity says nothing
        const double l0 = (-a.dot(t) + ab * b.dot(t)) / det;
        const double l1 = (b.dot(t) - ab * a.dot(t)) / det;
        if (l0 > 0 && l1 > 0) ++count;
      }
      if (count > best_count) {
        best_count = count;
        best = Rigid3d(Eigen::Quaterniond(r), t);
      }
    }
  }
  if (in_front != nullptr) *in_front = std::max(best_count, 0);
  return best;
}

}  // namespace vloc
