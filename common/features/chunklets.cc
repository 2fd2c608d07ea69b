#include "common/features/chunklets.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <map>
#include <numeric>
#include <thread>

#include <Eigen/Eigenvalues>
#include <opencv2/imgproc.hpp>

#include "common/util/error.h"
#include "common/util/parallel.h"

namespace vloc {

void AffineSimulationOptions::Check() const {
  CheckOption(!tilts.empty(), "view synthesis needs at least one tilt");
  for (double t : tilts) CheckOption(t >= 1 && t <= 16, "tilts must be in [1, 16]");
  CheckOption(longitude_step_deg > 0 && longitude_step_deg <= 180,
              "the longitude step must be in (0, 180] degrees");
  CheckOption(antialias_sigma >= 0, "the anti-aliasing sigma must be >= 0");
}

void ChunkletOptions::Check() const {
  CheckOption(max_distance_px > 0, "the chunklet distance must be positive");
  CheckOption(min_area_ratio > 0 && min_area_ratio <= 1, "the chunklet area ratio is in (0, 1]");
  CheckOption(max_angle_rad > 0, "the chunklet angle must be positive");
  CheckOption(max_chunklets >= 0, "the chunklet budget must be >= 0");
}

std::vector<std::pair<double, double>> AffineViewParameters(
    const AffineSimulationOptions& options) {
  options.Check();
  std::vector<std::pair<double, double>> out;
  for (double t : options.tilts) {
    if (t == 1.0) {
      out.insert(out.begin(), {1.0, 0.0});  // one view: longitude means nothing without tilt
      continue;
    }
    const double step = options.longitude_step_deg / t;
    for (double phi = 0; phi < 180.0 - 1e-9; phi += step) out.push_back({t, phi});
  }
  return out;
}

AffineView SynthesizeAffineView(const cv::Mat& gray, double tilt, double longitude_deg,
                                double antialias_sigma) {
  AffineView view;
  view.tilt = tilt;
  view.longitude_deg = longitude_deg;
  const cv::Mat full(gray.size(), CV_8UC1, cv::Scalar(255));
  if (tilt == 1.0 && longitude_deg == 0.0) {
    view.image = gray;
    view.mask = full;
    return view;
  }
  // Rotation about the origin into a canvas that holds the whole rotated image.
  const double a = longitude_deg * M_PI / 180;
  Eigen::Matrix2d R;
  R << std::cos(a), -std::sin(a), std::sin(a), std::cos(a);
  Eigen::Vector2d lo(1e300, 1e300), hi(-1e300, -1e300);
  for (const Eigen::Vector2d& corner :
       {Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(gray.cols - 0.5, -0.5),
        Eigen::Vector2d(-0.5, gray.rows - 0.5),
        Eigen::Vector2d(gray.cols - 0.5, gray.rows - 0.5)}) {
    lo = lo.cwiseMin(R * corner);
    hi = hi.cwiseMax(R * corner);
  }
  const Eigen::Vector2d b_rot = Eigen::Vector2d(-0.5, -0.5) - lo;
  const cv::Size rotated_size(static_cast<int>(std::ceil(hi.x() - lo.x())),
                              static_cast<int>(std::ceil(hi.y() - lo.y())));
  const cv::Mat M =
      (cv::Mat_<double>(2, 3) << R(0, 0), R(0, 1), b_rot.x(), R(1, 0), R(1, 1), b_rot.y());
  cv::Mat rotated, mask;
  cv::warpAffine(gray, rotated, M, rotated_size, cv::INTER_LINEAR, cv::BORDER_CONSTANT, 0);
  cv::warpAffine(full, mask, M, rotated_size, cv::INTER_NEAREST, cv::BORDER_CONSTANT, 0);
  Eigen::Matrix2d S = Eigen::Matrix2d::Identity();
  Eigen::Vector2d b_scale = Eigen::Vector2d::Zero();
  if (tilt > 1.0) {
    // Anti-aliasing along x, then subsampling x by t (pixel centres preserved).
    const double sigma = antialias_sigma * std::sqrt(tilt * tilt - 1);
    if (sigma > 0) {
      const int k = 2 * static_cast<int>(std::ceil(4 * sigma)) + 1;
      cv::GaussianBlur(rotated, rotated, cv::Size(k, 1), sigma, 0, cv::BORDER_REPLICATE);
    }
    const int width = std::max(1, static_cast<int>(std::lround(rotated.cols / tilt)));
    const double sx = static_cast<double>(width) / rotated.cols;
    cv::resize(rotated, rotated, cv::Size(width, rotated.rows), 0, 0, cv::INTER_LINEAR);
    cv::resize(mask, mask, cv::Size(width, mask.rows), 0, 0, cv::INTER_NEAREST);
    S(0, 0) = sx;
    b_scale.x() = 0.5 * sx - 0.5;
  }
  // No keypoints where the descriptor would see the canvas's black corners' edge.
  cv::erode(mask, mask, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(9, 9)));
  view.A = S * R;
  view.b = S * b_rot + b_scale;
  view.image = rotated;
  view.mask = mask;
  return view;
}

