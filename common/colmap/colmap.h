#pragma once
// COLMAP 3.8 as vloc's SfM engine (thesis Sec. 3.4.2: SfM on the fly), used through its
// `colmap` command (Debian ships no library):
//
//  - ColmapDatabase writes a workspace's database.db (SQLite, COLMAP 3.8's schema from
//    src/base/database.cc) from our own artifacts: cameras, images (with pose priors),
//    keypoints (COLMAP convention: top-left pixel centre at (0.5, 0.5)), matches and
//    two-view geometries. Our features and verified matches are imported, not recomputed.
//  - ColmapModel reads and writes the text model format (cameras.txt, images.txt,
//    points3D.txt; doc/format.rst); binary models are converted with `colmap
//    model_converter` first (ReadColmapModelAnyFormat).
//  - RunColmap runs one subcommand, logging to a file, and reports a missing binary or a
//    non-zero exit with the command and the last lines of its log.

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/camera/camera.h"
#include "common/geometry/pose.h"
#include "common/io/features_h5.h"

namespace vloc {

// two_view_geometries.config values (COLMAP's TwoViewGeometry::ConfigurationType).
enum class TwoViewConfig : int { kCalibrated = 2, kUncalibrated = 3, kPlanar = 4 };

// COLMAP's pair id: smaller image id first.
int64_t ColmapPairId(int image_id1, int image_id2);

class ColmapDatabase {
 public:
  // Creates the file (it must not exist) with COLMAP's tables.
  explicit ColmapDatabase(const std::filesystem::path& path);
  ~ColmapDatabase();
  ColmapDatabase(const ColmapDatabase&) = delete;
  ColmapDatabase& operator=(const ColmapDatabase&) = delete;

  int AddCamera(const Camera& camera, bool prior_focal_length = true);
  // `prior` (cam_from_world) fills prior_q*/prior_t*; otherwise they are NULL.
  int AddImage(const std::string& name, int camera_id,
               const std::optional<Rigid3d>& prior = std::nullopt);
  // Keypoints in hloc's convention (features_h5.h); written shifted to COLMAP's, with scale
  // and orientation columns when given.
  void AddKeypoints(int image_id, const LocalFeatures& features);
  // matches0 of image 1 -> image 2 (-1 = none), written as (idx1, idx2) rows ordered by the
  // pair's id convention; also as the pair's verified two-view geometry when `verified`.
  void AddMatches(int image_id1, int image_id2, const std::vector<int32_t>& matches0, bool verified,
                  TwoViewConfig config = TwoViewConfig::kUncalibrated);
  void Begin();
  void Commit();

 private:
  void Exec(const std::string& sql);
  struct Impl;
  Impl* db_;
  std::string path_;
};

struct ColmapImage {
  int image_id = 0;
  int camera_id = 0;
  std::string name;
  Rigid3d cam_from_world;
  std::vector<Eigen::Vector2d> points2d;  // COLMAP pixel convention
  std::vector<int64_t> point3d_ids;       // -1 = not triangulated
};

struct ColmapPoint {
  Eigen::Vector3d xyz;
  double error = 0;  // mean reprojection error, px
  int track_length = 0;
};

struct ColmapModel {
  std::map<int, Camera> cameras;
  std::map<int, ColmapImage> images;
  std::map<int64_t, ColmapPoint> points;

  const ColmapImage* FindImage(const std::string& name) const;
  // Mean reprojection error (px) of an image's triangulated observations, and their count.
  double MeanReprojectionError(const ColmapImage& image, int* observations = nullptr) const;
};

ColmapModel ReadColmapModelText(const std::filesystem::path& dir);
void WriteColmapModelText(const std::filesystem::path& dir, const ColmapModel& model);

struct ColmapRun {
  std::filesystem::path executable = "colmap";
  std::filesystem::path log;  // appended to
};

// Checks that the executable runs (`colmap help`); throws Error with what to do otherwise.
void CheckColmap(const std::filesystem::path& executable);
// Runs `colmap <subcommand> <args...>`. Returns its exit status (0 = success); sets `message`
// to "colmap <subcommand> exited N: <last log line>" otherwise. Throws Error if the binary
// cannot be started.
int RunColmap(const ColmapRun& run, const std::string& subcommand,
              const std::vector<std::string>& args, std::string* message);

// A model folder as COLMAP wrote it (binary or text): converted to text if needed, then read.
ColmapModel ReadColmapModelAnyFormat(const ColmapRun& run, const std::filesystem::path& dir);

}  // namespace vloc
