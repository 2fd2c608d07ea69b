// vloc-local-reconstruct --variant global: the 3D-structure-based baseline (thesis Sec. 3.3.2,
// Tab. 3.2). No reconstruction per query: the query's descriptors are matched to the points of
// the global model that vloc-triangulate built once (common/localize/global_model.h), over all
// points (--model-top-k 0, "3D-direct") or over the points seen by the query's top-k
// shortlisted images ("3D-retrieval"), and P3P-LO-RANSAC with refinement gives the pose.
// Records are vloc.local_models lines in the world frame, so vloc-geo-register passes the pose
// through and keeps the anchor (SR) pose where the query is not registered, as for sfm-init.

#include <algorithm>
#include <map>
#include <set>

#include "common/io/features_h5.h"
#include "common/io/kapture.h"
#include "common/io/provenance.h"
#include "common/io/text_artifacts.h"
#include "common/localize/global_model.h"
#include "common/util/error.h"
#include "common/util/logging.h"
#include "common/util/parallel.h"
#include "common/util/progress.h"
#include "stages/local_reconstruct/local_reconstruct.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

struct GlobalContext {
  const LocalReconstructOptions& options;
  const ModelPoints& model;
  const ModelMatcher& matcher;
  const std::map<std::string, std::vector<std::string>>& shortlists;
  const std::map<std::string, const Camera*>& query_cameras;
};

// The query's top-k shortlisted database images.
std::vector<std::string> TopImages(const GlobalContext& ctx, const std::string& query) {
  std::vector<std::string> images;
  if (auto s = ctx.shortlists.find(query); s != ctx.shortlists.end())
    for (const std::string& db : s->second) {
      if (static_cast<int>(images.size()) >= ctx.options.model_match.top_k) break;
      images.push_back(db);
    }
  return images;
}

// What one query's localization reads from HDF5 (on the caller's thread): its features and,
// for image-matches, its verified matches with its top-k images.
struct QueryInputs {
  std::vector<std::string> images;  // the top-k shortlisted images (top-k > 0)
  LocalFeatures features;
  std::vector<std::pair<std::string, Matches>> image_matches;
  double import_seconds = 0;
};

// One query's record.
nlohmann::json LocalizeAgainstModel(const GlobalContext& ctx, const std::string& query,
                                    const QueryInputs& inputs) {
  const LocalFeatures& features = inputs.features;
  const double import_seconds = inputs.import_seconds;
  const LocalReconstructOptions& options = ctx.options;
  WallTimer total;
  nlohmann::json rec = {{"name", query},
                        {"variant", "global"},
                        {"frame", "world"},
                        {"matching", NameOf(ModelMatchingNames(), options.model_match.matching)},
                        {"scope", options.model_match.top_k == 0
                                      ? std::string("all")
                                      : "top-" + std::to_string(options.model_match.top_k)}};
  nlohmann::json seconds = {{"import", import_seconds}};
  auto finish = [&](const std::string& status, const std::string& message = "") {
    rec["status"] = status;
    if (!message.empty()) rec["message"] = message;
    seconds["total"] = total.Seconds() + import_seconds;
    rec["seconds"] = seconds;
    return rec;
  };
  auto camera = ctx.query_cameras.find(query);
  if (camera == ctx.query_cameras.end() || !camera->second)
    return finish("no_camera", "the query's camera model is unknown");
  const std::vector<std::string>& images = inputs.images;
  if (options.model_match.top_k > 0) {
    rec["images_searched"] = static_cast<int>(images.size());
    if (images.empty()) return finish("no_query_matches", "empty shortlist");
  }
  WallTimer phase;
  const bool lift = options.model_match.matching == ModelMatching::kImageMatches;
  if (lift) rec["images_matched"] = static_cast<int>(inputs.image_matches.size());
  const ModelMatches matches = lift ? ctx.matcher.Lift(inputs.image_matches)
                                    : ctx.matcher.Match(features, images, options.model_match);
  seconds["matching"] = phase.Seconds();
  rec["model_points_searched"] = matches.candidate_points;
  rec["matches"] = static_cast<int>(matches.matches.size());
  if (matches.matches.size() < 4)
    return finish("no_query_matches",
                  std::to_string(matches.matches.size()) + " 2D-3D matches (of " +
                      std::to_string(matches.candidate_points) + " points" +
                      (lift ? ", lifted from the verified matches of " +
                                  std::to_string(inputs.image_matches.size()) + " images)"
                            : ", after the ratio test)"));
  phase.Restart();
  const AbsolutePoseResult pose =
      PoseFromModelMatches(features, *camera->second, ctx.model, matches, options.rgbd.pnp);
  seconds["pnp"] = phase.Seconds();
  rec["pnp"] = {{"status", pose.status},
                {"correspondences", static_cast<int>(matches.matches.size())},
                {"inliers", pose.num_inliers},
                {"iterations", pose.iterations}};
  if (pose.status != "ok" || pose.num_inliers < options.min_observations)
    return finish("not_registered",
                  "P3P: " + std::to_string(pose.num_inliers) + " inliers of " +
                      std::to_string(matches.matches.size()) + " 2D-3D matches (" + pose.status +
                      ", < --min-observations " + std::to_string(options.min_observations) + ")");
  rec["registered_by"] = "p3p";
  rec["query"] = {{"cam_from_frame", PoseToJson(pose.cam_from_world)},
                  {"observations", pose.num_inliers},
                  {"reprojection_error_px", pose.mean_error_px}};
  return finish("registered");
}

