#include "common/localize/view_synthesis.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include <opencv2/imgproc.hpp>

namespace vloc {
namespace {

double Psnr(const cv::Mat& a, const cv::Mat& b) {
  const double mse = cv::norm(a, b, cv::NORM_L2SQR) / (a.total() * a.channels());
  return mse == 0 ? 99.0 : 10 * std::log10(255.0 * 255.0 / mse);
}

// A textured fronto-parallel plane at depth `z` seen by `camera` at the origin: coloured
// points of every pixel (the scan), and the image itself.
ColouredPoints PlanePoints(const Camera& camera, double z, const cv::Mat& rgb) {
  ColouredPoints p;
  for (int y = 0; y < rgb.rows; ++y)
    for (int x = 0; x < rgb.cols; ++x) {
      p.xyz.push_back((camera.Unproject({x + 0.5, y + 0.5}) * z).cast<float>());
      p.rgb.push_back(rgb.at<cv::Vec3b>(y, x));
    }
  return p;
}

cv::Mat Texture(int w, int h) {
  std::mt19937 rng(3);
  cv::Mat noise(h, w, CV_8UC3);
  cv::randu(noise, 0, 255);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 2.0);
  return noise;
}

TEST(ViewSynthesis, RenderingAtTheDatabasePoseReproducesTheView) {
  const Camera camera = Camera::CreatePinhole(160, 120, 150, 150, 80, 60);
  const cv::Mat rgb = Texture(160, 120);
  const ColouredPoints points = PlanePoints(camera, 3.0, rgb);
  ViewSynthesisOptions o;
  o.splat_px = 1;
  const Rendering exact = RenderPoints(points, camera, Rigid3d(), o);
  EXPECT_GT(Psnr(exact.rgb, rgb), 60.0);  // every pixel lands on itself
  EXPECT_NEAR(exact.coverage, 1.0, 1e-9);
  // Splats of 2 px from every pixel: neighbours overwrite by depth order, still near-exact.
  o.splat_px = 2;
  EXPECT_GT(Psnr(RenderPoints(points, camera, Rigid3d(), o).rgb, rgb), 20.0);
}

TEST(ViewSynthesis, NearerSurfacesHideFartherOnes) {
  const Camera camera = Camera::CreatePinhole(80, 60, 70, 70, 40, 30);
  ColouredPoints points = PlanePoints(camera, 5.0, cv::Mat(60, 80, CV_8UC3, cv::Scalar(0, 0, 255)));
  // A red square at 2 m in front of the blue wall, covering the image centre; added last, so
  // only the z-buffer keeps the blue wall from showing through.
  const ColouredPoints front =
      PlanePoints(camera, 2.0, cv::Mat(60, 80, CV_8UC3, cv::Scalar(255, 0, 0)));
  for (size_t i = 0; i < front.xyz.size(); ++i) {
    const int x = static_cast<int>(i % 80), y = static_cast<int>(i / 80);
    if (x < 20 || x >= 60 || y < 15 || y >= 45) continue;
    points.xyz.insert(points.xyz.begin(), front.xyz[i]);  // nearer points drawn first
    points.rgb.insert(points.rgb.begin(), front.rgb[i]);
  }
  ViewSynthesisOptions o;
  o.splat_px = 1;
  const Rendering r = RenderPoints(points, camera, Rigid3d(), o);
  EXPECT_EQ(r.rgb.at<cv::Vec3b>(30, 40), cv::Vec3b(255, 0, 0));
  EXPECT_EQ(r.rgb.at<cv::Vec3b>(5, 5), cv::Vec3b(0, 0, 255));
}

TEST(ViewSynthesis, DensePvPrefersTheTruePose) {
  const Camera camera = Camera::CreatePinhole(160, 120, 150, 150, 80, 60);
  const cv::Mat rgb = Texture(160, 120);
  const ColouredPoints points = PlanePoints(camera, 3.0, rgb);
  ViewSynthesisOptions o;
  const VerificationScores at_truth =
      ScoreRendering({rgb, {}, {}}, RenderPoints(points, camera, Rigid3d(), o), o);
  const Rigid3d off(Eigen::Quaterniond(Eigen::AngleAxisd(0.03, Eigen::Vector3d::UnitY())),
                    Eigen::Vector3d(0.15, 0.05, 0));
  const VerificationScores moved =
      ScoreRendering({rgb, {}, {}}, RenderPoints(points, camera, off, o), o);
  EXPECT_GT(at_truth.cells, 100);
  EXPECT_GT(at_truth.score, 2 * moved.score) << at_truth.score << " vs " << moved.score;
  EXPECT_GT(at_truth.psnr, 20.0);  // 2 px splats of every pixel (the test above)
  EXPECT_GT(at_truth.psnr, moved.psnr + 3);
  // Behind the camera: nothing rendered, no score.
  const Rigid3d behind(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, -10));
  const VerificationScores none =
      ScoreRendering({rgb, {}, {}}, RenderPoints(points, camera, behind, o), o);
  EXPECT_EQ(none.cells, 0);
  EXPECT_EQ(none.score, 0);
  EXPECT_TRUE(none.Empty(o));
}

