#include "common/io/kapture_reconstruction.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <vector>

#include "common/util/atomic_file.h"
#include "common/util/error.h"
#include "common/util/text.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

const char* FolderOf(KaptureFeatureKind kind) {
  switch (kind) {
    case KaptureFeatureKind::kKeypoints:
      return "keypoints";
    case KaptureFeatureKind::kDescriptors:
      return "descriptors";
    case KaptureFeatureKind::kGlobalFeatures:
      return "global_features";
  }
  return "?";
}

const char* ExtensionOf(KaptureFeatureKind kind) {
  switch (kind) {
    case KaptureFeatureKind::kKeypoints:
      return ".kpt";
    case KaptureFeatureKind::kDescriptors:
      return ".desc";
    case KaptureFeatureKind::kGlobalFeatures:
      return ".gfeat";
  }
  return "?";
}

std::string TypeFileName(KaptureFeatureKind kind) { return std::string(FolderOf(kind)) + ".txt"; }

size_t DtypeBytes(const std::string& dtype, const fs::path& file) {
  if (dtype == "float32") return 4;
  if (dtype == "float64") return 8;
  if (dtype == "uint8") return 1;
  throw FormatError(file.string(),
                    "dtype '" + dtype + "' is not one vloc reads (float32, float64, uint8)");
}

// A binary file of `dtype` values as doubles, row count checked against `dsize`.
std::vector<double> ReadArray(const fs::path& path, const std::string& dtype, int dsize) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string() + ": cannot read");
  const std::vector<char> bytes((std::istreambuf_iterator<char>(in)),
                                std::istreambuf_iterator<char>());
  const size_t width = DtypeBytes(dtype, path);
  const size_t row = width * static_cast<size_t>(dsize);
  if (row == 0 || bytes.size() % row != 0) {
    throw FormatError(path.string(), std::to_string(bytes.size()) +
                                         " bytes are not a whole number of " +
                                         std::to_string(dsize) + " x " + dtype + " rows");
  }
  std::vector<double> values(bytes.size() / width);
  for (size_t i = 0; i < values.size(); ++i) {
    const char* at = bytes.data() + i * width;
    if (width == 4) {
      float v;
      std::memcpy(&v, at, 4);
      values[i] = v;
    } else if (width == 8) {
      std::memcpy(&values[i], at, 8);
    } else {
      values[i] = static_cast<unsigned char>(*at);
    }
    if (!std::isfinite(values[i]))
      throw FormatError(path.string(), "value " + std::to_string(i) + " is not finite");
  }
  return values;
}

void WriteFloats(const fs::path& path, const std::vector<float>& values) {
  fs::create_directories(path.parent_path());
  WriteTextFileAtomic(path, [&](std::ostream& out) {
    out.write(reinterpret_cast<const char*>(values.data()),
              static_cast<std::streamsize>(values.size() * sizeof(float)));
  });
}

fs::path DataFile(const fs::path& kapture, KaptureFeatureKind kind, const std::string& type,
                  const std::string& image) {
  return KaptureFeatureDir(kapture, kind, type) / (image + ExtensionOf(kind));
}

}  // namespace

fs::path KaptureFeatureDir(const fs::path& kapture, KaptureFeatureKind kind,
                           const std::string& type) {
  return kapture / "reconstruction" / FolderOf(kind) / type;
}

KaptureFeatureType ReadKaptureFeatureType(const fs::path& type_dir, KaptureFeatureKind kind) {
  const fs::path path = type_dir / TypeFileName(kind);
  std::ifstream in(path);
  if (!in) throw Error(path.string() + ": cannot read (not a kapture " + FolderOf(kind) + " type)");
  std::string line;
  while (std::getline(in, line)) {
    const std::string t = Trim(line);
    if (t.empty() || t[0] == '#') continue;
    std::vector<std::string> f;
    for (const std::string& field : SplitCsv(t)) f.push_back(Trim(field));
    const size_t expected = kind == KaptureFeatureKind::kDescriptors      ? 5
                            : kind == KaptureFeatureKind::kGlobalFeatures ? 4
                                                                          : 3;
    if (f.size() != expected)
      throw FormatError(path.string(), "expected " + std::to_string(expected) + " fields, got " +
                                           std::to_string(f.size()) + ": '" + t + "'");
    KaptureFeatureType type;
    type.name = f[0];
    type.dtype = f[1];
    try {
      type.dsize = std::stoi(f[2]);
    } catch (const std::exception&) {
      throw FormatError(path.string(), "dsize '" + f[2] + "' is not an integer");
    }
    if (type.dsize < 1) throw FormatError(path.string(), "dsize must be >= 1");
    DtypeBytes(type.dtype, path);
    if (kind == KaptureFeatureKind::kDescriptors) type.keypoints_type = f[3];
    if (kind != KaptureFeatureKind::kKeypoints) type.metric_type = f.back();
    return type;
  }
  throw FormatError(path.string(), "no description line");
}

