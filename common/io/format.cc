#include "common/io/format.h"

#include "common/util/atomic_file.h"
#include "common/util/error.h"
#include "common/util/text.h"

namespace vloc {

void CheckFormat(const std::string& path, const std::string& found_name, long found_version,
                 const FormatId& expected) {
  const std::string want = std::string("vloc.") + expected.name;
  if (found_name != want) {
    throw FormatError(path, "is a '" + found_name + "' artifact, expected '" + want + "'");
  }
  if (found_version > expected.version) {
    throw FormatError(path, want + " version " + std::to_string(found_version) +
                                " is newer than this vloc reads (up to " +
                                std::to_string(expected.version) +
                                "); upgrade vloc or regenerate the file with this version");
  }
  if (found_version < 1) {
    throw FormatError(path, want + " has invalid version " + std::to_string(found_version));
  }
}

std::string TextFormatHeader(const FormatId& format) {
  return std::string("# vloc format: vloc.") + format.name + " " + std::to_string(format.version);
}

bool CheckTextFormatHeader(const std::string& path, const std::string& first_line,
                           const FormatId& expected) {
  const std::string kPrefix = "# vloc format:";
  const std::string line = Trim(first_line);
  if (!StartsWith(line, kPrefix)) return false;
  const std::vector<std::string> fields = SplitWhitespace(line.substr(kPrefix.size()));
  if (fields.size() != 2) throw FormatError(path, 1, "malformed vloc format header '" + line + "'");
  char* end = nullptr;
  const long version = std::strtol(fields[1].c_str(), &end, 10);
  if (end != fields[1].c_str() + fields[1].size()) {
    throw FormatError(path, 1, "malformed format version '" + fields[1] + "'");
  }
  CheckFormat(path, fields[0], version, expected);
  return true;
}

nlohmann::json ReadJsonArtifact(const std::filesystem::path& path, const FormatId& expected) {
  const std::string text = ReadTextFile(path);
  nlohmann::json json;
  try {
    json = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(path.string(), std::string("invalid JSON (") + e.what() + ")");
  }
  if (!json.is_object() || !json.contains("format") || !json["format"].is_string() ||
      !json.contains("version") || !json["version"].is_number_integer()) {
    throw FormatError(path.string(),
                      std::string("not a vloc artifact (no format/version); expected "
                                  "vloc.") +
                          expected.name);
  }
  CheckFormat(path.string(), json["format"].get<std::string>(), json["version"].get<long>(),
              expected);
  return json;
}

void WriteJsonArtifact(const std::filesystem::path& path, const FormatId& format,
                       nlohmann::json body) {
  nlohmann::json out = nlohmann::json::object();
  out["format"] = std::string("vloc.") + format.name;
  out["version"] = format.version;
  for (auto& [key, value] : body.items()) out[key] = value;
  WriteTextFileAtomic(path, [&](std::ostream& stream) { stream << out.dump(2) << "\n"; });
}

}  // namespace vloc
