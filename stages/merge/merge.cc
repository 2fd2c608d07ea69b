#include "stages/merge/merge.h"

#include <algorithm>
#include <fstream>
#include <optional>
#include <set>

#include "common/io/features_h5.h"
#include "common/io/format.h"
#include "common/io/provenance.h"
#include "common/io/text_artifacts.h"
#include "common/util/atomic_file.h"
#include "common/util/checksum.h"
#include "common/util/error.h"
#include "common/util/logging.h"
#include "common/util/shard.h"
#include "common/util/text.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

// The sidecar that records `shard`: its own, else a sibling output's that lists it.
std::optional<nlohmann::json> FindSidecar(const fs::path& shard) {
  const std::string name = shard.filename().string();
  if (fs::exists(ProvenancePath(shard))) return ReadProvenance(ProvenancePath(shard));
  std::error_code ec;
  const fs::path dir = shard.parent_path().empty() ? fs::path(".") : shard.parent_path();
  std::vector<fs::path> sidecars;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    const std::string other = entry.path().filename().string();
    if (other.size() > 10 && other.compare(other.size() - 10, 10, ".prov.json") == 0)
      sidecars.push_back(entry.path());
  }
  std::sort(sidecars.begin(), sidecars.end());
  for (const fs::path& sidecar : sidecars) {
    const nlohmann::json json = ReadProvenance(sidecar);
    if (json.contains("output_checksums") && json["output_checksums"].contains(name)) return json;
  }
  return std::nullopt;
}

// Refuses a shard that is not what its stage wrote as shard k of n.
void CheckShard(const fs::path& shard, int k, int n) {
  const std::optional<nlohmann::json> sidecar = FindSidecar(shard);
  const std::string what =
      "shard " + std::to_string(k) + "/" + std::to_string(n) + " " + shard.string();
  if (!sidecar) {
    throw Error(what +
                " has no provenance sidecar recording it, so it cannot be checked (did "
                "its stage finish? --unchecked merges anyway)");
  }
  const std::string want = std::to_string(k) + "/" + std::to_string(n);
  const nlohmann::json& options = (*sidecar)["options"];
  if (options.contains("shard") && options["shard"].is_string() && options["shard"] != want) {
    throw Error(what + ": its sidecar says it was made as shard " +
                options["shard"].get<std::string>() + " (a copy of another shard?)");
  }
  const nlohmann::json& checksums = sidecar->value("output_checksums", nlohmann::json::object());
  const std::string name = shard.filename().string();
  if (!checksums.contains(name)) {
    VLOC_LOG(Warning) << what << ": its sidecar records no checksum (older vloc); not checked";
    return;
  }
  if (checksums[name] != FileChecksum(shard)) {
    throw Error(what +
                " changed after its stage wrote it (checksum differs from its sidecar: "
                "truncated, torn or replaced); rerun that shard");
  }
}

void MergeHdf5(const std::vector<fs::path>& shards, const fs::path& output,
               Provenance* provenance) {
  provenance->SetCount("items", MergeArtifactFiles(shards, output, DuplicateItems::kDisjoint));
}

void MergeText(const std::vector<fs::path>& shards, const fs::path& output,
               Provenance* provenance) {
  std::string header;
  int64_t lines = 0;
  WriteTextFileAtomic(output, [&](std::ostream& out) {
    for (size_t k = 0; k < shards.size(); ++k) {
      LineReader reader(shards[k]);
      std::string line;
      bool first = true;
      while (reader.Next(&line)) {
        if (first && (StartsWith(line, "# vloc format:") || StartsWith(line, "{\"format\""))) {
          if (k == 0) {
            header = line;
            out << line << "\n";
          } else if (line != header) {
            throw FormatError(shards[k].string(), 1,
                              "header '" + line + "' differs from shard 0's '" + header + "'");
          }
          first = false;
          continue;
        }
        first = false;
        out << line << "\n";
        ++lines;
      }
    }
  });
  provenance->SetCount("lines", lines);
}

}  // namespace

void MergeOptions::Check() const {
  CheckOption(!output.empty(), "--output is required");
  CheckOption(shards >= 1, "--shards must be >= 1");
}

void AddMergeOptions(CLI::App& app, MergeOptions* o) {
  app.add_option("--output,-o", o->output, "unsharded output path (shards are found beside it)")
      ->required();
  app.add_option("--shards", o->shards, "number of shards N")->required();
  app.add_flag("--remove-shards", o->remove_shards, "delete the shard files after merging");
  app.add_flag("--unchecked", o->unchecked,
               "merge shards that have no provenance sidecar without checking them");
}

int RunMerge(const MergeOptions& options, const nlohmann::json& resolved_options) {
  Provenance provenance("vloc-merge", resolved_options);
  std::vector<fs::path> shards;
  for (int k = 0; k < options.shards; ++k) {
    const fs::path shard = ShardedPath(options.output.string(), Shard{k, options.shards});
    if (!fs::exists(shard)) {
      const std::string why =
          fs::exists(PartialPath(shard)) ? " (only its .partial: that shard did not finish)" : "";
      throw Error("shard " + std::to_string(k) + "/" + std::to_string(options.shards) +
                  " is missing: " + shard.string() + why);
    }
    if (!options.unchecked) CheckShard(shard, k, options.shards);
    shards.push_back(shard);
    provenance.AddInput(shard);
  }
  const std::string ext = options.output.extension().string();
  if (ext == ".h5" || ext == ".hdf5") {
    MergeHdf5(shards, options.output, &provenance);
  } else {
    MergeText(shards, options.output, &provenance);
  }
  provenance.AddOutput(options.output);
  provenance.WriteFor(options.output);
  if (options.remove_shards) {
    for (const fs::path& s : shards) {
      fs::remove(s);
      fs::remove(ProvenancePath(s));
    }
  }
  VLOC_LOG(Info) << "merged " << shards.size() << " shards into " << options.output.string();
  return kExitOk;
}

}  // namespace vloc
