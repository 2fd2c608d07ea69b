#include "common/localize/rgbd_localize.h"

#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "common/io/text_artifacts.h"
#include "common/util/atomic_file.h"
#include "common/util/error.h"
#include "common/util/resources.h"

namespace vloc {

const NameTable<RgbdMatcher>& RgbdMatcherNames() {
  static const NameTable<RgbdMatcher> table = {{"sparse", RgbdMatcher::kSparse},
                                               {"dense", RgbdMatcher::kDense}};
  return table;
}

std::string RgbdMatcherName(RgbdMatcher matcher) { return NameOf(RgbdMatcherNames(), matcher); }

void RgbdLocalizeOptions::Check() const {
  CheckOption(candidates >= 1, "--pose-candidates must be >= 1");
  CheckOption(min_inliers >= 4, "--min-pnp-inliers must be >= 4");
  match.Check();
  dense.Check();
  lift.Check();
  pnp.Check();
}

nlohmann::json PoseCandidate::ToJson() const {
  nlohmann::json j = {{"image", image},
                      {"rank", rank},
                      {"status", status},
                      {"matches", matches},
                      {"lifted", lifted},
                      {"inliers", inliers},
                      {"seconds", {{"matching", matching_seconds}, {"pnp", pnp_seconds}}}};
  if (coarse_matches > 0) j["coarse_matches"] = coarse_matches;
  if (!message.empty()) j["message"] = message;
  if (status == "ok" || status == "weak") {
    j["cam_from_world"] = PoseToJson(cam_from_world);
    j["mean_error_px"] = mean_error_px;
  }
  return j;
}

PoseCandidate EstimateCandidatePose(const MatchView& query, const Camera& query_camera,
                                    const MatchView& database, const RgbdLoad& load,
                                    const std::string& image, int rank,
                                    const RgbdLocalizeOptions& options) {
  PoseCandidate c;
  c.image = image;
  c.rank = rank;
  if (!load.image) {
    c.status = load.status;
    c.message = load.message;
    return c;
  }
  const RgbdImage& rgbd = *load.image;
  WallTimer timer;
  // 2D-2D correspondences, as keypoint pairs.
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> pairs;
  if (options.matcher == RgbdMatcher::kSparse) {
    const QueryMatcher matcher(query.features.descriptors, options.match);
    const Matches m = matcher.Match(database.features.descriptors);
    for (size_t i = 0; i < m.matches0.size(); ++i) {
      if (m.matches0[i] < 0) continue;
      pairs.emplace_back(query.features.keypoints.row(static_cast<Eigen::Index>(i)).cast<double>(),
                         database.features.keypoints.row(m.matches0[i]).cast<double>());
    }
  } else {
    const DenseMatchResult m = CoarseToFineMatch(query.features, query.fine, database.features,
                                                 database.fine, options.dense);
    c.coarse_matches = m.coarse_matches;
    for (const auto& [q, d] : m.fine)
      pairs.emplace_back(query.fine.keypoints.row(q).cast<double>(),
                         database.fine.keypoints.row(d).cast<double>());
  }
  c.matches = static_cast<int>(pairs.size());
  // Lift the database side.
  std::vector<Eigen::Vector2d> points2d;
  std::vector<Eigen::Vector3d> points3d;
  for (const auto& [q, d] : pairs) {
    const auto world = LiftKeypoint(rgbd, d, options.lift);
    if (!world) continue;
    points2d.push_back(query_camera.CamFromImg(ColmapFromHlocPixel(q)));
    points3d.push_back(*world);
    c.query_points.push_back(q);
    c.database_points.push_back(d);
    c.world_points.push_back(*world);
  }
  c.lifted = static_cast<int>(points2d.size());
  c.matching_seconds = timer.Seconds();
  timer.Restart();
  const AbsolutePoseResult pose =
      EstimateAbsolutePose(points2d, points3d, query_camera.MeanFocal(), options.pnp);
  c.pnp_seconds = timer.Seconds();
  c.inliers = pose.num_inliers;
  c.inlier_mask = pose.inliers;
  if (pose.status != "ok") {
    c.status = pose.status;
    return c;
  }
  c.cam_from_world = pose.cam_from_world;
  c.mean_error_px = pose.mean_error_px;
  c.status = pose.num_inliers >= options.min_inliers ? "ok" : "weak";
  if (c.status == "weak")
    c.message = std::to_string(pose.num_inliers) + " PnP inliers (< --min-pnp-inliers)";
  return c;
}

int BestCandidate(const std::vector<PoseCandidate>& candidates) {
  int best = -1;
  for (size_t i = 0; i < candidates.size(); ++i) {
    if (!candidates[i].usable()) continue;
    if (best < 0 || candidates[i].inliers > candidates[best].inliers ||
        (candidates[i].inliers == candidates[best].inliers &&
         candidates[i].rank < candidates[best].rank))
      best = static_cast<int>(i);
  }
  return best;
}

namespace {

std::string FlatName(const std::string& query, const std::string& extension) {
  std::string name = query;
  for (char& c : name)
    if (c == '/' || c == '\\') c = '_';
  return name.substr(0, name.find_last_of('.')) + extension;
}

}  // namespace

std::string MatchPictureName(const std::string& query) { return FlatName(query, ".jpg"); }

std::string CorrespondencesName(const std::string& query) { return FlatName(query, ".txt"); }

void WriteCorrespondences(const std::filesystem::path& path, const std::string& query,
                          const std::vector<PoseCandidate>& candidates) {
  WriteTextFileAtomic(path, [&](std::ostream& out) {
    out << "# vloc format: vloc.correspondences 1\n"
        << "# query: " << query << "\n"
        << "# database_image, query_x, query_y, database_x, database_y, world_x, world_y, "
           "world_z, inlier\n";
    char line[256];
    for (const PoseCandidate& c : candidates) {
      for (size_t i = 0; i < c.world_points.size(); ++i) {
        const bool inlier = i < c.inlier_mask.size() && c.inlier_mask[i];
        std::snprintf(line, sizeof(line), ", %.3f, %.3f, %.3f, %.3f, %.6f, %.6f, %.6f, %d\n",
                      c.query_points[i].x(), c.query_points[i].y(), c.database_points[i].x(),
                      c.database_points[i].y(), c.world_points[i].x(), c.world_points[i].y(),
                      c.world_points[i].z(), inlier ? 1 : 0);
        out << c.image << line;
      }
    }
  });
}

cv::Mat MatchPicture(const cv::Mat& query_rgb, const cv::Mat& database_rgb,
                     const PoseCandidate& candidate) {
  const double s = static_cast<double>(query_rgb.rows) / database_rgb.rows;
  cv::Mat db;
  cv::resize(database_rgb, db, cv::Size(), s, s, cv::INTER_AREA);
  const int caption = 22;
  cv::Mat canvas(query_rgb.rows + caption, query_rgb.cols + db.cols, CV_8UC3,
                 cv::Scalar(255, 255, 255));
  query_rgb.copyTo(canvas(cv::Rect(0, 0, query_rgb.cols, query_rgb.rows)));
  db.copyTo(canvas(cv::Rect(query_rgb.cols, 0, db.cols, db.rows)));
  auto at = [](const Eigen::Vector2d& p, double scale, int dx) {
    return cv::Point2d(p.x() * scale + dx, p.y() * scale);
  };
  std::vector<size_t> inliers, outliers;
  for (size_t i = 0; i < candidate.query_points.size(); ++i)
    (i < candidate.inlier_mask.size() && candidate.inlier_mask[i] ? inliers : outliers)
        .push_back(i);
  for (size_t k = 0; k < outliers.size(); k += std::max<size_t>(1, outliers.size() / 400)) {
    const size_t i = outliers[k];
    cv::circle(canvas, at(candidate.query_points[i], 1, 0), 1, cv::Scalar(220, 40, 40), -1,
               cv::LINE_AA);
  }
  const size_t step = std::max<size_t>(1, inliers.size() / 400);
  for (size_t k = 0; k < inliers.size(); k += step) {
    const size_t i = inliers[k];
    cv::line(canvas, at(candidate.query_points[i], 1, 0),
             at(candidate.database_points[i], s, query_rgb.cols), cv::Scalar(40, 200, 40), 1,
             cv::LINE_AA);
  }
  const std::string text = candidate.image + "  " + std::to_string(candidate.matches) +
                           " matches, " + std::to_string(candidate.lifted) + " with depth, " +
                           std::to_string(candidate.inliers) + " PnP inliers (green)";
  cv::putText(canvas, text, cv::Point(4, canvas.rows - 6), cv::FONT_HERSHEY_SIMPLEX, 0.42,
              cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  return canvas;
}

}  // namespace vloc
