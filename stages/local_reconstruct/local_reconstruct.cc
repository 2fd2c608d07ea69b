#include "stages/local_reconstruct/local_reconstruct.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <optional>
#include <thread>

#include "common/localize/local_sfm.h"
#include "common/io/dataset_options.h"
#include "common/io/features_h5.h"
#include "common/io/kapture.h"
#include "common/io/provenance.h"
#include "common/io/text_artifacts.h"
#include "common/util/cli.h"
#include "common/util/error.h"
#include "common/util/logging.h"
#include "common/util/parallel.h"
#include "common/util/progress.h"
#include "common/util/resources.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

// Everything the per-query work reads, loaded once.
struct Context {
  const LocalReconstructOptions* options;
  KaptureDataset dataset;
  std::unique_ptr<H5File> query_file, db_file, matches_file;
  std::unique_ptr<H5File> view_synthesis_file;  // --view-synthesis-features, if given
  std::map<std::string, std::vector<std::string>> shortlists;
  std::map<std::string, Rigid3d> anchors;
  std::map<std::string, DatabaseImage> database;
  std::map<std::string, const Camera*> query_cameras;
  int threads = 1;
  LocalSfmOptions sfm;  // the reconstruction's settings, the same for every query
};

LocalSfmOptions SfmOptionsOf(const LocalReconstructOptions& options) {
  LocalSfmOptions sfm;
  sfm.engine = options.variant == LocalReconstructVariant::kSfmInit ? LocalSfmEngine::kSfmInit
                                                                    : LocalSfmEngine::kSfm;
  sfm.geometry = options.verify.model;
  sfm.colmap = options.colmap;
  sfm.workspace_root = options.workspace_root;
  sfm.keep_workspace = options.keep_workspace;
  sfm.colmap_threads = options.colmap_threads;
  sfm.registrar = options.registrar;
  sfm.pnp = options.rgbd.pnp;
  sfm.min_pnp_inliers = options.min_observations;
  sfm.two_view_tracks = options.two_view_tracks;
  sfm.guided = options.guided;
  sfm.mapper_fallback = options.mapper_fallback;
  sfm.database_pose_sigma_m = options.database_pose_sigma_m;
  sfm.database_pose_sigma_deg = options.database_pose_sigma_deg;
  sfm.mapper_attempts.clear();
  for (const std::string& text : options.mapper_init)
    sfm.mapper_attempts.push_back(ParseMapperInit(text));
  for (const std::string& text : options.mapper_options)
    sfm.mapper_options.push_back(ParseMapperOption(text));
  return sfm;
}

// Step 4 of ReconstructOne: the model's database cameras and the query's registration into
// `rec`; returns the query's status and its message.
std::pair<std::string, std::string> RecordRegistration(const LocalSfmResult& result,
                                                       const std::string& query,
                                                       const LocalReconstructOptions& options,
                                                       nlohmann::json* rec) {
  const std::optional<ColmapModel>& model = result.model;
  if (!model) return {"not_registered", "COLMAP built no model containing the query"};
  (*rec)["points"] = static_cast<int64_t>(model->points.size());
  nlohmann::json cams = nlohmann::json::array();
  for (const auto& [id, image] : model->images) {
    if (image.name == query) continue;
    cams.push_back({{"image", image.name}, {"cam_from_frame", PoseToJson(image.cam_from_world)}});
  }
  (*rec)["database"] = cams;
  (*rec)["images_registered"] = static_cast<int>(cams.size());
  const ColmapImage* registered = model->FindImage(query);
  if (!registered) {
    if (!result.pnp) return {"not_registered", "COLMAP did not register the query"};
    return {"not_registered",
            std::string(options.registrar == QueryRegistrar::kP3p ? ""
                                                                  : "COLMAP did not register "
                                                                    "the query; ") +
                "P3P: " + std::to_string(result.pnp->pose.num_inliers) + " inliers of " +
                std::to_string(result.pnp->correspondences) + " 2D-3D correspondences (" +
                result.pnp->pose.status + ", < --min-observations " +
                std::to_string(options.min_observations) + ")"};
  }
  (*rec)["registered_by"] = result.registered_by.empty() ? "colmap" : result.registered_by;
  int observations = 0;
  const double error = model->MeanReprojectionError(*registered, &observations);
  (*rec)["query"] = {
      {"cam_from_frame", PoseToJson(registered->cam_from_world)},
      {"observations", observations},
      {"reprojection_error_px", std::isfinite(error) ? nlohmann::json(error) : nullptr}};
  if (observations < options.min_observations) {
    return {"not_registered", "the query has only " + std::to_string(observations) +
                                  " triangulated observations (< --min-observations)"};
  }
  return {"registered", ""};
}

