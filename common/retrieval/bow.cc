#include "common/retrieval/bow.h"

#include <algorithm>
#include <cmath>

#include <Eigen/QR>
#include <nlohmann/json.hpp>

#include "common/io/features_h5.h"
#include "common/util/atomic_file.h"
#include "common/util/error.h"
#include "common/util/random.h"

namespace vloc {
namespace {

// Rows of a random orthogonal matrix (QR of a Gaussian matrix), seeded.
RowMatrixXf RandomOrthogonalRows(int rows, int dims, uint64_t seed) {
  Random rng(seed);
  Eigen::MatrixXf gaussian(dims, dims);
  for (int j = 0; j < dims; ++j)
    for (int i = 0; i < dims; ++i) gaussian(i, j) = static_cast<float>(rng.Normal());
  const Eigen::MatrixXf q = Eigen::HouseholderQR<Eigen::MatrixXf>(gaussian).householderQ();
  return q.transpose().topRows(rows);
}

float Median(std::vector<float> v) {
  if (v.empty()) return 0.0f;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
  float m = v[mid];
  if (v.size() % 2 == 0) {
    m = 0.5f * (m + *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid)));
  }
  return m;
}

BowFeatures Embed(const RowMatrixXf& vocabulary, const RowMatrixXf& projection,
                  const RowMatrixXf& thresholds, const Eigen::MatrixXf& descriptors) {
  BowFeatures out;
  if (descriptors.cols() == 0) return out;
  const Eigen::VectorXi labels = AssignNearest(vocabulary, descriptors);
  const Eigen::MatrixXf projected = projection * descriptors;  // 64 x N
  out.words.resize(descriptors.cols());
  out.signatures.resize(descriptors.cols());
  for (Eigen::Index i = 0; i < descriptors.cols(); ++i) {
    const int w = labels[i];
    uint64_t bits = 0;
    for (int k = 0; k < kSignatureBits; ++k)
      if (projected(k, i) > thresholds(w, k)) bits |= uint64_t{1} << k;
    out.words[i] = static_cast<uint32_t>(w);
    out.signatures[i] = bits;
  }
  return out;
}

// |x|: the L2 norm of x's idf-weighted word histogram. Throws Error for a word outside the
// vocabulary.
double IdfNorm(std::vector<uint32_t> words, const std::vector<float>& idf, const char* what) {
  std::sort(words.begin(), words.end());
  double sum = 0;
  for (size_t a = 0; a < words.size();) {
    if (words[a] >= idf.size()) {
      throw Error(std::string(what) + " has word " + std::to_string(words[a]) +
                  " outside the vocabulary of " + std::to_string(idf.size()) +
                  " (features made with another model?)");
    }
    size_t b = a;
    while (b < words.size() && words[b] == words[a]) ++b;
    const double c = static_cast<double>(b - a) * idf[words[a]];
    sum += c * c;
    a = b;
  }
  return std::sqrt(sum);
}

}  // namespace

BowFeatures BowModel::Describe(const DescriptorMatrix& descriptors) const {
  if (descriptors.cols() > 0 && descriptors.rows() != vocabulary.cols()) {
    throw Error("BoW: descriptors have " + std::to_string(descriptors.rows()) +
                " dimensions, the vocabulary " + std::to_string(vocabulary.cols()));
  }
  return Embed(vocabulary, projection, thresholds, descriptors);
}

BowModel TrainBow(const Eigen::MatrixXf& descriptors, const BowTrainOptions& options) {
  if (descriptors.rows() != 128) throw Error("BoW training needs 128-d descriptors");
  BowModel model;
  KMeansOptions kmeans;
  kmeans.clusters = options.words;
  kmeans.iterations = options.iterations;
  kmeans.seed = options.seed;
  kmeans.plusplus = false;  // k-means++ is O(N K) sequential passes: too slow for 10^4 words
  kmeans.threads = options.threads;
  model.vocabulary = KMeans(descriptors, kmeans);
  model.projection = RandomOrthogonalRows(kSignatureBits, 128, DeriveSeed(options.seed, 64));
  // Per-word medians of the projected training descriptors (Jegou et al. 2008, Sec. 3.1).
  const Eigen::VectorXi labels = AssignNearest(model.vocabulary, descriptors, options.threads);
  const Eigen::MatrixXf projected = model.projection * descriptors;
  std::vector<std::vector<int>> members(options.words);
  for (Eigen::Index i = 0; i < labels.size(); ++i)
    members[labels[i]].push_back(static_cast<int>(i));
  model.thresholds.resize(options.words, kSignatureBits);
  std::vector<float> global_median(kSignatureBits);
  for (int k = 0; k < kSignatureBits; ++k) {
    const Eigen::VectorXf row = projected.row(k).transpose();
    global_median[k] = Median(std::vector<float>(row.data(), row.data() + row.size()));
  }
  std::vector<float> values;
  for (int w = 0; w < options.words; ++w) {
    for (int k = 0; k < kSignatureBits; ++k) {
      if (members[w].empty()) {
        model.thresholds(w, k) = global_median[k];
        continue;
      }
      values.clear();
      for (int i : members[w]) values.push_back(projected(k, i));
      model.thresholds(w, k) = Median(values);
    }
  }
  return model;
}

