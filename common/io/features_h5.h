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
//   global features  /<image>/global_descriptor float32 D
//   matches          /<pair>/matches0           int32 N0      index into image 1, -1 = none
//                    /<pair>/matching_scores0   float32 N0
//   with <pair> = "<name0>/<name1>" where '/' inside each name is replaced by '-' (hloc's
//   names_to_pair).
//
// <image> is the kapture record path (it may contain '/', giving nested groups). vloc stamps
// the root with vloc_format/vloc_format_version (format.h); unstamped files from hloc are read.

#include <filesystem>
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

void WriteGlobalDescriptor(H5File& file, const std::string& image,
                           const Eigen::VectorXf& descriptor);
Eigen::VectorXf ReadGlobalDescriptor(const H5File& file, const std::string& image);
bool HasGlobalDescriptor(const H5File& file, const std::string& image);
std::vector<std::string> ListGlobalDescriptorImages(const H5File& file);

void WriteMatches(H5File& file, const std::string& name0, const std::string& name1,
                  const Matches& matches);
Matches ReadMatches(const H5File& file, const std::string& name0, const std::string& name1);
bool HasMatches(const H5File& file, const std::string& name0, const std::string& name1);

// An HDF5 artifact being written by a stage: the data goes to "<final>.partial" and appears
// under the final name only on Commit(). With `resume`, an existing partial file (or a
// finished output) is reopened so the stage can skip the items already present; a partial
// file that cannot be opened (killed mid-write) is started afresh with a warning.
class H5ArtifactWriter {
 public:
  H5ArtifactWriter(const std::filesystem::path& final_path, const FormatId& format, bool resume);
  H5File& file() { return *file_; }
  const std::filesystem::path& final_path() const { return final_path_; }
  // Flushes, closes and renames over the final name.
  void Commit();

 private:
  std::filesystem::path final_path_;
  std::filesystem::path partial_path_;
  std::unique_ptr<H5File> file_;
};

}  // namespace vloc
