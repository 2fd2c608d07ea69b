#include "stages/rerank/rerank.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <set>
#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <map>
#include <thread>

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

fs::path Beside(const fs::path& output, const std::string& suffix) {
  return output.parent_path() / (output.stem().string() + suffix);
}

// An image's camera: perspective, spherical (a panorama) or unknown.
struct CameraTables {
  std::map<std::string, const Camera*> perspective;
  std::map<std::string, const EquirectangularCamera*> spherical;

  explicit CameraTables(const Kapture& k)
      : perspective(k.CamerasByImage()), spherical(k.SphericalCamerasByImage()) {}
  ImageCamera Lookup(const std::string& name) const {
    if (auto it = spherical.find(name); it != spherical.end()) return it->second;
    auto it = perspective.find(name);
    return it == perspective.end() ? nullptr : it->second;
  }
};

// Everything the per-query work reads, loaded once.
// Mahalanobis matchers of database images, kept across queries: neighbouring queries share
// much of their shortlists, and building a matcher (whitening, the per-feature factors, the
// index) costs more than matching into it. Least recently used ones are dropped.
class TargetMatcherCache {
 public:
  explicit TargetMatcherCache(size_t capacity) : capacity_(capacity) {}
  std::shared_ptr<const TargetMatcher> Get(
      const std::string& image, const std::function<std::shared_ptr<const TargetMatcher>()>& make) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      auto it = entries_.find(image);
      if (it != entries_.end()) {
        it->second.second = ++tick_;
        ++hits_;
        return it->second.first;
      }
    }
    std::shared_ptr<const TargetMatcher> matcher = make();  // outside the lock
    std::lock_guard<std::mutex> lock(mutex_);
    entries_[image] = {matcher, ++tick_};
    while (entries_.size() > capacity_) {
      auto oldest = entries_.begin();
      for (auto it = entries_.begin(); it != entries_.end(); ++it)
        if (it->second.second < oldest->second.second) oldest = it;
      entries_.erase(oldest);
    }
    return matcher;
  }
  int64_t hits() const { return hits_; }

 private:
  size_t capacity_;
  std::mutex mutex_;
  std::map<std::string, std::pair<std::shared_ptr<const TargetMatcher>, uint64_t>> entries_;
  uint64_t tick_ = 0;
  int64_t hits_ = 0;
};

struct RerankContext {
  const RerankOptions& options;
  const H5File& query_file;
  const H5File& db_file;
  const std::map<std::string, std::vector<RetrievalPair>>& shortlists;
  const CameraTables& query_cameras;
  const CameraTables& db_cameras;
  int threads;
  const Eigen::MatrixXd* common_covariance;  // --rca, or null
  TargetMatcherCache* matchers;
};

// Tentative matches of the query (image 0) into one database image and their verification:
// the query-indexed matcher (euclidean), or a Mahalanobis matcher built on the database
// image's chunklets (thesis Sec. 2.3.4).
VerifyResult MatchCandidate(const RerankContext& ctx, const QueryMatcher& matcher,
                            const LocalFeatures& query, ImageCamera query_camera,
                            const std::string& image) {
  const RerankOptions& options = ctx.options;
  const LocalFeatures db = ReadLocalFeatures(ctx.db_file, image);
  const ImageCamera db_camera = ctx.db_cameras.Lookup(image);
  if (options.descriptor_metric == DescriptorMetric::kEuclidean)
    return MatchAndVerify(matcher, query, db, query_camera, db_camera, options.verify);
  const bool has_variation = HasDescriptorVariation(ctx.db_file, image);
  if (!has_variation && options.descriptor_metric == DescriptorMetric::kPerFeature) {
    throw Error("no descriptor variation in " + options.database_features.string() +
                "; extract the database with --feature chunklet-sift for "
                "--descriptor-metric per-feature");
  }
  const std::shared_ptr<const TargetMatcher> target = ctx.matchers->Get(image, [&] {
    DescriptorVariation variation;
    if (has_variation) variation = ReadDescriptorVariation(ctx.db_file, image);
    TargetMatchOptions mo = options.mahalanobis;
    mo.metric = options.descriptor_metric;
    mo.ratio = options.match.ratio;
    mo.exact = options.match.exact;
    mo.mutual = options.match.mutual;
    return std::make_shared<const TargetMatcher>(
        db.descriptors, has_variation ? &variation : nullptr, ctx.common_covariance, mo);
  });
  return VerifyMatches(query.keypoints, db.keypoints, target->Match(query.descriptors),
                       query_camera, db_camera, options.verify);
}

