#include "common/localize/view_synthesis.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <set>

#include <Eigen/Eigenvalues>

#include <opencv2/imgproc.hpp>

#include "common/features/dense.h"
#include "common/image/image_io.h"
#include "common/io/format.h"
#include "common/util/error.h"
#include "common/util/parallel.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

}  // namespace

const NameTable<VerificationScore>& VerificationScoreNames() {
  static const NameTable<VerificationScore> table = {{"densepv", VerificationScore::kDensePv},
                                                     {"densenv", VerificationScore::kDenseNv},
                                                     {"densepnv", VerificationScore::kDensePnv}};
  return table;
}

void ViewSynthesisOptions::Check() const {
  CheckOption(scan_radius_m >= 0, "--scan-radius-m must be >= 0");
  CheckOption(point_stride >= 1 && splat_px >= 1, "--point-stride and --splat-px must be >= 1");
  CheckOption(max_splat_px == 0 || max_splat_px >= splat_px,
              "--max-splat-px must be 0 (fixed splats) or >= --splat-px");
  CheckOption(fill_iterations >= 0, "--fill-iterations must be >= 0");
  CheckOption(stride_px >= 1 && width_px >= 8 && width_px % 8 == 0,
              "--pv-stride-px must be >= 1 and --pv-width-px a multiple of 8");
  CheckOption(min_coverage >= 0 && min_coverage <= 1, "--min-coverage must be in [0, 1]");
  CheckOption(min_cells >= 1, "--min-cells must be >= 1");
  CheckOption(quantile >= 0 && quantile <= 1, "--pv-quantile must be in [0, 1]");
  CheckOption(normal_window >= 3 && normal_window % 2 == 1, "--normal-window must be odd, >= 3");
  CheckOption(max_ignored >= 0 && max_ignored <= 1, "--max-ignored must be in [0, 1]");
  CheckOption(!relative || score == VerificationScore::kDensePv,
              "--pv-relative ranks by DensePV's cells: it needs --score densepv");
  lift.Check();
}

ScanIndex BuildScanIndex(const Kapture& mapping, double scan_radius_m) {
  // Sorted names; each image joins the first earlier scan whose centre is within the radius.
  std::vector<std::pair<std::string, Eigen::Vector3d>> centres;
  for (const KaptureRecord& r : mapping.records_camera) {
    const auto pose = mapping.SensorFromWorld(r.timestamp, r.device_id);
    if (pose) centres.emplace_back(r.path, CameraCenter(*pose));
  }
  std::sort(centres.begin(), centres.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  ScanIndex index;
  std::vector<std::pair<std::string, Eigen::Vector3d>> scans;  // id, centre
  for (const auto& [name, c] : centres) {
    std::string id;
    for (const auto& [scan, centre] : scans)
      if ((centre - c).norm() <= scan_radius_m) {
        id = scan;
        break;
      }
    if (id.empty()) {
      id = name;
      scans.emplace_back(name, c);
      index.centre[name] = c;
    }
    index.scan_of[name] = id;
    index.images[id].push_back(name);
  }
  return index;
}

size_t ColouredPoints::Bytes() const {
  return xyz.size() * sizeof(Eigen::Vector3f) + rgb.size() * sizeof(cv::Vec3b) +
         normal.size() * sizeof(Eigen::Vector3f) + size_m.size() * sizeof(float);
}

namespace {

// Camera-frame 3D points of every pixel with valid depth, NaN elsewhere.
cv::Mat LiftAllPixels(const RgbdImage& image, const LiftOptions& lift) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  cv::Mat xyz(image.depth.size(), CV_32FC3, cv::Scalar(nan, nan, nan));
  for (int y = 0; y < image.depth.rows; ++y) {
    const float* d = image.depth.ptr<float>(y);
    cv::Vec3f* out = xyz.ptr<cv::Vec3f>(y);
    for (int x = 0; x < image.depth.cols; ++x) {
      if (!(d[x] > lift.min_depth_m) || !std::isfinite(d[x]) ||
          (lift.max_depth_m > 0 && d[x] > lift.max_depth_m))
        continue;
      const Eigen::Vector3d p =
          image.camera.Unproject({x + 0.5, y + 0.5}) * static_cast<double>(d[x]);
      out[x] = cv::Vec3f(static_cast<float>(p.x()), static_cast<float>(p.y()),
                         static_cast<float>(p.z()));
    }
  }
  return xyz;
}

}  // namespace

