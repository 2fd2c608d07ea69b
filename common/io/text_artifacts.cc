#include "common/io/text_artifacts.h"

#include <utility>

#include "common/io/format.h"
#include "common/util/error.h"
#include "common/util/logging.h"
#include "common/util/text.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

// Data lines of a vloc text artifact (header checked), with their line numbers.
template <typename Callback>
void ForEachDataLine(const fs::path& path, const FormatId& format, Callback callback) {
  LineReader reader(path);
  std::string line;
  bool first = true;
  while (reader.Next(&line)) {
    if (first) {
      first = false;
      if (CheckTextFormatHeader(path.string(), line, format)) continue;
    }
    const std::string trimmed = Trim(line);
    if (trimmed.empty() || trimmed[0] == '#') continue;
    callback(reader, SplitWhitespace(trimmed));
  }
}

void CheckName(const std::string& name) {
  if (name.empty() || name.find_first_of(" \t\n") != std::string::npos) {
    throw Error("image name '" + name + "' is empty or contains whitespace");
  }
}

}  // namespace

std::vector<RetrievalPair> ReadPairs(const fs::path& path) {
  std::vector<RetrievalPair> pairs;
  ForEachDataLine(path, kPairsFormat,
                  [&](const LineReader& reader, const std::vector<std::string>& fields) {
                    // kapture-localization's pairsfile: "query, map, score" (names have no
                    // commas in kapture).
                    std::vector<std::string> f = fields;
                    std::string joined;
                    for (const std::string& v : fields) joined += (joined.empty() ? "" : " ") + v;
                    if (joined.find(',') != std::string::npos) f = SplitCsv(joined);
                    if (f.size() != 2 && f.size() != 3) {
                      reader.Fail(
                          "expected '<query> <database> [<score>]' (or 'query, map, "
                          "score'), got " +
                          std::to_string(f.size()) + " fields");
                    }
                    RetrievalPair pair{f[0], f[1], NAN};
                    if (f.size() == 3) pair.score = reader.ParseDouble(f[2], "score");
                    pairs.push_back(std::move(pair));
                  });
  return pairs;
}

const NameTable<PairsStyle>& PairsStyleNames() {
  static const NameTable<PairsStyle> table = {
      {"vloc", PairsStyle::kVloc}, {"hloc", PairsStyle::kHloc}, {"kapture", PairsStyle::kKapture}};
  return table;
}

void WritePairs(const fs::path& path, const std::vector<RetrievalPair>& pairs, PairsStyle style) {
  for (const RetrievalPair& p : pairs) {
    CheckName(p.query);
    CheckName(p.database);
  }
  WriteTextFileAtomic(path, [&](std::ostream& out) {
    if (style == PairsStyle::kVloc) out << TextFormatHeader(kPairsFormat) << "\n";
    if (style == PairsStyle::kKapture)
      out << "# kapture format: 1.1\n# query_image, map_image, score\n";
    for (const RetrievalPair& p : pairs) {
      if (style == PairsStyle::kKapture) {
        out << p.query << ", " << p.database << ", "
            << FormatDouble(std::isfinite(p.score) ? p.score : 0.0) << "\n";
        continue;
      }
      out << p.query << " " << p.database;
      if (style == PairsStyle::kVloc && std::isfinite(p.score)) out << " " << FormatDouble(p.score);
      out << "\n";
    }
  });
}

std::vector<NamedPose> ReadPoses(const fs::path& path) {
  std::vector<NamedPose> poses;
  ForEachDataLine(path, kPosesFormat,
                  [&](const LineReader& reader, const std::vector<std::string>& f) {
                    if (f.size() != 8) {
                      reader.Fail("expected '<name> qw qx qy qz tx ty tz', got " +
                                  std::to_string(f.size()) + " fields");
                    }
                    double v[7];
                    static const char* kNames[] = {"qw", "qx", "qy", "qz", "tx", "ty", "tz"};
                    for (int i = 0; i < 7; ++i) v[i] = reader.ParseDouble(f[i + 1], kNames[i]);
                    try {
                      poses.push_back({f[0], Rigid3d(QuaternionFromWxyz(v[0], v[1], v[2], v[3]),
                                                     Eigen::Vector3d(v[4], v[5], v[6]))});
                    } catch (const Error& e) {
                      reader.Fail(e.what());
                    }
                  });
  return poses;
}

