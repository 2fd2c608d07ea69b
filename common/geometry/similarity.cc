#include "common/geometry/similarity.h"

#include <algorithm>
#include <cmath>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include "common/util/error.h"
#include "common/util/random.h"

namespace vloc {

namespace {

Eigen::Vector3d Mean(const std::vector<Eigen::Vector3d>& p) {
  Eigen::Vector3d m = Eigen::Vector3d::Zero();
  for (const auto& x : p) m += x;
  return m / static_cast<double>(p.size());
}

template <typename T>
std::vector<T> Pick(const std::vector<T>& v, const std::vector<int>& idx) {
  std::vector<T> out;
  out.reserve(idx.size());
  for (int i : idx) out.push_back(v[i]);
  return out;
}

double Residual(const Sim3d& t, const Eigen::Vector3d& src, const Eigen::Vector3d& dst,
                bool use_altitude) {
  const Eigen::Vector3d d = t * src - dst;
  return use_altitude ? d.norm() : d.head<2>().norm();
}

// Ceres residual of one correspondence under dst = exp(log_s) R src + t; R either from a
// quaternion (7DoF) or from yaw about z after the fixed upright rotation (5DoF).
struct SimilarityResidual {
  Eigen::Vector3d src, dst;
  bool use_altitude;
  template <typename T>
  bool Residual(const T* rotated, const T* log_scale, const T* t, T* r) const {
    const T s = ceres::exp(log_scale[0]);
    for (int k = 0; k < (use_altitude ? 3 : 2); ++k) r[k] = s * rotated[k] + t[k] - T(dst[k]);
    return true;
  }
};

struct Residual7 : SimilarityResidual {
  template <typename T>
  bool operator()(const T* q_wxyz, const T* log_scale, const T* t, T* r) const {
    const T p[3] = {T(src.x()), T(src.y()), T(src.z())};
    T rotated[3];
    ceres::QuaternionRotatePoint(q_wxyz, p, rotated);
    return Residual(rotated, log_scale, t, r);
  }
};

struct Residual5 : SimilarityResidual {  // src already upright
  template <typename T>
  bool operator()(const T* yaw, const T* log_scale, const T* t, T* r) const {
    const T c = ceres::cos(yaw[0]), s = ceres::sin(yaw[0]);
    const T rotated[3] = {c * src.x() - s * src.y(), s * src.x() + c * src.y(), T(src.z())};
    return Residual(rotated, log_scale, t, r);
  }
};

// How many of the points are apart from each other by more than `tolerance` (greedy).
int CountDistinct(const std::vector<Eigen::Vector3d>& p, const std::vector<int>& idx,
                  double tolerance) {
  std::vector<Eigen::Vector3d> kept;
  for (int i : idx) {
    bool near = false;
    for (const auto& k : kept) near = near || (p[i] - k).norm() <= tolerance;
    if (!near) kept.push_back(p[i]);
  }
  return static_cast<int>(kept.size());
}

}  // namespace

std::optional<Sim3d> EstimateSim3Umeyama(const std::vector<Eigen::Vector3d>& src,
                                         const std::vector<Eigen::Vector3d>& dst) {
  const size_t n = src.size();
  if (n < 3 || dst.size() != n) return std::nullopt;
  const Eigen::Vector3d ms = Mean(src), md = Mean(dst);
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  double var = 0;
  for (size_t i = 0; i < n; ++i) {
    cov += (dst[i] - md) * (src[i] - ms).transpose();
    var += (src[i] - ms).squaredNorm();
  }
  cov /= static_cast<double>(n);
  var /= static_cast<double>(n);
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d d = svd.singularValues();
  // Collinear (rank 1) or coincident points: the rotation is not determined.
  if (var <= 1e-24 || d(1) <= 1e-9 * d(0)) return std::nullopt;
  Eigen::Matrix3d s = Eigen::Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) s(2, 2) = -1;
  const Eigen::Matrix3d r = svd.matrixU() * s * svd.matrixV().transpose();
  const double scale = (d.asDiagonal() * s).trace() / var;
  return Sim3d(scale, Eigen::Quaterniond(r), md - scale * (r * ms));
}

Eigen::Quaterniond UprightRotation(const Eigen::Vector3d& gravity) {
  return Eigen::Quaterniond::FromTwoVectors(gravity.normalized(), Eigen::Vector3d(0, 0, -1));
}