// The p3p registrar's attempt as recorded ("pnp", docs/FORMATS.md).
nlohmann::json PnpRecord(const QueryPnp& pnp) {
  auto round = [](const GuidedRound& g) {
    return nlohmann::json{{"inliers_before", g.inliers_before},
                          {"matches", g.matches},
                          {"added", g.added},
                          {"inliers", g.inliers},
                          {"verified_inliers", g.verified_inliers}};
  };
  nlohmann::json rec = {{"status", pnp.pose.status},
                        {"correspondences", pnp.correspondences},
                        {"inliers", pnp.pose.num_inliers},
                        {"iterations", pnp.pose.iterations}};
  if (pnp.direct) rec["direct"] = round(*pnp.direct);
  if (!pnp.guided.empty()) {
    nlohmann::json rounds = nlohmann::json::array();
    for (const GuidedRound& g : pnp.guided) rounds.push_back(round(g));
    rec["guided"] = rounds;
  }
  return rec;
}

// One query's local model (vloc.local_models record, docs/FORMATS.md): selection, matching and
// reconstruction by common/localize/local_sfm.h, then the query's registration. The database
// features come from `db_file`; rerank's verified matches are reused where `matches_file` is
// given (they must index `db_file`'s keypoints).
nlohmann::json ReconstructOne(const Context& ctx, const std::string& query, const H5File& db_file,
                              const H5File* matches_file, const LocalSfmOptions& sfm) {
  const LocalReconstructOptions& options = *ctx.options;
  const bool sfm_init = options.variant == LocalReconstructVariant::kSfmInit;
  WallTimer total;
  nlohmann::json rec = {{"name", query},
                        {"variant", NameOf(LocalReconstructVariants(), options.variant)},
                        {"transitive", options.transitive}};
  nlohmann::json seconds = nlohmann::json::object();
  auto finish = [&](const std::string& status, const std::string& message = "") {
    rec["status"] = status;
    if (!message.empty()) rec["message"] = message;
    seconds["total"] = total.Seconds();
    rec["seconds"] = seconds;
    return rec;
  };
  auto anchor = ctx.anchors.find(query);
  if (anchor == ctx.anchors.end()) return finish("no_anchor", "no anchor pose for this query");

  // 1. Selection.
  LocalSelectionOptions selection;
  selection.top_n = options.top_n;
  selection.radius_m = options.radius_m;
  selection.max_images = options.max_images;
  selection.require_pose = sfm_init;
  selection.max_view_angle_deg = options.max_view_angle_deg;
  selection.spatial_fill = options.spatial_fill;
  std::vector<std::string> images = {query};
  int filled = 0;
  if (auto shortlist = ctx.shortlists.find(query); shortlist != ctx.shortlists.end()) {
    const Eigen::Vector3d anchor_axis =
        anchor->second.rotation.conjugate() * Eigen::Vector3d::UnitZ();
    for (std::string& db :
         SelectLocalImages(shortlist->second, ctx.database, CameraCenter(anchor->second), selection,
                           anchor_axis, &filled))
      images.push_back(std::move(db));
  }
  rec["images_selected"] = static_cast<int>(images.size()) - 1;
  if (filled > 0) rec["images_filled"] = filled;
  if (images.size() < 3)
    return finish("too_few_images", "fewer than 2 database images near the anchor");
  auto query_camera = ctx.query_cameras.find(query);
  if (query_camera == ctx.query_cameras.end() || !query_camera->second)
    return finish("no_camera", "the query's camera model is unknown");

  // 2a. Import features.
  WallTimer phase;
  std::vector<LocalFeatures> features(images.size());
  features[0] = ReadLocalFeatures(*ctx.query_file, query);
  for (size_t i = 1; i < images.size(); ++i) features[i] = ReadLocalFeatures(db_file, images[i]);
  seconds["import"] = phase.Seconds();

  // 2b. Matching: query-database pairs (reused from vloc-rerank when it verified them), then
  // database-database pairs.
  phase.Restart();
  std::vector<const Camera*> cameras = {query_camera->second};
  std::vector<std::optional<Matches>> verified(images.size() - 1);
  for (size_t i = 1; i < images.size(); ++i) {
    cameras.push_back(ctx.database.at(images[i]).camera);
    if (!matches_file || !HasMatches(*matches_file, query, images[i])) continue;
    verified[i - 1] = ReadMatches(*matches_file, query, images[i]);
    // Matches index the keypoints they were made from: others (another extraction) would
    // import arbitrary correspondences.
    const std::vector<int32_t>& m = verified[i - 1]->matches0;
    if (static_cast<int>(m.size()) != features[0].size() ||
        std::any_of(m.begin(), m.end(), [&](int32_t k) { return k >= features[i].size(); }))
      throw FormatError(matches_file->path(),
                        "the matches of " + query + " and " + images[i] +
                            " do not fit their features (" + std::to_string(m.size()) + " for " +
                            std::to_string(features[0].size()) +
                            " query keypoints): made from other features files?");
  }
  LocalMatchOptions matching;
  matching.match = options.match;
  matching.verify = options.verify;
  matching.transitive = options.transitive;
  matching.transitive_min_matches = options.transitive_min_matches;
  matching.min_pair_inliers = options.min_pair_inliers;
  matching.threads = ctx.threads;
  const LocalMatching matched = MatchLocalProblem(features, cameras, std::move(verified), matching);
  rec["query_pairs_verified"] = matched.query_pairs_verified;
  rec["query_pairs_reused"] = matched.query_pairs_reused;
  rec["database_pairs_matched"] = matched.database_pairs_matched;
  rec["database_pairs_verified"] = matched.database_pairs_verified;
  seconds["matching"] = phase.Seconds();
  if (matched.query_pairs_verified == 0)
    return finish("no_query_matches", "no selected image has verified matches with the query");

  // 2c, 3. The COLMAP workspace and the reconstruction.
  LocalProblem problem;
  problem.images = images;
  problem.cameras = cameras;
  problem.features = &features;
  problem.pairs = &matched.pairs;
  const fs::path query_root = RecordsDataDir(ctx.dataset.QueryRoot());
  const fs::path db_root = RecordsDataDir(ctx.dataset.MappingRoot());
  for (size_t i = 0; i < images.size(); ++i) {
    problem.files.push_back((i == 0 ? query_root : db_root) / images[i]);
    problem.poses.push_back(i == 0 ? std::nullopt : ctx.database.at(images[i]).pose);
  }
  const LocalSfmResult result = ReconstructLocalProblem(problem, sfm);
  if (!result.mapper_attempts.empty()) {
    nlohmann::json attempts = nlohmann::json::array();
    for (const MapperAttempt& a : result.mapper_attempts)
      attempts.push_back({{"init", a.init.ToString()},
                          {"status", a.status},
                          {"models", a.models},
                          {"images_registered", a.images_registered},
                          {"seconds", a.seconds}});
    rec["mapper_attempts"] = attempts;
  }
  if (result.mapper_fallback) rec["fallback"] = "sfm";
  if (options.keep_workspace) rec["workspace"] = result.workspace.string();
  seconds["import"] = seconds["import"].get<double>() + result.import_seconds;
  seconds["reconstruction"] = result.reconstruction_seconds;
  if (result.pnp) {
    // Recorded also where a mapper fallback after it failed: the P3P attempt stays visible.
    const QueryPnp& pnp = *result.pnp;
    rec["pnp"] = PnpRecord(pnp);
    seconds["pnp"] = pnp.seconds;  // part of the reconstruction's
  }
  if (sfm_init) rec["points_triangulated"] = result.points_triangulated;
  if (const auto& ba = result.pose_prior_ba) {
    rec["pose_prior_ba"] = {{"ok", ba->ok},
                            {"observations", ba->observations},
                            {"dropped_observations", ba->dropped_observations},
                            {"points_before", ba->points_before},
                            {"points_after", ba->points_after},
                            {"rms_before_px", ba->rms_before_px},
                            {"rms_after_px", ba->rms_after_px},
                            {"median_shift_m", ba->median_shift_m},
                            {"max_shift_m", ba->max_shift_m},
                            {"seconds", ba->seconds}};
    if (!ba->ok) rec["pose_prior_ba"]["message"] = ba->message;
  }
  if (result.status != "ok") return finish(result.status, result.message);

  // 4. The query's registration.
  rec["frame"] = sfm_init && !result.mapper_fallback ? "world" : "model";
  const auto [status, message] = RecordRegistration(result, query, options, &rec);
  return finish(status, message);
}

