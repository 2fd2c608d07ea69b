#include "stages/export/export.h"

#include <map>

#include "common/io/provenance.h"
#include "common/io/text_artifacts.h"
#include "common/util/cli.h"
#include "common/util/error.h"
#include "common/util/logging.h"

namespace vloc {

const NameTable<ExportFormat>& ExportFormatNames() {
  static const NameTable<ExportFormat> table = {{"ltvl", ExportFormat::kLtvl}};
  return table;
}

const NameTable<ExportNames>& ExportNamesNames() {
  static const NameTable<ExportNames> table = {{"file", ExportNames::kFile},
                                               {"camera-file", ExportNames::kCameraFile},
                                               {"path", ExportNames::kPath}};
  return table;
}

std::string ExportedName(const std::string& record_path, ExportNames names) {
  const size_t last = record_path.rfind('/');
  switch (names) {
    case ExportNames::kFile:
      return last == std::string::npos ? record_path : record_path.substr(last + 1);
    case ExportNames::kCameraFile: {
      if (last == std::string::npos || last == 0) return record_path;
      const size_t before = record_path.rfind('/', last - 1);
      return before == std::string::npos ? record_path : record_path.substr(before + 1);
    }
    case ExportNames::kPath:
      break;
  }
  return record_path;
}

void ExportOptions::Check() const {
  CheckOption(!poses.empty() && !output.empty(), "--poses and --output are required");
}

void AddExportOptions(CLI::App& app, ExportOptions* o) {
  app.add_option("--poses", o->poses, "poses (vloc.poses)")->required();
  app.add_option("--output,-o", o->output, "the exported file")->required();
  AddNamedOption(app, "--format", &o->format, ExportFormatNames(),
                 "the Long-Term Visual Localization benchmark's submission");
  AddNamedOption(app, "--names", &o->names, ExportNamesNames(),
                 "query names as the benchmark wants them: bare file name, camera/file, or the "
                 "kapture record path");
}

int RunExport(const ExportOptions& options, const nlohmann::json& resolved_options) {
  Provenance provenance("vloc-export", resolved_options);
  std::vector<NamedPose> poses = ReadPoses(options.poses);
  std::map<std::string, std::string> source_of;
  for (NamedPose& p : poses) {
    const std::string name = ExportedName(p.name, options.names);
    auto [it, inserted] = source_of.emplace(name, p.name);
    if (!inserted) {
      throw Error(options.poses.string() + ": '" + it->second + "' and '" + p.name +
                  "' would both be exported as '" + name + "'; use --names " +
                  (options.names == ExportNames::kFile ? "camera-file or path" : "path"));
    }
    p.name = name;
  }
  WritePoses(options.output, poses, /*header=*/false);
  provenance.AddInput(options.poses);
  provenance.AddOutput(options.output);
  provenance.SetCount("queries", static_cast<int64_t>(poses.size()));
  provenance.WriteFor(options.output);
  VLOC_LOG(Info) << poses.size() << " poses -> " << options.output.string() << " ("
                 << NameOf(ExportFormatNames(), options.format) << ", names "
                 << NameOf(ExportNamesNames(), options.names) << ")";
  return kExitOk;
}

}  // namespace vloc
