#pragma once
// What the evaluated results cost: per stage wall time, CPU time, peak memory and the per-query
// phase split (thesis Tab. 3.4), read from the provenance sidecars (*.prov.json,
// common/io/provenance.h) of a run, restricted to the lineage of the evaluated files.

#include <cstdint>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

namespace vloc {

struct StageCost {
  std::string tool, output;
  double wall = 0, cpu = 0;
  int64_t peak_rss = 0, queries = -1;
  std::string phases;                     // "import 0.050, matching 0.610": s per computed query
  std::set<std::string> inputs, outputs;  // normalized absolute paths
};

// The sidecars found in `dirs`, one row per stage run (a stage with several outputs writes one
// sidecar per output: they are one run), in start order. An unreadable sidecar is skipped with
// a warning.
std::vector<StageCost> ReadStageCosts(const std::vector<std::filesystem::path>& dirs);

// The rows that made `files`: the stages whose outputs they are, then the stages whose outputs
// are inputs of these, and so on. Sidecars of other runs left in the same folders (older
// pipelines, other variants) are not part of this run's cost.
std::vector<StageCost> Lineage(const std::vector<StageCost>& rows,
                               const std::vector<std::filesystem::path>& files);

}  // namespace vloc
