#include "common/camera/camera.h"

#include <cmath>
#include <limits>

#include <Eigen/Dense>

#include "common/util/error.h"

namespace vloc {
namespace {

struct ModelInfo {
  CameraModelId id;
  const char* name;
  int num_params;
};

constexpr ModelInfo kModels[] = {
    {CameraModelId::kSimplePinhole, "SIMPLE_PINHOLE", 3},
    {CameraModelId::kPinhole, "PINHOLE", 4},
    {CameraModelId::kSimpleRadial, "SIMPLE_RADIAL", 4},
    {CameraModelId::kRadial, "RADIAL", 5},
    {CameraModelId::kOpenCV, "OPENCV", 8},
    {CameraModelId::kOpenCVFisheye, "OPENCV_FISHEYE", 8},
    {CameraModelId::kFullOpenCV, "FULL_OPENCV", 12},
};

const ModelInfo& Info(CameraModelId id) {
  for (const ModelInfo& info : kModels) {
    if (info.id == id) return info;
  }
  throw Error("unknown camera model id " + std::to_string(static_cast<int>(id)));
}

// fx, fy, cx, cy first (else f, cx, cy).
bool HasTwoFocals(CameraModelId model) {
  return model == CameraModelId::kPinhole || model == CameraModelId::kOpenCV ||
         model == CameraModelId::kOpenCVFisheye || model == CameraModelId::kFullOpenCV;
}

// The distortion of every supported model: radial k1..k6 (FULL_OPENCV's rational form; the
// others leave k3..k6 at 0), tangential p1, p2, or the fisheye polynomial in theta.
struct Distortion {
  bool fisheye = false;
  double k1 = 0, k2 = 0, k3 = 0, k4 = 0, k5 = 0, k6 = 0, p1 = 0, p2 = 0;