Eigen::Vector3f PlaneNormal(const cv::Mat& xyz, int x, int y, int window) {
  const cv::Vec3f& c = xyz.at<cv::Vec3f>(y, x);
  if (!std::isfinite(c[2])) return Eigen::Vector3f::Zero();
  const float tolerance = 0.05f * c[2] + 0.01f;
  const int half = window / 2;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Matrix3d outer = Eigen::Matrix3d::Zero();
  int n = 0;
  for (int v = std::max(0, y - half); v <= std::min(xyz.rows - 1, y + half); ++v) {
    const cv::Vec3f* row = xyz.ptr<cv::Vec3f>(v);
    for (int u = std::max(0, x - half); u <= std::min(xyz.cols - 1, x + half); ++u) {
      if (!std::isfinite(row[u][2]) || std::abs(row[u][2] - c[2]) > tolerance) continue;
      const Eigen::Vector3d p(row[u][0], row[u][1], row[u][2]);
      sum += p;
      outer += p * p.transpose();
      ++n;
    }
  }
  if (n < 6) return Eigen::Vector3f::Zero();
  const Eigen::Vector3d mean = sum / n;
  const Eigen::Matrix3d cov = outer / n - mean * mean.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
  eig.computeDirect(cov);  // closed form: ~10x the iterative solver, enough for a 3x3 fit
  // A plane: the smallest spread clearly below the middle one (not a line or a blob).
  if (!(eig.eigenvalues()(0) < 0.25 * eig.eigenvalues()(1))) return Eigen::Vector3f::Zero();
  Eigen::Vector3d normal = eig.eigenvectors().col(0).normalized();
  if (normal.dot(Eigen::Vector3d(c[0], c[1], c[2])) > 0) normal = -normal;  // faces the camera
  return normal.cast<float>();
}

ColouredPoints LoadScanPoints(const Kapture& mapping, const fs::path& mapping_root,
                              const std::vector<std::string>& images,
                              const ViewSynthesisOptions& options, bool with_normals,
                              int* skipped) {
  ColouredPoints points;
  int missing = 0;
  for (const std::string& name : images) {
    const RgbdLoad load = LoadRgbdImage(mapping, mapping_root, name, options.lift);
    if (!load.image) {
      ++missing;
      continue;
    }
    const RgbdImage& image = *load.image;
    const cv::Mat rgb = ReadImage(RecordsDataDir(mapping_root) / name, ColorMode::kRgb);
    if (rgb.cols != image.depth.cols || rgb.rows != image.depth.rows) {
      ++missing;
      continue;
    }
    const cv::Mat xyz = LiftAllPixels(image, options.lift);
    const Rigid3d world_from_cam = image.cam_from_world.Inverse();
    const Eigen::Matrix3f world_from_cam_rot =
        world_from_cam.rotation.toRotationMatrix().cast<float>();
    // Metres per pixel at unit depth; a point's footprint is point_stride such pixels.
    const float pixel_at_1m = static_cast<float>(1.0 / image.camera.MeanFocal());
    for (int y = 0; y < rgb.rows; y += options.point_stride) {
      const cv::Vec3f* row = xyz.ptr<cv::Vec3f>(y);
      for (int x = 0; x < rgb.cols; x += options.point_stride) {
        if (!std::isfinite(row[x][2])) continue;
        const Eigen::Vector3d p = world_from_cam * Eigen::Vector3d(row[x][0], row[x][1], row[x][2]);
        points.xyz.push_back(p.cast<float>());
        points.rgb.push_back(rgb.at<cv::Vec3b>(y, x));
        points.size_m.push_back(options.point_stride * pixel_at_1m * row[x][2]);
        if (with_normals)
          points.normal.push_back(world_from_cam_rot *
                                  PlaneNormal(xyz, x, y, options.normal_window));
      }
    }
  }
  if (skipped) *skipped = missing;
  return points;
}