void WriteKaptureFeatureType(const fs::path& type_dir, KaptureFeatureKind kind,
                             const KaptureFeatureType& type) {
  fs::create_directories(type_dir);
  WriteTextFileAtomic(type_dir / TypeFileName(kind), [&](std::ostream& out) {
    out << "# kapture format: 1.1\n";
    switch (kind) {
      case KaptureFeatureKind::kKeypoints:
        out << "# name, dtype, dsize\n" << type.name << ", " << type.dtype << ", " << type.dsize;
        break;
      case KaptureFeatureKind::kDescriptors:
        out << "# name, dtype, dsize, keypoints_type, metric_type\n"
            << type.name << ", " << type.dtype << ", " << type.dsize << ", " << type.keypoints_type
            << ", " << type.metric_type;
        break;
      case KaptureFeatureKind::kGlobalFeatures:
        out << "# name, dtype, dsize, metric_type\n"
            << type.name << ", " << type.dtype << ", " << type.dsize << ", " << type.metric_type;
        break;
    }
    out << "\n";
  });
}

LocalFeatures ReadKaptureLocalFeatures(const fs::path& kapture, const std::string& keypoints_type,
                                       const std::string& descriptors_type,
                                       const std::string& image) {
  const fs::path kp_dir =
      KaptureFeatureDir(kapture, KaptureFeatureKind::kKeypoints, keypoints_type);
  const KaptureFeatureType kp_type = ReadKaptureFeatureType(kp_dir, KaptureFeatureKind::kKeypoints);
  if (kp_type.dsize < 2)
    throw FormatError((kp_dir / "keypoints.txt").string(), "keypoints need dsize >= 2 (x, y)");
  const fs::path kp_file = DataFile(kapture, KaptureFeatureKind::kKeypoints, keypoints_type, image);
  const std::vector<double> kp = ReadArray(kp_file, kp_type.dtype, kp_type.dsize);
  const int n = static_cast<int>(kp.size() / kp_type.dsize);
  LocalFeatures f;
  f.keypoints.resize(n, 2);
  if (kp_type.dsize >= 4) f.scales.resize(n), f.orientations.resize(n);
  for (int i = 0; i < n; ++i) {
    const double* row = kp.data() + static_cast<size_t>(i) * kp_type.dsize;
    f.keypoints(i, 0) = static_cast<float>(row[0]);
    f.keypoints(i, 1) = static_cast<float>(row[1]);
    if (kp_type.dsize >= 4)
      f.scales(i) = static_cast<float>(row[2]), f.orientations(i) = static_cast<float>(row[3]);
  }
  if (!descriptors_type.empty()) {
    const fs::path d_dir =
        KaptureFeatureDir(kapture, KaptureFeatureKind::kDescriptors, descriptors_type);
    const KaptureFeatureType d_type =
        ReadKaptureFeatureType(d_dir, KaptureFeatureKind::kDescriptors);
    const fs::path d_file =
        DataFile(kapture, KaptureFeatureKind::kDescriptors, descriptors_type, image);
    const std::vector<double> d = ReadArray(d_file, d_type.dtype, d_type.dsize);
    if (static_cast<int>(d.size() / d_type.dsize) != n) {
      throw FormatError(d_file.string(), std::to_string(d.size() / d_type.dsize) +
                                             " descriptors for " + std::to_string(n) +
                                             " keypoints in " + kp_file.string());
    }
    f.descriptors.resize(d_type.dsize, n);
    for (int i = 0; i < n; ++i)
      for (int k = 0; k < d_type.dsize; ++k)
        f.descriptors(k, i) = static_cast<float>(d[static_cast<size_t>(i) * d_type.dsize + k]);
  }
  f.Check();
  return f;
}

