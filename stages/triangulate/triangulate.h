#pragma once
// vloc-triangulate: the global 3D model of the database (thesis Sec. 3.3.2: the 3D-structure-
// based methods of Tab. 3.2 localize against one model of the whole database), built once per
// dataset, for `vloc-local-reconstruct --variant global`.
//
// A stage of its own rather than a local-reconstruct variant: it runs once per dataset, not per
// query; it reads the database alone (no shortlist, no query); and it shards over spatial tiles,
// not over queries.
//
//  1. pairs from geotag neighbourhoods: each database image (known pose required) with its
//     --neighbours nearest others within --pair-radius-m that look within
//     --pair-max-view-angle-deg of its direction (common/localize/global_model.h);
//  2. tiles: one ("all"), or squares of --tile-size-m with a --tile-margin-m overlap; each
//     tile's pairs matched and verified (vloc's features and matcher, as vloc-rerank), the
//     images fixed at their known poses, `colmap point_triangulator`; the tile keeps the points
//     inside its cell, each with the mean descriptor of its track;
//  3. a tile that fails is recorded (status, message) and the others are kept; the stage fails
//     only when no tile gives points.
//
// Reads:  --dataset (mapping part: images, cameras, trajectories), --features (vloc-extract's
//         local features of the mapping images).
// Writes: --output the model (vloc.global_model, HDF5, one group per tile; docs/FORMATS.md),
//         with provenance (points, pairs, per-tile outcomes, phase times). Sharded over tiles
//         (--shard k/n, one per Slurm array task; vloc-merge joins the shards); resumable per
//         tile.

#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/io/dataset_options.h"
#include "common/localize/global_model.h"
#include "common/matching/matcher.h"
#include "common/matching/verify.h"
#include "common/util/shard.h"

namespace vloc {

struct TriangulateOptions {
  std::filesystem::path dataset;
  DatasetParts parts;
  std::filesystem::path features;
  std::filesystem::path output;
  ModelPairOptions pairs;
  ModelTileOptions tiles;
  MatchOptions match;
  VerifyOptions verify;
  int min_pair_inliers = 15;
  bool two_view_tracks = false;
  std::vector<std::string> mapper_options;  // more of COLMAP's Mapper.* options, KEY=VALUE
  std::filesystem::path colmap = "colmap";
  int colmap_threads = 1;
  std::filesystem::path workspace_root;
  bool keep_workspace = false;
  int threads = 0;
  Shard shard;
  bool overwrite = false;

  void Check() const;
};

void AddTriangulateOptions(CLI::App& app, TriangulateOptions* options);
int RunTriangulate(const TriangulateOptions& options, const nlohmann::json& resolved_options);

}  // namespace vloc