LocalFeatures ViewFeatures::AsLocalFeatures() const {
  LocalFeatures f;
  const int n = static_cast<int>(features.size());
  f.keypoints.resize(n, 2);
  f.descriptors = descriptors;
  f.scores.resize(n);
  f.scales.resize(n);
  f.orientations.resize(n);
  for (int i = 0; i < n; ++i) {
    const ViewFeature& v = features[i];
    f.keypoints(i, 0) = static_cast<float>(v.position.x());
    f.keypoints(i, 1) = static_cast<float>(v.position.y());
    f.scores[i] = v.score;
    f.scales[i] = static_cast<float>(std::pow(std::max(v.ellipse.determinant(), 0.0), 0.25));
    double angle = std::atan2(v.orientation.y(), v.orientation.x());
    if (angle < 0) angle += 2 * M_PI;
    f.orientations[i] = static_cast<float>(angle);
  }
  f.image_width = image_width;
  f.image_height = image_height;
  return f;
}

ViewFeatures ExtractViewFeatures(const cv::Mat& gray, const SiftOptions& sift,
                                 const AffineSimulationOptions& options, int threads) {
  if (gray.type() != CV_8UC1 || gray.empty())
    throw Error("view synthesis needs a non-empty 8-bit grey image");
  const std::vector<std::pair<double, double>> parameters = AffineViewParameters(options);
  const int num_views = static_cast<int>(parameters.size());
  std::vector<LocalFeatures> per_view(num_views);
  std::vector<AffineView> geometry(num_views);
  std::vector<std::string> errors(num_views);
  std::atomic<int> next{0};
  auto work = [&] {
    for (int v = next++; v < num_views; v = next++) {
      try {
        AffineView view = SynthesizeAffineView(gray, parameters[v].first, parameters[v].second,
                                               options.antialias_sigma);
        per_view[v] = ExtractSift(view.image, sift, view.mask);
        view.image.release();
        view.mask.release();
        geometry[v] = view;
      } catch (const std::exception& e) {
        errors[v] = e.what();
      }
    }
  };
  const int workers = std::min(ResolveThreads(threads), num_views);
  std::vector<std::thread> pool;
  for (int t = 1; t < workers; ++t) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
  for (const std::string& e : errors)
    if (!e.empty()) throw Error("view synthesis: " + e);

  ViewFeatures out;
  out.views = num_views;
  out.image_width = gray.cols;
  out.image_height = gray.rows;
  int total = 0;
  for (const LocalFeatures& f : per_view) total += f.size();
  out.descriptors.resize(per_view.empty() ? 128 : per_view[0].descriptors.rows(), total);
  out.features.reserve(total);
  for (int v = 0; v < num_views; ++v) {
    const LocalFeatures& f = per_view[v];
    const Eigen::Matrix2d A_inv = geometry[v].A.inverse();
    const Eigen::Matrix2d AtA_inv = (geometry[v].A.transpose() * geometry[v].A).inverse();
    for (int i = 0; i < f.size(); ++i) {
      ViewFeature g;
      const Eigen::Vector2d u(f.keypoints(i, 0), f.keypoints(i, 1));
      g.position = A_inv * (u - geometry[v].b);
      const double s = f.scales[i];
      g.ellipse = s * s * AtA_inv;
      g.orientation =
          (A_inv * Eigen::Vector2d(std::cos(f.orientations[i]), std::sin(f.orientations[i])))
              .normalized();
      g.score = f.scores[i];
      g.view = v;
      out.descriptors.col(static_cast<Eigen::Index>(out.features.size())) = f.descriptors.col(i);
      out.features.push_back(g);
    }
  }
  return out;
}