Rendering RenderPoints(const std::vector<const ColouredPoints*>& scans, const Camera& camera,
                       const Rigid3d& cam_from_world, const ViewSynthesisOptions& options) {
  Rendering r;
  cv::Mat depth(camera.height, camera.width, CV_32FC1,
                cv::Scalar(std::numeric_limits<float>::infinity()));
  r.rgb = cv::Mat(camera.height, camera.width, CV_8UC3, cv::Scalar(0, 0, 0));
  r.rendered = cv::Mat(camera.height, camera.width, CV_8UC1, cv::Scalar(0));
  bool with_normals = !scans.empty();
  for (const ColouredPoints* points : scans)
    with_normals &= points->normal.size() == points->xyz.size() && !points->xyz.empty();
  if (with_normals) r.normals = cv::Mat(camera.height, camera.width, CV_32FC3, cv::Scalar(0, 0, 0));
  const Eigen::Matrix3d rot = cam_from_world.rotation.toRotationMatrix();
  const Eigen::Matrix3f rot_f = rot.cast<float>();
  const double focal = camera.MeanFocal();
  for (const ColouredPoints* points_ptr : scans) {
    const ColouredPoints& points = *points_ptr;
    const bool adaptive = options.max_splat_px > 0 && points.size_m.size() == points.xyz.size();
    for (size_t i = 0; i < points.xyz.size(); ++i) {
      const Eigen::Vector3d p = rot * points.xyz[i].cast<double>() + cam_from_world.translation;
      if (p.z() <= 1e-3) continue;
      const auto pixel = camera.Project(p);
      if (!pixel) continue;
      // Fixed: a splat_px square at the pixel. Footprint: the square [x - h, x + h] of the
      // point's projected size, rounded outwards, so neighbouring splats leave no cracks.
      int u0, v0, u1, v1;
      if (adaptive) {
        const double h = 0.5 * std::clamp<double>(focal * points.size_m[i] / p.z(),
                                                  options.splat_px, options.max_splat_px);
        u0 = static_cast<int>(std::floor(pixel->x() - h));
        v0 = static_cast<int>(std::floor(pixel->y() - h));
        u1 = static_cast<int>(std::ceil(pixel->x() + h));
        v1 = static_cast<int>(std::ceil(pixel->y() + h));
      } else {
        u0 = static_cast<int>(std::floor(pixel->x())) - options.splat_px / 2;
        v0 = static_cast<int>(std::floor(pixel->y())) - options.splat_px / 2;
        u1 = u0 + options.splat_px;
        v1 = v0 + options.splat_px;
      }
      const float z = static_cast<float>(p.z());
      cv::Vec3f normal(0, 0, 0);
      if (with_normals && !points.normal[i].isZero()) {
        const Eigen::Vector3f n = rot_f * points.normal[i];
        normal = cv::Vec3f(n.x(), n.y(), n.z());
      }
      for (int v = std::max(0, v0); v < std::min(camera.height, v1); ++v) {
        float* zb = depth.ptr<float>(v);
        cv::Vec3b* colour = r.rgb.ptr<cv::Vec3b>(v);
        uint8_t* mark = r.rendered.ptr<uint8_t>(v);
        for (int u = std::max(0, u0); u < std::min(camera.width, u1); ++u) {
          if (z >= zb[u]) continue;
          zb[u] = z;
          colour[u] = points.rgb[i];
          mark[u] = 255;
          if (with_normals) r.normals.at<cv::Vec3f>(v, u) = normal;
        }
      }
    }
  }
  r.coverage = cv::countNonZero(r.rendered) / static_cast<double>(r.rendered.total());
  // Hole filling for description: normalized 3x3 averaging of the filled pixels, repeated.
  cv::Mat colour, weight;
  r.rgb.convertTo(colour, CV_32FC3);
  r.rendered.convertTo(weight, CV_32FC1, 1.0 / 255);
  for (int it = 0; it < options.fill_iterations; ++it) {
    cv::Mat c_sum, w_sum;
    std::vector<cv::Mat> planes(3);
    cv::split(colour, planes);
    for (cv::Mat& pl : planes) {
      cv::multiply(pl, weight, pl);
      cv::boxFilter(pl, pl, CV_32F, cv::Size(3, 3), cv::Point(-1, -1), false);
    }
    cv::boxFilter(weight, w_sum, CV_32F, cv::Size(3, 3), cv::Point(-1, -1), false);
    for (int y = 0; y < weight.rows; ++y) {
      float* w = weight.ptr<float>(y);
      const float* ws = w_sum.ptr<float>(y);
      cv::Vec3f* c = colour.ptr<cv::Vec3f>(y);
      for (int x = 0; x < weight.cols; ++x) {
        if (w[x] > 0 || ws[x] <= 0) continue;
        c[x] = cv::Vec3f(planes[0].at<float>(y, x), planes[1].at<float>(y, x),
                         planes[2].at<float>(y, x)) /
               ws[x];
        w[x] = 1;
      }
    }
  }
  colour.convertTo(r.rgb, CV_8UC3);
  return r;
}