// A model of another dataset, or (image-matches, which lifts database keypoint indices) one
// built from other local features than --database-features, would give poses that look right
// and are not: refused. The features are compared through the two provenance sidecars, where
// both exist.
void CheckModelFitsInputs(const LocalReconstructOptions& options, const KaptureDataset& dataset,
                          const ModelPoints& model) {
  std::set<std::string> mapping;
  for (const KaptureRecord& r : dataset.mapping.records_camera) mapping.insert(r.path);
  for (const std::string& image : model.images)
    if (!mapping.count(image))
      throw Error(options.model.string() + ": its image " + image + " is not a mapping image of " +
                  options.dataset.string() + " (a model of another dataset?)");
  if (options.model_match.matching != ModelMatching::kImageMatches) return;
  const fs::path model_sidecar = ProvenancePath(options.model);
  const fs::path features_sidecar = ProvenancePath(options.database_features);
  if (!fs::exists(model_sidecar) || !fs::exists(features_sidecar)) {
    VLOC_LOG(Warning) << "cannot check that " << options.model.string() << " was built from "
                      << options.database_features.string() << " (no provenance sidecar)";
    return;
  }
  const nlohmann::json built = ReadProvenance(model_sidecar);
  const nlohmann::json features = ReadProvenance(features_sidecar);
  if (built.value("tool", "") != "vloc-triangulate" || !built.contains("inputs") ||
      built["inputs"].empty() || !features.contains("output_checksums"))
    return;
  const std::string used = built["inputs"][0].value("checksum", "");
  const std::string given = features["output_checksums"].value(
      options.database_features.filename().string(), std::string());
  if (!used.empty() && !given.empty() && used != given)
    throw Error(options.model.string() + " was built from other local features than " +
                options.database_features.string() +
                " (checksums differ): its keypoint indices do not fit the verified matches; "
                "rebuild the model from these features");
}

}  // namespace

