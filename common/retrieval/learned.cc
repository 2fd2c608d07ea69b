#include "common/retrieval/learned.h"

#include <opencv2/imgproc.hpp>

#include "common/features/sift.h"
#include "common/util/error.h"

namespace vloc {

void LearnedOptions::Check() const {
  CheckOption(width >= 0 && height >= 0 && (width == 0) == (height == 0),
              "--dnn-size must be WIDTHxHEIGHT with both > 0, or 0 to keep the image size");
  CheckOption(max_image_side >= 0, "--dnn-max-image-side must be >= 0");
  CheckOption(mean.size() == 3 && std.size() == 3, "--dnn-mean and --dnn-std take 3 values");
  for (float s : std) CheckOption(s > 0, "--dnn-std values must be > 0");
}

cv::dnn::Net ReadNetwork(const std::filesystem::path& model) {
  if (!std::filesystem::is_regular_file(model))
    throw Error(model.string() + ": no such model file");
  cv::dnn::Net net;
  try {
    net = cv::dnn::readNet(model.string());
  } catch (const cv::Exception& e) {
    throw FormatError(model.string(),
                      "OpenCV DNN cannot read this model (" + std::string(e.err) + ")");
  }
  if (net.empty()) throw FormatError(model.string(), "OpenCV DNN read an empty network");
  net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  net.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  return net;
}

LearnedDescriptor::LearnedDescriptor(const std::filesystem::path& model,
                                     const LearnedOptions& options)
    : path_(model), options_(options), net_(ReadNetwork(model)) {}

cv::Mat NetworkInputBlob(const cv::Mat& rgb, const LearnedOptions& options) {
  const LearnedOptions& options_ = options;
  if (rgb.type() != CV_8UC3) throw Error("learned descriptor: expected an 8-bit RGB image");
  cv::Mat resized = rgb;
  if (options_.width > 0) {
    cv::resize(rgb, resized, cv::Size(options_.width, options_.height), 0, 0, cv::INTER_AREA);
  } else if (options_.max_image_side > 0) {
    const double f = DownscaleFactor(rgb.cols, rgb.rows, options_.max_image_side);
    if (f < 1) cv::resize(rgb, resized, cv::Size(), f, f, cv::INTER_AREA);
  }
  cv::Mat image;
  resized.convertTo(image, CV_32FC3, 1.0 / 255.0);
  std::vector<cv::Mat> channels;
  cv::split(image, channels);  // R, G, B
  for (int c = 0; c < 3; ++c) channels[c] = (channels[c] - options_.mean[c]) / options_.std[c];
  if (options_.bgr) std::swap(channels[0], channels[2]);
  cv::Mat merged;
  cv::merge(channels, merged);
  return cv::dnn::blobFromImage(merged);  // NCHW, no further scaling or swapping
}

cv::Mat LearnedDescriptor::Blob(const cv::Mat& rgb) const {
  return NetworkInputBlob(rgb, options_);
}

Eigen::VectorXf LearnedDescriptor::Describe(const cv::Mat& rgb) {
  cv::Mat out;
  try {
    net_.setInput(Blob(rgb));
    out = options_.output_layer.empty() ? net_.forward() : net_.forward(options_.output_layer);
  } catch (const cv::Exception& e) {
    throw Error(path_.string() + ": the network failed on a " + std::to_string(rgb.cols) + "x" +
                std::to_string(rgb.rows) + " image (" + std::string(e.err) + ")");
  }
  if (out.empty() || out.depth() != CV_32F)
    throw Error(path_.string() + ": the network gave no float output");
  const cv::Mat flat = out.reshape(1, 1);
  Eigen::VectorXf d(flat.cols);
  for (int i = 0; i < flat.cols; ++i) d[i] = flat.at<float>(0, i);
  if (!d.allFinite()) throw Error(path_.string() + ": the network output is not finite");
  if (options_.l2_normalize) {
    const float n = d.norm();
    if (n > 0) d /= n;
  }
  return d;
}

}  // namespace vloc
