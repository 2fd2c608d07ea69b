#include "stages/evaluate/evaluate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <iostream>
#include <map>
#include <set>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/eval/plot.h"
#include "common/eval/pose_eval.h"
#include "common/image/image_io.h"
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
  int unknown = 0;
  std::map<std::string, Rigid3d> estimates;
};

struct TimingRow {
  std::string tool, output;
  double wall = 0, cpu = 0;
  int64_t peak_rss = 0, queries = -1;
  std::string phases;                     // "import 0.05, matching 0.61" seconds per computed query
  std::set<std::string> inputs, outputs;  // normalized absolute paths
};

std::string NormalPath(const std::string& path) {
  std::error_code ec;
  const fs::path absolute = fs::absolute(path, ec);
  return (ec ? fs::path(path) : absolute).lexically_normal().string();
}

// The rows that made the evaluated files: the stages whose outputs are the methods' pose files,
// then those whose outputs are inputs of these, and so on. Sidecars of other runs left in the
// same folders (older pipelines, other variants) are not part of this run's cost.
std::vector<TimingRow> Lineage(const std::vector<TimingRow>& rows,
                               const std::vector<fs::path>& method_files) {
  std::set<std::string> needed;
  for (const fs::path& f : method_files) needed.insert(NormalPath(f.string()));
  std::vector<char> used(rows.size(), 0);
  for (bool grew = true; grew;) {
    grew = false;
    for (size_t i = 0; i < rows.size(); ++i) {
      if (used[i]) continue;
      for (const std::string& o : rows[i].outputs) {
        if (needed.count(o) == 0) continue;
        used[i] = 1;
        grew = true;
        needed.insert(rows[i].inputs.begin(), rows[i].inputs.end());
        break;
      }
    }
  }
  std::vector<TimingRow> out;
  for (size_t i = 0; i < rows.size(); ++i)
    if (used[i]) out.push_back(rows[i]);
  return out;
}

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
  const KaptureDataset d = ReadKaptureDataset(o.dataset);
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

std::vector<TimingRow> ReadTimings(const std::vector<fs::path>& dirs) {
  std::vector<std::pair<std::string, TimingRow>> rows;  // (started_at, row)
  for (const fs::path& dir : dirs) {
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(dir, ec)) {
      const std::string name = entry.path().filename().string();
      if (name.size() < 10 || name.substr(name.size() - 10) != ".prov.json") continue;
      try {
        const nlohmann::json p = ReadProvenance(entry.path());
        TimingRow r;
        r.tool = p.value("tool", "?");
        r.output = name.substr(0, name.size() - 10);
        r.wall = p.value("wall_seconds", 0.0);
        r.cpu = p.value("cpu_seconds", 0.0);
        r.peak_rss = p.value("peak_rss_bytes", int64_t{0});
        if (p.contains("counts") && p["counts"].contains("queries"))
          r.queries = p["counts"]["queries"].get<int64_t>();
        // Per-query phase split (thesis Tab. 3.4) for stages that report computed queries.
        const int64_t computed =
            p.contains("counts") ? p["counts"].value("computed", r.queries) : r.queries;
        if (computed > 0 && p.contains("phase_seconds")) {
          for (const auto& [phase, sec] : p["phase_seconds"].items()) {
            if (phase == "load" || phase == "total") continue;
            std::ostringstream s;
            s << phase << " " << std::fixed << std::setprecision(3)
              << sec.get<double>() / static_cast<double>(computed);
            r.phases += (r.phases.empty() ? "" : ", ") + s.str();
          }
        }
        // Inputs are {"path": ...} objects, outputs plain paths (docs/FORMATS.md).
        const auto path_of = [](const nlohmann::json& f) {
          return f.is_string() ? f.get<std::string>() : f.value("path", std::string());
        };
        for (const auto& f : p.value("inputs", nlohmann::json::array()))
          r.inputs.insert(NormalPath(path_of(f)));
        for (const auto& f : p.value("outputs", nlohmann::json::array()))
          r.outputs.insert(NormalPath(path_of(f)));
        // A stage with several outputs writes one sidecar per output, all listing the same
        // outputs: the key groups them into one run.
        rows.emplace_back(p.value("started_at", "") + " " + r.tool + " " +
                              p.value("outputs", nlohmann::json::array()).dump(),
                          r);
      } catch (const std::exception& e) {
        VLOC_LOG(Warning) << entry.path().string() << ": skipped (" << e.what() << ")";
      }
    }
  }
  std::sort(rows.begin(), rows.end(), [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first < b.first : a.second.output < b.second.output;
  });
  std::vector<TimingRow> out;
  for (size_t i = 0; i < rows.size(); ++i) {
    if (i > 0 && rows[i].first == rows[i - 1].first) continue;
    out.push_back(rows[i].second);
  }
  return out;
}

