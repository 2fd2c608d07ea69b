#pragma once
// Text artifacts between stages (docs/FORMATS.md):
//
//   pairs / shortlists   "<query> <database> [<score>]" per line, best first per query
//                        (hloc's pairs files have no score and are read too)
//   poses                "<name> <qw> <qx> <qy> <qz> <tx> <ty> <tz>", cam_from_world, the
//                        Long-Term Visual Localization benchmark's submission format
//   reference points     "<query> <x> <y> <X> <Y> <Z>": 2D-3D correspondences of a query at
//                        its reference pose (pixel, world point), for the reprojection error
//   query details        JSON lines: a header object, then one object per query (candidates,
//                        inlier counts, fallback used, per-phase times)
//
// Text files start with "# vloc format: vloc.<name> <version>"; files without it are read as
// foreign (hloc, the benchmark) files. Image names must not contain spaces.

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/geometry/pose.h"
#include "common/io/format.h"
#include "common/util/atomic_file.h"
#include "common/util/names.h"

namespace vloc {

struct RetrievalPair {
  std::string query;
  std::string database;
  double score = NAN;  // NaN: no score (written as two columns)
};

struct NamedPose {
  std::string name;
  Rigid3d cam_from_world;
};

// Reads vloc's pairs (stamped, optional score), hloc's (`<query> <database>`, no header) and
// kapture-localization's pairsfiles (`# kapture format` header, `query, map, score` lines).
std::vector<RetrievalPair> ReadPairs(const std::filesystem::path& path);
// kVloc: the stamped format with scores (docs/FORMATS.md); kHloc: two columns and nothing
// else, the only form hloc's parse_retrieval reads (scores are not kept).
// vloc: stamped, "query database score"; hloc: "query database" (hloc's parse_retrieval);
// kapture: kapture-localization's pairsfile, "# kapture format: 1.1" then "query, map, score".
enum class PairsStyle { kVloc, kHloc, kKapture };
const NameTable<PairsStyle>& PairsStyleNames();  // vloc, hloc, kapture
void WritePairs(const std::filesystem::path& path, const std::vector<RetrievalPair>& pairs,
                PairsStyle style = PairsStyle::kVloc);

std::vector<NamedPose> ReadPoses(const std::filesystem::path& path);
// `header` = false writes the bare benchmark format (for submission).
void WritePoses(const std::filesystem::path& path, const std::vector<NamedPose>& poses,
                bool header = true);

// A reference 2D-3D correspondence of a query (thesis Sec. 3.5.1, Tab. 3.3): a pixel of the
// query image (COLMAP's convention: (0, 0) is the top-left corner of the top-left pixel) and
// the world point seen there at the query's reference pose.
struct ReferencePoint {
  Eigen::Vector2d pixel;
  Eigen::Vector3d world;
};
// Per query name, in file order. Non-finite values and malformed lines are FormatErrors.
std::map<std::string, std::vector<ReferencePoint>> ReadReferencePoints(
    const std::filesystem::path& path);
void WriteReferencePoints(const std::filesystem::path& path,
                          const std::map<std::string, std::vector<ReferencePoint>>& points);

// Reads a JSON-lines artifact: checks the header line, returns the records. A malformed line
// is a FormatError with its line number.
// A pose in JSON artifacts: [qw, qx, qy, qz, tx, ty, tz] (cam_from_world or cam_from_frame).
nlohmann::json PoseToJson(const Rigid3d& pose);
// Throws Error for anything but 7 finite numbers with a non-zero quaternion.
Rigid3d PoseFromJson(const nlohmann::json& j);

std::vector<nlohmann::json> ReadJsonLines(const std::filesystem::path& path,
                                          const FormatId& format);

// Appends records to "<final>.partial", one flushed line each, and renames to the final
// name on Commit(). With `resume`, an existing partial (or final) file is kept: complete
// lines are read back, a torn last line is dropped, and done() lists their `key_field` values.
class JsonLinesWriter {
 public:
  JsonLinesWriter(const std::filesystem::path& final_path, const FormatId& format, bool resume,
                  std::string key_field = "name");
  const std::set<std::string>& done() const { return done_; }
  // The items not yet in the output, in order; logs "resuming: K of N <what> already done"
  // when some are.
  std::vector<std::string> Pending(const std::vector<std::string>& items,
                                   const std::string& what = "queries") const;
  void Append(const nlohmann::json& record);
  void Commit();

 private:
  std::filesystem::path final_path_;
  std::filesystem::path partial_path_;
  std::string key_field_;
  std::set<std::string> done_;
  std::ofstream out_;
  bool committed_ = false;
};

}  // namespace vloc