std::optional<Sim3d> EstimateSim3Upright(const std::vector<Eigen::Vector3d>& src,
                                         const std::vector<Eigen::Vector3d>& dst, bool use_altitude,
                                         bool fixed_yaw) {
  const size_t n = src.size();
  if (n < 2 || dst.size() != n) return std::nullopt;
  const Eigen::Vector3d ms = Mean(src), md = Mean(dst);
  double a = 0, b = 0, zz = 0, den_xy = 0, den_z = 0;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d p = src[i] - ms, q = dst[i] - md;
    a += p.x() * q.x() + p.y() * q.y();
    b += p.x() * q.y() - p.y() * q.x();
    zz += p.z() * q.z();
    den_xy += p.x() * p.x() + p.y() * p.y();
    den_z += p.z() * p.z();
  }
  if (den_xy <= 1e-24) return std::nullopt;  // no horizontal extent: yaw undetermined
  const double yaw = fixed_yaw ? 0.0 : std::atan2(b, a);
  const double num = (fixed_yaw ? a : std::hypot(a, b)) + (use_altitude ? zz : 0.0);
  const double scale = num / (den_xy + (use_altitude ? den_z : 0.0));
  if (!(scale > 0)) return std::nullopt;
  const Eigen::Quaterniond r(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
  return Sim3d(scale, r, md - scale * (r * ms));
}

Eigen::Quaterniond MedianRotation(const std::vector<Eigen::Quaterniond>& cam_from_model,
                                  const std::vector<Eigen::Quaterniond>& cam_from_world) {
  const size_t n = std::min(cam_from_model.size(), cam_from_world.size());
  if (n == 0) return Eigen::Quaterniond::Identity();
  std::vector<Eigen::Quaterniond> r(n);
  for (size_t i = 0; i < n; ++i)
    r[i] = (cam_from_world[i].conjugate() * cam_from_model[i]).normalized();
  size_t medoid = 0;
  double best = INFINITY;
  for (size_t i = 0; i < n; ++i) {
    double sum = 0;
    for (size_t j = 0; j < n; ++j) sum += r[i].angularDistance(r[j]);
    if (sum < best) best = sum, medoid = i;
  }
  Eigen::Vector4d mean = Eigen::Vector4d::Zero();
  for (size_t i = 0; i < n; ++i) {
    if (r[i].angularDistance(r[medoid]) > 5 * M_PI / 180) continue;
    const double sign = r[i].coeffs().dot(r[medoid].coeffs()) < 0 ? -1.0 : 1.0;
    mean += sign * r[i].coeffs();
  }
  return Eigen::Quaterniond(mean.normalized());  // coeffs order x, y, z, w
}

Eigen::Vector3d UprightGravity(const std::vector<Eigen::Quaterniond>& cam_from_model) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const Eigen::Quaterniond& r : cam_from_model)
    sum += r.conjugate() * Eigen::Vector3d::UnitY();
  if (sum.norm() < 1e-9) return Eigen::Vector3d(0, 0, -1);
  return sum.normalized();
}

Eigen::Vector3d MedianGravity(const std::vector<Eigen::Quaterniond>& cam_from_model,
                              const std::vector<Eigen::Quaterniond>& cam_from_world) {
  if (cam_from_model.empty() || cam_from_model.size() != cam_from_world.size()) {
    throw Error("gravity needs at least one camera with both orientations");
  }
  std::vector<double> c[3];
  for (size_t i = 0; i < cam_from_model.size(); ++i) {
    const Eigen::Vector3d g =
        cam_from_model[i].inverse() * (cam_from_world[i] * Eigen::Vector3d(0, 0, -1));
    for (int k = 0; k < 3; ++k) c[k].push_back(g[k]);
  }
  Eigen::Vector3d g;
  for (int k = 0; k < 3; ++k) {
    std::vector<double>& v = c[k];
    std::sort(v.begin(), v.end());
    const size_t m = v.size() / 2;
    g[k] = v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
  }
  if (g.norm() < 1e-9) throw Error("the cameras disagree on gravity (median direction is zero)");
  return g.normalized();
}

double CollinearityRatio(const std::vector<Eigen::Vector3d>& points) {
  if (points.size() < 2) return 0;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& p : points) scatter += (p - mean) * (p - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
  const double largest = eig.eigenvalues()(2), middle = eig.eigenvalues()(1);
  return largest > 0 ? std::sqrt(std::max(0.0, middle) / largest) : 0;
}

const NameTable<GeoModel>& GeoModelNames() {
  static const NameTable<GeoModel> table = {
      {"5dof", GeoModel::k5Dof}, {"7dof", GeoModel::k7Dof}, {"4dof", GeoModel::k4Dof}};
  return table;
}

