#include "common/io/features_h5.h"

#include <algorithm>
#include <memory>

#include "common/util/atomic_file.h"
#include "common/util/error.h"
#include "common/util/logging.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

std::string DashNames(std::string name) {
  std::replace(name.begin(), name.end(), '/', '-');
  return name;
}

void CheckName(const std::string& name) {
  if (name.empty() || name.front() == '/' || name.find("//") != std::string::npos) {
    throw Error("invalid image name '" + name + "' for an HDF5 artifact");
  }
}

Eigen::VectorXf ReadVector(const H5File& file, const std::string& path, size_t expected) {
  std::vector<uint64_t> dims;
  std::vector<float> data = file.ReadFloat(path, &dims);
  if (expected != static_cast<size_t>(-1) && data.size() != expected) {
    throw FormatError(file.path(), "'" + path + "' has " + std::to_string(data.size()) +
                                       " values, expected " + std::to_string(expected));
  }
  return Eigen::Map<Eigen::VectorXf>(data.data(), static_cast<Eigen::Index>(data.size()));
}

void WriteVector(H5File& file, const std::string& path, const Eigen::VectorXf& v) {
  file.WriteFloat(path, {static_cast<uint64_t>(v.size())}, v.data());
}

}  // namespace

void LocalFeatures::Check() const {
  const Eigen::Index n = keypoints.rows();
  auto fail = [&](const char* what, Eigen::Index got) {
    throw Error(std::string("local features: ") + what + " has " + std::to_string(got) +
                " entries for " + std::to_string(n) + " keypoints");
  };
  if (descriptors.size() > 0 && descriptors.cols() != n) fail("descriptors", descriptors.cols());
  if (scores.size() != 0 && scores.size() != n) fail("scores", scores.size());
  if (scales.size() != 0 && scales.size() != n) fail("scales", scales.size());
  if (orientations.size() != 0 && orientations.size() != n)
    fail("orientations", orientations.size());
}

int Matches::NumMatches() const {
  return static_cast<int>(
      std::count_if(matches0.begin(), matches0.end(), [](int32_t m) { return m >= 0; }));
}

std::string MatchPairKey(const std::string& name0, const std::string& name1) {
  return DashNames(name0) + "/" + DashNames(name1);
}

H5File OpenFeatureFile(const fs::path& path, const FormatId& format, H5File::Mode mode) {
  H5File file(path, mode);
  if (mode == H5File::Mode::kCreate) {
    file.StampFormat(format);
  } else {
    file.CheckFormatStamp(format);
  }
  return file;
}

void WriteLocalFeatures(H5File& file, const std::string& image, const LocalFeatures& f) {
  CheckName(image);
  f.Check();
  const uint64_t n = static_cast<uint64_t>(f.size());
  file.Delete(image);
  file.WriteFloat(image + "/keypoints", {n, 2}, f.keypoints.data());
  file.WriteFloat(image + "/descriptors", {static_cast<uint64_t>(f.descriptors.rows()), n},
                  f.descriptors.data());
  if (f.scores.size() > 0) WriteVector(file, image + "/scores", f.scores);
  if (f.scales.size() > 0) WriteVector(file, image + "/scales", f.scales);
  if (f.orientations.size() > 0) WriteVector(file, image + "/oris", f.orientations);
  const float size[2] = {static_cast<float>(f.image_width), static_cast<float>(f.image_height)};
  file.WriteFloat(image + "/image_size", {2}, size);
}

LocalFeatures ReadLocalFeatures(const H5File& file, const std::string& image) {
  if (!file.Exists(image + "/keypoints")) {
    throw FormatError(file.path(), "no local features for image '" + image + "'");
  }
  LocalFeatures f;
  std::vector<uint64_t> dims;
  std::vector<float> keypoints = file.ReadFloat(image + "/keypoints", &dims);
  if (dims.size() != 2 || dims[1] != 2) {
    throw FormatError(file.path(), "'" + image + "/keypoints' must be N x 2");
  }
  const auto n = static_cast<Eigen::Index>(dims[0]);
  f.keypoints = Eigen::Map<KeypointMatrix>(keypoints.data(), n, 2);
  if (file.Exists(image + "/descriptors")) {
    std::vector<float> descriptors = file.ReadFloat(image + "/descriptors", &dims);
    if (dims.size() != 2 || static_cast<Eigen::Index>(dims[1]) != n) {
      throw FormatError(file.path(),
                        "'" + image + "/descriptors' must be D x N with N = " + std::to_string(n));
    }
    f.descriptors =
        Eigen::Map<DescriptorMatrix>(descriptors.data(), static_cast<Eigen::Index>(dims[0]), n);
  }
  if (file.Exists(image + "/scores")) f.scores = ReadVector(file, image + "/scores", n);
  if (file.Exists(image + "/scales")) f.scales = ReadVector(file, image + "/scales", n);
  if (file.Exists(image + "/oris")) f.orientations = ReadVector(file, image + "/oris", n);
  if (file.Exists(image + "/image_size")) {
    const Eigen::VectorXf size = ReadVector(file, image + "/image_size", 2);
    f.image_width = static_cast<int>(size[0]);
    f.image_height = static_cast<int>(size[1]);
  }
  return f;
}

