#include "stages/local_reconstruct/local_reconstruct.h"

#include <cerrno>
#include <csignal>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <map>
#include <optional>
#include <set>
#include <thread>

#include "common/colmap/colmap.h"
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

struct DatabaseImage {
  std::optional<Rigid3d> pose;              // cam_from_world, if known
  std::optional<Eigen::Vector3d> position;  // camera centre or geotag, world frame
  const Camera* camera = nullptr;
};

// Everything the per-query work reads, loaded once.
struct Context {
  const LocalReconstructOptions* options;
  KaptureDataset dataset;
  std::unique_ptr<H5File> query_file, db_file, matches_file;
  std::map<std::string, std::vector<std::string>> shortlists;
  std::map<std::string, Rigid3d> anchors;
  std::map<std::string, DatabaseImage> database;
  std::map<std::string, const Camera*> query_cameras;
  ColmapRun colmap;
  int threads = 1;
};

std::string HostTag() {
  char host[256] = {0};
  if (gethostname(host, sizeof(host) - 1) != 0) return "host";
  std::string tag;
  for (const char* c = host; *c != 0; ++c)
    tag += std::isalnum(static_cast<unsigned char>(*c)) ? *c : '_';
  return tag;
}

// "vloc-lr-<host>-<pid>-<query>": the host and pid say whose workspace it is.
std::string WorkspaceName(const std::string& query) {
  std::string s = "vloc-lr-" + HostTag() + "-" + std::to_string(getpid()) + "-";
  for (char c : query) s += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
  return s;
}

// Removes the workspaces that a killed run of this host left under `root` (their process is
// gone); a live run's workspaces are left alone. Returns how many were removed.
int RemoveStaleWorkspaces(const fs::path& root) {
  const std::string prefix = "vloc-lr-" + HostTag() + "-";
  int removed = 0;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(root, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(prefix, 0) != 0 || !entry.is_directory(ec)) continue;
    const std::string rest = name.substr(prefix.size());
    const size_t dash = rest.find('-');
    if (dash == std::string::npos || dash == 0) continue;
    pid_t pid = 0;
    try {
      pid = static_cast<pid_t>(std::stol(rest.substr(0, dash)));
    } catch (const std::exception&) {
      continue;
    }
    if (pid == getpid() || kill(pid, 0) == 0 || errno != ESRCH) continue;
    fs::remove_all(entry.path(), ec);
    if (!ec) ++removed;
  }
  return removed;
}

struct PairMatches {
  int a = 0, b = 0;  // indices into the image list (0 = query)
  Matches inliers;
  int num_inliers = 0;
  bool reused = false;  // verified by vloc-rerank, read from --matches
};

std::vector<std::string> ColmapMapperFlags(int threads) {
  return {"--Mapper.ba_refine_focal_length",
          "0",
          "--Mapper.ba_refine_principal_point",
          "0",
          "--Mapper.ba_refine_extra_params",
          "0",
          "--Mapper.num_threads",
          std::to_string(threads)};
}

