#include "common/camera/camera.h"

#include <cmath>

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
};

const ModelInfo& Info(CameraModelId id) {
  for (const ModelInfo& info : kModels) {
    if (info.id == id) return info;
  }
  throw Error("unknown camera model id " + std::to_string(static_cast<int>(id)));
}

// All supported models are special cases of OPENCV's k1, k2, p1, p2.
struct Distortion {
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0;
};

Distortion DistortionOf(const Camera& camera) {
  const std::vector<double>& p = camera.params;
  switch (camera.model) {
    case CameraModelId::kSimpleRadial:
      return {p[3], 0, 0, 0};
    case CameraModelId::kRadial:
      return {p[3], p[4], 0, 0};
    case CameraModelId::kOpenCV:
      return {p[4], p[5], p[6], p[7]};
    default:
      return {};
  }
}

// Distorted normalized coordinates and their Jacobian w.r.t. the undistorted ones.
Eigen::Vector2d Distort(const Distortion& d, const Eigen::Vector2d& x, Eigen::Matrix2d* jacobian) {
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
double Camera::FocalY() const {
  return model == CameraModelId::kPinhole || model == CameraModelId::kOpenCV ? params[1]
                                                                             : params[0];
}
double Camera::PrincipalX() const {
  return model == CameraModelId::kPinhole || model == CameraModelId::kOpenCV ? params[2]
                                                                             : params[1];
}
double Camera::PrincipalY() const {
  return model == CameraModelId::kPinhole || model == CameraModelId::kOpenCV ? params[3]
                                                                             : params[2];
}

bool Camera::HasDistortion() const {
  const Distortion d = DistortionOf(*this);
  return d.k1 != 0 || d.k2 != 0 || d.p1 != 0 || d.p2 != 0;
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
  if (d.k1 == 0 && d.k2 == 0 && d.p1 == 0 && d.p2 == 0) return target;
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
  const bool two_focals = model == CameraModelId::kPinhole || model == CameraModelId::kOpenCV;
  const int num_intrinsics = two_focals ? 4 : 3;
  for (int i = 0; i < num_intrinsics; ++i) scaled.params[i] *= factor;
  return scaled;
}

}  // namespace vloc
