#pragma once
// vloc-train: learns what DenseVLAD extraction needs from the database images (thesis
// Sec. 3.3.1): a k-means codebook of dense RootSIFT (128 words) and a PCA-whitening of the
// resulting VLAD vectors (to 4096 dimensions, or fewer when fewer images are available).
// Seeded: the same images and seed give the same model.
//
// Reads:  <dataset>/mapping images.
// Writes: --output, a vloc.densevlad_model HDF5 file (common/retrieval/densevlad.h), and its
//         provenance sidecar.

#include <filesystem>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/features/dense.h"

namespace vloc {

struct TrainOptions {
  // Dataset root; training uses its mapping (database) images only.
  std::filesystem::path dataset;
  // Output model file.
  std::filesystem::path output;
  // Codebook size (thesis: 128).
  int clusters = 128;
  // Images sampled for the codebook, and descriptors kept per image.
  int codebook_images = 200;
  int descriptors_per_image = 400;
  // Images whose VLAD vectors train the PCA (0 = all database images).
  int pca_images = 2000;
  // Output dimensions after PCA whitening (thesis: 4096); 0 = no PCA.
  int pca_dims = 4096;
  int kmeans_iterations = 20;
  uint64_t seed = 1;
  int threads = 0;
  DenseSiftOptions dense;

  void Check() const;
};

void AddTrainOptions(CLI::App& app, TrainOptions* options);
int RunTrain(const TrainOptions& options, const nlohmann::json& resolved_options);

}  // namespace vloc