namespace {

// Eq. 2.6 (area ratio symmetric, see the header).
bool SameKeypoint(const ViewFeature& a, const ViewFeature& b, const ChunkletOptions& o) {
  if ((a.position - b.position).norm() >= o.max_distance_px) return false;
  const double det_a = a.ellipse.determinant(), det_b = b.ellipse.determinant();
  if (!(det_a > 0 && det_b > 0)) return false;
  const double r = std::sqrt(det_a / det_b);
  if (std::min(r, 1 / r) <= o.min_area_ratio) return false;
  const double c = std::clamp(a.orientation.dot(b.orientation), -1.0, 1.0);
  return std::acos(c) < o.max_angle_rad;
}

struct Group {
  std::vector<int> members;  // seed first
  float score = 0;
};

}  // namespace

Chunklets GroupChunklets(const ViewFeatures& views, const ChunkletOptions& options) {
  options.Check();
  const int n = static_cast<int>(views.features.size());
  const int dim = static_cast<int>(views.descriptors.rows());
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return views.features[a].score > views.features[b].score; });
  // Features by grid cell of the distance threshold: neighbours are in the 3 x 3 cells around.
  const double cell = options.max_distance_px;
  auto key = [&](const Eigen::Vector2d& p) {
    return std::make_pair(static_cast<int64_t>(std::floor(p.x() / cell)),
                          static_cast<int64_t>(std::floor(p.y() / cell)));
  };
  std::map<std::pair<int64_t, int64_t>, std::vector<int>> grid;
  for (int i = 0; i < n; ++i) grid[key(views.features[i].position)].push_back(i);
  std::vector<char> grouped(n, 0);
  std::vector<Group> groups;
  for (int seed : order) {
    if (grouped[seed]) continue;
    grouped[seed] = 1;
    Group g;
    g.members.push_back(seed);
    g.score = views.features[seed].score;
    const auto [cx, cy] = key(views.features[seed].position);
    for (int64_t dy = -1; dy <= 1; ++dy) {
      for (int64_t dx = -1; dx <= 1; ++dx) {
        auto it = grid.find({cx + dx, cy + dy});
        if (it == grid.end()) continue;
        for (int j : it->second) {
          if (!grouped[j] && SameKeypoint(views.features[seed], views.features[j], options)) {
            grouped[j] = 1;
            g.members.push_back(j);
          }
        }
      }
    }
    std::sort(g.members.begin() + 1, g.members.end());
    groups.push_back(std::move(g));
  }
  // The largest chunklets first (seen from most views), then the strongest.
  std::stable_sort(groups.begin(), groups.end(), [](const Group& a, const Group& b) {
    if (a.members.size() != b.members.size()) return a.members.size() > b.members.size();
    return a.score > b.score;
  });
  if (options.max_chunklets > 0 && static_cast<int>(groups.size()) > options.max_chunklets)
    groups.resize(options.max_chunklets);

  const int m = static_cast<int>(groups.size());
  Chunklets out;
  LocalFeatures& f = out.features;
  f.keypoints.resize(m, 2);
  f.descriptors.resize(dim, m);
  f.scores.resize(m);
  f.scales.resize(m);
  f.orientations.resize(m);
  f.image_width = views.image_width;
  f.image_height = views.image_height;
  DescriptorVariation& var = out.variation;
  var.sizes.resize(m);
  var.offsets.resize(m + 1);
  var.offsets[0] = 0;
  std::vector<Eigen::VectorXf> basis;
  std::vector<float> eigenvalues;
  for (int c = 0; c < m; ++c) {
    const std::vector<int>& members = groups[c].members;
    const int k = static_cast<int>(members.size());
    Eigen::Vector2d position = Eigen::Vector2d::Zero(), orientation = Eigen::Vector2d::Zero();
    double scale = 0;
    Eigen::MatrixXd X(dim, k);
    for (int j = 0; j < k; ++j) {
      const ViewFeature& v = views.features[members[j]];
      position += v.position;
      orientation += v.orientation;
      scale += std::pow(std::max(v.ellipse.determinant(), 0.0), 0.25);
      X.col(j) = views.descriptors.col(members[j]).cast<double>();
    }
    const Eigen::VectorXd mean = X.rowwise().mean();
    X.colwise() -= mean;
    f.keypoints(c, 0) = static_cast<float>(position.x() / k);
    f.keypoints(c, 1) = static_cast<float>(position.y() / k);
    f.descriptors.col(c) = mean.cast<float>();
    f.scores[c] = groups[c].score;
    f.scales[c] = static_cast<float>(scale / k);
    double angle = std::atan2(orientation.y(), orientation.x());
    if (angle < 0) angle += 2 * M_PI;
    f.orientations[c] = static_cast<float>(angle);
    var.sizes[c] = k;
    if (k == 1) ++out.singletons;
    // Eq. 2.7 through the k x k Gram matrix: Sigma = X X^T / k shares its non-zero
    // eigenvalues with X^T X / k, and u = X v / sqrt(k lambda).
    int rank = 0;
    if (k > 1) {
      const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(X.transpose() * X / k);
      const double largest = eig.eigenvalues().maxCoeff();
      for (int e = k - 1; e >= 0 && rank < k - 1; --e) {
        const double lambda = eig.eigenvalues()[e];
        if (!(lambda > 1e-9 * largest) || !(lambda > 0)) break;
        basis.push_back((X * eig.eigenvectors().col(e) / std::sqrt(k * lambda)).cast<float>());
        eigenvalues.push_back(static_cast<float>(lambda));
        ++rank;
      }
    }
    var.offsets[c + 1] = var.offsets[c] + rank;
  }
  var.basis.resize(dim, static_cast<Eigen::Index>(basis.size()));
  for (size_t i = 0; i < basis.size(); ++i) var.basis.col(static_cast<Eigen::Index>(i)) = basis[i];
  var.eigenvalues = Eigen::Map<Eigen::VectorXf>(eigenvalues.data(),
                                                static_cast<Eigen::Index>(eigenvalues.size()));
  return out;
}