TEST(ViewSynthesis, DensePvQuantileOrdersTheScores) {
  // The same rendering scored by the median (the default), a lower and an upper quantile of
  // its cells' similarities: the scores are ordered as the quantiles are.
  const Camera camera = Camera::CreatePinhole(160, 120, 150, 150, 80, 60);
  const cv::Mat rgb = Texture(160, 120);
  const ColouredPoints points = PlanePoints(camera, 3.0, rgb);
  const Rigid3d off(Eigen::Quaterniond(Eigen::AngleAxisd(0.01, Eigen::Vector3d::UnitY())),
                    Eigen::Vector3d(0.05, 0, 0));
  ViewSynthesisOptions o;
  const Rendering r = RenderPoints(points, camera, off, o);
  const double median = ScoreRendering({rgb, {}, {}}, r, o).score;
  o.quantile = 0.25;
  const double low = ScoreRendering({rgb, {}, {}}, r, o).score;
  o.quantile = 0.75;
  const double high = ScoreRendering({rgb, {}, {}}, r, o).score;
  EXPECT_LT(low, median);
  EXPECT_LT(median, high);
  o.quantile = 1.5;
  EXPECT_THROW(o.Check(), UsageError);
}

// A wall at z = 3 m and a floor at y = 1 m (camera frame, y down) seen from the origin: every
// pixel's point, its colour from `rgb` and its exact normal (facing the camera); the exact
// normal map of the view.
struct TwoPlanes {
  ColouredPoints points;
  cv::Mat normals;  // CV_32FC3
};
TwoPlanes WallAndFloor(const Camera& camera, const cv::Mat& rgb, int stride = 1) {
  TwoPlanes scene;
  scene.normals = cv::Mat(rgb.size(), CV_32FC3, cv::Scalar(0, 0, 0));
  for (int y = 0; y < rgb.rows; ++y)
    for (int x = 0; x < rgb.cols; ++x) {
      const Eigen::Vector3d ray = camera.Unproject({x + 0.5, y + 0.5});
      const double t_wall = 3.0 / ray.z();
      const double t_floor = ray.y() > 0 ? 1.0 / ray.y() : 1e9;
      const bool floor = t_floor < t_wall;
      const Eigen::Vector3f n = floor ? Eigen::Vector3f(0, -1, 0) : Eigen::Vector3f(0, 0, -1);
      scene.normals.at<cv::Vec3f>(y, x) = cv::Vec3f(n.x(), n.y(), n.z());
      if (x % stride || y % stride) continue;
      const Eigen::Vector3d p = ray * std::min(t_wall, t_floor);
      scene.points.xyz.push_back(p.cast<float>());
      scene.points.rgb.push_back(rgb.at<cv::Vec3b>(y, x));
      scene.points.normal.push_back(n);
      scene.points.size_m.push_back(static_cast<float>(stride * p.z() / camera.MeanFocal()));
    }
  return scene;
}

TEST(ViewSynthesis, PlaneNormalsFromDepth) {
  // A plane tilted about y (z = 3 + 0.5 x) and, in the right half, a box 1 m nearer: the
  // normal at a pixel fits only the points of its own surface.
  const Camera camera = Camera::CreatePinhole(80, 60, 70, 70, 40, 30);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  cv::Mat xyz(60, 80, CV_32FC3, cv::Scalar(nan, nan, nan));
  for (int y = 0; y < 60; ++y)
    for (int x = 0; x < 80; ++x) {
      const Eigen::Vector3d ray = camera.Unproject({x + 0.5, y + 0.5});
      double t = 3.0 / (ray.z() - 0.5 * ray.x());  // on z = 3 + 0.5 x
      if (x >= 50) t = 2.0 / ray.z();              // the box face z = 2
      const Eigen::Vector3d p = ray * t;
      xyz.at<cv::Vec3f>(y, x) = cv::Vec3f(p.x(), p.y(), p.z());
    }
  const Eigen::Vector3f tilted = Eigen::Vector3f(0.5f, 0, -1).normalized();  // faces the camera
  EXPECT_LT((PlaneNormal(xyz, 20, 30, 5) - tilted).norm(), 1e-4);
  // Next to the box's edge, the box's points (1 m nearer) are not part of the fit.
  EXPECT_LT((PlaneNormal(xyz, 48, 30, 5) - tilted).norm(), 1e-4);
  EXPECT_LT((PlaneNormal(xyz, 51, 30, 5) - Eigen::Vector3f(0, 0, -1)).norm(), 1e-4);
  // Too few points (a single valid pixel): no normal.
  cv::Mat lonely(60, 80, CV_32FC3, cv::Scalar(nan, nan, nan));
  lonely.at<cv::Vec3f>(10, 10) = cv::Vec3f(0, 0, 3);
  EXPECT_TRUE(PlaneNormal(lonely, 10, 10, 5).isZero());
}

