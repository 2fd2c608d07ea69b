#pragma once
// vloc-evaluate: pose accuracy of one or more methods against reference poses (thesis Sec.
// 3.5.1, 4.5.1; common/eval/pose_eval.h), as one comparison table (rows = methods, as the
// thesis tables), error CDF plots (Figs. 3.3 / 3.4), per-stage time and peak memory read
// from the provenance sidecars of the run, and a report (Markdown + a self-contained HTML
// page with tables, plots and per-query examples).
//
// Reads:  --method LABEL=POSES (repeatable; vloc.poses or the bare benchmark format),
//         --reference POSES or --dataset (its ground_truth/query_poses.txt, else the query
//         kapture's trajectories), --run-dir (where the stages' *.prov.json are; default: the
//         folders of the pose files), --reference-points (2D-3D correspondences of the
//         queries at their reference poses for the reprojection error of thesis Tab. 3.3;
//         default: the dataset's ground_truth/query_points.txt when it exists).
// Writes: in --output-dir: evaluation.json (vloc.evaluation, written last), table.md, table.txt,
//         errors.csv,
//         cdf_position.png, cdf_orientation.png, report.md, report.html, and the provenance
//         sidecar of evaluation.json. The table is printed on stdout.

#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include "common/io/kapture.h"

namespace vloc {

struct EvaluateOptions {
  std::vector<std::string> methods;  // "LABEL=POSES" or "POSES" (label = file name)
  std::filesystem::path reference;
  // vloc.reference_points (text_artifacts.h); needs --dataset for the query cameras.
  std::filesystem::path reference_points;
  std::filesystem::path dataset;  // reference poses and images for the examples
  DatasetParts parts;             // --mapping-part, --query-part
  std::string thresholds = "outdoor";
  bool position_2d = false;  // ground-plane position error (altitude unknown)
  std::filesystem::path output_dir;
  std::vector<std::filesystem::path> run_dirs;
  int examples = 3;  // per-query examples in the report (needs --dataset)
  std::string title = "vloc evaluation";
  // Report templates (common/eval/report.h); empty: the compiled-in ones.
  std::filesystem::path html_template, markdown_template;

  void Check() const;
};

void AddEvaluateOptions(CLI::App& app, EvaluateOptions* options);
int RunEvaluate(const EvaluateOptions& options, const nlohmann::json& resolved_options);

}  // namespace vloc
