// Matching precision under viewpoint change (thesis ch. 2; Tabs. 2.2 / 2.3, Fig. 2.4a), on
// vloc-synth's exact-ground-truth scenes:
//
//   bench_matching slants --dir D [--out O]
//     D = vloc-synth --scene slants: img1 (frontal, the target / database image) against
//     img2..imgK (10 deg more slanted each), exact homographies H1toKp. A match (target x,
//     input y) is correct when |H x - y| < 3 px. Rows, each with SIFT and RootSIFT
//     descriptors: plain matching; ASIFT-style view synthesis of the target with plain
//     matching of all its view features; Mahalanobis with per-feature and common (RCA over the
//     target's chunklets) covariances (common/matching/mahalanobis.h). Matching time per pair
//     is the input's lookup against the prepared target (the thesis's "time between the
//     appearance of an input image and its correspondences", extraction of the input not
//     included; printed separately); view synthesis is an offline cost of the database image.
//
//   bench_matching panoramas --dir D [--out O] [--images N] [--angles 20,40,...]
//                            [--rotations 2,3,4] [--ratio 0.7] [--mutual] [--match-errors]
//     D = vloc-synth --scene panoramas: each of the first N panoramas against itself rotated
//     about a horizontal axis (the camera's forward axis, not PR's x axis) by each angle,
//     resampled exactly (bicubic). A match is correct when the two bearings agree within 0.1
//     deg after the rotation. SIFT vs PR with n = 2, 3, 4 (common/features/panorama.h), all at
//     the panorama's full resolution and the same SIFT settings. Matching is nearest neighbour
//     + ratio test (the thesis's); --mutual also drops a match unless it is the reverse nearest
//     neighbour, for every method alike; --match-errors writes each match's angular error and
//     keypoint scales and its signed residual in pixels (matches.csv: where the misses are;
//     bench/matching/match_errors.py sums it up).
//
//   bench_matching pairs --dir D [--out O] [--rotations 2,3,4] [--ratio 0.7] [--mutual]
//                        [--threshold-px 2]
//     D = vloc-synth --scene panoramas: each pair of pairs.txt (2-10 m apart, any relative
//     rotation) matched as above, then its relative pose from the essential matrix on bearings
//     (common/geometry/relative_pose.h, what vloc-rerank verifies panoramas with), against the
//     exact relative pose of the trajectories: rotation error and translation direction error.
//
// All print tables and write CSV (+ PNG plots and a match picture for panoramas) under --out.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "common/camera/equirectangular.h"
#include "common/eval/plot.h"
#include "common/eval/pose_eval.h"
#include "common/features/chunklets.h"
#include "common/features/panorama.h"
#include "common/features/sift.h"
#include "common/geometry/relative_pose.h"
#include "common/image/image_io.h"
#include "common/io/kapture.h"
#include "common/io/text_artifacts.h"
#include "common/matching/mahalanobis.h"
#include "common/util/atomic_file.h"
#include "common/util/error.h"
#include "common/util/parallel.h"

using namespace vloc;
namespace fs = std::filesystem;