CommonCovariance::CommonCovariance(int dimension)
    : scatter_(Eigen::MatrixXd::Zero(dimension, dimension)) {}

void CommonCovariance::Add(const DescriptorVariation& v) {
  if (v.basis.cols() > 0 && v.basis.rows() != scatter_.rows()) {
    throw Error("common covariance: descriptor dimension " + std::to_string(v.basis.rows()) +
                ", expected " + std::to_string(scatter_.rows()));
  }
  // sum_i N_i Sigma_i = B B^T with the columns of B scaled by sqrt(N_i lambda).
  Eigen::MatrixXd B(scatter_.rows(), v.basis.cols());
  for (int i = 0; i < v.size(); ++i) {
    for (int k = v.offsets[i]; k < v.offsets[i + 1]; ++k)
      B.col(k) = v.basis.col(k).cast<double>() * std::sqrt(double(v.sizes[i]) * v.eigenvalues[k]);
    features_ += v.sizes[i];
  }
  scatter_.selfadjointView<Eigen::Lower>().rankUpdate(B);  // the lower triangle only
}

Eigen::MatrixXd CommonCovariance::Covariance() const {
  if (features_ == 0) throw Error("common covariance: no chunklets were added");
  const Eigen::MatrixXd full = scatter_.selfadjointView<Eigen::Lower>();
  return full / static_cast<double>(features_);
}

}  // namespace vloc
