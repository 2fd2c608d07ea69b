#pragma once
// Pose verification by view synthesis (thesis Sec. 4.3.4, InLoc's DensePV, and Sec. 4.4): the
// coloured 3D points of the database scan a candidate pose came from (and of the scans linked
// to it in the scan graph) are rendered into the query camera at that pose, and the rendering
// is compared with the query on one grid of cells.
//
//  - A scan is the set of database RGB-D images taken from one scanner position: the images
//    whose camera centres lie within `scan_radius_m` of each other (the cutouts of one
//    panorama share a centre; kapture datasets of InLoc and vloc-synth's building store them
//    so). ScanIndex groups them once.
//  - Points: every `point_stride`-th pixel with valid depth of every image of the scan,
//    lifted (rgbd.h), with its colour, its surface normal (a plane fitted to the 3D points of
//    its 5x5 pixel neighbourhood, thesis Sec. 4.4.1) and its footprint (the metric size of
//    `point_stride` pixels at its depth).
//  - Rendering: each point is splatted as a square into the query camera, nearest surface
//    first (z-buffer), so a point hidden behind a nearer surface does not show through. The
//    square is `splat_px` wide, or, with `max_splat_px` > 0, as wide as the point's footprint
//    seen from the query (within [splat_px, max_splat_px]): near surfaces, sampled sparsely
//    from the scan, leave no holes for farther points to show through. Normals are rendered
//    with the colours (camera frame). Empty pixels are then filled, for description only, by
//    normalized averaging of their filled neighbours (repeated dilation), as the thesis fills
//    them by interpolation.
//  - Scores over the cells of a `stride_px` grid whose `width_px` region was at least
//    `min_coverage` really rendered (not filled), ScoreRendering:
//      DensePV  (Eq. 4.2): the median of S_D = 1 / ||d_query - d_render|| (dense RootSIFT),
//               over the cells textured in the query (`min_contrast`; or in either image,
//               `contrast_in_query_only` false);
//      DenseNV  (Eq. 4.6): the median of S_N = n_query . n_render (Eq. 4.5), each the mean
//               normal of the cell's region, over the cells with normals on both sides;
//      DensePNV (Eqs. 4.7-4.8): the median of w S_D with w = (1 + max(0, S_N)) / 2, over the
//               DensePV cells (w = 1/2 where a normal is missing);
//    each median the `quantile` of the values where that is not 0.5 (vloc's option).
//    "+S" (Sec. 4.4.2): cells whose region is more than `max_ignored` covered by ignored query
//    pixels (people, transient objects) are not counted in any score.
//    A candidate with fewer than `min_cells` DensePV cells (DenseNV: normal cells) scores 0
//    and is recorded as "empty_rendering".
//  - Scan graph (Sec. 4.4.1, Fig. 4.7): for each database image, of the `nearest_scans` scans
//    with the nearest centres, those that see more than `min_overlap` of the image's pixels
//    (a pixel's 3D point, from its depth, is visible from the scan: some image of the scan
//    sees it at the same depth within `depth_tolerance`) are linked to it; a candidate from
//    that image renders its own scan and the linked ones.

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "common/camera/camera.h"
#include "common/geometry/pose.h"
#include "common/io/kapture.h"
#include "common/localize/rgbd.h"
#include "common/util/names.h"

namespace vloc {

enum class VerificationScore { kDensePv, kDenseNv, kDensePnv };
const NameTable<VerificationScore>& VerificationScoreNames();  // densepv, densenv, densepnv

struct ViewSynthesisOptions {
  double scan_radius_m = 0.01;  // images with camera centres this close form one scan
  int point_stride = 2;         // lift every n-th pixel of each scan image
  int splat_px = 2;             // square splat size in the rendering, pixels (the minimum)
  int max_splat_px = 0;         // > 0: splats as wide as the point's footprint, up to this
  int fill_iterations = 8;      // hole-filling passes (description only)
  int stride_px = 8;            // grid step of the scores
  int width_px = 16;            // cell region width (multiple of 8)
  double min_coverage = 0.5;    // rendered fraction of a cell's region for it to count
  // Cells blank in both images (mean gradient below this, image in [0, 1]) are not compared
  // by DensePV: white walls match at any pose (thesis Sec. 4.4.1). 0 compares every cell.
  double min_contrast = 0.003;
  // The contrast test on the query alone (true), or on the query or the rendering (false): a
  // rendering's own texture (splat noise, see-through speckle at a wrong pose) must not make
  // a cell comparable; measured on building-small (docs/INDOOR.md), query-only took DensePV
  // from 4% to 9% at 0.5 m.
  bool contrast_in_query_only = true;
  int min_cells = 20;        // fewer valid cells: the rendering is "empty"
  int normal_window = 5;     // plane-fit neighbourhood of the database normals, pixels (odd)
  double max_ignored = 0.5;  // +S: cells more ignored than this are not counted
  // Rank the candidates of a query by RelativeDensePv instead of their own DensePV (densepv
  // only; vloc's, not the thesis's: docs/INDOOR.md, "Relative DensePV").
  bool relative = false;
  // The cells' similarities are summed up by this quantile (0.5: the thesis's median).
  double quantile = 0.5;
  VerificationScore score = VerificationScore::kDensePv;
  LiftOptions lift;

