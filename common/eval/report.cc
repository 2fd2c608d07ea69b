#include "common/eval/report.h"

#include <algorithm>
#include <sstream>

#include <opencv2/imgcodecs.hpp>

#include "common/util/error.h"

namespace vloc {
namespace {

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

// Display width in UTF-8 code points.
size_t TextWidth(const std::string& text) {
  size_t n = 0;
  for (unsigned char c : text) n += (c & 0xC0) != 0x80;
  return n;
}

std::string ExamplesHtml(const Report& report) {
  if (report.examples.empty()) return "";
  std::ostringstream s;
  s << "<h2>Examples (" << HtmlEscape(report.examples_method) << ")</h2>\n";
  for (const ReportExample& example : report.examples) {
    s << "<div>";
    for (const ReportFigure& figure : example.figures) {
      s << "<figure><img alt=\"" << HtmlEscape(figure.alt) << "\" src=\""
        << DataUri(figure.bgr, ".jpg") << "\"><figcaption>" << HtmlEscape(figure.caption)
        << "</figcaption></figure>";
    }
    s << "<p>" << HtmlEscape(example.caption) << "</p></div>\n";
  }
  return s.str();
}

std::string ExamplesMarkdown(const Report& report) {
  if (report.examples.empty()) return "";
  std::ostringstream s;
  s << "## Examples (" << report.examples_method << ")\n\n";
  for (const ReportExample& example : report.examples) s << "- " << example.caption << "\n";
  s << "\n";
  return s.str();
}

}  // namespace

std::string HtmlEscape(const std::string& text) {
  std::string out;
  for (char c : text) {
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

std::string DataUri(const cv::Mat& bgr, const std::string& ext) {
  std::vector<uchar> bytes;
  cv::imencode(ext, bgr, bytes, {cv::IMWRITE_JPEG_QUALITY, 85});
  return std::string("data:image/") + (ext == ".png" ? "png" : "jpeg") + ";base64," + Base64(bytes);
}

std::string ReportTable::Markdown() const {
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

std::string ReportTable::Html() const {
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

std::string ReportTable::Text() const {
  std::vector<size_t> widths(header.size(), 0);
  for (size_t i = 0; i < header.size(); ++i) widths[i] = TextWidth(header[i]);
  for (const auto& r : rows)
    for (size_t i = 0; i < r.size() && i < widths.size(); ++i)
      widths[i] = std::max(widths[i], TextWidth(r[i]));
  std::ostringstream s;
  auto line = [&](const std::vector<std::string>& cells) {
    for (size_t i = 0; i < cells.size(); ++i) {
      const size_t width = i < widths.size() ? widths[i] : 0;
      const std::string pad(width - std::min(width, TextWidth(cells[i])), ' ');
      s << (i == 0 ? cells[i] + pad : pad + cells[i]) << (i + 1 < cells.size() ? "  " : "");
    }
    s << "\n";
  };
  line(header);
  for (const auto& r : rows) line(r);
  return s.str();
}

std::string RenderTemplate(const std::string& text,
                           const std::map<std::string, std::string>& values) {
  std::string out;
  size_t at = 0;
  while (true) {
    const size_t open = text.find("{{", at);
    out.append(text, at, open == std::string::npos ? std::string::npos : open - at);
    if (open == std::string::npos) return out;
    const size_t close = text.find("}}", open + 2);
    if (close == std::string::npos)
      throw Error("report template: '{{' without '}}' at character " + std::to_string(open));
    const std::string name = text.substr(open + 2, close - open - 2);
    auto value = values.find(name);
    if (value == values.end()) {
      std::string known;
      for (const auto& [key, v] : values) known += (known.empty() ? "" : ", ") + key;
      throw Error("report template: unknown name '{{" + name + "}}' (known: " + known + ")");
    }
    out += value->second;
    at = close + 2;
  }
}

std::string RenderReport(const Report& report, ReportFormat format,
                         const std::string& template_text) {
  const bool html = format == ReportFormat::kHtml;
  const std::map<std::string, std::string> values = {
      {"title", html ? HtmlEscape(report.title) : report.title},
      {"reference", html ? HtmlEscape(report.reference) : report.reference},
      {"recall_table", html ? report.recall.Html() : report.recall.Markdown()},
      {"recall_note", html ? HtmlEscape(report.recall_note) : report.recall_note},
      {"quantile_table", html ? report.quantiles.Html() : report.quantiles.Markdown()},
      {"quantile_note", html ? HtmlEscape(report.quantile_note) : report.quantile_note},
      {"position_cdf", html ? DataUri(report.position_cdf, ".png") : report.position_cdf_file},
      {"orientation_cdf",
       html ? DataUri(report.orientation_cdf, ".png") : report.orientation_cdf_file},
      {"examples", html ? ExamplesHtml(report) : ExamplesMarkdown(report)},
      {"timing_table", html ? report.timings.Html() : report.timings.Markdown()}};
  return RenderTemplate(template_text.empty() ? DefaultReportTemplate(format) : template_text,
                        values);
}

}  // namespace vloc
