#pragma once
// vloc-retrieve: the shortlist of each query — the top-N database images by global-descriptor
// similarity (thesis Sec. 1.2.3, Eq. 1.2; 100 to 200 in the thesis), optionally restricted to
// database images within a radius of the query's GPS prior (Sec. 3.5.2, Fig. 3.6: 50-100 m).
//
// Two kinds of database, told apart by the files' format stamps:
//   global descriptors (DenseVLAD, learned)  exact inner-product search, or a FAISS index;
//   BoW features with Hamming embedding      inverted-file scoring (Disloc family, thesis
//                                            Sec. 3.3.1; common/retrieval/bow.h).
//
// Reads:  --database and --queries global descriptors or BoW features (HDF5); with
//         --gps-radius-m, the dataset's query GNSS records, database GNSS records (or poses)
//         and geo_origin.json.
// Writes: --output pairs (vloc.pairs: "query db score", best first per query), per shard
//         <stem>.shard-K-of-N.<ext>, and the provenance sidecar. A query left with no
//         candidate (the prior excludes everything) gets no line and is counted.

#include <filesystem>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/io/text_artifacts.h"
#include "common/retrieval/bow.h"
#include "common/util/shard.h"
#include "common/io/kapture.h"

namespace vloc {

struct RetrieveOptions {
  std::filesystem::path database;  // global descriptors of the database images
  std::filesystem::path queries;   // global descriptors of the queries
  std::filesystem::path output;    // pairs file
  // Style of the pairs file written: "vloc" (stamped, scores) or "hloc" (two columns, what
  // hloc's parse_retrieval reads).
  PairsStyle pairs_format = PairsStyle::kVloc;
  int top_k = 100;  // shortlist length
  // GPS prior: keep database images within this 2D distance of the query's prior, metres
  // (0 = no prior). Needs --dataset.
  double gps_radius_m = 0;
  std::filesystem::path dataset;
  DatasetParts parts;  // --mapping-part, --query-part
  Shard shard;         // over the sorted query list
  // Approximate search: a FAISS factory string (e.g. "PCA256,IVF1024,PQ64"), trained on the
  // database descriptors; empty = exact search.
  std::string faiss;
  int nprobe = 32;  // inverted lists visited per query (FAISS IVF)
  // Further FAISS search settings ("efSearch=128", "k_factor_rf=8"; FaissOptions::params).
  std::string faiss_params;
  // FAISS training sample: at most this many database descriptors, spread over the names.
  int faiss_train_rows = 100000;
  // Cache of the trained FAISS index (built if absent, reused if present).
  std::filesystem::path index_file;
  // Exact search: how the database is held in memory (float32 | float16 | int8).
  std::string precision = "float32";
  // BoW inverted-file scoring (common/retrieval/bow.h).
  InvertedFileOptions bow;

  void Check() const;
};

void AddRetrieveOptions(CLI::App& app, RetrieveOptions* options);
int RunRetrieve(const RetrieveOptions& options, const nlohmann::json& resolved_options);

}  // namespace vloc
