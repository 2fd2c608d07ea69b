#include "common/io/features_h5.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "common/io/provenance.h"
#include "common/util/atomic_file.h"
#include "common/util/error.h"
#include "common/util/logging.h"
#include "common/util/text.h"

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

LocalFeatures SelectFeatures(const LocalFeatures& f, const std::vector<int>& keep) {
  LocalFeatures out;
  const int n = static_cast<int>(keep.size());
  out.keypoints.resize(n, 2);
  out.descriptors.resize(f.descriptors.rows(), n);
  if (f.scores.size() > 0) out.scores.resize(n);
  if (f.scales.size() > 0) out.scales.resize(n);
  if (f.orientations.size() > 0) out.orientations.resize(n);
  for (int i = 0; i < n; ++i) {
    const int k = keep[i];
    out.keypoints.row(i) = f.keypoints.row(k);
    out.descriptors.col(i) = f.descriptors.col(k);
    if (f.scores.size() > 0) out.scores[i] = f.scores[k];
    if (f.scales.size() > 0) out.scales[i] = f.scales[k];
    if (f.orientations.size() > 0) out.orientations[i] = f.orientations[k];
  }
  out.image_width = f.image_width;
  out.image_height = f.image_height;
  return out;
}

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
  // hloc and vloc always write descriptors: a group without them is a damaged file, not an
  // image without features (that is N = 0 with a 128 x 0 dataset).
  if (!file.Exists(image + "/descriptors")) {
    throw FormatError(file.path(), "image '" + image + "' has keypoints but no 'descriptors'");
  }
  std::vector<float> descriptors = file.ReadFloat(image + "/descriptors", &dims);
  if (dims.size() != 2 || static_cast<Eigen::Index>(dims[1]) != n) {
    throw FormatError(file.path(),
                      "'" + image + "/descriptors' must be D x N with N = " + std::to_string(n));
  }
  f.descriptors =
      Eigen::Map<DescriptorMatrix>(descriptors.data(), static_cast<Eigen::Index>(dims[0]), n);
  if (!f.keypoints.allFinite() || !f.descriptors.allFinite()) {
    throw FormatError(file.path(), "image '" + image + "' has NaN or infinite " +
                                       (f.keypoints.allFinite() ? "descriptors" : "keypoints"));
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

void DescriptorVariation::Check(int num_keypoints, int dimension) const {
  const auto fail = [](const std::string& what) { throw Error("descriptor variation: " + what); };
  if (sizes.size() != num_keypoints) fail("one chunklet size per keypoint expected");
  if (offsets.size() != num_keypoints + 1 || offsets[0] != 0) fail("N + 1 offsets from 0 expected");
  for (int i = 0; i < num_keypoints; ++i) {
    if (sizes[i] < 1) fail("chunklet sizes must be >= 1");
    if (offsets[i + 1] < offsets[i] || offsets[i + 1] - offsets[i] > std::max(0, sizes[i] - 1))
      fail("offsets must grow by at most the chunklet size - 1");
  }
  if (basis.cols() != offsets[num_keypoints] || eigenvalues.size() != basis.cols())
    fail("basis and eigenvalues must have offsets[N] columns");
  if (basis.cols() > 0 && basis.rows() != dimension)
    fail("basis dimension differs from descriptors");
  if (!basis.allFinite() || !eigenvalues.allFinite() || (eigenvalues.array() <= 0).any())
    fail("eigenvalues must be finite and positive");
}

void WriteDescriptorVariation(H5File& file, const std::string& image,
                              const DescriptorVariation& v) {
  CheckName(image);
  const uint64_t n = static_cast<uint64_t>(v.size());
  const std::vector<int32_t> sizes(v.sizes.data(), v.sizes.data() + v.sizes.size());
  const std::vector<int32_t> offsets(v.offsets.data(), v.offsets.data() + v.offsets.size());
  file.WriteInt32(image + "/chunklet_sizes", {n}, sizes.data());
  file.WriteInt32(image + "/variation_offsets", {n + 1}, offsets.data());
  file.WriteFloat(image + "/variation_basis",
                  {static_cast<uint64_t>(v.basis.rows()), static_cast<uint64_t>(v.basis.cols())},
                  v.basis.data());
  WriteVector(file, image + "/variation_eigenvalues", v.eigenvalues);
}

bool HasDescriptorVariation(const H5File& file, const std::string& image) {
  return file.Exists(image + "/chunklet_sizes");
}

DescriptorVariation ReadDescriptorVariation(const H5File& file, const std::string& image) {
  if (!HasDescriptorVariation(file, image)) {
    throw FormatError(
        file.path(),
        "image '" + image +
            "' has no descriptor variation (chunklet_sizes): "
            "extract it with --feature chunklet-sift (without --no-chunklet-variation)");
  }
  const LocalFeatures f = ReadLocalFeatures(file, image);
  DescriptorVariation v;
  std::vector<uint64_t> dims;
  const std::vector<int32_t> sizes = file.ReadInt32(image + "/chunklet_sizes", &dims);
  const std::vector<int32_t> offsets = file.ReadInt32(image + "/variation_offsets", &dims);
  v.sizes =
      Eigen::Map<const Eigen::VectorXi>(sizes.data(), static_cast<Eigen::Index>(sizes.size()));
  v.offsets =
      Eigen::Map<const Eigen::VectorXi>(offsets.data(), static_cast<Eigen::Index>(offsets.size()));
  std::vector<float> basis = file.ReadFloat(image + "/variation_basis", &dims);
  if (dims.size() != 2)
    throw FormatError(file.path(), "'" + image + "/variation_basis' must be D x R");
  v.basis = Eigen::Map<DescriptorMatrix>(basis.data(), static_cast<Eigen::Index>(dims[0]),
                                         static_cast<Eigen::Index>(dims[1]));
  v.eigenvalues = ReadVector(file, image + "/variation_eigenvalues", static_cast<size_t>(-1));
  try {
    v.Check(f.size(), static_cast<int>(f.descriptors.rows()));
  } catch (const Error& e) {
    throw FormatError(file.path(), "image '" + image + "': " + e.what());
  }
  return v;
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
  Eigen::VectorXf descriptor =
      ReadVector(file, image + "/global_descriptor", static_cast<size_t>(-1));
  if (!descriptor.allFinite()) {
    throw FormatError(file.path(),
                      "global descriptor of '" + image + "' has NaN or infinite values");
  }
  return descriptor;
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

const char* ItemLeafDataset(const FormatId& format) {
  const std::string name = format.name;
  if (name == kLocalFeaturesFormat.name) return "keypoints";
  if (name == kGlobalFeaturesFormat.name) return "global_descriptor";
  if (name == kMatchesFormat.name) return "matches0";
  if (name == kBowFeaturesFormat.name) return "signatures";
  if (name == kGlobalModelFormat.name) return "xyz";  // one item per tile (global_model.h)
  throw Error(std::string("vloc.") + format.name + " is not an itemized HDF5 artifact");
}

const FormatId& DetectArtifactFormat(const H5File& file) {
  if (file.HasRootAttribute("vloc_format")) {
    const std::string name = file.GetRootStringAttribute("vloc_format");
    for (const FormatId* f : {&kLocalFeaturesFormat, &kGlobalFeaturesFormat, &kMatchesFormat,
                              &kBowFeaturesFormat, &kGlobalModelFormat}) {
      if (name == std::string("vloc.") + f->name) {
        file.CheckFormatStamp(*f);
        return *f;
      }
    }
  }
  throw FormatError(file.path(), "not a vloc features, global features or matches file");
}

int64_t MergeArtifactFiles(const std::vector<fs::path>& inputs, const fs::path& output,
                           DuplicateItems duplicates,
                           const std::map<std::string, int64_t>& attributes) {
  if (inputs.empty()) throw Error("nothing to merge into " + output.string());
  // Never every input open at once: an open HDF5 file costs about half a megabyte of caches,
  // and a long extraction's partial holds a chunk per few seconds of work (hundreds of inputs).
  const FormatId* format = nullptr;
  std::optional<int64_t> words;  // BoW features carry their vocabulary size; inputs must agree
  std::map<std::string, size_t> owner;  // item -> input
  for (size_t k = 0; k < inputs.size(); ++k) {
    const H5File file(inputs[k], H5File::Mode::kRead);
    const FormatId& other = DetectArtifactFormat(file);
    if (!format) {
      format = &other;
      if (file.HasRootAttribute(kBowWordsAttribute))
        words = file.GetRootIntAttribute(kBowWordsAttribute);
    } else if (std::string(other.name) != format->name) {
      throw FormatError(inputs[k].string(), std::string("is vloc.") + other.name + ", " +
                                                inputs[0].string() + " is vloc." + format->name);
    } else if (words && (!file.HasRootAttribute(kBowWordsAttribute) ||
                         file.GetRootIntAttribute(kBowWordsAttribute) != *words)) {
      throw FormatError(inputs[k].string(),
                        "made with another BoW vocabulary than " + inputs[0].string());
    }
    for (const std::string& item : file.GroupsWithDataset(ItemLeafDataset(*format))) {
      auto [it, inserted] = owner.emplace(item, k);
      if (inserted) continue;
      if (duplicates == DuplicateItems::kDisjoint) {
        throw FormatError(inputs[k].string(),
                          "item '" + item + "' is also in " + inputs[it->second].string() +
                              " (shards overlap: were they made with the same N?)");
      }
      it->second = k;
    }
  }
  // HDF5 1.10's H5Ocopy crashes when the disk fills up under it: make sure it cannot. The output
  // needs about the inputs' size; check before starting and while copying.
  uintmax_t need = 0;
  for (const fs::path& s : inputs) need += fs::file_size(s);
  const fs::path dir = output.parent_path().empty() ? fs::path(".") : output.parent_path();
  auto check_space = [&](uintmax_t want) {
    std::error_code ec;
    const fs::space_info space = fs::space(dir, ec);
    if (!ec && space.available < want) {
      throw Error(output.string() + ": No space left on device for merging (about " +
                  std::to_string(need >> 20) + " MB needed, " +
                  std::to_string(space.available >> 20) +
                  " MB free); the inputs are kept: free space and rerun");
    }
  };
  constexpr uintmax_t kReserve = 4u << 20;
  check_space(need + need / 16 + kReserve);
  AtomicFile file(output);
  {
    H5File out(file.temp_path(), H5File::Mode::kCreate);
    out.StampFormat(*format);
    if (words) out.SetRootAttribute(kBowWordsAttribute, *words);
    for (const auto& [name, value] : attributes) out.SetRootAttribute(name, value);
    // Items in sorted order whatever input holds them, so the bytes do not depend on how the
    // items were split; the inputs are opened as needed, a few at a time (chunks and shards
    // hold sorted runs of items, so each is opened once).
    constexpr size_t kOpenInputs = 4;
    std::vector<std::pair<size_t, std::unique_ptr<H5File>>> open;  // most recent last
    const auto input = [&](size_t k) -> H5File& {
      for (size_t i = 0; i < open.size(); ++i) {
        if (open[i].first != k) continue;
        std::rotate(open.begin() + i, open.begin() + i + 1, open.end());
        return *open.back().second;
      }
      if (open.size() == kOpenInputs) open.erase(open.begin());
      open.emplace_back(k, std::make_unique<H5File>(inputs[k], H5File::Mode::kRead));
      return *open.back().second;
    };
    for (const auto& [item, k] : owner) {
      check_space(kReserve);
      out.CopyFrom(input(k), item);
    }
    out.Flush();
  }
  file.Commit();
  return static_cast<int64_t>(owner.size());
}

namespace {

double SteadySeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

bool IsSealedChunkName(const std::string& name) {
  return name.size() == std::string("chunk-000000.h5").size() && StartsWith(name, "chunk-") &&
         name.compare(name.size() - 3, 3, ".h5") == 0;
}

// N of a sealed chunk's name "chunk-NNNNNN.h5".
int ChunkIndex(const fs::path& chunk) { return std::stoi(chunk.filename().string().substr(6, 6)); }

}  // namespace

H5ArtifactWriter::H5ArtifactWriter(const fs::path& final_path, const FormatId& format, bool resume)
    : final_path_(final_path), partial_path_(PartialPath(final_path)), format_(&format) {
  ItemLeafDataset(format);  // itemized formats only
  std::error_code ec;
  if (!final_path.parent_path().empty()) fs::create_directories(final_path.parent_path(), ec);
  if (!resume) fs::remove_all(partial_path_, ec);
  // A partial of older vloc versions is one HDF5 file: keep it as the first chunk if readable.
  if (fs::is_regular_file(partial_path_, ec)) {
    const fs::path old = partial_path_.string() + ".old";
    fs::rename(partial_path_, old);
    fs::create_directories(partial_path_);
    fs::rename(old, ChunkPath(0));
  }
  fs::create_directories(partial_path_, ec);
  if (ec) throw Error(partial_path_.string() + ": cannot create folder: " + ec.message());
  if (resume && fs::exists(final_path_)) {
    // Extend a finished output: it becomes a chunk (numbered before every other).
    fs::rename(final_path_, partial_path_ / "chunk-extend.h5.tmp");
    std::vector<fs::path> existing;
    for (const auto& entry : fs::directory_iterator(partial_path_)) {
      if (IsSealedChunkName(entry.path().filename().string())) existing.push_back(entry.path());
    }
    std::sort(existing.rbegin(), existing.rend());  // renumber upwards, highest first
    for (const fs::path& p : existing) {
      fs::rename(p, ChunkPath(ChunkIndex(p) + 1));
    }
    fs::rename(partial_path_ / "chunk-extend.h5.tmp", ChunkPath(0));
    fs::remove(ProvenancePath(final_path_), ec);
  }
  std::vector<fs::path> chunks;
  for (const auto& entry : fs::directory_iterator(partial_path_)) {
    const std::string name = entry.path().filename().string();
    if (resume && IsSealedChunkName(name)) {
      chunks.push_back(entry.path());
    } else {
      fs::remove_all(entry.path(), ec);  // a chunk that was open when the stage was killed
    }
  }
  std::sort(chunks.begin(), chunks.end());
  for (const fs::path& chunk : chunks) {
    try {
      const H5File h5 = OpenFeatureFile(chunk, format, H5File::Mode::kRead);
      for (const std::string& item : h5.GroupsWithDataset(ItemLeafDataset(format))) {
        done_.insert(item);
      }
      sealed_.push_back(chunk);
    } catch (const FormatError& e) {
      VLOC_LOG(Warning) << "dropping unreadable chunk " << chunk.string() << " (" << e.what()
                        << ")";
      fs::remove(chunk, ec);
    }
  }
}

H5ArtifactWriter::~H5ArtifactWriter() {
  // Not committed: the open chunk is discarded, sealed chunks stay for the rerun.
  open_.reset();
  std::error_code ec;
  if (!open_temp_.empty()) fs::remove(open_temp_, ec);
}

fs::path H5ArtifactWriter::ChunkPath(int index) const {
  char name[32];
  std::snprintf(name, sizeof(name), "chunk-%06d.h5", index);
  return partial_path_ / name;
}

int H5ArtifactWriter::NextChunkIndex() const {
  return sealed_.empty() ? 0 : ChunkIndex(sealed_.back()) + 1;
}

bool H5ArtifactWriter::Done(const std::string& item) const { return done_.count(item) > 0; }

void H5ArtifactWriter::RequireRootAttribute(const std::string& name, int64_t value) {
  for (const fs::path& chunk : sealed_) {
    const H5File h5(chunk, H5File::Mode::kRead);
    if (!h5.HasRootAttribute(name) || h5.GetRootIntAttribute(name) != value) {
      throw Error(partial_path_.string() + " was made with another " + name + " (" +
                  (h5.HasRootAttribute(name) ? std::to_string(h5.GetRootIntAttribute(name))
                                             : std::string("none")) +
                  ", now " + std::to_string(value) + "); remove it or pass --overwrite");
    }
  }
  attributes_[name] = value;
  if (open_) open_->SetRootAttribute(name, value);
}

H5File& H5ArtifactWriter::file() {
  if (!open_) {
    open_temp_ = partial_path_ / (".chunk-" + std::to_string(NextChunkIndex()) + ".h5.tmp");
    open_ = std::make_unique<H5File>(OpenFeatureFile(open_temp_, *format_, H5File::Mode::kCreate));
    for (const auto& [name, value] : attributes_) open_->SetRootAttribute(name, value);
    open_since_ = SteadySeconds();
  }
  return *open_;
}

void H5ArtifactWriter::Checkpoint() {
  if (!open_) return;
  open_->Flush();
  const std::vector<std::string> items = open_->GroupsWithDataset(ItemLeafDataset(*format_));
  open_.reset();  // closes the file
  const fs::path chunk = ChunkPath(NextChunkIndex());
  std::error_code ec;
  fs::rename(open_temp_, chunk, ec);
  if (ec) throw Error("cannot rename " + open_temp_.string() + " to " + chunk.string());
  open_temp_.clear();
  sealed_.push_back(chunk);
  done_.insert(items.begin(), items.end());
}

void H5ArtifactWriter::CheckpointAfter(double seconds) {
  if (open_ && SteadySeconds() - open_since_ > seconds) Checkpoint();
}

void H5ArtifactWriter::Commit() {
  Checkpoint();
  if (sealed_.empty()) {  // no items: an empty, stamped file
    file();
    Checkpoint();
  }
  MergeArtifactFiles(sealed_, final_path_, DuplicateItems::kLastWins, attributes_);
  std::error_code ec;
  fs::remove_all(partial_path_, ec);
}

}  // namespace vloc
