#pragma once
// Format names and versions of vloc's own artifacts (docs/FORMATS.md). Every artifact names
// its format and version; readers accept versions up to the one they know and reject newer
// ones with a message saying what to do.
//
//   text files    first line "# vloc format: <name> <version>"
//   JSON files    top-level "format": "vloc.<name>", "version": <int>
//   JSON lines    first line {"format": "vloc.<name>", "version": <int>}
//   HDF5 files    root attributes vloc_format = "vloc.<name>", vloc_format_version = <int>

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

namespace vloc {

struct FormatId {
  const char* name;  // without the "vloc." prefix
  int version;       // the version this build writes and the newest it reads
};

inline constexpr FormatId kPairsFormat{"pairs", 1};
inline constexpr FormatId kPosesFormat{"poses", 1};
inline constexpr FormatId kQueryDetailsFormat{"query_details", 1};
inline constexpr FormatId kProvenanceFormat{"provenance", 1};
inline constexpr FormatId kGeoOriginFormat{"geo_origin", 1};
inline constexpr FormatId kLocalFeaturesFormat{"local_features", 1};
inline constexpr FormatId kGlobalFeaturesFormat{"global_features", 1};
inline constexpr FormatId kMatchesFormat{"matches", 1};
inline constexpr FormatId kBowFeaturesFormat{"bow_features", 1};
// Root attribute of a bow_features file: the vocabulary size of the model that made it.
inline constexpr const char* kBowWordsAttribute = "vloc_bow_words";
inline constexpr FormatId kEvaluationFormat{"evaluation", 1};
inline constexpr FormatId kLocalModelsFormat{"local_models", 1};
inline constexpr FormatId kPoseCandidatesFormat{"pose_candidates", 1};
inline constexpr FormatId kVerificationFormat{"verification", 1};
inline constexpr FormatId kLabelClassesFormat{"label_classes", 1};
inline constexpr FormatId kScanGraphFormat{"scan_graph", 1};
inline constexpr FormatId kGlobalModelFormat{"global_model", 1};
inline constexpr FormatId kReferencePointsFormat{"reference_points", 1};

// Throws FormatError unless `found_name` is "vloc.<expected.name>" and 1 <= found_version <=
// expected.version. Messages say what the file is and what to do.
void CheckFormat(const std::string& path, const std::string& found_name, long found_version,
                 const FormatId& expected);

// "# vloc format: pairs 1".
std::string TextFormatHeader(const FormatId& format);
// If `first_line` is a vloc header, checks it against `expected` (throws FormatError);
// returns false when the line is no vloc header (a foreign file, e.g. from hloc).
bool CheckTextFormatHeader(const std::string& path, const std::string& first_line,
                           const FormatId& expected);

// Reads a JSON file and checks its "format"/"version".
nlohmann::json ReadJsonArtifact(const std::filesystem::path& path, const FormatId& expected);
// Adds "format"/"version" and writes atomically, pretty-printed.
void WriteJsonArtifact(const std::filesystem::path& path, const FormatId& format,
                       nlohmann::json body);

}  // namespace vloc