namespace {

// Sums over axis-aligned boxes of an image (1 to 3 channels), through its integral image.
class BoxSums {
 public:
  explicit BoxSums(const cv::Mat& image) { cv::integral(image, integral_, CV_64F); }
  // Per-channel sum over [x0, x1) x [y0, y1).
  cv::Vec3d Sum(int x0, int y0, int x1, int y1) const {
    const int c = integral_.channels();
    cv::Vec3d out(0, 0, 0);  // up to 3 channels; no allocation per cell
    const double* a = integral_.ptr<double>(y1) + x1 * c;
    const double* b = integral_.ptr<double>(y0) + x1 * c;
    const double* d = integral_.ptr<double>(y1) + x0 * c;
    const double* e = integral_.ptr<double>(y0) + x0 * c;
    for (int k = 0; k < c; ++k) out[k] = a[k] - b[k] - d[k] + e[k];
    return out;
  }

 private:
  cv::Mat integral_;
};

// The unit mean of the non-zero normals of a box, or zero if fewer than a quarter of its
// pixels have one.
Eigen::Vector3d MeanNormal(const BoxSums& normals, const BoxSums& valid, int x0, int y0, int x1,
                           int y1) {
  const double count = valid.Sum(x0, y0, x1, y1)[0];
  if (count < 0.25 * (x1 - x0) * (y1 - y0) || count <= 0) return Eigen::Vector3d::Zero();
  const cv::Vec3d s = normals.Sum(x0, y0, x1, y1);
  const Eigen::Vector3d n(s[0], s[1], s[2]);
  return n.norm() > 1e-9 ? Eigen::Vector3d(n.normalized()) : Eigen::Vector3d::Zero();
}

cv::Mat NonZeroMask(const cv::Mat& normals) {
  cv::Mat mask(normals.size(), CV_32FC1);
  for (int y = 0; y < normals.rows; ++y) {
    const cv::Vec3f* n = normals.ptr<cv::Vec3f>(y);
    float* m = mask.ptr<float>(y);
    for (int x = 0; x < normals.cols; ++x) m[x] = n[x] == cv::Vec3f(0, 0, 0) ? 0.0f : 1.0f;
  }
  return mask;
}

// The q-quantile as an order statistic (the value at rank floor(q * (n - 1) + 0.5)): q = 0.5 is
// the upper median the scores always used. Not eval's Quantile, which interpolates (and which
// this layer does not depend on).
double QuantileOf(std::vector<double> values, double q) {
  if (values.empty()) return 0;
  const size_t k = std::min(values.size() - 1,
                            static_cast<size_t>(q * static_cast<double>(values.size() - 1) + 0.5));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(k), values.end());
  return values[k];
}

}  // namespace