nlohmann::json ReconstructOne(const Context& c, const std::string& query) {
  const LocalReconstructOptions& o = *c.options;
  WallTimer total;
  nlohmann::json rec = {{"name", query}, {"variant", o.variant}, {"transitive", o.transitive}};
  nlohmann::json seconds = nlohmann::json::object();
  auto finish = [&](const std::string& status, const std::string& message = "") {
    rec["status"] = status;
    if (!message.empty()) rec["message"] = message;
    seconds["total"] = total.Seconds();
    rec["seconds"] = seconds;
    return rec;
  };
  auto anchor = c.anchors.find(query);
  if (anchor == c.anchors.end()) return finish("no_anchor", "no anchor pose for this query");
  const Eigen::Vector3d centre = CameraCenter(anchor->second);

  // 1. Selection.
  std::vector<std::string> images = {query};
  auto sl = c.shortlists.find(query);
  if (sl != c.shortlists.end()) {
    int considered = 0;
    for (const std::string& db : sl->second) {
      if (considered++ >= o.top_n || static_cast<int>(images.size()) > o.max_images) break;
      auto d = c.database.find(db);
      if (d == c.database.end() || !d->second.position || !d->second.camera) continue;
      if (o.variant == "sfm-init" && !d->second.pose) continue;
      if ((d->second.position->head<2>() - centre.head<2>()).norm() > o.radius_m) continue;
      images.push_back(db);
    }
  }
  rec["images_selected"] = static_cast<int>(images.size()) - 1;
  if (images.size() < 3)
    return finish("too_few_images", "fewer than 2 database images near the anchor");
  const Camera* query_camera = nullptr;
  if (auto qc = c.query_cameras.find(query); qc != c.query_cameras.end()) query_camera = qc->second;
  if (!query_camera) return finish("no_camera", "the query's camera model is unknown");

  // 2a. Import features.
  WallTimer phase;
  std::vector<LocalFeatures> features(images.size());
  features[0] = ReadLocalFeatures(*c.query_file, query);
  for (size_t i = 1; i < images.size(); ++i) features[i] = ReadLocalFeatures(*c.db_file, images[i]);
  seconds["import"] = phase.Seconds();

  // 2b. Matching: query-database pairs (reused from vloc-rerank when it verified them), then
  // database-database pairs.
  phase.Restart();
  auto camera_of = [&](size_t i) {
    return i == 0 ? query_camera : c.database.at(images[i]).camera;
  };
  std::vector<PairMatches> pairs;
  std::vector<PairMatches> query_pairs(images.size() - 1);
  int reused = 0;
  for (size_t i = 1; i < images.size(); ++i) {
    query_pairs[i - 1].a = 0, query_pairs[i - 1].b = static_cast<int>(i);
    if (c.matches_file && HasMatches(*c.matches_file, query, images[i])) {
      query_pairs[i - 1].inliers = ReadMatches(*c.matches_file, query, images[i]);
      query_pairs[i - 1].num_inliers = query_pairs[i - 1].inliers.NumMatches();
      query_pairs[i - 1].reused = true;
      ++reused;
    }
  }
  {
    const QueryMatcher qm(features[0].descriptors, o.match);
    ParallelFor(static_cast<int>(query_pairs.size()), c.threads, [&](int k) {
      PairMatches& p = query_pairs[k];
      if (p.reused) return;
      const VerifyResult v = VerifyMatches(features[0].keypoints, features[p.b].keypoints,
                                           qm.Match(features[p.b].descriptors), camera_of(0),
                                           camera_of(p.b), o.verify);
      p.inliers = v.inliers;
      p.num_inliers = v.num_inliers;
    });
  }
  std::vector<std::pair<int, int>> db_pairs;
  for (size_t i = 1; i < images.size(); ++i) {
    for (size_t j = i + 1; j < images.size(); ++j) {
      if (o.transitive && (query_pairs[i - 1].num_inliers < o.transitive_min_matches ||
                           query_pairs[j - 1].num_inliers < o.transitive_min_matches))
        continue;
      db_pairs.emplace_back(static_cast<int>(i), static_cast<int>(j));
    }
  }
  {
    // Index each database image once (as the query in vloc-rerank) and match its later partners.
    std::vector<PairMatches> results(db_pairs.size());
    std::map<int, std::vector<int>> by_first;
    for (size_t k = 0; k < db_pairs.size(); ++k)
      by_first[db_pairs[k].first].push_back(static_cast<int>(k));
    std::vector<int> firsts;
    for (const auto& [i, ks] : by_first) firsts.push_back(i);
    ParallelFor(static_cast<int>(firsts.size()), c.threads, [&](int f) {
      const int i = firsts[f];
      const QueryMatcher m(features[i].descriptors, o.match);
      for (int k : by_first.at(i)) {
        const int j = db_pairs[k].second;
        const VerifyResult v =
            VerifyMatches(features[i].keypoints, features[j].keypoints,
                          m.Match(features[j].descriptors), camera_of(i), camera_of(j), o.verify);
        results[k] = {i, j, v.inliers, v.num_inliers};
      }
    });
    for (PairMatches& p : query_pairs)
      if (p.num_inliers >= o.min_pair_inliers) pairs.push_back(std::move(p));
    const int query_links = static_cast<int>(pairs.size());
    for (PairMatches& p : results)
      if (p.num_inliers >= o.min_pair_inliers) pairs.push_back(std::move(p));
    rec["query_pairs_verified"] = query_links;
    rec["query_pairs_reused"] = reused;
    rec["database_pairs_matched"] = static_cast<int>(db_pairs.size());
    rec["database_pairs_verified"] = static_cast<int>(pairs.size()) - query_links;
    if (query_links == 0) {
      seconds["matching"] = phase.Seconds();
      return finish("no_query_matches", "no selected image has verified matches with the query");
    }
  }
  seconds["matching"] = phase.Seconds();

  // 2c. The COLMAP workspace.
  phase.Restart();
  const fs::path root = o.workspace_root.empty() ? fs::temp_directory_path() : o.workspace_root;
  const fs::path ws = root / WorkspaceName(query);
  fs::remove_all(ws);
  fs::create_directories(ws / "images");
  struct Cleanup {
    fs::path dir;
    bool keep;
    ~Cleanup() {
      std::error_code ec;
      if (!keep) fs::remove_all(dir, ec);
    }
  } cleanup{ws, o.keep_workspace};
  if (o.keep_workspace) rec["workspace"] = ws.string();
  const fs::path query_root = RecordsDataDir(c.dataset.QueryRoot());
  const fs::path db_root = RecordsDataDir(c.dataset.MappingRoot());
  std::vector<int> ids(images.size());
  ColmapModel input;
  {
    ColmapDatabase db(ws / "database.db");
    db.Begin();
    for (size_t i = 0; i < images.size(); ++i) {
      const fs::path link = ws / "images" / images[i];
      fs::create_directories(link.parent_path());
      std::error_code ec;
      fs::create_symlink(fs::absolute((i == 0 ? query_root : db_root) / images[i]), link, ec);
      const int cam = db.AddCamera(*camera_of(i));
      ids[i] = db.AddImage(images[i], cam);
      db.AddKeypoints(ids[i], features[i]);
      if (i > 0 && o.variant == "sfm-init") {
        input.cameras[cam] = *camera_of(i);
        ColmapImage im;
        im.image_id = ids[i], im.camera_id = cam, im.name = images[i];
        im.cam_from_world = *c.database.at(images[i]).pose;
        input.images[ids[i]] = im;
      }
    }
    const TwoViewConfig config =
        o.verify.model == GeometryModel::kEssential    ? TwoViewConfig::kCalibrated
        : o.verify.model == GeometryModel::kHomography ? TwoViewConfig::kPlanar
                                                       : TwoViewConfig::kUncalibrated;
    for (const PairMatches& p : pairs)
      db.AddMatches(ids[p.a], ids[p.b], p.inliers.matches0, true, config);
    db.Commit();
  }
  if (o.variant == "sfm-init") WriteColmapModelText(ws / "input", input);
  seconds["import"] = seconds["import"].get<double>() + phase.Seconds();

  // 3. Reconstruction.
  phase.Restart();
  ColmapRun run = c.colmap;
  run.log = ws / "colmap.log";
  const std::string database = (ws / "database.db").string(), image_path = (ws / "images").string();
  std::string message;
  std::optional<ColmapModel> model;
  auto with_flags = [&](std::vector<std::string> args) {
    for (const std::string& f : ColmapMapperFlags(o.colmap_threads)) args.push_back(f);
    return args;
  };
  if (o.variant == "sfm-init") {
    fs::create_directories(ws / "triangulated");
    fs::create_directories(ws / "registered");
    if (RunColmap(
            run, "point_triangulator",
            with_flags({"--database_path", database, "--image_path", image_path, "--input_path",
                        (ws / "input").string(), "--output_path", (ws / "triangulated").string()}),
            &message) != 0 ||
        RunColmap(
            run, "image_registrator",
            with_flags({"--database_path", database, "--input_path", (ws / "triangulated").string(),
                        "--output_path", (ws / "registered").string()}),
            &message) != 0) {
      seconds["reconstruction"] = phase.Seconds();
      return finish("colmap_error", message);
    }
    model = ReadColmapModelAnyFormat(run, ws / "registered");
  } else {
    fs::create_directories(ws / "sparse");
    if (RunColmap(
            run, "mapper",
            // A local model has ~10-20 images: COLMAP's default minimum model size (10)
            // would discard most of them.
            with_flags({"--database_path", database, "--image_path", image_path, "--output_path",
                        (ws / "sparse").string(), "--Mapper.min_model_size", "3"}),
            &message) != 0) {
      seconds["reconstruction"] = phase.Seconds();
      // COLMAP 3.8's mapper exits 1 when it finds no initial pair: a failed reconstruction
      // (the query falls back), not a broken tool.
      const bool no_model = message.find("failed to create sparse model") != std::string::npos;
      return finish(no_model ? "reconstruction_failed" : "colmap_error", message);
    }
    // Models sparse/0, sparse/1, ...: the largest one that contains the query.
    for (const auto& entry : fs::directory_iterator(ws / "sparse")) {
      if (!entry.is_directory() ||
          entry.path().filename().string().find("_txt") != std::string::npos)
        continue;
      ColmapModel m = ReadColmapModelAnyFormat(run, entry.path());
      if (m.FindImage(query) && (!model || m.images.size() > model->images.size()))
        model = std::move(m);
    }
  }
  seconds["reconstruction"] = phase.Seconds();
  rec["frame"] = o.variant == "sfm-init" ? "world" : "model";
  if (!model) return finish("not_registered", "COLMAP built no model containing the query");
  rec["points"] = static_cast<int64_t>(model->points.size());
  nlohmann::json cams = nlohmann::json::array();
  for (const auto& [id, im] : model->images) {
    if (im.name == query) continue;
    cams.push_back({{"image", im.name}, {"cam_from_frame", PoseToJson(im.cam_from_world)}});
  }
  rec["database"] = cams;
  rec["images_registered"] = static_cast<int>(cams.size());
  const ColmapImage* q = model->FindImage(query);
  if (!q) return finish("not_registered", "COLMAP did not register the query");
  int observations = 0;
  const double error = model->MeanReprojectionError(*q, &observations);
  rec["query"] = {
      {"cam_from_frame", PoseToJson(q->cam_from_world)},
      {"observations", observations},
      {"reprojection_error_px", std::isfinite(error) ? nlohmann::json(error) : nullptr}};
  if (observations < o.min_observations) {
    return finish("not_registered", "the query has only " + std::to_string(observations) +
                                        " triangulated observations (< --min-observations)");
  }
  return finish("registered");
}

}  // namespace