void WritePoses(const fs::path& path, const std::vector<NamedPose>& poses, bool header) {
  for (const NamedPose& p : poses) CheckName(p.name);
  WriteTextFileAtomic(path, [&](std::ostream& out) {
    if (header) out << TextFormatHeader(kPosesFormat) << "\n";
    for (const NamedPose& p : poses) {
      const auto q = QuaternionToWxyz(p.cam_from_world.rotation);
      const Eigen::Vector3d& t = p.cam_from_world.translation;
      out << p.name;
      for (double v : {q[0], q[1], q[2], q[3], t.x(), t.y(), t.z()}) out << " " << FormatDouble(v);
      out << "\n";
    }
  });
}

std::map<std::string, std::vector<ReferencePoint>> ReadReferencePoints(const fs::path& path) {
  std::map<std::string, std::vector<ReferencePoint>> points;
  ForEachDataLine(
      path, kReferencePointsFormat,
      [&](const LineReader& reader, const std::vector<std::string>& f) {
        if (f.size() != 6) {
          reader.Fail("expected '<query> x y X Y Z', got " + std::to_string(f.size()) + " fields");
        }
        static const char* kNames[] = {"x", "y", "X", "Y", "Z"};
        double v[5];
        for (int i = 0; i < 5; ++i) v[i] = reader.ParseDouble(f[i + 1], kNames[i]);
        points[f[0]].push_back({Eigen::Vector2d(v[0], v[1]), Eigen::Vector3d(v[2], v[3], v[4])});
      });
  return points;
}

void WriteReferencePoints(const fs::path& path,
                          const std::map<std::string, std::vector<ReferencePoint>>& points) {
  for (const auto& [name, list] : points) CheckName(name);
  WriteTextFileAtomic(path, [&](std::ostream& out) {
    out << TextFormatHeader(kReferencePointsFormat) << "\n";
    for (const auto& [name, list] : points) {
      for (const ReferencePoint& p : list) {
        out << name;
        for (double v : {p.pixel.x(), p.pixel.y(), p.world.x(), p.world.y(), p.world.z()})
          out << " " << FormatDouble(v);
        out << "\n";
      }
    }
  });
}

namespace {

nlohmann::json JsonLinesHeader(const FormatId& format) {
  return {{"format", std::string("vloc.") + format.name}, {"version", format.version}};
}

void CheckJsonLinesHeader(const std::string& path, const std::string& line,
                          const FormatId& format) {
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(line);
  } catch (const nlohmann::json::exception&) {
    throw FormatError(path, 1, "first line is not a JSON header");
  }
  if (!header.is_object() || !header.contains("format") || !header["format"].is_string() ||
      !header.contains("version") || !header["version"].is_number_integer()) {
    throw FormatError(path, 1, "first line must be {\"format\": ..., \"version\": ...}");
  }
  CheckFormat(path, header["format"].get<std::string>(), header["version"].get<long>(), format);
}

}  // namespace

nlohmann::json PoseToJson(const Rigid3d& pose) {
  const auto& q = pose.rotation;
  const auto& t = pose.translation;
  return {q.w(), q.x(), q.y(), q.z(), t.x(), t.y(), t.z()};
}

Rigid3d PoseFromJson(const nlohmann::json& j) {
  if (!j.is_array() || j.size() != 7) throw Error("a pose must be [qw, qx, qy, qz, tx, ty, tz]");
  double v[7];
  for (int i = 0; i < 7; ++i) {
    if (!j[i].is_number()) throw Error("a pose must be [qw, qx, qy, qz, tx, ty, tz] numbers");
    v[i] = j[i].get<double>();
  }
  const Eigen::Quaterniond q(v[0], v[1], v[2], v[3]);
  const Eigen::Vector3d t(v[4], v[5], v[6]);
  if (!q.coeffs().allFinite() || !(q.norm() > 0) || !t.allFinite())
    throw Error("a pose needs a non-zero finite quaternion and a finite translation");
  return Rigid3d(q, t);  // normalizes the quaternion
}