std::string Base64(const std::vector<uchar>& bytes) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  for (size_t i = 0; i < bytes.size(); i += 3) {
    const uint32_t b0 = bytes[i], b1 = i + 1 < bytes.size() ? bytes[i + 1] : 0,
                   b2 = i + 2 < bytes.size() ? bytes[i + 2] : 0;
    const uint32_t v = (b0 << 16) | (b1 << 8) | b2;
    out += k[(v >> 18) & 63];
    out += k[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? k[(v >> 6) & 63] : '=';
    out += i + 2 < bytes.size() ? k[v & 63] : '=';
  }
  return out;
}

std::string DataUri(const cv::Mat& bgr, const std::string& ext) {
  std::vector<uchar> bytes;
  cv::imencode(ext, bgr, bytes, {cv::IMWRITE_JPEG_QUALITY, 85});
  return std::string("data:image/") + (ext == ".png" ? "png" : "jpeg") + ";base64," + Base64(bytes);
}

cv::Mat Thumbnail(const fs::path& image, int width) {
  const cv::Mat rgb = ReadImage(image, ColorMode::kRgb);
  cv::Mat bgr, small;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  const double s = static_cast<double>(width) / bgr.cols;
  cv::resize(bgr, small, cv::Size(), s, s, cv::INTER_AREA);
  return small;
}

std::string HtmlEscape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '<')
      out += "&lt;";
    else if (c == '>')
      out += "&gt;";
    else if (c == '&')
      out += "&amp;";
    else
      out += c;
  }
  return out;
}

// A report table: header row, then rows; rendered as Markdown and as HTML.
struct Table {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;

  std::string Markdown() const {
    std::ostringstream s;
    auto line = [&](const std::vector<std::string>& cells) {
      s << "|";
      for (const std::string& c : cells) s << " " << c << " |";
      s << "\n";
    };
    line(header);
    s << "|";
    for (size_t i = 0; i < header.size(); ++i) s << (i == 0 ? "---|" : "---:|");
    s << "\n";
    for (const auto& r : rows) line(r);
    return s.str();
  }
  std::string Html() const {
    std::ostringstream s;
    s << "<table><thead><tr>";
    for (const std::string& c : header) s << "<th>" << HtmlEscape(c) << "</th>";
    s << "</tr></thead><tbody>\n";
    for (const auto& r : rows) {
      s << "<tr>";
      for (size_t i = 0; i < r.size(); ++i)
        s << (i == 0 ? "<td class=l>" : "<td>") << HtmlEscape(r[i]) << "</td>";
      s << "</tr>\n";
    }
    s << "</tbody></table>\n";
    return s.str();
  }
  // Fixed-width text for the terminal.
  std::string Text() const {
    std::vector<size_t> w(header.size(), 0);
    auto width = [](const std::string& s) {  // UTF-8 code points
      size_t n = 0;
      for (unsigned char c : s) n += (c & 0xC0) != 0x80;
      return n;
    };
    for (size_t i = 0; i < header.size(); ++i) w[i] = width(header[i]);
    for (const auto& r : rows)
      for (size_t i = 0; i < r.size(); ++i) w[i] = std::max(w[i], width(r[i]));
    std::ostringstream s;
    auto line = [&](const std::vector<std::string>& cells) {
      for (size_t i = 0; i < cells.size(); ++i) {
        const std::string pad(w[i] - width(cells[i]), ' ');
        s << (i == 0 ? cells[i] + pad : pad + cells[i]) << (i + 1 < cells.size() ? "  " : "");
      }
      s << "\n";
    };
    line(header);
    for (const auto& r : rows) line(r);
    return s.str();
  }
};