TEST(ViewSynthesis, RenderedNormalsAreTheSurfaceNormals) {
  const Camera camera = Camera::CreatePinhole(160, 120, 150, 150, 80, 60);
  const TwoPlanes scene = WallAndFloor(camera, Texture(160, 120));
  ViewSynthesisOptions o;
  o.splat_px = 1;
  const Rendering r = RenderPoints(scene.points, camera, Rigid3d(), o);
  ASSERT_FALSE(r.normals.empty());
  int wrong = 0;
  for (int y = 0; y < 120; ++y)
    for (int x = 0; x < 160; ++x)
      wrong += cv::norm(r.normals.at<cv::Vec3f>(y, x) - scene.normals.at<cv::Vec3f>(y, x)) > 1e-5;
  EXPECT_EQ(wrong, 0);
  // Rotated with the camera: a camera turned 90 deg about y sees the wall's normal along x.
  const Rigid3d turned(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY())),
                       Eigen::Vector3d::Zero());
  const Rendering side = RenderPoints(scene.points, camera, turned, o);
  bool found = false;
  for (int y = 0; y < 120 && !found; ++y)
    for (int x = 0; x < 160 && !found; ++x) {
      const cv::Vec3f n = side.normals.at<cv::Vec3f>(y, x);
      if (n == cv::Vec3f(0, 0, 0) || std::abs(n[1]) > 0.5) continue;
      EXPECT_NEAR(std::abs(n[0]), 1.0, 1e-5);
      found = true;
    }
}

TEST(ViewSynthesis, FootprintSplatsCloseNearSurfaces) {
  // Every 4th pixel of the wall and floor, seen from 1.5 m nearer: fixed 2 px splats leave
  // holes, splats as wide as each point's footprint do not.
  const Camera camera = Camera::CreatePinhole(160, 120, 150, 150, 80, 60);
  const TwoPlanes scene = WallAndFloor(camera, Texture(160, 120), 4);
  const Rigid3d nearer(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, -1.5));
  ViewSynthesisOptions o;
  const double fixed = RenderPoints(scene.points, camera, nearer, o).coverage;
  o.max_splat_px = 16;
  const Rendering fr = RenderPoints(scene.points, camera, nearer, o);
  const double footprint = fr.coverage;

  EXPECT_LT(fixed, 0.5);
  EXPECT_GT(footprint, 0.95) << "fixed " << fixed;
}

TEST(ViewSynthesis, NormalScoresPreferTheTruePose) {
  const Camera camera = Camera::CreatePinhole(160, 120, 150, 150, 80, 60);
  const cv::Mat rgb = Texture(160, 120);
  const TwoPlanes scene = WallAndFloor(camera, rgb);
  ViewSynthesisOptions o;
  o.score = VerificationScore::kDensePnv;
  const QueryView query{rgb, scene.normals, {}};
  const VerificationScores truth =
      ScoreRendering(query, RenderPoints(scene.points, camera, Rigid3d(), o), o);
  EXPECT_GT(truth.normal_cells, 100);
  EXPECT_NEAR(truth.densenv, 1.0, 1e-4);
  EXPECT_NEAR(truth.densepnv, truth.densepv, 1e-3 * truth.densepv);  // w = 1 everywhere
  EXPECT_EQ(truth.score, truth.densepnv);
  // Turned by 23 deg: the rendered wall normals no longer agree with the query's.
  const Rigid3d rolled(Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY())),
                       Eigen::Vector3d::Zero());
  const VerificationScores wrong =
      ScoreRendering(query, RenderPoints(scene.points, camera, rolled, o), o);
  EXPECT_LT(wrong.densenv, truth.densenv - 0.05);
  EXPECT_LT(wrong.densepnv / wrong.densepv, 0.999);
  // No query normals: DenseNV has no cells, DensePNV weighs every cell by 1/2.
  const VerificationScores blind =
      ScoreRendering({rgb, {}, {}}, RenderPoints(scene.points, camera, Rigid3d(), o), o);
  EXPECT_EQ(blind.normal_cells, 0);
  EXPECT_NEAR(blind.densepnv, 0.5 * blind.densepv, 1e-9);
}