// The statuses that other database features can change: the selection, the anchor and the
// camera do not depend on them.
bool FeaturesCanChange(const std::string& status) {
  return status == "not_registered" || status == "no_query_matches" ||
         status == "reconstruction_failed" || status == "colmap_error";
}

// ReconstructOne with --database-features; where that registers no query and
// --view-synthesis-features is given, again with those (a retry's record replaces the first
// where it registers the query). Either way the record's "view_synthesis" holds the retry's
// status, the first attempt's and the retry's seconds.
nlohmann::json ReconstructWithRetry(const Context& ctx, const std::string& query) {
  nlohmann::json rec = ReconstructOne(ctx, query, *ctx.db_file, ctx.matches_file.get(), ctx.sfm);
  const std::string first = rec.at("status").get<std::string>();
  if (!ctx.view_synthesis_file || !FeaturesCanChange(first)) return rec;
  LocalSfmOptions sfm = ctx.sfm;
  sfm.workspace_tag = "-vs";
  nlohmann::json retry = ReconstructOne(ctx, query, *ctx.view_synthesis_file, nullptr, sfm);
  const nlohmann::json note = {{"first_status", first},
                               {"status", retry.at("status")},
                               {"first_seconds", rec.at("seconds").at("total")},
                               {"seconds", retry.at("seconds").at("total")}};
  nlohmann::json& kept = retry.at("status") == "registered" ? retry : rec;
  kept["view_synthesis"] = note;
  // The record's seconds are the query's: both attempts.
  kept["seconds"]["total"] =
      note.at("first_seconds").get<double>() + note.at("seconds").get<double>();
  return kept;
}

}  // namespace

