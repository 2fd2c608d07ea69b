#include "stages/verify/verify.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <list>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <thread>

#include <opencv2/imgproc.hpp>

#include "common/image/image_io.h"
#include "common/io/dataset_options.h"
#include "common/io/format.h"
#include "common/io/kapture.h"
#include "common/io/provenance.h"
#include "common/io/text_artifacts.h"
#include "common/localize/dense_network.h"
#include "common/util/cli.h"
#include "common/util/error.h"
#include "common/util/logging.h"
#include "common/util/parallel.h"
#include "common/util/progress.h"
#include "common/util/resources.h"

namespace vloc {
namespace {

namespace fs = std::filesystem;

struct Scored {
  std::string image;
  int rank = 0;
  int inliers = 0;
  Rigid3d pose;
  std::string status = "no_pose";
  VerificationScores score;
  double relative = std::numeric_limits<double>::quiet_NaN();  // --pv-relative
  Rendering rendering;
  int scans_rendered = 0;
  double seconds = 0;
};

// query | rendering | per-cell descriptor error (dark = small; grey = not compared).
cv::Mat VerificationPicture(const cv::Mat& query, const Scored& s) {
  cv::Mat error(s.score.error_map.size(), CV_8UC3, cv::Scalar(128, 128, 128));
  for (int y = 0; y < error.rows; ++y)
    for (int x = 0; x < error.cols; ++x) {
      const float e = s.score.error_map.at<float>(y, x);
      if (!std::isfinite(e)) continue;
      const uint8_t v = static_cast<uint8_t>(std::clamp(e / 1.2f, 0.0f, 1.0f) * 255);
      error.at<cv::Vec3b>(y, x) = cv::Vec3b(v, static_cast<uint8_t>(255 - v), 0);
    }
  cv::Mat error_big;
  cv::resize(error, error_big, query.size(), 0, 0, cv::INTER_NEAREST);
  cv::Mat out;
  cv::hconcat(std::vector<cv::Mat>{query, s.rendering.rgb, error_big}, out);
  return out;
}

// Scan points kept across queries, least recently used evicted beyond `capacity` (the scans
// one query needs are all kept while it runs).
class ScanCache {
 public:
  ScanCache(const VerifyStageOptions& options, const KaptureDataset& dataset,
            const ScanIndex& scans)
      : options_(options), dataset_(dataset), scans_(scans) {}

  // The points of `ids`, loading the missing ones on `threads` threads.
  std::vector<std::shared_ptr<const ColouredPoints>> Get(const std::vector<std::string>& ids,
                                                         int threads) {
    std::vector<std::shared_ptr<const ColouredPoints>> out(ids.size());
    std::vector<int> missing;
    for (size_t i = 0; i < ids.size(); ++i) {
      auto it = points_.find(ids[i]);
      if (it != points_.end()) {
        out[i] = it->second;
        ++hits_;
      } else {
        missing.push_back(static_cast<int>(i));
      }
    }
    ParallelFor(static_cast<int>(missing.size()), threads, [&](int k) {
      const int i = missing[k];
      out[i] = std::make_shared<const ColouredPoints>(
          LoadScanPoints(dataset_.mapping, dataset_.MappingRoot(), scans_.images.at(ids[i]),
                         options_.synthesis, options_.synthesis.NeedsNormals()));
    });
    loads_ += static_cast<int64_t>(missing.size());
    for (size_t i = 0; i < ids.size(); ++i) {
      points_[ids[i]] = out[i];
      order_.remove(ids[i]);
      order_.push_front(ids[i]);
    }
    while (static_cast<int>(order_.size()) > std::max(options_.scan_cache, 0)) {
      points_.erase(order_.back());
      order_.pop_back();
    }
    return out;
  }
  int64_t hits() const { return hits_; }
  int64_t loads() const { return loads_; }

