#pragma once
// vloc-convert: features between vloc's HDF5 artifacts and kapture's reconstruction/ folder
// (common/io/kapture_reconstruction.h), so that features computed by kapture-localization
// (R2D2, D2-Net, AP-GeM, ...) feed vloc's stages and vloc's feed kapture-localization.
//
//   --to kapture  reads --local-features (vloc.local_features) and/or --global-features
//                 (vloc.global_features) and writes them into <dataset>/<part>/reconstruction/
//                 as keypoints/<--keypoints-type>, descriptors/<--descriptors-type> and
//                 global_features/<--global-type>;
//   --to vloc     reads those folders for every image of the part (records_camera.txt) and
//                 writes --local-features and/or --global-features, which vloc-retrieve,
//                 vloc-rerank and vloc-local-reconstruct read as if vloc-extract had made them.
//   --matches M --pairs P   also the matches of the pairs of P (e.g. vloc-rerank's re-ranked
//                 shortlist): vloc's M (hloc layout, query = image 0) to or from
//                 reconstruction/matches/<--keypoints-type>/ of the part; pairs without matches
//                 are skipped. --to vloc needs the query images' keypoints in the part.
//
// Writes atomically, with provenance sidecars for the HDF5 outputs.

#include <filesystem>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/io/kapture.h"
#include "common/util/names.h"

namespace vloc {

enum class ConvertDirection { kToKapture, kToVloc };
const NameTable<ConvertDirection>& ConvertDirectionNames();  // kapture, vloc

struct ConvertOptions {
  ConvertDirection to = ConvertDirection::kToKapture;
  std::filesystem::path dataset;
  DatasetParts parts;
  DatasetPart part = DatasetPart::kMapping;               // whose images
  std::filesystem::path local_features, global_features;  // vloc side (any of the three)
  std::filesystem::path matches, pairs;                   // matches of these pairs
  std::string keypoints_type = "vloc_sift", descriptors_type = "vloc_rootsift",
              global_type = "vloc_densevlad";

  void Check() const;
};

void AddConvertOptions(CLI::App& app, ConvertOptions* options);
int RunConvert(const ConvertOptions& options, const nlohmann::json& resolved_options);

}  // namespace vloc
