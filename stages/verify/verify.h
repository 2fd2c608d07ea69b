#pragma once
// vloc-verify: pose verification by view synthesis (thesis Sec. 4.3.4, InLoc's DensePV). For
// each query (sorted, sharded with --shard), every candidate of vloc-local-reconstruct
// --variant rgbd that has a pose is verified: the coloured points of the candidate image's
// scan are rendered into the query camera at the candidate pose, and the rendering is compared
// with the query by dense RootSIFT (common/localize/view_synthesis.h). The candidate with the
// highest DensePV score becomes the query's pose.
//
// Outcomes per candidate: "scored", "empty_rendering" (too few rendered cells: a pose inside a
// wall, behind the scan), "no_pose" (PnP gave none). A query whose candidates all fail keeps
// the inlier-count choice of the pose candidates ("fallback_inliers"), or its anchor pose as
// recorded there ("fallback_anchor"); a query without any pose is left out of the poses.
//
// Reads:  --dataset (query images and cameras, the database RGB-D), --candidates
//         (vloc.pose_candidates).
// Writes: --output verified poses (vloc.poses), --details per-query JSON lines
//         (vloc.verification: every candidate's score, valid cells, coverage, seconds), both
//         per shard, with provenance; --pictures DIR: per query the query, the rendering at
//         the chosen pose and the per-cell descriptor error.
// Resumable: queries already in the details file (or its .partial) are not recomputed.
// Not built yet (issue "Stage verify"): the scan graph, normals (DensePNV), semantics.

#include <filesystem>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/localize/view_synthesis.h"
#include "common/util/shard.h"
#include "common/io/kapture.h"

namespace vloc {

struct VerifyStageOptions {
  std::filesystem::path dataset;
  DatasetParts parts;                // --mapping-part, --query-part
  std::filesystem::path candidates;  // vloc-local-reconstruct --variant rgbd --output
  std::filesystem::path output;      // verified poses
  std::filesystem::path details;     // default "<output stem>.details.jsonl"
  std::filesystem::path pictures;    // empty: none
  int max_candidates = 10;           // candidates verified per query, in their rank order
  ViewSynthesisOptions synthesis;
  int threads = 0;  // 0 = all cores; parallel over the scans and candidates of a query
  Shard shard;
  bool overwrite = false;

  void Check() const;
};

void AddVerifyOptions(CLI::App& app, VerifyStageOptions* options);
int RunVerify(VerifyStageOptions options, const nlohmann::json& resolved_options);

}  // namespace vloc
