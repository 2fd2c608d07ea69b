#pragma once
// vloc-export: poses in the form another tool reads. --format ltvl writes a submission of the
// Long-Term Visual Localization benchmark (visuallocalization.net: Aachen Day-Night, InLoc,
// RobotCar Seasons, CMU Seasons, ...): one line "<name> qw qx qy qz tx ty tz" per query, the
// pose world-to-camera (cam_from_world, as vloc's poses and COLMAP's images.txt), no header
// line. The benchmark names a query by its bare file name (Aachen, InLoc: --names file) or by
// camera folder and file (RobotCar, CMU: --names camera-file), where vloc keeps the kapture
// record path ("query/night/nexus5x/IMG_1.jpg"); --names path keeps it. Names that collide
// once shortened are refused, naming both.
//
// Reads:  --poses (vloc.poses, e.g. vloc-geo-register's or vloc-verify's output).
// Writes: --output, atomically, with a provenance sidecar.

#include <filesystem>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/util/names.h"

namespace vloc {

enum class ExportFormat { kLtvl };
const NameTable<ExportFormat>& ExportFormatNames();  // ltvl

enum class ExportNames { kFile, kCameraFile, kPath };
const NameTable<ExportNames>& ExportNamesNames();  // file, camera-file, path

// The exported name of a record path: "query/night/nexus5x/IMG_1.jpg" -> "IMG_1.jpg" (file),
// "nexus5x/IMG_1.jpg" (camera-file), itself (path).
std::string ExportedName(const std::string& record_path, ExportNames names);

struct ExportOptions {
  std::filesystem::path poses;
  std::filesystem::path output;
  ExportFormat format = ExportFormat::kLtvl;
  ExportNames names = ExportNames::kFile;

  void Check() const;
};

void AddExportOptions(CLI::App& app, ExportOptions* options);
int RunExport(const ExportOptions& options, const nlohmann::json& resolved_options);

}  // namespace vloc
