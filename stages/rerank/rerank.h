#pragma once
// vloc-rerank: spatial verification of each query's shortlist and re-ranking by inlier count
// (thesis Sec. 1.2.3 Eq. 1.3, Sec. 3.4.1 "Spatial re-ranking (SR)"), giving the thesis's two
// baselines: the NN pose (pose of the top retrieved database image) and the SR pose (pose of
// the top image after re-ranking).
//
// For each query (sorted, sharded with --shard), the top-N candidates of the shortlist are
// matched (matcher.h: the query's descriptors are indexed once, ratio test, optional mutual
// check; or, with --descriptor-metric common / per-feature, Mahalanobis matching into the
// database image's chunklet-sift features, thesis Sec. 2.3.4, mahalanobis.h) and verified
// (verify.h: homography / fundamental / essential with USAC). Candidates with at least
// --min-inliers inliers are "verified" and move to the front, ordered by inlier count, ties by
// retrieval rank; the others keep their retrieval order after them. A query with no verified
// candidate keeps its retrieval order and is marked "unverified"; a query without a shortlist is
// marked "empty_shortlist" and gets no pose.
//
// Reads:  --pairs (vloc-retrieve), --query-features and --database-features (HDF5 local
//         features), --dataset (cameras and database poses).
// Writes (each per shard as <stem>.shard-K-of-N.<ext>, with provenance):
//         --output      re-ranked shortlist (vloc.pairs; score = inlier count)
//         --matches     verified matches of every verified pair (HDF5, hloc layout; the
//                       query is image 0), reused by local-reconstruct
//         --nn-poses, --sr-poses   pose lists (vloc.poses, cam_from_world)
//         --details     per-query JSON lines: every candidate's matches, inliers, outcome
// Resumable: queries already in the details file (or its .partial) are not recomputed.

#include <filesystem>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/io/text_artifacts.h"
#include "common/matching/mahalanobis.h"
#include "common/matching/matcher.h"
#include "common/matching/verify.h"
#include "common/util/shard.h"
#include "common/io/kapture.h"

namespace vloc {

struct RerankOptions {
  std::filesystem::path dataset;
  DatasetParts parts;  // --mapping-part, --query-part
  std::filesystem::path pairs;
  std::filesystem::path query_features;
  std::filesystem::path database_features;
  std::filesystem::path output;
  // Style of the pairs file written: "vloc" (stamped, scores) or "hloc" (two columns, what
  // hloc's parse_retrieval reads).
  PairsStyle pairs_format = PairsStyle::kVloc;
  // Default: beside --output, "<stem>.matches.h5", "<stem>.details.jsonl", "<stem>.nn.txt",
  // "<stem>.sr.txt".
  std::filesystem::path matches, details, nn_poses, sr_poses;
  int top_n = 200;       // candidates verified per query (thesis: top-200)
  int min_inliers = 15;  // a candidate with fewer inliers is not verified
  MatchOptions match;
  // Descriptor distance: euclidean (the query-indexed matcher above), or Mahalanobis into
  // database features from vloc-extract --feature chunklet-sift (common/matching/mahalanobis.h;
  // the database image is indexed, the ratio and --exact of `match` apply).
  DescriptorMetric descriptor_metric = DescriptorMetric::kEuclidean;
  std::filesystem::path rca;  // vloc-train --type rca; empty: each database image's own
  TargetMatchOptions mahalanobis;
  int matcher_cache = 64;  // Mahalanobis matchers of database images kept across queries
  VerifyOptions verify;
  int threads = 0;  // 0 = all cores; parallel over the pairs of a query
  Shard shard;
  bool overwrite = false;  // recompute queries already in the details file

  void Check() const;
  // Fills the derived output paths.
  void Resolve();
};

void AddRerankOptions(CLI::App& app, RerankOptions* options);
int RunRerank(RerankOptions options, const nlohmann::json& resolved_options);

}  // namespace vloc
