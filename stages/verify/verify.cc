#include "stages/verify/verify.h"

#include <algorithm>
#include <map>
#include <memory>
#include <thread>

#include <opencv2/imgproc.hpp>

#include "common/image/image_io.h"
#include "common/io/dataset_options.h"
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

struct Scored {
  std::string image;
  int rank = 0;
  int inliers = 0;
  Rigid3d pose;
  std::string status = "no_pose";
  DensePvScore score;
  Rendering rendering;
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

// Everything the per-query work reads, loaded once.
struct VerifyContext {
  const VerifyStageOptions& options;
  const KaptureDataset& dataset;
  const std::map<std::string, const Camera*>& query_cameras;
  fs::path query_images;
  const ScanIndex& scans;
  int threads = 1;
};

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
  // The scans of the candidates, each loaded once.
  std::vector<std::string> scan_ids;
  for (const Scored& s : cands) {
    if (s.status != "pending") continue;
    auto it = ctx.scans.scan_of.find(s.image);
    if (it == ctx.scans.scan_of.end()) throw Error(s.image + ": not a posed mapping image");
    if (std::find(scan_ids.begin(), scan_ids.end(), it->second) == scan_ids.end())
      scan_ids.push_back(it->second);
  }
  std::vector<ColouredPoints> points(scan_ids.size());
  cv::Mat query_rgb;
  if (can_render) {
    query_rgb = ReadImage(ctx.query_images / query, ColorMode::kRgb);
    ParallelFor(static_cast<int>(scan_ids.size()), ctx.threads, [&](int i) {
      points[i] = LoadScanPoints(ctx.dataset.mapping, ctx.dataset.MappingRoot(),
                                 ctx.scans.images.at(scan_ids[i]), ctx.options.synthesis);
    });
  }
  const double load_seconds = phase.Seconds();
  phase.Restart();
  if (can_render) {
    ParallelFor(static_cast<int>(cands.size()), ctx.threads, [&](int i) {
      Scored& s = cands[i];
      if (s.status != "pending") return;
      WallTimer t;
      const size_t k = std::find(scan_ids.begin(), scan_ids.end(), ctx.scans.scan_of.at(s.image)) -
                       scan_ids.begin();
      s.rendering = RenderPoints(points[k], *cam->second, s.pose, ctx.options.synthesis);
      s.score = ScoreDensePv(query_rgb, s.rendering, ctx.options.synthesis);
      s.status = s.score.cells >= ctx.options.synthesis.min_cells ? "scored" : "empty_rendering";
      s.seconds = t.Seconds();
    });
  }
  const double score_seconds = phase.Seconds();
  int best = -1;
  nlohmann::json list = nlohmann::json::array();
  for (size_t i = 0; i < cands.size(); ++i) {
    const Scored& s = cands[i];
    nlohmann::json j = {{"image", s.image},
                        {"rank", s.rank},
                        {"inliers", s.inliers},
                        {"status", s.status == "pending" ? "not_rendered" : s.status}};
    if (s.status == "scored" || s.status == "empty_rendering") {
      j["densepv"] = s.score.score;
      j["cells"] = s.score.cells;
      j["coverage"] = s.rendering.coverage;
      j["seconds"] = s.seconds;
    }
    list.push_back(j);
    if (s.status == "scored" && (best < 0 || s.score.score > cands[best].score.score))
      best = static_cast<int>(i);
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
                 VerificationPicture(query_rgb, cands[best]), 85);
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

}  // namespace

void VerifyStageOptions::Check() const {
  CheckOption(!dataset.empty() && !candidates.empty() && !output.empty(),
              "--dataset, --candidates and --output are required");
  CheckOption(max_candidates >= 1, "--max-candidates must be >= 1");
  CheckOption(threads >= 0, "--threads must be >= 0");
  synthesis.Check();
}

void AddVerifyOptions(CLI::App& app, VerifyStageOptions* o) {
  app.add_option("--dataset", o->dataset, "dataset root (queries, database RGB-D)")->required();
  AddDatasetPartOptions(app, &o->parts);
  app.add_option("--candidates", o->candidates,
                 "pose candidates (vloc-local-reconstruct --variant rgbd)")
      ->required();
  app.add_option("--output,-o", o->output, "verified poses")->required();
  app.add_option("--details", o->details, "per-query details (default <stem>.details.jsonl)");
  app.add_option("--pictures", o->pictures, "folder for a verification picture per query");
  app.add_option("--max-candidates", o->max_candidates, "candidates verified per query")
      ->capture_default_str();
  ViewSynthesisOptions& s = o->synthesis;
  app.add_option("--scan-radius-m", s.scan_radius_m, "camera centres this close form one scan")
      ->capture_default_str();
  app.add_option("--point-stride", s.point_stride, "lift every n-th pixel of a scan image")
      ->capture_default_str();
  app.add_option("--splat-px", s.splat_px, "splat size, pixels")->capture_default_str();
  app.add_option("--fill-iterations", s.fill_iterations, "hole-filling passes")
      ->capture_default_str();
  app.add_option("--pv-stride-px", s.stride_px, "DensePV grid step, px")->capture_default_str();
  app.add_option("--pv-width-px", s.width_px, "DensePV region width, px")->capture_default_str();
  app.add_option("--min-coverage", s.min_coverage, "rendered fraction for a cell to count")
      ->capture_default_str();
  app.add_option("--min-cells", s.min_cells, "valid cells for a score")->capture_default_str();
  app.add_option("--pv-contrast", s.min_contrast,
                 "cells blank in both images (mean gradient below) are not compared; 0 = all")
      ->capture_default_str();
  app.add_option("--depth-png-scale", s.lift.png_scale, "metres per unit of 16-bit PNG depth")
      ->capture_default_str();
  app.add_option("--threads", o->threads, "threads (0 = all cores)")->capture_default_str();
  AddShardOption(app, &o->shard);
  app.add_flag("--overwrite", o->overwrite, "recompute queries already in the details");
}

int RunVerify(VerifyStageOptions options, const nlohmann::json& resolved) {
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
  const std::vector<std::string> todo = out.Pending(queries);
  VLOC_LOG(Info) << "DensePV for " << todo.size() << " queries, up to " << options.max_candidates
                 << " candidates each, " << scans.images.size() << " scans, " << threads
                 << " threads";
  Progress progress("verify", todo.size());
  std::map<std::string, int> status_counts;
  double load_total = 0, score_total = 0, wall_total = 0;
  int64_t candidates_scored = 0;
  const VerifyContext context{options, dataset, query_cameras, query_images, scans, threads};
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
  WritePoses(output, poses);
  provenance.AddInput(options.candidates);
  provenance.AddOutput(output);
  provenance.AddOutput(details);
  provenance.SetCount("queries", static_cast<int64_t>(queries.size()));
  provenance.SetCount("computed", static_cast<int64_t>(todo.size()));
  provenance.SetCount("candidates_scored", candidates_scored);
  for (const auto& [status, n] : status_counts) provenance.SetCount("queries_" + status, n);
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