namespace {

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

Eigen::Matrix3d ReadHomography(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw Error(path.string() + ": cannot read the homography");
  Eigen::Matrix3d H;
  for (int i = 0; i < 9; ++i)
    if (!(in >> H(i / 3, i % 3))) throw Error(path.string() + ": not a 3 x 3 matrix");
  return H;
}

LocalFeatures WithRootSift(LocalFeatures f) {
  RootSiftInPlace(&f.descriptors);
  return f;
}

ViewFeatures WithRootSift(ViewFeatures v) {
  RootSiftInPlace(&v.descriptors);
  return v;
}

struct PairResult {
  int matches = 0, correct = 0;
  int correct_3x = 0;  // within three times the threshold (panoramas: localization vs mismatch)
  double ms = 0;
  double precision() const { return matches > 0 ? 100.0 * correct / matches : 0.0; }
};

// A side-by-side picture of the matches of one pair: green correct, red wrong.
cv::Mat MatchPicture(const cv::Mat& a, const cv::Mat& b, const LocalFeatures& fa,
                     const LocalFeatures& fb, const Matches& m,
                     const std::function<bool(int, int)>& correct) {
  const int h = std::max(a.rows, b.rows);
  cv::Mat out(h, a.cols + b.cols, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::Mat ca, cb;
  cv::cvtColor(a, ca, cv::COLOR_GRAY2BGR);
  cv::cvtColor(b, cb, cv::COLOR_GRAY2BGR);
  ca.copyTo(out(cv::Rect(0, 0, a.cols, a.rows)));
  cb.copyTo(out(cv::Rect(a.cols, 0, b.cols, b.rows)));
  for (size_t j = 0; j < m.matches0.size(); ++j) {
    const int i = m.matches0[j];
    if (i < 0) continue;
    const bool ok = correct(i, static_cast<int>(j));
    const cv::Point pa(static_cast<int>(fa.keypoints(i, 0)), static_cast<int>(fa.keypoints(i, 1)));
    const cv::Point pb(static_cast<int>(fb.keypoints(j, 0)) + a.cols,
                       static_cast<int>(fb.keypoints(j, 1)));
    const cv::Scalar colour = ok ? cv::Scalar(60, 200, 60) : cv::Scalar(40, 40, 230);
    if (ok) cv::line(out, pa, pb, colour, 1, cv::LINE_AA);
    cv::circle(out, pa, 2, colour, -1, cv::LINE_AA);
    cv::circle(out, pb, 2, colour, -1, cv::LINE_AA);
  }
  return out;
}

struct SlantOptions {
  fs::path dir, out = "out/bench-matching/slants";
  double ratio = 0.8;
  double floor = 1e-5;
  double prior_weight = 1;  // kappa; a kappa = 0 row (the thesis) is printed too
  int threads = 0;
  int max_keypoints = 8192;
  double chunklet_budget = 1;  // chunklets kept, times the target's SIFT features (0 = all)
};

// The slants scene, its SIFT features and the target's view synthesis and chunklets.
struct SlantScene {
  std::vector<cv::Mat> images;     // img1 (target), img2.. (inputs)
  std::vector<Eigen::Matrix3d> H;  // H[k]: img1 -> img(k+1)
  std::vector<LocalFeatures> inputs;
  LocalFeatures target_sift;
  ViewFeatures views, views_root;
  Chunklets chunks_sift, chunks_root;
};

SlantScene PrepareSlants(const SlantOptions& o) {
  SlantScene scene;
  std::vector<cv::Mat>& images = scene.images;
  for (int k = 1; fs::exists(o.dir / ("img" + std::to_string(k) + ".png")); ++k)
    images.push_back(ReadImage(o.dir / ("img" + std::to_string(k) + ".png"), ColorMode::kGray));
  if (images.size() < 2)
    throw Error(o.dir.string() + ": needs img1.png and img2.png (vloc-synth --scene slants)");
  std::vector<Eigen::Matrix3d>& H = scene.H;
  H.resize(images.size());
  for (size_t k = 1; k < images.size(); ++k)
    H[k] = ReadHomography(o.dir / ("H1to" + std::to_string(k + 1) + "p"));
  fs::create_directories(o.out);

  SiftOptions sift;
  sift.max_image_side = 0;
  sift.max_keypoints = o.max_keypoints;
  sift.root_sift = false;
  double t0 = Now();
  scene.target_sift = ExtractSift(images[0], sift);
  const LocalFeatures& target_sift = scene.target_sift;
  const double target_extract_s = Now() - t0;
  std::vector<LocalFeatures>& inputs = scene.inputs;
  inputs.resize(images.size());
  double input_extract_s = 0;
  for (size_t k = 1; k < images.size(); ++k) {
    t0 = Now();
    inputs[k] = ExtractSift(images[k], sift);
    input_extract_s += Now() - t0;
  }
  input_extract_s /= images.size() - 1;
  t0 = Now();
  scene.views = ExtractViewFeatures(images[0], sift, AffineSimulationOptions(), o.threads);
  const ViewFeatures& views = scene.views;
  const double synthesis_s = Now() - t0;
  ChunkletOptions chunk_options;
  // By default the same number of database features as plain SIFT has.
  chunk_options.max_chunklets =
      static_cast<int>(std::lround(o.chunklet_budget * target_sift.size()));
  t0 = Now();
  scene.chunks_sift = GroupChunklets(views, chunk_options);
  const Chunklets& chunks_sift = scene.chunks_sift;
  scene.views_root = WithRootSift(views);
  scene.chunks_root = GroupChunklets(scene.views_root, chunk_options);
  const double grouping_s = (Now() - t0) / 2;
  int64_t members = 0;
  for (int i = 0; i < chunks_sift.variation.size(); ++i) members += chunks_sift.variation.sizes[i];
  std::printf(
      "target img1: %d SIFT features; view synthesis: %d views, %zu features, %.2f s "
      "(offline, per database image, %d threads); grouping %.2f s -> %d chunklets kept "
      "(%d singletons, mean size %.1f)\n",
      target_sift.size(), views.views, views.features.size(), synthesis_s,
      ResolveThreads(o.threads), grouping_s, chunks_sift.features.size(), chunks_sift.singletons,
      chunks_sift.features.size() ? double(members) / chunks_sift.features.size() : 0.0);
  std::printf(
      "SIFT extraction: target %.3f s, input %.3f s per image (not in the matching time)\n\n",
      target_extract_s, input_extract_s);
  return scene;
}

int RunSlants(const SlantOptions& o) {
  const SlantScene scene = PrepareSlants(o);
  const std::vector<cv::Mat>& images = scene.images;
  const std::vector<Eigen::Matrix3d>& H = scene.H;
  const std::vector<LocalFeatures>& inputs = scene.inputs;
  const LocalFeatures& target_sift = scene.target_sift;
  const Chunklets &chunks_sift = scene.chunks_sift, &chunks_root = scene.chunks_root;
  const ViewFeatures &views = scene.views, &views_root = scene.views_root;

  struct Method {
    std::string name;
    const LocalFeatures* target;
    const DescriptorVariation* variation;
    DescriptorMetric metric;
    bool root;
    bool exact = false;
    bool thesis_kappa = false;  // kappa = 0 instead of --prior-weight
  };
  const LocalFeatures target_root = WithRootSift(target_sift);
  const LocalFeatures views_sift_features = views.AsLocalFeatures();
  const LocalFeatures views_root_features = views_root.AsLocalFeatures();
  const std::vector<Method> methods = {
      {"SIFT", &target_sift, nullptr, DescriptorMetric::kEuclidean, false},
      {"view synthesis (ASIFT-style)", &views_sift_features, nullptr, DescriptorMetric::kEuclidean,
       false},
      {"Mahalanobis per-feature", &chunks_sift.features, &chunks_sift.variation,
       DescriptorMetric::kPerFeature, false},
      {"Mahalanobis per-feature, exact", &chunks_sift.features, &chunks_sift.variation,
       DescriptorMetric::kPerFeature, false, true},
      {"Mahalanobis per-feature, kappa 0 (thesis)", &chunks_sift.features, &chunks_sift.variation,
       DescriptorMetric::kPerFeature, false, false, true},
      {"Mahalanobis common", &chunks_sift.features, &chunks_sift.variation,
       DescriptorMetric::kCommon, false},
      {"chunklet means, euclidean", &chunks_sift.features, &chunks_sift.variation,
       DescriptorMetric::kEuclidean, false},
      {"RootSIFT", &target_root, nullptr, DescriptorMetric::kEuclidean, true},
      {"view synthesis (ASIFT-style), RootSIFT", &views_root_features, nullptr,
       DescriptorMetric::kEuclidean, true},
      {"Mahalanobis per-feature, RootSIFT", &chunks_root.features, &chunks_root.variation,
       DescriptorMetric::kPerFeature, true},
      {"Mahalanobis per-feature, RootSIFT, exact", &chunks_root.features, &chunks_root.variation,
       DescriptorMetric::kPerFeature, true, true},
      {"Mahalanobis per-feature, RootSIFT, kappa 0", &chunks_root.features, &chunks_root.variation,
       DescriptorMetric::kPerFeature, true, false, true},
      {"Mahalanobis common, RootSIFT", &chunks_root.features, &chunks_root.variation,
       DescriptorMetric::kCommon, true},
      {"chunklet means, euclidean, RootSIFT", &chunks_root.features, &chunks_root.variation,
       DescriptorMetric::kEuclidean, true},
  };
  std::ofstream csv(o.out / "slants.csv");
  csv << "method,input,slant_deg,target_features,matches,correct,precision,match_ms\n";
  std::printf("%-42s %5s %8s %8s %8s %10s %9s\n", "method", "slant", "targets", "matches",
              "correct", "precision", "ms/pair");
  std::map<std::string, std::vector<PairResult>> all;
  for (const Method& m : methods) {
    TargetMatchOptions mo;
    mo.metric = m.metric;
    mo.ratio = o.ratio;
    mo.eigenvalue_floor = o.floor;
    mo.prior_weight = m.thesis_kappa ? 0.0 : o.prior_weight;
    mo.exact = m.exact;
    const TargetMatcher matcher(m.target->descriptors, m.variation, nullptr, mo);
    for (size_t k = 1; k < images.size(); ++k) {
      const LocalFeatures input = m.root ? WithRootSift(inputs[k]) : inputs[k];
      const double t0 = Now();
      const Matches matches = matcher.Match(input.descriptors);
      PairResult r;
      r.ms = 1000 * (Now() - t0);
      auto correct = [&](int i, int j) {
        const Eigen::Vector3d x =
            H[k] * Eigen::Vector3d(m.target->keypoints(i, 0), m.target->keypoints(i, 1), 1);
        return (x.hnormalized() - Eigen::Vector2d(input.keypoints(j, 0), input.keypoints(j, 1)))
                   .norm() < 3.0;
      };
      for (size_t j = 0; j < matches.matches0.size(); ++j) {
        if (matches.matches0[j] < 0) continue;
        ++r.matches;
        if (correct(matches.matches0[j], static_cast<int>(j))) ++r.correct;
      }
      all[m.name].push_back(r);
      const int slant = static_cast<int>(10 * k);
      std::printf("%-42s %5d %8d %8d %8d %9.1f%% %9.1f\n", m.name.c_str(), slant, m.target->size(),
                  r.matches, r.correct, r.precision(), r.ms);
      csv << '"' << m.name << "\",img" << k + 1 << "," << slant << "," << m.target->size() << ","
          << r.matches << "," << r.correct << "," << r.precision() << "," << r.ms << "\n";
      if (k + 1 == images.size() &&
          (m.name == "SIFT" || m.name == "Mahalanobis per-feature, RootSIFT")) {
        std::string file =
            m.name == "SIFT" ? "matches_sift_strongest.png" : "matches_per_feature_strongest.png";
        WritePlot((o.out / file).string(),
                  MatchPicture(images[0], images[k], *m.target, input, matches, correct));
      }
    }
  }
  std::printf(
      "\nSummary over the %zu pairs (thesis Tab. 2.2 layout: mean precision (mean correct)); "
      "strongest slant %zu deg; mean matching ms per pair (Tab. 2.3)\n",
      images.size() - 1, 10 * (images.size() - 1));
  std::printf("%-42s %18s %18s %10s\n", "method", "all pairs", "strongest slant", "ms/pair");
  for (const Method& m : methods) {
    const std::vector<PairResult>& r = all[m.name];
    double p = 0, c = 0, ms = 0;
    for (const PairResult& x : r) p += x.precision(), c += x.correct, ms += x.ms;
    std::printf("%-42s %10.1f (%5.0f) %10.1f (%5d) %10.1f\n", m.name.c_str(), p / r.size(),
                c / r.size(), r.back().precision(), r.back().correct, ms / r.size());
  }
  // Precision against slant (Fig. 2.13).
  std::vector<PlotLine> lines;
  for (const Method& m : methods) {
    if (m.exact || m.thesis_kappa || m.name.rfind("chunklet means", 0) == 0) continue;
    PlotLine line{m.name, {}, {}};
    for (size_t k = 0; k < all[m.name].size(); ++k) {
      line.x.push_back(10.0 * (k + 1));
      line.y.push_back(all[m.name][k].precision() / 100);
    }
    lines.push_back(line);
  }
  LinePlotOptions po;
  po.x_max = 10.0 * (images.size() - 1) + 5;
  po.x_label = "slant of the input image [deg]";
  po.y_label = "matching precision";
  po.title = "Matching precision against slant (thesis Fig. 2.13)";
  WritePlot((o.out / "precision_vs_slant.png").string(), PlotLines(lines, po));
  std::printf("\nwrote %s/{slants.csv,precision_vs_slant.png,matches_*_strongest.png}\n",
              o.out.c_str());
  return 0;
}

struct PanoramaOptions {
  fs::path dir, out = "out/bench-matching/panoramas";
  int images = 4;
  std::vector<double> angles = {20, 40, 60, 80, 100, 120, 140, 160};
  std::vector<int> rotations = {2, 3, 4};  // PR's n, compared with plain SIFT
  double ratio = 0.7;                      // the thesis's, Sec. 2.2.2
  bool mutual = false;        // also keep a match only if it is the reverse nearest neighbour
  bool match_errors = false;  // write every match's error and keypoint scales (matches.csv)
  double threshold_deg = 0.1;
  int max_keypoints = 8192;
  int threads = 0;  // angles in parallel (0 = all cores)
};

Eigen::Matrix3d RotationAboutZ(double radians) {
  const double c = std::cos(radians), s = std::sin(radians);
  Eigen::Matrix3d R;
  R << c, -s, 0, s, c, 0, 0, 0, 1;
  return R;
}

// Nearest neighbour + ratio test of b's features into a's (Euclidean, as every method of the
// panorama benchmark); `mutual` also drops a match unless it is the reverse nearest neighbour.
Matches MatchPanoramaFeatures(const LocalFeatures& a, const LocalFeatures& b, double ratio,
                              bool mutual) {
  TargetMatchOptions mo;
  mo.metric = DescriptorMetric::kEuclidean;
  mo.ratio = ratio;
  Matches m = TargetMatcher(a.descriptors, nullptr, nullptr, mo).Match(b.descriptors);
  if (mutual) {  // a's features into b's, no ratio test that way
    mo.ratio = 0;
    const Matches back = TargetMatcher(b.descriptors, nullptr, nullptr, mo).Match(a.descriptors);
    for (size_t j = 0; j < m.matches0.size(); ++j)
      if (m.matches0[j] >= 0 && back.matches0[m.matches0[j]] != static_cast<int>(j))
        m.matches0[j] = -1;
  }
  return m;
}

// For each of b's keypoints j matched to a's keypoint i: the angle in degrees between their
// bearings once b's is rotated by R into a's panorama (-1 where j is unmatched), and, with
// `residuals_px`, the signed residual in a's pixels (b's keypoint carried into a, minus a's).
std::vector<double> MatchErrorsDeg(const LocalFeatures& a, const LocalFeatures& b, const Matches& m,
                                   const EquirectangularCamera& camera, const Eigen::Matrix3d& R,
                                   std::vector<Eigen::Vector2d>* residuals_px = nullptr) {
  std::vector<double> errors(m.matches0.size(), -1);
  if (residuals_px) residuals_px->assign(m.matches0.size(), Eigen::Vector2d::Zero());
  for (size_t j = 0; j < m.matches0.size(); ++j) {
    const int i = m.matches0[j];
    if (i < 0) continue;
    const Eigen::Vector2d pa(a.keypoints(i, 0) + 0.5, a.keypoints(i, 1) + 0.5);
    const Eigen::Vector3d da = camera.Bearing(pa);
    const Eigen::Vector3d db =
        R * camera.Bearing({b.keypoints(j, 0) + 0.5, b.keypoints(j, 1) + 0.5});
    errors[j] = std::acos(std::clamp(da.dot(db), -1.0, 1.0)) * 180 / M_PI;
    if (residuals_px) {
      Eigen::Vector2d d = camera.Pixel(db) - pa;
      d.x() -= std::round(d.x() / camera.width) * camera.width;  // across the seam
      (*residuals_px)[j] = d;
    }
  }
  return errors;
}

// The methods compared: 1 (plain SIFT), then PR with each n of --rotations.
std::vector<int> PanoramaVariants(const std::vector<int>& rotations) {
  std::vector<int> variants = {1};
  for (int n : rotations) {
    if (n < 2 || n > 12) throw Error("--rotations: PR's n must be in 2..12");
    if (std::find(variants.begin(), variants.end(), n) != variants.end())
      throw Error("--rotations: n = " + std::to_string(n) + " given twice");
    variants.push_back(n);
  }
  return variants;
}

std::string PanoramaMethodName(int n) {
  return n == 1 ? std::string("SIFT") : "PR n=" + std::to_string(n);
}

using PanoramaResults = std::map<int, std::map<double, std::vector<PairResult>>>;

// The table (precision and correct matches per angle, means over the panoramas), the 3x line,
// the extraction times and the two plots.
void ReportPanoramas(const PanoramaOptions& o, const std::vector<fs::path>& files,
                     const std::vector<int>& variants, PanoramaResults& results,
                     std::map<int, double>& extract_s) {
  std::printf(
      "%zu panoramas (%s), rotated about the forward axis; ratio %.2f%s; correct within "
      "%.2f deg; mean over the panoramas\n",
      files.size(), files.front().filename().c_str(), o.ratio, o.mutual ? ", mutual" : "",
      o.threshold_deg);
  std::printf("%-8s", "angle");
  for (int n : variants) std::printf(" %24s", (PanoramaMethodName(n) + " prec (correct)").c_str());
  std::printf("\n");
  std::vector<PlotLine> prec_lines, correct_lines;
  double max_correct = 1;
  for (int n : variants) {
    prec_lines.push_back({PanoramaMethodName(n), {}, {}});
    correct_lines.push_back({PanoramaMethodName(n), {}, {}});
  }
  for (double angle : o.angles) {
    std::printf("%-8.0f", angle);
    for (size_t v = 0; v < variants.size(); ++v) {
      double p = 0, c = 0;
      for (const PairResult& r : results[variants[v]][angle]) p += r.precision(), c += r.correct;
      p /= files.size(), c /= files.size();
      std::printf(" %15.1f%% (%6.0f)", p, c);
      prec_lines[v].x.push_back(angle);
      prec_lines[v].y.push_back(p / 100);
      correct_lines[v].x.push_back(angle);
      correct_lines[v].y.push_back(c);
      max_correct = std::max(max_correct, c);
    }
    std::printf("\n");
  }
  std::printf("precision at %.2f deg (3x: localization error vs mismatch), mean over all angles:",
              3 * o.threshold_deg);
  for (int n : variants) {
    double p = 0;
    int count = 0;
    for (const auto& [angle, rs] : results[n])
      for (const PairResult& r : rs) p += r.matches ? 100.0 * r.correct_3x / r.matches : 0, ++count;
    std::printf("  %s %.1f%%", PanoramaMethodName(n).c_str(), p / std::max(1, count));
  }
  std::printf("\n");
  std::printf("extraction s per panorama:");
  for (int n : variants)
    std::printf("  %s %.2f", PanoramaMethodName(n).c_str(),
                extract_s[n] / (files.size() * (o.angles.size() + 1)));
  std::printf("\n");
  LinePlotOptions po;
  po.x_max = o.angles.back() + 10;
  po.x_label = "rotation about a horizontal axis [deg]";
  po.y_label = "matching precision";
  po.title = "Panoramas: precision against rotation (thesis Fig. 2.4a)";
  WritePlot((o.out / "precision_vs_angle.png").string(), PlotLines(prec_lines, po));
  for (PlotLine& l : correct_lines)
    for (double& y : l.y) y /= max_correct * 1.1;
  po.y_label = "correct matches / " + std::to_string(static_cast<int>(max_correct * 1.1));
  po.title = "Panoramas: correct matches against rotation";
  WritePlot((o.out / "correct_vs_angle.png").string(), PlotLines(correct_lines, po));
  std::printf(
      "wrote %s/{panoramas.csv,precision_vs_angle.png,correct_vs_angle.png,matches_*.png}\n",
      o.out.c_str());
}

int RunPanoramas(const PanoramaOptions& o) {
  std::vector<fs::path> files;
  const fs::path pano_dir = o.dir / "sensors" / "records_data" / "pano";
  if (!fs::is_directory(pano_dir))
    throw Error(pano_dir.string() + " is missing (vloc-synth --scene panoramas)");
  for (const auto& e : fs::directory_iterator(pano_dir))
    if (e.path().filename().string().find("_a.") != std::string::npos) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  if (files.empty()) throw Error(pano_dir.string() + ": no panoramas");
  if (static_cast<int>(files.size()) > o.images) files.resize(o.images);
  fs::create_directories(o.out);
  SiftOptions sift;
  sift.max_image_side = 0;  // full resolution (0.1 deg is about half a pixel at 2048 px)
  sift.max_keypoints = o.max_keypoints;
  const std::vector<int> variants = PanoramaVariants(o.rotations);
  PanoramaResults results;
  std::map<int, double> extract_s;
  std::ofstream csv(o.out / "panoramas.csv");
  csv << "method,image,angle_deg,matches,correct,precision\n";
  std::ofstream match_csv;
  std::mutex match_csv_mutex;
  if (o.match_errors) {
    match_csv.open(o.out / "matches.csv");
    match_csv << "method,image,angle_deg,scale_a,scale_b,error_deg,dx_px,dy_px\n";
  }
  for (const fs::path& file : files) {
    const cv::Mat image = ReadImage(file, ColorMode::kGray);
    const EquirectangularCamera camera = EquirectangularCamera::Create(image.cols, image.rows);
    std::map<int, LocalFeatures> originals;  // per variant, extracted once
    for (int n : variants) {
      PanoramaRectificationOptions pr;
      pr.rotations = n;
      const double t0 = Now();
      originals[n] = ExtractPanoramaSift(image, sift, pr);
      extract_s[n] += Now() - t0;
    }
    // The angles in parallel; results are written in order afterwards.
    struct Task {
      std::map<int, PairResult> results;
      std::map<int, double> seconds;
    };
    std::vector<Task> tasks(o.angles.size());
    std::mutex picture_mutex;
    ParallelFor(static_cast<int>(o.angles.size()), ResolveThreads(o.threads), [&](int k) {
      const double angle = o.angles[k];
      const Eigen::Matrix3d R = RotationAboutZ(angle * M_PI / 180);
      const cv::Mat rotated = RotatePanorama(image, R, true);
      for (int n : variants) {
        PanoramaRectificationOptions pr;
        pr.rotations = n;
        const double t0 = Now();
        const LocalFeatures& a = originals[n];
        const LocalFeatures b = ExtractPanoramaSift(rotated, sift, pr);
        tasks[k].seconds[n] = Now() - t0;
        const Matches m = MatchPanoramaFeatures(a, b, o.ratio, o.mutual);
        std::vector<Eigen::Vector2d> residuals;
        const std::vector<double> errors =
            MatchErrorsDeg(a, b, m, camera, R, o.match_errors ? &residuals : nullptr);
        auto correct = [&](int, int j) { return errors[j] < o.threshold_deg; };
        PairResult r;
        std::ostringstream rows;
        for (size_t j = 0; j < m.matches0.size(); ++j) {
          const int i = m.matches0[j];
          if (i < 0) continue;
          ++r.matches;
          if (errors[j] < o.threshold_deg) ++r.correct;
          if (errors[j] < 3 * o.threshold_deg) ++r.correct_3x;
          if (o.match_errors)
            rows << PanoramaMethodName(n) << "," << file.filename().string() << "," << angle << ","
                 << a.scales[i] << "," << b.scales[j] << "," << errors[j] << "," << residuals[j].x()
                 << "," << residuals[j].y() << "\n";
        }
        if (o.match_errors) {
          std::lock_guard<std::mutex> lock(match_csv_mutex);
          match_csv << rows.str();
        }
        tasks[k].results[n] = r;
        if (file == files.front() && angle == 100 && (n == 1 || n == 3)) {
          std::lock_guard<std::mutex> lock(picture_mutex);
          WritePlot((o.out / ("matches_" + std::string(n == 1 ? "sift" : "pr3") + "_100deg.png"))
                        .string(),
                    MatchPicture(image, rotated, a, b, m, correct));
        }
      }
    });
    for (size_t k = 0; k < o.angles.size(); ++k) {
      for (int n : variants) {
        const PairResult& r = tasks[k].results[n];
        results[n][o.angles[k]].push_back(r);
        extract_s[n] += tasks[k].seconds[n];
        csv << PanoramaMethodName(n) << "," << file.filename().string() << "," << o.angles[k] << ","
            << r.matches << "," << r.correct << "," << r.precision() << "\n";
      }
    }
    std::fprintf(stderr, "  %s done\n", file.filename().c_str());
  }
  ReportPanoramas(o, files, variants, results, extract_s);
  return 0;
}

struct PairsOptions {
  fs::path dir, out = "out/bench-matching/pairs";
  std::vector<int> rotations = {2, 3, 4};
  double ratio = 0.7;
  bool mutual = false;
  double threshold_px = 2.0;  // essential matrix inlier threshold, panorama pixels
  int max_keypoints = 8192;
  int threads = 0;  // pairs in parallel (0 = all cores)
};

struct PosePairResult {
  std::string status;
  int matches = 0, inliers = 0;
  double rotation_deg = 180, translation_deg = 180;  // 180 where no pose
  double verify_s = 0;
};

int RunPanoramaPairs(const PairsOptions& o) {
  const Kapture k = ReadKapture(o.dir);
  const std::vector<RetrievalPair> pairs = ReadPairs(o.dir / "pairs.txt");
  if (pairs.empty()) throw Error((o.dir / "pairs.txt").string() + ": no pairs");
  auto pose_of = [&](const std::string& image) {
    const KaptureRecord* r = k.FindImage(image);
    if (r == nullptr) throw Error(image + ": not in " + o.dir.string());
    const auto pose = k.SensorFromWorld(r->timestamp, r->device_id);
    if (!pose) throw Error(image + ": no pose in the trajectories");
    return *pose;
  };
  const std::vector<int> variants = PanoramaVariants(o.rotations);
  SiftOptions sift;
  sift.max_image_side = 0;
  sift.max_keypoints = o.max_keypoints;
  std::vector<std::map<int, PosePairResult>> results(pairs.size());
  ParallelFor(static_cast<int>(pairs.size()), ResolveThreads(o.threads), [&](int p) {
    const fs::path root = o.dir / "sensors" / "records_data";
    const cv::Mat image_a = ReadImage(root / pairs[p].query, ColorMode::kGray);
    const cv::Mat image_b = ReadImage(root / pairs[p].database, ColorMode::kGray);
    const EquirectangularCamera camera = EquirectangularCamera::Create(image_a.cols, image_a.rows);
    const Rigid3d truth = pose_of(pairs[p].database) * pose_of(pairs[p].query).Inverse();
    for (int n : variants) {
      PanoramaRectificationOptions pr;
      pr.rotations = n;
      const LocalFeatures a = ExtractPanoramaSift(image_a, sift, pr);
      const LocalFeatures b = ExtractPanoramaSift(image_b, sift, pr);
      const Matches m = MatchPanoramaFeatures(a, b, o.ratio, o.mutual);  // b's into a's
      std::vector<Eigen::Vector3d> fa, fb;
      for (size_t j = 0; j < m.matches0.size(); ++j) {
        const int i = m.matches0[j];
        if (i < 0) continue;
        fa.push_back(camera.Bearing({a.keypoints(i, 0) + 0.5, a.keypoints(i, 1) + 0.5}));
        fb.push_back(camera.Bearing({b.keypoints(j, 0) + 0.5, b.keypoints(j, 1) + 0.5}));
      }
      PosePairResult& r = results[p][n];
      r.matches = static_cast<int>(fa.size());
      EssentialOptions eo;
      eo.max_error_rad = o.threshold_px * camera.RadiansPerPixel();
      const double t0 = Now();
      const EssentialResult e = EstimateEssentialFromBearings(fa, fb, eo);
      r.status = e.status;
      if (e.status == "ok") {
        const Rigid3d& pose = e.cam1_from_cam0;
        r.verify_s = Now() - t0;
        r.inliers = e.num_inliers;
        r.rotation_deg = pose.rotation.angularDistance(truth.rotation) * 180 / M_PI;
        const double c = pose.translation.normalized().dot(truth.translation.normalized());
        r.translation_deg = std::acos(std::clamp(c, -1.0, 1.0)) * 180 / M_PI;
      } else {
        r.verify_s = Now() - t0;
      }
    }
  });
  fs::create_directories(o.out);
  std::ostringstream csv;
  csv << "method,image_a,image_b,baseline_m,status,matches,inliers,rotation_deg,translation_deg,"
         "verify_s\n";
  std::printf("%zu panorama pairs of %s; ratio %.2f%s; essential on bearings at %.1f px\n",
              pairs.size(), o.dir.c_str(), o.ratio, o.mutual ? ", mutual" : "", o.threshold_px);
  std::printf("%-10s %6s %8s %8s %9s %9s %8s %8s %9s\n", "method", "posed", "matches", "inliers",
              "rot med", "dir med", "<1/5 deg", "<5/10", "verify ms");
  for (int n : variants) {
    std::vector<double> matches, inliers, rot, dir, ms;
    int posed = 0, good1 = 0, good5 = 0;
    for (size_t p = 0; p < pairs.size(); ++p) {
      const PosePairResult& r = results[p].at(n);
      csv << PanoramaMethodName(n) << "," << pairs[p].query << "," << pairs[p].database << ","
          << pairs[p].score << "," << r.status << "," << r.matches << "," << r.inliers << ","
          << r.rotation_deg << "," << r.translation_deg << "," << r.verify_s << "\n";
      posed += r.status == "ok";
      good1 += r.rotation_deg < 1 && r.translation_deg < 5;
      good5 += r.rotation_deg < 5 && r.translation_deg < 10;
      matches.push_back(r.matches);
      inliers.push_back(r.inliers);
      rot.push_back(r.rotation_deg);
      dir.push_back(r.translation_deg);
      ms.push_back(1e3 * r.verify_s);
    }
    const double total = static_cast<double>(pairs.size());
    std::printf("%-10s %6d %8.0f %8.0f %9.3f %9.2f %7.0f%% %7.0f%% %9.1f\n",
                PanoramaMethodName(n).c_str(), posed, Quantile(matches, 0.5),
                Quantile(inliers, 0.5), Quantile(rot, 0.5), Quantile(dir, 0.5), 100 * good1 / total,
                100 * good5 / total, Quantile(ms, 0.5));
  }
  std::printf(
      "(medians over the pairs; rot: rotation error, dir: translation direction error; "
      "<1/5 deg: pairs within 1 deg and 5 deg)\n");
  WriteTextFileAtomic(o.out / "pairs.csv", [&](std::ostream& f) { f << csv.str(); });
  std::printf("wrote %s/pairs.csv\n", o.out.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("matching precision benchmarks of thesis ch. 2");
  app.require_subcommand(1);
  SlantOptions slants;
  CLI::App* s = app.add_subcommand("slants", "Mahalanobis matching on vloc-synth slants");
  s->add_option("--dir", slants.dir, "vloc-synth --scene slants output")->required();
  s->add_option("--out", slants.out, "CSV and plots")->capture_default_str();
  s->add_option("--ratio", slants.ratio, "ratio test")->capture_default_str();
  s->add_option("--floor", slants.floor, "eigenvalue floor eps")->capture_default_str();
  s->add_option("--prior-weight", slants.prior_weight, "kappa")->capture_default_str();
  s->add_option("--chunklet-budget", slants.chunklet_budget,
                "chunklets kept, times the target's SIFT features (0 = all)")
      ->capture_default_str();
  s->add_option("--threads", slants.threads, "view synthesis threads (0 = all)")
      ->capture_default_str();
  s->add_option("--max-keypoints", slants.max_keypoints, "SIFT budget per image / view")
      ->capture_default_str();
  PanoramaOptions panoramas;
  CLI::App* p = app.add_subcommand("panoramas", "PR on vloc-synth panoramas");
  p->add_option("--dir", panoramas.dir, "vloc-synth --scene panoramas output")->required();
  p->add_option("--out", panoramas.out, "CSV and plots")->capture_default_str();
  p->add_option("--images", panoramas.images, "panoramas used")->capture_default_str();
  p->add_option("--angles", panoramas.angles, "rotation angles, deg")->delimiter(',');
  p->add_option("--rotations", panoramas.rotations, "PR's n, each against plain SIFT")
      ->delimiter(',');
  p->add_option("--ratio", panoramas.ratio, "ratio test")->capture_default_str();
  p->add_flag("--mutual", panoramas.mutual, "mutual nearest neighbours (every method)");
  p->add_flag("--match-errors", panoramas.match_errors,
              "write each match's angular error and keypoint scales to matches.csv");
  p->add_option("--max-keypoints", panoramas.max_keypoints, "SIFT budget per image")
      ->capture_default_str();
  p->add_option("--threads", panoramas.threads, "angles in parallel (0 = all cores)")
      ->capture_default_str();
  PairsOptions pairs;
  CLI::App* q = app.add_subcommand("pairs", "relative pose of vloc-synth panorama pairs");
  q->add_option("--dir", pairs.dir, "vloc-synth --scene panoramas output")->required();
  q->add_option("--out", pairs.out, "CSV")->capture_default_str();
  q->add_option("--rotations", pairs.rotations, "PR's n, each against plain SIFT")->delimiter(',');
  q->add_option("--ratio", pairs.ratio, "ratio test")->capture_default_str();
  q->add_flag("--mutual", pairs.mutual, "mutual nearest neighbours (every method)");
  q->add_option("--threshold-px", pairs.threshold_px, "essential matrix threshold, pixels")
      ->capture_default_str();
  q->add_option("--max-keypoints", pairs.max_keypoints, "SIFT budget per image")
      ->capture_default_str();
  q->add_option("--threads", pairs.threads, "pairs in parallel (0 = all cores)")
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  try {
    if (q->parsed()) return RunPanoramaPairs(pairs);
    return s->parsed() ? RunSlants(slants) : RunPanoramas(panoramas);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_matching: %s\n", e.what());
    return 1;
  }
}