// Matches and verifies one query's top-n candidates, re-ranks them (thesis Eq. 1.3), writes the
// verified pairs' inliers to `matches` and returns the query's details record. `match_seconds`
// accumulates the thread-seconds of matching and verification.
nlohmann::json RerankQuery(const RerankContext& ctx, const std::string& query,
                           H5ArtifactWriter* matches, double* match_seconds) {
  const RerankOptions& options = ctx.options;
  WallTimer query_timer;
  nlohmann::json record = {{"name", query}};
  const LocalFeatures query_features = ReadLocalFeatures(ctx.query_file, query);
  record["keypoints"] = query_features.size();
  std::vector<RankedCandidate> candidates;
  if (auto shortlist = ctx.shortlists.find(query); shortlist != ctx.shortlists.end()) {
    for (const RetrievalPair& p : shortlist->second) {
      if (static_cast<int>(candidates.size()) >= options.top_n) break;
      RankedCandidate c;
      c.image = p.database;
      c.retrieval_rank = static_cast<int>(candidates.size());
      c.retrieval_score = std::isnan(p.score) ? 0.0 : p.score;
      candidates.push_back(std::move(c));
    }
  }
  const ImageCamera query_camera = ctx.query_cameras.Lookup(query);
  const QueryMatcher matcher(query_features.descriptors, options.match);
  try {
    ParallelFor(static_cast<int>(candidates.size()), ctx.threads, [&](int i) {
      RankedCandidate& c = candidates[i];
      WallTimer t;
      try {
        c.result = MatchCandidate(ctx, matcher, query_features, query_camera, c.image);
      } catch (const std::exception& e) {
        throw Error(c.image + ": " + e.what());
      }
      c.seconds = t.Seconds();
    });
  } catch (const Error& e) {
    throw Error("query " + query + " vs " + e.what());
  }
  RerankByInliers(&candidates, options.min_inliers);
  nlohmann::json list = nlohmann::json::array();
  int num_verified = 0;
  for (const RankedCandidate& c : candidates) {
    nlohmann::json j = {{"image", c.image},
                        {"retrieval_rank", c.retrieval_rank},
                        {"retrieval_score", c.retrieval_score},
                        {"matches", c.result.num_matches},
                        {"inliers", c.result.num_inliers},
                        {"outcome", c.result.status}};
    if (!c.result.message.empty()) j["message"] = c.result.message;
    list.push_back(std::move(j));
    *match_seconds += c.seconds;
    if (c.result.num_inliers >= options.min_inliers) {
      ++num_verified;
      WriteMatches(matches->file(), query, c.image, c.result.inliers);
    }
  }
  record["status"] = candidates.empty() ? "empty_shortlist"
                     : num_verified > 0 ? "verified"
                                        : "unverified";
  record["verified"] = num_verified;
  record["candidates"] = std::move(list);
  record["seconds"] = query_timer.Seconds();
  return record;
}

// What the details records say, as the stage's other outputs: the re-ranked shortlist, and the
// NN (retrieval rank 0) and SR (re-ranked first) poses — the database poses transferred.
struct RerankOutputs {
  std::vector<RetrievalPair> reranked;
  std::vector<NamedPose> nn, sr;
  std::map<std::string, int> status_counts;
  int missing_db_pose = 0;
};

