#include "common/localize/view_synthesis.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

#include <opencv2/imgproc.hpp>

#include "common/features/dense.h"
#include "common/image/image_io.h"
#include "common/util/error.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

}  // namespace

void ViewSynthesisOptions::Check() const {
  CheckOption(scan_radius_m >= 0, "--scan-radius-m must be >= 0");
  CheckOption(point_stride >= 1 && splat_px >= 1, "--point-stride and --splat-px must be >= 1");
  CheckOption(fill_iterations >= 0, "--fill-iterations must be >= 0");
  CheckOption(stride_px >= 1 && width_px >= 8 && width_px % 8 == 0,
              "--pv-stride-px must be >= 1 and --pv-width-px a multiple of 8");
  CheckOption(min_coverage >= 0 && min_coverage <= 1, "--min-coverage must be in [0, 1]");
  CheckOption(min_cells >= 1, "--min-cells must be >= 1");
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
    }
    index.scan_of[name] = id;
    index.images[id].push_back(name);
  }
  return index;
}

ColouredPoints LoadScanPoints(const Kapture& mapping, const fs::path& mapping_root,
                              const std::vector<std::string>& images,
                              const ViewSynthesisOptions& options, int* skipped) {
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
    const Rigid3d world_from_cam = image.cam_from_world.Inverse();
    for (int y = 0; y < rgb.rows; y += options.point_stride) {
      for (int x = 0; x < rgb.cols; x += options.point_stride) {
        const float d = image.depth.at<float>(y, x);
        if (!(d > options.lift.min_depth_m) || !std::isfinite(d) ||
            (options.lift.max_depth_m > 0 && d > options.lift.max_depth_m))
          continue;
        const Eigen::Vector3d p =
            world_from_cam * (image.camera.Unproject({x + 0.5, y + 0.5}) * static_cast<double>(d));
        points.xyz.push_back(p.cast<float>());
        points.rgb.push_back(rgb.at<cv::Vec3b>(y, x));
      }
    }
  }
  if (skipped) *skipped = missing;
  return points;
}

Rendering RenderPoints(const ColouredPoints& points, const Camera& camera,
                       const Rigid3d& cam_from_world, const ViewSynthesisOptions& options) {
  Rendering r;
  cv::Mat depth(camera.height, camera.width, CV_32FC1,
                cv::Scalar(std::numeric_limits<float>::infinity()));
  r.rgb = cv::Mat(camera.height, camera.width, CV_8UC3, cv::Scalar(0, 0, 0));
  r.rendered = cv::Mat(camera.height, camera.width, CV_8UC1, cv::Scalar(0));
  const Eigen::Matrix3d rot = cam_from_world.rotation.toRotationMatrix();
  const int half = options.splat_px / 2;
  for (size_t i = 0; i < points.xyz.size(); ++i) {
    const Eigen::Vector3d p = rot * points.xyz[i].cast<double>() + cam_from_world.translation;
    if (p.z() <= 1e-3) continue;
    const auto pixel = camera.Project(p);
    if (!pixel) continue;
    const int u0 = static_cast<int>(std::floor(pixel->x())) - half;
    const int v0 = static_cast<int>(std::floor(pixel->y())) - half;
    const float z = static_cast<float>(p.z());
    for (int v = std::max(0, v0); v < std::min(camera.height, v0 + options.splat_px); ++v) {
      for (int u = std::max(0, u0); u < std::min(camera.width, u0 + options.splat_px); ++u) {
        float& zb = depth.at<float>(v, u);
        if (z >= zb) continue;
        zb = z;
        r.rgb.at<cv::Vec3b>(v, u) = points.rgb[i];
        r.rendered.at<uint8_t>(v, u) = 255;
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

DensePvScore ScoreDensePv(const cv::Mat& query_rgb, const Rendering& rendering,
                          const ViewSynthesisOptions& options) {
  DensePvScore s;
  if (query_rgb.size() != rendering.rgb.size())
    throw Error("DensePV: the rendering and the query differ in size");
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
  std::map<std::pair<int, int>, Eigen::Index> render_cells;
  for (Eigen::Index i = 0; i < rf.size(); ++i) render_cells[cell_of(rf, i)] = i;
  // The cells textured in either image.
  std::set<std::pair<int, int>> textured;
  if (options.min_contrast > 0) {
    for (const cv::Mat* g : {&qg, &rg}) {
      const LocalFeatures t =
          DenseRootSiftFeatures(*g, options.stride_px, options.width_px, options.min_contrast);
      for (Eigen::Index i = 0; i < t.size(); ++i) textured.insert(cell_of(t, i));
    }
  }
  cv::Mat coverage;
  cv::Mat rendered_f;
  rendering.rendered.convertTo(rendered_f, CV_32FC1, 1.0 / 255);
  cv::integral(rendered_f, coverage, CV_64F);
  std::vector<double> similarities;
  const int half = options.width_px / 2;
  for (Eigen::Index i = 0; i < qf.size(); ++i) {
    const auto cell = cell_of(qf, i);
    auto it = render_cells.find(cell);
    if (it == render_cells.end()) continue;
    if (options.min_contrast > 0 && !textured.count(cell)) continue;
    const int cx = static_cast<int>(qf.keypoints(i, 0)), cy = static_cast<int>(qf.keypoints(i, 1));
    const int x0 = std::max(0, cx - half), y0 = std::max(0, cy - half);
    const int x1 = std::min(query_rgb.cols, cx + half), y1 = std::min(query_rgb.rows, cy + half);
    const double area = static_cast<double>(x1 - x0) * (y1 - y0);
    const double covered = coverage.at<double>(y1, x1) - coverage.at<double>(y0, x1) -
                           coverage.at<double>(y1, x0) + coverage.at<double>(y0, x0);
    if (area <= 0 || covered / area < options.min_coverage) continue;
    const double d = (qf.descriptors.col(i) - rf.descriptors.col(it->second)).norm();
    similarities.push_back(1.0 / std::max(d, 1e-3));
    if (cell.first >= 0 && cell.first < s.error_map.rows && cell.second >= 0 &&
        cell.second < s.error_map.cols)
      s.error_map.at<float>(cell.first, cell.second) = static_cast<float>(d);
  }
  s.cells = static_cast<int>(similarities.size());
  if (s.cells < options.min_cells) return s;
  std::nth_element(similarities.begin(), similarities.begin() + similarities.size() / 2,
                   similarities.end());
  s.score = similarities[similarities.size() / 2];
  return s;
}

}  // namespace vloc
