// vloc-local-reconstruct --variant rgbd: indoor pose estimation against the database depth
// (thesis Sec. 4.3.3). The per-candidate work lives in common/localize/rgbd_localize.h; this
// file reads the inputs, runs the candidates of each query in parallel and writes the two
// outputs (docs/FORMATS.md, "Pose candidates"):
//   --output   vloc.pose_candidates JSON lines: per query its candidates (image, rank,
//              matches, lifted, inliers, pose, status), the chosen one, the phase times;
//   --poses    vloc.poses: the candidate with the most PnP inliers per query, or the anchor
//              (SR) pose where no candidate is usable (recorded as "fallback").

#include <algorithm>
#include <map>
#include <thread>

#include "common/features/dense.h"
#include "common/image/image_io.h"
#include "common/io/features_h5.h"
#include "common/io/kapture.h"
#include "common/io/provenance.h"
#include "common/io/text_artifacts.h"
#include "common/localize/dense_network.h"
#include "common/localize/rgbd_localize.h"
#include "common/util/error.h"
#include "common/util/logging.h"
#include "common/util/parallel.h"
#include "common/util/progress.h"
#include "common/util/resources.h"
#include "stages/local_reconstruct/local_reconstruct.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

// The dense levels of an image: with a network its levels (cells whose coarse or fine region is
// blank dropped, as dense RootSIFT drops them), else the coarse level as read
// (`view->features`); the fine level is the network's second one, or dense RootSIFT computed
// here. With refinement by warping the database side keeps its grey image, and where the fine
// level is a network's the query side also gets the fine dense RootSIFT that the warp rounds
// search for (`view->warp_cells`).
void DenseLevels(const fs::path& image, const RgbdLocalizeOptions& rgbd, DenseNetworkPool* network,
                 bool database, MatchView* view) {
  const DenseMatchOptions& dense = rgbd.dense;
  const bool warp = rgbd.warp_rounds > 0;
  if (!network) {
    cv::Mat gray = ReadImage(image, ColorMode::kGray);
    view->fine =
        DenseRootSiftFeatures(gray, dense.fine_stride_px, dense.fine_width_px, dense.min_contrast);
    if (database && warp) view->gray = std::move(gray);
    return;
  }
  const cv::Mat rgb = ReadImage(image, ColorMode::kRgb);
  cv::Mat gray = GrayFromRgb(rgb);
  const std::vector<LocalFeatures> levels = network->Describe(rgb);
  view->features =
      KeepTexturedRegions(levels.at(0), gray, dense.coarse_width_px, dense.min_contrast);
  view->network_fine = levels.size() > 1;
  // The fine field serves the network's fine cells' contrast test and the dense RootSIFT cells.
  const DenseSiftField fine_field(gray, dense.fine_width_px);
  if (view->network_fine)
    view->fine = KeepTexturedRegions(levels[1], fine_field, dense.min_contrast);
  if (!view->network_fine || (warp && !database)) {
    LocalFeatures cells =
        DenseRootSiftFeatures(fine_field, dense.fine_stride_px, dense.min_contrast);
    (view->network_fine ? view->warp_cells : view->fine) = std::move(cells);
  }
  if (database && warp) view->gray = std::move(gray);
}

// Everything the per-query work reads, loaded once.
struct RgbdContext {
  const LocalReconstructOptions& options;
  const KaptureDataset& dataset;
  const H5File& query_file;
  const H5File& db_file;
  const std::map<std::string, std::vector<std::string>>& shortlists;
  const std::map<std::string, Rigid3d>& anchors;
  const std::map<std::string, const Camera*>& query_cameras;
  DenseNetworkPool* network;
  int threads;
};

