#pragma once
// vloc-verify: pose verification by view synthesis (thesis Sec. 4.3.4, InLoc's DensePV, and
// Sec. 4.4's variants). For each query (sorted, sharded with --shard), every candidate of
// vloc-local-reconstruct --variant rgbd that has a pose is verified: the coloured points of
// the candidate image's scan (with --scan-graph, also of the scans linked to that image) are
// rendered into the query camera at the candidate pose and compared with the query
// (common/localize/view_synthesis.h). The candidate with the highest --score becomes the
// query's pose: densepv (appearance), densenv (surface normals; needs --query-normals) or
// densepnv (appearance weighted by normal agreement; needs --query-normals, or --normal-model,
// a network predicting them: its 3-channel output, the camera-frame normal per cell, is
// upsampled to the query; common/localize/dense_network.h). With
// --query-labels and --ignore-classes (names or superclasses, e.g. "people,transient"), the
// query's pixels of those classes are left out of every score ("+S", Sec. 4.4.2).
//
// Outcomes per candidate: "scored", "empty_rendering" (too few rendered cells: a pose inside a
// wall, behind the scan), "no_pose" (PnP gave none). A query whose candidates all fail keeps
// the inlier-count choice of the pose candidates ("fallback_inliers"), or its anchor pose as
// recorded there ("fallback_anchor"); a query without any pose is left out of the poses.
//
// Reads:  --dataset (query images and cameras, the database RGB-D), --candidates
//         (vloc.pose_candidates), optionally --scan-graph (vloc.scan_graph), --query-normals
//         and --query-labels folders (docs/FORMATS.md, "Normal and label maps").
// Writes: --output verified poses (vloc.poses), --details per-query JSON lines
//         (vloc.verification: every candidate's scores, valid cells, coverage, seconds), both
//         per shard, with provenance; --pictures DIR: per query the query, the rendering at
//         the chosen pose and the per-cell descriptor error.
//         --build-scan-graph FILE instead builds the dataset's scan graph (Sec. 4.4.1) once,
//         writes it and exits; the verify runs then read it with --scan-graph.
// Resumable: queries already in the details file (or its .partial) are not recomputed.

#include <filesystem>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/localize/view_synthesis.h"
#include "common/retrieval/learned.h"
#include "common/util/shard.h"
#include "common/io/kapture.h"

namespace vloc {

struct VerifyStageOptions {
  std::filesystem::path dataset;
  DatasetParts parts;                      // --mapping-part, --query-part
  std::filesystem::path candidates;        // vloc-local-reconstruct --variant rgbd --output
  std::filesystem::path output;            // verified poses
  std::filesystem::path build_scan_graph;  // non-empty: only build the scan graph into it
  std::filesystem::path scan_graph;        // non-empty: render linked scans too
  ScanGraphOptions graph;
  std::filesystem::path query_normals;   // folder of query normal maps
  std::filesystem::path normal_model;    // or a network that predicts them
  std::string normal_layer = "normals";  // its output layer
  LearnedOptions normal_network = [] {   // its input: longer side 256 (thesis 4.4.1)
    LearnedOptions o;
    o.max_image_side = 256;
    return o;
  }();
  std::filesystem::path query_labels;       // folder of query label maps + classes.json
  std::vector<std::string> ignore_classes;  // class names or superclasses (+S)
  int scan_cache = 8;                       // scans kept in memory across queries
  std::filesystem::path details;            // default "<output stem>.details.jsonl"
  std::filesystem::path pictures;           // empty: none
  int max_candidates = 10;                  // candidates verified per query, in their rank order
  ViewSynthesisOptions synthesis;
  int threads = 0;  // 0 = all cores; parallel over the scans and candidates of a query
  Shard shard;
  bool overwrite = false;

  void Check() const;
};

void AddVerifyOptions(CLI::App& app, VerifyStageOptions* options);
int RunVerify(VerifyStageOptions options, const nlohmann::json& resolved_options);

}  // namespace vloc
