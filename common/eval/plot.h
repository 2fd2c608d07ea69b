#pragma once
// Error curves as pictures (thesis Figs. 3.3 / 3.4): the cumulative distribution of an error
// per method — for each x, the fraction of queries whose error is <= x — drawn with OpenCV on
// a white canvas with axes, grid, tick labels and a legend. Failures (infinite errors) never
// count, so a curve ends below 1 when queries were not localized.

#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace vloc {

struct PlotSeries {
  std::string label;
  std::vector<double> values;  // one per query; +inf = not localized
};

struct CdfPlotOptions {
  double x_max = 30;  // right end of the x axis (units of the values)
  std::string x_label = "position error [m]";
  std::string title;
  int width = 820;
  int height = 520;
};

// BGR 8-bit image.
cv::Mat PlotCdf(const std::vector<PlotSeries>& series, const CdfPlotOptions& options);

// Lines through points (x, y), y in [0, 1] (precision, recall, ...), with markers.
struct PlotLine {
  std::string label;
  std::vector<double> x, y;
};
struct LinePlotOptions {
  double x_max = 1;
  std::string x_label, y_label, title;
  int width = 820;
  int height = 520;
};
cv::Mat PlotLines(const std::vector<PlotLine>& lines, const LinePlotOptions& options);

// Writes PNG/JPEG by extension, atomically; throws Error on failure.
void WritePlot(const std::string& path, const cv::Mat& image);

}  // namespace vloc