const NameTable<LocalReconstructVariant>& LocalReconstructVariants() {
  static const NameTable<LocalReconstructVariant> table = {
      {"sfm", LocalReconstructVariant::kSfm},
      {"sfm-init", LocalReconstructVariant::kSfmInit},
      {"rgbd", LocalReconstructVariant::kRgbd},
      {"global", LocalReconstructVariant::kGlobal}};
  return table;
}

void LocalReconstructOptions::Check() const {
  CheckOption(!dataset.empty() && !pairs.empty() && !query_features.empty() &&
                  !database_features.empty() && !anchor_poses.empty() && !output.empty(),
              "--dataset, --pairs, --query-features, --database-features, --anchor-poses and "
              "--output are required");
  if (variant == LocalReconstructVariant::kRgbd) rgbd.Check();
  CheckOption(view_synthesis_features.empty() || variant == LocalReconstructVariant::kSfm ||
                  variant == LocalReconstructVariant::kSfmInit,
              "--view-synthesis-features goes with --variant sfm or sfm-init");
  CheckOption((match_pictures.empty() && correspondences.empty()) ||
                  variant == LocalReconstructVariant::kRgbd,
              "--match-pictures and --correspondences need --variant rgbd");
  CheckOption((variant == LocalReconstructVariant::kGlobal) == !model.empty(),
              "--model (vloc-triangulate's global model) goes with --variant global, and only "
              "with it");
  if (variant == LocalReconstructVariant::kGlobal) {
    rgbd.pnp.Check();
    CheckOption(model_match.top_k >= 0, "--model-top-k must be >= 0");
    CheckOption(model_match.ratio >= 0, "--model-ratio must be >= 0");
    CheckOption(model_match.checks >= 1, "--model-checks must be >= 1");
    CheckOption(model_match.matching != ModelMatching::kImageMatches ||
                    (model_match.top_k >= 1 && !matches.empty()),
                "--model-matching image-matches needs --model-top-k >= 1 and --matches "
                "(vloc-rerank's verified matches)");
  }
  CheckOption(registrar == QueryRegistrar::kColmap || variant == LocalReconstructVariant::kSfmInit,
              "--registrar p3p or colmap-then-p3p needs --variant sfm-init");
  if (registrar != QueryRegistrar::kColmap) rgbd.pnp.Check();
  guided.Check();
  CheckOption(guided.radius_px == 0 || (variant == LocalReconstructVariant::kSfmInit &&
                                        registrar != QueryRegistrar::kColmap),
              "--guided-matching-px needs --variant sfm-init and --registrar p3p or "
              "colmap-then-p3p (it guides vloc's P3P registrar)");
  CheckOption(guided.direct_ratio == 0 || (variant == LocalReconstructVariant::kSfmInit &&
                                           registrar != QueryRegistrar::kColmap),
              "--direct-matching-ratio needs --variant sfm-init and --registrar p3p or "
              "colmap-then-p3p (it feeds vloc's P3P registrar)");
  CheckOption(!mapper_init.empty(), "--mapper-init needs at least one ANGLE/INLIERS/FORWARD");
  for (const std::string& text : mapper_init) ParseMapperInit(text);
  for (const std::string& text : mapper_options) ParseMapperOption(text);
  CheckOption(!mapper_fallback || variant == LocalReconstructVariant::kSfmInit,
              "--mapper-fallback needs --variant sfm-init");
  CheckOption(std::isfinite(database_pose_sigma_m) && database_pose_sigma_m >= 0 &&
                  std::isfinite(database_pose_sigma_deg) && database_pose_sigma_deg > 0,
              "--database-pose-sigma-m must be >= 0 and --database-pose-sigma-deg > 0");
  CheckOption(database_pose_sigma_m == 0 || (variant == LocalReconstructVariant::kSfmInit &&
                                             registrar == QueryRegistrar::kP3p),
              "--database-pose-sigma-m needs --variant sfm-init --registrar p3p (the query is "
              "registered into the adjusted model, which image_registrator does not see)");
  CheckOption(
      dense_model.empty() ||
          (variant == LocalReconstructVariant::kRgbd && rgbd.matcher == RgbdMatcher::kDense &&
           (dense_layers.size() == 1 || dense_layers.size() == 2)),
      "--dense-model needs --variant rgbd --matcher dense and --dense-layers COARSE[,FINE]");
  if (!dense_model.empty()) dense_network.Check();
  CheckOption(rgbd.warp_rounds == 0 || rgbd.matcher == RgbdMatcher::kDense,
              "--dense-warp-rounds needs --matcher dense");
  CheckOption(top_n >= 1 && max_images >= 2, "--top-n must be >= 1 and --max-images >= 2");
  CheckOption(radius_m > 0, "--radius-m must be > 0");
  CheckOption(max_view_angle_deg >= 0 && max_view_angle_deg <= 180,
              "--max-view-angle-deg must be in [0, 180]");
  CheckOption(spatial_fill >= 0, "--spatial-fill must be >= 0");
  CheckOption(threads >= 0, "--threads must be >= 0");
  CheckOption(colmap_threads == -1 || colmap_threads >= 1, "--colmap-threads must be -1 or >= 1");
  match.Check();
  verify.Check();
}

