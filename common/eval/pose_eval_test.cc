#include <cmath>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "common/eval/plot.h"
#include "common/eval/pose_eval.h"
#include "common/util/error.h"

namespace vloc {
namespace {

NamedPose At(const std::string& name, const Eigen::Vector3d& centre, double yaw_deg) {
  const Eigen::Quaterniond r(Eigen::AngleAxisd(yaw_deg * M_PI / 180, Eigen::Vector3d::UnitZ()));
  return {name, CamFromWorldFromCenter(r, centre)};
}

// hloc's and the LTVL benchmark's pose files name queries by file name ("IMG_1.jpg") or
// camera/file; they are matched when unambiguous, refused when not.
TEST(PoseEval, BareFileNamesMatchTheirReferenceOrAreRefusedWhenAmbiguous) {
  const std::vector<NamedPose> ref = {At("query/day/nexus5x/IMG_1.jpg", {0, 0, 0}, 0),
                                      At("query/night/nexus5x/IMG_2.jpg", {5, 0, 0}, 0),
                                      At("query/rear/IMG_3.jpg", {9, 0, 0}, 0),
                                      At("query/front/IMG_3.jpg", {9, 1, 0}, 0)};
  int unknown = -1, by_suffix = -1;
  const auto errors =
      ComputeErrors(ref,
                    {At("IMG_1.jpg", {0, 0, 1}, 0), At("nexus5x/IMG_2.jpg", {5, 0, 2}, 0),
                     At("rear/IMG_3.jpg", {9, 0, 3}, 0), At("IMG_9.jpg", {0, 0, 0}, 0)},
                    false, &unknown, &by_suffix);
  EXPECT_EQ(by_suffix, 3);
  EXPECT_EQ(unknown, 1);
  EXPECT_NEAR(errors[0].position_m, 1, 1e-9);
  EXPECT_NEAR(errors[1].position_m, 2, 1e-9);
  EXPECT_NEAR(errors[2].position_m, 3, 1e-9);
  EXPECT_FALSE(errors[3].localized);
  EXPECT_NEAR(CameraCenter(errors[0].estimate).z(), 1, 1e-9);
  try {
    ComputeErrors(ref, {At("IMG_3.jpg", {0, 0, 0}, 0)}, false);
    FAIL() << "a file name of two queries must be refused";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("ambiguous"), std::string::npos) << e.what();
  }
  // A full name and a bare name of one query are two estimates for it.
  EXPECT_THROW(
      ComputeErrors(
          ref, {At("query/day/nexus5x/IMG_1.jpg", {0, 0, 0}, 0), At("IMG_1.jpg", {0, 0, 0}, 0)},
          false),
      Error);
}

TEST(PoseEval, HandComputedErrors) {
  const std::vector<NamedPose> ref = {At("a", {0, 0, 0}, 0), At("b", {10, 10, 0}, 30),
                                      At("c", {0, 0, 0}, 0), At("d", {1, 1, 1}, 0)};
  // a: 3-4-5 triangle in x/y plus 12 m up: 13 m in 3D, 5 m in 2D, 0 deg.
  // b: same centre, turned 45 deg further. c: 90 deg about z. d: missing. "z": no reference.
  const std::vector<NamedPose> est = {At("a", {3, 4, 12}, 0), At("b", {10, 10, 0}, 75),
                                      At("c", {0, 0, 0}, 90), At("z", {0, 0, 0}, 0)};
  int unknown = -1;
  const auto e3 = ComputeErrors(ref, est, false, &unknown);
  ASSERT_EQ(e3.size(), 4u);
  EXPECT_EQ(unknown, 1);
  EXPECT_NEAR(e3[0].position_m, 13.0, 1e-9);
  EXPECT_NEAR(e3[0].rotation_deg, 0.0, 1e-6);
  EXPECT_NEAR(e3[1].position_m, 0.0, 1e-9);
  EXPECT_NEAR(e3[1].rotation_deg, 45.0, 1e-9);
  EXPECT_NEAR(e3[2].rotation_deg, 90.0, 1e-9);
  EXPECT_FALSE(e3[3].localized);
  EXPECT_TRUE(std::isinf(e3[3].position_m));
  const auto e2 = ComputeErrors(ref, est, true);
  EXPECT_NEAR(e2[0].position_m, 5.0, 1e-12);
  EXPECT_NEAR(e2[0].position_3d_m, 13.0, 1e-9);  // 3D beside the 2D error
  EXPECT_NEAR(e3[0].position_3d_m, 13.0, 1e-9);
  EXPECT_TRUE(std::isinf(e2[3].position_3d_m));

  // Inclusive thresholds: a (5 m, 0 deg in 2D) counts at exactly 5 m.
  EXPECT_DOUBLE_EQ(Recall(e2, {5, 5}), 0.25);
  EXPECT_DOUBLE_EQ(Recall(e2, {4.999, 5}), 0.0);
  EXPECT_DOUBLE_EQ(Recall(e2, {5, 45.0 + 1e-9}), 0.5);
  EXPECT_DOUBLE_EQ(Recall(e2, {100, 180}), 0.75);  // the missing query never counts
  EXPECT_DOUBLE_EQ(Recall(e3, {5, 5}), 0.0);

  EXPECT_THROW(ComputeErrors(ref, {est[0], est[0]}, false), Error);
}

TEST(PoseEval, QuantilesWithFailures) {
  EXPECT_DOUBLE_EQ(Quantile({1, 2, 3, 4}, 0.5), 2.5);
  EXPECT_DOUBLE_EQ(Quantile({4, 1, 3, 2}, 0.25), 1.75);
  EXPECT_DOUBLE_EQ(Quantile({7}, 0.75), 7);
  const double inf = INFINITY;
  EXPECT_DOUBLE_EQ(Quantile({1, 2, inf}, 0.5), 2);
  EXPECT_TRUE(std::isinf(Quantile({1, inf, inf}, 0.5)));
  EXPECT_TRUE(std::isinf(Quantile({1, 2, inf}, 0.75)));
  EXPECT_TRUE(std::isnan(Quantile({}, 0.5)));
}

TEST(PoseEval, ThresholdPresetsAndLists) {
  EXPECT_EQ(ParseThresholds("outdoor").size(), 6u);
  EXPECT_DOUBLE_EQ(ParseThresholds("outdoor")[3].meters, 20);
  EXPECT_DOUBLE_EQ(ParseThresholds("indoor")[0].meters, 0.25);
  EXPECT_DOUBLE_EQ(ParseThresholds("ltvl")[0].degrees, 2);
  const auto t = ParseThresholds("0.5,2;1, 5");
  ASSERT_EQ(t.size(), 2u);
  EXPECT_DOUBLE_EQ(t[1].degrees, 5);
  EXPECT_EQ(t[0].Label(), "0.5 m, 2°");
  EXPECT_THROW(ParseThresholds("5"), UsageError);
  EXPECT_THROW(ParseThresholds("5,x"), UsageError);
  EXPECT_THROW(ParseThresholds("-1,5"), UsageError);
}

// The ninth series reuses the first colour, so it is drawn dashed: along its top, coloured
// and blank pixels alternate.
TEST(Plot, SeriesBeyondTheColoursAreDashed) {
  CdfPlotOptions o;
  o.x_max = 10;
  std::vector<PlotSeries> series;
  for (int i = 0; i < 8; ++i) series.push_back({"s" + std::to_string(i), {}});  // along y = 0
  series.push_back({"ninth", {5, 5}});                                          // y = 1 after 5
  const cv::Mat img = PlotCdf(series, o);
  const int left = 70, right = 20, top = 20;
  const int w = o.width - left - right;
  int coloured = 0, total = 0;
  for (int cx = left + w * 6 / 10; cx < left + w * 9 / 10; ++cx, ++total) {
    const cv::Vec3b p = img.at<cv::Vec3b>(top, cx);
    coloured += p[0] != p[1] || p[1] != p[2];
  }
  EXPECT_GT(coloured, total * 0.4);
  EXPECT_LT(coloured, total * 0.85);
}

TEST(Plot, CdfCurveRisesWhereTheErrorsAre) {
  CdfPlotOptions o;
  o.x_max = 10;
  // All errors at 5: the curve is at 0 left of x = 5 and at 1 right of it.
  const cv::Mat img = PlotCdf({{"m", {5, 5, 5, 5}}}, o);
  ASSERT_EQ(img.cols, o.width);
  const int left = 70, right = 20, top = 20, bottom = 60;
  const int w = o.width - left - right, h = o.height - top - bottom;
  auto coloured = [&](double x, double y) {
    const int cx = left + static_cast<int>(w * x / o.x_max),
              cy = top + static_cast<int>(h * (1 - y));
    for (int dy = -2; dy <= 2; ++dy) {
      const cv::Vec3b p = img.at<cv::Vec3b>(cy + dy, cx);
      if (p[0] != p[1] || p[1] != p[2]) return true;
    }
    return false;
  };
  EXPECT_TRUE(coloured(2.5, 0.0));
  EXPECT_FALSE(coloured(2.5, 1.0));
  EXPECT_TRUE(coloured(7.5, 1.0));
  EXPECT_FALSE(coloured(7.5, 0.5));
}

}  // namespace
}  // namespace vloc