// Poses the candidates of one query; returns its pose-candidates record.
nlohmann::json LocalizeQuery(const RgbdContext& ctx, const std::string& query) {
  const LocalReconstructOptions& options = ctx.options;
  const RgbdLocalizeOptions& rgbd = options.rgbd;
  RgbdLocalizeOptions rgbd_options = rgbd;
  const KaptureDataset& dataset = ctx.dataset;
  const auto& query_cameras = ctx.query_cameras;
  const auto& shortlists = ctx.shortlists;
  const auto& anchors = ctx.anchors;
  const H5File& query_file = ctx.query_file;
  const H5File& db_file = ctx.db_file;
  DenseNetworkPool* network = ctx.network;
  const int threads = ctx.threads;
  const bool dense = rgbd.matcher == RgbdMatcher::kDense;
  const fs::path query_images = RecordsDataDir(dataset.QueryRoot());
  const fs::path db_images = RecordsDataDir(dataset.MappingRoot());
  WallTimer total;
  nlohmann::json rec = {
      {"name", query}, {"variant", "rgbd"}, {"matcher", RgbdMatcherName(rgbd.matcher)}};
  nlohmann::json seconds = nlohmann::json::object();
  auto camera = query_cameras.find(query);
  std::vector<std::string> images;
  if (auto shortlist = shortlists.find(query); shortlist != shortlists.end()) {
    for (const std::string& db : shortlist->second) {
      if (static_cast<int>(images.size()) >= rgbd.candidates) break;
      images.push_back(db);
    }
  }
  std::vector<PoseCandidate> candidates(images.size());
  if (camera != query_cameras.end() && camera->second && !images.empty()) {
    WallTimer phase;
    MatchView query_view;
    query_view.features = ReadLocalFeatures(query_file, query);
    std::vector<MatchView> db_views(images.size());
    for (size_t i = 0; i < images.size(); ++i)  // HDF5 reads stay on this thread
      db_views[i].features = ReadLocalFeatures(db_file, images[i]);
    if (dense) DenseLevels(query_images / query, rgbd, network, false, &query_view);
    // A network's fine matches are searched within one coarse cell unless told otherwise.
    if (network && rgbd.dense.fine_radius_px == 0 && query_view.features.size() > 0)
      rgbd_options.dense.fine_radius_px = query_view.features.scales(0);
    seconds["import"] = phase.Seconds();
    std::vector<double> load_seconds(images.size(), 0);
    ParallelFor(static_cast<int>(images.size()), threads, [&](int i) {
      WallTimer t;
      const RgbdLoad load =
          LoadRgbdImage(dataset.mapping, dataset.MappingRoot(), images[i], rgbd.lift);
      if (dense && load.image)
        DenseLevels(db_images / images[i], rgbd, network, true, &db_views[i]);
      load_seconds[i] = t.Seconds();
      candidates[i] = EstimateCandidatePose(query_view, *camera->second, db_views[i], load,
                                            images[i], i, rgbd_options);
    });
    double matching = 0, pnp = 0, warp = 0, load = 0;
    for (size_t i = 0; i < candidates.size(); ++i) {
      matching += candidates[i].matching_seconds;
      pnp += candidates[i].pnp_seconds;
      warp += candidates[i].warp_seconds;
      load += load_seconds[i];
    }
    // Thread-seconds summed over the candidates (the wall time is in "total").
    seconds["depth_and_fine_features"] = load;
    seconds["matching"] = matching;
    seconds["pnp"] = pnp;
    if (rgbd.warp_rounds > 0) seconds["warp"] = warp;
  }
  nlohmann::json list = nlohmann::json::array();
  for (const PoseCandidate& c : candidates) list.push_back(c.ToJson());
  rec["candidates"] = list;
  const int best = BestCandidate(candidates);
  std::string status;
  if (!candidates.empty() && !options.correspondences.empty()) {
    fs::create_directories(options.correspondences);
    WriteCorrespondences(options.correspondences / CorrespondencesName(query), query, candidates);
  }
  if (best >= 0 && !options.match_pictures.empty()) {
    fs::create_directories(options.match_pictures);
    WriteImage(options.match_pictures / MatchPictureName(query),
               MatchPicture(ReadImage(query_images / query),
                            ReadImage(db_images / candidates[best].image), candidates[best]),
               85);
  }
  if (best >= 0) {
    status = "localized";
    rec["best"] = best;
    rec["cam_from_world"] = PoseToJson(candidates[best].cam_from_world);
    rec["inliers"] = candidates[best].inliers;
  } else if (auto a = anchors.find(query); a != anchors.end()) {
    status = "fallback";
    rec["cam_from_world"] = PoseToJson(a->second);
    rec["message"] = camera == query_cameras.end() || !camera->second
                         ? "the query's camera model is unknown: the anchor pose is kept"
                     : images.empty() ? "empty shortlist: the anchor pose is kept"
                                      : "no candidate gave a usable pose: the anchor pose is kept";
  } else {
    status = "unlocalized";
    rec["message"] = "no usable candidate and no anchor pose";
  }
  rec["status"] = status;
  seconds["total"] = total.Seconds();
  rec["seconds"] = seconds;
  return rec;
}

}  // namespace

fs::path RgbdPosesPath(const LocalReconstructOptions& o) {
  if (!o.poses.empty()) return o.poses;
  return o.output.parent_path() / (o.output.stem().string() + ".poses.txt");
}

