#include "common/eval/report.h"

#include <gtest/gtest.h>

#include <fstream>
#include <map>

#include <nlohmann/json.hpp>

#include "common/eval/pose_eval.h"
#include "common/eval/stage_costs.h"
#include "common/util/error.h"
#include "tests/support/temp_dir.h"

namespace vloc {
namespace {

TEST(Report, TemplatesReplaceNamesAndRefuseUnknownOnes) {
  EXPECT_EQ(RenderTemplate("a {{x}} b {{y}}{{x}}", {{"x", "1"}, {"y", "<2>"}}), "a 1 b <2>1");
  EXPECT_EQ(RenderTemplate("no names { } }}", {}), "no names { } }}");
  try {
    RenderTemplate("{{recal_table}}", {{"recall_table", ""}});
    FAIL() << "an unknown name must be refused";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'{{recal_table}}' (known: recall_table)"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(RenderTemplate("x {{title", {{"title", ""}}), Error);
}

Report SmallReport() {
  Report r;
  r.title = "A & B";
  r.reference = "gt.txt";
  r.recall = {{"method", "5 m, 5°"}, {{"SR", "50.0"}, {"SR-SfM", "100.0"}}};
  r.quantiles = {{"method", "pos 50%"}, {{"SR", "1.00"}}};
  r.timings = {{"stage", "wall s"}, {{"vloc-rerank", "1.5"}}};
  r.recall_note = "note <b>";
  r.position_cdf = r.orientation_cdf = cv::Mat(4, 4, CV_8UC3, cv::Scalar(255, 255, 255));
  r.examples_method = "SR-SfM";
  r.examples.push_back({"q1: 0.5 m", {{cv::Mat(8, 8, CV_8UC3), "query", "the query"}}});
  return r;
}

TEST(Report, DefaultTemplatesRenderEverySection) {
  const Report r = SmallReport();
  const std::string html = RenderReport(r, ReportFormat::kHtml);
  EXPECT_NE(html.find("<title>A &amp; B</title>"), std::string::npos);
  EXPECT_NE(html.find("<td class=l>SR-SfM</td><td>100.0</td>"), std::string::npos);
  EXPECT_NE(html.find("note &lt;b&gt;"), std::string::npos);
  EXPECT_NE(html.find("src=\"data:image/png;base64,"), std::string::npos);
  EXPECT_NE(html.find("<h2>Examples (SR-SfM)</h2>"), std::string::npos);
  EXPECT_NE(html.find("<figcaption>the query</figcaption>"), std::string::npos);
  EXPECT_LT(html.find("Examples"), html.find("Time and memory"));
  const std::string md = RenderReport(r, ReportFormat::kMarkdown);
  EXPECT_EQ(md.rfind("# A & B\n", 0), 0u);
  EXPECT_NE(md.find("| SR-SfM | 100.0 |"), std::string::npos);
  EXPECT_NE(md.find("![position](cdf_position.png)"), std::string::npos);
  EXPECT_NE(md.find("## Examples (SR-SfM)\n\n- q1: 0.5 m\n"), std::string::npos);
  EXPECT_EQ(md.find("{{"), std::string::npos);
  // A user's template.
  EXPECT_EQ(RenderReport(r, ReportFormat::kMarkdown, "{{title}}: {{recall_note}}"),
            "A & B: note <b>");
}

TEST(Report, TextTablesAlignByCodePoints) {
  const ReportTable t{{"method", "5 m, 5°"}, {{"SR", "50.0"}, {"longer", "100.0"}}};
  EXPECT_EQ(t.Text(), "method  5 m, 5°\nSR         50.0\nlonger    100.0\n");
}

TEST(Report, ExamplesSpreadFromBestToWorstThenAFailure) {
  auto error = [](const std::string& name, bool localized, double position_m) {
    QueryError e;
    e.name = name, e.localized = localized;
    if (localized) e.position_m = position_m, e.rotation_deg = 1;
    return e;
  };
  std::vector<QueryError> errors;
  for (int i = 0; i < 5; ++i) errors.push_back(error("q" + std::to_string(i), true, 5.0 - i));
  errors.push_back(error("lost", false, 0));
  errors.push_back(error("lost2", false, 0));
  std::vector<std::string> names;
  for (const QueryError* e : ChooseExamples(errors, 3)) names.push_back(e->name);
  EXPECT_EQ(names, (std::vector<std::string>{"q4", "q2", "q0", "lost"}));
  names.clear();
  for (const QueryError* e : ChooseExamples(errors, 1)) names.push_back(e->name);
  EXPECT_EQ(names, (std::vector<std::string>{"q2", "lost"}));
  EXPECT_TRUE(ChooseExamples(errors, 0).empty());
}

TEST(StageCosts, LineageFollowsInputsBackFromTheEvaluatedFiles) {
  auto row = [](const std::string& tool, std::set<std::string> in, std::set<std::string> out) {
    StageCost c;
    c.tool = tool, c.inputs = std::move(in), c.outputs = std::move(out);
    return c;
  };
  const std::vector<StageCost> rows = {row("extract", {"/d"}, {"/r/f.h5"}),
                                       row("retrieve", {"/r/f.h5"}, {"/r/short.txt"}),
                                       row("retrieve-old", {"/r/f.h5"}, {"/r/old.txt"}),
                                       row("rerank", {"/r/short.txt", "/r/f.h5"}, {"/r/sr.txt"})};
  std::vector<std::string> tools;
  for (const StageCost& c : Lineage(rows, {"/r/sr.txt"})) tools.push_back(c.tool);
  EXPECT_EQ(tools, (std::vector<std::string>{"extract", "retrieve", "rerank"}));
  EXPECT_TRUE(Lineage(rows, {"/elsewhere.txt"}).empty());
}

TEST(StageCosts, AStageIncludesTheProcessesItRan) {
  testing::TempDir dir;
  const auto sidecar = [&](const std::string& name, const nlohmann::json& fields) {
    nlohmann::json p = {{"format", "vloc.provenance"},
                        {"version", 1},
                        {"tool", "vloc-" + name},
                        {"started_at", name},
                        {"outputs", {(dir.path() / name).string()}}};
    p.update(fields);
    std::ofstream(dir.path() / (name + ".prov.json")) << p.dump();
  };
  sidecar("colmap-user", {{"wall_seconds", 10.0},
                          {"cpu_seconds", 4.0},
                          {"peak_rss_bytes", 100},
                          {"children_cpu_seconds", 12.0},
                          {"children_peak_rss_bytes", 900}});
  sidecar("alone", {{"wall_seconds", 1.0}, {"cpu_seconds", 1.0}, {"peak_rss_bytes", 300}});
  std::map<std::string, StageCost> by_tool;
  for (const StageCost& c : ReadStageCosts({dir.path()})) by_tool[c.tool] = c;
  ASSERT_EQ(by_tool.size(), 2u);
  EXPECT_DOUBLE_EQ(by_tool["vloc-colmap-user"].cpu, 16.0);
  EXPECT_EQ(by_tool["vloc-colmap-user"].peak_rss, 900);
  EXPECT_DOUBLE_EQ(by_tool["vloc-alone"].cpu, 1.0);  // older sidecars: no children fields
  EXPECT_EQ(by_tool["vloc-alone"].peak_rss, 300);
}

}  // namespace
}  // namespace vloc