int RunGlobalLocalize(const LocalReconstructOptions& options, const nlohmann::json& resolved) {
  Provenance provenance("vloc-local-reconstruct", resolved);
  const int threads = ResolveThreads(options.threads);
  const KaptureDataset dataset = ReadKaptureDataset(options.dataset, options.parts);
  if (!dataset.query) throw Error(options.dataset.string() + ": dataset has no query part");
  dataset.query->RefusePanoramas();
  const H5File query_file = OpenFeatureFile(options.query_features, kLocalFeaturesFormat);
  std::unique_ptr<H5File> matches_file;
  if (options.model_match.matching == ModelMatching::kImageMatches)
    matches_file = std::make_unique<H5File>(OpenFeatureFile(options.matches, kMatchesFormat));
  std::map<std::string, std::vector<std::string>> shortlists;
  for (const RetrievalPair& p : ReadPairs(options.pairs)) shortlists[p.query].push_back(p.database);
  const auto query_cameras = dataset.query->CamerasByImage();
  WallTimer load;
  std::vector<ModelTileInfo> tiles;
  // 3D-direct searches every point in N x D rows (FLANN's layout): the tiles' descriptors are
  // read straight into them, so they are never held twice (the model's own stay empty).
  DescriptorRows rows;
  ModelPoints model =
      ReadGlobalModel(options.model, &tiles, options.model_match.top_k == 0 ? &rows : nullptr);
  int failed_tiles = 0;
  for (const ModelTileInfo& t : tiles) {
    if (t.status == "ok") continue;
    ++failed_tiles;
    VLOC_LOG(Warning) << options.model.string() << ": tile " << t.name << " has no points ("
                      << t.status << ": " << t.message << ")";
  }
  if (model.size() == 0)
    throw Error(options.model.string() + ": the model has no points (" +
                std::to_string(tiles.size()) + " tiles); rebuild it with vloc-triangulate");
  CheckModelFitsInputs(options, dataset, model);
  const fs::path index_path = options.model_index == "none" ? fs::path()
                              : options.model_index.empty()
                                  ? fs::path(options.model.string() + ".flann")
                                  : fs::path(options.model_index);
  const ModelMatcher matcher = options.model_match.top_k == 0
                                   ? ModelMatcher(model, std::move(rows), index_path)
                                   : ModelMatcher(model, false);
  const double load_seconds = load.Seconds();
  VLOC_LOG(Info) << "global model: " << model.size() << " points of " << model.images.size()
                 << " images, " << tiles.size() << " tiles, index " << matcher.index_status()
                 << ", in " << load_seconds << " s";
  provenance.SetNote("model_index", matcher.index_status());

  std::vector<std::string> all = ListLocalFeatureImages(query_file);
  std::sort(all.begin(), all.end());
  const std::vector<std::string> queries = SelectShard(all, options.shard);
  const fs::path output = ShardedPath(options.output.string(), options.shard);
  JsonLinesWriter out(output, kLocalModelsFormat, !options.overwrite);
  const std::vector<std::string> todo = out.Pending(queries);
  VLOC_LOG(Info) << "global ("
                 << (options.model_match.matching == ModelMatching::kImageMatches
                         ? "verified matches with the top-" +
                               std::to_string(options.model_match.top_k) + ", lifted"
                     : options.model_match.top_k == 0
                         ? std::string("every point")
                         : "points of the top-" + std::to_string(options.model_match.top_k))
                 << ") for " << todo.size() << " queries, " << threads << " threads";
  const GlobalContext context{options, model, matcher, shortlists, query_cameras};
  Progress progress("local-reconstruct", todo.size());
  std::map<std::string, int> status_counts;
  std::map<std::string, double> phase_totals;
  // Batches: features read here, queries localized in parallel, records appended in order.
  const size_t batch = static_cast<size_t>(std::max(1, threads)) * 4;
  for (size_t begin = 0; begin < todo.size(); begin += batch) {
    const size_t end = std::min(todo.size(), begin + batch);
    std::vector<QueryInputs> inputs(end - begin);
    for (size_t i = begin; i < end; ++i) {
      WallTimer t;
      QueryInputs& in = inputs[i - begin];
      in.features = ReadLocalFeatures(query_file, todo[i]);
      if (options.model_match.top_k > 0) in.images = TopImages(context, todo[i]);
      if (matches_file) {
        for (const std::string& db : in.images)
          if (HasMatches(*matches_file, todo[i], db))
            in.image_matches.emplace_back(db, ReadMatches(*matches_file, todo[i], db));
      }
      in.import_seconds = t.Seconds();
    }
    std::vector<nlohmann::json> records(end - begin);
    ParallelFor(static_cast<int>(end - begin), threads, [&](int k) {
      records[k] = LocalizeAgainstModel(context, todo[begin + k], inputs[k]);
    });
    for (const nlohmann::json& rec : records) {
      status_counts[rec.at("status").get<std::string>()]++;
      for (const auto& [phase, s] : rec.at("seconds").items())
        phase_totals[phase] += s.get<double>();
      out.Append(rec);
      progress.Tick();
    }
  }
  progress.Finish();
  out.Commit();
  provenance.AddInput(options.model);
  provenance.AddInput(options.pairs);
  provenance.AddOutput(output);
  provenance.SetCount("queries", static_cast<int64_t>(queries.size()));
  provenance.SetCount("computed", static_cast<int64_t>(todo.size()));
  provenance.SetCount("model_points", model.size());
  provenance.SetCount("model_tiles_failed", failed_tiles);
  for (const auto& [status, n] : status_counts) provenance.SetCount("queries_" + status, n);
  for (const auto& [phase, s] : phase_totals) provenance.AddPhaseSeconds(phase, s);
  provenance.AddPhaseSeconds("model_load_and_index", load_seconds);
  provenance.WriteFor(output);
  VLOC_LOG(Info) << queries.size() << " queries: " << status_counts["registered"] << " registered; "
                 << (todo.empty() ? 0.0 : phase_totals["total"] / todo.size())
                 << " s per query (thread-seconds)";
  return kExitOk;
}

}  // namespace vloc