void WriteBowModel(const std::filesystem::path& path, const BowModel& model) {
  AtomicFile file(path);
  {
    H5File h5(file.temp_path(), H5File::Mode::kCreate);
    h5.StampFormat(kBowModelFormat);
    const nlohmann::json config = {{"max_keypoints", model.sift.max_keypoints},
                                   {"max_image_side", model.sift.max_image_side},
                                   {"upright", model.sift.upright},
                                   {"root_sift", model.sift.root_sift},
                                   {"contrast_threshold", model.sift.contrast_threshold}};
    h5.SetRootAttribute("vloc_config", config.dump());
    const auto write = [&h5](const std::string& name, const RowMatrixXf& m) {
      h5.WriteFloat(name, {static_cast<uint64_t>(m.rows()), static_cast<uint64_t>(m.cols())},
                    m.data());
    };
    write("vocabulary", model.vocabulary);
    write("he/projection", model.projection);
    write("he/thresholds", model.thresholds);
  }
  file.Commit();
}

BowModel ReadBowModel(const std::filesystem::path& path) {
  const H5File h5(path, H5File::Mode::kRead);
  if (!h5.CheckFormatStamp(kBowModelFormat)) {
    throw FormatError(path.string(), "not a vloc BoW model (train one with vloc-train --type bow)");
  }
  BowModel model;
  try {
    const nlohmann::json config = nlohmann::json::parse(h5.GetRootStringAttribute("vloc_config"));
    model.sift.max_keypoints = config.at("max_keypoints").get<int>();
    model.sift.max_image_side = config.at("max_image_side").get<int>();
    model.sift.upright = config.at("upright").get<bool>();
    model.sift.root_sift = config.at("root_sift").get<bool>();
    model.sift.contrast_threshold = config.at("contrast_threshold").get<double>();
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(path.string(), std::string("invalid vloc_config (") + e.what() + ")");
  }
  const auto read = [&](const std::string& name, Eigen::Index rows, Eigen::Index cols) {
    std::vector<uint64_t> dims;
    std::vector<float> v = h5.ReadFloat(name, &dims);
    if (dims.size() != 2 || (rows >= 0 && static_cast<Eigen::Index>(dims[0]) != rows) ||
        static_cast<Eigen::Index>(dims[1]) != cols) {
      throw FormatError(path.string(), name + " has the wrong shape");
    }
    return RowMatrixXf(Eigen::Map<RowMatrixXf>(v.data(), static_cast<Eigen::Index>(dims[0]),
                                               static_cast<Eigen::Index>(dims[1])));
  };
  model.vocabulary = read("vocabulary", -1, 128);
  model.projection = read("he/projection", kSignatureBits, 128);
  model.thresholds = read("he/thresholds", model.vocabulary.rows(), kSignatureBits);
  return model;
}

void WriteBowFeatures(H5File& file, const std::string& image, const BowFeatures& features) {
  if (features.words.size() != features.signatures.size())
    throw Error("BoW features of " + image + ": words and signatures differ in length");
  const uint64_t n = features.words.size();
  std::vector<int32_t> words(features.words.begin(), features.words.end());
  if (file.Exists(image)) file.Delete(image);
  file.WriteInt32(image + "/words", {n}, words.data());
  file.WriteUInt64(image + "/signatures", {n}, features.signatures.data());
}

BowFeatures ReadBowFeatures(const H5File& file, const std::string& image) {
  if (!file.Exists(image + "/words"))
    throw FormatError(file.path(), "no BoW features for '" + image + "'");
  std::vector<uint64_t> dims;
  const std::vector<int32_t> words = file.ReadInt32(image + "/words", &dims);
  BowFeatures out;
  out.signatures = file.ReadUInt64(image + "/signatures", &dims);
  if (out.signatures.size() != words.size())
    throw FormatError(file.path(), "'" + image + "': words and signatures differ in length");
  out.words.reserve(words.size());
  for (int32_t w : words) {
    if (w < 0) throw FormatError(file.path(), "'" + image + "': negative word id");
    out.words.push_back(static_cast<uint32_t>(w));
  }
  return out;
}

bool HasBowFeatures(const H5File& file, const std::string& image) {
  return file.Exists(image + "/words") && file.Exists(image + "/signatures");
}

std::vector<std::string> ListBowFeatureImages(const H5File& file) {
  return file.GroupsWithDataset("signatures");
}

