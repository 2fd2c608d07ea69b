#include "common/localize/dense_network.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "common/util/error.h"

namespace vloc {

LocalFeatures FeatureMapToLocalFeatures(const cv::Mat& blob, int image_width, int image_height) {
  if (blob.dims != 4 || blob.size[0] != 1 || blob.depth() != CV_32F)
    throw Error("a dense feature map must be a 1 x C x H x W float blob");
  const int channels = blob.size[1], rows = blob.size[2], cols = blob.size[3];
  const double sx = static_cast<double>(image_width) / cols;
  const double sy = static_cast<double>(image_height) / rows;
  const float* data = blob.ptr<float>();
  const size_t plane = static_cast<size_t>(rows) * cols;
  std::vector<int> kept;
  std::vector<float> norms(plane, 0);
  for (size_t p = 0; p < plane; ++p) {
    double n = 0;
    for (int c = 0; c < channels; ++c) n += double(data[c * plane + p]) * data[c * plane + p];
    norms[p] = static_cast<float>(std::sqrt(n));
    if (norms[p] > 0 && std::isfinite(norms[p])) kept.push_back(static_cast<int>(p));
  }
  LocalFeatures f;
  const Eigen::Index n = static_cast<Eigen::Index>(kept.size());
  f.keypoints.resize(n, 2);
  f.descriptors.resize(channels, n);
  f.scores = Eigen::VectorXf::Ones(n);
  f.scales = Eigen::VectorXf::Constant(n, static_cast<float>(0.5 * (sx + sy)));
  for (Eigen::Index k = 0; k < n; ++k) {
    const int p = kept[k];
    f.keypoints(k, 0) = static_cast<float>((p % cols + 0.5) * sx - 0.5);
    f.keypoints(k, 1) = static_cast<float>((p / cols + 0.5) * sy - 0.5);
    for (int c = 0; c < channels; ++c) f.descriptors(c, k) = data[c * plane + p] / norms[p];
  }
  f.image_width = image_width;
  f.image_height = image_height;
  return f;
}

cv::Mat NormalMapFromBlob(const cv::Mat& blob, int image_width, int image_height) {
  if (blob.dims != 4 || blob.size[0] != 1 || blob.size[1] != 3 || blob.depth() != CV_32F)
    throw Error("a normal map output must be a 1 x 3 x H x W float blob");
  const int rows = blob.size[2], cols = blob.size[3];
  std::vector<cv::Mat> planes;
  for (int c = 0; c < 3; ++c) {
    const cv::Mat plane(
        rows, cols, CV_32FC1,
        const_cast<float*>(blob.ptr<float>()) + static_cast<size_t>(c) * rows * cols);
    cv::Mat up;
    cv::resize(plane, up, cv::Size(image_width, image_height), 0, 0, cv::INTER_LINEAR);
    planes.push_back(up);
  }
  cv::Mat normals;
  cv::merge(planes, normals);
  for (int y = 0; y < normals.rows; ++y) {
    cv::Vec3f* n = normals.ptr<cv::Vec3f>(y);
    for (int x = 0; x < normals.cols; ++x) {
      const float norm = static_cast<float>(cv::norm(n[x]));
      n[x] = norm > 1e-6f && std::isfinite(norm) ? n[x] / norm : cv::Vec3f(0, 0, 0);
    }
  }
  return normals;
}

DenseNetwork::DenseNetwork(const std::filesystem::path& model, const LearnedOptions& preprocessing,
                           std::vector<std::string> layers)
    : path_(model),
      preprocessing_(preprocessing),
      layers_(std::move(layers)),
      net_(ReadNetwork(model)) {
  if (layers_.empty()) throw UsageError("--dense-layers needs the coarse and the fine layer");
  const std::vector<std::string> names = net_.getLayerNames();
  const std::vector<std::string> outputs = net_.getUnconnectedOutLayersNames();
  for (const std::string& layer : layers_) {
    if (std::find(names.begin(), names.end(), layer) == names.end() &&
        std::find(outputs.begin(), outputs.end(), layer) == outputs.end())
      throw Error(model.string() + ": the network has no layer '" + layer + "'");
  }
}

std::vector<cv::Mat> DenseNetwork::Forward(const cv::Mat& rgb) {
  std::vector<cv::Mat> outs;
  try {
    net_.setInput(NetworkInputBlob(rgb, preprocessing_));
    net_.forward(outs, layers_);
  } catch (const cv::Exception& e) {
    throw Error(path_.string() + ": the network failed on a " + std::to_string(rgb.cols) + "x" +
                std::to_string(rgb.rows) + " image (" + std::string(e.err) + ")");
  }
  return outs;
}

std::vector<LocalFeatures> DenseNetwork::Describe(const cv::Mat& rgb) {
  const std::vector<cv::Mat> outs = Forward(rgb);
  std::vector<LocalFeatures> levels;
  for (size_t i = 0; i < outs.size(); ++i) {
    try {
      levels.push_back(FeatureMapToLocalFeatures(outs[i], rgb.cols, rgb.rows));
    } catch (const Error& e) {
      throw Error(path_.string() + ", layer " + layers_[i] + ": " + e.what());
    }
  }
  return levels;
}

DenseNetworkPool::DenseNetworkPool(const std::filesystem::path& model,
                                   const LearnedOptions& preprocessing,
                                   std::vector<std::string> layers)
    : model_(model), preprocessing_(preprocessing), layers_(std::move(layers)) {
  // The first network here: a bad model or layer name fails before any work.
  idle_.push_back(std::make_unique<DenseNetwork>(model_, preprocessing_, layers_));
}

std::vector<LocalFeatures> DenseNetworkPool::Describe(const cv::Mat& rgb) {
  std::unique_ptr<DenseNetwork> net;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!idle_.empty()) {
      net = std::move(idle_.back());
      idle_.pop_back();
    }
  }
  if (!net) net = std::make_unique<DenseNetwork>(model_, preprocessing_, layers_);
  std::vector<LocalFeatures> out;
  try {
    out = net->Describe(rgb);
  } catch (...) {
    std::lock_guard<std::mutex> lock(mutex_);
    idle_.push_back(std::move(net));
    throw;
  }
  std::lock_guard<std::mutex> lock(mutex_);
  idle_.push_back(std::move(net));
  return out;
}

}  // namespace vloc