struct Example {
  std::string query, database, caption;
  fs::path matches;  // a match picture of the method's chosen candidate, if it wrote one
};

// Indoor poses "X.poses.txt" (vloc-local-reconstruct --variant rgbd) may have match pictures
// in "X.matches/<query key with '/' -> '_'>.jpg".
fs::path MatchPicturePath(const fs::path& poses, const std::string& query) {
  const std::string stem = poses.filename().string();
  const std::string suffix = ".poses.txt";
  if (stem.size() <= suffix.size() ||
      stem.compare(stem.size() - suffix.size(), suffix.size(), suffix))
    return {};
  std::string name = query;
  for (char& c : name)
    if (c == '/') c = '_';
  name = name.substr(0, name.find_last_of('.')) + ".jpg";
  const fs::path path =
      poses.parent_path() / (stem.substr(0, stem.size() - suffix.size()) + ".matches") / name;
  std::error_code ec;
  return fs::is_regular_file(path, ec) ? path : fs::path();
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

}  // namespace

void EvaluateOptions::Check() const {
  CheckOption(!methods.empty(), "at least one --method LABEL=POSES is required");
  CheckOption(!reference.empty() || !dataset.empty(), "--reference or --dataset is required");
  CheckOption(!output_dir.empty(), "--output-dir is required");
  CheckOption(examples >= 0, "--examples must be >= 0");
  ParseThresholds(thresholds);
}

void AddEvaluateOptions(CLI::App& app, EvaluateOptions* o) {
  app.add_option("--method,-m", o->methods, "LABEL=POSES (repeatable; rows of the table)")
      ->required();
  app.add_option("--reference", o->reference, "reference poses (default: from --dataset)");
  app.add_option("--dataset", o->dataset, "dataset root (reference poses, example images)");
  app.add_option("--thresholds", o->thresholds, "outdoor | indoor | ltvl | \"M,DEG;M,DEG\"")
      ->capture_default_str();
  app.add_flag("--position-2d", o->position_2d, "position error in the ground plane only");
  app.add_option("--output-dir,-o", o->output_dir, "report folder")->required();
  app.add_option("--run-dir", o->run_dirs, "folders with the stages' provenance sidecars");
  app.add_option("--examples", o->examples, "per-query examples in the report")
      ->capture_default_str();
  app.add_option("--title", o->title, "report title")->capture_default_str();
}

