#pragma once
// The evaluation report (vloc-evaluate): tables, error curves and per-query examples, rendered
// into two templates that a person can edit — common/eval/templates/report.html (a
// self-contained page, images inlined) and report.md (beside the PNG curves). The templates are
// compiled in; vloc-evaluate --html-template / --markdown-template read others at run time.
//
// Template syntax: "{{name}}" is replaced by the value of `name`; any other text is kept as
// it is. Names (HTML values are escaped or rendered as HTML, Markdown values as Markdown):
//   title, reference       the report title and where the reference poses came from
//   recall_table           recall at each threshold, median errors, localized (thesis Tab. 3.2)
//   recall_note            how recall is counted
//   quantile_table         error quantiles (position, orientation, reprojection)
//   quantile_note          which reference points the reprojection error uses
//   position_cdf, orientation_cdf   the curves (HTML: data URIs; Markdown: the PNG file names)
//   examples               the per-query examples section (empty without examples)
//   timing_table           time and memory per stage
// A name the renderer does not know is an error naming it, so a typo cannot pass silently.

#include <map>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace vloc {

std::string HtmlEscape(const std::string& text);
// An image as a data URI ("data:image/png;base64,..."), encoded as `ext` (".png", ".jpg").
std::string DataUri(const cv::Mat& bgr, const std::string& ext);

// A report table: a header row, then rows; the first column is left-aligned, the others right.
struct ReportTable {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;

  std::string Markdown() const;
  std::string Html() const;
  std::string Text() const;  // fixed width, for the terminal
};

struct ReportFigure {
  cv::Mat bgr;
  std::string alt, caption;
};

struct ReportExample {
  std::string caption;
  std::vector<ReportFigure> figures;  // may be empty (a picture that could not be read)
};

struct Report {
  std::string title, reference;
  ReportTable recall, quantiles, timings;
  std::string recall_note, quantile_note;
  cv::Mat position_cdf, orientation_cdf;  // BGR
  std::string position_cdf_file = "cdf_position.png", orientation_cdf_file = "cdf_orientation.png";
  std::string examples_method;  // the method whose queries the examples show
  std::vector<ReportExample> examples;
};

enum class ReportFormat { kHtml, kMarkdown };

const std::string& DefaultReportTemplate(ReportFormat format);

// Replaces every {{name}} of `text` by values.at(name); throws Error naming an unknown name or
// an unclosed "{{".
std::string RenderTemplate(const std::string& text,
                           const std::map<std::string, std::string>& values);

// The report in `format` through `template_text` (DefaultReportTemplate if empty).
std::string RenderReport(const Report& report, ReportFormat format,
                         const std::string& template_text = "");

}  // namespace vloc