namespace {

// The SfM and SfM-init options: who registers the query, COLMAP's mapper settings, the
// database-pose priors, the mapper fallback.
void AddSfmOptions(CLI::App& app, LocalReconstructOptions* o) {
  AddNamedOption(app, "--registrar", &o->registrar, QueryRegistrarNames(),
                 "sfm-init: who registers the query into the triangulated model");
  app.add_flag("--two-view-tracks,!--no-two-view-tracks", o->two_view_tracks,
               "sfm-init: triangulate points seen by two database images too (COLMAP drops "
               "them by default)");
  app.add_option("--guided-matching-px", o->guided.radius_px,
                 "sfm-init, p3p registrar: where P3P's pose has too few inliers, match the "
                 "model's points projected at it to the query keypoints within this radius, "
                 "then P3P again (0 = off)")
      ->capture_default_str();
  app.add_option("--guided-min-inliers", o->guided.min_inliers,
                 "guided matching: inliers the pose it starts from needs")
      ->capture_default_str();
  app.add_option("--guided-ratio", o->guided.ratio,
                 "guided matching: ratio test between the two nearest keypoints of a window")
      ->capture_default_str();
  app.add_option("--guided-max-angle", o->guided.max_angle_rad,
                 "guided matching: largest angle between the descriptors matched, radians")
      ->capture_default_str();
  app.add_option("--guided-rounds", o->guided.rounds,
                 "guided matching: rounds at most, each from the last pose")
      ->capture_default_str();
  app.add_option("--direct-matching-ratio", o->guided.direct_ratio,
                 "sfm-init, p3p registrar: where the verified matches give P3P too few "
                 "inliers to guide from, match every query keypoint to the model's points by "
                 "descriptor with this ratio test, then P3P again (0 = off)")
      ->capture_default_str();
  app.add_option("--mapper-init", o->mapper_init,
                 "sfm: the mapper's initial-pair settings per attempt, ANGLE/INLIERS/FORWARD "
                 "(init_min_tri_angle, init_min_num_inliers, init_max_forward_motion); the next "
                 "runs where one builds no model with the query")
      ->capture_default_str();
  app.add_option("--mapper-option", o->mapper_options,
                 "sfm, sfm-init: more of COLMAP's Mapper options, KEY=VALUE (e.g. "
                 "abs_pose_min_num_inliers=15), passed to mapper, point_triangulator and "
                 "image_registrator");
  app.add_option("--database-pose-sigma-m", o->database_pose_sigma_m,
                 "sfm-init: adjust the database poses with the points, each held at its geotag "
                 "by a prior of this sigma (m per axis; 0 = poses fixed)")
      ->capture_default_str();
  app.add_option("--database-pose-sigma-deg", o->database_pose_sigma_deg,
                 "sfm-init with --database-pose-sigma-m: the orientation prior's sigma, degrees")
      ->capture_default_str();
  app.add_flag("--mapper-fallback,!--no-mapper-fallback", o->mapper_fallback,
               "sfm-init: where the known database poses register no query, reconstruct from "
               "scratch (--mapper-init) for vloc-geo-register");
}

// The rgbd variant's depth and dense-matching options.
void AddRgbdOptions(CLI::App& app, LocalReconstructOptions* o) {
  app.add_option("--min-depth-m", o->rgbd.lift.min_depth_m, "rgbd: smallest valid depth, m")
      ->capture_default_str();
  app.add_option("--max-depth-m", o->rgbd.lift.max_depth_m,
                 "rgbd: largest valid depth, m (0 = no limit)")
      ->capture_default_str();
  app.add_option("--depth-png-scale", o->rgbd.lift.png_scale,
                 "rgbd: metres per unit of 16-bit PNG depth maps")
      ->capture_default_str();
  app.add_flag("--mutual,!--no-mutual", o->rgbd.match.mutual,
               "rgbd sparse: mutual nearest neighbours only");
  app.add_option("--dense-coarse-stride-px", o->rgbd.dense.coarse_stride_px,
                 "rgbd dense: coarse grid step (must match the extracted dense features)")
      ->capture_default_str();
  app.add_option("--dense-coarse-width-px", o->rgbd.dense.coarse_width_px,
                 "rgbd dense: coarse region width")
      ->capture_default_str();
  app.add_option("--dense-fine-stride-px", o->rgbd.dense.fine_stride_px,
                 "rgbd dense: fine grid step")
      ->capture_default_str();
  app.add_option("--dense-fine-width-px", o->rgbd.dense.fine_width_px,
                 "rgbd dense: fine region width")
      ->capture_default_str();
  app.add_option("--dense-contrast", o->rgbd.dense.min_contrast,
                 "rgbd dense: mean gradient below which a fine region is not described")
      ->capture_default_str();
  app.add_option("--dense-min-similarity", o->rgbd.dense.min_coarse_similarity,
                 "rgbd dense: coarse matches below this cosine similarity are dropped")
      ->capture_default_str();
  app.add_option("--dense-fine-radius-px", o->rgbd.dense.fine_radius_px,
                 "rgbd dense: fine search window half-size around a coarse match (0 = the coarse "
                 "stride)")
      ->capture_default_str();
  app.add_option("--dense-warp-rounds", o->rgbd.warp_rounds,
                 "rgbd dense: rounds of pose refinement with the database image warped "
                 "into the query at the candidate's pose (0 = off)")
      ->capture_default_str();
  app.add_option("--dense-warp-radius-px", o->rgbd.warp_radius_px,
                 "rgbd dense RootSIFT: search radius around each query cell in the warp, px "
                 "(later rounds: half, at least 2)")
      ->capture_default_str();
  app.add_option("--dense-model", o->dense_model,
                 "rgbd dense: a network (ONNX, ...) whose two feature maps replace dense RootSIFT");
  app.add_option("--dense-layers", o->dense_layers,
                 "rgbd dense: COARSE,FINE output layer names (COARSE alone: the fine level is "
                 "dense RootSIFT)")
      ->delimiter(',');
  app.add_option("--dense-max-image-side", o->dense_network.max_image_side,
                 "rgbd dense network: downscale its input to this longer side (0 = no)")
      ->capture_default_str();
  app.add_flag("--dense-bgr", o->dense_network.bgr, "rgbd dense network: feed B, G, R");
}

}  // namespace

