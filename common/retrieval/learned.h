#pragma once
// Learned global descriptors (NetVLAD, thesis Sec. 3.3.1 and 4.3.1 [40], or any network the
// user exports) run through OpenCV's DNN module from a user-supplied model file: ONNX (.onnx),
// or the other formats cv::dnn::readNet reads (Caffe, TensorFlow, Darknet, TorchScript-free
// OpenVINO IR). vloc ships no weights (the build machines have no internet): the user brings
// the model and says how it wants its input.
//
// Preprocessing, in this order: RGB image (8-bit) -> optional resize (fixed size, or longer
// side capped) -> float in [0, 1] -> per channel (x - mean) / std -> NCHW blob in RGB (or BGR)
// channel order. The output blob (the named layer, or the network's last) is flattened to a
// vector and, by default, L2-normalized. Written as the global-descriptor artifact, so
// retrieval treats it like DenseVLAD.

#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>

namespace vloc {

struct LearnedOptions {
  int width = 0;  // resize to width x height (both 0: keep the size)
  int height = 0;
  int max_image_side = 640;  // when width/height are 0: downscale to this longer side (0 = no)
  std::vector<float> mean = {0.485f, 0.456f, 0.406f};  // ImageNet statistics, RGB
  std::vector<float> std = {0.229f, 0.224f, 0.225f};
  bool bgr = false;  // feed channels as B, G, R (Caffe-style models)
  bool l2_normalize = true;
  std::string output_layer;  // empty: the network's output

  void Check() const;
};

// The preprocessed NCHW blob of an 8-bit RGB image (the steps above). Throws Error for
// another image type.
cv::Mat NetworkInputBlob(const cv::Mat& rgb, const LearnedOptions& options);
// Reads a network file with cv::dnn::readNet on OpenCV's CPU backend; throws Error /
// FormatError naming the file.
cv::dnn::Net ReadNetwork(const std::filesystem::path& model);

// One network instance; cv::dnn::Net is not safe to share between threads, so each extraction
// thread owns one.
class LearnedDescriptor {
 public:
  // Throws FormatError if the model cannot be read.
  LearnedDescriptor(const std::filesystem::path& model, const LearnedOptions& options);
  // `rgb`: CV_8UC3 in RGB order. Throws Error if the network fails on it.
  Eigen::VectorXf Describe(const cv::Mat& rgb);
  // The preprocessed NCHW blob (exposed for tests).
  cv::Mat Blob(const cv::Mat& rgb) const;

 private:
  std::filesystem::path path_;
  LearnedOptions options_;
  cv::dnn::Net net_;
};

}  // namespace vloc