void GeoRegisterOptions::Check() const {
  CheckOption(threshold_m > 0, "--threshold-m must be > 0");
  CheckOption(max_iterations >= 1, "--max-iterations must be >= 1");
  CheckOption(confidence > 0 && confidence < 1, "--confidence must be in (0, 1)");
  CheckOption(min_distinct_positions >= 2, "--min-positions must be >= 2");
  CheckOption(min_spread_ratio >= 0 && min_spread_ratio < 1,
              "--min-spread-ratio must be in [0, 1)");
}

namespace {

// Ceres refinement of a similarity over its inliers (Cauchy loss at the threshold): yaw, scale
// and translation with gravity (5DoF), the full rotation without. Returns `t` unchanged when
// the solver gives no usable solution.
Sim3d RefineOnInliers(const Sim3d& t, const std::vector<Eigen::Vector3d>& src,
                      const std::vector<Eigen::Vector3d>& geo_centres,
                      const std::vector<int>& best_inliers, bool gravity_known,
                      const GeoRegisterOptions& options, bool fixed_yaw) {
  double log_scale = std::log(t.scale);
  double trans[3] = {t.translation.x(), t.translation.y(), t.translation.z()};
  double q[4] = {t.rotation.w(), t.rotation.x(), t.rotation.y(), t.rotation.z()};
  double yaw = std::atan2(t.rotation.toRotationMatrix()(1, 0), t.rotation.toRotationMatrix()(0, 0));
  ceres::Problem problem;
  const int dims = options.use_altitude ? 3 : 2;
  for (int i : best_inliers) {
    ceres::LossFunction* loss = new ceres::CauchyLoss(options.threshold_m);
    if (gravity_known) {
      auto* f = new ceres::AutoDiffCostFunction<Residual5, ceres::DYNAMIC, 1, 1, 3>(
          new Residual5{{src[i], geo_centres[i], options.use_altitude}}, dims);
      problem.AddResidualBlock(f, loss, &yaw, &log_scale, trans);
    } else {
      auto* f = new ceres::AutoDiffCostFunction<Residual7, ceres::DYNAMIC, 4, 1, 3>(
          new Residual7{{src[i], geo_centres[i], options.use_altitude}}, dims);
      problem.AddResidualBlock(f, loss, q, &log_scale, trans);
    }
  }
  if (!gravity_known) problem.SetManifold(q, new ceres::QuaternionManifold());
  if (gravity_known && fixed_yaw && !best_inliers.empty()) problem.SetParameterBlockConstant(&yaw);
  // Without altitudes the vertical offset is unobservable: keep it.
  if (!options.use_altitude) problem.SetManifold(trans, new ceres::SubsetManifold(3, {2}));
  ceres::Solver::Options so;
  so.max_num_iterations = 50;
  so.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  if (summary.IsSolutionUsable()) {
    const Eigen::Quaterniond r =
        gravity_known ? Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()))
                      : Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
    return Sim3d(std::exp(log_scale), r, Eigen::Vector3d(trans[0], trans[1], trans[2]));
  }
  return t;
}

}  // namespace