RerankOutputs OutputsFromRecords(const std::vector<nlohmann::json>& records,
                                 const Kapture& mapping) {
  RerankOutputs out;
  auto pose_of = [&](const std::string& image) -> std::optional<Rigid3d> {
    const KaptureRecord* r = mapping.FindImage(image);
    if (r == nullptr) return std::nullopt;
    return mapping.SensorFromWorld(r->timestamp, r->device_id);
  };
  for (const nlohmann::json& r : records) {
    const std::string name = r.at("name");
    out.status_counts[r.at("status").get<std::string>()]++;
    const nlohmann::json& list = r.at("candidates");
    if (list.empty()) continue;
    for (const nlohmann::json& c : list)
      out.reranked.push_back({name, c.at("image"), c.at("inliers").get<double>()});
    const std::string nn_image = [&] {
      for (const nlohmann::json& c : list)
        if (c.at("retrieval_rank") == 0) return c.at("image").get<std::string>();
      return list[0].at("image").get<std::string>();
    }();
    const auto nn_pose = pose_of(nn_image);
    const auto sr_pose = pose_of(list[0].at("image"));
    if (!nn_pose || !sr_pose) ++out.missing_db_pose;
    if (nn_pose) out.nn.push_back({name, *nn_pose});
    if (sr_pose) out.sr.push_back({name, *sr_pose});
  }
  return out;
}

// Every record of the shard (resumed ones included), in query order.
std::vector<nlohmann::json> RecordsInOrder(const fs::path& details_path,
                                           const std::vector<std::string>& queries) {
  std::map<std::string, nlohmann::json> by_name;
  for (nlohmann::json& r : ReadJsonLines(details_path, kQueryDetailsFormat)) {
    const std::string name = r.at("name");
    by_name[name] = std::move(r);
  }
  std::vector<nlohmann::json> out;
  for (const std::string& q : queries) {
    auto it = by_name.find(q);
    if (it == by_name.end()) throw Error(details_path.string() + ": no record for " + q);
    out.push_back(it->second);
  }
  return out;
}

}  // namespace

void RerankOptions::Check() const {
  CheckOption(!dataset.empty() && !pairs.empty() && !query_features.empty() &&
                  !database_features.empty() && !output.empty(),
              "--dataset, --pairs, --query-features, --database-features and --output are "
              "required");
  CheckOption(top_n >= 1, "--top-n must be >= 1");
  CheckOption(min_inliers >= 1, "--min-inliers must be >= 1");
  CheckOption(threads >= 0, "--threads must be >= 0");
  match.Check();
  verify.Check();
  mahalanobis.Check();
  CheckOption(matcher_cache >= 1, "--matcher-cache must be >= 1");
  CheckOption(rca.empty() || descriptor_metric != DescriptorMetric::kEuclidean,
              "--rca is for --descriptor-metric common or per-feature");
  CheckOption(match.max_distance == 0 || descriptor_metric == DescriptorMetric::kEuclidean,
              "--max-distance caps Euclidean distances; it does not apply to "
              "--descriptor-metric common or per-feature");
}

void RerankOptions::Resolve() {
  if (matches.empty()) matches = Beside(output, ".matches.h5");
  if (details.empty()) details = Beside(output, ".details.jsonl");
  if (nn_poses.empty()) nn_poses = Beside(output, ".nn.txt");
  if (sr_poses.empty()) sr_poses = Beside(output, ".sr.txt");
}

