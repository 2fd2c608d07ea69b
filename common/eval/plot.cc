#include "common/eval/plot.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/util/atomic_file.h"
#include "common/util/error.h"

namespace vloc {

namespace {

// Distinct colours (BGR), colour-blind friendly (Okabe-Ito).
const cv::Scalar kColours[] = {{178, 114, 0}, {0, 94, 213},   {115, 158, 0},  {167, 121, 204},
                               {0, 159, 230}, {233, 180, 86}, {66, 228, 240}, {0, 0, 0}};

constexpr size_t kNumColours = sizeof(kColours) / sizeof(kColours[0]);

// A polyline in series i's style: the colours in turn, solid for the first eight series, then
// dashed, then dotted, so that a table of up to 24 methods gives 24 distinct curves.
void StyledPolyline(cv::Mat& img, const std::vector<cv::Point>& pts, size_t i, int thickness) {
  const cv::Scalar colour = kColours[i % kNumColours];
  const size_t style = (i / kNumColours) % 3;
  if (style == 0 || pts.size() < 2) {
    cv::polylines(img, pts, false, colour, thickness, cv::LINE_AA);
    return;
  }
  const double on = style == 1 ? 9.0 : 1.5, off = style == 1 ? 8.0 : 6.0;  // px; AA caps add ~2
  double phase = 0;  // distance along the current on/off period
  for (size_t k = 1; k < pts.size(); ++k) {
    const cv::Point2d a = pts[k - 1], b = pts[k];
    const double length = cv::norm(b - a);
    double t = 0;
    while (t < length) {
      const bool drawing = phase < on;
      const double step = std::min(length - t, (drawing ? on : on + off) - phase);
      if (drawing && step > 0) {
        const cv::Point2d p = a + (b - a) * (t / length), q = a + (b - a) * ((t + step) / length);
        cv::line(img, p, q, colour, thickness, cv::LINE_AA);
      }
      t += step;
      phase += step;
      if (phase >= on + off) phase = 0;
      if (step <= 0) break;
    }
  }
}

std::string TickText(double v) {
  std::ostringstream s;
  s << (std::abs(v) < 1e-12 ? 0.0 : v);
  return s.str();
}

// A "nice" step (1, 2 or 5 x 10^k) giving about `n` ticks over `range`.
double NiceStep(double range, int n) {
  const double raw = range / n;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * p >= raw) return m * p;
  return 10 * p;
}

}  // namespace

namespace {

// A canvas with axes [0, x_max] x [0, 1], grid, ticks, labels and title; px() maps data to
// pixels; Legend() adds series i of n in the lower right.
struct Frame {
  cv::Mat img;
  int left = 70, right = 20, top = 20, bottom = 60, w = 0, h = 0;
  double x_max = 1;
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  const cv::Scalar ink{40, 40, 40};

