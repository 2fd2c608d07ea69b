#pragma once
// vloc-geo-register: poses in the geo frame from the local models of vloc-local-reconstruct
// (thesis Sec. 3.2.2, 3.4.2), with the thesis's fallback.
//
// For each query (in the order of the local models):
//  - a model in the world frame (SfM init.) gives the query's pose as it is;
//  - a model in its own frame (SfM) is registered to the geo frame from its database cameras:
//    their centres in the model against their geotags (GNSS records converted to the local
//    UTM frame, else the known camera centres), with the gravity-constrained 5DoF or the
//    naive 7DoF similarity in LO-RANSAC (common/geometry/similarity.h), or — as a peer
//    baseline — with COLMAP's own `model_aligner` (--engine colmap);
//  - a registered pose more than --max-jump-m from the fallback pose (the local model was
//    built within 25 m of it) is refused;
//  - a query that was not registered, or whose model cannot be registered, gets the
//    fallback pose (--fallback-poses: the SR or NN pose), and the details say which.
//
// Reads:  --models (vloc.local_models), --dataset (geotags, database orientations),
//         --fallback-poses.
// Writes: --output poses (vloc.poses) and --details (default <stem>.details.jsonl), with
//         provenance.

#include <filesystem>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/geometry/similarity.h"
#include "common/io/kapture.h"

namespace vloc {

// vloc: LO-RANSAC over the cameras' geotags (common/geometry/similarity.h); colmap: COLMAP's
// model_aligner (the peer baseline).
enum class GeoEngine { kVloc, kColmap };
const NameTable<GeoEngine>& GeoEngineNames();  // vloc, colmap

enum class GravitySource { kAuto, kKnown, kAccelerometer, kUpright };
const NameTable<GravitySource>& GravitySourceNames();  // auto, known, accelerometer, upright

struct GeoRegisterStageOptions {
  std::filesystem::path models;
  std::filesystem::path dataset;
  DatasetParts parts;                    // --mapping-part, --query-part
  std::filesystem::path fallback_poses;  // empty: no fallback (unregistered = no pose)
  std::string fallback_label = "SR";     // recorded in the details
  std::filesystem::path output;
  std::filesystem::path details;
  GeoEngine engine = GeoEngine::kVloc;
  // A registered pose farther than this from the fallback pose (the anchor the local model
  // was built around) is refused as a failed registration; 0 disables the check.
  double max_jump_m = 50;
  GeoRegisterOptions registration;
  // 5dof's gravity in the model frame (--gravity):
  //   auto     from the database cameras of known orientation (MedianGravity), else from
  //            the accelerometer records taken with them (kapture records_accelerometer.txt),
  //            else the upright prior;
  //   known    from known orientations only; none known: 7DoF instead (noted);
  //   accelerometer  from accelerometer records only; none: 7DoF instead (noted);
  //   upright  the upright prior always (UprightGravity: the mean image-down axis of the
  //            model's cameras, as hand-held and vehicle photos are taken upright — COLMAP's
  //            model_orientation_aligner makes the same assumption).
  // The details say which was used (gravity_source).
  GravitySource gravity = GravitySource::kAuto;
  std::filesystem::path colmap = "colmap";

  void Check() const;
};

void AddGeoRegisterOptions(CLI::App& app, GeoRegisterStageOptions* options);
int RunGeoRegister(GeoRegisterStageOptions options, const nlohmann::json& resolved_options);

}  // namespace vloc
