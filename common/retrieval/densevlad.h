#pragma once
// DenseVLAD (Torii et al., CVPR 2015; thesis Sec. 3.3.1): dense RootSIFT -> VLAD over a
// 128-word codebook with intra-normalization -> PCA whitening to 4096 dims -> L2. The trained
// model is an HDF5 artifact (format vloc.densevlad_model 1, docs/FORMATS.md):
//   /codebook          float32 K x 128
//   /pca/mean          float32 K*128
//   /pca/projection    float32 out x K*128 (whitened)
//   /pca/eigenvalues   float32 out
//   root attribute vloc_config: JSON of the dense SIFT options.

#include <filesystem>

#include <opencv2/core.hpp>

#include "common/features/dense.h"
#include "common/io/format.h"
#include "common/retrieval/pca.h"

namespace vloc {

inline constexpr FormatId kDenseVladModelFormat{"densevlad_model", 1};

struct DenseVladModel {
  DenseSiftOptions dense;
  RowMatrixXf codebook;  // K x 128
  PcaWhitening pca;      // empty (0 output dims) = no PCA: raw VLAD

  // The global descriptor of a grey image.
  Eigen::VectorXf Describe(const cv::Mat& gray) const;
  int dims() const;
};

void WriteDenseVladModel(const std::filesystem::path& path, const DenseVladModel& model);
DenseVladModel ReadDenseVladModel(const std::filesystem::path& path);

}  // namespace vloc