  Frame(int width, int height, double x_max_, const std::string& x_label,
        const std::string& y_label, const std::string& title)
      : img(height, width, CV_8UC3, cv::Scalar(255, 255, 255)), x_max(x_max_) {
    if (!(x_max > 0)) throw Error("plot: x_max must be > 0");
    top = title.empty() ? 20 : 44;
    w = width - left - right, h = height - top - bottom;
    const cv::Scalar grid(225, 225, 225);
    const double step = NiceStep(x_max, 6);
    for (double x = 0; x <= x_max * (1 + 1e-9); x += step) {
      cv::line(img, px(x, 0), px(x, 1), grid, 1);
      const std::string t = TickText(x);
      const cv::Size s = cv::getTextSize(t, font, 0.45, 1, nullptr);
      cv::putText(img, t, px(x, 0) + cv::Point(-s.width / 2, 20), font, 0.45, ink, 1, cv::LINE_AA);
    }
    for (int k = 0; k <= 10; k += 2) {
      const double y = k / 10.0;
      cv::line(img, px(0, y), px(x_max, y), grid, 1);
      cv::putText(img, TickText(y), px(0, y) + cv::Point(-34, 5), font, 0.45, ink, 1, cv::LINE_AA);
    }
    cv::rectangle(img, px(0, 1), px(x_max, 0), ink, 1);
    const cv::Size xs = cv::getTextSize(x_label, font, 0.55, 1, nullptr);
    cv::putText(img, x_label, cv::Point(left + (w - xs.width) / 2, height - 18), font, 0.55, ink, 1,
                cv::LINE_AA);
    // Vertical y label: draw horizontally, rotate.
    const cv::Size ys = cv::getTextSize(y_label, font, 0.55, 1, nullptr);
    cv::Mat t(ys.height + 8, ys.width + 4, CV_8UC3, cv::Scalar(255, 255, 255));
    cv::putText(t, y_label, cv::Point(2, ys.height + 2), font, 0.55, ink, 1, cv::LINE_AA);
    cv::Mat r;
    cv::rotate(t, r, cv::ROTATE_90_COUNTERCLOCKWISE);
    const int y0 = top + std::max(0, (h - r.rows) / 2);
    if (y0 + r.rows <= img.rows && r.cols + 4 <= left)
      r.copyTo(img(cv::Rect(4, y0, r.cols, r.rows)));
    if (!title.empty())
      cv::putText(img, title, cv::Point(left, 28), font, 0.6, ink, 1, cv::LINE_AA);
  }
  cv::Point px(double x, double y) const {
    return cv::Point(left + static_cast<int>(std::lround(w * std::clamp(x / x_max, 0.0, 1.0))),
                     top + static_cast<int>(std::lround(h * (1.0 - std::clamp(y, 0.0, 1.0)))));
  }
  static cv::Scalar Colour(size_t i) { return kColours[i % kNumColours]; }
  void Legend(size_t i, size_t n, const std::string& label, int width = 230) {
    const cv::Point at(left + w - width, top + h - 20 - 22 * static_cast<int>(n - 1 - i));
    StyledPolyline(img, {at + cv::Point(0, -5), at + cv::Point(26, -5)}, i, 3);
    cv::putText(img, label, at + cv::Point(34, 0), font, 0.5, ink, 1, cv::LINE_AA);
  }
};

}  // namespace

cv::Mat PlotCdf(const std::vector<PlotSeries>& series, const CdfPlotOptions& o) {
  Frame f(o.width, o.height, o.x_max, o.x_label, "fraction of queries", o.title);
  for (size_t i = 0; i < series.size(); ++i) {
    std::vector<double> v = series[i].values;
    std::sort(v.begin(), v.end());
    const double n = static_cast<double>(std::max<size_t>(1, v.size()));
    // A step function: at each sorted value the fraction jumps by 1/n.
    std::vector<cv::Point> pts{f.px(0, 0)};
    double frac = 0;
    for (size_t k = 0; k < v.size() && v[k] <= o.x_max; ++k) {
      pts.push_back(f.px(v[k], frac));
      frac = (k + 1) / n;
      pts.push_back(f.px(v[k], frac));
    }
    pts.push_back(f.px(o.x_max, frac));
    StyledPolyline(f.img, pts, i, 2);
    f.Legend(i, series.size(), series[i].label);
  }
  return f.img;
}

cv::Mat PlotLines(const std::vector<PlotLine>& lines, const LinePlotOptions& o) {
  Frame f(o.width, o.height, o.x_max, o.x_label, o.y_label, o.title);
  for (size_t i = 0; i < lines.size(); ++i) {
    if (lines[i].x.size() != lines[i].y.size()) throw Error("plot: x and y differ in length");
    std::vector<cv::Point> pts;
    for (size_t k = 0; k < lines[i].x.size(); ++k)
      pts.push_back(f.px(lines[i].x[k], lines[i].y[k]));
    StyledPolyline(f.img, pts, i, 2);
    for (const cv::Point& p : pts) cv::circle(f.img, p, 4, Frame::Colour(i), -1, cv::LINE_AA);
    f.Legend(i, lines.size(), lines[i].label, 330);
  }
  return f.img;
}

void WritePlot(const std::string& path, const cv::Mat& image) {
  const std::string ext = std::filesystem::path(path).extension().string();
  std::vector<uchar> bytes;
  if (!cv::imencode(ext.empty() ? ".png" : ext, image, bytes))
    throw Error(path + ": cannot encode the image");
  WriteTextFileAtomic(path, [&](std::ostream& out) {
    out.write(reinterpret_cast<const char*>(bytes.data()),
              static_cast<std::streamsize>(bytes.size()));
  });
}

}  // namespace vloc
