#include "common/io/provenance.h"

#include <unistd.h>

#include <ctime>

#include "common/io/format.h"
#include "common/util/checksum.h"
#include "common/util/cli.h"
#include "common/util/error.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

std::string UtcNow() {
  std::time_t now = std::time(nullptr);
  std::tm tm_now{};
  gmtime_r(&now, &tm_now);
  char buffer[32];
  std::strftime(buffer, sizeof(buffer), "%Y-%m-%dT%H:%M:%SZ", &tm_now);
  return buffer;
}

std::string HostName() {
  char buffer[256] = {0};
  if (gethostname(buffer, sizeof(buffer) - 1) != 0) return "unknown";
  return buffer;
}

}  // namespace

fs::path ProvenancePath(const fs::path& output) { return fs::path(output.string() + ".prov.json"); }

Provenance::Provenance(std::string tool, nlohmann::json options)
    : tool_(std::move(tool)),
      options_(std::move(options)),
      command_line_(StageCommandLine()),
      started_at_(UtcNow()) {}

void Provenance::SetCommandLine(int argc, const char* const* argv) {
  command_line_.assign(argv, argv + argc);
}

void Provenance::AddInput(const fs::path& path) {
  std::error_code ec;
  nlohmann::json entry = {{"path", path.string()}};
  if (fs::is_directory(path, ec)) {
    entry["kind"] = "directory";
  } else if (fs::is_regular_file(path, ec)) {
    entry["kind"] = "file";
    entry["bytes"] = static_cast<int64_t>(fs::file_size(path, ec));
    entry["checksum"] = FileChecksum(path);
  } else {
    throw Error(path.string() + ": input does not exist");
  }
  inputs_.push_back(entry);
}

void Provenance::AddOutput(const fs::path& path) { outputs_.push_back(path.string()); }
void Provenance::SetCount(const std::string& key, int64_t value) { counts_[key] = value; }
void Provenance::AddPhaseSeconds(const std::string& phase, double seconds) {
  phases_[phase] += seconds;
}
void Provenance::SetNote(const std::string& key, nlohmann::json value) {
  notes_[key] = std::move(value);
}

nlohmann::json Provenance::ToJson() const {
  nlohmann::json json = {
      {"tool", tool_},
      {"vloc_version", VersionString()},
      {"host", HostName()},
      {"started_at", started_at_},
      {"finished_at", UtcNow()},
      {"command_line", command_line_},
      {"options", options_},
      {"inputs", inputs_},
      {"outputs", outputs_},
      {"counts", counts_},
      {"phase_seconds", phases_},
      {"wall_seconds", timer_.Seconds()},
      {"cpu_seconds", CpuSeconds()},
      {"peak_rss_bytes", PeakRssBytes()},
      {"children_cpu_seconds", ChildrenCpuSeconds()},
      {"children_peak_rss_bytes", ChildrenPeakRssBytes()},
  };
  if (!notes_.empty()) json["notes"] = notes_;
  return json;
}

void Provenance::WriteFor(const fs::path& output) const {
  try {
    nlohmann::json json = ToJson();
    // The checksum of each output as it stands now: vloc-merge checks a shard against it (a
    // truncated, torn or swapped shard no longer matches its sidecar).
    nlohmann::json checksums = nlohmann::json::object();
    for (const std::string& path : outputs_) {
      std::error_code ec;
      if (fs::is_regular_file(path, ec))
        checksums[fs::path(path).filename().string()] = FileChecksum(path);
    }
    json["output_checksums"] = checksums;
    WriteJsonArtifact(ProvenancePath(output), kProvenanceFormat, json);
  } catch (const std::exception& e) {
    // An output without its sidecar is incomplete (make would take it as done): remove them.
    std::error_code ec;
    fs::remove(output, ec);
    for (const std::string& path : outputs_) fs::remove(path, ec);
    throw Error(std::string(e.what()) + "; removed " + output.string() +
                " and the other outputs of this run, rerun when fixed");
  }
}

nlohmann::json ReadProvenance(const fs::path& sidecar) {
  return ReadJsonArtifact(sidecar, kProvenanceFormat);
}

}  // namespace vloc