void WriteKaptureLocalTypes(const fs::path& kapture, const std::string& keypoints_type,
                            const std::string& descriptors_type, const LocalFeatures& example) {
  KaptureFeatureType kp;
  kp.name = keypoints_type;
  kp.dsize = example.scales.size() > 0 && example.orientations.size() > 0 ? 4 : 2;
  WriteKaptureFeatureType(
      KaptureFeatureDir(kapture, KaptureFeatureKind::kKeypoints, keypoints_type),
      KaptureFeatureKind::kKeypoints, kp);
  KaptureFeatureType d;
  d.name = descriptors_type;
  d.dsize = static_cast<int>(example.descriptors.rows());
  d.keypoints_type = keypoints_type;
  WriteKaptureFeatureType(
      KaptureFeatureDir(kapture, KaptureFeatureKind::kDescriptors, descriptors_type),
      KaptureFeatureKind::kDescriptors, d);
}

void WriteKaptureLocalFeatures(const fs::path& kapture, const std::string& keypoints_type,
                               const std::string& descriptors_type, const std::string& image,
                               const LocalFeatures& features) {
  features.Check();
  const bool oriented = features.scales.size() > 0 && features.orientations.size() > 0;
  const int n = features.size();
  std::vector<float> kp;
  kp.reserve(static_cast<size_t>(n) * (oriented ? 4 : 2));
  for (int i = 0; i < n; ++i) {
    kp.push_back(features.keypoints(i, 0));
    kp.push_back(features.keypoints(i, 1));
    if (oriented) kp.push_back(features.scales(i)), kp.push_back(features.orientations(i));
  }
  WriteFloats(DataFile(kapture, KaptureFeatureKind::kKeypoints, keypoints_type, image), kp);
  std::vector<float> d;
  d.reserve(static_cast<size_t>(features.descriptors.size()));
  for (int i = 0; i < n; ++i)
    for (Eigen::Index k = 0; k < features.descriptors.rows(); ++k)
      d.push_back(features.descriptors(k, i));
  WriteFloats(DataFile(kapture, KaptureFeatureKind::kDescriptors, descriptors_type, image), d);
}

Eigen::VectorXf ReadKaptureGlobalFeature(const fs::path& kapture, const std::string& type,
                                         const std::string& image) {
  const fs::path dir = KaptureFeatureDir(kapture, KaptureFeatureKind::kGlobalFeatures, type);
  const KaptureFeatureType t = ReadKaptureFeatureType(dir, KaptureFeatureKind::kGlobalFeatures);
  const fs::path file = DataFile(kapture, KaptureFeatureKind::kGlobalFeatures, type, image);
  const std::vector<double> v = ReadArray(file, t.dtype, t.dsize);
  if (static_cast<int>(v.size()) != t.dsize)
    throw FormatError(file.string(),
                      std::to_string(v.size()) + " values, expected " + std::to_string(t.dsize));
  Eigen::VectorXf out(t.dsize);
  for (int i = 0; i < t.dsize; ++i) out(i) = static_cast<float>(v[i]);
  return out;
}

void WriteKaptureGlobalFeature(const fs::path& kapture, const std::string& type,
                               const std::string& image, const Eigen::VectorXf& descriptor) {
  const fs::path dir = KaptureFeatureDir(kapture, KaptureFeatureKind::kGlobalFeatures, type);
  if (!fs::exists(dir / "global_features.txt")) {
    KaptureFeatureType t;
    t.name = type;
    t.dsize = static_cast<int>(descriptor.size());
    WriteKaptureFeatureType(dir, KaptureFeatureKind::kGlobalFeatures, t);
  }
  WriteFloats(DataFile(kapture, KaptureFeatureKind::kGlobalFeatures, type, image),
              std::vector<float>(descriptor.data(), descriptor.data() + descriptor.size()));
}