void LocalReconstructOptions::Check() const {
  CheckOption(!dataset.empty() && !pairs.empty() && !query_features.empty() &&
                  !database_features.empty() && !anchor_poses.empty() && !output.empty(),
              "--dataset, --pairs, --query-features, --database-features, --anchor-poses and "
              "--output are required");
  CheckOption(variant == "sfm" || variant == "sfm-init" || variant == "rgbd",
              "--variant must be sfm, sfm-init or rgbd");
  if (variant == "rgbd") rgbd.Check();
  CheckOption(dense_model.empty() || (variant == "rgbd" && rgbd.matcher == RgbdMatcher::kDense &&
                                      dense_layers.size() == 2),
              "--dense-model needs --variant rgbd --matcher dense and --dense-layers COARSE,FINE");
  if (!dense_model.empty()) dense_network.Check();
  CheckOption(top_n >= 1 && max_images >= 2, "--top-n must be >= 1 and --max-images >= 2");
  CheckOption(radius_m > 0, "--radius-m must be > 0");
  CheckOption(threads >= 0, "--threads must be >= 0");
  CheckOption(colmap_threads == -1 || colmap_threads >= 1, "--colmap-threads must be -1 or >= 1");
  GeometryModelFromName(geometry);
  match.Check();
  verify.Check();
}

