#pragma once
// The 3D-structure-based baseline (thesis Sec. 3.3.2, the HP / AS / CPV rows of Tab. 3.2): one
// model of the whole database, triangulated once with the known database poses, and each query
// localized by matching its descriptors directly to the model's points, then P3P-LO-RANSAC.
// It is what most users of COLMAP or hloc run instead of the thesis's SR-SfM (local 3D
// reconstruction on the fly around each query), so vloc builds it to compare the two.
//
// Building (vloc-triangulate):
//   GeotagPairs     the database pairs to match: each image with its k nearest others in the
//                   ground plane that look the same way, so matching is O(N k), not O(N^2);
//   PlanModelTiles  square tiles of the ground plane for databases too large for one COLMAP
//                   run: a tile reconstructs the images within a margin of its cell and keeps
//                   the points whose cameras' mean centre lies inside the cell, so that each
//                   point is kept once and merging is concatenation (a tile per Slurm array
//                   task; the margin must reach every camera that sees a point of the cell);
//   TriangulateTile matching and verification of the tile's pairs (vloc's features, as
//                   vloc-rerank matches), the images fixed at their known poses, `colmap
//                   point_triangulator`, and each point's descriptor: the mean of its track's
//                   descriptors (rescaled to their mean norm).
// The artifact (vloc.global_model, HDF5; docs/FORMATS.md) holds one group per tile: points,
// descriptors, tracks (visibility) and the tile's status, so a tile that fails is recorded and
// the others are used.
//
// Localizing (vloc-local-reconstruct --variant global):
//   ModelMatcher    query descriptors to point descriptors with FLANN and Lowe's ratio test,
//                   over every point ("3D-direct") or only over the points seen by the query's
//                   top-k retrieved database images ("3D-retrieval", the hloc practice); each
//                   point keeps its closest query keypoint. P3P-LO-RANSAC and the refinement
//                   are absolute_pose.h's, as for the indoor candidates and the p3p registrar.

#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "common/camera/camera.h"
#include "common/geometry/absolute_pose.h"
#include "common/geometry/pose.h"
#include "common/io/features_h5.h"
#include "common/io/h5_file.h"
#include "common/localize/local_sfm.h"
#include "common/matching/knn.h"
#include "common/util/names.h"

namespace vloc {

struct ModelPairOptions {
  int neighbours = 10;             // nearest other images per image
  double radius_m = 25;            // in the ground plane
  double max_view_angle_deg = 60;  // between the optical axes (180 = any)
};

// Pairs (i < j, sorted, unique) of images given their camera centres and optical axes (world
// frame): each image with its `neighbours` nearest others within radius_m whose axes differ by
// at most max_view_angle_deg.
std::vector<std::pair<int, int>> GeotagPairs(const std::vector<Eigen::Vector3d>& centres,
                                             const std::vector<Eigen::Vector3d>& axes,
                                             const ModelPairOptions& options);

struct ModelTileOptions {
  double size_m = 0;     // side of a square tile in the ground plane; 0 = one tile of everything
  double margin_m = 25;  // images this far outside the cell take part in its reconstruction
};

struct ModelTile {
  std::string name;          // "all", or "tile_<ix>_<iy>" (cell indices, may be negative)
  Eigen::Vector2d min, max;  // the cell it owns, [min, max) in x and y (unbounded for "all")
  std::vector<int> images;   // indices of the images it reconstructs, ascending
  int owned_images = 0;      // of which inside the cell
};

// The tiles that own at least one image, ordered by name.
std::vector<ModelTile> PlanModelTiles(const std::vector<Eigen::Vector3d>& centres,
                                      const ModelTileOptions& options);

// Points of the model (one tile's, or all tiles' concatenated).
struct ModelPoints {
  std::vector<std::string> images;       // the database images the tracks refer to
  std::vector<Eigen::Vector3d> xyz;      // world frame
  std::vector<float> error;              // mean reprojection error, px
  DescriptorMatrix descriptors;          // D x N: each point's mean track descriptor
  std::vector<int32_t> track_offsets;    // N + 1: point i's observations are [o_i, o_i+1)
  std::vector<int32_t> track_images;     // index into `images`
  std::vector<int32_t> track_keypoints;  // keypoint index in that image's local features