bool VerificationScores::Empty(const ViewSynthesisOptions& options) const {
  return (options.score == VerificationScore::kDenseNv ? normal_cells : cells) < options.min_cells;
}

VerificationScores ScoreRendering(const QueryView& query, const Rendering& rendering,
                                  const ViewSynthesisOptions& options) {
  VerificationScores s;
  const cv::Mat& query_rgb = query.rgb;
  if (query_rgb.size() != rendering.rgb.size())
    throw Error("view synthesis: the rendering and the query differ in size");
  if (!query.normals.empty() && query.normals.size() != query_rgb.size())
    throw Error("view synthesis: the query's normal map differs from the image in size");
  if (!query.ignore.empty() && query.ignore.size() != query_rgb.size())
    throw Error("view synthesis: the query's label map differs from the image in size");
  {
    // PSNR over the really rendered pixels: how well the rendering reproduces the query.
    cv::Mat diff;
    cv::absdiff(query_rgb, rendering.rgb, diff);
    diff.convertTo(diff, CV_32FC3);
    diff = diff.mul(diff);
    if (cv::countNonZero(rendering.rendered) > 0) {
      const cv::Scalar mean = cv::mean(diff, rendering.rendered);
      const double mse = (mean[0] + mean[1] + mean[2]) / 3.0;
      s.psnr = mse > 0 ? 10 * std::log10(255.0 * 255.0 / mse) : 99.0;
    }
  }
  cv::Mat qg, rg;
  cv::cvtColor(query_rgb, qg, cv::COLOR_RGB2GRAY);
  cv::cvtColor(rendering.rgb, rg, cv::COLOR_RGB2GRAY);
  // Every region with any gradient is described; cells are paired by grid position.
  const LocalFeatures qf = DenseRootSiftFeatures(qg, options.stride_px, options.width_px, -1);
  const LocalFeatures rf = DenseRootSiftFeatures(rg, options.stride_px, options.width_px, -1);
  const int first = options.width_px / 2;
  const int cols = (query_rgb.cols - 2 * first) / options.stride_px + 1;
  const int rows = (query_rgb.rows - 2 * first) / options.stride_px + 1;
  s.error_map = cv::Mat(std::max(rows, 0), std::max(cols, 0), CV_32FC1,
                        cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  auto cell_of = [&](const LocalFeatures& f, Eigen::Index i) {
    return std::make_pair(
        static_cast<int>(std::lround(f.keypoints(i, 1) - first)) / options.stride_px,
        static_cast<int>(std::lround(f.keypoints(i, 0) - first)) / options.stride_px);
  };
  std::map<std::pair<int, int>, Eigen::Index> render_cells, query_cells;
  for (Eigen::Index i = 0; i < rf.size(); ++i) render_cells[cell_of(rf, i)] = i;
  for (Eigen::Index i = 0; i < qf.size(); ++i) query_cells[cell_of(qf, i)] = i;
  // The cells textured in either image (or in the query only).
  std::set<std::pair<int, int>> textured;
  if (options.min_contrast > 0) {
    std::vector<const cv::Mat*> sides = {&qg};
    if (!options.contrast_in_query_only) sides.push_back(&rg);
    for (const cv::Mat* g : sides) {
      const LocalFeatures t =
          DenseRootSiftFeatures(*g, options.stride_px, options.width_px, options.min_contrast);
      for (Eigen::Index i = 0; i < t.size(); ++i) textured.insert(cell_of(t, i));
    }
  }
  cv::Mat rendered_f;
  rendering.rendered.convertTo(rendered_f, CV_32FC1, 1.0 / 255);
  const BoxSums coverage(rendered_f);
  std::optional<BoxSums> ignored;
  if (!query.ignore.empty()) {
    cv::Mat ignore_f;
    cv::Mat(query.ignore != 0).convertTo(ignore_f, CV_32FC1, 1.0 / 255);
    ignored.emplace(ignore_f);
  }
  const bool normals = !query.normals.empty() && !rendering.normals.empty();
  std::optional<BoxSums> qn, qn_valid, rn, rn_valid;
  if (normals) {
    qn.emplace(query.normals);
    qn_valid.emplace(NonZeroMask(query.normals));
    rn.emplace(rendering.normals);
    rn_valid.emplace(NonZeroMask(rendering.normals));
  }
  std::vector<double> pv, nv, pnv;
  const int half = options.width_px / 2;
  for (int row = 0; row < rows; ++row) {
    for (int col = 0; col < cols; ++col) {
      const std::pair<int, int> cell(row, col);
      const int cx = first + col * options.stride_px, cy = first + row * options.stride_px;
      const int x0 = std::max(0, cx - half), y0 = std::max(0, cy - half);
      const int x1 = std::min(query_rgb.cols, cx + half), y1 = std::min(query_rgb.rows, cy + half);
      const double area = static_cast<double>(x1 - x0) * (y1 - y0);
      if (area <= 0 || coverage.Sum(x0, y0, x1, y1)[0] / area < options.min_coverage) continue;
      if (ignored && ignored->Sum(x0, y0, x1, y1)[0] / area > options.max_ignored) {
        ++s.ignored_cells;
        continue;
      }
      double s_n = std::numeric_limits<double>::quiet_NaN();
      if (normals) {
        const Eigen::Vector3d a = MeanNormal(*qn, *qn_valid, x0, y0, x1, y1);
        const Eigen::Vector3d b = MeanNormal(*rn, *rn_valid, x0, y0, x1, y1);
        if (!a.isZero() && !b.isZero()) {
          s_n = a.dot(b);
          nv.push_back(s_n);
        }
      }
      auto q = query_cells.find(cell), r = render_cells.find(cell);
      if (q == query_cells.end() || r == render_cells.end()) continue;
      if (options.min_contrast > 0 && !textured.count(cell)) continue;
      const double d = (qf.descriptors.col(q->second) - rf.descriptors.col(r->second)).norm();
      const double s_d = 1.0 / std::max(d, 1e-3);
      pv.push_back(s_d);
      pnv.push_back((std::isfinite(s_n) ? (1 + std::max(0.0, s_n)) / 2 : 0.5) * s_d);
      s.error_map.at<float>(row, col) = static_cast<float>(d);
    }
  }
  s.cells = static_cast<int>(pv.size());
  s.normal_cells = static_cast<int>(nv.size());
  if (s.cells >= options.min_cells) {
    s.densepv = QuantileOf(pv, options.quantile);
    s.densepnv = QuantileOf(pnv, options.quantile);
  }
  if (s.normal_cells >= options.min_cells) s.densenv = QuantileOf(nv, options.quantile);
  switch (options.score) {
    case VerificationScore::kDensePv:
      s.score = s.densepv;
      break;
    case VerificationScore::kDenseNv:
      s.score = s.densenv;
      break;
    case VerificationScore::kDensePnv:
      s.score = s.densepnv;
      break;
  }
  return s;
}

std::vector<double> RelativeDensePv(const std::vector<cv::Mat>& error_maps, int min_cells) {
  const size_t n = error_maps.size();
  std::vector<double> sum(n, 0.0);
  std::vector<int> count(n, 0);
  if (n == 0) return {};
  const cv::Size size = error_maps[0].size();
  for (const cv::Mat& m : error_maps) {
    if (m.size() != size || (!m.empty() && m.type() != CV_32FC1))
      throw Error("relative DensePV: the candidates' error maps differ in size or type");
  }
  std::vector<double> values;
  std::vector<size_t> who;
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x) {
      values.clear();
      who.clear();
      for (size_t i = 0; i < n; ++i) {
        const float d = error_maps[i].at<float>(y, x);
        if (!std::isfinite(d)) continue;
        values.push_back(1.0 / std::max(static_cast<double>(d), 1e-3));
        who.push_back(i);
      }
      if (values.size() < 2) continue;
      // The median (the mean of the middle two for an even count: with two candidates, each
      // cell counts for one as much as against the other).
      std::vector<double> v = values;
      const size_t h = v.size() / 2;
      std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(h), v.end());
      double median = v[h];
      if (v.size() % 2 == 0)
        median = 0.5 * (median +
                        *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(h)));
      for (size_t k = 0; k < who.size(); ++k) {
        sum[who[k]] += values[k] - median;
        ++count[who[k]];
      }
    }
  }
  std::vector<double> out(n, std::numeric_limits<double>::quiet_NaN());
  for (size_t i = 0; i < n; ++i)
    if (count[i] >= min_cells) out[i] = sum[i] / count[i];
  return out;
}

