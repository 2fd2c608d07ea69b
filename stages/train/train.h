#pragma once
// vloc-train: learns what global-descriptor extraction needs from the database images (thesis
// Sec. 3.3.1), seeded (the same images and seed give the same model):
//   --type densevlad  a k-means codebook of dense RootSIFT (128 words) and a PCA-whitening of
//                     the resulting VLAD vectors (to 4096 dimensions, or fewer when fewer
//                     images are available);
//   --type bow        a visual vocabulary of detected RootSIFT (flat k-means, --words) and the
//                     Hamming-embedding projection and per-word thresholds (Disloc family);
//   --type rca        the common descriptor covariance of thesis Eq. 2.8 (RCA) over the
//                     chunklets of the database images' --features (vloc-extract --feature
//                     chunklet-sift), for Mahalanobis matching (vloc-rerank
//                     --descriptor-metric common / per-feature --rca).
//
// Reads:  <dataset>/mapping images (with --pca-dataset, the PCA's images come from that
//         dataset's mapping part instead, or from several pooled: a separate training set, as
//         the thesis trains its PCA on other images than the database it searches).
// Writes: --output, a vloc.densevlad_model (common/retrieval/densevlad.h), vloc.bow_model
//         (common/retrieval/bow.h) or vloc.rca_model (common/matching/mahalanobis.h) HDF5
//         file, and its provenance sidecar.

#include <filesystem>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/features/dense.h"
#include "common/features/sift.h"
#include "common/util/names.h"
#include "common/io/kapture.h"

namespace vloc {

enum class TrainType { kDenseVlad, kBow, kRca };
const NameTable<TrainType>& TrainTypeNames();  // densevlad, bow, rca

struct TrainOptions {
  // Dataset root; training uses its mapping (database) images only.
  std::filesystem::path dataset;
  DatasetParts parts;  // --mapping-part, --query-part
  // Output model file.
  std::filesystem::path output;
  // rca: the chunklet-sift features of the database images.
  std::filesystem::path features;
  // DenseVLAD codebook + PCA, or a BoW vocabulary.
  TrainType type = TrainType::kDenseVlad;
  // Codebook size (thesis: 128).
  int clusters = 128;
  // BoW vocabulary size (thesis, Disloc on San Francisco: 200k; scale with the database).
  int words = 4096;
  // Images sampled for the codebook, and descriptors kept per image.
  int codebook_images = 200;
  int descriptors_per_image = 400;
  // Images whose VLAD vectors train the PCA (0 = all database images).
  int pca_images = 2000;
  // Another dataset whose mapping images train the PCA (empty: the database's own). PCA keeps
  // at most (images - 1) dimensions, so 4096 needs more than 4096 training images.
  std::vector<std::filesystem::path> pca_datasets;  // pooled; empty: the database's images
  // Output dimensions after PCA whitening (thesis: 4096); 0 = no PCA.
  int pca_dims = 4096;
  int kmeans_iterations = 20;
  uint64_t seed = 1;
  int threads = 0;
  DenseSiftOptions dense;
  SiftOptions sift;  // BoW: the detected features the vocabulary is for

  void Check() const;
};

void AddTrainOptions(CLI::App& app, TrainOptions* options);
int RunTrain(const TrainOptions& options, const nlohmann::json& resolved_options);

}  // namespace vloc