  int size() const { return static_cast<int>(xyz.size()); }
  // Throws FormatError(`where`) unless the arrays agree.
  void Check(const std::string& where) const;
  // Appends `other`'s points, its image indices remapped into this->images.
  void Append(const ModelPoints& other);
  // All parts' points in order (descriptors copied once); throws Error if the parts with points
  // disagree on the descriptor dimension. `copied(k)`, when given, is called once part k's
  // descriptors are copied, so that an owner can release them: the model is then held once,
  // not twice, while it is assembled.
  // With `rows`, the descriptors go there as N x D rows (the layout FLANN searches) and the
  // model's own descriptors stay empty (0 x 0): 3D-direct then never holds them twice.
  static ModelPoints Concatenate(const std::vector<const ModelPoints*>& parts,
                                 const std::function<void(size_t)>& copied = nullptr,
                                 DescriptorRows* rows = nullptr);
};

// One tile's outcome: "ok", or "colmap_error" / "no_pairs" with a message (no points).
struct ModelTileResult {
  std::string status = "ok";
  std::string message;
  ModelPoints points;
  int images = 0, pairs_matched = 0, pairs_verified = 0;
  double import_seconds = 0, matching_seconds = 0, triangulation_seconds = 0;
};

// The database as the builder reads it: per image its name, file, camera and known pose.
struct ModelDatabase {
  std::vector<std::string> names;
  std::vector<std::filesystem::path> files;
  std::vector<const Camera*> cameras;
  std::vector<Rigid3d> poses;        // cam_from_world
  const H5File* features = nullptr;  // local features of every image (vloc-extract)
};

struct ModelBuildOptions {
  LocalMatchOptions match;  // matcher, verification, min_pair_inliers, threads
  // colmap, colmap_threads, two_view_tracks, mapper_options, workspace_root, keep_workspace
  LocalSfmOptions sfm;
};

// Matches the pairs of `pairs` (indices into `database`) whose two images are in the tile,
// triangulates them with the images at their known poses and keeps the points whose cameras'
// mean centre (ground plane) lies inside the tile's cell. A COLMAP failure is the result's status,
// not an exception.
ModelTileResult TriangulateTile(const ModelTile& tile,
                                const std::vector<std::pair<int, int>>& pairs,
                                const ModelDatabase& database, const ModelBuildOptions& options);

// The artifact: one group per tile (docs/FORMATS.md, "Global model").
void WriteModelTile(H5File& file, const std::string& tile, const ModelTileResult& result);
struct ModelTileInfo {
  std::string name, status, message;
  int points = 0;
};
// Every tile's points concatenated; `tiles` (optional) gets each tile's status. Validated:
// FormatError naming the file and the tile otherwise.
// With `rows`, the descriptors are read into it as N x D rows instead (Concatenate).
ModelPoints ReadGlobalModel(const std::filesystem::path& path,
                            std::vector<ModelTileInfo>* tiles = nullptr,
                            DescriptorRows* rows = nullptr);

// How the query's 2D-3D matches are found:
//   descriptors    its descriptors matched to the points' (FLANN, Lowe's ratio): over every
//                  point, or with top_k over the points seen by its top-k shortlisted images;
//   image-matches  hloc's localize_sfm: its verified 2D-2D matches with its top-k shortlisted
//                  images (vloc-rerank's), each database keypoint that is an observation of a
//                  model point giving that point.
enum class ModelMatching { kDescriptors, kImageMatches };
const NameTable<ModelMatching>& ModelMatchingNames();  // descriptors, image-matches

struct ModelMatchOptions {
  ModelMatching matching = ModelMatching::kDescriptors;
  double ratio = 0.8;  // descriptors: Lowe's ratio on distances (0 or >= 1: off)
  int checks = 64;     // descriptors: FLANN leaves visited per query descriptor
  int top_k = 0;       // 0: every point (descriptors only); k: the top-k shortlisted images
};

// The query's tentative 2D-3D matches: query keypoint index and model point index.
struct ModelMatches {
  int candidate_points = 0;  // model points searched
  std::vector<std::pair<int, int>> matches;
};

// A FLANN index over every point of a model, built once, searched by many queries
// (thread-safe); or over the points seen by a few images, built per query.
class ModelMatcher {
 public:
  // `build_full_index`: the index over all points (3D-direct); without it only Match with
  // `images` works. With it the matcher searches its own copy of the descriptors (N x D rows,
  // the layout FLANN needs) and never reads model.descriptors again: the caller may release
  // them (3D-direct then holds the descriptors once).
  ModelMatcher(const ModelPoints& model, bool build_full_index);
  // The index over all points, from `rows` = ToRows(model.descriptors), which the caller may
  // have released first (3D-direct: the descriptors are then never held twice). With
  // `index_path`, the index saved there is loaded when it was built over these rows (KnnIndex::
  // Load); otherwise it is built and saved there for the next run (a failed save is logged,
  // not fatal). index_status() says which.
  ModelMatcher(const ModelPoints& model, DescriptorRows rows,
               const std::filesystem::path& index_path = {});
  ~ModelMatcher();
  ModelMatcher(const ModelMatcher&) = delete;
  ModelMatcher& operator=(const ModelMatcher&) = delete;

  // Matches `query` to every point, or (non-empty `images`) to the points seen by those
  // database images (names unknown to the model are skipped).
  ModelMatches Match(const LocalFeatures& query, const std::vector<std::string>& images,
                     const ModelMatchOptions& options) const;
  // Lifts 2D-2D matches of the query with database images (image name, matches0 of the
  // query's keypoints into that image's) to the points their database keypoints observe; a
  // query keypoint keeps the point it reaches first.
  ModelMatches Lift(const std::vector<std::pair<std::string, Matches>>& image_matches) const;
  // How the full index came to be: "none" (no full index), "built", "loaded", "built, saved"
  // or "built, not saved: <why>".
  const std::string& index_status() const { return index_status_; }

 private:
  const ModelPoints& model_;
  Eigen::Index dim_ = 0;  // the descriptors' dimension
  DescriptorRows rows_;   // N x D, for the full search (build_full_index)
  std::unique_ptr<KnnIndex> index_;
  std::string index_status_ = "none";
  // Per image: (keypoint, point) of its observations, sorted by keypoint.
  std::map<std::string, std::vector<std::pair<int, int>>> observations_of_image_;
};

// P3P-LO-RANSAC on the matches (query keypoints in hloc pixels through `camera`).
AbsolutePoseResult PoseFromModelMatches(const LocalFeatures& query, const Camera& camera,
                                        const ModelPoints& model, const ModelMatches& matches,
                                        const AbsolutePoseOptions& options);

}  // namespace vloc
