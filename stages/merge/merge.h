#pragma once
// vloc-merge: validates and concatenates the shard outputs of a stage (docs/ARCHITECTURE.md,
// "Shards") into the output the unsharded run would have written:
//   HDF5 artifacts (local features, global features, matches): every image/pair group of
//   every shard, copied in sorted order; an item present in two shards is an error;
//   pairs and poses text files, JSON-lines details: the shards' lines in shard order under one
//   header.
// All N shard files <stem>.shard-K-of-N.<ext> must exist, be complete (not .partial) and
// of the same format. Each shard is checked against the provenance sidecar its stage wrote
// when it finished (its own, or a sibling output's that lists it): the sidecar must say it ran
// as shard K/N and the file's checksum must still be the one recorded, so a truncated or torn
// shard, or a copy of another shard, is refused (--unchecked merges shards without sidecars).

#include <filesystem>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

namespace vloc {

struct MergeOptions {
  // The unsharded output path; shards are found next to it.
  std::filesystem::path output;
  // Number of shards N.
  int shards = 0;
  // Delete the shard files after a successful merge.
  bool remove_shards = false;
  // Merge shards that have no provenance sidecar (made by hand or by another tool) unchecked.
  bool unchecked = false;

  void Check() const;
};

void AddMergeOptions(CLI::App& app, MergeOptions* options);
int RunMerge(const MergeOptions& options, const nlohmann::json& resolved_options);

}  // namespace vloc
