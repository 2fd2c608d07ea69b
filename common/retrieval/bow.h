#pragma once
// Bag of visual words with Hamming embedding and an inverted file: the Disloc family of
// thesis Sec. 3.3.1 (Arandjelovic & Zisserman, "DisLocation", ACCV 2014 [27]; Hamming
// embedding: Jegou, Douze & Schmid, ECCV 2008 [82]; burstiness: Jegou et al., CVPR 2009).
//
// Each local RootSIFT descriptor x is quantized to its nearest visual word w (flat k-means
// vocabulary) and gets a 64-bit signature b_k = [ (P x)_k > tau_{w,k} ], P a random orthogonal
// 64 x 128 projection and tau_{w,k} the median of (P x)_k over the training descriptors of word
// w. A query feature f and a database feature g match when they share the word and their
// signatures differ in at most `hamming_threshold` bits h; the similarity of query q and
// database image d is
//
//   s(q, d) = sum over matches (f, g) of  idf_w^2 * exp(-h^2 / sigma_f^2) / sqrt(m_{f,d})
//             / (|q| |d|),
//
// with idf_w = log(N / N_w) over the database, m_{f,d} the number of matches of f in d
// (intra-image burstiness), |x| the idf-weighted L2 norm of x's word histogram. sigma_f is
// Disloc's density adaptation, in our formulation: sigma_f = clamp(delta_f, sigma_min,
// sigma_max) where delta_f is the Hamming distance from f to its k-th nearest database feature
// of the same word. A descriptor in a dense part of descriptor space (a repeated structure,
// seen in many places) has a small delta_f, so only its near-exact matches count; a distinctive
// descriptor keeps the full bandwidth. (Disloc estimates the local density of every database
// descriptor offline and weights by it; here the density is measured at query time, around the
// query descriptor, from the same postings — no training step, the same idea: less weight
// where the Hamming space is crowded. The exact weighting function differs from the paper's.)
//
// Artifacts (docs/FORMATS.md):
//   vloc.bow_model 1     /vocabulary float32 K x 128, /he/projection float32 64 x 128,
//                        /he/thresholds float32 K x 64, root attribute vloc_config (SIFT
//                        options the vocabulary was trained with).
//   vloc.bow_features 1  /<image>/words uint32 N, /<image>/signatures uint64 N (one entry per
//                        local feature, in the order of the image's SIFT keypoints); root
//                        attribute vloc_bow_words = the model's vocabulary size.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/features/sift.h"
#include "common/io/format.h"
#include "common/io/h5_file.h"
#include "common/retrieval/kmeans.h"
#include "common/retrieval/search.h"

namespace vloc {

inline constexpr FormatId kBowModelFormat{"bow_model", 1};
inline constexpr int kSignatureBits = 64;

struct BowFeatures {
  std::vector<uint32_t> words;
  std::vector<uint64_t> signatures;
};

struct BowModel {
  SiftOptions sift;        // the local features the vocabulary was trained on
  RowMatrixXf vocabulary;  // K x 128
  RowMatrixXf projection;  // 64 x 128, orthonormal rows
  RowMatrixXf thresholds;  // K x 64

  int words() const { return static_cast<int>(vocabulary.rows()); }
  // Quantizes and embeds `descriptors` (128 x N, one column per keypoint).
  BowFeatures Describe(const DescriptorMatrix& descriptors) const;
};

struct BowTrainOptions {
  int words = 4096;
  int iterations = 15;
  uint64_t seed = 1;
  int threads = 1;
};

// `descriptors`: 128 x N training RootSIFT descriptors (N >= words).
BowModel TrainBow(const Eigen::MatrixXf& descriptors, const BowTrainOptions& options);

void WriteBowModel(const std::filesystem::path& path, const BowModel& model);
BowModel ReadBowModel(const std::filesystem::path& path);

void WriteBowFeatures(H5File& file, const std::string& image, const BowFeatures& features);
BowFeatures ReadBowFeatures(const H5File& file, const std::string& image);
bool HasBowFeatures(const H5File& file, const std::string& image);
std::vector<std::string> ListBowFeatureImages(const H5File& file);

struct InvertedFileOptions {
  int hamming_threshold = 24;  // of 64 bits (Jegou et al.)
  double sigma_max = 16;       // Gaussian weighting bandwidth, bits
  double sigma_min = 6;
  int density_k = 10;  // 0 = no density adaptation (sigma = sigma_max)
  bool burstiness = true;
};

// The database side: one posting (image, signature) per database feature, grouped by word.
class InvertedFile {
 public:
  InvertedFile(int words, const std::vector<BowFeatures>& database,
               const InvertedFileOptions& options);
  // Top-k database images for one query by s(q, d) (ties by increasing index); `allowed(i)`
  // (optional) restricts the images. Images without any match are not returned.
  std::vector<Neighbour> Search(const BowFeatures& query, int k,
                                const std::function<bool(int)>& allowed = nullptr) const;
  int64_t postings() const { return static_cast<int64_t>(images_.size()); }
  // Bytes of the postings, offsets, idf and norms.
  int64_t MemoryBytes() const;

 private:
  InvertedFileOptions options_;
  int num_images_ = 0;
  std::vector<int64_t> offsets_;      // words + 1: postings of word w in [offsets_[w], [w + 1])
  std::vector<uint32_t> images_;      // posting -> database image
  std::vector<uint64_t> signatures_;  // posting -> signature
  std::vector<float> idf_;
  std::vector<float> norms_;  // database image -> |d|
};

}  // namespace vloc
