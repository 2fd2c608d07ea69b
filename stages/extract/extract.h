#pragma once
// vloc-extract: local features (SIFT / RootSIFT), global descriptors (DenseVLAD, or a learned
// network through OpenCV DNN) or bag-of-words features with Hamming embedding for the images
// of one part of a kapture dataset (thesis Sec. 2.2, 3.3.1, 4.3.2).
//
//   --feature sift       local features                         -> vloc.local_features
//   --feature densevlad  --model <vloc-train densevlad model>   -> vloc.global_features
//   --feature learned    --model <network file, e.g. .onnx>     -> vloc.global_features
//   --feature bow        --model <vloc-train bow model>         -> vloc.bow_features
//   --feature dense-sift dense RootSIFT on a grid (--dense-stride-px, --dense-width-px), at
//                        the image's resolution, as local features (keypoints = grid
//                        points): the coarse level of indoor dense matching (thesis Sec.
//                        4.3.3, common/localize/dense_match.h) -> vloc.local_features
//   --feature dense-net  --model <network> --dense-layer NAME: the cells of a network's
//                        feature map as local features (common/localize/dense_network.h),
//                        preprocessed as for --feature learned -> vloc.local_features
//   --feature pr-sift    SIFT on equirectangular panoramas through panoramic rectification
//                        (--pr-rotations n; thesis Sec. 2.2, common/features/panorama.h):
//                        ordinary local features in the panorama's pixels; every image must
//                        come from a spherical camera -> vloc.local_features
//   --feature chunklet-sift  view synthesis + chunklets (thesis Sec. 2.3.2-2.3.3,
//                        common/features/chunklets.h): one keypoint per chunklet with its
//                        mean descriptor, plus the chunklet's descriptor variation for
//                        Mahalanobis matching (features_h5.h; --no-chunklet-variation: the
//                        chunklets alone, for Euclidean matching) -> vloc.local_features
//
// Reads:  <dataset>/<part>/sensors/records_camera.txt and the images; the model.
// Writes: --output (HDF5, hloc layout for local and global features), with
//         --shard K/N the shard file <output stem>.shard-K-of-N.<ext>, plus the provenance
//         sidecar. Images already in the output (or its .partial) are skipped unless
//         --overwrite; the output appears under its final name only when complete.

#include <filesystem>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/features/chunklets.h"
#include "common/features/panorama.h"
#include "common/features/sift.h"
#include "common/retrieval/learned.h"
#include "common/util/names.h"
#include "common/util/shard.h"
#include "common/io/kapture.h"

namespace vloc {

enum class FeatureKind {
  kSift,
  kDenseVlad,
  kLearned,
  kBow,
  kDenseSift,
  kDenseNet,
  kPrSift,
  kChunkletSift
};
// sift, densevlad, learned, bow, dense-sift, dense-net, pr-sift, chunklet-sift
const NameTable<FeatureKind>& FeatureKindNames();

struct ExtractOptions {
  // Dataset root (mapping/ + query/ kaptures).
  std::filesystem::path dataset;
  DatasetParts parts;  // --mapping-part, --query-part
  // Which images.
  DatasetPart part = DatasetPart::kMapping;
  // What to compute (see above).
  FeatureKind feature = FeatureKind::kSift;
  // The model (vloc-train's for densevlad / bow, the network file for learned).
  std::filesystem::path model;
  // Output HDF5 file.
  std::filesystem::path output;
  // Process shard K of N of the sorted image list.
  Shard shard;
  // Worker threads (0 = all cores).
  int threads = 0;
  // Finished images are sealed into the partial output (surviving a kill) this often.
  double checkpoint_seconds = 10;
  // Recompute images already present in the output.
  bool overwrite = false;
  // Record unreadable images and go on instead of failing.
  bool skip_unreadable = false;
  SiftOptions sift;
  LearnedOptions learned;
  PanoramaRectificationOptions panorama;   // pr-sift
  AffineSimulationOptions view_synthesis;  // chunklet-sift
  ChunkletOptions chunklets;               // chunklet-sift
  // chunklet-sift: write each chunklet's descriptor variation (what Mahalanobis matching needs;
  // about as much again as the features themselves).
  bool chunklet_variation = true;
  // dense-sift: grid step and region width, pixels of the image.
  int dense_stride_px = 16;
  int dense_width_px = 48;
  double dense_contrast = 5e-5;  // regions with a lower mean gradient are not described
  // dense-net: the output layer whose feature map is written.
  std::string dense_layer;

  void Check() const;
};

void AddExtractOptions(CLI::App& app, ExtractOptions* options);
// The detected-SIFT flags (--max-keypoints, --max-image-side, --upright,
// --contrast-threshold), shared by vloc-extract and vloc-train --type bow; `what` prefixes the
// help texts.
void AddSiftOptions(CLI::App& app, SiftOptions* sift, const std::string& what);
int RunExtract(const ExtractOptions& options, const nlohmann::json& resolved_options);

}  // namespace vloc