void ScanGraphOptions::Check() const {
  CheckOption(nearest_scans >= 1, "--graph-nearest-scans must be >= 1");
  CheckOption(min_overlap >= 0 && min_overlap <= 1, "--graph-min-overlap must be in [0, 1]");
  CheckOption(sample_px >= 1 && depth_downsample >= 1,
              "--graph-sample-px and --graph-depth-downsample must be >= 1");
  CheckOption(depth_tolerance > 0, "--graph-depth-tolerance must be > 0");
}

namespace {

// A database image reduced to what the scan graph tests: pose, camera, depth at 1/n, and its
// own samples as world points (every sample_px-th pixel; `total` counts those without depth).
struct GraphImage {
  Camera camera;  // of the full image
  Rigid3d cam_from_world;
  cv::Mat depth;  // CV_32FC1 at 1/n resolution (nearest), 0 = none
  std::vector<Eigen::Vector3d> samples;
  int total = 0;
};

// Whether some image of the scan sees `world` at its depth (within the relative tolerance).
bool ScanSees(const std::vector<const GraphImage*>& scan, const Eigen::Vector3d& world,
              const ScanGraphOptions& options) {
  for (const GraphImage* image : scan) {
    const Eigen::Vector3d p = image->cam_from_world * world;
    if (p.z() <= 1e-3) continue;
    const auto pixel = image->camera.Project(p);
    if (!pixel) continue;
    const int u = static_cast<int>(pixel->x() / options.depth_downsample);
    const int v = static_cast<int>(pixel->y() / options.depth_downsample);
    if (u < 0 || v < 0 || u >= image->depth.cols || v >= image->depth.rows) continue;
    const float d = image->depth.at<float>(v, u);
    if (d > 0 && std::abs(p.z() - d) <= options.depth_tolerance * d) return true;
  }
  return false;
}

}  // namespace