void AddRerankOptions(CLI::App& app, RerankOptions* o) {
  app.add_option("--dataset", o->dataset, "dataset root (cameras, database poses)")->required();
  AddDatasetPartOptions(app, &o->parts);
  app.add_option("--pairs", o->pairs, "shortlist from vloc-retrieve")->required();
  app.add_option("--query-features", o->query_features, "query local features (HDF5)")->required();
  app.add_option("--database-features", o->database_features, "database local features (HDF5)")
      ->required();
  app.add_option("--output,-o", o->output, "re-ranked shortlist")->required();
  AddNamedOption(app, "--pairs-format", &o->pairs_format, PairsStyleNames(),
                 "vloc (stamped, with scores) or hloc (two columns, for hloc's parse_retrieval)");
  app.add_option("--matches", o->matches, "verified matches (default <stem>.matches.h5)");
  app.add_option("--details", o->details, "per-query details (default <stem>.details.jsonl)");
  app.add_option("--nn-poses", o->nn_poses, "NN poses (default <stem>.nn.txt)");
  app.add_option("--sr-poses", o->sr_poses, "SR poses (default <stem>.sr.txt)");
  app.add_option("--top-n", o->top_n, "candidates verified per query")->capture_default_str();
  app.add_option("--min-inliers", o->min_inliers, "inliers for a verified candidate")
      ->capture_default_str();
  AddNamedOption(app, "--geometry", &o->verify.model, GeometryModelNames(),
                 "two-view geometry verified");
  app.add_option("--estimator", o->verify.estimator, "magsac | lo-ransac | gc-ransac")
      ->capture_default_str();
  app.add_option("--threshold-px", o->verify.threshold_px, "inlier threshold, pixels")
      ->capture_default_str();
  app.add_option("--confidence", o->verify.confidence, "RANSAC confidence")->capture_default_str();
  app.add_option("--max-iterations", o->verify.max_iterations, "RANSAC iterations")
      ->capture_default_str();
  app.add_option("--ratio", o->match.ratio, "Lowe's ratio (0 = off)")->capture_default_str();
  app.add_flag("--mutual", o->match.mutual, "mutual nearest neighbours only");
  app.add_flag("--exact", o->match.exact, "brute-force matching instead of an index");
  app.add_option("--index", o->match.index, "kmeans (reproducible) | kdtree")
      ->capture_default_str();
  app.add_option("--branching", o->match.branching, "k-means tree branching")
      ->capture_default_str();
  app.add_option("--kd-trees", o->match.trees, "randomized kd-trees (--index kdtree)")
      ->capture_default_str();
  app.add_option("--kd-checks", o->match.checks, "index leaves visited per lookup")
      ->capture_default_str();
  AddNamedOption(app, "--descriptor-metric", &o->descriptor_metric, DescriptorMetricNames(),
                 "descriptor distance: euclidean, or Mahalanobis into chunklet-sift database "
                 "features (thesis Sec. 2.3.4)");
  app.add_option("--rca", o->rca,
                 "common covariance (vloc-train --type rca); default: each database image's own");
  app.add_option("--matcher-cache", o->matcher_cache,
                 "Mahalanobis: database images whose matcher is kept across queries")
      ->capture_default_str();
  app.add_option("--eigenvalue-floor", o->mahalanobis.eigenvalue_floor,
                 "Mahalanobis: covariance eigenvalue floor, relative to the descriptors' norm")
      ->capture_default_str();
  app.add_option("--prior-weight", o->mahalanobis.prior_weight,
                 "per-feature: shrinkage of each chunklet's covariance to the common one")
      ->capture_default_str();
  app.add_option("--max-distance", o->match.max_distance, "descriptor distance cap (0 = off)")
      ->capture_default_str();
  app.add_option("--threads", o->threads, "worker threads (0 = all cores)")->capture_default_str();
  AddShardOption(app, &o->shard);
  app.add_flag("--overwrite", o->overwrite, "recompute queries already in the details file");
}

