#pragma once
// Registration of a local reconstruction to the geo frame (thesis Sec. 3.2.2): a similarity
// dst = s R src + t between camera centres in the model (src) and their geotags in the local
// UTM frame (dst).
//
//   7DoF  Umeyama's closed form (PAMI 1991) — degenerate when the cameras lie on a line
//         (a car driving down a street): the rotation about that line is then unobservable.
//   5DoF  gravity-constrained: the model is first rotated so that its gravity direction (the
//         median of the directions implied by the database cameras' known pitch and roll)
//         points down (-z); what is left is a scale, a rotation about the vertical and a
//         translation, solvable in closed form from two cameras and stable on a line.
//         With unknown altitude (San Francisco), the vertical residual is ignored: scale and
//         yaw come from the ground plane and the vertical offset from the mean geo altitude
//         given (pass 0 when unknown; errors are then evaluated in 2D).
// Both run in LO-RANSAC (minimal samples 3 / 2 of distinct geotags, re-estimation on all
// inliers after each improvement) with a metric inlier threshold (thesis: 1 m), then a robust
// refinement with Ceres (Cauchy loss at the threshold) over the inliers. The RNG is seeded:
// reproducible.

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/geometry/pose.h"
#include "common/util/names.h"

namespace vloc {

// Least squares over all pairs (no robustness). nullopt when degenerate (fewer than 3 points
// or all collinear / coincident).
std::optional<Sim3d> EstimateSim3Umeyama(const std::vector<Eigen::Vector3d>& src,
                                         const std::vector<Eigen::Vector3d>& dst);

// The rotation taking `gravity` (any length) to (0, 0, -1), smallest angle.
Eigen::Quaterniond UprightRotation(const Eigen::Vector3d& gravity);

// Closed-form 5DoF least squares, src already upright (gravity = -z): dst = s Rz(yaw) src + t.
// With `use_altitude` = false the z residuals are ignored and t.z is left at 0. nullopt for
// fewer than 2 points or coincident points.
// With `fixed_yaw` the rotation is the identity (src already in the world's orientation: 4dof):
// scale and translation only.
std::optional<Sim3d> EstimateSim3Upright(const std::vector<Eigen::Vector3d>& src,
                                         const std::vector<Eigen::Vector3d>& dst,
                                         bool use_altitude = true, bool fixed_yaw = false);

// world_from_model rotation from cameras with known orientation: each camera gives
// R_w^T R_m (its cam_from_world and cam_from_model rotations); the medoid of these (least summed
// angle to the others), averaged with those within 5 degrees of it. Identity for none.
Eigen::Quaterniond MedianRotation(const std::vector<Eigen::Quaterniond>& cam_from_model,
                                  const std::vector<Eigen::Quaterniond>& cam_from_world);

// Gravity in model coordinates from cameras with known orientation: for each camera,
// cam_from_model rotation R_m and known cam_from_world rotation R_w, gravity (world -z) maps
// to R_m^T R_w (0, 0, -1); the median of each coordinate, normalized.
Eigen::Vector3d MedianGravity(const std::vector<Eigen::Quaterniond>& cam_from_model,
                              const std::vector<Eigen::Quaterniond>& cam_from_world);

// Gravity in model coordinates from the upright prior: photos are taken with the image's y axis
// (down, in the camera frame) close to gravity, so the normalized mean of each camera's down axis
// in the model frame (R_m^T (0, 1, 0)) estimates it — the assumption of COLMAP's
// model_orientation_aligner. Roll and pitch of single photos average out; (0, 0, -1) for none.
Eigen::Vector3d UprightGravity(const std::vector<Eigen::Quaterniond>& cam_from_model);

// 5dof: gravity known (the model's up from cameras of known orientation), so yaw, scale and
// translation; 7dof: a full similarity; 4dof: the whole rotation known (from the database
// cameras' orientations, heading included: MedianRotation), so scale and translation only —
// what noisy geotags leave least room for, since the positions fix no angle.
enum class GeoModel { k5Dof, k7Dof, k4Dof };
const NameTable<GeoModel>& GeoModelNames();  // 5dof, 7dof, 4dof

// sqrt(second / largest eigenvalue) of the points' scatter: 0 for points on a line, 1 for a
// round blob; how well a set of camera positions fixes a rotation about the line they lie on.
double CollinearityRatio(const std::vector<Eigen::Vector3d>& points);

struct GeoRegisterOptions {
  GeoModel model = GeoModel::k5Dof;
  double threshold_m = 1.0;  // inlier threshold on camera centre residuals (thesis: 1 m)
  int max_iterations = 1000;
  double confidence = 0.999;
  bool use_altitude = true;  // false: residuals in the ground plane only
  bool refine = true;        // Ceres refinement over the inliers
  // Geotags closer than threshold_m count as one position (cutouts of one panorama share a
  // geotag); the inliers must span at least this many positions, or the registration is
  // refused as degenerate (scale or rotation fixed by noise).
  int min_distinct_positions = 2;
  // 7DoF: the inliers' positions must spread across their best-fit line at least this much
  // relative to along it (CollinearityRatio), or the registration is refused as degenerate.
  double min_spread_ratio = 0.02;
  uint64_t seed = 1;

  void Check() const;
};

struct GeoRegistration {
  bool ok = false;
  std::string message;  // why not, when !ok
  Sim3d world_from_model;
  std::vector<char> inliers;  // per correspondence
  int num_inliers = 0;
  int distinct_positions = 0;  // among the inliers
  double spread_ratio = 0;     // 7DoF: CollinearityRatio of the inliers' geo positions
  double rms_residual_m = 0;   // over the inliers
};

// `gravity` (model frame) is needed for 5dof, `world_from_model_rotation` for 4dof; both are
// ignored otherwise.
GeoRegistration GeoRegister(
    const std::vector<Eigen::Vector3d>& model_centres,
    const std::vector<Eigen::Vector3d>& geo_centres, const Eigen::Vector3d& gravity,
    const GeoRegisterOptions& options,
    const Eigen::Quaterniond& world_from_model_rotation = Eigen::Quaterniond::Identity());

}  // namespace vloc
