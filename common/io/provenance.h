#pragma once
// Provenance sidecars (docs/ARCHITECTURE.md, "Provenance"): beside every output
// "<output>.prov.json" (format vloc.provenance 1) records the tool and its version, the fully
// resolved options, the command line, each input with size and checksum, the outputs, counts,
// per-phase wall times, total wall and CPU time, and peak memory. vloc-evaluate reads these for its
// timing table.

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/util/resources.h"

namespace vloc {

std::filesystem::path ProvenancePath(const std::filesystem::path& output);

class Provenance {
 public:
  // Starts the wall clock. `options` is usually ResolvedOptions(app); the command line is the
  // stage's argv (StageCommandLine()) unless SetCommandLine replaces it.
  Provenance(std::string tool, nlohmann::json options);

  void SetCommandLine(int argc, const char* const* argv);
  // Records a file (size + checksum) or a directory (listed, not hashed).
  void AddInput(const std::filesystem::path& path);
  void AddOutput(const std::filesystem::path& path);
  void SetCount(const std::string& key, int64_t value);
  void AddPhaseSeconds(const std::string& phase, double seconds);
  void SetNote(const std::string& key, nlohmann::json value);

  nlohmann::json ToJson() const;
  // Writes ProvenancePath(output) atomically.
  void WriteFor(const std::filesystem::path& output) const;

 private:
  std::string tool_;
  nlohmann::json options_;
  std::vector<std::string> command_line_;
  nlohmann::json inputs_ = nlohmann::json::array();
  std::vector<std::string> outputs_;
  std::map<std::string, int64_t> counts_;
  std::map<std::string, double> phases_;
  nlohmann::json notes_ = nlohmann::json::object();
  std::string started_at_;
  WallTimer timer_;
};

// Reads and checks a sidecar.
nlohmann::json ReadProvenance(const std::filesystem::path& sidecar);

}  // namespace vloc
