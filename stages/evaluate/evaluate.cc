#include "stages/evaluate/evaluate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/eval/plot.h"
#include "common/eval/report.h"
#include "common/eval/stage_costs.h"
#include "common/eval/pose_eval.h"
#include "common/image/image_io.h"
#include "common/io/dataset_options.h"
#include "common/io/kapture.h"
#include "common/io/provenance.h"
#include "common/io/text_artifacts.h"
#include "common/util/atomic_file.h"
#include "common/util/cli.h"
#include "common/util/error.h"
#include "common/util/logging.h"
#include "common/util/text.h"

namespace vloc {
namespace {

// The report is all or nothing: the files a run wrote are removed again if it then fails (a
// full disk), so a report folder never mixes a new table with old pictures.
struct RemoveUnlessDone {
  std::vector<fs::path> files;
  bool done = false;
  ~RemoveUnlessDone() {
    std::error_code ec;
    for (const fs::path& f : files)
      if (!done) fs::remove(f, ec);
  }
};

namespace fs = std::filesystem;

struct Method {
  std::string label;
  fs::path poses;
  std::vector<QueryError> errors;
  // Per entry of `errors`: the mean reprojection error in pixels, each point's capped at the
  // image diagonal (inf: not localized; NaN: no reference points).
  std::vector<double> reprojection_px;
  int unknown = 0;               // estimates for names without a reference
  int matched_by_file_name = 0;  // estimates named by a bare file name or camera/file
};

std::string Fixed(double v, int digits) {
  if (std::isinf(v)) return "∞";
  if (std::isnan(v)) return "-";
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << v;
  return s.str();
}

std::vector<NamedPose> LoadReference(const EvaluateOptions& o, std::string* source) {
  if (!o.reference.empty()) {
    *source = o.reference.string();
    return ReadPoses(o.reference);
  }
  const fs::path gt = o.dataset / "ground_truth" / "query_poses.txt";
  if (fs::exists(gt)) {
    *source = gt.string();
    return ReadPoses(gt);
  }
  const KaptureDataset d = ReadKaptureDataset(o.dataset, o.parts);
  if (!d.query) throw Error(o.dataset.string() + ": no query part, so no reference poses");
  std::vector<NamedPose> out;
  for (const KaptureRecord& r : d.query->records_camera) {
    if (auto pose = d.query->SensorFromWorld(r.timestamp, r.device_id))
      out.push_back({r.path, *pose});
  }
  if (out.empty()) {
    throw Error(o.dataset.string() +
                ": the queries have no poses (no ground_truth/query_poses.txt, no query "
                "trajectories); pass --reference");
  }
  *source = (d.QueryRoot() / "sensors" / "trajectories.txt").string();
  return out;
}

// The reprojection error's reference (thesis Sec. 3.5.1, Tab. 3.3): per query its reference
// 2D-3D correspondences and its camera.
struct ReprojectionReference {
  std::string source;
  std::map<std::string, std::vector<ReferencePoint>> points;
  std::map<std::string, Camera> cameras;  // per query with points
};

std::optional<ReprojectionReference> LoadReprojectionReference(const EvaluateOptions& o) {
  fs::path path = o.reference_points;
  if (path.empty()) {
    if (o.dataset.empty()) return std::nullopt;
    path = o.dataset / "ground_truth" / "query_points.txt";
    if (!fs::exists(path)) return std::nullopt;
  }
  ReprojectionReference ref;
  ref.source = path.string();
  ref.points = ReadReferencePoints(path);
  const KaptureDataset d = ReadKaptureDataset(o.dataset, o.parts);
  if (!d.query) throw Error(o.dataset.string() + ": no query part, so no query cameras");
  for (const KaptureRecord& r : d.query->records_camera) {
    if (!ref.points.count(r.path)) continue;
    const auto sensor = d.query->sensors.find(r.device_id);
    if (sensor == d.query->sensors.end() || !sensor->second.camera) {
      throw Error(r.path + ": its sensor '" + r.device_id +
                  "' has no perspective camera model, so no reprojection error");
    }
    ref.cameras.emplace(r.path, *sensor->second.camera);
  }
  // Points of images the query part does not have (a query part rebuilt from another one) are
  // left out, said in a warning, as poses without a reference are.
  int unknown = 0;
  std::string example;
  for (auto it = ref.points.begin(); it != ref.points.end();) {
    if (ref.cameras.count(it->first)) {
      ++it;
      continue;
    }
    if (unknown++ == 0) example = it->first;
    it = ref.points.erase(it);
  }
  if (unknown > 0) {
    VLOC_LOG(Warning) << path.string() << ": reference points of " << unknown
                      << " images that are not in the query part (e.g. '" << example
                      << "') left out";
  }
  if (ref.points.empty()) {
    VLOC_LOG(Warning) << path.string() << ": no reference points of this query part: no "
                      << "reprojection error";
    return std::nullopt;
  }
  return ref;
}

// The mean distance between the reference pixels and their world points projected at
// `estimate`. A point's distance is capped at the image diagonal, which is also what a point
// behind the camera (or outside the camera model's domain) counts: a pose metres off puts the
// nearest ground points behind the camera, and one such point must not make the query's error
// infinite or its mirrored projection dominate the mean.
double MeanReprojectionError(const std::vector<ReferencePoint>& points, const Camera& camera,
                             const Rigid3d& estimate) {
  const double diagonal = std::hypot(camera.width, camera.height);
  double sum = 0;
  for (const ReferencePoint& p : points) {
    const Eigen::Vector3d in_cam = estimate * p.world;
    const std::optional<Eigen::Vector2d> pixel =
        in_cam.z() > 0 ? camera.Project(in_cam) : std::nullopt;
    sum += pixel ? std::min((*pixel - p.pixel).norm(), diagonal) : diagonal;
  }
  return sum / static_cast<double>(points.size());
}

void AddReprojectionErrors(const ReprojectionReference& ref, Method* m) {
  for (const QueryError& e : m->errors) {
    auto it = ref.points.find(e.name);
    if (it == ref.points.end() || it->second.empty())
      m->reprojection_px.push_back(NAN);
    else if (!e.localized)
      m->reprojection_px.push_back(INFINITY);
    else
      m->reprojection_px.push_back(
          MeanReprojectionError(it->second, ref.cameras.at(e.name), e.estimate));
  }
}

cv::Mat Thumbnail(const fs::path& image, int width) {
  const cv::Mat rgb = ReadImage(image, ColorMode::kRgb);
  cv::Mat bgr, small;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  const double s = static_cast<double>(width) / bgr.cols;
  cv::resize(bgr, small, cv::Size(), s, s, cv::INTER_AREA);
  return small;
}

// Indoor poses may come with a picture per query, "<query key with '/' -> '_'>.jpg": match
// pictures in "X.matches/" beside "X.poses.txt" (vloc-local-reconstruct --variant rgbd), and
// verification pictures (query | rendering | error map) in "X.pictures/" beside "X.txt"
// (vloc-verify --pictures).
fs::path MatchPicturePath(const fs::path& poses, const std::string& query) {
  const std::string file = poses.filename().string();
  auto ends_with = [&](const std::string& suffix) {
    return file.size() > suffix.size() &&
           file.compare(file.size() - suffix.size(), suffix.size(), suffix) == 0;
  };
  fs::path folder;
  if (ends_with(".poses.txt"))
    folder = poses.parent_path() / (file.substr(0, file.size() - 10) + ".matches");
  else if (ends_with(".txt"))
    folder = poses.parent_path() / (file.substr(0, file.size() - 4) + ".pictures");
  else
    return {};
  std::string name = query;
  for (char& c : name)
    if (c == '/') c = '_';
  name = name.substr(0, name.find_last_of('.')) + ".jpg";
  std::error_code ec;
  return fs::is_regular_file(folder / name, ec) ? folder / name : fs::path();
}

// The database image closest to a pose (camera centre distance, viewing directions within
// 90 degrees when possible): for NN/SR poses, the image whose pose was transferred.
std::string NearestDatabaseImage(const Kapture& mapping, const Rigid3d& pose) {
  std::string best;
  double best_d = INFINITY;
  for (const KaptureRecord& r : mapping.records_camera) {
    const auto p = mapping.SensorFromWorld(r.timestamp, r.device_id);
    if (!p) continue;
    const double d = PositionError(*p, pose) + (RotationErrorDeg(*p, pose) > 90 ? 1e6 : 0) +
                     1e-3 * RotationErrorDeg(*p, pose);
    if (d < best_d) best_d = d, best = r.path;
  }
  return best;
}

// The methods to compare, with their errors against the reference. Without --run-dir, the
// folders of their pose files are where the stages' sidecars are looked for.
std::vector<Method> LoadMethods(const EvaluateOptions& options,
                                const std::vector<NamedPose>& reference, Provenance* provenance,
                                std::vector<fs::path>* run_dirs) {
  std::vector<Method> methods;
  std::map<std::string, fs::path> seen;  // label -> poses
  for (const std::string& spec : options.methods) {
    Method m;
    const size_t eq = spec.find('=');
    m.poses = eq == std::string::npos ? fs::path(spec) : fs::path(spec.substr(eq + 1));
    m.label = eq == std::string::npos ? m.poses.stem().string() : spec.substr(0, eq);
    if (m.label.empty()) throw UsageError("--method '" + spec + "': empty label");
    // One row per label: the same method named twice (two pipelines that both add it) is
    // evaluated once; one label for two pose files is an error.
    if (auto it = seen.find(m.label); it != seen.end()) {
      if (it->second == m.poses) continue;
      throw UsageError("--method label '" + m.label + "' names two pose files: " +
                       it->second.string() + " and " + m.poses.string());
    }
    seen[m.label] = m.poses;
    const std::vector<NamedPose> estimates = ReadPoses(m.poses);
    try {
      m.errors = ComputeErrors(reference, estimates, options.position_2d, &m.unknown,
                               &m.matched_by_file_name);
    } catch (const Error& e) {
      throw Error(m.poses.string() + ": " + e.what());
    }
    if (m.unknown > 0) {
      VLOC_LOG(Warning) << m.poses.string() << ": " << m.unknown
                        << " poses for names without a reference (ignored)";
    }
    if (m.matched_by_file_name > 0) {
      VLOC_LOG(Info) << m.poses.string() << ": " << m.matched_by_file_name
                     << " poses matched to their reference by file name (bare or camera/file)";
    }
    if (m.unknown > 0 && m.unknown == static_cast<int>(estimates.size())) {
      throw Error(m.poses.string() + ": none of its " + std::to_string(m.unknown) +
                  " names is a reference query (e.g. '" + estimates[0].name +
                  "'); is it a pose file of this dataset?");
    }
    provenance->AddInput(m.poses);
    if (options.run_dirs.empty()) {
      const fs::path dir = m.poses.parent_path().empty() ? fs::path(".") : m.poses.parent_path();
      if (std::find(run_dirs->begin(), run_dirs->end(), dir) == run_dirs->end())
        run_dirs->push_back(dir);
    }
    methods.push_back(std::move(m));
  }
  return methods;
}

nlohmann::json FiniteOrNull(double v) { return std::isfinite(v) ? nlohmann::json(v) : nullptr; }

// The comparison table (thesis Tab. 3.2 layout) and the quantiles into `report`; the same
// numbers as JSON (vloc.evaluation "methods") and per query as CSV.
// With 2D position errors the table also gives the median 3D error.
nlohmann::json MethodTables(const std::vector<Method>& methods,
                            const std::vector<ThresholdPair>& thresholds, bool position_2d,
                            Report* report, std::string* csv_text) {
  ReportTable& recall_table = report->recall;
  recall_table.header = {"method"};
  for (const ThresholdPair& t : thresholds) recall_table.header.push_back(t.Label());
  recall_table.header.push_back(position_2d ? "median 2D m" : "median m");
  if (position_2d) recall_table.header.push_back("median 3D m");
  for (const char* h : {"median °", "localized"}) recall_table.header.push_back(h);
  report->quantiles.header = {"method",  "pos 25%", "pos 50%", "pos 75%",
                              "rot 25%", "rot 50%", "rot 75%"};
  const bool reprojection = !methods.empty() && !methods[0].reprojection_px.empty();
  if (reprojection)
    for (const char* h : {"reproj 25% px", "reproj 50% px", "reproj 75% px"})
      report->quantiles.header.push_back(h);
  nlohmann::json json_methods = nlohmann::json::array();
  std::ostringstream csv;
  csv << "method,query,localized,position_m,rotation_deg,position_3d_m"
      << (reprojection ? ",reprojection_px" : "") << "\n";
  for (const Method& m : methods) {
    std::vector<double> pos, pos3, rot, reproj;
    int localized = 0;
    for (size_t i = 0; i < m.errors.size(); ++i) {
      const QueryError& e = m.errors[i];
      pos.push_back(e.position_m);
      pos3.push_back(e.position_3d_m);
      rot.push_back(e.rotation_deg);
      localized += e.localized;
      csv << m.label << "," << e.name << "," << (e.localized ? 1 : 0) << ","
          << (e.localized ? FormatDouble(e.position_m) : "inf") << ","
          << (e.localized ? FormatDouble(e.rotation_deg) : "inf") << ","
          << (e.localized ? FormatDouble(e.position_3d_m) : "inf");
      if (reprojection) {
        const double r = m.reprojection_px[i];
        if (!std::isnan(r)) reproj.push_back(r);
        csv << "," << (std::isnan(r) ? "" : std::isinf(r) ? "inf" : FormatDouble(r));
      }
      csv << "\n";
    }
    std::vector<std::string> row = {m.label};
    nlohmann::json recalls = nlohmann::json::array();
    for (const ThresholdPair& t : thresholds) {
      const double r = Recall(m.errors, t);
      row.push_back(Fixed(100 * r, 1));
      recalls.push_back({{"meters", t.meters}, {"degrees", t.degrees}, {"recall", r}});
    }
    row.push_back(Fixed(Quantile(pos, 0.5), 2));
    if (position_2d) row.push_back(Fixed(Quantile(pos3, 0.5), 2));
    row.push_back(Fixed(Quantile(rot, 0.5), 2));
    row.push_back(std::to_string(localized) + "/" + std::to_string(m.errors.size()));
    recall_table.rows.push_back(row);
    std::vector<std::string> quantile_row = {m.label,
                                             Fixed(Quantile(pos, 0.25), 2),
                                             Fixed(Quantile(pos, 0.5), 2),
                                             Fixed(Quantile(pos, 0.75), 2),
                                             Fixed(Quantile(rot, 0.25), 2),
                                             Fixed(Quantile(rot, 0.5), 2),
                                             Fixed(Quantile(rot, 0.75), 2)};
    if (reprojection)
      for (double q : {0.25, 0.5, 0.75}) quantile_row.push_back(Fixed(Quantile(reproj, q), 1));
    report->quantiles.rows.push_back(quantile_row);
    json_methods.push_back({{"label", m.label},
                            {"poses", m.poses.string()},
                            {"queries", m.errors.size()},
                            {"localized", localized},
                            {"unknown_names", m.unknown},
                            {"names_matched_by_file_name", m.matched_by_file_name},
                            {"recall", recalls},
                            {"position_quantiles_m",
                             {FiniteOrNull(Quantile(pos, 0.25)), FiniteOrNull(Quantile(pos, 0.5)),
                              FiniteOrNull(Quantile(pos, 0.75))}},
                            {"position_3d_quantiles_m",
                             {FiniteOrNull(Quantile(pos3, 0.25)), FiniteOrNull(Quantile(pos3, 0.5)),
                              FiniteOrNull(Quantile(pos3, 0.75))}},
                            {"rotation_quantiles_deg",
                             {FiniteOrNull(Quantile(rot, 0.25)), FiniteOrNull(Quantile(rot, 0.5)),
                              FiniteOrNull(Quantile(rot, 0.75))}}});
    if (reprojection) {
      json_methods.back()["reprojection_quantiles_px"] = {FiniteOrNull(Quantile(reproj, 0.25)),
                                                          FiniteOrNull(Quantile(reproj, 0.5)),
                                                          FiniteOrNull(Quantile(reproj, 0.75))};
      json_methods.back()["reprojection_queries"] = reproj.size();
    }
  }
  *csv_text = csv.str();
  return json_methods;
}

// Time and memory of every stage that made the evaluated poses (their provenance lineage) into
// `report`; the same as JSON (vloc.evaluation "stages").
nlohmann::json CostTable(const std::vector<Method>& methods, const std::vector<fs::path>& run_dirs,
                         Report* report) {
  std::vector<fs::path> method_files;
  for (const Method& m : methods) method_files.push_back(m.poses);
  report->timings.header = {"stage",
                            "output",
                            "wall s",
                            "CPU s",
                            "peak MB",
                            "s / query",
                            "phases (s / query; a model build: its totals)"};
  nlohmann::json json_costs = nlohmann::json::array();
  for (const StageCost& t : Lineage(ReadStageCosts(run_dirs), method_files)) {
    report->timings.rows.push_back(
        {t.tool, t.output, Fixed(t.wall, 1), Fixed(t.cpu, 1), Fixed(t.peak_rss / 1048576.0, 0),
         t.queries > 0 ? Fixed(t.wall / t.queries, 3) : "-", t.phases.empty() ? "-" : t.phases});
    json_costs.push_back({{"tool", t.tool},
                          {"output", t.output},
                          {"wall_seconds", t.wall},
                          {"cpu_seconds", t.cpu},
                          {"peak_rss_bytes", t.peak_rss},
                          {"queries", t.queries},
                          {"phases_per_query", t.phases}});
  }
  return json_costs;
}

// The CDF plots (thesis Figs. 3.3 / 3.4), one curve per method, up to the largest threshold.
void ErrorCurves(const std::vector<Method>& methods, const std::vector<ThresholdPair>& thresholds,
                 bool position_2d, Report* report) {
  CdfPlotOptions pos_plot, rot_plot;
  pos_plot.x_max = rot_plot.x_max = 0;
  for (const ThresholdPair& t : thresholds) {
    pos_plot.x_max = std::max(pos_plot.x_max, t.meters);
    rot_plot.x_max = std::max(rot_plot.x_max, t.degrees);
  }
  std::vector<PlotSeries> pos_series, rot_series;
  for (const Method& m : methods) {
    PlotSeries p{m.label, {}}, r{m.label, {}};
    for (const QueryError& e : m.errors) {
      p.values.push_back(e.position_m);
      r.values.push_back(e.rotation_deg);
    }
    pos_series.push_back(std::move(p));
    rot_series.push_back(std::move(r));
  }
  pos_plot.x_label = position_2d ? "position error (2D) [m]" : "position error [m]";
  pos_plot.title = "Queries localized within a position error";
  rot_plot.x_label = "orientation error [deg]";
  rot_plot.title = "Queries localized within an orientation error";
  report->position_cdf = PlotCdf(pos_series, pos_plot);
  report->orientation_cdf = PlotCdf(rot_series, rot_plot);
}

// Per-query examples of `method` (the last one, usually the most refined): the query, the
// database view nearest to its estimate and the chosen candidate's matches where there are
// any. A picture that cannot be read is dropped with a warning.
std::vector<ReportExample> Examples(const Method& method, const fs::path& dataset,
                                    const DatasetParts& parts, int n) {
  const KaptureDataset d = ReadKaptureDataset(dataset, parts);
  const fs::path query_images = RecordsDataDir(d.QueryRoot());
  const fs::path db_images = RecordsDataDir(d.MappingRoot());
  std::vector<ReportExample> examples;
  for (const QueryError* e : ChooseExamples(method.errors, n)) {
    ReportExample example;
    std::string database;
    if (e->localized) {
      database = NearestDatabaseImage(d.mapping, e->estimate);
      example.caption = e->name + ": " + Fixed(e->position_m, 2) + " m, " +
                        Fixed(e->rotation_deg, 2) + "° from the reference; nearest database view " +
                        database;
    } else {
      example.caption = e->name + ": not localized by " + method.label;
    }
    const fs::path matches = MatchPicturePath(method.poses, e->name);
    try {
      example.figures.push_back({Thumbnail(query_images / e->name, 320), "query", "query"});
      if (!database.empty())
        example.figures.push_back({Thumbnail(db_images / database, 320), "database",
                                   "nearest database view to the estimate"});
      const bool verification = matches.parent_path().extension() == ".pictures";
      if (!matches.empty())
        example.figures.push_back(
            {Thumbnail(matches, 760), verification ? "verification" : "matches",
             verification ? "query | rendering at the chosen pose | per-cell descriptor error "
                            "(green small, red large, grey not compared)"
                          : "correspondences of the chosen candidate (PnP inliers green)"});
    } catch (const std::exception& error) {
      VLOC_LOG(Warning) << "example picture skipped: " << error.what();
    }
    examples.push_back(std::move(example));
  }
  return examples;
}

std::string ReadTemplate(const fs::path& path) {
  if (path.empty()) return "";
  std::ifstream in(path);
  if (!in) throw Error(path.string() + ": cannot read the report template");
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

}  // namespace

void EvaluateOptions::Check() const {
  CheckOption(!methods.empty(), "at least one --method LABEL=POSES is required");
  CheckOption(!reference.empty() || !dataset.empty(), "--reference or --dataset is required");
  CheckOption(!output_dir.empty(), "--output-dir is required");
  CheckOption(reference_points.empty() || !dataset.empty(),
              "--reference-points needs --dataset (the query cameras)");
  CheckOption(examples >= 0, "--examples must be >= 0");
  ParseThresholds(thresholds);
}

void AddEvaluateOptions(CLI::App& app, EvaluateOptions* o) {
  app.add_option("--method,-m", o->methods, "LABEL=POSES (repeatable; rows of the table)")
      ->required();
  app.add_option("--reference", o->reference, "reference poses (default: from --dataset)");
  app.add_option("--dataset", o->dataset, "dataset root (reference poses, example images)");
  app.add_option("--reference-points", o->reference_points,
                 "reference 2D-3D correspondences of the queries for the reprojection error "
                 "(vloc.reference_points; default: the dataset's ground_truth/query_points.txt)");
  AddDatasetPartOptions(app, &o->parts);
  app.add_option("--thresholds", o->thresholds, "outdoor | indoor | ltvl | \"M,DEG;M,DEG\"")
      ->capture_default_str();
  app.add_flag("--position-2d", o->position_2d, "position error in the ground plane only");
  app.add_option("--output-dir,-o", o->output_dir, "report folder")->required();
  app.add_option("--run-dir", o->run_dirs, "folders with the stages' provenance sidecars");
  app.add_option("--examples", o->examples, "per-query examples in the report")
      ->capture_default_str();
  app.add_option("--title", o->title, "report title")->capture_default_str();
  app.add_option("--html-template", o->html_template,
                 "report.html template (default: common/eval/templates/report.html)");
  app.add_option("--markdown-template", o->markdown_template,
                 "report.md template (default: common/eval/templates/report.md)");
}

int RunEvaluate(const EvaluateOptions& options, const nlohmann::json& resolved_options) {
  Provenance provenance("vloc-evaluate", resolved_options);
  const std::vector<ThresholdPair> thresholds = ParseThresholds(options.thresholds);
  const std::string html_template = ReadTemplate(options.html_template);
  const std::string markdown_template = ReadTemplate(options.markdown_template);
  Report report;
  report.title = options.title;
  const std::vector<NamedPose> reference = LoadReference(options, &report.reference);
  if (reference.empty()) throw Error(report.reference + ": no reference poses");
  provenance.AddInput(report.reference);
  std::vector<fs::path> run_dirs = options.run_dirs;
  std::vector<Method> methods = LoadMethods(options, reference, &provenance, &run_dirs);
  const std::optional<ReprojectionReference> reprojection = LoadReprojectionReference(options);
  if (reprojection) {
    provenance.AddInput(reprojection->source);
    size_t with_points = 0, total_points = 0;
    std::vector<double> counts;
    for (const NamedPose& r : reference) {
      auto it = reprojection->points.find(r.name);
      if (it == reprojection->points.end() || it->second.empty()) continue;
      ++with_points;
      total_points += it->second.size();
      counts.push_back(static_cast<double>(it->second.size()));
    }
    for (Method& m : methods) AddReprojectionErrors(*reprojection, &m);
    report.quantile_note =
        "Reprojection error (thesis Tab. 3.3): per query, the mean distance in pixels between "
        "its reference 2D-3D correspondences' pixels and their 3D points projected at the "
        "estimated pose; quantiles over the " +
        std::to_string(with_points) + " of " + std::to_string(reference.size()) +
        " queries that have correspondences (" + std::to_string(total_points) + " points, median " +
        Fixed(Quantile(counts, 0.5), 0) + " per query, from " + reprojection->source +
        "). A point's error is capped at the image diagonal, which is also what a point "
        "behind the camera counts; unlocalized queries count as infinite.";
  } else {
    report.quantile_note =
        "No reprojection error: no reference 2D-3D correspondences (--reference-points, or "
        "the dataset's ground_truth/query_points.txt).";
  }
  const fs::path& out = options.output_dir;
  fs::create_directories(out);

  std::string csv;
  const nlohmann::json json_methods =
      MethodTables(methods, thresholds, options.position_2d, &report, &csv);
  report.recall_note =
      "Recall (%) = queries localized within both the position and the orientation threshold "
      "(inclusive), over all " +
      std::to_string(reference.size()) + " reference queries; missing poses count as failures. " +
      (options.position_2d ? "Position errors in the ground plane (2D: x-y of the world frame, "
                             "east-north for geo-referenced datasets; thesis Sec. 3.5.1); the "
                             "median 3D error beside."
                           : "Position errors 3D.");
  const nlohmann::json json_costs = CostTable(methods, run_dirs, &report);
  ErrorCurves(methods, thresholds, options.position_2d, &report);
  if (options.examples > 0 && !options.dataset.empty()) {
    report.examples_method = methods.back().label;
    report.examples = Examples(methods.back(), options.dataset, options.parts, options.examples);
  }
  // Both renderings before anything is written, so a bad template writes nothing.
  const std::string html = RenderReport(report, ReportFormat::kHtml, html_template);
  const std::string markdown = RenderReport(report, ReportFormat::kMarkdown, markdown_template);

  RemoveUnlessDone written;
  written.files = {out / report.position_cdf_file, out / report.orientation_cdf_file};
  WritePlot((out / report.position_cdf_file).string(), report.position_cdf);
  WritePlot((out / report.orientation_cdf_file).string(), report.orientation_cdf);
  auto write = [&](const std::string& name, const std::string& text) {
    written.files.push_back(out / name);
    WriteTextFileAtomic(out / name, [&](std::ostream& s) { s << text; });
    provenance.AddOutput(out / name);
  };
  write("table.md", report.recall.Markdown());
  write("table.txt", report.recall.Text() + "\n" + report.timings.Text());
  write("errors.csv", csv);
  write("report.md", markdown);
  write("report.html", html);
  const fs::path json_path = out / "evaluation.json";
  written.files.push_back(json_path);
  WriteJsonArtifact(json_path, kEvaluationFormat,
                    {{"reference", report.reference},
                     {"reference_points", reprojection ? nlohmann::json(reprojection->source)
                                                       : nlohmann::json(nullptr)},
                     {"position_2d", options.position_2d},
                     {"methods", json_methods},
                     {"stages", json_costs}});
  provenance.AddOutput(json_path);
  provenance.WriteFor(json_path);
  written.done = true;

  std::cout << report.recall.Text() << "\n" << report.timings.Text() << std::flush;
  VLOC_LOG(Info) << "report: " << (out / "report.html").string();
  return kExitOk;
}

}  // namespace vloc