ScanGraph BuildScanGraph(const Kapture& mapping, const fs::path& mapping_root,
                         const ScanIndex& scans, const ScanGraphOptions& options,
                         const LiftOptions& lift, int threads) {
  options.Check();
  std::vector<std::string> names;
  for (const auto& [name, scan] : scans.scan_of) names.push_back(name);
  // Every image's depth, reduced; images without usable depth take no part.
  std::vector<std::optional<GraphImage>> images(names.size());
  ParallelFor(static_cast<int>(names.size()), threads, [&](int i) {
    const RgbdLoad load = LoadRgbdImage(mapping, mapping_root, names[i], lift);
    if (!load.image) return;
    const RgbdImage& image = *load.image;
    GraphImage g{image.camera, image.cam_from_world, cv::Mat(), {}, 0};
    cv::resize(image.depth, g.depth, cv::Size(), 1.0 / options.depth_downsample,
               1.0 / options.depth_downsample, cv::INTER_NEAREST);
    const Rigid3d world_from_cam = image.cam_from_world.Inverse();
    for (int y = options.sample_px / 2; y < image.depth.rows; y += options.sample_px)
      for (int x = options.sample_px / 2; x < image.depth.cols; x += options.sample_px) {
        ++g.total;
        const float d = image.depth.at<float>(y, x);
        if (!(d > lift.min_depth_m) || !std::isfinite(d)) continue;
        g.samples.push_back(world_from_cam *
                            (image.camera.Unproject({x + 0.5, y + 0.5}) * static_cast<double>(d)));
      }
    images[i] = std::move(g);
  });
  std::map<std::string, std::vector<const GraphImage*>> scan_images;
  for (size_t i = 0; i < names.size(); ++i)
    if (images[i]) scan_images[scans.scan_of.at(names[i])].push_back(&*images[i]);
  ScanGraph graph;
  std::vector<std::vector<std::pair<std::string, double>>> links(names.size());
  ParallelFor(static_cast<int>(names.size()), threads, [&](int i) {
    if (!images[i]) return;
    const GraphImage& image = *images[i];
    const std::string& own = scans.scan_of.at(names[i]);
    // The nearest other scans by centre.
    const Eigen::Vector3d centre = CameraCenter(image.cam_from_world);
    std::vector<std::pair<double, std::string>> near;
    for (const auto& [id, c] : scans.centre)
      if (id != own && scan_images.count(id)) near.emplace_back((c - centre).norm(), id);
    std::sort(near.begin(), near.end());
    if (static_cast<int>(near.size()) > options.nearest_scans) near.resize(options.nearest_scans);
    for (const auto& [distance, id] : near) {
      int seen = 0;
      for (const Eigen::Vector3d& w : image.samples)
        seen += ScanSees(scan_images.at(id), w, options);
      const double overlap = image.total > 0 ? static_cast<double>(seen) / image.total : 0.0;
      if (overlap > options.min_overlap) links[i].emplace_back(id, overlap);
    }
  });
  for (size_t i = 0; i < names.size(); ++i) graph.links[names[i]] = links[i];
  graph.parameters = {{"nearest_scans", options.nearest_scans},
                      {"min_overlap", options.min_overlap},
                      {"sample_px", options.sample_px},
                      {"depth_downsample", options.depth_downsample},
                      {"depth_tolerance", options.depth_tolerance}};
  return graph;
}

