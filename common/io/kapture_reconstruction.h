#pragma once
// kapture's reconstruction/ folder (kapture_format.adoc 1.1, "reconstruction"): the features
// that kapture-localization computes (R2D2, D2-Net, AP-GeM, ...) and reads, as vloc reads and
// writes them, so that vloc and kapture-localization feed each other without a converter.
//
//   reconstruction/keypoints/<type>/keypoints.txt          "name, dtype, dsize"
//   reconstruction/keypoints/<type>/<image>.kpt             N x dsize, row-major: x, y[, ...]
//   reconstruction/descriptors/<type>/descriptors.txt      "name, dtype, dsize, keypoints_type,
//                                                           metric_type"
//   reconstruction/descriptors/<type>/<image>.desc          N x dsize
//   reconstruction/global_features/<type>/global_features.txt  "name, dtype, dsize, metric_type"
//   reconstruction/global_features/<type>/<image>.gfeat     dsize
//   reconstruction/matches/<keypoints type>/<image1>.overlapping/<image2>.matches
//                                                           M x 3 float64: index in image 1,
//                                                           index in image 2, score; image1 <
//                                                           image2 (lexicographic)
//
// Binary files are raw little-endian arrays of `dtype` (numpy's tofile / fromfile; vloc reads
// float32, float64, uint8 and writes float32). <image> is the record path, so the tree follows
// sensors/records_data/. Keypoint coordinates: [0, 0] is the centre of the upper left pixel,
// the convention of hloc and of vloc's features (features_h5.h); vloc writes dsize 4 (x, y,
// scale, orientation) when it has scales and orientations, else 2, and reads columns 3 and 4 as
// scale and orientation when dsize >= 4.

#include <filesystem>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "common/io/features_h5.h"

namespace vloc {

// One feature type's description file.
struct KaptureFeatureType {
  std::string name;  // informative
  std::string dtype = "float32";
  int dsize = 0;
  std::string keypoints_type;      // descriptors only
  std::string metric_type = "L2";  // descriptors and global features
};

enum class KaptureFeatureKind { kKeypoints, kDescriptors, kGlobalFeatures };

// <kapture>/reconstruction/<keypoints|descriptors|global_features>/<type>.
std::filesystem::path KaptureFeatureDir(const std::filesystem::path& kapture,
                                        KaptureFeatureKind kind, const std::string& type);

// The description file of a type folder; throws FormatError naming the file when malformed.
KaptureFeatureType ReadKaptureFeatureType(const std::filesystem::path& type_dir,
                                          KaptureFeatureKind kind);
void WriteKaptureFeatureType(const std::filesystem::path& type_dir, KaptureFeatureKind kind,
                             const KaptureFeatureType& type);

// Local features of one image: keypoints from keypoints/<keypoints_type>, descriptors (if
// `descriptors_type` is not empty) from descriptors/<descriptors_type>. Throws FormatError for a
// file whose size is no whole number of rows, a non-finite value (in every reader here), or
// keypoints and descriptors of unequal count.
LocalFeatures ReadKaptureLocalFeatures(const std::filesystem::path& kapture,
                                       const std::string& keypoints_type,
                                       const std::string& descriptors_type,
                                       const std::string& image);
// Writes the .kpt and .desc files of one image (atomically); the type files must be written
// with WriteKaptureLocalTypes once.
void WriteKaptureLocalFeatures(const std::filesystem::path& kapture,
                               const std::string& keypoints_type,
                               const std::string& descriptors_type, const std::string& image,
                               const LocalFeatures& features);
void WriteKaptureLocalTypes(const std::filesystem::path& kapture, const std::string& keypoints_type,
                            const std::string& descriptors_type, const LocalFeatures& example);

Eigen::VectorXf ReadKaptureGlobalFeature(const std::filesystem::path& kapture,
                                         const std::string& type, const std::string& image);
void WriteKaptureGlobalFeature(const std::filesystem::path& kapture, const std::string& type,
                               const std::string& image, const Eigen::VectorXf& descriptor);

// Number of keypoints of an image in keypoints/<type> (from the .kpt file's size).
int CountKaptureKeypoints(const std::filesystem::path& kapture, const std::string& keypoints_type,
                          const std::string& image);

// The matches of image 0 into image 1 (vloc's matches0 / matching_scores0, features_h5.h),
// written in kapture's order (the lexicographically first image's indices first).
void WriteKaptureMatches(const std::filesystem::path& kapture, const std::string& keypoints_type,
                         const std::string& image0, const std::string& image1,
                         const Matches& matches);
// The kapture matches of the pair as matches0 of image 0 (`keypoints0` entries, -1 where
// unmatched), or nullopt if the pair has no file. Throws FormatError for a torn file or an
// index out of range.
std::optional<Matches> ReadKaptureMatches(const std::filesystem::path& kapture,
                                          const std::string& keypoints_type,
                                          const std::string& image0, const std::string& image1,
                                          int keypoints0);

}  // namespace vloc