namespace {

fs::path MatchesFile(const fs::path& kapture, const std::string& keypoints_type,
                     const std::string& first, const std::string& second) {
  return kapture / "reconstruction" / "matches" / keypoints_type / (first + ".overlapping") /
         (second + ".matches");
}

}  // namespace

int CountKaptureKeypoints(const fs::path& kapture, const std::string& keypoints_type,
                          const std::string& image) {
  const fs::path dir = KaptureFeatureDir(kapture, KaptureFeatureKind::kKeypoints, keypoints_type);
  const KaptureFeatureType type = ReadKaptureFeatureType(dir, KaptureFeatureKind::kKeypoints);
  const fs::path file = DataFile(kapture, KaptureFeatureKind::kKeypoints, keypoints_type, image);
  std::error_code ec;
  const uintmax_t bytes = fs::file_size(file, ec);
  if (ec) throw Error(file.string() + ": cannot read (" + ec.message() + ")");
  const uintmax_t row = DtypeBytes(type.dtype, file) * static_cast<uintmax_t>(type.dsize);
  if (bytes % row != 0)
    throw FormatError(file.string(),
                      std::to_string(bytes) + " bytes are not a whole number of rows");
  return static_cast<int>(bytes / row);
}

void WriteKaptureMatches(const fs::path& kapture, const std::string& keypoints_type,
                         const std::string& image0, const std::string& image1,
                         const Matches& matches) {
  const bool swap = image1 < image0;
  std::vector<double> rows;
  for (size_t i = 0; i < matches.matches0.size(); ++i) {
    const int32_t j = matches.matches0[i];
    if (j < 0) continue;
    const double score = i < matches.matching_scores0.size() ? matches.matching_scores0[i] : 1.0;
    rows.push_back(swap ? j : static_cast<double>(i));
    rows.push_back(swap ? static_cast<double>(i) : j);
    rows.push_back(score);
  }
  if (swap) {  // rows sorted by the first image's index, as a matcher run on it would give
    std::vector<size_t> order(rows.size() / 3);
    for (size_t k = 0; k < order.size(); ++k) order[k] = k;
    std::sort(order.begin(), order.end(),
              [&](size_t a, size_t b) { return rows[3 * a] < rows[3 * b]; });
    std::vector<double> sorted;
    for (size_t k : order)
      sorted.insert(sorted.end(), rows.begin() + 3 * k, rows.begin() + 3 * k + 3);
    rows.swap(sorted);
  }
  const fs::path path =
      MatchesFile(kapture, keypoints_type, swap ? image1 : image0, swap ? image0 : image1);
  fs::create_directories(path.parent_path());
  WriteTextFileAtomic(path, [&](std::ostream& out) {
    out.write(reinterpret_cast<const char*>(rows.data()),
              static_cast<std::streamsize>(rows.size() * sizeof(double)));
  });
}

std::optional<Matches> ReadKaptureMatches(const fs::path& kapture,
                                          const std::string& keypoints_type,
                                          const std::string& image0, const std::string& image1,
                                          int keypoints0) {
  const bool swap = image1 < image0;
  const fs::path path =
      MatchesFile(kapture, keypoints_type, swap ? image1 : image0, swap ? image0 : image1);
  if (!fs::exists(path)) return std::nullopt;
  const std::vector<double> rows = ReadArray(path, "float64", 3);
  Matches m;
  m.matches0.assign(static_cast<size_t>(keypoints0), -1);
  m.matching_scores0.assign(static_cast<size_t>(keypoints0), 0.0f);
  for (size_t k = 0; k + 2 < rows.size(); k += 3) {
    const double i = swap ? rows[k + 1] : rows[k], j = swap ? rows[k] : rows[k + 1];
    if (!(i >= 0 && i < keypoints0 && j >= 0 && i == std::floor(i) && j == std::floor(j)))
      throw FormatError(path.string(), "row " + std::to_string(k / 3) + ": index out of range");
    m.matches0[static_cast<size_t>(i)] = static_cast<int32_t>(j);
    m.matching_scores0[static_cast<size_t>(i)] = static_cast<float>(rows[k + 2]);
  }
  return m;
}

}  // namespace vloc
