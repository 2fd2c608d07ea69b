#pragma once
// vloc-extract: local features (SIFT / RootSIFT) or global descriptors (DenseVLAD) for the
// images of one part of a kapture dataset (thesis Sec. 2.2, 3.3.1, 4.3.2).
//
// Reads:  <dataset>/<part>/sensors/records_camera.txt and the images; for DenseVLAD the model
//         written by vloc-train.
// Writes: --output (HDF5, hloc layout: vloc.local_features or vloc.global_features), with
//         --shard K/N the shard file <output stem>.shard-K-of-N.<ext>, plus the provenance
//         sidecar. Images already in the output (or its .partial) are skipped unless
//         --overwrite; the output appears under its final name only when complete.

#include <filesystem>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/features/sift.h"
#include "common/util/shard.h"

namespace vloc {

struct ExtractOptions {
  // Dataset root (mapping/ + query/ kaptures).
  std::filesystem::path dataset;
  // Which images: mapping | query.
  std::string part = "mapping";
  // sift (local features) | densevlad (global descriptor).
  std::string feature = "sift";
  // DenseVLAD model from vloc-train (required for densevlad).
  std::filesystem::path model;
  // Output HDF5 file.
  std::filesystem::path output;
  // Process shard K of N of the sorted image list.
  Shard shard;
  // Worker threads (0 = all cores).
  int threads = 0;
  // Recompute images already present in the output.
  bool overwrite = false;
  // Record unreadable images and go on instead of failing.
  bool skip_unreadable = false;
  SiftOptions sift;

  void Check() const;
};

void AddExtractOptions(CLI::App& app, ExtractOptions* options);
int RunExtract(const ExtractOptions& options, const nlohmann::json& resolved_options);

// Sorted image keys (record paths) of a dataset part, and the folder they are relative to.
std::vector<std::string> DatasetImages(const std::filesystem::path& dataset,
                                       const std::string& part,
                                       std::filesystem::path* records_root);

}  // namespace vloc
