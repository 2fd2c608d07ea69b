#include "stages/triangulate/triangulate.h"

#include <algorithm>
#include <map>

#include "common/colmap/colmap.h"
#include "common/io/features_h5.h"
#include "common/io/kapture.h"
#include "common/io/provenance.h"
#include "common/util/cli.h"
#include "common/util/error.h"
#include "common/util/logging.h"
#include "common/util/parallel.h"
#include "common/util/progress.h"
#include "common/util/resources.h"
#include "common/util/signals.h"
#include "common/util/workspace.h"

namespace vloc {

namespace fs = std::filesystem;

void TriangulateOptions::Check() const {
  CheckOption(!dataset.empty() && !features.empty() && !output.empty(),
              "--dataset, --features and --output are required");
  CheckOption(pairs.neighbours >= 1, "--neighbours must be >= 1");
  CheckOption(pairs.radius_m > 0, "--pair-radius-m must be > 0");
  CheckOption(pairs.max_view_angle_deg >= 0 && pairs.max_view_angle_deg <= 180,
              "--pair-max-view-angle-deg must be in [0, 180]");
  CheckOption(tiles.size_m >= 0 && tiles.margin_m >= 0,
              "--tile-size-m and --tile-margin-m must be >= 0");
  CheckOption(min_pair_inliers >= 1, "--min-pair-inliers must be >= 1");
  CheckOption(threads >= 0, "--threads must be >= 0");
  CheckOption(colmap_threads == -1 || colmap_threads >= 1, "--colmap-threads must be -1 or >= 1");
  for (const std::string& text : mapper_options) ParseMapperOption(text);
  match.Check();
  verify.Check();
}

void AddTriangulateOptions(CLI::App& app, TriangulateOptions* o) {
  app.add_option("--dataset", o->dataset, "dataset root")->required();
  AddDatasetPartOptions(app, &o->parts);
  app.add_option("--features", o->features, "local features of the mapping images")->required();
  app.add_option("--output,-o", o->output, "the global model (vloc.global_model HDF5)")->required();
  app.add_option("--neighbours", o->pairs.neighbours,
                 "database pairs: nearest other images matched per image")
      ->capture_default_str();
  app.add_option("--pair-radius-m", o->pairs.radius_m,
                 "database pairs: at most this far apart in the ground plane, m")
      ->capture_default_str();
  app.add_option("--pair-max-view-angle-deg", o->pairs.max_view_angle_deg,
                 "database pairs: optical axes at most this far apart (180 = any)")
      ->capture_default_str();
  app.add_option("--tile-size-m", o->tiles.size_m,
                 "square tiles of this side, one COLMAP run each (0 = one run of everything)")
      ->capture_default_str();
  app.add_option("--tile-margin-m", o->tiles.margin_m,
                 "images this far outside a tile's cell take part in its reconstruction, m")
      ->capture_default_str();
  app.add_option("--ratio", o->match.ratio, "Lowe's ratio (0 = off)")->capture_default_str();
  AddNamedOption(app, "--geometry", &o->verify.model, GeometryModelNames(),
                 "two-view geometry verified");
  app.add_option("--threshold-px", o->verify.threshold_px, "verification threshold, px")
      ->capture_default_str();
  app.add_option("--max-iterations", o->verify.max_iterations, "RANSAC iterations")
      ->capture_default_str();
  app.add_option("--confidence", o->verify.confidence, "RANSAC confidence")->capture_default_str();
  app.add_option("--min-pair-inliers", o->min_pair_inliers, "inliers to import a pair")
      ->capture_default_str();
  app.add_flag("--two-view-tracks,!--no-two-view-tracks", o->two_view_tracks,
               "triangulate points seen by two images too (COLMAP drops them by default)");
  app.add_option("--mapper-option", o->mapper_options,
                 "more of COLMAP's Mapper options for point_triangulator, KEY=VALUE");
  app.add_option("--colmap", o->colmap, "the colmap executable")->capture_default_str();
  app.add_option("--colmap-threads", o->colmap_threads,
                 "COLMAP threads (1 = reproducible; -1 = all cores)")
      ->capture_default_str();
  app.add_option("--workspace-root", o->workspace_root, "where workspaces are made");
  app.add_flag("--keep-workspace", o->keep_workspace, "keep each tile's COLMAP workspace");
  app.add_option("--threads", o->threads, "matching threads (0 = all cores)")
      ->capture_default_str();
  AddShardOption(app, &o->shard);
  app.add_flag("--overwrite", o->overwrite, "recompute tiles already in the output");
}

namespace {

// The database images with a known pose, a camera and local features, in name order; the
// others are counted (and logged). Throws Error when none is left.
ModelDatabase LoadModelDatabase(const KaptureDataset& dataset, const H5File& features,
                                const TriangulateOptions& options, int* no_pose, int* no_features) {
  ModelDatabase db;
  db.features = &features;
  const Kapture& mapping = dataset.mapping;
  const auto cameras = mapping.CamerasByImage();
  const fs::path images_root = RecordsDataDir(dataset.MappingRoot());
  std::vector<const KaptureRecord*> records;
  for (const KaptureRecord& r : mapping.records_camera) records.push_back(&r);
  std::sort(records.begin(), records.end(),
            [](const KaptureRecord* a, const KaptureRecord* b) { return a->path < b->path; });
  for (const KaptureRecord* r : records) {
    const std::optional<Rigid3d> pose = mapping.SensorFromWorld(r->timestamp, r->device_id);
    auto camera = cameras.find(r->path);
    if (!pose || camera == cameras.end() || !camera->second) {
      ++*no_pose;
      continue;
    }
    if (!HasLocalFeatures(features, r->path)) {
      ++*no_features;
      continue;
    }
    db.names.push_back(r->path);
    db.files.push_back(images_root / r->path);
    db.cameras.push_back(camera->second);
    db.poses.push_back(*pose);
  }
  if (db.names.empty()) {
    throw Error(options.dataset.string() + ": " +
                (*no_pose > 0 && *no_features == 0
                     ? "no mapping image has a known pose (trajectories.txt): a global model "
                       "needs the database poses"
                     : "no mapping image has both a known pose and local features in " +
                           options.features.string()));
  }
  if (*no_pose > 0)
    VLOC_LOG(Warning) << *no_pose
                      << " mapping images have no pose or camera: left out of the model";
  if (*no_features > 0)
    VLOC_LOG(Warning) << *no_features << " mapping images have no local features in "
                      << options.features.string() << ": left out of the model";
  return db;
}

ModelBuildOptions BuildOptionsOf(const TriangulateOptions& options) {
  ModelBuildOptions build;
  build.match.match = options.match;
  build.match.verify = options.verify;
  build.match.min_pair_inliers = options.min_pair_inliers;
  build.match.threads = ResolveThreads(options.threads);
  build.sfm.geometry = options.verify.model;
  build.sfm.colmap = options.colmap;
  build.sfm.colmap_threads = options.colmap_threads;
  build.sfm.two_view_tracks = options.two_view_tracks;
  build.sfm.workspace_root = options.workspace_root;
  build.sfm.keep_workspace = options.keep_workspace;
  for (const std::string& text : options.mapper_options)
    build.sfm.mapper_options.push_back(ParseMapperOption(text));
  return build;
}

}  // namespace

int RunTriangulate(const TriangulateOptions& options, const nlohmann::json& resolved_options) {
  Provenance provenance("vloc-triangulate", resolved_options);
  WallTimer total;
  CheckColmap(options.colmap);
  const fs::path root =
      options.workspace_root.empty() ? fs::temp_directory_path() : options.workspace_root;
  if (const int stale = RemoveStaleWorkspaces(root, "gm"))
    VLOC_LOG(Info) << "removed " << stale << " workspaces left by killed runs";
  const KaptureDataset dataset = ReadKaptureDataset(options.dataset, options.parts);
  dataset.mapping.RefusePanoramas();
  const H5File features = OpenFeatureFile(options.features, kLocalFeaturesFormat);

  int no_pose = 0, no_features = 0;
  const ModelDatabase db = LoadModelDatabase(dataset, features, options, &no_pose, &no_features);

  std::vector<Eigen::Vector3d> centres, axes;
  for (const Rigid3d& pose : db.poses) {
    centres.push_back(CameraCenter(pose));
    axes.push_back(pose.rotation.conjugate() * Eigen::Vector3d::UnitZ());
  }
  const std::vector<std::pair<int, int>> pairs = GeotagPairs(centres, axes, options.pairs);
  const std::vector<ModelTile> all_tiles = PlanModelTiles(centres, options.tiles);
  std::vector<std::string> tile_names;
  std::map<std::string, const ModelTile*> tile_by_name;
  for (const ModelTile& t : all_tiles) {
    tile_names.push_back(t.name);
    tile_by_name[t.name] = &t;
  }
  const std::vector<std::string> mine = SelectShard(tile_names, options.shard);
  const fs::path output = ShardedPath(options.output.string(), options.shard);
  H5ArtifactWriter writer(output, kGlobalModelFormat, !options.overwrite);
  std::vector<std::string> todo;
  for (const std::string& t : mine)
    if (!writer.Done(t)) todo.push_back(t);
  VLOC_LOG(Info) << db.names.size() << " database images, " << pairs.size() << " geotag pairs, "
                 << all_tiles.size() << " tiles (" << todo.size() << " to build here) -> "
                 << output.string();

  const ModelBuildOptions build = BuildOptionsOf(options);

  const StopOnSignal stop_on_signal;
  Progress progress("triangulate", todo.size());
  nlohmann::json tiles = nlohmann::json::array();
  int64_t points = 0, pairs_matched = 0, pairs_verified = 0, observations = 0;
  int ok = 0;
  double import = 0, matching = 0, triangulation = 0;
  for (const std::string& name : todo) {
    const ModelTile& tile = *tile_by_name.at(name);
    const ModelTileResult result = TriangulateTile(tile, pairs, db, build);
    WriteModelTile(writer.file(), name, result);
    writer.Checkpoint();  // a tile is minutes of work: keep it at once
    if (result.status == "ok") {
      ++ok;
    } else {
      VLOC_LOG(Warning) << "tile " << name << ": " << result.status << ": " << result.message;
    }
    points += result.points.size();
    observations += static_cast<int64_t>(result.points.track_images.size());
    pairs_matched += result.pairs_matched;
    pairs_verified += result.pairs_verified;
    import += result.import_seconds;
    matching += result.matching_seconds;
    triangulation += result.triangulation_seconds;
    nlohmann::json t = {{"tile", name},
                        {"status", result.status},
                        {"images", result.images},
                        {"owned_images", tile.owned_images},
                        {"pairs_matched", result.pairs_matched},
                        {"pairs_verified", result.pairs_verified},
                        {"points", result.points.size()},
                        {"seconds", result.import_seconds + result.matching_seconds +
                                        result.triangulation_seconds}};
    if (!result.message.empty()) t["message"] = result.message;
    tiles.push_back(t);
    progress.Tick();
    if (const int signal = StopRequested())
      throw Interrupted(signal, "stopped by signal " + std::to_string(signal) + " after " +
                                    std::to_string(tiles.size()) +
                                    " tiles; finished tiles are kept for the rerun");
  }
  progress.Finish();
  if (!todo.empty() && ok == 0) {
    throw Error("no tile was triangulated (" + tiles[0].value("status", std::string()) + ": " +
                tiles[0].value("message", std::string()) + "); the finished tiles are in " +
                writer.partial_path().string());
  }
  writer.Commit();
  // The whole output's totals (a resumed run computed only some of its tiles).
  std::vector<ModelTileInfo> infos;
  const ModelPoints written = ReadGlobalModel(output, &infos);
  ok = static_cast<int>(std::count_if(infos.begin(), infos.end(),
                                      [](const ModelTileInfo& t) { return t.status == "ok"; }));
  points = written.size();
  observations = static_cast<int64_t>(written.track_images.size());
  provenance.AddInput(options.features);
  provenance.AddOutput(output);
  provenance.SetCount("images", static_cast<int64_t>(db.names.size()));
  provenance.SetCount("images_without_pose", no_pose);
  provenance.SetCount("images_without_features", no_features);
  provenance.SetCount("geotag_pairs", static_cast<int64_t>(pairs.size()));
  provenance.SetCount("tiles", static_cast<int64_t>(all_tiles.size()));
  provenance.SetCount("tiles_computed", static_cast<int64_t>(todo.size()));
  provenance.SetCount("tiles_in_output", static_cast<int64_t>(infos.size()));
  provenance.SetCount("tiles_ok", ok);
  provenance.SetCount("points", points);
  provenance.SetCount("observations", observations);
  provenance.SetCount("pairs_matched", pairs_matched);
  provenance.SetCount("pairs_verified", pairs_verified);
  provenance.AddPhaseSeconds("import", import);
  provenance.AddPhaseSeconds("matching", matching);
  provenance.AddPhaseSeconds("triangulation", triangulation);
  provenance.SetNote("tile_outcomes", tiles);
  provenance.SetNote("model_mb", static_cast<double>(fs::file_size(output)) / (1 << 20));
  provenance.WriteFor(output);
  VLOC_LOG(Info) << points << " points (" << observations << " observations) from " << ok << " of "
                 << infos.size() << " tiles (" << todo.size()
                 << " computed here: " << pairs_verified << " of " << pairs_matched
                 << " pairs verified); " << fs::file_size(output) / (1 << 20) << " MB in "
                 << total.Seconds() << " s";
  return kExitOk;
}

}  // namespace vloc