 private:
  const VerifyStageOptions& options_;
  const KaptureDataset& dataset_;
  const ScanIndex& scans_;
  std::map<std::string, std::shared_ptr<const ColouredPoints>> points_;
  std::list<std::string> order_;  // most recent first
  int64_t hits_ = 0, loads_ = 0;
};

// Everything the per-query work reads, loaded once.
struct VerifyContext {
  const VerifyStageOptions& options;
  const KaptureDataset& dataset;
  const std::map<std::string, const Camera*>& query_cameras;
  fs::path query_images;
  const ScanIndex& scans;
  const ScanGraph* graph;               // null: each candidate renders its own scan
  const std::set<int>* ignored_labels;  // null: +S off
  DenseNetwork* normal_network;         // null: normals from files or none
  ScanCache& cache;
  int threads = 1;
};

// The query's photograph and, where asked for, its normal map and ignore mask. A missing or
// unreadable map is an Error naming it.
QueryView LoadQueryView(const VerifyContext& ctx, const std::string& query) {
  QueryView view;
  view.rgb = ReadImage(ctx.query_images / query, ColorMode::kRgb);
  if (!ctx.options.query_normals.empty()) {
    const fs::path path = RecordMapPath(ctx.options.query_normals, query, ".normal.png");
    if (!fs::exists(path)) throw Error(path.string() + ": no normal map for query " + query);
    view.normals = ReadNormalMap(path, view.rgb.cols, view.rgb.rows);
  }
  if (ctx.normal_network) {
    try {
      view.normals = NormalMapFromBlob(ctx.normal_network->Forward(view.rgb).at(0), view.rgb.cols,
                                       view.rgb.rows);
    } catch (const Error& e) {
      throw Error(ctx.options.normal_model.string() + ": " + e.what());
    }
  }
  if (ctx.ignored_labels) {
    const fs::path path = RecordMapPath(ctx.options.query_labels, query, ".label.png");
    if (!fs::exists(path)) throw Error(path.string() + ": no label map for query " + query);
    const cv::Mat labels = ReadLabelMap(path, view.rgb.cols, view.rgb.rows);
    view.ignore = cv::Mat(labels.size(), CV_8UC1, cv::Scalar(0));
    for (int y = 0; y < labels.rows; ++y)
      for (int x = 0; x < labels.cols; ++x)
        if (ctx.ignored_labels->count(labels.at<uint16_t>(y, x)))
          view.ignore.at<uint8_t>(y, x) = 255;
  }
  return view;
}

// The scans a candidate from `image` renders: its own, then the linked ones.
std::vector<std::string> ScansToRender(const VerifyContext& ctx, const std::string& image) {
  auto it = ctx.scans.scan_of.find(image);
  if (it == ctx.scans.scan_of.end()) throw Error(image + ": not a posed mapping image");
  std::vector<std::string> ids = {it->second};
  if (ctx.graph) {
    auto links = ctx.graph->links.find(image);
    if (links != ctx.graph->links.end())
      for (const auto& [scan, overlap] : links->second) ids.push_back(scan);
  }
  return ids;
}

nlohmann::json CandidateRecord(const Scored& s) {
  nlohmann::json j = {{"image", s.image},
                      {"rank", s.rank},
                      {"inliers", s.inliers},
                      {"status", s.status == "pending" ? "not_rendered" : s.status}};
  if (s.status == "scored" || s.status == "empty_rendering") {
    j["score"] = s.score.score;
    j["densepv"] = s.score.densepv;
    if (std::isfinite(s.relative)) j["relative"] = s.relative;
    if (s.score.normal_cells > 0 || !s.rendering.normals.empty()) {
      j["densenv"] = s.score.densenv;
      j["densepnv"] = s.score.densepnv;
      j["normal_cells"] = s.score.normal_cells;
    }
    j["cells"] = s.score.cells;
    if (s.score.ignored_cells > 0) j["ignored_cells"] = s.score.ignored_cells;
    j["coverage"] = s.rendering.coverage;
    j["psnr"] = s.score.psnr;
    j["scans"] = s.scans_rendered;
    j["seconds"] = s.seconds;
  }
  return j;
}

// Verifies the candidates of one pose-candidates record; returns the details record.
nlohmann::json VerifyQuery(const VerifyContext& ctx, const std::string& query,
                           const nlohmann::json& rec, int64_t* scored) {
  WallTimer total;
  std::vector<Scored> cands;
  for (const nlohmann::json& c : rec.at("candidates")) {
    if (static_cast<int>(cands.size()) >= ctx.options.max_candidates) break;
    Scored s;
    s.image = c.at("image").get<std::string>();
    s.rank = c.value("rank", static_cast<int>(cands.size()));
    s.inliers = c.value("inliers", 0);
    if (c.contains("cam_from_world")) {
      s.pose = PoseFromJson(c.at("cam_from_world"));
      s.status = "pending";
    }
    cands.push_back(std::move(s));
  }
  auto cam = ctx.query_cameras.find(query);
  nlohmann::json result = {{"name", query}};
  const bool can_render = cam != ctx.query_cameras.end() && cam->second;
  WallTimer phase;
  // The scans of the candidates (and their linked scans), each loaded once.
  std::vector<std::string> scan_ids;
  std::vector<std::vector<size_t>> cand_scans(cands.size());
  for (size_t c = 0; c < cands.size(); ++c) {
    if (cands[c].status != "pending") continue;
    for (const std::string& id : ScansToRender(ctx, cands[c].image)) {
      auto it = std::find(scan_ids.begin(), scan_ids.end(), id);
      cand_scans[c].push_back(it - scan_ids.begin());
      if (it == scan_ids.end()) scan_ids.push_back(id);
    }
  }
  std::vector<std::shared_ptr<const ColouredPoints>> points;
  QueryView view;
  if (can_render) {
    view = LoadQueryView(ctx, query);
    points = ctx.cache.Get(scan_ids, ctx.threads);
  }
  const double load_seconds = phase.Seconds();
  phase.Restart();
  if (can_render) {
    ParallelFor(static_cast<int>(cands.size()), ctx.threads, [&](int i) {
      Scored& s = cands[i];
      if (s.status != "pending") return;
      WallTimer t;
      std::vector<const ColouredPoints*> render;
      for (size_t k : cand_scans[i]) render.push_back(points[k].get());
      s.scans_rendered = static_cast<int>(render.size());
      s.rendering = RenderPoints(render, *cam->second, s.pose, ctx.options.synthesis);
      s.score = ScoreRendering(view, s.rendering, ctx.options.synthesis);
      s.status = s.score.Empty(ctx.options.synthesis) ? "empty_rendering" : "scored";
      s.seconds = t.Seconds();
    });
  }
  // --pv-relative: the scored candidates ranked against each other (RelativeDensePv); one
  // scored candidate alone, or none with enough shared cells, keeps its own DensePV.
  const bool relative = ctx.options.synthesis.relative;
  if (relative) {
    std::vector<cv::Mat> maps;
    std::vector<size_t> index;
    for (size_t i = 0; i < cands.size(); ++i) {
      if (cands[i].status != "scored") continue;
      maps.push_back(cands[i].score.error_map);
      index.push_back(i);
    }
    const std::vector<double> r = RelativeDensePv(maps, ctx.options.synthesis.min_cells);
    for (size_t k = 0; k < index.size(); ++k) cands[index[k]].relative = r[k];
  }
  auto better = [&](const Scored& a, const Scored& b) {  // a ranks before b
    const bool ra = std::isfinite(a.relative), rb = std::isfinite(b.relative);
    if (relative && ra != rb) return ra;
    if (relative && ra && rb && a.relative != b.relative) return a.relative > b.relative;
    return a.score.score > b.score.score;
  };
  const double score_seconds = phase.Seconds();
  int best = -1;
  nlohmann::json list = nlohmann::json::array();
  for (size_t i = 0; i < cands.size(); ++i) {
    const Scored& s = cands[i];
    list.push_back(CandidateRecord(s));
    if (s.status == "scored" && (best < 0 || better(s, cands[best]))) best = static_cast<int>(i);
  }
  result["candidates"] = list;
  std::string status;
  if (best >= 0) {
    status = "verified";
    result["best"] = best;
    result["cam_from_world"] = PoseToJson(cands[best].pose);
    if (!ctx.options.pictures.empty()) {
      fs::create_directories(ctx.options.pictures);
      std::string file = query;
      for (char& ch : file)
        if (ch == '/') ch = '_';
      WriteImage(ctx.options.pictures / (file.substr(0, file.find_last_of('.')) + ".jpg"),
                 VerificationPicture(view.rgb, cands[best]), 85);
    }
  } else if (rec.contains("cam_from_world")) {
    status = rec.value("status", "") == "localized" ? "fallback_inliers" : "fallback_anchor";
    result["cam_from_world"] = rec.at("cam_from_world");
    result["message"] = can_render ? "no candidate could be rendered and scored"
                                   : "the query's camera model is unknown";
  } else {
    status = "unlocalized";
  }
  result["status"] = status;
  result["seconds"] = {{"load_scans", load_seconds},
                       {"render_and_score", score_seconds},
                       {"total", total.Seconds()}};
  *scored = 0;
  for (const Scored& s : cands) *scored += s.status == "scored";
  return result;
}

// The label ids of the classes to ignore, by name or superclass, from `labels`/classes.json.
std::set<int> IgnoredLabels(const fs::path& labels, const std::vector<std::string>& names) {
  const fs::path path = labels / "classes.json";
  const nlohmann::json j = ReadJsonArtifact(path, kLabelClassesFormat);
  std::set<int> ids;
  std::set<std::string> known;
  try {
    for (const nlohmann::json& c : j.at("classes")) {
      const std::string name = c.at("name").get<std::string>();
      const std::string superclass = c.value("superclass", "");
      known.insert(name);
      if (!superclass.empty()) known.insert(superclass);
      for (const std::string& n : names)
        if (n == name || n == superclass) ids.insert(c.at("id").get<int>());
    }
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(path.string(), std::string("malformed label classes: ") + e.what());
  }
  for (const std::string& n : names)
    if (!known.count(n)) {
      std::string list;
      for (const std::string& k : known) list += (list.empty() ? "" : ", ") + k;
      throw UsageError("--ignore-classes: '" + n + "' is neither a class nor a superclass of " +
                       path.string() + " (" + list + ")");
    }
  return ids;
}

}  // namespace

void VerifyStageOptions::Check() const {
  CheckOption(!dataset.empty(), "--dataset is required");
  CheckOption(threads >= 0, "--threads must be >= 0");
  if (!build_scan_graph.empty()) {
    CheckOption(candidates.empty() && output.empty(),
                "--build-scan-graph builds the graph only: leave out --candidates and --output");
    graph.Check();
    return;
  }
  CheckOption(!candidates.empty() && !output.empty(), "--candidates and --output are required");
  CheckOption(max_candidates >= 1, "--max-candidates must be >= 1");
  CheckOption(scan_cache >= 0, "--scan-cache must be >= 0");
  CheckOption(!synthesis.NeedsNormals() || !query_normals.empty() || !normal_model.empty(),
              "--score " + NameOf(VerificationScoreNames(), synthesis.score) +
                  " compares surface normals: give the query normal maps with --query-normals "
                  "or a network with --normal-model");
  CheckOption(query_normals.empty() || normal_model.empty(),
              "--query-normals and --normal-model are two sources of the same normals: give one");
  CheckOption(normal_model.empty() || fs::exists(normal_model),
              "--normal-model " + normal_model.string() + ": no such file");
  CheckOption(query_normals.empty() || fs::is_directory(query_normals),
              "--query-normals " + query_normals.string() + ": no such folder");
  CheckOption(ignore_classes.empty() || !query_labels.empty(),
              "--ignore-classes needs the query label maps (--query-labels)");
  CheckOption(query_labels.empty() || !ignore_classes.empty(),
              "--query-labels is used with --ignore-classes (the classes to leave out)");
  CheckOption(query_labels.empty() || fs::is_directory(query_labels),
              "--query-labels " + query_labels.string() + ": no such folder");
  synthesis.Check();
}

void AddVerifyOptions(CLI::App& app, VerifyStageOptions* o) {
  app.add_option("--dataset", o->dataset, "dataset root (queries, database RGB-D)")->required();
  AddDatasetPartOptions(app, &o->parts);
  app.add_option("--candidates", o->candidates,
                 "pose candidates (vloc-local-reconstruct --variant rgbd); required unless "
                 "--build-scan-graph");
  app.add_option("--output,-o", o->output, "verified poses; required unless --build-scan-graph");
  app.add_option("--build-scan-graph", o->build_scan_graph,
                 "only build the dataset's scan graph (thesis Sec. 4.4.1) into this file");
  app.add_option("--scan-graph", o->scan_graph,
                 "scan graph (--build-scan-graph): also render the scans linked to a candidate");
  app.add_option("--graph-nearest-scans", o->graph.nearest_scans,
                 "scan graph: candidate scans per image, nearest first")
      ->capture_default_str();
  app.add_option("--graph-min-overlap", o->graph.min_overlap,
                 "scan graph: fraction of an image's pixels a linked scan must see")
      ->capture_default_str();
  AddNamedOption(app, "--score", &o->synthesis.score, VerificationScoreNames(),
                 "the score that chooses the pose (densenv/densepnv need --query-normals)");
  app.add_option("--query-normals", o->query_normals,
                 "folder of query normal maps <record minus extension>.normal.png");
  app.add_option("--normal-model", o->normal_model,
                 "a network (ONNX, ...) predicting the query normals (3 x H x W, camera frame)");
  app.add_option("--normal-layer", o->normal_layer, "--normal-model: its output layer")
      ->capture_default_str();
  app.add_option("--normal-max-image-side", o->normal_network.max_image_side,
                 "--normal-model: downscale its input to this longer side (0 = no)")
      ->capture_default_str();
  app.add_option("--query-labels", o->query_labels,
                 "folder of query label maps <record minus extension>.label.png + classes.json");
  app.add_option("--ignore-classes", o->ignore_classes,
                 "classes or superclasses whose query pixels no score counts (+S), e.g. "
                 "people,transient")
      ->delimiter(',');
  app.add_option("--max-ignored", o->synthesis.max_ignored,
                 "+S: cells whose region is more ignored than this are left out")
      ->capture_default_str();
  app.add_option("--scan-cache", o->scan_cache, "scans kept in memory across queries")
      ->capture_default_str();
  app.add_option("--details", o->details, "per-query details (default <stem>.details.jsonl)");
  app.add_option("--pictures", o->pictures, "folder for a verification picture per query");
  app.add_option("--max-candidates", o->max_candidates, "candidates verified per query")
      ->capture_default_str();
  ViewSynthesisOptions& s = o->synthesis;
  app.add_option("--scan-radius-m", s.scan_radius_m, "camera centres this close form one scan")
      ->capture_default_str();
  app.add_option("--point-stride", s.point_stride, "lift every n-th pixel of a scan image")
      ->capture_default_str();
  app.add_option("--splat-px", s.splat_px, "splat size, pixels (the minimum)")
      ->capture_default_str();
  app.add_option("--max-splat-px", s.max_splat_px,
                 "> 0: splats as wide as a point's footprint, up to this; 0: fixed --splat-px")
      ->capture_default_str();
  app.add_option("--normal-window", s.normal_window,
                 "database normals: plane fit over this many pixels square")
      ->capture_default_str();
  app.add_option("--fill-iterations", s.fill_iterations, "hole-filling passes")
      ->capture_default_str();
  app.add_option("--pv-stride-px", s.stride_px, "DensePV grid step, px")->capture_default_str();
  app.add_option("--pv-width-px", s.width_px, "DensePV region width, px")->capture_default_str();
  app.add_option("--min-coverage", s.min_coverage, "rendered fraction for a cell to count")
      ->capture_default_str();
  app.add_option("--min-cells", s.min_cells, "valid cells for a score")->capture_default_str();
  app.add_option("--pv-contrast-query-only", s.contrast_in_query_only,
                 "--pv-contrast tests the query alone (true) or the query or the rendering (false)")
      ->capture_default_str();
  app.add_option("--pv-quantile", s.quantile,
                 "the quantile of the cells' similarities that scores a candidate (0.5: the "
                 "thesis's median)")
      ->capture_default_str();
  app.add_flag("--pv-relative,!--no-pv-relative", s.relative,
               "densepv: rank the candidates by their cells against the other candidates' "
               "(RelativeDensePv) instead of each alone");
  app.add_option("--pv-contrast", s.min_contrast,
                 "cells blank in both images (mean gradient below) are not compared; 0 = all")
      ->capture_default_str();
  app.add_option("--depth-png-scale", s.lift.png_scale, "metres per unit of 16-bit PNG depth")
      ->capture_default_str();
  app.add_option("--threads", o->threads, "threads (0 = all cores)")->capture_default_str();
  AddShardOption(app, &o->shard);
  app.add_flag("--overwrite", o->overwrite, "recompute queries already in the details");
}

namespace {

// --build-scan-graph: the graph of the dataset's scans, written once for every verify run.
int RunBuildScanGraph(const VerifyStageOptions& options, const nlohmann::json& resolved) {
  Provenance provenance("vloc-verify", resolved);
  const int threads = ResolveThreads(options.threads);
  const KaptureDataset dataset = ReadKaptureDataset(options.dataset, options.parts);
  const ScanIndex scans = BuildScanIndex(dataset.mapping, options.synthesis.scan_radius_m);
  VLOC_LOG(Info) << "scan graph of " << scans.scan_of.size() << " images, " << scans.images.size()
                 << " scans, " << threads << " threads";
  const ScanGraph graph = BuildScanGraph(dataset.mapping, dataset.MappingRoot(), scans,
                                         options.graph, options.synthesis.lift, threads);
  WriteScanGraph(options.build_scan_graph, graph);
  int64_t links = 0, linked_images = 0;
  for (const auto& [image, list] : graph.links) {
    links += static_cast<int64_t>(list.size());
    linked_images += !list.empty();
  }
  provenance.AddOutput(options.build_scan_graph);
  provenance.SetCount("images", static_cast<int64_t>(graph.links.size()));
  provenance.SetCount("scans", static_cast<int64_t>(scans.images.size()));
  provenance.SetCount("links", links);
  provenance.SetCount("linked_images", linked_images);
  provenance.WriteFor(options.build_scan_graph);
  VLOC_LOG(Info) << "wrote " << options.build_scan_graph.string() << ": " << links << " links, "
                 << linked_images << " of " << graph.links.size()
                 << " images linked to another scan";
  return kExitOk;
}

}  // namespace

int RunVerify(VerifyStageOptions options, const nlohmann::json& resolved) {
  if (!options.build_scan_graph.empty()) return RunBuildScanGraph(options, resolved);
  if (options.details.empty())
    options.details =
        options.output.parent_path() / (options.output.stem().string() + ".details.jsonl");
  Provenance provenance("vloc-verify", resolved);
  const int threads = ResolveThreads(options.threads);
  const KaptureDataset dataset = ReadKaptureDataset(options.dataset, options.parts);
  if (!dataset.query) throw Error(options.dataset.string() + ": dataset has no query part");
  const auto query_cameras = dataset.query->CamerasByImage();
  const fs::path query_images = RecordsDataDir(dataset.QueryRoot());
  const ScanIndex scans = BuildScanIndex(dataset.mapping, options.synthesis.scan_radius_m);
  std::optional<ScanGraph> graph;
  if (!options.scan_graph.empty()) {
    graph = ReadScanGraph(options.scan_graph, scans);
    provenance.AddInput(options.scan_graph);
  }
  std::optional<std::set<int>> ignored;
  if (!options.ignore_classes.empty())
    ignored = IgnoredLabels(options.query_labels, options.ignore_classes);
  std::map<std::string, nlohmann::json> records;
  for (nlohmann::json& r : ReadJsonLines(options.candidates, kPoseCandidatesFormat)) {
    if (!r.contains("name") || !r.contains("candidates") || !r.at("candidates").is_array())
      throw FormatError(options.candidates.string(), "a record without name or candidates");
    const std::string name = r.at("name").get<std::string>();
    records[name] = std::move(r);
  }
  std::vector<std::string> all;
  for (const auto& [name, r] : records) all.push_back(name);
  const std::vector<std::string> queries = SelectShard(all, options.shard);
  const fs::path details = ShardedPath(options.details.string(), options.shard);
  const fs::path output = ShardedPath(options.output.string(), options.shard);
  JsonLinesWriter out(details, kVerificationFormat, !options.overwrite);
  std::vector<std::string> todo = out.Pending(queries);
  // Queries whose first candidates share a scan run one after another, so that the scan cache
  // serves them (the outputs are per query: the order changes nothing but the time).
  auto first_scan = [&](const std::string& query) {
    for (const nlohmann::json& c : records.at(query).at("candidates")) {
      auto it = scans.scan_of.find(c.value("image", ""));
      if (c.contains("cam_from_world") && it != scans.scan_of.end()) return it->second;
    }
    return std::string();
  };
  std::map<std::string, std::string> order_key;
  for (const std::string& q : todo) order_key[q] = first_scan(q);
  std::stable_sort(todo.begin(), todo.end(), [&](const std::string& a, const std::string& b) {
    return order_key.at(a) < order_key.at(b);
  });
  VLOC_LOG(Info) << NameOf(VerificationScoreNames(), options.synthesis.score)
                 << (ignored ? "+S" : "") << (graph ? " with the scan graph" : "") << " for "
                 << todo.size() << " queries, up to " << options.max_candidates
                 << " candidates each, " << scans.images.size() << " scans, " << threads
                 << " threads";
  Progress progress("verify", todo.size());
  std::map<std::string, int> status_counts;
  double load_total = 0, score_total = 0, wall_total = 0;
  int64_t candidates_scored = 0;
  ScanCache cache(options, dataset, scans);
  std::unique_ptr<DenseNetwork> normal_network;
  if (!options.normal_model.empty()) {
    normal_network = std::make_unique<DenseNetwork>(options.normal_model, options.normal_network,
                                                    std::vector<std::string>{options.normal_layer});
    provenance.AddInput(options.normal_model);
  }
  const VerifyContext context{options,
                              dataset,
                              query_cameras,
                              query_images,
                              scans,
                              graph ? &*graph : nullptr,
                              ignored ? &*ignored : nullptr,
                              normal_network.get(),
                              cache,
                              threads};
  for (const std::string& query : todo) {
    int64_t scored = 0;
    const nlohmann::json result = VerifyQuery(context, query, records.at(query), &scored);
    status_counts[result.at("status").get<std::string>()]++;
    load_total += result.at("seconds").at("load_scans").get<double>();
    score_total += result.at("seconds").at("render_and_score").get<double>();
    wall_total += result.at("seconds").at("total").get<double>();
    candidates_scored += scored;
    out.Append(result);
    progress.Tick();
  }
  progress.Finish();
  out.Commit();
  std::vector<NamedPose> poses;
  for (const nlohmann::json& r : ReadJsonLines(details, kVerificationFormat))
    if (r.contains("cam_from_world"))
      poses.push_back({r.at("name").get<std::string>(), PoseFromJson(r.at("cam_from_world"))});
  std::sort(poses.begin(), poses.end(),
            [](const NamedPose& a, const NamedPose& b) { return a.name < b.name; });
  WritePoses(output, poses);
  provenance.AddInput(options.candidates);
  provenance.AddOutput(output);
  provenance.AddOutput(details);
  provenance.SetCount("queries", static_cast<int64_t>(queries.size()));
  provenance.SetCount("computed", static_cast<int64_t>(todo.size()));
  provenance.SetCount("candidates_scored", candidates_scored);
  for (const auto& [status, n] : status_counts) provenance.SetCount("queries_" + status, n);
  provenance.SetCount("scan_loads", cache.loads());
  provenance.SetCount("scan_cache_hits", cache.hits());
  provenance.AddPhaseSeconds("load_scans", load_total);
  provenance.AddPhaseSeconds("render_and_score", score_total);
  provenance.WriteFor(output);
  provenance.WriteFor(details);
  VLOC_LOG(Info) << queries.size() << " queries: " << status_counts["verified"] << " verified; "
                 << (todo.empty() ? 0.0 : wall_total / todo.size()) << " s per query, "
                 << (candidates_scored ? score_total * threads / candidates_scored : 0.0)
                 << " thread-s per candidate rendered and scored";
  return kExitOk;
}

}  // namespace vloc