GeoRegistration GeoRegister(const std::vector<Eigen::Vector3d>& model_centres,
                            const std::vector<Eigen::Vector3d>& geo_centres,
                            const Eigen::Vector3d& gravity, const GeoRegisterOptions& options,
                            const Eigen::Quaterniond& world_from_model_rotation) {
  GeoRegistration out;
  const int n = static_cast<int>(model_centres.size());
  if (geo_centres.size() != model_centres.size()) throw Error("geo-register: sizes differ");
  // 5DoF: yaw, scale, translation; 4DoF: scale and translation (the rotation given).
  const bool fixed_yaw = options.model == GeoModel::k4Dof;
  const bool gravity_known = options.model == GeoModel::k5Dof || fixed_yaw;
  const int sample_size = gravity_known ? 2 : 3;
  if (n < sample_size) {
    out.message = "too few geotagged cameras (" + std::to_string(n) + ", need " +
                  std::to_string(sample_size) + ")";
    return out;
  }
  Eigen::Quaterniond upright = Eigen::Quaterniond::Identity();
  std::vector<Eigen::Vector3d> src = model_centres;
  if (gravity_known) {
    upright = fixed_yaw ? world_from_model_rotation.normalized() : UprightRotation(gravity);
    for (auto& p : src) p = upright * p;
  }
  auto estimate = [&](const std::vector<int>& idx) -> std::optional<Sim3d> {
    const auto s = Pick(src, idx), d = Pick(geo_centres, idx);
    return gravity_known ? EstimateSim3Upright(s, d, options.use_altitude, fixed_yaw)
                         : EstimateSim3Umeyama(s, d);
  };
  auto inliers_of = [&](const Sim3d& t, std::vector<int>* idx, double* cost) {
    idx->clear();
    *cost = 0;
    for (int i = 0; i < n; ++i) {
      const double r = Residual(t, src[i], geo_centres[i], options.use_altitude);
      if (r <= options.threshold_m) idx->push_back(i);
      *cost += std::min(r, options.threshold_m);
    }
  };

  Random rng(options.seed);
  std::optional<Sim3d> best;
  std::vector<int> best_inliers;
  double best_cost = INFINITY;
  int needed = options.max_iterations;
  for (int it = 0; it < std::min(needed, options.max_iterations); ++it) {
    std::vector<int> sample;
    while (static_cast<int>(sample.size()) < sample_size) {
      const int k = rng.Int(n);
      if (std::find(sample.begin(), sample.end(), k) == sample.end()) sample.push_back(k);
    }
    // Cameras cut from one panorama share a geotag: such a sample fixes no scale.
    if (CountDistinct(geo_centres, sample, options.threshold_m) < sample_size) continue;
    auto model = estimate(sample);
    if (!model) continue;
    std::vector<int> inl;
    double cost;
    inliers_of(*model, &inl, &cost);
    // A hypothesis that explains not even its own sample (noise beyond the threshold) is no
    // model: taking it would also make the iteration bound log(1 - 0) = 0.
    if (static_cast<int>(inl.size()) < sample_size) continue;
    if (inl.size() < best_inliers.size() ||
        (inl.size() == best_inliers.size() && cost >= best_cost))
      continue;
    // Local optimization: re-estimate on the inliers while that helps.
    for (int lo = 0; lo < 4 && static_cast<int>(inl.size()) >= sample_size; ++lo) {
      auto refit = estimate(inl);
      if (!refit) break;
      std::vector<int> inl2;
      double cost2;
      inliers_of(*refit, &inl2, &cost2);
      if (inl2.size() < inl.size() || (inl2.size() == inl.size() && cost2 >= cost)) break;
      model = refit, inl = std::move(inl2), cost = cost2;
    }
    best = model, best_inliers = inl, best_cost = cost;
    const double w = static_cast<double>(inl.size()) / n;
    const double p_good = std::pow(w, sample_size);
    if (p_good >= 1 - 1e-12) break;
    const double bound = std::ceil(std::log(1 - options.confidence) / std::log1p(-p_good));
    needed = bound < options.max_iterations ? static_cast<int>(bound) : options.max_iterations;
  }
  const int distinct = best ? CountDistinct(geo_centres, best_inliers, options.threshold_m) : 0;
  out.distinct_positions = distinct;
  if (best && distinct < options.min_distinct_positions) {
    out.message = "the inliers span only " + std::to_string(distinct) +
                  " distinct geotag positions (need " +
                  std::to_string(options.min_distinct_positions) + ")";
    return out;
  }
  if (!best || static_cast<int>(best_inliers.size()) < sample_size) {
    out.message = gravity_known
                      ? "no consistent similarity (cameras coincide or disagree)"
                      : "no consistent similarity (degenerate: collinear or coincident cameras?)";
    return out;
  }
  if (!gravity_known) {
    // 7DoF: the rotation about the line of (nearly) collinear cameras is fixed by noise only.
    const double ratio = CollinearityRatio(Pick(geo_centres, best_inliers));
    out.spread_ratio = ratio;
    if (ratio < options.min_spread_ratio) {
      out.message = "the inlier cameras are nearly collinear (spread across their line " +
                    std::to_string(ratio) + " of the spread along it, need " +
                    std::to_string(options.min_spread_ratio) +
                    "): the roll about the line is unobservable without gravity (use 5dof)";
      return out;
    }
  }
  const Sim3d t = options.refine ? RefineOnInliers(*best, src, geo_centres, best_inliers,
                                                   gravity_known, options, fixed_yaw)
                                 : *best;
  // world_from_model = t * upright (upright is the identity for 7DoF).
  out.world_from_model = t * Sim3d(1.0, upright, Eigen::Vector3d::Zero());
  out.inliers.assign(n, 0);
  double sq = 0;
  for (int i = 0; i < n; ++i) {
    const double r =
        Residual(out.world_from_model, model_centres[i], geo_centres[i], options.use_altitude);
    if (r <= options.threshold_m) {
      out.inliers[i] = 1;
      ++out.num_inliers;
      sq += r * r;
    }
  }
  out.ok = out.num_inliers >= sample_size;
  if (!out.ok) out.message = "refinement left too few inliers";
  out.rms_residual_m = out.num_inliers ? std::sqrt(sq / out.num_inliers) : 0;
  return out;
}

}  // namespace vloc
