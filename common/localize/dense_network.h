#pragma once
// Dense features from a user's network (thesis Sec. 4.3.3: InLoc matches VGG16 conv4 ->
// conv3 features of the NetVLAD network), through OpenCV DNN: two named outputs of one forward
// pass, the coarse and the fine feature map, become the two levels of coarse-to-fine matching
// (dense_match.h) in place of dense RootSIFT. vloc ships no weights: the user brings the model
// (ONNX or any format cv::dnn::readNet reads) and names its layers (--dense-model net.onnx
// --dense-layers COARSE,FINE).
//
// Preprocessing is the learned global descriptor's (common/retrieval/learned.h: resize, [0, 1],
// mean/std, RGB/BGR). A feature map of C x H x W over an image of w x h pixels gives H x W
// cells; cell (i, j) is a keypoint at the centre of its footprint, ((j + 0.5) w / W - 0.5,
// (i + 0.5) h / H - 0.5) in hloc pixels of the original image, with the L2-normalized C-vector
// as its descriptor (cells with a zero vector are dropped). `scales` holds the cell size. The
// stages then drop the cells whose region is blank (KeepTexturedRegions, common/features/
// dense.h), and with one layer (--dense-layers COARSE) the fine level is dense RootSIFT.

#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "common/io/features_h5.h"
#include "common/retrieval/learned.h"

namespace vloc {

// A feature map (1 x C x H x W float blob) as local features over an image of the given size.
LocalFeatures FeatureMapToLocalFeatures(const cv::Mat& blob, int image_width, int image_height);

// A surface-normal network's output (1 x 3 x H x W: the camera-frame normal, x right, y down,
// z forward, per cell) as a normal map of the image's size: bilinear upsampling, then unit
// length; (0, 0, 0) where the output vanishes (thesis Sec. 4.4.1 estimates query normals with
// a network; vloc-verify --normal-model).
cv::Mat NormalMapFromBlob(const cv::Mat& blob, int image_width, int image_height);

class DenseNetwork {
 public:
  // Throws FormatError if the model cannot be read.
  DenseNetwork(const std::filesystem::path& model, const LearnedOptions& preprocessing,
               std::vector<std::string> layers);
  // One LocalFeatures per layer, in the order given. `rgb`: CV_8UC3. Throws Error naming the
  // model if a layer is missing or the network fails.
  std::vector<LocalFeatures> Describe(const cv::Mat& rgb);
  // The raw output blobs of the layers, in the order given.
  std::vector<cv::Mat> Forward(const cv::Mat& rgb);

 private:
  std::filesystem::path path_;
  LearnedOptions preprocessing_;
  std::vector<std::string> layers_;
  cv::dnn::Net net_;
};

// cv::dnn::Net is not thread-safe: a pool of networks, one per concurrent caller.
class DenseNetworkPool {
 public:
  DenseNetworkPool(const std::filesystem::path& model, const LearnedOptions& preprocessing,
                   std::vector<std::string> layers);
  std::vector<LocalFeatures> Describe(const cv::Mat& rgb);

 private:
  std::filesystem::path model_;
  LearnedOptions preprocessing_;
  std::vector<std::string> layers_;
  std::mutex mutex_;
  std::vector<std::unique_ptr<DenseNetwork>> idle_;
};

}  // namespace vloc