int RunRerank(RerankOptions options, const nlohmann::json& resolved_options) {
  options.Resolve();
  Provenance provenance("vloc-rerank", resolved_options);
  WallTimer load_timer;
  const KaptureDataset dataset = ReadKaptureDataset(options.dataset, options.parts);
  if (!dataset.query) throw Error(options.dataset.string() + ": dataset has no query part");
  const H5File query_file = OpenFeatureFile(options.query_features, kLocalFeaturesFormat);
  const H5File db_file = OpenFeatureFile(options.database_features, kLocalFeaturesFormat);

  // Queries: every query with features (so an empty shortlist is recorded, not skipped).
  std::vector<std::string> all_queries = ListLocalFeatureImages(query_file);
  std::sort(all_queries.begin(), all_queries.end());
  const std::vector<std::string> queries = SelectShard(all_queries, options.shard);
  std::map<std::string, std::vector<RetrievalPair>> shortlists;
  {
    const std::set<std::string> known(all_queries.begin(), all_queries.end());
    for (RetrievalPair& p : ReadPairs(options.pairs)) {
      if (!known.count(p.query)) {
        throw Error(options.pairs.string() + ": query '" + p.query + "' has no features in " +
                    options.query_features.string());
      }
      shortlists[p.query].push_back(std::move(p));
    }
  }
  const CameraTables query_cameras(*dataset.query);
  const CameraTables db_cameras(dataset.mapping);
  if ((!query_cameras.spherical.empty() || !db_cameras.spherical.empty()) &&
      options.verify.model != GeometryModel::kEssential) {
    throw UsageError(std::to_string(query_cameras.spherical.size()) + " query and " +
                     std::to_string(db_cameras.spherical.size()) +
                     " database images are panoramas, between which the " +
                     GeometryModelName(options.verify.model) +
                     " model does not hold: verify them with --geometry essential");
  }
  provenance.AddPhaseSeconds("load", load_timer.Seconds());

  const fs::path details_path = ShardedPath(options.details.string(), options.shard);
  const fs::path matches_path = ShardedPath(options.matches.string(), options.shard);
  JsonLinesWriter details(details_path, kQueryDetailsFormat, !options.overwrite);
  H5ArtifactWriter matches_out(matches_path, kMatchesFormat, !options.overwrite);
  const std::vector<std::string> todo = details.Pending(queries);
  VLOC_LOG(Info) << "verifying up to " << options.top_n << " candidates for " << todo.size()
                 << " queries (" << GeometryModelName(options.verify.model) << ", "
                 << options.verify.estimator << ")";

  const int threads = ResolveThreads(options.threads);
  std::optional<RcaModel> rca;
  if (!options.rca.empty()) {
    rca = ReadRcaModel(options.rca);
    provenance.AddInput(options.rca);
  }
  TargetMatcherCache matchers(static_cast<size_t>(options.matcher_cache));
  const RerankContext ctx{options,       query_file, db_file, shortlists,
                          query_cameras, db_cameras, threads, rca ? &rca->covariance : nullptr,
                          &matchers};
  Progress progress("rerank", todo.size());
  int64_t pairs_verified = 0;
  double match_seconds = 0;
  for (const std::string& query : todo) {
    const nlohmann::json record = RerankQuery(ctx, query, &matches_out, &match_seconds);
    pairs_verified += static_cast<int64_t>(record.at("candidates").size());
    matches_out.Checkpoint();  // matches sealed before the record that says they exist
    details.Append(record);
    progress.Tick();
  }
  progress.Finish();

  details.Commit();
  RerankOutputs outputs =
      OutputsFromRecords(RecordsInOrder(details_path, queries), dataset.mapping);
  auto& [reranked, nn, sr, status_counts, missing_db_pose] = outputs;
  if (missing_db_pose > 0)
    VLOC_LOG(Warning) << missing_db_pose << " queries: top database image without a pose";
  matches_out.Commit();
  const fs::path output = ShardedPath(options.output.string(), options.shard);
  const fs::path nn_path = ShardedPath(options.nn_poses.string(), options.shard);
  const fs::path sr_path = ShardedPath(options.sr_poses.string(), options.shard);
  WritePairs(output, reranked, options.pairs_format);
  WritePoses(nn_path, nn);
  WritePoses(sr_path, sr);

  provenance.AddInput(options.pairs);
  provenance.AddInput(options.query_features);
  provenance.AddInput(options.database_features);
  for (const fs::path& p : {output, matches_path, details_path, nn_path, sr_path})
    provenance.AddOutput(p);
  provenance.SetCount("queries", static_cast<int64_t>(queries.size()));
  provenance.SetCount("computed", static_cast<int64_t>(todo.size()));
  provenance.SetCount("pairs_verified", pairs_verified);
  if (options.descriptor_metric != DescriptorMetric::kEuclidean)
    provenance.SetCount("matcher_cache_hits", matchers.hits());
  for (const auto& [status, n] : status_counts) provenance.SetCount("queries_" + status, n);
  provenance.AddPhaseSeconds("match_verify_cpu", match_seconds);
  provenance.SetNote("seconds_per_query", todo.empty()
                                              ? 0.0
                                              : provenance.ToJson()["wall_seconds"].get<double>() /
                                                    static_cast<double>(todo.size()));
  for (const fs::path& p : {output, nn_path, sr_path}) provenance.WriteFor(p);
  VLOC_LOG(Info) << queries.size() << " queries: " << status_counts["verified"] << " verified, "
                 << status_counts["unverified"] << " unverified, "
                 << status_counts["empty_shortlist"] << " with an empty shortlist; "
                 << pairs_verified << " pairs in " << match_seconds << " s CPU";
  return kExitOk;
}

}  // namespace vloc