void AddLocalReconstructOptions(CLI::App& app, LocalReconstructOptions* o) {
  app.add_option("--dataset", o->dataset, "dataset root")->required();
  AddDatasetPartOptions(app, &o->parts);
  app.add_option("--pairs", o->pairs, "re-ranked shortlist (vloc-rerank)")->required();
  app.add_option("--query-features", o->query_features, "query local features")->required();
  app.add_option("--database-features", o->database_features, "database local features")
      ->required();
  app.add_option("--matches", o->matches, "verified query matches (vloc-rerank)");
  app.add_option("--view-synthesis-features", o->view_synthesis_features,
                 "sfm, sfm-init: database features of affine-simulated views (chunklet-sift): "
                 "where a query registers with none of --database-features, its local problem "
                 "is rebuilt with these");
  app.add_option("--anchor-poses", o->anchor_poses, "SR or NN poses: where to look")->required();
  app.add_option("--output,-o", o->output, "local models (JSON lines)")->required();
  AddNamedOption(app, "--variant", &o->variant, LocalReconstructVariants(),
                 "SfM from scratch, SfM with the database poses fixed, PnP on RGB-D depth, or "
                 "direct 2D-3D matching to a global model");
  app.add_option("--model", o->model, "global: the model (vloc-triangulate)");
  AddNamedOption(app, "--model-matching", &o->model_match.matching, ModelMatchingNames(),
                 "global: the query's descriptors to the points' (3D-direct), or its verified "
                 "matches with the top-K images lifted to their points (hloc's localize_sfm)");
  app.add_option("--model-top-k", o->model_match.top_k,
                 "global: match only to the points seen by the top-K shortlisted images (0 = "
                 "every point)")
      ->capture_default_str();
  app.add_option("--model-ratio", o->model_match.ratio,
                 "global: Lowe's ratio of the 2D-3D matches (0 = off)")
      ->capture_default_str();
  app.add_option("--model-checks", o->model_match.checks,
                 "global: FLANN leaves visited per query descriptor")
      ->capture_default_str();
  app.add_option("--model-index", o->model_index,
                 "global, every point: the saved search index, loaded when it fits the model, "
                 "else built and saved there (default <model>.flann; none: never saved)");
  app.add_option("--poses", o->poses, "rgbd: best poses (default <output stem>.poses.txt)");
  app.add_option("--match-pictures", o->match_pictures,
                 "rgbd: folder for a picture of the chosen candidate's matches per query");
  app.add_option("--correspondences", o->correspondences,
                 "rgbd: folder for every candidate's lifted correspondences, a text file per "
                 "query (bench/localize/correspondence_error.py)");
  AddNamedOption(app, "--matcher", &o->rgbd.matcher, RgbdMatcherNames(),
                 "rgbd: local features with mutual NN, or coarse-to-fine dense RootSIFT");
  app.add_option("--pose-candidates", o->rgbd.candidates,
                 "rgbd: re-ranked database images posed per query")
      ->capture_default_str();
  app.add_option("--min-pnp-inliers", o->rgbd.min_inliers,
                 "rgbd: PnP inliers for a usable candidate")
      ->capture_default_str();
  AddSfmOptions(app, o);
  AddNamedOption(app, "--pnp-solver", &o->rgbd.pnp.solver, PnpSolverNames(),
                 "rgbd, sfm-init p3p: vloc's P3P-LO-RANSAC or OpenCV's USAC");
  app.add_option("--pnp-threshold-px", o->rgbd.pnp.max_error_px,
                 "rgbd, sfm-init p3p: PnP inlier threshold, reprojection error in px")
      ->capture_default_str();
  app.add_option("--pnp-refine-cauchy-px", o->rgbd.pnp.refine_cauchy_px,
                 "rgbd, sfm-init p3p: refine with a Cauchy loss at this scale, px (0 = Huber at "
                 "the threshold)")
      ->capture_default_str();
  app.add_option("--pnp-max-iterations", o->rgbd.pnp.max_iterations,
                 "rgbd, sfm-init p3p: P3P samples at most")
      ->capture_default_str();
  app.add_option("--pnp-confidence", o->rgbd.pnp.confidence,
                 "rgbd, sfm-init p3p: RANSAC confidence")
      ->capture_default_str();
  AddRgbdOptions(app, o);
  app.add_flag("--transitive", o->transitive, "match database pairs only via the query");
  app.add_option("--transitive-min-matches", o->transitive_min_matches,
                 "query matches each image of a database pair needs (--transitive)")
      ->capture_default_str();
  app.add_option("--top-n", o->top_n, "shortlist entries considered")->capture_default_str();
  app.add_option("--radius-m", o->radius_m, "selection radius around the anchor, m")
      ->capture_default_str();
  app.add_option("--max-images", o->max_images, "database images per local model")
      ->capture_default_str();
  app.add_option("--max-view-angle-deg", o->max_view_angle_deg,
                 "leave out database images of known orientation looking more than this away "
                 "from the anchor pose (0 = any)")
      ->capture_default_str();
  app.add_option("--spatial-fill", o->spatial_fill,
                 "where the shortlist gives fewer database images near the anchor than this, "
                 "add the database's nearest others (same radius and view angle) up to it "
                 "(0 = off)")
      ->capture_default_str();
  app.add_option("--min-pair-inliers", o->min_pair_inliers, "inliers to import a pair")
      ->capture_default_str();
  app.add_option("--min-observations", o->min_observations,
                 "2D-3D inliers to accept the query's registration")
      ->capture_default_str();
  AddNamedOption(app, "--geometry", &o->verify.model, GeometryModelNames(),
                 "two-view geometry verified");
  app.add_option("--threshold-px", o->verify.threshold_px, "verification threshold, px")
      ->capture_default_str();
  app.add_option("--max-iterations", o->verify.max_iterations, "RANSAC iterations")
      ->capture_default_str();
  app.add_option("--confidence", o->verify.confidence, "RANSAC confidence")->capture_default_str();
  app.add_option("--ratio", o->match.ratio, "Lowe's ratio (0 = off)")->capture_default_str();
  app.add_option("--colmap", o->colmap, "the colmap executable")->capture_default_str();
  app.add_option("--workspace-root", o->workspace_root, "where workspaces are made");
  app.add_flag("--keep-workspace", o->keep_workspace, "keep each query's COLMAP workspace");
  app.add_option("--threads", o->threads, "matching threads (0 = all cores)")
      ->capture_default_str();
  app.add_option("--colmap-threads", o->colmap_threads,
                 "COLMAP threads (1 = reproducible; -1 = all cores)")
      ->capture_default_str();
  AddShardOption(app, &o->shard);
  app.add_flag("--overwrite", o->overwrite, "recompute queries already in the output");
}