std::vector<nlohmann::json> ReadJsonLines(const fs::path& path, const FormatId& format) {
  LineReader reader(path);
  std::string line;
  if (!reader.Next(&line)) throw FormatError(path.string(), "empty file (no header line)");
  CheckJsonLinesHeader(path.string(), line, format);
  std::vector<nlohmann::json> records;
  while (reader.Next(&line)) {
    if (Trim(line).empty()) continue;
    try {
      records.push_back(nlohmann::json::parse(line));
    } catch (const nlohmann::json::exception&) {
      reader.Fail("malformed JSON line");
    }
  }
  return records;
}

JsonLinesWriter::JsonLinesWriter(const fs::path& final_path, const FormatId& format, bool resume,
                                 std::string key_field)
    : final_path_(final_path),
      partial_path_(PartialPath(final_path)),
      key_field_(std::move(key_field)) {
  std::error_code ec;
  if (!final_path.parent_path().empty()) fs::create_directories(final_path.parent_path(), ec);
  if (resume && !fs::exists(partial_path_) && fs::exists(final_path_)) {
    fs::rename(final_path_, partial_path_, ec);
  }
  bool reuse = false;
  if (resume && fs::exists(partial_path_)) {
    const std::string content = ReadTextFile(partial_path_);
    // Keep complete lines only: a killed writer may have left a torn last line.
    const size_t keep = content.rfind('\n') == std::string::npos ? 0 : content.rfind('\n') + 1;
    size_t start = 0;
    bool header_ok = false;
    std::vector<std::string> lines;
    while (start < keep) {
      const size_t end = content.find('\n', start);
      lines.push_back(content.substr(start, end - start));
      start = end + 1;
    }
    if (!lines.empty()) {
      CheckJsonLinesHeader(partial_path_.string(), lines[0], format);
      header_ok = true;
    }
    size_t valid_bytes = lines.empty() ? 0 : lines[0].size() + 1;
    for (size_t i = 1; i < lines.size(); ++i) {
      try {
        const nlohmann::json record = nlohmann::json::parse(lines[i]);
        if (record.contains(key_field_) && record[key_field_].is_string()) {
          done_.insert(record[key_field_].get<std::string>());
        }
        valid_bytes += lines[i].size() + 1;
      } catch (const nlohmann::json::exception&) {
        break;  // everything from a corrupt line on is redone
      }
    }
    if (header_ok) {
      fs::resize_file(partial_path_, valid_bytes, ec);
      reuse = !ec;
    }
  }
  if (reuse) {
    out_.open(partial_path_, std::ios::binary | std::ios::app);
  } else {
    done_.clear();
    out_.open(partial_path_, std::ios::binary | std::ios::trunc);
    out_ << JsonLinesHeader(format).dump() << "\n";
  }
  if (!out_) throw Error("cannot open " + partial_path_.string() + " for writing");
  out_.flush();
}

void JsonLinesWriter::Append(const nlohmann::json& record) {
  out_ << record.dump() << "\n";
  out_.flush();
  if (!out_) throw Error("write failed for " + partial_path_.string() + " (disk full?)");
  if (record.contains(key_field_) && record[key_field_].is_string()) {
    done_.insert(record[key_field_].get<std::string>());
  }
}

void JsonLinesWriter::Commit() {
  if (committed_) return;
  out_.close();
  std::error_code ec;
  fs::rename(partial_path_, final_path_, ec);
  if (ec) throw Error("cannot rename " + partial_path_.string() + " to " + final_path_.string());
  committed_ = true;
}

std::vector<std::string> JsonLinesWriter::Pending(const std::vector<std::string>& items,
                                                  const std::string& what) const {
  std::vector<std::string> todo;
  for (const std::string& item : items)
    if (!done_.count(item)) todo.push_back(item);
  if (todo.size() < items.size())
    VLOC_LOG(Info) << "resuming: " << items.size() - todo.size() << " of " << items.size() << " "
                   << what << " already done";
  return todo;
}

}  // namespace vloc
