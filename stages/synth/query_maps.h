#pragma once
// Exact per-pixel surface normals and semantic labels of a view, for the pose-verification
// variants that use them (thesis Sec. 4.4.1 DenseNV/DensePNV, Sec. 4.4.2 "+S"): a ray through
// every pixel centre (through the camera's distortion) is cast into the scene; the hit
// triangle gives the normal (facing the camera, in the camera frame: x right, y down,
// z forward) and its material's label. Pixels that see nothing get a zero normal and label 0.
//
// Files (docs/FORMATS.md, "Normal and label maps"): for a query record path P (e.g.
// "query/q0001.jpg"), <dataset>/query/normals/<P without extension>.normal.png and
// <dataset>/query/labels/<P without extension>.label.png, the classes in
// <dataset>/query/labels/classes.json.

#include <filesystem>
#include <string>

#include <opencv2/core.hpp>

#include "common/render/raycaster.h"
#include "stages/synth/views.h"

namespace vloc::synth {

struct QueryMaps {
  cv::Mat normals;  // CV_32FC3, camera frame, (0, 0, 0) where nothing is seen
  cv::Mat labels;   // CV_16UC1, the hit material's label
};
QueryMaps RenderQueryMaps(const RayCaster& caster, const Camera& camera,
                          const Rigid3d& cam_from_world);

}  // namespace vloc::synth