bool HasLocalFeatures(const H5File& file, const std::string& image) {
  return file.Exists(image + "/keypoints");
}

std::vector<std::string> ListLocalFeatureImages(const H5File& file) {
  return file.GroupsWithDataset("keypoints");
}

void WriteGlobalDescriptor(H5File& file, const std::string& image,
                           const Eigen::VectorXf& descriptor) {
  CheckName(image);
  if (descriptor.size() == 0) throw Error("empty global descriptor for '" + image + "'");
  WriteVector(file, image + "/global_descriptor", descriptor);
}

Eigen::VectorXf ReadGlobalDescriptor(const H5File& file, const std::string& image) {
  if (!HasGlobalDescriptor(file, image)) {
    throw FormatError(file.path(), "no global descriptor for image '" + image + "'");
  }
  return ReadVector(file, image + "/global_descriptor", static_cast<size_t>(-1));
}

bool HasGlobalDescriptor(const H5File& file, const std::string& image) {
  return file.Exists(image + "/global_descriptor");
}

std::vector<std::string> ListGlobalDescriptorImages(const H5File& file) {
  return file.GroupsWithDataset("global_descriptor");
}

void WriteMatches(H5File& file, const std::string& name0, const std::string& name1,
                  const Matches& m) {
  if (!m.matching_scores0.empty() && m.matching_scores0.size() != m.matches0.size()) {
    throw Error("matches: matching_scores0 and matches0 differ in length");
  }
  const std::string key = MatchPairKey(name0, name1);
  file.Delete(key);
  file.WriteInt32(key + "/matches0", {m.matches0.size()}, m.matches0.data());
  if (!m.matching_scores0.empty()) {
    file.WriteFloat(key + "/matching_scores0", {m.matching_scores0.size()},
                    m.matching_scores0.data());
  }
}

Matches ReadMatches(const H5File& file, const std::string& name0, const std::string& name1) {
  const std::string key = MatchPairKey(name0, name1);
  if (!file.Exists(key + "/matches0")) {
    throw FormatError(file.path(), "no matches for pair '" + name0 + "' '" + name1 + "'");
  }
  Matches m;
  std::vector<uint64_t> dims;
  m.matches0 = file.ReadInt32(key + "/matches0", &dims);
  if (file.Exists(key + "/matching_scores0")) {
    m.matching_scores0 = file.ReadFloat(key + "/matching_scores0", &dims);
    if (m.matching_scores0.size() != m.matches0.size()) {
      throw FormatError(file.path(),
                        "'" + key + "': matching_scores0 and matches0 differ in length");
    }
  }
  return m;
}

bool HasMatches(const H5File& file, const std::string& name0, const std::string& name1) {
  return file.Exists(MatchPairKey(name0, name1) + "/matches0");
}

H5ArtifactWriter::H5ArtifactWriter(const fs::path& final_path, const FormatId& format, bool resume)
    : final_path_(final_path), partial_path_(PartialPath(final_path)) {
  std::error_code ec;
  if (!final_path.parent_path().empty()) fs::create_directories(final_path.parent_path(), ec);
  if (resume && !fs::exists(partial_path_) && fs::exists(final_path_)) {
    fs::rename(final_path_, partial_path_, ec);  // reopen a finished output to extend it
  }
  if (resume && fs::exists(partial_path_)) {
    try {
      file_ = std::make_unique<H5File>(
          OpenFeatureFile(partial_path_, format, H5File::Mode::kReadWrite));
      return;
    } catch (const FormatError& e) {
      VLOC_LOG(Warning) << "cannot resume from " << partial_path_.string() << " (" << e.what()
                        << "); starting afresh";
    }
  }
  file_ = std::make_unique<H5File>(OpenFeatureFile(partial_path_, format, H5File::Mode::kCreate));
}

void H5ArtifactWriter::Commit() {
  if (!file_) return;
  file_->Flush();
  file_.reset();
  std::error_code ec;
  fs::rename(partial_path_, final_path_, ec);
  if (ec)
    throw Error("cannot rename " + partial_path_.string() + " to " + final_path_.string() + ": " +
                ec.message());
}

}  // namespace vloc