int RunEvaluate(const EvaluateOptions& options, const nlohmann::json& resolved_options) {
  Provenance provenance("vloc-evaluate", resolved_options);
  const std::vector<ThresholdPair> thresholds = ParseThresholds(options.thresholds);
  std::string reference_source;
  const std::vector<NamedPose> reference = LoadReference(options, &reference_source);
  if (reference.empty()) throw Error(reference_source + ": no reference poses");
  provenance.AddInput(reference_source);

  std::vector<Method> methods;
  std::vector<fs::path> run_dirs = options.run_dirs;
  for (const std::string& spec : options.methods) {
    Method m;
    const size_t eq = spec.find('=');
    m.poses = eq == std::string::npos ? fs::path(spec) : fs::path(spec.substr(eq + 1));
    m.label = eq == std::string::npos ? m.poses.stem().string() : spec.substr(0, eq);
    if (m.label.empty()) throw UsageError("--method '" + spec + "': empty label");
    const std::vector<NamedPose> estimates = ReadPoses(m.poses);
    try {
      m.errors = ComputeErrors(reference, estimates, options.position_2d, &m.unknown);
    } catch (const Error& e) {
      throw Error(m.poses.string() + ": " + e.what());
    }
    for (const NamedPose& p : estimates) m.estimates.emplace(p.name, p.cam_from_world);
    if (m.unknown > 0) {
      VLOC_LOG(Warning) << m.poses.string() << ": " << m.unknown
                        << " poses for names without a reference (ignored)";
    }
    provenance.AddInput(m.poses);
    if (options.run_dirs.empty()) {
      const fs::path dir = m.poses.parent_path().empty() ? fs::path(".") : m.poses.parent_path();
      if (std::find(run_dirs.begin(), run_dirs.end(), dir) == run_dirs.end())
        run_dirs.push_back(dir);
    }
    methods.push_back(std::move(m));
  }
  const fs::path& out = options.output_dir;
  fs::create_directories(out);

  // The comparison table (thesis Tab. 3.2 layout) and the quantiles.
  Table recall_table;
  recall_table.header = {"method"};
  for (const ThresholdPair& t : thresholds) recall_table.header.push_back(t.Label());
  for (const char* h : {"median m", "median °", "localized"}) recall_table.header.push_back(h);
  Table quantile_table;
  quantile_table.header = {"method",  "pos 25%", "pos 50%", "pos 75%",
                           "rot 25%", "rot 50%", "rot 75%"};
  nlohmann::json json_methods = nlohmann::json::array();
  std::ostringstream csv;
  csv << "method,query,localized,position_m,rotation_deg\n";
  for (const Method& m : methods) {
    std::vector<double> pos, rot;
    int localized = 0;
    for (const QueryError& e : m.errors) {
      pos.push_back(e.position_m);
      rot.push_back(e.rotation_deg);
      localized += e.localized;
      csv << m.label << "," << e.name << "," << (e.localized ? 1 : 0) << ","
          << (e.localized ? FormatDouble(e.position_m) : "inf") << ","
          << (e.localized ? FormatDouble(e.rotation_deg) : "inf") << "\n";
    }
    std::vector<std::string> row = {m.label};
    nlohmann::json recalls = nlohmann::json::array();
    for (const ThresholdPair& t : thresholds) {
      const double r = Recall(m.errors, t);
      row.push_back(Fixed(100 * r, 1));
      recalls.push_back({{"meters", t.meters}, {"degrees", t.degrees}, {"recall", r}});
    }
    row.push_back(Fixed(Quantile(pos, 0.5), 2));
    row.push_back(Fixed(Quantile(rot, 0.5), 2));
    row.push_back(std::to_string(localized) + "/" + std::to_string(m.errors.size()));
    recall_table.rows.push_back(row);
    quantile_table.rows.push_back({m.label, Fixed(Quantile(pos, 0.25), 2),
                                   Fixed(Quantile(pos, 0.5), 2), Fixed(Quantile(pos, 0.75), 2),
                                   Fixed(Quantile(rot, 0.25), 2), Fixed(Quantile(rot, 0.5), 2),
                                   Fixed(Quantile(rot, 0.75), 2)});
    auto finite_or_null = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nullptr; };
    json_methods.push_back(
        {{"label", m.label},
         {"poses", m.poses.string()},
         {"queries", m.errors.size()},
         {"localized", localized},
         {"unknown_names", m.unknown},
         {"recall", recalls},
         {"position_quantiles_m",
          {finite_or_null(Quantile(pos, 0.25)), finite_or_null(Quantile(pos, 0.5)),
           finite_or_null(Quantile(pos, 0.75))}},
         {"rotation_quantiles_deg",
          {finite_or_null(Quantile(rot, 0.25)), finite_or_null(Quantile(rot, 0.5)),
           finite_or_null(Quantile(rot, 0.75))}}});
  }

  // Time and memory of every stage that made the evaluated poses (their provenance lineage).
  std::vector<fs::path> method_files;
  for (const Method& m : methods) method_files.push_back(m.poses);
  const std::vector<TimingRow> timings = Lineage(ReadTimings(run_dirs), method_files);
  Table timing_table;
  timing_table.header = {
      "stage", "output", "wall s", "CPU s", "peak MB", "s / query", "phases (s / query)"};
  nlohmann::json json_timings = nlohmann::json::array();
  for (const TimingRow& t : timings) {
    timing_table.rows.push_back(
        {t.tool, t.output, Fixed(t.wall, 1), Fixed(t.cpu, 1), Fixed(t.peak_rss / 1048576.0, 0),
         t.queries > 0 ? Fixed(t.wall / t.queries, 3) : "-", t.phases.empty() ? "-" : t.phases});
    json_timings.push_back({{"tool", t.tool},
                            {"output", t.output},
                            {"wall_seconds", t.wall},
                            {"cpu_seconds", t.cpu},
                            {"peak_rss_bytes", t.peak_rss},
                            {"queries", t.queries},
                            {"phases_per_query", t.phases}});
  }

  // CDF plots, one curve per method.
  double x_max_m = 0, x_max_deg = 0;
  for (const ThresholdPair& t : thresholds) {
    x_max_m = std::max(x_max_m, t.meters);
    x_max_deg = std::max(x_max_deg, t.degrees);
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
  CdfPlotOptions pos_plot;
  pos_plot.x_max = x_max_m;
  pos_plot.x_label = options.position_2d ? "position error (2D) [m]" : "position error [m]";
  pos_plot.title = "Queries localized within a position error";
  CdfPlotOptions rot_plot;
  rot_plot.x_max = x_max_deg;
  rot_plot.x_label = "orientation error [deg]";
  rot_plot.title = "Queries localized within an orientation error";
  const cv::Mat pos_img = PlotCdf(pos_series, pos_plot);
  const cv::Mat rot_img = PlotCdf(rot_series, rot_plot);
  RemoveUnlessDone written;
  written.files = {out / "cdf_position.png", out / "cdf_orientation.png"};
  WritePlot((out / "cdf_position.png").string(), pos_img);
  WritePlot((out / "cdf_orientation.png").string(), rot_img);

  // Per-query examples of the last method (usually the most refined): best, median and worst
  // localized queries, and a failure if any.
  std::vector<Example> examples;
  std::string example_method;
  if (options.examples > 0 && !options.dataset.empty()) {
    const KaptureDataset d = ReadKaptureDataset(options.dataset);
    const Method& m = methods.back();
    example_method = m.label;
    std::vector<const QueryError*> sorted;
    const QueryError* failure = nullptr;
    for (const QueryError& e : m.errors) {
      if (e.localized)
        sorted.push_back(&e);
      else if (!failure)
        failure = &e;
    }
    std::sort(sorted.begin(), sorted.end(), [](const QueryError* a, const QueryError* b) {
      return a->position_m < b->position_m;
    });
    std::vector<const QueryError*> chosen;
    const int n = options.examples;
    for (int k = 0; k < n && !sorted.empty(); ++k) {
      const size_t i = n == 1 ? sorted.size() / 2 : (sorted.size() - 1) * k / (n - 1);
      if (std::find(chosen.begin(), chosen.end(), sorted[i]) == chosen.end())
        chosen.push_back(sorted[i]);
    }
    if (failure) chosen.push_back(failure);
    for (const QueryError* e : chosen) {
      Example ex;
      ex.query = e->name;
      ex.matches = MatchPicturePath(m.poses, e->name);
      if (e->localized) {
        ex.database = NearestDatabaseImage(d.mapping, m.estimates.at(e->name));
        ex.caption = e->name + ": " + Fixed(e->position_m, 2) + " m, " + Fixed(e->rotation_deg, 2) +
                     "° from the reference; nearest database view " + ex.database;
      } else {
        ex.caption = e->name + ": not localized by " + m.label;
      }
      examples.push_back(ex);
    }
    // Thumbnails are embedded below; a missing image only drops the picture.
    for (Example& ex : examples) {
      ex.query = (RecordsDataDir(d.QueryRoot()) / ex.query).string();
      if (!ex.database.empty())
        ex.database = (RecordsDataDir(d.MappingRoot()) / ex.database).string();
    }
  }

  // The report: Markdown beside the PNGs, HTML self-contained (images inlined).
  std::ostringstream md, html;
  const std::string table_note =
      "Recall (%) = queries localized within both the position and the orientation threshold "
      "(inclusive), over all " +
      std::to_string(reference.size()) + " reference queries; missing poses count as failures. " +
      (options.position_2d ? "Position errors in the ground plane (2D)." : "Position errors 3D.");
  md << "# " << options.title << "\n\nReference: `" << reference_source << "`\n\n"
     << "## Recall\n\n"
     << recall_table.Markdown() << "\n"
     << table_note << "\n\n"
     << "## Error quantiles (m, °)\n\n"
     << quantile_table.Markdown() << "\n"
     << "## Error curves\n\n![position](cdf_position.png)\n![orientation](cdf_orientation.png)\n\n"
     << "## Time and memory per stage\n\n"
     << timing_table.Markdown() << "\n";
  html << "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>" << HtmlEscape(options.title)
       << "</title><style>body{font-family:sans-serif;margin:2em;max-width:1100px;color:#222}"
          "table{border-collapse:collapse;margin:0.5em 0 1em}td,th{border:1px solid #bbb;"
          "padding:3px 8px;text-align:right}td.l{text-align:left}th{background:#eee}"
          "figure{display:inline-block;margin:0 1em 1em 0;vertical-align:top}"
          "figcaption{font-size:90%;max-width:420px}img{border:1px solid #ccc}"
          ".note{font-size:90%;color:#555}</style></head><body>\n"
       << "<h1>" << HtmlEscape(options.title)
       << "</h1>\n<p class=note>Reference: " << HtmlEscape(reference_source)
       << "</p>\n<h2>Recall</h2>\n"
       << recall_table.Html() << "<p class=note>" << HtmlEscape(table_note)
       << "</p>\n<h2>Error quantiles (m, °)</h2>\n"
       << quantile_table.Html() << "<h2>Error curves</h2>\n<img alt=\"position CDF\" src=\""
       << DataUri(pos_img, ".png") << "\">\n<img alt=\"orientation CDF\" src=\""
       << DataUri(rot_img, ".png") << "\">\n";
  if (!examples.empty()) {
    md << "## Examples (" << example_method << ")\n\n";
    html << "<h2>Examples (" << HtmlEscape(example_method) << ")</h2>\n";
    for (const Example& ex : examples) {
      md << "- " << ex.caption << "\n";
      html << "<div>";
      try {
        html << "<figure><img alt=\"query\" src=\"" << DataUri(Thumbnail(ex.query, 320), ".jpg")
             << "\"><figcaption>query</figcaption></figure>";
        if (!ex.database.empty())
          html << "<figure><img alt=\"database\" src=\""
               << DataUri(Thumbnail(ex.database, 320), ".jpg")
               << "\"><figcaption>nearest database view to the estimate</figcaption></figure>";
        if (!ex.matches.empty())
          html << "<figure><img alt=\"matches\" src=\""
               << DataUri(Thumbnail(ex.matches, 760), ".jpg")
               << "\"><figcaption>correspondences of the chosen candidate (PnP inliers green)"
                  "</figcaption></figure>";
      } catch (const std::exception& e) {
        VLOC_LOG(Warning) << "example picture skipped: " << e.what();
      }
      html << "<p>" << HtmlEscape(ex.caption) << "</p></div>\n";
    }
    md << "\n";
  }
  html << "<h2>Time and memory per stage</h2>\n" << timing_table.Html() << "</body></html>\n";

  auto write = [&](const std::string& name, const std::string& text) {
    written.files.push_back(out / name);
    WriteTextFileAtomic(out / name, [&](std::ostream& s) { s << text; });
    provenance.AddOutput(out / name);
  };
  write("table.md", recall_table.Markdown());
  write("table.txt", recall_table.Text() + "\n" + timing_table.Text());
  write("errors.csv", csv.str());
  write("report.md", md.str());
  write("report.html", html.str());
  const fs::path json_path = out / "evaluation.json";
  written.files.push_back(json_path);
  WriteJsonArtifact(json_path, kEvaluationFormat,
                    {{"reference", reference_source},
                     {"position_2d", options.position_2d},
                     {"methods", json_methods},
                     {"stages", json_timings}});
  provenance.AddOutput(json_path);
  provenance.WriteFor(json_path);
  written.done = true;

  std::cout << recall_table.Text() << "\n" << timing_table.Text() << std::flush;
  VLOC_LOG(Info) << "report: " << (out / "report.html").string();
  return kExitOk;
}

}  // namespace vloc