  bool IsZero() const {
    return k1 == 0 && k2 == 0 && k3 == 0 && k4 == 0 && k5 == 0 && k6 == 0 && p1 == 0 && p2 == 0;
  }
};

Distortion DistortionOf(const Camera& camera) {
  const std::vector<double>& p = camera.params;
  Distortion d;
  switch (camera.model) {
    case CameraModelId::kSimpleRadial:
      d.k1 = p[3];
      break;
    case CameraModelId::kRadial:
      d.k1 = p[3], d.k2 = p[4];
      break;
    case CameraModelId::kOpenCV:
      d.k1 = p[4], d.k2 = p[5], d.p1 = p[6], d.p2 = p[7];
      break;
    case CameraModelId::kOpenCVFisheye:
      d.fisheye = true;
      d.k1 = p[4], d.k2 = p[5], d.k3 = p[6], d.k4 = p[7];
      break;
    case CameraModelId::kFullOpenCV:
      d.k1 = p[4], d.k2 = p[5], d.p1 = p[6], d.p2 = p[7];
      d.k3 = p[8], d.k4 = p[9], d.k5 = p[10], d.k6 = p[11];
      break;
    default:
      break;
  }
  return d;
}

// OPENCV's distortion (and its special cases RADIAL, SIMPLE_RADIAL) with its analytic Jacobian
// w.r.t. the undistorted coordinates.
Eigen::Vector2d DistortOpenCV(const Distortion& d, const Eigen::Vector2d& x,
                              Eigen::Matrix2d* jacobian) {
  const double u = x.x(), v = x.y();
  const double uu = u * u, vv = v * v, uv = u * v, r2 = uu + vv;
  const double radial = d.k1 * r2 + d.k2 * r2 * r2;
  const Eigen::Vector2d out(u + u * radial + 2 * d.p1 * uv + d.p2 * (r2 + 2 * uu),
                            v + v * radial + 2 * d.p2 * uv + d.p1 * (r2 + 2 * vv));
  if (jacobian != nullptr) {
    const double dradial = d.k1 + 2 * d.k2 * r2;  // d(radial)/d(r2)
    (*jacobian)(0, 0) = 1 + radial + 2 * uu * dradial + 2 * d.p1 * v + 6 * d.p2 * u;
    (*jacobian)(0, 1) = 2 * uv * dradial + 2 * d.p1 * u + 2 * d.p2 * v;
    (*jacobian)(1, 0) = 2 * uv * dradial + 2 * d.p2 * v + 2 * d.p1 * u;
    (*jacobian)(1, 1) = 1 + radial + 2 * vv * dradial + 2 * d.p2 * u + 6 * d.p1 * v;
  }
  return out;
}

// FULL_OPENCV's rational radial distortion and OPENCV_FISHEYE's equidistant one (COLMAP 3.8's
// formulas, camera.h).
Eigen::Vector2d DistortGeneral(const Distortion& d, const Eigen::Vector2d& x) {
  const double u = x.x(), v = x.y();
  const double uu = u * u, vv = v * v, uv = u * v, r2 = uu + vv;
  if (d.fisheye) {
    const double r = std::sqrt(r2);
    if (r < std::numeric_limits<double>::epsilon()) return x;
    const double theta = std::atan(r), t2 = theta * theta, t4 = t2 * t2, t6 = t4 * t2, t8 = t4 * t4;
    const double theta_d = theta * (1 + d.k1 * t2 + d.k2 * t4 + d.k3 * t6 + d.k4 * t8);
    return x * (theta_d / r);
  }
  const double r4 = r2 * r2, r6 = r4 * r2;
  const double radial =
      (1 + d.k1 * r2 + d.k2 * r4 + d.k3 * r6) / (1 + d.k4 * r2 + d.k5 * r4 + d.k6 * r6);
  return {u * radial + 2 * d.p1 * uv + d.p2 * (r2 + 2 * uu),
          v * radial + 2 * d.p2 * uv + d.p1 * (r2 + 2 * vv)};
}

// Distorted normalized coordinates and their Jacobian w.r.t. the undistorted ones (analytic for
// OPENCV and its special cases; central differences otherwise, as COLMAP's
// IterativeUndistortion).
Eigen::Vector2d Distort(const Distortion& d, const Eigen::Vector2d& x, Eigen::Matrix2d* jacobian) {
  const bool general = d.fisheye || d.k3 != 0 || d.k4 != 0 || d.k5 != 0 || d.k6 != 0;
  if (!general) return DistortOpenCV(d, x, jacobian);
  if (jacobian != nullptr) {
    for (int axis = 0; axis < 2; ++axis) {
      const double h = std::max(1e-10, std::abs(x[axis]) * 1e-6);
      Eigen::Vector2d plus = x, minus = x;
      plus[axis] += h, minus[axis] -= h;
      jacobian->col(axis) = (DistortGeneral(d, plus) - DistortGeneral(d, minus)) / (2 * h);
    }
  }
  return DistortGeneral(d, x);
}

}  // namespace

CameraModelId CameraModelFromName(const std::string& name) {
  for (const ModelInfo& info : kModels) {
    if (name == info.name) return info.id;
  }
  throw Error("unsupported camera model '" + name +
              "' (supported: SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV)");
}

std::string CameraModelName(CameraModelId model) { return Info(model).name; }
int CameraModelNumParams(CameraModelId model) { return Info(model).num_params; }

Camera Camera::Create(CameraModelId model, int width, int height, std::vector<double> params) {
  const ModelInfo& info = Info(model);
  if (static_cast<int>(params.size()) != info.num_params) {
    throw Error(std::string(info.name) + " takes " + std::to_string(info.num_params) +
                " parameters, got " + std::to_string(params.size()));
  }
  if (width <= 0 || height <= 0) {
    throw Error("camera size must be positive, got " + std::to_string(width) + "x" +
                std::to_string(height));
  }
  for (double p : params) {
    if (!std::isfinite(p)) throw Error("camera parameters must be finite");
  }
  Camera camera;
  camera.model = model;
  camera.width = width;
  camera.height = height;
  camera.params = std::move(params);
  if (!(camera.FocalX() > 0) || !(camera.FocalY() > 0)) {
    throw Error("camera focal length must be positive");
  }
  return camera;
}

Camera Camera::CreatePinhole(int width, int height, double fx, double fy, double cx, double cy) {
  return Create(CameraModelId::kPinhole, width, height, {fx, fy, cx, cy});
}

double Camera::FocalX() const { return params[0]; }
double Camera::FocalY() const { return HasTwoFocals(model) ? params[1] : params[0]; }
double Camera::PrincipalX() const { return HasTwoFocals(model) ? params[2] : params[1]; }
double Camera::PrincipalY() const { return HasTwoFocals(model) ? params[3] : params[2]; }

bool Camera::HasDistortion() const {
  // A fisheye without coefficients is still equidistant, not pinhole.
  const Distortion d = DistortionOf(*this);
  return d.fisheye || !d.IsZero();
}

Eigen::Matrix3d Camera::CalibrationMatrix() const {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  K(0, 0) = FocalX();
  K(1, 1) = FocalY();
  K(0, 2) = PrincipalX();
  K(1, 2) = PrincipalY();
  return K;
}

Eigen::Vector2d Camera::ImgFromCam(const Eigen::Vector2d& normalized) const {
  const Eigen::Vector2d d = Distort(DistortionOf(*this), normalized, nullptr);
  return {FocalX() * d.x() + PrincipalX(), FocalY() * d.y() + PrincipalY()};
}

Eigen::Vector2d Camera::CamFromImg(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d target((pixel.x() - PrincipalX()) / FocalX(),
                               (pixel.y() - PrincipalY()) / FocalY());
  const Distortion d = DistortionOf(*this);
  if (!d.fisheye && d.IsZero()) return target;
  if (d.fisheye) {
    // Equidistant fisheye: the distorted angle theta_d = |target| is a polynomial in theta;
    // Newton on it in one dimension, then r = tan(theta) along the same direction. Angles at
    // or beyond 90 degrees have no ray with z > 0: NaN.
    const double theta_d = target.norm();
    if (theta_d < std::numeric_limits<double>::epsilon()) return target;
    double theta = theta_d;
    for (int iteration = 0; iteration < 100; ++iteration) {
      const double t2 = theta * theta, t4 = t2 * t2, t6 = t4 * t2, t8 = t4 * t4;
      const double f = theta * (1 + d.k1 * t2 + d.k2 * t4 + d.k3 * t6 + d.k4 * t8) - theta_d;
      const double df = 1 + 3 * d.k1 * t2 + 5 * d.k2 * t4 + 7 * d.k3 * t6 + 9 * d.k4 * t8;
      const double step = f / df;
      theta -= step;
      if (std::abs(step) < 1e-15 || !std::isfinite(theta)) break;
    }
    if (!(theta >= 0 && theta < M_PI / 2)) return Eigen::Vector2d::Constant(NAN);
    return target * (std::tan(theta) / theta_d);
  }
  // Newton's method on Distort(x) = target, starting from the distorted point.
  Eigen::Vector2d x = target;
  for (int iteration = 0; iteration < 100; ++iteration) {
    Eigen::Matrix2d jacobian;
    const Eigen::Vector2d residual = Distort(d, x, &jacobian) - target;
    const Eigen::Vector2d step = jacobian.partialPivLu().solve(residual);
    x -= step;
    if (step.squaredNorm() < 1e-30 || !x.allFinite()) break;
  }
  return x;
}

std::optional<Eigen::Vector2d> Camera::Project(const Eigen::Vector3d& point_in_cam) const {
  if (!(point_in_cam.z() > 0)) return std::nullopt;
  return ImgFromCam(point_in_cam.head<2>() / point_in_cam.z());
}

Eigen::Vector3d Camera::Unproject(const Eigen::Vector2d& pixel) const {
  return CamFromImg(pixel).homogeneous();
}

bool Camera::IsInside(const Eigen::Vector2d& pixel) const {
  return pixel.x() >= 0 && pixel.y() >= 0 && pixel.x() <= width && pixel.y() <= height;
}

Camera Camera::Undistorted() const {
  return CreatePinhole(width, height, FocalX(), FocalY(), PrincipalX(), PrincipalY());
}

Eigen::Vector2d Camera::UndistortPixel(const Eigen::Vector2d& pixel) const {
  return Undistorted().ImgFromCam(CamFromImg(pixel));
}

Eigen::Vector2d Camera::DistortPixel(const Eigen::Vector2d& undistorted_pixel) const {
  return ImgFromCam(Undistorted().CamFromImg(undistorted_pixel));
}

Camera Camera::Scaled(double factor) const {
  if (!(factor > 0)) throw Error("camera scale factor must be positive");
  Camera scaled = *this;
  scaled.width = std::max(1, static_cast<int>(std::lround(width * factor)));
  scaled.height = std::max(1, static_cast<int>(std::lround(height * factor)));
  const int num_intrinsics = HasTwoFocals(model) ? 4 : 3;
  for (int i = 0; i < num_intrinsics; ++i) scaled.params[i] *= factor;
  return scaled;
}

}  // namespace vloc
