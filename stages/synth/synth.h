#pragma once
// vloc-synth: deterministic (seeded) generator of kapture localization datasets with exact
// ground truth, rendered by the software renderer of common/render:
//
//   city       street-view cutouts with GPS tags (database) and pedestrian phone photos
//              with a noisy GPS prior (queries) in a synthetic city (thesis ch. 3);
//   building   RGB-D cutouts of panoramic scans (database) and phone photos (queries) in a
//              multi-floor building with moved objects and confuser floors (thesis ch. 4);
//
// Output: <output>/mapping and <output>/query kaptures, geo_origin.json,
// ground_truth/query_poses.txt (reference cam_from_world poses, kept out of the query
// kapture so that no stage can read them by accident), synth.json (generation parameters)
// and README.md. Written into <output>.partial/ and renamed when complete; with
// --shard K/N each shard renders its part of the sorted view list and the last one to
// finish renames. Rerunning a killed run resumes (images already written are kept).

#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/geo/utm.h"
#include "common/render/mesh.h"
#include "common/util/names.h"
#include "common/util/shard.h"
#include "stages/synth/views.h"

namespace vloc::synth {

// How depth maps are written: 16-bit PNG in millimetres (compact; vloc reads it), or kapture's
// raw float32 metres (*.depth, what kapture's own reader loads).
enum class DepthFormat { kPng, kKapture };
const NameTable<DepthFormat>& DepthFormatNames();  // png, kapture

struct SynthOptions {
  // Scene: city | street | building | panoramas | slants.
  std::string scene = "city";
  // Size preset: tiny (CI, < 1 min), small (demo, minutes), large (benchmark, shards).
  std::string size = "tiny";
  // Output folder of the dataset (must be absent or empty unless --overwrite).
  std::filesystem::path output;
  // Random seed; the same seed gives byte-identical datasets.
  uint64_t seed = 1;
  // Replace an existing, non-empty output folder.
  bool overwrite = false;
  // Render only shard K of N of the sorted view list (0-based).
  Shard shard;
  // Rendering threads (0 = all cores).
  int threads = 0;
  DepthFormat depth_format = DepthFormat::kPng;
  // panoramas: pairs rendered (0 = the size's: 6, 20, 50).
  int panorama_pairs = 0;
  int panorama_width = 0;  // 0 = the size's (512, 1024, 2048)
  // city, street, building: queries generated (0 = the size's). Queries are drawn one after
  // another from the plan's random stream after the database, so the database is the same
  // for every count and the first N queries of a larger count are those of count N.
  int queries = 0;
  // Standard deviation of the queries' GPS prior, metres (negative: no prior); with
  // gps_prior_disc the radius of a prior uniform in a disc (thesis Sec. 3.5.2: 50 m).
  double gps_sigma_m = 50.0;
  bool gps_prior_disc = false;
  // Database geotag noise, as real Street View-like collections have (0: exact). Per capture
  // group (a panorama, a scan): one GPS error (sigma per horizontal axis, half of it vertically)
  // moves the GNSS record and the trajectory's camera centre together, and one orientation error
  // (heading about the vertical; pitch and roll) turns the trajectory. The images stay rendered
  // at the true poses, which go to ground_truth/database_poses.txt. -1: the scene's default
  // (ResolveSceneDefaults): exact, except the street scene's phone GPS.
  double db_gps_sigma_m = -1;
  double db_heading_sigma_deg = -1;
  double db_tilt_sigma_deg = -1;
  // >= 0: the database rigs also carry an accelerometer (kapture records_accelerometer.txt)
  // whose reading at each photo is the true up direction, tilted by this sigma (degrees), times
  // g: the gravity source of real phone captures. Negative: none.
  double accelerometer_sigma_deg = -1;
  // World position of the local frame's origin (WGS84 degrees, metres).
  double origin_latitude = 37.7749;
  double origin_longitude = -122.4194;
  double origin_altitude = 10.0;

  // The street scene's database geotags are a phone's: GPS sigma 3 m per axis, heading 2 deg,
  // pitch and roll 1 deg; the other scenes' are exact. Only options left at -1 are set.
  void ResolveSceneDefaults();
  void Check() const;
};

void AddSynthOptions(CLI::App& app, SynthOptions* options);

// A scene ready to render: the meshes at database and query time and the capture plan.
struct GeneratedScene {
  SceneMesh database_mesh;
  SceneMesh query_mesh;
  std::vector<View> views;
  nlohmann::json summary;  // scene facts for the README
  // Semantic classes of the query label maps ({"id", "name", "superclass"}); empty: no maps.
  nlohmann::json label_classes;
};

// num_queries: 0 = the size's.
GeneratedScene GenerateScene(const std::string& scene, const std::string& size, uint64_t seed,
                             int num_queries = 0);

// Names the scene's depth maps for `format` ("<view>.depth.png" or "<view>.depth").
void SetDepthFormat(GeneratedScene* scene, DepthFormat format);

// Writes the kapture dataset (mapping/, query/), geo_origin.json and
// ground_truth/query_poses.txt for the scene's views under `root` (no images).
void WriteDatasetFiles(const std::filesystem::path& root, const GeneratedScene& scene,
                       const SynthOptions& options);

// Renders `views` of the scene into the dataset folder `root` (their images, and depth maps
// where a view has one), in parallel; throws Error naming the first view that failed.
void RenderViews(const std::filesystem::path& root, const GeneratedScene& scene,
                 const std::vector<const View*>& views, int threads);

// Renders one view: the developed photograph (CV_8UC3 RGB) and, if requested, its depth.
void RenderView(const GeneratedScene& scene, const View& view, cv::Mat* image, cv::Mat* depth);

int RunSynth(const SynthOptions& options, const nlohmann::json& resolved_options);

}  // namespace vloc::synth
