#pragma once
// Textures for the software renderer: 8-bit RGB images with a full mip-map pyramid (2x2 box
// filter, Williams 1983) and trilinear filtering, so that minified textures do not alias and
// rendered images behave for SIFT like photographs.

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace vloc {

class Texture {
 public:
  // `image` is CV_8UC3 (RGB). Builds the pyramid down to 1x1.
  explicit Texture(const cv::Mat& image);

  int width() const { return levels_[0].cols; }
  int height() const { return levels_[0].rows; }
  int num_levels() const { return static_cast<int>(levels_.size()); }
  const cv::Mat& level(int i) const { return levels_[i]; }

  // Colour in [0, 1] at texture coordinates (u, v) in level-0 texels (u right, v down;
  // texel centres at +0.5), wrapping around (textures tile). `footprint` is the size of the
  // sample's footprint in level-0 texels; it selects and blends two mip levels.
  Eigen::Vector3f Sample(float u, float v, float footprint) const;
  // Bilinear lookup in one level, wrapping.
  Eigen::Vector3f SampleLevel(int level, float u, float v) const;

 private:
  std::vector<cv::Mat> levels_;
};

}  // namespace vloc