int RunLocalReconstruct(LocalReconstructOptions options, const nlohmann::json& resolved_options) {
  if (options.variant == LocalReconstructVariant::kRgbd) {
    // The ratio option is shared with the sfm variants' matcher.
    options.rgbd.match.ratio = options.match.ratio;
    return RunRgbdLocalize(options, resolved_options);
  }
  if (options.variant == LocalReconstructVariant::kGlobal)
    return RunGlobalLocalize(options, resolved_options);
  Provenance provenance("vloc-local-reconstruct", resolved_options);
  CheckColmap(options.colmap);
  if (const int stale = RemoveStaleWorkspaces(
          options.workspace_root.empty() ? fs::temp_directory_path() : options.workspace_root)) {
    VLOC_LOG(Info) << "removed " << stale << " workspaces left by killed runs";
  }
  Context c;
  c.options = &options;
  c.threads = ResolveThreads(options.threads);
  c.sfm = SfmOptionsOf(options);
  c.dataset = ReadKaptureDataset(options.dataset, options.parts);
  if (!c.dataset.query) throw Error(options.dataset.string() + ": dataset has no query part");
  c.dataset.mapping.RefusePanoramas();
  c.dataset.query->RefusePanoramas();
  c.query_file =
      std::make_unique<H5File>(OpenFeatureFile(options.query_features, kLocalFeaturesFormat));
  c.db_file =
      std::make_unique<H5File>(OpenFeatureFile(options.database_features, kLocalFeaturesFormat));
  if (!options.matches.empty())
    c.matches_file = std::make_unique<H5File>(OpenFeatureFile(options.matches, kMatchesFormat));
  if (!options.view_synthesis_features.empty())
    c.view_synthesis_file = std::make_unique<H5File>(
        OpenFeatureFile(options.view_synthesis_features, kLocalFeaturesFormat));
  for (const RetrievalPair& p : ReadPairs(options.pairs))
    c.shortlists[p.query].push_back(p.database);
  for (const NamedPose& p : ReadPoses(options.anchor_poses)) c.anchors[p.name] = p.cam_from_world;
  c.query_cameras = c.dataset.query->CamerasByImage();
  const Kapture& mapping = c.dataset.mapping;
  const auto db_cameras = mapping.CamerasByImage();
  for (const KaptureRecord& r : mapping.records_camera) {
    DatabaseImage d;
    d.pose = mapping.SensorFromWorld(r.timestamp, r.device_id);
    if (auto p = PositionOfImage(mapping, r, c.dataset.geo_origin)) d.position = p->local;
    d.camera = db_cameras.at(r.path);
    c.database[r.path] = d;
  }
  std::vector<std::string> all = ListLocalFeatureImages(*c.query_file);
  std::sort(all.begin(), all.end());
  const std::vector<std::string> queries = SelectShard(all, options.shard);
  const fs::path output = ShardedPath(options.output.string(), options.shard);
  JsonLinesWriter out(output, kLocalModelsFormat, !options.overwrite);
  const std::vector<std::string> todo = out.Pending(queries);
  VLOC_LOG(Info) << NameOf(LocalReconstructVariants(), options.variant)
                 << (options.transitive ? " +trans" : "") << " for " << todo.size() << " queries";
  Progress progress("local-reconstruct", todo.size());
  std::map<std::string, int> status_counts;
  std::map<std::string, double> phase_totals;
  int view_synthesis_retries = 0, view_synthesis_registered = 0;
  for (const std::string& q : todo) {
    const nlohmann::json rec = ReconstructWithRetry(c, q);
    if (rec.contains("view_synthesis")) {
      ++view_synthesis_retries;
      if (rec.at("status") == "registered") ++view_synthesis_registered;
    }
    status_counts[rec.at("status").get<std::string>()]++;
    for (const auto& [phase, s] : rec.at("seconds").items()) phase_totals[phase] += s.get<double>();
    out.Append(rec);
    progress.Tick();
  }
  progress.Finish();
  if (!todo.empty() && status_counts["colmap_error"] == static_cast<int>(todo.size())) {
    // The records stay in the .partial file for inspection; no output appears.
    throw Error("COLMAP failed on all " + std::to_string(todo.size()) + " queries (messages in " +
                PartialPath(output).string() + "); is the colmap binary working?");
  }
  out.Commit();
  provenance.AddInput(options.pairs);
  provenance.AddInput(options.anchor_poses);
  provenance.AddOutput(output);
  provenance.SetCount("queries", static_cast<int64_t>(queries.size()));
  provenance.SetCount("computed", static_cast<int64_t>(todo.size()));
  for (const auto& [status, n] : status_counts) provenance.SetCount("queries_" + status, n);
  if (c.view_synthesis_file) {
    provenance.AddInput(options.view_synthesis_features);
    provenance.SetCount("view_synthesis_retries", view_synthesis_retries);
    provenance.SetCount("view_synthesis_registered", view_synthesis_registered);
  }
  for (const auto& [phase, s] : phase_totals) provenance.AddPhaseSeconds(phase, s);
  provenance.WriteFor(output);
  VLOC_LOG(Info) << queries.size() << " queries: " << status_counts["registered"] << " registered; "
                 << (todo.empty() ? 0.0 : phase_totals["total"] / todo.size()) << " s per query";
  return kExitOk;
}

}  // namespace vloc
