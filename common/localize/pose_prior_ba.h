#pragma once
// Bundle adjustment of a local model whose database poses are known only roughly: SfM init.
// (thesis Sec. 3.4.2) fixes the database images at their known poses, which real collections
// know to metres (GPS) and degrees, so their matches triangulate into inconsistent points and
// the query registers into nothing (docs/OUTDOOR.md, "SfM-init under geotag noise"). Here the
// poses are variables instead, each held near its geotag by a Gaussian prior, jointly with the
// points — COLMAP 3.8's bundle adjuster has no pose priors, and without them the model would
// keep only the gauge of one fixed image. The model stays in the world frame: the priors are
// its geo-registration, averaging the geotags' errors over the model's cameras.

#include <string>
#include <vector>

#include "common/colmap/colmap.h"

namespace vloc {

struct PosePriorBaOptions {
  double sigma_m = 3;    // prior on each camera centre, per axis (the geotags' GPS sigma)
  double sigma_deg = 2;  // prior on each camera orientation (angle of R R_prior^T)
  // Cauchy loss scales (px) of the successive rounds: a wide one first, as the noisy poses
  // start tens of pixels off, then tighter ones; before each later round, observations beyond
  // twice the previous scale are left out (the wrong matches wide tolerances let in).
  std::vector<double> loss_px = {16, 4, 2};
  // After the last round, observations farther than this from their projection are dropped,
  // and points left with fewer than 2 observations.
  double max_error_px = 4;
  int max_iterations = 50;
};

struct PosePriorBaResult {
  bool ok = false;
  std::string message;           // why not, when !ok
  int observations = 0;          // adjusted (tracks of 2 or more images)
  int dropped_observations = 0;  // beyond max_error_px afterwards
  int points_before = 0, points_after = 0;
  double rms_before_px = 0;                    // over the observations entering the adjustment
  double rms_after_px = 0;                     // over those kept (within max_error_px)
  double median_shift_m = 0, max_shift_m = 0;  // camera centres moved from their priors
  double seconds = 0;
};

// Images whose centres agree to a centimetre on entry (the cutouts of one panorama, one rig
// pose) share one centre, with one prior. Refines every image pose and every point of `model`
// in place (intrinsics fixed): reprojection
// error in pixels (each camera's normalized coordinates times its mean focal length) under a
// Cauchy loss, plus the centre and orientation priors at the poses on entry. Then drops the
// observations beyond max_error_px and the points left with fewer than 2 observations (the
// points' error and track length are recomputed). `ok` is false, and `model` unchanged, when
// no point has a track of 2 or the solver gives no usable solution.
PosePriorBaResult RefineWithPosePriors(ColmapModel* model, const PosePriorBaOptions& options);

}  // namespace vloc