void AddLocalReconstructOptions(CLI::App& app, LocalReconstructOptions* o) {
  app.add_option("--dataset", o->dataset, "dataset root")->required();
  app.add_option("--pairs", o->pairs, "re-ranked shortlist (vloc-rerank)")->required();
  app.add_option("--query-features", o->query_features, "query local features")->required();
  app.add_option("--database-features", o->database_features, "database local features")
      ->required();
  app.add_option("--matches", o->matches, "verified query matches (vloc-rerank)");
  app.add_option("--anchor-poses", o->anchor_poses, "SR or NN poses: where to look")->required();
  app.add_option("--output,-o", o->output, "local models (JSON lines)")->required();
  app.add_option("--variant", o->variant, "sfm | sfm-init")->capture_default_str();
  app.add_option("--poses", o->poses, "rgbd: best poses (default <output stem>.poses.txt)");
  app.add_option("--match-pictures", o->match_pictures,
                 "rgbd: folder for a picture of the chosen candidate's matches per query");
  app.add_option_function<std::string>(
         "--matcher", [o](const std::string& v) { o->rgbd.matcher = RgbdMatcherFromName(v); },
         "rgbd: sparse (local features, mutual NN) | dense (coarse-to-fine dense RootSIFT)")
      ->default_str("sparse");
  app.add_option("--pose-candidates", o->rgbd.candidates,
                 "rgbd: re-ranked database images posed per query")
      ->capture_default_str();
  app.add_option("--min-pnp-inliers", o->rgbd.min_inliers,
                 "rgbd: PnP inliers for a usable candidate")
      ->capture_default_str();
  app.add_option("--pnp-solver", o->rgbd.pnp.solver, "rgbd: lo-ransac (vloc) | usac (OpenCV)")
      ->capture_default_str();
  app.add_option("--pnp-threshold-px", o->rgbd.pnp.max_error_px,
                 "rgbd: PnP inlier threshold, reprojection error in px")
      ->capture_default_str();
  app.add_option("--pnp-max-iterations", o->rgbd.pnp.max_iterations, "rgbd: P3P samples at most")
      ->capture_default_str();
  app.add_option("--pnp-confidence", o->rgbd.pnp.confidence, "rgbd: RANSAC confidence")
      ->capture_default_str();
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
  app.add_option("--dense-model", o->dense_model,
                 "rgbd dense: a network (ONNX, ...) whose two feature maps replace dense RootSIFT");
  app.add_option("--dense-layers", o->dense_layers, "rgbd dense: COARSE,FINE output layer names")
      ->delimiter(',');
  app.add_option("--dense-max-image-side", o->dense_network.max_image_side,
                 "rgbd dense network: downscale its input to this longer side (0 = no)")
      ->capture_default_str();
  app.add_flag("--dense-bgr", o->dense_network.bgr, "rgbd dense network: feed B, G, R");
  app.add_flag("--transitive", o->transitive, "match database pairs only via the query");
  app.add_option("--transitive-min-matches", o->transitive_min_matches,
                 "query matches each image of a database pair needs (--transitive)")
      ->capture_default_str();
  app.add_option("--top-n", o->top_n, "shortlist entries considered")->capture_default_str();
  app.add_option("--radius-m", o->radius_m, "selection radius around the anchor, m")
      ->capture_default_str();
  app.add_option("--max-images", o->max_images, "database images per local model")
      ->capture_default_str();
  app.add_option("--min-pair-inliers", o->min_pair_inliers, "inliers to import a pair")
      ->capture_default_str();
  app.add_option("--min-observations", o->min_observations,
                 "2D-3D inliers to accept the query's registration")
      ->capture_default_str();
  app.add_option("--geometry", o->geometry, "homography | fundamental | essential")
      ->capture_default_str();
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
  if (options.variant == "rgbd") {
    // The ratio option is shared with the sfm variants' matcher.
    options.rgbd.match.ratio = options.match.ratio;
    return RunRgbdLocalize(options, resolved_options);
  }
  options.verify.model = GeometryModelFromName(options.geometry);
  Provenance provenance("vloc-local-reconstruct", resolved_options);
  CheckColmap(options.colmap);
  if (const int stale = RemoveStaleWorkspaces(
          options.workspace_root.empty() ? fs::temp_directory_path() : options.workspace_root)) {
    VLOC_LOG(Info) << "removed " << stale << " workspaces left by killed runs";
  }
  Context c;
  c.options = &options;
  c.colmap.executable = options.colmap;
  c.threads =
      options.threads > 0 ? options.threads : std::max(1u, std::thread::hardware_concurrency());
  c.dataset = ReadKaptureDataset(options.dataset);
  if (!c.dataset.query) throw Error(options.dataset.string() + ": dataset has no query part");
  c.query_file =
      std::make_unique<H5File>(OpenFeatureFile(options.query_features, kLocalFeaturesFormat));
  c.db_file =
      std::make_unique<H5File>(OpenFeatureFile(options.database_features, kLocalFeaturesFormat));
  if (!options.matches.empty())
    c.matches_file = std::make_unique<H5File>(OpenFeatureFile(options.matches, kMatchesFormat));
  for (const RetrievalPair& p : ReadPairs(options.pairs))
    c.shortlists[p.query].push_back(p.database);
  for (const NamedPose& p : ReadPoses(options.anchor_poses)) c.anchors[p.name] = p.cam_from_world;
  c.query_cameras = c.dataset.query->CamerasByImage();
  const Kapture& mapping = c.dataset.mapping;
  const auto db_cameras = mapping.CamerasByImage();
  for (const KaptureRecord& r : mapping.records_camera) {
    DatabaseImage d;
    d.pose = mapping.SensorFromWorld(r.timestamp, r.device_id);
    if (d.pose) {
      d.position = CameraCenter(*d.pose);
    } else if (const KaptureGnssRecord* g = mapping.GnssForImage(r); g && c.dataset.geo_origin) {
      d.position = c.dataset.geo_origin->LocalFromWgs84({g->y, g->x, g->z});
    }
    d.camera = db_cameras.at(r.path);
    c.database[r.path] = d;
  }
  std::vector<std::string> all = ListLocalFeatureImages(*c.query_file);
  std::sort(all.begin(), all.end());
  const std::vector<std::string> queries = SelectShard(all, options.shard);
  const fs::path output = ShardedPath(options.output.string(), options.shard);
  JsonLinesWriter out(output, kLocalModelsFormat, !options.overwrite);
  const std::vector<std::string> todo = out.Pending(queries);
  VLOC_LOG(Info) << options.variant << (options.transitive ? " +trans" : "") << " for "
                 << todo.size() << " queries";
  Progress progress("local-reconstruct", todo.size());
  std::map<std::string, int> status_counts;
  std::map<std::string, double> phase_totals;
  for (const std::string& q : todo) {
    const nlohmann::json rec = ReconstructOne(c, q);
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
  for (const auto& [phase, s] : phase_totals) provenance.AddPhaseSeconds(phase, s);
  provenance.WriteFor(output);
  VLOC_LOG(Info) << queries.size() << " queries: " << status_counts["registered"] << " registered; "
                 << (todo.empty() ? 0.0 : phase_totals["total"] / todo.size()) << " s per query";
  return kExitOk;
}

}  // namespace vloc