InvertedFile::InvertedFile(int words, const std::vector<BowFeatures>& database,
                           const InvertedFileOptions& options)
    : options_(options), num_images_(static_cast<int>(database.size())) {
  offsets_.assign(static_cast<size_t>(words) + 1, 0);
  std::vector<int> document_frequency(words, 0);
  for (size_t i = 0; i < database.size(); ++i) {
    std::vector<uint32_t> seen;
    for (uint32_t w : database[i].words) {
      if (w >= static_cast<uint32_t>(words)) {
        throw Error("BoW database image " + std::to_string(i) + " has word " + std::to_string(w) +
                    " outside the vocabulary of " + std::to_string(words) +
                    " (features made with another model?)");
      }
      ++offsets_[w + 1];
      seen.push_back(w);
    }
    std::sort(seen.begin(), seen.end());
    seen.erase(std::unique(seen.begin(), seen.end()), seen.end());
    for (uint32_t w : seen) ++document_frequency[w];
  }
  for (int w = 0; w < words; ++w) offsets_[w + 1] += offsets_[w];
  images_.resize(offsets_[words]);
  signatures_.resize(offsets_[words]);
  std::vector<int64_t> fill(offsets_.begin(), offsets_.end() - 1);
  for (size_t i = 0; i < database.size(); ++i) {  // postings of a word in image order
    for (size_t f = 0; f < database[i].words.size(); ++f) {
      const int64_t p = fill[database[i].words[f]]++;
      images_[p] = static_cast<uint32_t>(i);
      signatures_[p] = database[i].signatures[f];
    }
  }
  idf_.resize(words);
  for (int w = 0; w < words; ++w) {
    idf_[w] =
        document_frequency[w] > 0
            ? static_cast<float>(std::log(static_cast<double>(num_images_) / document_frequency[w]))
            : 0.0f;
  }
  norms_.resize(database.size());
  for (size_t i = 0; i < database.size(); ++i)
    norms_[i] = static_cast<float>(IdfNorm(database[i].words, idf_, "BoW database image"));
}

std::vector<Neighbour> InvertedFile::Search(const BowFeatures& query, int k,
                                            const std::function<bool(int)>& allowed) const {
  std::vector<char> mask;
  if (allowed) {
    mask.resize(num_images_);
    for (int i = 0; i < num_images_; ++i) mask[i] = allowed(i) ? 1 : 0;
  }
  std::vector<double> scores(num_images_, 0.0);
  const double query_norm = IdfNorm(query.words, idf_, "BoW query");
  if (query_norm == 0) return {};

  std::vector<int> histogram(kSignatureBits + 1);
  std::vector<std::pair<uint32_t, int>> matches;  // (image, hamming distance)
  for (size_t f = 0; f < query.words.size(); ++f) {
    const uint32_t w = query.words[f];
    const double idf2 = static_cast<double>(idf_[w]) * idf_[w];
    if (idf2 == 0) continue;
    matches.clear();
    std::fill(histogram.begin(), histogram.end(), 0);
    for (int64_t p = offsets_[w]; p < offsets_[w + 1]; ++p) {
      const int h = __builtin_popcountll(signatures_[p] ^ query.signatures[f]);
      ++histogram[h];
      if (h <= options_.hamming_threshold && (mask.empty() || mask[images_[p]]))
        matches.emplace_back(images_[p], h);
    }
    if (matches.empty()) continue;
    double sigma = options_.sigma_max;
    if (options_.density_k > 0) {  // distance to the k-th nearest database feature
      int seen = 0, delta = kSignatureBits;
      for (int h = 0; h <= kSignatureBits; ++h) {
        seen += histogram[h];
        if (seen >= options_.density_k) {
          delta = h;
          break;
        }
      }
      sigma = std::clamp(static_cast<double>(delta), options_.sigma_min, options_.sigma_max);
    }
    const double inv_sigma2 = 1.0 / (sigma * sigma);
    for (size_t a = 0; a < matches.size();) {  // runs of one image (postings in image order)
      size_t b = a;
      double sum = 0;
      for (; b < matches.size() && matches[b].first == matches[a].first; ++b)
        sum += std::exp(-matches[b].second * matches[b].second * inv_sigma2);
      if (options_.burstiness) sum /= std::sqrt(static_cast<double>(b - a));
      scores[matches[a].first] += idf2 * sum;
      a = b;
    }
  }
  std::vector<Neighbour> out;
  for (int i = 0; i < num_images_; ++i) {
    if (scores[i] > 0 && norms_[i] > 0)
      out.push_back({i, static_cast<float>(scores[i] / (query_norm * norms_[i]))});
  }
  const size_t keep = std::min<size_t>(std::max(k, 0), out.size());
  std::partial_sort(out.begin(), out.begin() + static_cast<std::ptrdiff_t>(keep), out.end(),
                    BetterNeighbour);
  out.resize(keep);
  return out;
}

int64_t InvertedFile::MemoryBytes() const {
  return static_cast<int64_t>(images_.size() * sizeof(uint32_t) +
                              signatures_.size() * sizeof(uint64_t) +
                              offsets_.size() * sizeof(int64_t) + idf_.size() * sizeof(float) +
                              norms_.size() * sizeof(float));
}

}  // namespace vloc