  bool NeedsNormals() const { return score != VerificationScore::kDensePv; }
  void Check() const;  // throws UsageError
};

// The scans of a mapping kapture: image name -> scan id (the sorted first image's name), and
// scan id -> its images (sorted).
struct ScanIndex {
  std::map<std::string, std::string> scan_of;
  std::map<std::string, std::vector<std::string>> images;
  std::map<std::string, Eigen::Vector3d> centre;  // scan id -> its first image's centre
};
ScanIndex BuildScanIndex(const Kapture& mapping, double scan_radius_m);

// A scan's points in the world frame. `normal` (unit, world frame; zero where the plane fit
// failed) and `size_m` (footprint) are filled by LoadScanPoints; either may be empty.
struct ColouredPoints {
  std::vector<Eigen::Vector3f> xyz;
  std::vector<cv::Vec3b> rgb;
  std::vector<Eigen::Vector3f> normal;
  std::vector<float> size_m;
  size_t Bytes() const;
};
// Throws Error naming a missing or corrupt image or depth file; images without usable depth
// are skipped (their count in `skipped`). Normals only when `with_normals`.
ColouredPoints LoadScanPoints(const Kapture& mapping, const std::filesystem::path& mapping_root,
                              const std::vector<std::string>& images,
                              const ViewSynthesisOptions& options, bool with_normals,
                              int* skipped = nullptr);

// Unit normal of the plane fitted to the camera-frame points (CV_32FC3, NaN = none) of the
// `window` x `window` neighbourhood of (x, y) that lie within 5% (+1 cm) of its depth, facing
// the camera; zero if fewer than 6 points or no clear plane.
Eigen::Vector3f PlaneNormal(const cv::Mat& xyz, int x, int y, int window);

struct Rendering {
  cv::Mat rgb;          // CV_8UC3, holes filled
  cv::Mat rendered;     // CV_8UC1, 255 where a point landed (before filling)
  cv::Mat normals;      // CV_32FC3 camera-frame normals where rendered, else zero; empty if
                        // the points have none
  double coverage = 0;  // fraction of rendered pixels
};
// Renders the union of `scans` (one z-buffer).
Rendering RenderPoints(const std::vector<const ColouredPoints*>& scans, const Camera& camera,
                       const Rigid3d& cam_from_world, const ViewSynthesisOptions& options);
inline Rendering RenderPoints(const ColouredPoints& points, const Camera& camera,
                              const Rigid3d& cam_from_world, const ViewSynthesisOptions& options) {
  return RenderPoints(std::vector<const ColouredPoints*>{&points}, camera, cam_from_world, options);
}

// The query side: its photograph and, for DenseNV/DensePNV and +S, its normal map and the
// mask of ignored pixels.
struct QueryView {
  cv::Mat rgb;      // CV_8UC3
  cv::Mat normals;  // CV_32FC3 camera frame, zero = none; empty: no normals
  cv::Mat ignore;   // CV_8UC1, non-zero = ignored (+S); empty: nothing ignored
};

struct VerificationScores {
  double densepv = 0, densenv = 0, densepnv = 0;
  double score = 0;       // the one options.score selects
  int cells = 0;          // DensePV cells
  int normal_cells = 0;   // cells with normals on both sides
  int ignored_cells = 0;  // cells left out by +S
  double psnr = 0;        // dB, of the really rendered pixels against the query (0: none)
  cv::Mat error_map;      // CV_32FC1 per grid cell: descriptor distance, NaN where not valid
  bool Empty(const ViewSynthesisOptions& options) const;
};
VerificationScores ScoreRendering(const QueryView& query, const Rendering& rendering,
                                  const ViewSynthesisOptions& options);

// Relative DensePV: DensePV compares each candidate with the query alone, so in a building whose
// rooms repeat each other (the same walls, ceiling tiles, desks) a candidate in the next room
// scores nearly as well as the right one: most cells agree at both poses, and the median hides
// the few that tell the rooms apart (a whiteboard, a picture). The candidates of one query are
// scored on the same query grid, so each cell can be compared across them: per cell, S_D of a
// candidate minus the median S_D of the candidates valid there (S_D = 1 / ||d_q - d_r||, from
// the error maps); a candidate's relative score is the mean of that over its cells shared with
// at least one other candidate. Cells on which every candidate agrees add nothing; cells where
// one candidate renders what the query shows and the others do not decide. Per error map
// (CV_32FC1 descriptor distances, NaN = not compared; all of one size), the score, or NaN
// with fewer than `min_cells` shared cells. Throws if the maps differ in size.
std::vector<double> RelativeDensePv(const std::vector<cv::Mat>& error_maps, int min_cells);

struct ScanGraphOptions {
  int nearest_scans = 10;         // candidate scans per image, by centre distance
  double min_overlap = 0.10;      // fraction of the image's samples a linked scan must see
  int sample_px = 8;              // the image's pixels are tested on this grid
  int depth_downsample = 4;       // the scans' depth maps are tested at 1/n resolution
  double depth_tolerance = 0.05;  // relative depth agreement for "sees the same point"
  void Check() const;
};
// Database image -> the other scans linked to it, with the fraction of its samples each sees.
struct ScanGraph {
  std::map<std::string, std::vector<std::pair<std::string, double>>> links;
  nlohmann::json parameters;
};
ScanGraph BuildScanGraph(const Kapture& mapping, const std::filesystem::path& mapping_root,
                         const ScanIndex& scans, const ScanGraphOptions& options,
                         const LiftOptions& lift, int threads);
// vloc.scan_graph JSON (docs/FORMATS.md); Read validates images and scans against `scans`.
void WriteScanGraph(const std::filesystem::path& path, const ScanGraph& graph);
ScanGraph ReadScanGraph(const std::filesystem::path& path, const ScanIndex& scans);

}  // namespace vloc
