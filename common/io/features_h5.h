#pragma once
// Feature, global-descriptor and match files in hloc's HDF5 layout, so features computed by
// hloc (SuperPoint, DISK, NetVLAD, ...) can be read, and ours exported:
//
//   local features   /<image>/keypoints        float32 N x 2   (x, y) pixels, hloc convention:
//                                                              top-left pixel centre = (0, 0)
//                    /<image>/descriptors      float32 D x N
//                    /<image>/scores           float32 N       detector response
//                    /<image>/image_size       float32 2       (width, height) of the image
//                    /<image>/scales           float32 N       SIFT-like only: scale, pixels
//                    /<image>/oris             float32 N       SIFT-like only: angle, radians
//   chunklet-sift    the local features above (keypoint = chunklet centre, descriptor = the
//   (extra, vloc)    chunklet's mean) plus its descriptor variation (DescriptorVariation):
//                    /<image>/chunklet_sizes        int32 N     features grouped, N_i
//                    /<image>/variation_offsets     int32 N+1   columns of keypoint i: [o_i, o_i+1)
//                    /<image>/variation_basis       float32 D x R  unit eigenvectors
//                    /<image>/variation_eigenvalues float32 R
//                    Readers that do not know them (hloc) see ordinary local features.
//   global features  /<image>/global_descriptor float32 D
//   matches          /<pair>/matches0           int32 N0      index into image 1, -1 = none
//                    /<pair>/matching_scores0   float32 N0
//   with <pair> = "<name0>/<name1>" where '/' inside each name is replaced by '-' (hloc's
//   names_to_pair).
//
// <image> is the kapture record path (it may contain '/', giving nested groups). vloc stamps
// the root with vloc_format/vloc_format_version (format.h); unstamped files from hloc are read.

#include <filesystem>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/io/h5_file.h"

namespace vloc {

using KeypointMatrix = Eigen::Matrix<float, Eigen::Dynamic, 2, Eigen::RowMajor>;
using DescriptorMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct LocalFeatures {
  KeypointMatrix keypoints;      // N x 2, hloc pixel convention (see above)
  DescriptorMatrix descriptors;  // D x N, one column per keypoint
  Eigen::VectorXf scores;        // N (may be empty)
  Eigen::VectorXf scales;        // N or empty
  Eigen::VectorXf orientations;  // N or empty ("oris" on disk)
  int image_width = 0;
  int image_height = 0;

  int size() const { return static_cast<int>(keypoints.rows()); }
  // Throws Error if the per-keypoint arrays disagree in length.
  void Check() const;
};

// The keypoints `keep` (indices, in that order) of `f`, with their descriptors and the optional
// per-keypoint arrays that `f` has.
LocalFeatures SelectFeatures(const LocalFeatures& f, const std::vector<int>& keep);

struct Matches {
  std::vector<int32_t> matches0;        // for each keypoint of image 0: index in image 1 or -1
  std::vector<float> matching_scores0;  // same length (may be empty)
  int NumMatches() const;
};

// hloc's names_to_pair(name0, name1, separator="/").
std::string MatchPairKey(const std::string& name0, const std::string& name1);

// Open (read / read-write) an artifact file, checking its stamp; or create one and stamp it.
H5File OpenFeatureFile(const std::filesystem::path& path, const FormatId& format,
                       H5File::Mode mode = H5File::Mode::kRead);

void WriteLocalFeatures(H5File& file, const std::string& image, const LocalFeatures& features);
LocalFeatures ReadLocalFeatures(const H5File& file, const std::string& image);
bool HasLocalFeatures(const H5File& file, const std::string& image);
std::vector<std::string> ListLocalFeatureImages(const H5File& file);

// The descriptor variation of chunklet features (thesis Sec. 2.3.3, Eq. 2.7): keypoint i
// stands for a chunklet of sizes[i] descriptors whose covariance is
//   Sigma_i = sum over columns k in [offsets[i], offsets[i+1]) of eigenvalues[k] b_k b_k^T,
// b_k = basis.col(k), its non-zero eigenpairs (rank <= sizes[i] - 1).
struct DescriptorVariation {
  Eigen::VectorXi sizes;        // N
  Eigen::VectorXi offsets;      // N + 1, offsets[0] = 0, non-decreasing, offsets[N] = R
  DescriptorMatrix basis;       // D x R
  Eigen::VectorXf eigenvalues;  // R, > 0