TEST(ViewSynthesis, IgnoredQueryPixelsAreNotCounted) {
  const Camera camera = Camera::CreatePinhole(160, 120, 150, 150, 80, 60);
  const cv::Mat rgb = Texture(160, 120);
  const ColouredPoints points = PlanePoints(camera, 3.0, rgb);
  ViewSynthesisOptions o;
  const Rendering r = RenderPoints(points, camera, Rigid3d(), o);
  const VerificationScores all = ScoreRendering({rgb, {}, {}}, r, o);
  cv::Mat ignore(120, 160, CV_8UC1, cv::Scalar(0));
  ignore(cv::Rect(0, 0, 80, 120)).setTo(255);  // the left half: a "transient" object
  const VerificationScores half = ScoreRendering({rgb, {}, ignore}, r, o);
  EXPECT_GT(half.ignored_cells, 0);
  EXPECT_EQ(half.cells + half.ignored_cells, all.cells);
  EXPECT_NEAR(half.cells, all.cells / 2.0, all.cells * 0.1);
  ignore.setTo(255);
  const VerificationScores none = ScoreRendering({rgb, {}, ignore}, r, o);
  EXPECT_EQ(none.cells, 0);
  EXPECT_TRUE(none.Empty(o));
}

// Two candidates in look-alike rooms: both match the query equally on most cells (the shared
// walls), the right one also on the few cells of its own whiteboard, where the other renders a
// different board. Their own DensePV (the median) cannot tell them apart; the relative score
// can, and a third candidate that matches nowhere ranks last.
TEST(ViewSynthesis, RelativeDensePvDecidesOnTheCellsThatDiffer) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  cv::Mat right(10, 10, CV_32FC1, cv::Scalar(0.5)), neighbour,
      wrong(10, 10, CV_32FC1, cv::Scalar(1.2));
  right.copyTo(neighbour);
  right(cv::Rect(0, 0, 3, 2)).setTo(0.2);      // its whiteboard: small descriptor distances
  neighbour(cv::Rect(0, 0, 3, 2)).setTo(0.9);  // another board there
  wrong(cv::Rect(5, 5, 5, 5)).setTo(nan);      // rendered less
  std::vector<double> median_of;
  for (const cv::Mat* m : {&right, &neighbour}) {
    std::vector<float> v(m->begin<float>(), m->end<float>());
    std::nth_element(v.begin(), v.begin() + 50, v.end());
    median_of.push_back(v[50]);
  }
  EXPECT_EQ(median_of[0], median_of[1]);  // DensePV ties
  const std::vector<double> r = RelativeDensePv({right, neighbour, wrong}, 20);
  ASSERT_EQ(r.size(), 3u);
  EXPECT_GT(r[0], r[1]);
  EXPECT_GT(r[1], r[2]);
  // Cells where the candidates agree count zero: two candidates sharing every cell score
  // opposite amounts, set by the whiteboard's 6 cells alone.
  const std::vector<double> pair = RelativeDensePv({right, neighbour}, 20);
  EXPECT_NEAR(pair[0], -pair[1], 1e-9);
  EXPECT_NEAR(pair[0], 6 * 0.5 * (1 / 0.2 - 1 / 0.9) / 100, 1e-6);
  // A candidate alone shares no cell; too few shared cells give NaN; sizes must agree.
  EXPECT_TRUE(std::isnan(RelativeDensePv({right}, 1)[0]));
  const cv::Mat few(10, 10, CV_32FC1, cv::Scalar(nan));
  cv::Mat some = few.clone();
  some(cv::Rect(0, 0, 2, 2)).setTo(0.3);
  EXPECT_TRUE(std::isnan(RelativeDensePv({right, some}, 20)[1]));
  EXPECT_FALSE(std::isnan(RelativeDensePv({right, some}, 4)[1]));
  EXPECT_THROW(RelativeDensePv({right, cv::Mat(5, 5, CV_32FC1, cv::Scalar(1))}, 1), Error);
}

}  // namespace
}  // namespace vloc
