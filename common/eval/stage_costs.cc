#include "common/eval/stage_costs.h"

#include <algorithm>
#include <iomanip>
#include <sstream>

#include <nlohmann/json.hpp>

#include "common/io/provenance.h"
#include "common/util/logging.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

std::string NormalPath(const std::string& path) {
  std::error_code ec;
  const fs::path absolute = fs::absolute(path, ec);
  return (ec ? fs::path(path) : absolute).lexically_normal().string();
}

constexpr char kSidecarSuffix[] = ".prov.json";

StageCost CostFromProvenance(const nlohmann::json& p, const std::string& output) {
  StageCost r;
  r.tool = p.value("tool", "?");
  r.output = output;
  r.wall = p.value("wall_seconds", 0.0);
  // The stage and the processes it ran (COLMAP): their CPU time added, the larger peak.
  r.cpu = p.value("cpu_seconds", 0.0) + std::max(0.0, p.value("children_cpu_seconds", 0.0));
  r.peak_rss = std::max(p.value("peak_rss_bytes", int64_t{0}),
                        p.value("children_peak_rss_bytes", int64_t{0}));
  if (p.contains("counts") && p["counts"].contains("queries"))
    r.queries = p["counts"]["queries"].get<int64_t>();
  // Per-query phase split for stages that report computed queries.
  const int64_t computed =
      p.contains("counts") ? p["counts"].value("computed", r.queries) : r.queries;
  if (computed > 0 && p.contains("phase_seconds")) {
    for (const auto& [phase, sec] : p["phase_seconds"].items()) {
      if (phase == "load" || phase == "total") continue;
      std::ostringstream s;
      s << phase << " " << std::fixed << std::setprecision(3)
        << sec.get<double>() / static_cast<double>(computed);
      r.phases += (r.phases.empty() ? "" : ", ") + s.str();
    }
  }
  // A model built once (vloc-triangulate): its size and the seconds of its phases.
  if (computed <= 0 && p.contains("counts") && p["counts"].contains("points")) {
    std::ostringstream s;
    s << "model: " << p["counts"]["points"].get<int64_t>() << " points";
    if (p.contains("notes") && p["notes"].contains("model_mb"))
      s << ", " << std::fixed << std::setprecision(1) << p["notes"]["model_mb"].get<double>()
        << " MB";
    const nlohmann::json phases = p.value("phase_seconds", nlohmann::json::object());
    for (const auto& [phase, sec] : phases.items())
      s << ", " << phase << " " << std::fixed << std::setprecision(1) << sec.get<double>() << " s";
    r.phases = s.str();
  }
  // Inputs are {"path": ...} objects, outputs plain paths (docs/FORMATS.md).
  const auto path_of = [](const nlohmann::json& f) {
    return f.is_string() ? f.get<std::string>() : f.value("path", std::string());
  };
  for (const auto& f : p.value("inputs", nlohmann::json::array()))
    r.inputs.insert(NormalPath(path_of(f)));
  for (const auto& f : p.value("outputs", nlohmann::json::array()))
    r.outputs.insert(NormalPath(path_of(f)));
  return r;
}

}  // namespace

std::vector<StageCost> ReadStageCosts(const std::vector<fs::path>& dirs) {
  const size_t suffix = sizeof(kSidecarSuffix) - 1;
  std::vector<std::pair<std::string, StageCost>> rows;  // (run key, row)
  for (const fs::path& dir : dirs) {
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(dir, ec)) {
      const std::string name = entry.path().filename().string();
      if (name.size() < suffix || name.substr(name.size() - suffix) != kSidecarSuffix) continue;
      try {
        const nlohmann::json p = ReadProvenance(entry.path());
        // The key groups the sidecars of one run: start time, tool and the outputs they list.
        rows.emplace_back(p.value("started_at", "") + " " + p.value("tool", "?") + " " +
                              p.value("outputs", nlohmann::json::array()).dump(),
                          CostFromProvenance(p, name.substr(0, name.size() - suffix)));
      } catch (const std::exception& e) {
        VLOC_LOG(Warning) << entry.path().string() << ": skipped (" << e.what() << ")";
      }
    }
  }
  std::sort(rows.begin(), rows.end(), [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first < b.first : a.second.output < b.second.output;
  });
  std::vector<StageCost> out;
  for (size_t i = 0; i < rows.size(); ++i) {
    if (i > 0 && rows[i].first == rows[i - 1].first) continue;
    out.push_back(rows[i].second);
  }
  return out;
}

std::vector<StageCost> Lineage(const std::vector<StageCost>& rows,
                               const std::vector<fs::path>& files) {
  std::set<std::string> needed;
  for (const fs::path& f : files) needed.insert(NormalPath(f.string()));
  std::vector<char> used(rows.size(), 0);
  for (bool grew = true; grew;) {
    grew = false;
    for (size_t i = 0; i < rows.size(); ++i) {
      if (used[i]) continue;
      for (const std::string& output : rows[i].outputs) {
        if (needed.count(output) == 0) continue;
        used[i] = 1;
        grew = true;
        needed.insert(rows[i].inputs.begin(), rows[i].inputs.end());
        break;
      }
    }
  }
  std::vector<StageCost> out;
  for (size_t i = 0; i < rows.size(); ++i)
    if (used[i]) out.push_back(rows[i]);
  return out;
}

}  // namespace vloc
