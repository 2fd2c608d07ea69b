#pragma once
// Pose verification by view synthesis (thesis Sec. 4.3.4, InLoc's DensePV): the coloured 3D
// points of the database scan a candidate pose came from are rendered into the query camera
// at that pose, and the rendering is compared with the query by dense RootSIFT on one grid.
//
//  - A scan is the set of database RGB-D images taken from one scanner position: the images
//    whose camera centres lie within `scan_radius_m` of each other (the cutouts of one
//    panorama share a centre; kapture datasets of InLoc and vloc-synth's building store them
//    so). ScanIndex groups them once.
//  - Rendering: every `point_stride`-th pixel with valid depth of every image of the scan is
//    lifted (rgbd.h) and splatted as a `splat_px` square into the query camera, nearest
//    surface first (z-buffer), so a point hidden behind a nearer surface does not show
//    through. Empty pixels are then filled, for description only, by normalized averaging of
//    their filled neighbours (repeated dilation), as the thesis fills them by interpolation.
//  - DensePV score: dense RootSIFT (region `width_px` on a `stride_px` grid) of the query and
//    of the rendering; over the cells whose region was at least `min_coverage` really rendered
//    (not filled) and that is textured in the query or in the rendering (`min_contrast`), the
//    median of 1 / ||d_query - d_render|| (thesis Eqs. 4.1-4.2). A candidate
//    with fewer than `min_cells` such cells scores 0 and is recorded as "empty_rendering".

#include <map>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "common/camera/camera.h"
#include "common/geometry/pose.h"
#include "common/io/kapture.h"
#include "common/localize/rgbd.h"

namespace vloc {

struct ViewSynthesisOptions {
  double scan_radius_m = 0.01;  // images with camera centres this close form one scan
  int point_stride = 2;         // lift every n-th pixel of each scan image
  int splat_px = 2;             // square splat size in the rendering, pixels
  int fill_iterations = 8;      // hole-filling passes (description only)
  int stride_px = 8;            // DensePV grid step
  int width_px = 16;            // DensePV region width (multiple of 8)
  double min_coverage = 0.5;    // rendered fraction of a cell's region for it to count
  // Cells blank in both images (mean gradient below this, image in [0, 1]) are not compared:
  // white walls match at any pose (thesis Sec. 4.4.1). 0 compares every cell.
  double min_contrast = 0.003;
  int min_cells = 20;  // fewer valid cells: the rendering is "empty"
  LiftOptions lift;

  void Check() const;  // throws UsageError
};

// The scans of a mapping kapture: image name -> scan id (the sorted first image's name), and
// scan id -> its images (sorted).
struct ScanIndex {
  std::map<std::string, std::string> scan_of;
  std::map<std::string, std::vector<std::string>> images;
};
ScanIndex BuildScanIndex(const Kapture& mapping, double scan_radius_m);

// A scan's coloured points in the world frame.
struct ColouredPoints {
  std::vector<Eigen::Vector3f> xyz;
  std::vector<cv::Vec3b> rgb;
};
// Throws Error naming a missing or corrupt image or depth file; images without usable depth
// are skipped (their count in `skipped`).
ColouredPoints LoadScanPoints(const Kapture& mapping, const std::filesystem::path& mapping_root,
                              const std::vector<std::string>& images,
                              const ViewSynthesisOptions& options, int* skipped = nullptr);

struct Rendering {
  cv::Mat rgb;          // CV_8UC3, holes filled
  cv::Mat rendered;     // CV_8UC1, 255 where a point landed (before filling)
  double coverage = 0;  // fraction of rendered pixels
};
Rendering RenderPoints(const ColouredPoints& points, const Camera& camera,
                       const Rigid3d& cam_from_world, const ViewSynthesisOptions& options);

struct DensePvScore {
  double score = 0;   // median of 1 / descriptor distance over the valid cells
  int cells = 0;      // valid cells
  cv::Mat error_map;  // CV_32FC1 per grid cell: descriptor distance, NaN where not valid
};
DensePvScore ScoreDensePv(const cv::Mat& query_rgb, const Rendering& rendering,
                          const ViewSynthesisOptions& options);

}  // namespace vloc