void WriteScanGraph(const fs::path& path, const ScanGraph& graph) {
  nlohmann::json images = nlohmann::json::object();
  for (const auto& [image, links] : graph.links) {
    nlohmann::json list = nlohmann::json::array();
    for (const auto& [scan, overlap] : links)
      list.push_back({{"scan", scan}, {"overlap", overlap}});
    images[image] = list;
  }
  WriteJsonArtifact(path, kScanGraphFormat, {{"parameters", graph.parameters}, {"images", images}});
}

ScanGraph ReadScanGraph(const fs::path& path, const ScanIndex& scans) {
  const nlohmann::json j = ReadJsonArtifact(path, kScanGraphFormat);
  ScanGraph graph;
  try {
    graph.parameters = j.value("parameters", nlohmann::json::object());
    for (const auto& [image, list] : j.at("images").items()) {
      if (!scans.scan_of.count(image))
        throw FormatError(path.string(), "image '" + image +
                                             "' is not a posed mapping image of "
                                             "this dataset (a graph of another dataset?)");
      auto& links = graph.links[image];
      for (const nlohmann::json& l : list) {
        const std::string scan = l.at("scan").get<std::string>();
        if (!scans.images.count(scan))
          throw FormatError(path.string(), "scan '" + scan + "' is not a scan of this dataset");
        links.emplace_back(scan, l.at("overlap").get<double>());
      }
    }
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(path.string(), std::string("malformed scan graph: ") + e.what());
  }
  return graph;
}

}  // namespace vloc