int RunRgbdLocalize(const LocalReconstructOptions& options, const nlohmann::json& resolved) {
  Provenance provenance("vloc-local-reconstruct", resolved);
  const RgbdLocalizeOptions& rgbd = options.rgbd;
  const int threads = ResolveThreads(options.threads);
  const KaptureDataset dataset = ReadKaptureDataset(options.dataset, options.parts);
  if (!dataset.query) throw Error(options.dataset.string() + ": dataset has no query part");
  dataset.mapping.RefusePanoramas();
  dataset.query->RefusePanoramas();
  const H5File query_file = OpenFeatureFile(options.query_features, kLocalFeaturesFormat);
  const H5File db_file = OpenFeatureFile(options.database_features, kLocalFeaturesFormat);
  std::map<std::string, std::vector<std::string>> shortlists;
  for (const RetrievalPair& p : ReadPairs(options.pairs)) shortlists[p.query].push_back(p.database);
  std::map<std::string, Rigid3d> anchors;
  for (const NamedPose& p : ReadPoses(options.anchor_poses)) anchors[p.name] = p.cam_from_world;
  const auto query_cameras = dataset.query->CamerasByImage();
  std::unique_ptr<DenseNetworkPool> network;
  if (!options.dense_model.empty()) {
    network = std::make_unique<DenseNetworkPool>(options.dense_model, options.dense_network,
                                                 options.dense_layers);
    provenance.AddInput(options.dense_model);
  }

  std::vector<std::string> all = ListLocalFeatureImages(query_file);
  std::sort(all.begin(), all.end());
  const std::vector<std::string> queries = SelectShard(all, options.shard);
  const fs::path output = ShardedPath(options.output.string(), options.shard);
  const fs::path poses_path = ShardedPath(RgbdPosesPath(options).string(), options.shard);
  JsonLinesWriter out(output, kPoseCandidatesFormat, !options.overwrite);
  const std::vector<std::string> todo = out.Pending(queries);
  VLOC_LOG(Info) << "rgbd (" << RgbdMatcherName(rgbd.matcher) << " matching, P3P "
                 << NameOf(PnpSolverNames(), rgbd.pnp.solver) << ") for " << todo.size()
                 << " queries, " << rgbd.candidates << " candidates each, " << threads
                 << " threads";
  Progress progress("local-reconstruct", todo.size());
  std::map<std::string, int> status_counts;
  std::map<std::string, double> phase_totals;
  const RgbdContext context{options, dataset,       query_file,    db_file, shortlists,
                            anchors, query_cameras, network.get(), threads};
  for (const std::string& query : todo) {
    const nlohmann::json rec = LocalizeQuery(context, query);
    status_counts[rec.at("status").get<std::string>()]++;
    for (const auto& [phase, s] : rec.at("seconds").items()) phase_totals[phase] += s.get<double>();
    out.Append(rec);
    progress.Tick();
  }
  progress.Finish();
  out.Commit();
  // The poses file from every record of the output (resumed ones included).
  std::vector<NamedPose> poses;
  for (const nlohmann::json& rec : ReadJsonLines(output, kPoseCandidatesFormat)) {
    if (!rec.contains("cam_from_world")) continue;
    const auto& p = rec.at("cam_from_world");
    const std::vector<double> v = p.get<std::vector<double>>();
    if (v.size() != 7) throw FormatError(output.string(), "a cam_from_world is not 7 numbers");
    poses.push_back(
        {rec.at("name").get<std::string>(),
         Rigid3d(QuaternionFromWxyz(v[0], v[1], v[2], v[3]), Eigen::Vector3d(v[4], v[5], v[6]))});
  }
  WritePoses(poses_path, poses);
  provenance.AddInput(options.pairs);
  provenance.AddInput(options.anchor_poses);
  provenance.AddOutput(output);
  provenance.AddOutput(poses_path);
  provenance.SetCount("queries", static_cast<int64_t>(queries.size()));
  provenance.SetCount("computed", static_cast<int64_t>(todo.size()));
  for (const auto& [status, n] : status_counts) provenance.SetCount("queries_" + status, n);
  for (const auto& [phase, s] : phase_totals) provenance.AddPhaseSeconds(phase, s);
  provenance.WriteFor(output);
  provenance.WriteFor(poses_path);
  VLOC_LOG(Info) << queries.size() << " queries: " << status_counts["localized"] << " localized, "
                 << status_counts["fallback"] << " fallback; "
                 << (todo.empty() ? 0.0 : phase_totals["total"] / todo.size()) << " s per query";
  return kExitOk;
}

}  // namespace vloc
