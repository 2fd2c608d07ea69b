#pragma once
// vloc-dataset-info: reads a kapture localization dataset (mapping/ + query/, or a single
// kapture) and reports what is in it — sensors and cameras, record counts, how many images
// have a pose, a GNSS tag and a depth map, missing files, the geo extent (WGS84 and in the
// local metric frame) and depth coverage. The reference example of the stage skeleton
// (common/util/cli.h): options struct + Check(), AddOptions, Run function, thin main.
//
// Reads:  <dataset>/{mapping,query}/sensors/*.txt, <dataset>/geo_origin.json, record files.
// Writes: stdout (text), and with --json FILE the summary (format vloc.dataset_info 1) plus
//         its provenance sidecar; with --write-geo-origin FILE the geo origin the stages use
//         (the dataset's geo_origin.json, --geo-origin, or the one derived from GNSS) as a
//         geo_origin.json that every later stage of a run reads back (--geo-origin FILE).

#include <filesystem>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/io/format.h"
#include "common/io/kapture.h"

namespace vloc {

inline constexpr FormatId kDatasetInfoFormat{"dataset_info", 1};

struct DatasetInfoOptions {
  // Dataset root: a folder with mapping/ and query/ kaptures, or one kapture.
  std::filesystem::path dataset;
  DatasetParts parts;  // --mapping-part, --query-part
  // Optional JSON summary output (written atomically, with a provenance sidecar).
  std::filesystem::path json;
  // Optional: the resolved geo origin written here (nothing, and a stale file removed, when
  // the dataset has none), so that every stage of a run uses the one recorded in its folder.
  std::filesystem::path write_geo_origin;
  // Skip checking that every record's file exists under sensors/records_data/.
  bool skip_file_check = false;
  // Read depth maps to measure the fraction of pixels with depth and the depth range.
  bool depth_stats = false;
  // With depth_stats: read at most this many depth maps per part (0 = all), evenly spread.
  int max_depth_maps = 0;

  void Check() const;
};

void AddDatasetInfoOptions(CLI::App& app, DatasetInfoOptions* options);

// The summary of one kapture (mapping or query part).
nlohmann::json SummarizeKapture(const Kapture& kapture, const std::filesystem::path& root,
                                const std::optional<GeoOrigin>& origin,
                                const DatasetInfoOptions& options);
nlohmann::json SummarizeDataset(const KaptureDataset& dataset, const DatasetInfoOptions& options);
// Human-readable rendering of SummarizeDataset's result.
std::string FormatDatasetSummary(const nlohmann::json& summary);

// Returns an exit code (error.h). Throws on fatal errors (RunStage reports them).
int RunDatasetInfo(const DatasetInfoOptions& options, const nlohmann::json& resolved_options);

}  // namespace vloc
