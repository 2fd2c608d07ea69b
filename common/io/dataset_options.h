#pragma once
// The flags that choose a dataset's parts (kapture.h, DatasetParts), shared by every stage
// that reads a dataset, so that a pipeline passes the same two flags to all of them
// (Makefile.eval: MAPPING_PART, QUERY_PART).

#include <CLI/CLI.hpp>

#include "common/io/kapture.h"

namespace vloc {

inline void AddDatasetPartOptions(CLI::App& app, DatasetParts* parts) {
  app.add_option("--mapping-part", parts->mapping, "the dataset's database kapture folder")
      ->capture_default_str();
  app.add_option("--query-part", parts->query,
                 "the dataset's query kapture folder (default: query/, or the only query_*)");
  app.add_option("--geo-origin", parts->geo_origin,
                 "a geo_origin.json (vloc.geo_origin) instead of the dataset's own, or of the "
                 "one derived from its GNSS records");
}

}  // namespace vloc