  int size() const { return static_cast<int>(sizes.size()); }
  // Throws Error unless the arrays agree with each other, N keypoints and dimension D.
  void Check(int num_keypoints, int dimension) const;
};
void WriteDescriptorVariation(H5File& file, const std::string& image,
                              const DescriptorVariation& variation);
bool HasDescriptorVariation(const H5File& file, const std::string& image);
// Validated against the image's local features (FormatError otherwise).
DescriptorVariation ReadDescriptorVariation(const H5File& file, const std::string& image);

void WriteGlobalDescriptor(H5File& file, const std::string& image,
                           const Eigen::VectorXf& descriptor);
Eigen::VectorXf ReadGlobalDescriptor(const H5File& file, const std::string& image);
bool HasGlobalDescriptor(const H5File& file, const std::string& image);
std::vector<std::string> ListGlobalDescriptorImages(const H5File& file);

void WriteMatches(H5File& file, const std::string& name0, const std::string& name1,
                  const Matches& matches);
Matches ReadMatches(const H5File& file, const std::string& name0, const std::string& name1);
bool HasMatches(const H5File& file, const std::string& name0, const std::string& name1);

// The dataset whose presence marks one item's group in an artifact of `format` ("keypoints",
// "global_descriptor", "matches0", "signatures"); throws for a format that is not itemized.
const char* ItemLeafDataset(const FormatId& format);

// The stamped format of a vloc HDF5 artifact (local, global, BoW features or matches).
const FormatId& DetectArtifactFormat(const H5File& file);

// Copies every item of `inputs` (artifacts of one format) into a new file `output`, stamped,
// in sorted item order, so the bytes depend only on the items, not on how they were split.
// Items in several inputs: an error naming both (kDisjoint: shards must not overlap), or the
// last input's copy is kept (kLastWins: chunks of a resumed run). BoW features must agree on
// their vocabulary size. `attributes` are set on the output's root. Returns the number of items.
enum class DuplicateItems { kDisjoint, kLastWins };
int64_t MergeArtifactFiles(const std::vector<std::filesystem::path>& inputs,
                           const std::filesystem::path& output, DuplicateItems duplicates,
                           const std::map<std::string, int64_t>& attributes = {});

// An HDF5 artifact being written by a stage, resumable and safe against kill -9
// (docs/RELIABILITY.md). Items go into chunk files "<final>.partial/chunk-NNNNNN.h5"; a chunk
// is sealed (closed, then renamed into place) by Checkpoint(), so a killed stage loses only the
// chunk it had open. With `resume`, sealed chunks (and a finished output, to extend it) are
// kept and Done() reports their items. Commit() merges the chunks into the final name
// (MergeArtifactFiles, sorted order): the bytes do not depend on where a run was interrupted.
class H5ArtifactWriter {
 public:
  H5ArtifactWriter(const std::filesystem::path& final_path, const FormatId& format, bool resume);
  ~H5ArtifactWriter();
  H5ArtifactWriter(const H5ArtifactWriter&) = delete;
  H5ArtifactWriter& operator=(const H5ArtifactWriter&) = delete;

  // The item is in a sealed chunk (an item is a group holding the format's leaf dataset).
  bool Done(const std::string& item) const;
  // The open chunk (opened on first use); write items here.
  H5File& file();
  // A root attribute every chunk and the final file carry; sealed chunks of a resumed run
  // must agree (Error naming the partial otherwise).
  void RequireRootAttribute(const std::string& name, int64_t value);
  // Seals the open chunk, if any; its items then survive a kill.
  void Checkpoint();
  // Seals the open chunk if it was opened more than `seconds` ago.
  void CheckpointAfter(double seconds);
  // Seals, merges every chunk into the final name, removes the partial folder.
  void Commit();
  const std::filesystem::path& final_path() const { return final_path_; }
  const std::filesystem::path& partial_path() const { return partial_path_; }

 private:
  std::filesystem::path ChunkPath(int index) const;
  int NextChunkIndex() const;  // after the last sealed chunk
  std::filesystem::path final_path_;
  std::filesystem::path partial_path_;  // a folder
  const FormatId* format_;
  std::vector<std::filesystem::path> sealed_;
  std::set<std::string> done_;
  std::map<std::string, int64_t> attributes_;
  std::unique_ptr<H5File> open_;
  std::filesystem::path open_temp_;
  double open_since_ = 0;
};

}  // namespace vloc
